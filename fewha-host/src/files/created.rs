//! Directories an output creates on its way, removed again when the command fails: a refused
//! or failed command leaves no empty directory behind that the user did not have before.

use super::{FileError, Problem};
use std::fs;
use std::path::{Path, PathBuf};

/// The directories one output created (outermost first), until [`CreatedDirs::keep`].
#[derive(Debug, Default)]
pub(crate) struct CreatedDirs {
    created: Vec<PathBuf>,
}

impl CreatedDirs {
    /// Creates `path` and every missing parent, remembering which were new.
    pub(crate) fn create_all(path: &Path) -> Result<Self, FileError> {
        let mut missing = Vec::new();
        let mut at = Some(path);
        while let Some(p) = at.filter(|p| !p.as_os_str().is_empty()) {
            if fs::symlink_metadata(p).is_ok() {
                break;
            }
            missing.push(p.to_path_buf());
            at = p.parent();
        }
        let mut dirs = Self::default();
        for p in missing.into_iter().rev() {
            match fs::create_dir(&p) {
                Ok(()) => dirs.created.push(p),
                // Made meanwhile by someone else: theirs, not ours to remove.
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && p.is_dir() => {}
                Err(e) => return Err(FileError::at(&p, Problem::NotWritable(format!("cannot create it: {e}")))),
            }
        }
        Ok(dirs)
    }

    /// The command succeeded: the directories stay.
    pub(crate) fn keep(&mut self) {
        self.created.clear();
    }
}

impl Drop for CreatedDirs {
    /// Removes the created directories, innermost first, each only while it is empty.
    fn drop(&mut self) {
        for p in self.created.iter().rev() {
            let _ = fs::remove_dir(p);
        }
    }
}
