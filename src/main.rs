//! The `meta` binary: parse the command line, run, map the outcome to an exit code.
//! All logic lives in the library (`meta::cli`).

fn main() -> std::process::ExitCode {
    tune_allocator();
    meta::cli::main()
}

/// glibc's malloc, set for tables of a million rows that are built on rayon's threads
/// and freed on others:
/// - an arena per core (at least two), not one per thread (up to 8 per core): each
///   arena gave its freed memory back to the system, and fresh pages were faulted in
///   for the next table;
/// - blocks up to 64 MB from the heap, not each mapped and unmapped on its own (the
///   threshold otherwise moves between 128 kB and 32 MB), so that a freed column's
///   pages serve the next one;
/// - up to 64 MB of free memory at the heap's top kept rather than given back (the
///   fixed threshold would return it at 128 kB: the tracker log's 8 MB chunks then
///   took 35 % longer).
///
/// Each is measured in docs/benchmarks.md (issue 29): the ingest of a million points
/// faults a fifth fewer pages and is faster, its peak no higher, and the tracker log's
/// time is as it was.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn tune_allocator() {
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get().max(2));
    let arenas = libc::c_int::try_from(cores).unwrap_or(libc::c_int::MAX);
    // SAFETY: mallopt only sets malloc's parameters; called before any thread exists.
    unsafe {
        libc::mallopt(libc::M_ARENA_MAX, arenas);
        libc::mallopt(libc::M_MMAP_THRESHOLD, 64 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 64 << 20);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn tune_allocator() {}
