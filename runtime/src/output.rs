//! Outputs that appear complete or not at all, and that never replace what tandem did not
//! write. Everything is written under a temporary name next to the destination and
//! renamed into place at the end, so an interrupted run leaves only a `.NAME.tmp-PID`
//! entry (removed by the next run once that process is gone), never a file that looks
//! finished. `--force` replaces an existing output only when it is of the kind tandem
//! writes there ([`Owned`]): a native model file with tandem's header, an export
//! directory of the exporter's own files, a regular file for text outputs, or a directory
//! a caller's predicate recognises (the toolchain's datasets, by their `meta.json`).
//! Anything else (a user's directory, a device node) is refused with the path named,
//! force or not.
//!
//! Here rather than in the toolchain because [`crate::model::ModelFile::save`] writes
//! through it: a controller-side tool that saves a model gets the same guarantees.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Errors about output paths.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("{}: exists; pass --force to replace it", .0.display())]
    Exists(PathBuf),
    /// The destination exists but is not something tandem wrote: `--force` never
    /// replaces it.
    #[error("{}: exists and is not {expected}; --force replaces only tandem's own outputs: remove it yourself or choose another path", path.display())]
    NotOurs { path: PathBuf, expected: String },
    /// A file stands where an output needs a directory.
    #[error("{}: exists and is not a directory; the output goes inside it", .0.display())]
    NotADirectory(PathBuf),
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

/// What an existing output must be for `--force` to replace it.
#[derive(Debug, Clone, Copy)]
pub enum Owned<'a> {
    /// A regular file (text exports, reports, plots, CSV).
    File,
    /// A regular file that starts with these bytes (native model files).
    FileWithMagic(&'a [u8], &'a str),
    /// A directory for which the predicate holds, described by the string (the
    /// toolchain's dataset directories: a predicate, so that recognising them, which
    /// reads their JSON metadata, stays with the toolchain).
    DirWhere(fn(&Path) -> bool, &'a str),
    /// A directory holding nothing but regular files with these names (consumer exports).
    DirOf(&'a [&'a str]),
}

impl Owned<'_> {
    fn describe(&self) -> String {
        match self {
            Owned::File => "a regular file".into(),
            Owned::FileWithMagic(_, what) => (*what).into(),
            Owned::DirWhere(_, what) => (*what).into(),
            Owned::DirOf(names) => format!("a tandem export directory (only {})", names.join(", ")),
        }
    }

    /// True when the existing `path` is of this kind.
    pub fn matches(&self, path: &Path) -> bool {
        let Ok(meta) = fs::symlink_metadata(path) else {
            return false;
        };
        match self {
            Owned::File => meta.file_type().is_file(),
            Owned::FileWithMagic(magic, _) => {
                meta.file_type().is_file() && starts_with(path, magic).unwrap_or(false)
            }
            Owned::DirWhere(is_ours, _) => meta.is_dir() && is_ours(path),
            Owned::DirOf(names) => {
                meta.is_dir()
                    && fs::read_dir(path).is_ok_and(|entries| {
                        entries.into_iter().all(|e| {
                            e.is_ok_and(|e| {
                                e.file_type().is_ok_and(|t| t.is_file())
                                    && names.iter().any(|n| e.file_name() == **n)
                            })
                        })
                    })
            }
        }
    }
}

fn starts_with(path: &Path, magic: &[u8]) -> std::io::Result<bool> {
    use std::io::Read;
    let mut head = vec![0u8; magic.len()];
    let mut f = fs::File::open(path)?;
    f.read_exact(&mut head)?;
    Ok(head == magic)
}

/// Refuses an existing destination unless `force`, and refuses it even then unless it
/// is of the `owned` kind.
pub fn check_destination(dest: &Path, force: bool, owned: Owned<'_>) -> Result<(), OutputError> {
    if fs::symlink_metadata(dest).is_err() {
        return Ok(());
    }
    if !owned.matches(dest) {
        return Err(OutputError::NotOurs {
            path: dest.to_path_buf(),
            expected: owned.describe(),
        });
    }
    if !force {
        return Err(OutputError::Exists(dest.to_path_buf()));
    }
    Ok(())
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// A name beside `dest` (same directory, so the final rename stays on one file system)
/// that no other writer in this or another process picks: `.NAME.TAG-PID-N`.
fn sibling(dest: &Path, tag: &str) -> PathBuf {
    let name = dest
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp = format!(".{name}.{tag}-{}-{n}", std::process::id());
    match dest.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(p) => p.join(tmp),
        None => PathBuf::from(tmp),
    }
}

/// True when no process `pid` exists (it cannot be signalled and is not ours).
fn process_gone(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(pid) = libc::pid_t::try_from(pid) else {
            return false;
        };
        // SAFETY: kill with signal 0 only checks for existence and permission.
        let r = unsafe { libc::kill(pid, 0) };
        r != 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::ESRCH)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        false
    }
}

/// Removes tandem's own leftovers beside `dest` (`.NAME.tmp-PID[-N]`, and the
/// `.NAME.old-PID[-N]` of a swap that was interrupted) whose process is gone. An old
/// output moved aside while `dest` is missing is moved back instead: it is the last
/// complete output.
fn clean_stale(dest: &Path) {
    let Some(name) = dest.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return;
    };
    let parent = match dest.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(p) => p.to_path_buf(),
        None => PathBuf::from("."),
    };
    let Ok(entries) = fs::read_dir(&parent) else {
        return;
    };
    for e in entries.flatten() {
        let entry = e.file_name().to_string_lossy().into_owned();
        for tag in ["tmp", "old"] {
            let Some(rest) = entry.strip_prefix(&format!(".{name}.{tag}-")) else {
                continue;
            };
            let pid = rest.split('-').next().and_then(|p| p.parse::<u32>().ok());
            if !pid.is_some_and(|p| p != std::process::id() && process_gone(p)) {
                continue;
            }
            let path = e.path();
            if tag == "old" && fs::symlink_metadata(dest).is_err() {
                let _ = fs::rename(&path, dest);
            } else if e.file_type().is_ok_and(|t| t.is_dir()) {
                let _ = fs::remove_dir_all(&path);
            } else {
                let _ = fs::remove_file(&path);
            }
        }
    }
}

/// Creates the directories above an output path, as users expect of `-o a/b/c`.
fn create_parent(dest: &Path) -> Result<(), OutputError> {
    if let Some(parent) = dest.parent().filter(|p| !p.as_os_str().is_empty()) {
        create_dir_all(parent)?;
    }
    Ok(())
}

/// `fs::create_dir_all` that names the path in the way (a file where a directory is
/// needed) instead of the bare "File exists".
pub fn create_dir_all(dir: &Path) -> Result<(), OutputError> {
    if let Some(blocker) = dir
        .ancestors()
        .find(|a| !a.as_os_str().is_empty() && fs::symlink_metadata(a).is_ok())
        .filter(|a| !a.is_dir())
    {
        return Err(OutputError::NotADirectory(blocker.to_path_buf()));
    }
    fs::create_dir_all(dir).map_err(io(dir))
}

/// Exchanges `a` and `b` atomically where the file system allows it (Linux
/// `renameat2(RENAME_EXCHANGE)`): afterwards `b` holds what `a` held and back.
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        use std::ffi::CString;
        use std::os::unix::ffi::OsStrExt;
        let ca = CString::new(a.as_os_str().as_bytes())?;
        let cb = CString::new(b.as_os_str().as_bytes())?;
        // SAFETY: both paths are NUL-terminated and live across the call.
        let r = unsafe {
            libc::syscall(
                libc::SYS_renameat2,
                libc::AT_FDCWD,
                ca.as_ptr(),
                libc::AT_FDCWD,
                cb.as_ptr(),
                libc::RENAME_EXCHANGE,
            )
        };
        if r == 0 {
            Ok(())
        } else {
            Err(std::io::Error::last_os_error())
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = (a, b);
        Err(std::io::Error::from(std::io::ErrorKind::Unsupported))
    }
}

/// Puts the complete new output `tmp` at `dest`, replacing an old one so that at every
/// moment one of them is at `dest` (or, between the two renames of the fallback, beside
/// it as `.NAME.old-PID-N`, which [`clean_stale`] moves back).
fn replace_with(tmp: &Path, dest: &Path) -> Result<(), OutputError> {
    if fs::symlink_metadata(dest).is_err() {
        return fs::rename(tmp, dest).map_err(io(dest));
    }
    let old = if exchange(tmp, dest).is_ok() {
        tmp.to_path_buf()
    } else {
        let aside = sibling(dest, "old");
        fs::rename(dest, &aside).map_err(io(dest))?;
        if let Err(e) = fs::rename(tmp, dest) {
            let _ = fs::rename(&aside, dest);
            return Err(io(dest)(e));
        }
        aside
    };
    let removed = if fs::symlink_metadata(&old).is_ok_and(|m| m.is_dir()) {
        fs::remove_dir_all(&old)
    } else {
        fs::remove_file(&old)
    };
    removed.map_err(io(&old))
}

/// A directory written under a temporary name and renamed on [`AtomicDir::commit`];
/// dropped uncommitted, it is removed.
pub struct AtomicDir {
    tmp: PathBuf,
    dest: PathBuf,
    force: bool,
    owned: Owned<'static>,
    committed: bool,
}

impl AtomicDir {
    /// A directory that may replace an existing one only if that is `owned`.
    pub fn create_as(dest: &Path, force: bool, owned: Owned<'static>) -> Result<Self, OutputError> {
        clean_stale(dest);
        check_destination(dest, force, owned)?;
        create_parent(dest)?;
        let tmp = sibling(dest, "tmp");
        fs::create_dir(&tmp).map_err(io(&tmp))?;
        Ok(AtomicDir {
            tmp,
            dest: dest.to_path_buf(),
            force,
            owned,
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
        check_destination(&self.dest, self.force, self.owned)?;
        replace_with(&self.tmp, &self.dest)?;
        self.committed = true;
        Ok(self.dest.clone())
    }
}

impl Drop for AtomicDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_dir_all(&self.tmp);
        }
    }
}

/// A file written under a temporary name and renamed on [`AtomicFile::commit`].
pub struct AtomicFile {
    tmp: PathBuf,
    dest: PathBuf,
    force: bool,
    owned: Owned<'static>,
    committed: bool,
}

impl AtomicFile {
    /// A file that may replace an existing regular file.
    pub fn create(dest: &Path, force: bool) -> Result<(Self, fs::File), OutputError> {
        Self::create_as(dest, force, Owned::File)
    }

    pub fn create_as(
        dest: &Path,
        force: bool,
        owned: Owned<'static>,
    ) -> Result<(Self, fs::File), OutputError> {
        clean_stale(dest);
        check_destination(dest, force, owned)?;
        create_parent(dest)?;
        let tmp = sibling(dest, "tmp");
        let file = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(io(&tmp))?;
        Ok((
            AtomicFile {
                tmp,
                dest: dest.to_path_buf(),
                force,
                owned,
                committed: false,
            },
            file,
        ))
    }

    pub fn commit(mut self) -> Result<PathBuf, OutputError> {
        check_destination(&self.dest, self.force, self.owned)?;
        if self.force {
            fs::rename(&self.tmp, &self.dest).map_err(io(&self.dest))?;
        } else {
            // A hard link never replaces an existing file: no race between the check
            // above and this point can lose someone else's file.
            match fs::hard_link(&self.tmp, &self.dest) {
                Ok(()) => {
                    let _ = fs::remove_file(&self.tmp);
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    return Err(OutputError::Exists(self.dest.clone()));
                }
                // File systems without hard links: a checked rename.
                Err(_) => fs::rename(&self.tmp, &self.dest).map_err(io(&self.dest))?,
            }
        }
        self.committed = true;
        Ok(self.dest.clone())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `bytes` to `dest` as one [`AtomicFile`] that may replace a regular file:
/// temporary name, fsync, rename (parent directories are created; an existing `dest`
/// needs `force`).
pub fn write_file_atomic(dest: &Path, bytes: &[u8], force: bool) -> Result<(), OutputError> {
    write_file_atomic_as(dest, bytes, force, Owned::File)
}

/// [`write_file_atomic`] for a destination that may only replace an `owned` file.
pub fn write_file_atomic_as(
    dest: &Path,
    bytes: &[u8],
    force: bool,
    owned: Owned<'static>,
) -> Result<(), OutputError> {
    let (out, mut f) = AtomicFile::create_as(dest, force, owned)?;
    f.write_all(bytes)
        .and_then(|_| f.sync_all())
        .map_err(io(dest))?;
    drop(f);
    out.commit()?;
    Ok(())
}

/// Writes a directory of `(file name, contents)` files as one [`AtomicDir`]; an
/// existing `dir` is replaced (with `force`) only if it holds nothing but such files.
pub fn write_dir_atomic(
    dir: &Path,
    files: &[(&str, String)],
    names: &'static [&'static str],
    force: bool,
) -> Result<(), OutputError> {
    let out = AtomicDir::create_as(dir, force, Owned::DirOf(names))?;
    for (name, text) in files {
        let p = out.path().join(name);
        let mut f = fs::File::create(&p).map_err(io(&p))?;
        f.write_all(text.as_bytes())
            .and_then(|()| f.sync_all())
            .map_err(io(&p))?;
    }
    out.commit()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Directories the tests own carry a marker file (the toolchain's datasets are
    /// recognised by their meta.json in the same way).
    fn is_ours(dir: &Path) -> bool {
        dir.join("OURS").is_file()
    }
    const OURS: Owned<'static> = Owned::DirWhere(is_ours, "a test output (with OURS)");

    fn dataset(dir: &Path) {
        fs::create_dir_all(dir).unwrap();
        fs::write(dir.join("OURS"), "").unwrap();
    }

    #[test]
    fn force_replaces_our_directory_but_never_a_foreign_one() {
        let t = tempfile::tempdir().unwrap();
        let foreign = t.path().join("thesis");
        fs::create_dir(&foreign).unwrap();
        fs::write(foreign.join("thesis.txt"), "years of work").unwrap();
        let err = AtomicDir::create_as(&foreign, true, OURS).err().unwrap();
        assert!(matches!(err, OutputError::NotOurs { .. }), "{err}");
        assert!(err.to_string().contains("thesis"), "{err}");
        assert_eq!(
            fs::read_to_string(foreign.join("thesis.txt")).unwrap(),
            "years of work"
        );

        let ours = t.path().join("d");
        dataset(&ours);
        assert!(matches!(
            AtomicDir::create_as(&ours, false, OURS),
            Err(OutputError::Exists(_))
        ));
        let out = AtomicDir::create_as(&ours, true, OURS).unwrap();
        dataset(out.path());
        fs::write(out.path().join("new"), "x").unwrap();
        out.commit().unwrap();
        assert!(ours.join("new").exists());
        // Nothing left beside it.
        let left: Vec<_> = fs::read_dir(t.path())
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        assert_eq!(left.len(), 2, "{left:?}");
    }

    #[test]
    fn files_replace_only_regular_files_and_magic_files_only_their_own() {
        let t = tempfile::tempdir().unwrap();
        let dir = t.path().join("dir.txt");
        fs::create_dir(&dir).unwrap();
        let err = write_file_atomic(&dir, b"x", true).unwrap_err();
        assert!(matches!(err, OutputError::NotOurs { .. }), "{err}");
        assert!(dir.is_dir());

        let model = t.path().join("m.tndm");
        fs::write(&model, b"not a model").unwrap();
        let owned = Owned::FileWithMagic(b"TNDM", "a tandem model file");
        let err = write_file_atomic_as(&model, b"TNDMnew", true, owned).unwrap_err();
        assert!(err.to_string().contains("a tandem model file"), "{err}");
        fs::write(&model, b"TNDMold").unwrap();
        write_file_atomic_as(&model, b"TNDMnew", true, owned).unwrap();
        assert_eq!(fs::read(&model).unwrap(), b"TNDMnew");
        #[cfg(unix)]
        {
            // A device node is never a regular file.
            let err = write_file_atomic(Path::new("/dev/null"), b"x", true).unwrap_err();
            assert!(matches!(err, OutputError::NotOurs { .. }), "{err}");
        }
    }

    #[test]
    fn export_directories_are_replaced_only_with_their_own_files() {
        let t = tempfile::tempdir().unwrap();
        let d = t.path().join("ws");
        const NAMES: &[&str] = &["prior.txt", "mu.txt"];
        let files = [
            ("prior.txt", "1\n".to_string()),
            ("mu.txt", "0\n".to_string()),
        ];
        write_dir_atomic(&d, &files, NAMES, false).unwrap();
        assert!(write_dir_atomic(&d, &files, NAMES, false).is_err());
        write_dir_atomic(&d, &files, NAMES, true).unwrap();
        fs::write(d.join("paper.tex"), "mine").unwrap();
        let err = write_dir_atomic(&d, &files, NAMES, true).unwrap_err();
        assert!(matches!(err, OutputError::NotOurs { .. }), "{err}");
        assert!(d.join("paper.tex").exists());
    }

    #[test]
    fn stale_temporaries_of_dead_processes_are_cleaned_and_an_old_output_restored() {
        let t = tempfile::tempdir().unwrap();
        let dest = t.path().join("d");
        // A PID that cannot exist (above the kernel's pid_max limit of 2^22).
        let dead = 4_194_304 + 17;
        let stale = t.path().join(format!(".d.tmp-{dead}-0"));
        dataset(&stale);
        let aside = t.path().join(format!(".d.old-{dead}-3"));
        dataset(&aside);
        fs::write(aside.join("marker"), "old").unwrap();
        let live = t.path().join(format!(".d.tmp-{}-99", std::process::id()));
        fs::create_dir(&live).unwrap();
        // The interrupted swap left no `d`: the old output comes back, then it is ours
        // to replace with --force.
        let out = AtomicDir::create_as(&dest, true, OURS);
        assert!(!stale.exists());
        assert!(live.exists(), "a live process' temporary is left alone");
        assert!(dest.join("marker").exists(), "old output restored");
        drop(out);
    }

    #[test]
    fn commit_swaps_so_one_output_always_exists() {
        let t = tempfile::tempdir().unwrap();
        let dest = t.path().join("d");
        dataset(&dest);
        fs::write(dest.join("v"), "1").unwrap();
        let out = AtomicDir::create_as(&dest, true, OURS).unwrap();
        dataset(out.path());
        fs::write(out.path().join("v"), "2").unwrap();
        out.commit().unwrap();
        assert_eq!(fs::read_to_string(dest.join("v")).unwrap(), "2");
        let left: Vec<_> = fs::read_dir(t.path()).unwrap().flatten().collect();
        assert_eq!(left.len(), 1);
    }
}
