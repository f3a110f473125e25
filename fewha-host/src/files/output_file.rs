//! One output file (`fewha reconstruct --out FILE`), checked before the work and written
//! without harming what the path already names.
//!
//! What the path may name, decided by [`OutputFile::prepare`] before any work:
//!
//! | the path | what happens |
//! |---|---|
//! | nothing (a new file) | written through a temporary file in its directory and renamed into place; missing parent directories are created, and removed again if the command fails |
//! | a regular file | refused unless `force`; then replaced the same atomic way |
//! | a symbolic link | what it points to is what counts (the link itself stays); a dangling link is refused |
//! | a character device or a FIFO (`/dev/null`, a named pipe) | written in place, never replaced |
//! | a directory, or a path ending in `/` | refused: the output is a file |
//! | a block device, a socket, anything else | refused |

use super::created::CreatedDirs;
use super::{FileError, OutputDir};
use std::fs::{self, FileType};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Where an output file goes, checked and ready.
#[derive(Debug)]
pub struct OutputFile {
    /// The path as given (for messages).
    path: PathBuf,
    target: Target,
    created: CreatedDirs,
}

#[derive(Debug)]
enum Target {
    /// A new or regular file: a temporary in `dir`, then a rename onto `name`.
    Replace { dir: OutputDir, name: String },
    /// A character device or a FIFO, opened and written as it is.
    InPlace(PathBuf),
}

/// What `path` names: itself, or what a symbolic link points to (the link stays); a dangling
/// link is refused, `remedy` saying what to do instead.
pub(super) fn resolve_link(path: &Path, remedy: &str) -> Result<PathBuf, FileError> {
    match fs::symlink_metadata(path) {
        Ok(meta) if meta.file_type().is_symlink() => fs::canonicalize(path).map_err(|_| {
            FileError::unusable(
                path,
                format!("it is a symbolic link to a path that does not exist; remove the link or {remedy}"),
            )
        }),
        _ => Ok(path.to_path_buf()),
    }
}

impl OutputFile {
    /// Checks `path` as an output file (see the module's table); creates its missing parent
    /// directories, which are removed again unless the file is written.
    pub fn prepare(path: impl AsRef<Path>, force: bool) -> Result<Self, FileError> {
        let path = path.as_ref().to_path_buf();
        let text = path.as_os_str().to_string_lossy();
        if text.ends_with('/') || text.ends_with("/.") || text.ends_with("/..") || text == "." || text == ".." {
            return Err(FileError::unusable(&path, "it names a directory; give the output file's name"));
        }
        let resolved = resolve_link(&path, "give another output file")?;
        let (target, created) = match fs::metadata(&resolved) {
            Ok(meta) => (Self::existing(&path, &resolved, meta.file_type(), force)?, CreatedDirs::default()),
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                let (parent, name) = split(&path, &resolved)?;
                let created = CreatedDirs::create_all(&parent)?;
                (Target::Replace { dir: OutputDir::create(&parent).map_err(|e| e.with_path(&path))?, name }, created)
            }
            Err(e) => return Err(FileError::io(&path, "inspect the output path", e)),
        };
        Ok(Self { path, target, created })
    }

    fn existing(path: &Path, resolved: &Path, kind: FileType, force: bool) -> Result<Target, FileError> {
        use std::os::unix::fs::FileTypeExt;
        if kind.is_dir() {
            Err(FileError::unusable(path, "it is a directory; give the output file's name"))
        } else if kind.is_file() {
            if !force {
                return Err(FileError::unusable(path, "it exists (give --force to replace it)"));
            }
            let (parent, name) = split(path, resolved)?;
            Ok(Target::Replace { dir: OutputDir::create(&parent).map_err(|e| e.with_path(path))?, name })
        } else if kind.is_char_device() || kind.is_fifo() {
            Ok(Target::InPlace(resolved.to_path_buf()))
        } else {
            let what = if kind.is_block_device() {
                "a block device"
            } else if kind.is_socket() {
                "a socket"
            } else {
                "not a regular file"
            };
            Err(FileError::unusable(
                path,
                format!("it is {what}; fewha writes regular files, character devices and FIFOs"),
            ))
        }
    }

    /// The path as given.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes the file with what `fill` writes; a regular file atomically (a failing `fill`
    /// leaves the old file, or none), a device or FIFO in place. Returns the path written.
    pub fn write_with(mut self, fill: impl FnOnce(&mut dyn Write) -> io::Result<()>) -> Result<PathBuf, FileError> {
        match &self.target {
            Target::Replace { dir, name } => {
                dir.write_with(name, fill).map_err(|e| e.with_path(&self.path))?;
            }
            Target::InPlace(device) => {
                let file = fs::OpenOptions::new()
                    .write(true)
                    .open(device)
                    .map_err(|e| FileError::io(&self.path, "open the output for writing", e))?;
                let mut writer = BufWriter::with_capacity(1 << 20, file);
                fill(&mut writer)
                    .and_then(|()| writer.flush())
                    .map_err(|e| FileError::io(&self.path, "write the output", e))?;
            }
        }
        self.created.keep();
        Ok(self.path.clone())
    }
}

/// The directory and the file name of an output path (`resolved`: the same path through any
/// symbolic link).
fn split(path: &Path, resolved: &Path) -> Result<(PathBuf, String), FileError> {
    let name = resolved
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| FileError::unusable(path, "it has no file name (or one that is not UTF-8)"))?
        .to_string();
    let parent = resolved.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new(".")).to_path_buf();
    Ok((parent, name))
}
