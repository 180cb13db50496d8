//! Outputs appear whole or not at all, and nothing of the user's is lost.
//!
//! A file is written to a temporary file in the same folder, flushed to disk, and
//! renamed over the target (a rename within one file system is atomic). A folder of
//! outputs is assembled beside the target ([`Staged`]) and swapped in one step
//! (`renameat2` with `RENAME_EXCHANGE`), so that at every instant the target is either
//! the old folder or the new one; the parent folder is then flushed so that the swap
//! itself survives a power cut.
//!
//! meta replaces only folders it made: an existing target must be empty, carry the
//! marker file [`MARKER`] that meta writes into every folder it makes, or hold one of
//! the kind's own files (a folder from before the marker). Anything else is refused
//! ([`Refused`]): a folder of the user's is never replaced. In a folder meta made,
//! files that are not the kind's own outputs (a `compensated.csv`, the user's notes)
//! are carried into the new folder, so reprocessing keeps them.
//!
//! A run killed while it assembles a folder leaves its staging folder behind; the
//! next run that writes the same target removes it. A staging folder is known to be
//! abandoned when the OS lock of its `.lock` file is free (the kernel releases it
//! when the process dies, whatever becomes of its pid). Temporary files of a killed
//! write are removed the same way.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The file that marks a folder as meta's own output.
pub const MARKER: &str = ".meta-output";

/// What a kind of output folder holds of meta's: the names it writes (replaced with
/// the folder) and the names that prove an older folder is meta's (written before the
/// marker existed).
#[derive(Debug, Clone, Copy)]
pub struct Kind {
    /// For messages: "processed dataset", "report", ...
    pub what: &'static str,
    pub owned: &'static [&'static str],
    pub proof: &'static [&'static str],
}

/// A target meta will not replace, or one that is or holds one of its inputs: a usage
/// error naming both.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Refused(pub String);

impl crate::error::Classified for Refused {
    fn kind(&self) -> crate::error::Kind {
        crate::error::Kind::Usage
    }
}

/// An I/O error with the path it happened at (std's messages name none).
fn at(path: &Path, e: std::io::Error) -> std::io::Error {
    std::io::Error::new(e.kind(), format!("{}: {}", path.display(), crate::error::io_reason(&e)))
}

fn sibling(path: &Path, tag: &str) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    // a long name still leaves room for the tag (file names are at most 255 bytes)
    let short: String = if name.len() > 160 {
        let h = blake3::hash(name.as_bytes()).to_hex();
        format!("{}~{}", name.chars().take(40).collect::<String>(), &h[..16])
    } else {
        name
    };
    path.with_file_name(format!(".{short}.{tag}.{}", std::process::id()))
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
    write_with(path, |w| w.write_all(bytes))
}

/// Write `path` atomically from what `fill` writes (buffered): a large table goes to
/// its temporary file as it is encoded, instead of whole into memory first.
pub fn write_with(path: &Path, fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> std::io::Result<()> {
    let parent = parent_of(path);
    fs::create_dir_all(parent).map_err(|e| at(parent, e))?;
    clean_leftovers(path);
    let tmp = sibling(path, "tmp");
    let result = (|| {
        let f = fs::File::create(&tmp)?;
        // held while writing: a killed write's file is known by its free lock
        f.try_lock().map_err(|_| std::io::Error::other("the temporary file is in use"))?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
        fill(&mut w)?;
        let f = w.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(|e| at(path, e))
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
        let file =
            fs::OpenOptions::new().create(true).truncate(false).write(true).open(&path).map_err(|e| at(&path, e))?;
        file.try_lock().map_err(|e| match e {
            fs::TryLockError::WouldBlock => std::io::Error::other(format!("{} is in use", staging.display())),
            fs::TryLockError::Error(e) => at(&path, e),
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

/// Whether nobody holds the OS lock of `path` (a file that cannot be opened counts as
/// held: it is left alone).
fn lock_free(path: &Path) -> bool {
    match fs::OpenOptions::new().write(true).open(path) {
        Ok(f) => f.try_lock().is_ok(),
        Err(e) => e.kind() == std::io::ErrorKind::NotFound,
    }
}

/// Remove what runs which died left beside `target`: staging and swapped-out folders,
/// and temporary files of a write. One whose lock is held belongs to a live run and
/// stays; a temporary file younger than a minute may be a write about to lock it,
/// unless the process it names is gone ([`writer_gone`]).
pub fn clean_leftovers(target: &Path) {
    let Some(name) = target.file_name().map(|n| n.to_string_lossy().into_owned()) else { return };
    let stem = sibling(target, "x").file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let stem = stem.rsplitn(3, '.').nth(2).unwrap_or(&name).to_string();
    let folders = [format!("{stem}.partial."), format!("{stem}.old.")];
    let tmp = format!("{stem}.tmp.");
    let Ok(entries) = fs::read_dir(parent_of(target)) else { return };
    for e in entries.flatten() {
        let entry = e.file_name().to_string_lossy().into_owned();
        let path = e.path();
        if let Some(folder) = entry.strip_suffix(".lock") {
            // a run killed after taking its lock and before making its folder leaves
            // the lock alone: removed once free (a folder's own lock goes with it below)
            if folders.iter().any(|p| entry.starts_with(p.as_str()))
                && !path.with_file_name(folder).exists()
                && lock_free(&path)
            {
                let _ = fs::remove_file(&path);
            }
            continue;
        }
        if folders.iter().any(|p| entry.starts_with(p.as_str())) {
            let lock = lock_path(&path);
            if lock_free(&lock) {
                let _ = fs::remove_dir_all(&path);
                let _ = fs::remove_file(&lock);
            }
        } else if entry.starts_with(&tmp) {
            let old = e
                .metadata()
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|d| d.as_secs() >= 60);
            if (old || writer_gone(&entry)) && lock_free(&path) {
                let _ = fs::remove_file(&path);
            }
        }
    }
}

/// Whether the process that named a temporary file (the pid its name ends with) is
/// gone: its write can then never take the lock, however young the file. A run killed
/// while it writes leaves one, and the rerun of a minute later must not keep it. Linux
/// only (`/proc`); elsewhere, and where the pid runs again, the file's age decides.
fn writer_gone(entry: &str) -> bool {
    let Some(pid) = entry.rsplit('.').next().and_then(|p| p.parse::<u32>().ok()) else { return false };
    cfg!(target_os = "linux") && pid != std::process::id() && !Path::new("/proc").join(pid.to_string()).exists()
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

/// Whether meta may replace the folder at `target`: absent, empty, marked, or holding
/// one of the kind's own files. A file where the folder should be is a data error
/// (the path given is wrong); a folder of the user's is refused.
fn check_replaceable(target: &Path, kind: &Kind) -> anyhow::Result<()> {
    let meta = match fs::symlink_metadata(target) {
        Err(_) => return Ok(()),
        Ok(m) => m,
    };
    if !meta.is_dir() {
        return Err(crate::error::DataError(format!(
            "{} is a file, not a folder: give a folder for the {} (meta writes a folder there)",
            target.display(),
            kind.what
        ))
        .into());
    }
    let names: Vec<String> = fs::read_dir(target)
        .map_err(|e| at(target, e))?
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    if names.is_empty() || names.iter().any(|n| n == MARKER || kind.proof.contains(&n.as_str())) {
        return Ok(());
    }
    let mut shown: Vec<&str> = names.iter().map(String::as_str).take(3).collect();
    shown.sort_unstable();
    Err(Refused(format!(
        "{} holds files meta did not write ({}{}): meta replaces only folders it made, so it leaves this one alone; give a new or empty folder for the {}",
        target.display(),
        shown.join(", "),
        if names.len() > 3 { ", ..." } else { "" },
        kind.what
    ))
    .into())
}

/// Copy (hard-link where it can) `from` to `to`, folders recursively.
fn carry(from: &Path, to: &Path) -> std::io::Result<()> {
    let meta = fs::symlink_metadata(from)?;
    if meta.is_dir() {
        fs::create_dir_all(to)?;
        for e in fs::read_dir(from)? {
            let e = e?;
            carry(&e.path(), &to.join(e.file_name()))?;
        }
        Ok(())
    } else if meta.file_type().is_symlink() {
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(fs::read_link(from)?, to)
        }
        #[cfg(not(unix))]
        {
            fs::copy(from, to).map(|_| ())
        }
    } else {
        fs::hard_link(from, to).or_else(|_| fs::copy(from, to).map(|_| ()))
    }
}

/// A folder being assembled beside its target. [`commit`](Staged::commit) swaps it in;
/// dropped uncommitted, it is removed and the target stays as it was.
pub struct Staged {
    target: PathBuf,
    staging: PathBuf,
    kind: Kind,
    in_use: Option<InUse>,
}

impl Staged {
    /// Start assembling a new `target` of `kind`: refused when `target` is a folder
    /// meta did not make.
    pub fn begin(target: &Path, kind: Kind) -> anyhow::Result<Staged> {
        check_replaceable(target, &kind)?;
        let parent = parent_of(target).to_path_buf();
        fs::create_dir_all(&parent).map_err(|e| at(&parent, e))?;
        clean_leftovers(target);
        let staging = sibling(target, "partial");
        let in_use = InUse::take(&staging)?;
        if staging.exists() {
            fs::remove_dir_all(&staging).map_err(|e| at(&staging, e))?;
        }
        fs::create_dir_all(&staging).map_err(|e| at(&staging, e))?;
        Ok(Staged { target: target.to_path_buf(), staging, kind, in_use: Some(in_use) })
    }

    /// The folder to fill.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// Mark the folder as meta's, carry over what is not the kind's own from the old
    /// folder, and swap it in.
    pub fn commit(mut self) -> std::io::Result<()> {
        write(&self.staging.join(MARKER), marker_text(&self.kind).as_bytes())?;
        if let Ok(entries) = fs::read_dir(&self.target) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                let new = self.staging.join(&name);
                if name == MARKER || self.kind.owned.contains(&name.as_str()) || new.exists() {
                    continue;
                }
                carry(&e.path(), &new).map_err(|e| at(&new, e))?;
            }
        }
        sync_dir(&self.staging).map_err(|e| at(&self.staging, e))?;
        let replaced = swap_in(&self.staging, &self.target).map_err(|e| at(&self.target, e))?;
        let parent = parent_of(&self.target).to_path_buf();
        sync_dir(&parent).map_err(|e| at(&parent, e))?;
        if replaced {
            fs::remove_dir_all(&self.staging).map_err(|e| at(&self.staging, e))?;
        }
        self.in_use.take();
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if self.in_use.is_some() {
            let _ = fs::remove_dir_all(&self.staging);
        }
    }
}

fn marker_text(kind: &Kind) -> String {
    format!(
        "This folder ({}) was written by meta, which replaces it whole when it runs again. Files you add here are kept.\n",
        kind.what
    )
}

/// Build a folder with `fill` in a temporary place, then put it where `target` is,
/// replacing what was there in one step. If `fill` fails, `target` is untouched.
pub fn replace_dir(target: &Path, kind: Kind, fill: impl FnOnce(&Path) -> anyhow::Result<()>) -> anyhow::Result<()> {
    let staged = Staged::begin(target, kind)?;
    fill(staged.path())?;
    staged.commit()?;
    Ok(())
}

/// `path` made absolute and with its links resolved as far as it exists (the rest
/// appended lexically), so that two spellings of one folder compare equal.
fn resolved(path: &Path) -> PathBuf {
    let abs = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut existing = abs.as_path();
    let mut rest = Vec::new();
    loop {
        if let Ok(c) = fs::canonicalize(existing) {
            let mut out = c;
            for r in rest.iter().rev() {
                out.push(r);
            }
            return out;
        }
        match (existing.parent(), existing.file_name()) {
            (Some(p), Some(n)) => {
                rest.push(n.to_os_string());
                existing = p;
            }
            _ => return abs,
        }
    }
}

/// Refuse an output folder that is, holds, or lies inside one of the inputs (or
/// another output): replacing it would replace them. `what` names the paths.
pub fn check_apart(paths: &[(&str, &Path)]) -> Result<(), Refused> {
    let r: Vec<(&str, PathBuf)> = paths.iter().map(|(w, p)| (*w, resolved(p))).collect();
    for (i, (wa, a)) in r.iter().enumerate() {
        for (wb, b) in &r[i + 1..] {
            let how = if a == b {
                "is"
            } else if b.starts_with(a) {
                "holds"
            } else if a.starts_with(b) {
                "lies inside"
            } else {
                continue;
            };
            return Err(Refused(format!(
                "the {wa} {} {how} the {wb} {}: meta replaces its outputs whole, so they must be folders apart from each other and from the inputs; give another folder",
                paths[i].1.display(),
                paths.iter().find(|(w, _)| w == wb).map_or(b.as_path(), |(_, p)| p).display()
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
