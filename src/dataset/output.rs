//! Outputs that appear complete or not at all: everything is written under a temporary
//! name next to the destination and renamed into place at the end. An interrupted run
//! leaves only a `.NAME.tmp-*` entry, never a file that looks finished.

use std::path::{Path, PathBuf};

/// Errors about output paths.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{}: exists; pass --force to replace it", .0.display())]
    Exists(PathBuf),
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Refuses an existing destination unless `force`.
pub fn check_destination(dest: &Path, force: bool) -> Result<(), OutputError> {
    if dest.exists() && !force {
        return Err(OutputError::Exists(dest.to_path_buf()));
    }
    Ok(())
}

fn temp_name(dest: &Path) -> PathBuf {
    let name = dest
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let parent = dest.parent().filter(|p| !p.as_os_str().is_empty());
    let tmp = format!(".{name}.tmp-{}", std::process::id());
    parent
        .map(|p| p.join(&tmp))
        .unwrap_or_else(|| PathBuf::from(tmp))
}

/// A directory written under a temporary name and renamed on [`AtomicDir::commit`];
/// dropped uncommitted, it is removed.
pub struct AtomicDir {
    tmp: PathBuf,
    dest: PathBuf,
    force: bool,
    committed: bool,
}

impl AtomicDir {
    pub fn create(dest: &Path, force: bool) -> Result<Self, OutputError> {
        check_destination(dest, force)?;
        if let Some(parent) = dest.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(io(parent))?;
        }
        let tmp = temp_name(dest);
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
        }
        std::fs::create_dir(&tmp).map_err(io(&tmp))?;
        Ok(AtomicDir {
            tmp,
            dest: dest.to_path_buf(),
            force,
            committed: false,
        })
    }

    /// Where to write now.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    pub fn destination(&self) -> &Path {
        &self.dest
    }

    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        if self.dest.exists() {
            if !self.force {
                return Err(OutputError::Exists(self.dest.clone()));
            }
            let meta = std::fs::symlink_metadata(&self.dest).map_err(io(&self.dest))?;
            if meta.is_dir() {
                std::fs::remove_dir_all(&self.dest).map_err(io(&self.dest))?;
            } else {
                std::fs::remove_file(&self.dest).map_err(io(&self.dest))?;
            }
        }
        std::fs::rename(&self.tmp, &self.dest).map_err(io(&self.dest))?;
        self.committed = true;
        Ok(self.dest.clone())
    }
}

impl Drop for AtomicDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.tmp);
        }
    }
}

/// A file written under a temporary name and renamed on [`AtomicFile::commit`].
pub struct AtomicFile {
    tmp: PathBuf,
    dest: PathBuf,
    force: bool,
    committed: bool,
}

impl AtomicFile {
    pub fn create(dest: &Path, force: bool) -> Result<(Self, std::fs::File), OutputError> {
        check_destination(dest, force)?;
        if let Some(parent) = dest.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(io(parent))?;
        }
        let tmp = temp_name(dest);
        let file = std::fs::File::create(&tmp).map_err(io(&tmp))?;
        Ok((
            AtomicFile {
                tmp,
                dest: dest.to_path_buf(),
                force,
                committed: false,
            },
            file,
        ))
    }

    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        check_destination(&self.dest, self.force)?;
        std::fs::rename(&self.tmp, &self.dest).map_err(io(&self.dest))?;
        self.committed = true;
        Ok(self.dest.clone())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `bytes` to `dest` as one [`AtomicFile`]: temporary name, fsync, rename
/// (parent directories are created; an existing `dest` needs `force`).
pub fn write_file_atomic(dest: &Path, bytes: &[u8], force: bool) -> Result<(), OutputError> {
    use std::io::Write;
    let (out, mut f) = AtomicFile::create(dest, force)?;
    f.write_all(bytes)
        .and_then(|_| f.sync_all())
        .map_err(io(dest))?;
    drop(f);
    out.commit()?;
    Ok(())
}
