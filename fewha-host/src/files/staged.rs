//! A run's output directory, built whole beside its final place and moved there at the end.
//!
//! - **Checked before the run.** [`Staged::begin`] resolves a symbolic link (the directory
//!   it points to is the target; a dangling link is refused), refuses a target that is not a
//!   directory, and a non-empty one unless the caller allows replacing it and it is what the
//!   caller recognises as replaceable (for `fewha simulate --force`: a previous fewha run).
//!   Missing parents are created (and removed again on failure), the parent is checked
//!   writable by creating the staging directory in it.
//! - **One writer.** A lock file `.NAME.fewha-lock` beside the target, held with an
//!   exclusive advisory lock (`flock`) for the whole run: a second run on the same target is
//!   refused at its start, not raced at the end. The kernel drops the lock with the process,
//!   so a killed run leaves no stale lock.
//! - **Moved at the end.** [`Staged::commit`] checks the target again, moves an old
//!   directory aside, renames the staging directory into place and only then deletes the old
//!   one. If the move fails, the staged directory is kept and its path is in the error.
//! - **Nothing left on failure.** A `Staged` dropped without a commit removes its staging
//!   directory, the directories it created and its lock file.

use super::created::CreatedDirs;
use super::output_dir::next_temporary;
use super::output_file::resolve_link;
use super::{FileError, OutputDir, Problem};
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// Says whether a non-empty directory may be replaced: `Ok` if so, else why not.
pub type Replaceable<'a> = &'a dyn Fn(&Path) -> Result<(), String>;

/// A run's output directory under construction (see the module's documentation).
#[derive(Debug)]
pub struct Staged {
    /// The final directory (through any symbolic link).
    target: PathBuf,
    staging: OutputDir,
    replace: bool,
    _lock: Lock,
    created: CreatedDirs,
    /// Committed, or kept after a failed move: not removed on drop.
    finished: bool,
}

impl Staged {
    /// Starts the output directory `target`: an existing one must be empty, or, with
    /// `replace`, a directory `replaceable` accepts (it is then replaced as a whole at the
    /// commit). Fails before any work when the target is not usable, its parent not writable,
    /// or another process is writing it.
    pub fn begin(target: impl AsRef<Path>, replace: Option<Replaceable<'_>>) -> Result<Self, FileError> {
        let given = target.as_ref();
        let target = resolve_link(given, "point it at a directory")?;
        if let Ok(meta) = fs::metadata(&target) {
            if !meta.is_dir() {
                return Err(FileError::unusable(given, "it exists and is not a directory"));
            }
            let empty =
                fs::read_dir(&target).map_err(|e| FileError::io(given, "list the directory", e))?.next().is_none();
            if !empty {
                let Some(replaceable) = replace else {
                    return Err(FileError::unusable(
                        given,
                        "it exists and is not empty (give --force to replace a previous run)",
                    ));
                };
                if let Err(why) = replaceable(&target) {
                    return Err(FileError::unusable(
                        given,
                        format!("--force replaces only a previous fewha run's directory, and this is not one: {why}"),
                    ));
                }
            }
        }
        let name =
            target.file_name().ok_or_else(|| FileError::unusable(given, "it has no directory name"))?.to_string_lossy();
        let parent = target.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_path_buf();
        let created = CreatedDirs::create_all(&parent).map_err(|e| e.with_path(given))?;
        let lock = Lock::acquire(parent.join(format!(".{name}.fewha-lock")), given)?;
        let staging_path = parent.join(format!(".{name}.fewha-staging-{}-{}", std::process::id(), next_temporary()));
        let staging = OutputDir::create(&staging_path).map_err(|e| e.with_path(given))?;
        Ok(Self { target, staging, replace: replace.is_some(), _lock: lock, created, finished: false })
    }

    /// Where the files go until the commit.
    pub fn dir(&self) -> &OutputDir {
        &self.staging
    }

    /// The final directory (through any symbolic link the path given was).
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Moves the staged directory into place, replacing the old one when allowed (checked
    /// again: something may have been written there during the run, by `replaceable`). On a
    /// failure the staged directory is kept, and the error says where.
    pub fn commit(mut self, replaceable: Option<Replaceable<'_>>) -> Result<PathBuf, FileError> {
        let target = self.target.clone();
        let kept = |this: &mut Self, what: String, source: io::Error| {
            this.finished = true;
            this.created.keep();
            FileError::at(&target, Problem::Kept { what, source, kept: this.staging.path().to_path_buf() })
        };
        let old = match fs::symlink_metadata(&target) {
            Ok(_) => {
                let empty = fs::read_dir(&target).map(|mut d| d.next().is_none()).unwrap_or(false);
                let allowed = match (self.replace, replaceable) {
                    (true, Some(check)) => check(&target),
                    _ => Err("it is not empty".to_string()),
                };
                if !empty {
                    if let Err(why) = allowed {
                        let e = io::Error::other(format!("the directory changed during the run: {why}"));
                        return Err(kept(&mut self, "replace the directory".into(), e));
                    }
                }
                let aside = target.with_file_name(format!(
                    ".{}.fewha-old-{}-{}",
                    target.file_name().map(|n| n.to_string_lossy()).unwrap_or_default(),
                    std::process::id(),
                    next_temporary()
                ));
                if let Err(e) = fs::rename(&target, &aside) {
                    return Err(kept(&mut self, "move the previous directory aside".into(), e));
                }
                Some(aside)
            }
            Err(_) => None,
        };
        if let Err(e) = fs::rename(self.staging.path(), &target) {
            if let Some(aside) = &old {
                let _ = fs::rename(aside, &target);
            }
            return Err(kept(&mut self, "move the finished directory into place".into(), e));
        }
        self.finished = true;
        self.created.keep();
        if let Some(aside) = old {
            if let Err(e) = fs::remove_dir_all(&aside) {
                crate::note!(
                    "fewha: warning: the previous directory, moved to {}, could not be removed: {e}",
                    aside.display()
                );
            }
        }
        Ok(target)
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.finished {
            let _ = fs::remove_dir_all(self.staging.path());
        }
    }
}

/// An exclusive advisory lock on a file beside the target, removed with the lock.
#[derive(Debug)]
struct Lock {
    path: PathBuf,
    file: File,
}

impl Lock {
    fn acquire(path: PathBuf, target: &Path) -> Result<Self, FileError> {
        loop {
            let file =
                fs::OpenOptions::new().read(true).write(true).create(true).truncate(false).open(&path).map_err(
                    |e| FileError::io(target, "create its lock file beside it (is the directory writable?)", e),
                )?;
            match file.try_lock() {
                Ok(()) => {}
                Err(fs::TryLockError::WouldBlock) => {
                    let holder = fs::read_to_string(&path).unwrap_or_default();
                    let holder = holder.trim();
                    let by = if holder.is_empty() { String::new() } else { format!(" (process {holder})") };
                    return Err(FileError::unusable(
                        target,
                        format!(
                            "another fewha run{by} is writing it (it holds {}); wait for it to end or choose another --out",
                            path.display()
                        ),
                    ));
                }
                Err(fs::TryLockError::Error(e)) => return Err(FileError::io(&path, "lock the output", e)),
            }
            // The previous holder removes the file before it unlocks: if the path is no longer
            // the file locked, lock the new one.
            if same_file(&file, &path) {
                let mut lock = Self { path, file };
                let _ = lock.file.set_len(0).and_then(|()| write!(lock.file, "{}", std::process::id()));
                return Ok(lock);
            }
        }
    }
}

fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

impl Drop for Lock {
    /// Removes the lock file while still holding the lock (closing the file unlocks it).
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.path);
    }
}
