//! An output directory whose files are written atomically: a temporary file in the same
//! directory, then a rename, so that a reader never sees a half-written file and a failure
//! leaves none behind under the final name.

use super::{FileError, Problem};
use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// An output directory: created on demand, checked writable, and written only through
/// atomic replacements (a temporary file in the same directory, then a rename), so a reader
/// never sees a half-written file and a crash leaves none behind under the final name.
#[derive(Clone, Debug)]
pub struct OutputDir {
    path: PathBuf,
}

/// Distinguishes temporary files of concurrent writes within one process.
static TEMPORARY: AtomicU64 = AtomicU64::new(0);

/// The prefix of every temporary file an [`OutputDir`] makes (they start with a dot).
pub const TEMPORARY_PREFIX: &str = ".fewha-tmp-";

impl OutputDir {
    /// Creates the directory (and its parents) if needed and checks that it is writable by
    /// creating and removing a probe file in it.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, FileError> {
        let path = path.as_ref().to_path_buf();
        if path.exists() && !path.is_dir() {
            return Err(FileError::at(&path, Problem::NotWritable("it exists and is not a directory".into())));
        }
        if let Err(e) = fs::create_dir_all(&path) {
            return Err(FileError::at(&path, Problem::NotWritable(format!("cannot create it: {e}"))));
        }
        if !path.is_dir() {
            return Err(FileError::at(&path, Problem::NotWritable("it exists and is not a directory".into())));
        }
        let probe = path.join(format!("{TEMPORARY_PREFIX}probe-{}-{}", std::process::id(), next_temporary()));
        let written = fs::OpenOptions::new().write(true).create_new(true).open(&probe).and_then(|mut f| {
            f.write_all(b"probe")?;
            f.flush()
        });
        match written {
            Ok(()) => {
                fs::remove_file(&probe).map_err(|e| {
                    FileError::at(&path, Problem::NotWritable(format!("cannot remove a probe file: {e}")))
                })?;
                Ok(Self { path })
            }
            Err(e) => {
                let _ = fs::remove_file(&probe);
                Err(FileError::at(&path, Problem::NotWritable(format!("cannot create a file in it: {e}"))))
            }
        }
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The path a file `name` of this directory has (nothing is checked or created).
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// Writes `bytes` to the file `name` (a plain file name, no directories) atomically,
    /// replacing any file of that name. Returns the file's path.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<PathBuf, FileError> {
        self.write_with(name, |w| w.write_all(bytes))
    }

    /// Writes the file `name` atomically with what `fill` writes to the (buffered) writer it
    /// is given; for large files that should not be assembled in memory first. When `fill`
    /// fails, the temporary file is removed and no file of that name is touched.
    pub fn write_with(
        &self,
        name: &str,
        fill: impl FnOnce(&mut dyn Write) -> io::Result<()>,
    ) -> Result<PathBuf, FileError> {
        check_name(name).map_err(|p| FileError::at(self.path.join(name), p))?;
        let target = self.path.join(name);
        // A rename replaces whatever the name is: only ever a regular file (or nothing).
        if let Ok(meta) = fs::symlink_metadata(&target) {
            if !meta.file_type().is_file() {
                return Err(FileError::at(
                    &target,
                    Problem::NotWritable("it exists and is not a regular file; it is left alone".into()),
                ));
            }
        }
        let temporary = self.path.join(format!("{TEMPORARY_PREFIX}{}-{}-{name}", std::process::id(), next_temporary()));
        let file = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&temporary)
            .map_err(|e| FileError::io(&target, "create a temporary file", e))?;
        let mut writer = BufWriter::with_capacity(1 << 20, file);
        let mut written = fill(&mut writer).and_then(|()| writer.flush());
        let file = writer.into_inner().map_err(|e| e.into_error());
        written = written.and(file.and_then(|file| file.sync_all()));
        let result = match written {
            Ok(()) => {
                fs::rename(&temporary, &target).map_err(|e| FileError::io(&target, "rename the temporary file", e))
            }
            Err(e) => Err(FileError::io(&target, "write the file", e)),
        };
        if result.is_err() {
            let _ = fs::remove_file(&temporary);
        }
        result.map(|()| target)
    }
}

pub(crate) fn next_temporary() -> u64 {
    TEMPORARY.fetch_add(1, Ordering::Relaxed)
}

fn check_name(name: &str) -> Result<(), Problem> {
    let bad = name.is_empty()
        || name == "."
        || name == ".."
        || name.contains('/')
        || name.contains('\\')
        || name.contains('\0')
        || name.starts_with(TEMPORARY_PREFIX);
    if bad {
        Err(Problem::Unwritable(format!("{name:?} is not a plain file name")))
    } else {
        Ok(())
    }
}
