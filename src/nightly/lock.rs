//! One nightly run at a time: a lock file in the processed root, created exclusively.
//! A second run refuses at once; a lock whose process is gone (a run killed with
//! kill -9) is detected and taken over.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

pub const LOCK_NAME: &str = ".meta-run.lock";

/// Hours after which a lock is taken as stale where the process table cannot be read.
const STALE_HOURS: u64 = 12;

#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error(
        "another meta run (pid {pid}, started {started} s after the epoch) holds {}: wait for it to finish; if no such run exists, delete the file",
        path.display()
    )]
    Held { path: PathBuf, pid: u32, started: u64 },
    #[error("cannot create the lock {}: {message}", path.display())]
    Io { path: PathBuf, message: String },
}

/// Held while it lives; the file is removed on drop.
#[derive(Debug)]
pub struct Lock {
    path: PathBuf,
    /// Whether a stale lock of a dead run was taken over.
    pub took_over: Option<u32>,
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.path);
    }
}

fn now() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs()).unwrap_or(0)
}

fn read(path: &Path) -> Option<(u32, u64)> {
    let text = fs::read_to_string(path).ok()?;
    let field = |k: &str| text.lines().find_map(|l| l.strip_prefix(k)).and_then(|v| v.trim().parse::<u64>().ok());
    Some((u32::try_from(field("pid=")?).ok()?, field("started=")?))
}

/// Whether the run that wrote a lock may still be running.
fn alive(pid: u32, started: u64) -> bool {
    if Path::new("/proc/self").exists() {
        Path::new("/proc").join(pid.to_string()).exists()
    } else {
        now().saturating_sub(started) < STALE_HOURS * 3600
    }
}

pub fn acquire(dir: &Path) -> Result<Lock, LockError> {
    let path = dir.join(LOCK_NAME);
    let io = |e: std::io::Error| LockError::Io { path: path.clone(), message: e.to_string() };
    fs::create_dir_all(dir).map_err(io)?;
    let mut took_over = None;
    for _ in 0..3 {
        match fs::OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(mut f) => {
                writeln!(f, "pid={}\nstarted={}", std::process::id(), now()).map_err(io)?;
                f.sync_all().map_err(io)?;
                return Ok(Lock { path, took_over });
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let Some((pid, started)) = read(&path) else {
                    // being written this instant, or garbage: a garbage lock is stale
                    // only once it is old
                    let age = fs::metadata(&path)
                        .and_then(|m| m.modified())
                        .ok()
                        .and_then(|t| t.elapsed().ok())
                        .map(|d| d.as_secs())
                        .unwrap_or(0);
                    if age < 5 {
                        return Err(LockError::Held { path: path.clone(), pid: 0, started: 0 });
                    }
                    let _ = fs::remove_file(&path);
                    continue;
                };
                if alive(pid, started) {
                    return Err(LockError::Held { path, pid, started });
                }
                // Stale: move it aside (only one taker's rename succeeds), then retry.
                let aside = dir.join(format!("{LOCK_NAME}.stale.{}", std::process::id()));
                if fs::rename(&path, &aside).is_ok() {
                    let _ = fs::remove_file(&aside);
                    took_over = Some(pid);
                }
            }
            Err(e) => return Err(io(e)),
        }
    }
    Err(LockError::Io { path, message: "the lock changed hands repeatedly; try again".into() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_held_lock_refuses_and_a_dead_ones_is_taken_over() {
        let dir = tempfile::tempdir().unwrap();
        let lock = acquire(dir.path()).unwrap();
        assert!(matches!(acquire(dir.path()), Err(LockError::Held { .. })), "a second run refuses");
        drop(lock);
        assert!(!dir.path().join(LOCK_NAME).exists(), "released on drop");
        // pid 1 is always alive on Linux
        fs::write(dir.path().join(LOCK_NAME), format!("pid=1\nstarted={}\n", now())).unwrap();
        let e = acquire(dir.path()).unwrap_err();
        assert!(e.to_string().contains("another meta run (pid 1"), "{e}");
        // a pid that cannot exist: stale, taken over
        fs::write(dir.path().join(LOCK_NAME), "pid=4000000000\nstarted=1\n").unwrap();
        let l = acquire(dir.path()).unwrap();
        assert_eq!(l.took_over, Some(4_000_000_000));
    }
}
