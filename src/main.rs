//! The `meta` binary: parse the command line, run, map the outcome to an exit code.
//! All logic lives in the library (`meta::cli`).

fn main() -> std::process::ExitCode {
    tune_allocator();
    meta::cli::main()
}

/// glibc's malloc gives each thread an arena of its own (up to 8 per core). The
/// million-row tables are built by rayon's threads and freed by others, so each
/// arena's freed memory went back to the system and new pages were faulted in for the
/// next table: with two arenas the ingest of a million points is about 5 % faster,
/// its peak no higher (docs/benchmarks.md, issue 29).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn tune_allocator() {
    // SAFETY: mallopt only sets a malloc parameter; called before any thread exists.
    unsafe {
        libc::mallopt(libc::M_ARENA_MAX, 2);
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn tune_allocator() {}
