//! One nightly run at a time: an OS file lock (`flock` on Unix, `LockFileEx` on
//! Windows) on `.meta-run.lock` in the processed root. A second run refuses at once.
//! The kernel releases the lock when the process dies, however it dies (kill -9, a
//! power cut before a reboot), so a dead run never keeps it, and a pid reused by
//! another process does not matter. The file itself stays; its text (pid, start
//! time) only tells a person who holds it.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

pub const LOCK_NAME: &str = ".meta-run.lock";

#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error("another meta run ({holder}) holds the lock {}: wait for it to finish", path.display())]
    Held { path: PathBuf, holder: String },
    #[error("cannot create the lock {}: {message}", path.display())]
    Io { path: PathBuf, message: String },
}

impl crate::error::Classified for LockError {
    fn kind(&self) -> crate::error::Kind {
        match self {
            LockError::Held { .. } => crate::error::Kind::Locked,
            LockError::Io { .. } => crate::error::Kind::Failure,
        }
    }
}

/// Held while it lives.
#[derive(Debug)]
pub struct Lock {
    _file: fs::File,
}

/// Now as a UTC time stamp a person reads (`2026-12-17T03:40:12Z`).
fn now() -> String {
    let ms = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as i64);
    crate::time::format_stamp(ms - ms % 1000, 0)
}

pub fn acquire(dir: &Path) -> Result<Lock, LockError> {
    let path = dir.join(LOCK_NAME);
    let io = |e: std::io::Error| LockError::Io { path: path.clone(), message: e.to_string() };
    fs::create_dir_all(dir).map_err(io)?;
    let mut file =
        fs::OpenOptions::new().create(true).truncate(false).read(true).write(true).open(&path).map_err(io)?;
    match file.try_lock() {
        Ok(()) => {}
        Err(fs::TryLockError::WouldBlock) => {
            let text = fs::read_to_string(&path).unwrap_or_default();
            let holder = text.lines().next().filter(|l| !l.trim().is_empty()).unwrap_or("pid unknown").to_string();
            return Err(LockError::Held { path, holder });
        }
        Err(fs::TryLockError::Error(e)) => return Err(io(e)),
    }
    // who holds it, for a person who looks
    file.set_len(0).map_err(io)?;
    writeln!(file, "pid {}, started {}", std::process::id(), now()).map_err(io)?;
    file.sync_all().map_err(io)?;
    Ok(Lock { _file: file })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_lock_refuses_and_a_released_one_is_free() {
        let dir = tempfile::tempdir().unwrap();
        let lock = acquire(dir.path()).unwrap();
        let e = acquire(dir.path()).unwrap_err();
        assert!(matches!(e, LockError::Held { .. }), "a second run refuses");
        assert!(e.to_string().contains(&format!("pid {}, started 20", std::process::id())), "{e}");
        drop(lock);
        acquire(dir.path()).expect("released on drop");
    }

    #[test]
    fn a_lock_file_naming_a_live_pid_but_not_locked_is_free() {
        // The old pid-file lock kept this one: pid 1 is always alive. Only the OS lock counts.
        let dir = tempfile::tempdir().unwrap();
        fs::write(dir.path().join(LOCK_NAME), "pid=1\nstarted=1\n").unwrap();
        acquire(dir.path()).expect("a file without an OS lock on it does not lock");
    }
}
