//! Outputs appear whole or not at all. A file is written to a temporary file in the
//! same folder, flushed to disk, and renamed over the target (a rename within one
//! file system is atomic). A folder of outputs is assembled beside the target and
//! swapped in one step (`renameat2` with `RENAME_EXCHANGE`), so that at every
//! instant the target is either the old folder or the new one; the parent folder is
//! then flushed so that the swap itself survives a power cut.
//!
//! A run killed while it assembles a folder leaves its staging folder behind; the
//! next run that writes the same target removes it. A staging folder is known to be
//! abandoned when the OS lock of its `.lock` file is free (the kernel releases it
//! when the process dies, whatever becomes of its pid).

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

fn sibling(path: &Path, tag: &str) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.{tag}.{}", std::process::id()))
}

fn parent_of(path: &Path) -> &Path {
    path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

/// Flush a folder's entries (the names in it) to disk.
fn sync_dir(dir: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        fs::File::open(dir)?.sync_all()?;
    }
    #[cfg(not(unix))]
    let _ = dir;
    Ok(())
}

/// Write `bytes` to `path` atomically.
pub fn write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    fs::create_dir_all(parent_of(path))?;
    let tmp = sibling(path, "tmp");
    let result = (|| {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// The OS lock that marks a staging folder as in use; released (and its file
/// removed) on drop, or by the kernel when the process dies.
struct InUse {
    path: PathBuf,
    _file: fs::File,
}

impl InUse {
    fn take(staging: &Path) -> std::io::Result<InUse> {
        let path = lock_path(staging);
        let file = fs::OpenOptions::new().create(true).truncate(false).write(true).open(&path)?;
        file.try_lock().map_err(|e| match e {
            fs::TryLockError::WouldBlock => std::io::Error::other(format!("{} is in use", staging.display())),
            fs::TryLockError::Error(e) => e,
        })?;
        Ok(InUse { path, _file: file })
    }
}

impl Drop for InUse {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.path);
    }
}

fn lock_path(staging: &Path) -> PathBuf {
    let mut s = staging.as_os_str().to_os_string();
    s.push(".lock");
    PathBuf::from(s)
}

/// Remove the staging and swapped-out folders that runs which died left beside
/// `target`. One whose lock is held belongs to a live run and stays.
pub fn clean_leftovers(target: &Path) {
    let Some(name) = target.file_name().map(|n| n.to_string_lossy().into_owned()) else { return };
    let prefixes = [format!(".{name}.partial."), format!(".{name}.old.")];
    let Ok(entries) = fs::read_dir(parent_of(target)) else { return };
    for e in entries.flatten() {
        let entry = e.file_name().to_string_lossy().into_owned();
        if !prefixes.iter().any(|p| entry.starts_with(p.as_str())) || entry.ends_with(".lock") {
            continue;
        }
        let path = e.path();
        let lock = lock_path(&path);
        let free = match fs::OpenOptions::new().create(true).truncate(false).write(true).open(&lock) {
            Ok(f) => f.try_lock().is_ok(),
            Err(_) => false,
        };
        if free {
            let _ = fs::remove_dir_all(&path);
            let _ = fs::remove_file(&lock);
        }
    }
}

/// Put the folder `staging` where `target` is, in one step. What was at `target`
/// ends up at `staging` (to be removed by the caller).
fn swap_in(staging: &Path, target: &Path) -> std::io::Result<bool> {
    if !target.exists() {
        fs::rename(staging, target)?;
        return Ok(false);
    }
    #[cfg(any(target_os = "linux", target_os = "android"))]
    {
        use rustix::fs::{CWD, RenameFlags, renameat_with};
        match renameat_with(CWD, staging, CWD, target, RenameFlags::EXCHANGE) {
            Ok(()) => return Ok(true),
            // a file system without the exchange (old kernels, some network file
            // systems): the two-rename swap below
            Err(e) if e == rustix::io::Errno::INVAL || e == rustix::io::Errno::NOSYS => {}
            Err(e) => return Err(e.into()),
        }
    }
    let old = sibling(target, "old");
    fs::rename(target, &old)?;
    fs::rename(staging, target)?;
    fs::rename(&old, staging)?;
    Ok(true)
}

/// Build a folder with `fill` in a temporary place, then put it where `target` is,
/// replacing what was there in one step. If `fill` fails, `target` is untouched.
pub fn replace_dir<E: From<std::io::Error>>(target: &Path, fill: impl FnOnce(&Path) -> Result<(), E>) -> Result<(), E> {
    let parent = parent_of(target).to_path_buf();
    fs::create_dir_all(&parent)?;
    clean_leftovers(target);
    let staging = sibling(target, "partial");
    let in_use = InUse::take(&staging)?;
    if staging.exists() {
        fs::remove_dir_all(&staging)?;
    }
    fs::create_dir_all(&staging)?;
    if let Err(e) = fill(&staging) {
        let _ = fs::remove_dir_all(&staging);
        return Err(e);
    }
    sync_dir(&staging)?;
    let replaced = swap_in(&staging, target)?;
    sync_dir(&parent)?;
    if replaced {
        fs::remove_dir_all(&staging)?;
    }
    drop(in_use);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_replaces_whole_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a/b.txt");
        write(&p, b"one").unwrap();
        write(&p, b"two").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"two");
        assert_eq!(fs::read_dir(p.parent().unwrap()).unwrap().count(), 1);
    }

    #[test]
    fn failed_fill_leaves_target_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let t = dir.path().join("out");
        replace_dir::<std::io::Error>(&t, |d| fs::write(d.join("x"), "1")).unwrap();
        let r = replace_dir::<std::io::Error>(&t, |d| {
            fs::write(d.join("y"), "2")?;
            Err(std::io::Error::other("boom"))
        });
        assert!(r.is_err());
        assert_eq!(fs::read_to_string(t.join("x")).unwrap(), "1");
        assert!(!t.join("y").exists());
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn the_swap_replaces_in_one_step_and_leaves_nothing_beside() {
        let dir = tempfile::tempdir().unwrap();
        let t = dir.path().join("out");
        replace_dir::<std::io::Error>(&t, |d| fs::write(d.join("old"), "1")).unwrap();
        replace_dir::<std::io::Error>(&t, |d| fs::write(d.join("new"), "2")).unwrap();
        assert!(t.join("new").exists() && !t.join("old").exists());
        let names: Vec<String> =
            fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        assert_eq!(names, vec!["out".to_string()]);
    }

    #[test]
    fn leftovers_of_a_dead_run_are_cleaned_and_a_live_runs_are_kept() {
        let dir = tempfile::tempdir().unwrap();
        let t = dir.path().join("out");
        // a run that died between its renames (the old two-step swap), and one that
        // died while filling: no lock is held on either
        fs::create_dir_all(dir.path().join(".out.old.4000000")).unwrap();
        fs::create_dir_all(dir.path().join(".out.partial.4000001")).unwrap();
        fs::write(dir.path().join(".out.partial.4000001.lock"), "").unwrap();
        // a live run's staging folder: its lock is held
        let live = dir.path().join(".out.partial.4000002");
        fs::create_dir_all(&live).unwrap();
        let held = InUse::take(&live).unwrap();
        replace_dir::<std::io::Error>(&t, |d| fs::write(d.join("x"), "1")).unwrap();
        assert!(!dir.path().join(".out.old.4000000").exists());
        assert!(!dir.path().join(".out.partial.4000001").exists());
        assert!(!dir.path().join(".out.partial.4000001.lock").exists());
        assert!(live.exists(), "a live run's staging folder is not touched");
        drop(held);
        assert_eq!(fs::read_to_string(t.join("x")).unwrap(), "1");
    }
}
