//! Shared plumbing of the text exports: the number format, a whitespace tokenizer that
//! remembers line numbers, and atomic (temporary file + rename) writes of files and
//! directories that refuse to overwrite unless forced.

use std::fmt::Write as _;
use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::error::{ModelError, ValidationError};

/// Appends `x` in the text exports' number format: the shortest decimal string that
/// parses back to exactly `x` (so `strtod` / C++ `>>` recover every bit), written
/// without an exponent when `1e-5 <= |x| < 1e16` (e.g. `0.25`, `-3`, `1234.5`) and in
/// Rust's `{:e}` form otherwise (`1.5e-7`, `-2e20`). Zero is `0` (or `-0`).
/// The caller checks finiteness.
pub fn write_number(out: &mut String, x: f64) {
    let a = x.abs();
    // Writing into a String cannot fail.
    if a == 0.0 || (1e-5..1e16).contains(&a) {
        let _ = write!(out, "{x}");
    } else {
        let _ = write!(out, "{x:e}");
    }
}

/// [`write_number`] into a new string.
pub fn format_number(x: f64) -> String {
    let mut s = String::new();
    write_number(&mut s, x);
    s
}

/// Fails on the first NaN or infinity of `values`, naming `field` and the index.
pub(crate) fn check_finite(field: &str, values: &[f64]) -> Result<(), ValidationError> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(ValidationError::new(
            format!("{field}[{i}]"),
            format!("expected a finite number, got {}", values[i]),
        )),
        None => Ok(()),
    }
}

/// Whitespace-separated tokens with their 1-based line numbers, as C++ `>>` sees them
/// (space, tab, CR, LF and form feed separate tokens).
pub(crate) struct Tokens<'a> {
    lines: std::iter::Enumerate<std::str::Split<'a, char>>,
    current: Option<(usize, std::str::SplitAsciiWhitespace<'a>)>,
    /// Line of the last token returned (or the last line once exhausted).
    pub line: usize,
}

impl<'a> Tokens<'a> {
    pub(crate) fn new(text: &'a str) -> Self {
        Tokens {
            lines: text.split('\n').enumerate(),
            current: None,
            line: 1,
        }
    }
}

impl<'a> Iterator for Tokens<'a> {
    type Item = (usize, &'a str);

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some((line, words)) = &mut self.current {
                if let Some(w) = words.next() {
                    self.line = *line;
                    return Some((*line, w));
                }
            }
            let (i, l) = self.lines.next()?;
            self.line = i + 1;
            self.current = Some((i + 1, l.split_ascii_whitespace()));
        }
    }
}

/// Parses one finite floating-point number (what C++ `>>` into a `double` accepts,
/// minus `inf` / `nan`, which no model may contain).
pub(crate) fn parse_finite(token: &str) -> Result<f64, String> {
    match token.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("{token:?} is not a finite number")),
        Err(_) => Err(format!("{token:?} is not a number")),
    }
}

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// A name beside `path` (same directory, so that the final rename stays on one file
/// system) that no other writer in this or another process picks.
fn sibling(path: &Path, tag: &str) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into());
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(format!(".{name}.{tag}-{}-{n}", std::process::id()))
}

fn exists(path: &Path) -> bool {
    fs::symlink_metadata(path).is_ok()
}

/// Writes `bytes` to `path` through a temporary file in the same directory that is
/// synced and renamed into place, so a reader sees the old file or the whole new one.
/// Refuses an existing `path` unless `force`.
pub(crate) fn write_file_atomic(path: &Path, bytes: &[u8], force: bool) -> Result<(), ModelError> {
    if !force && exists(path) {
        return Err(ModelError::Exists { path: path.into() });
    }
    create_parent(path)?;
    let tmp = sibling(path, "tmp");
    let result = (|| {
        let mut f = fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(|e| ModelError::io(&tmp, "create a temporary file", e))?;
        f.write_all(bytes)
            .and_then(|()| f.sync_all())
            .map_err(|e| ModelError::io(&tmp, "write", e))?;
        drop(f);
        if force {
            fs::rename(&tmp, path).map_err(|e| ModelError::io(path, "rename into place", e))
        } else {
            // A hard link never replaces an existing file: no race between the check
            // above and this point can lose someone else's file.
            match fs::hard_link(&tmp, path) {
                Ok(()) => {
                    let _ = fs::remove_file(&tmp);
                    Ok(())
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    Err(ModelError::Exists { path: path.into() })
                }
                // File systems without hard links: fall back to a checked rename.
                Err(_) if !exists(path) => {
                    fs::rename(&tmp, path).map_err(|e| ModelError::io(path, "rename into place", e))
                }
                Err(e) => Err(ModelError::io(path, "link into place", e)),
            }
        }
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Creates the directories above an output path, as users expect of `-o a/b/c`.
fn create_parent(path: &Path) -> Result<(), ModelError> {
    match path.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(parent) => {
            fs::create_dir_all(parent).map_err(|e| ModelError::io(parent, "create a directory", e))
        }
        None => Ok(()),
    }
}

/// Writes a directory of `(file name, contents)` atomically: the files go to a temporary
/// directory beside `dir`, which is renamed to `dir` at the end. With `force` an
/// existing `dir` is moved aside first and removed after the rename.
pub(crate) fn write_dir_atomic(
    dir: &Path,
    files: &[(&str, String)],
    force: bool,
) -> Result<(), ModelError> {
    let old_exists = exists(dir);
    if old_exists && !force {
        return Err(ModelError::Exists { path: dir.into() });
    }
    if old_exists && !dir.is_dir() {
        return Err(ModelError::Export {
            path: dir.into(),
            message: "exists and is not a directory".into(),
        });
    }
    create_parent(dir)?;
    let tmp = sibling(dir, "tmp");
    let result = (|| {
        fs::create_dir(&tmp).map_err(|e| ModelError::io(&tmp, "create a directory", e))?;
        for (name, text) in files {
            let p = tmp.join(name);
            let mut f = fs::File::create(&p).map_err(|e| ModelError::io(&p, "create", e))?;
            f.write_all(text.as_bytes())
                .and_then(|()| f.sync_all())
                .map_err(|e| ModelError::io(&p, "write", e))?;
        }
        if old_exists {
            let aside = sibling(dir, "old");
            fs::rename(dir, &aside).map_err(|e| ModelError::io(dir, "move aside", e))?;
            if let Err(e) = fs::rename(&tmp, dir) {
                let _ = fs::rename(&aside, dir);
                return Err(ModelError::io(dir, "rename into place", e));
            }
            let _ = fs::remove_dir_all(&aside);
            Ok(())
        } else {
            fs::rename(&tmp, dir).map_err(|e| ModelError::io(dir, "rename into place", e))
        }
    })();
    if result.is_err() {
        let _ = fs::remove_dir_all(&tmp);
    }
    result
}

/// Reads a whole text file, naming it on failure.
pub(crate) fn read_text(path: &Path) -> Result<String, ModelError> {
    let bytes = fs::read(path).map_err(|e| ModelError::io(path, "read", e))?;
    String::from_utf8(bytes).map_err(|e| {
        let upto = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let line = upto.iter().filter(|&&b| b == b'\n').count() + 1;
        ModelError::syntax(path, line, "not UTF-8 text")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_round_trip_and_read_as_expected() {
        for (x, s) in [
            (0.0, "0"),
            (1.5, "1.5"),
            (-3e-5, "-0.00003"),
            (2.0, "2"),
            (1e-7, "1e-7"),
            (-2.5e20, "-2.5e20"),
            (0.1, "0.1"),
        ] {
            assert_eq!(format_number(x), s);
        }
        for x in [
            std::f64::consts::PI,
            1.0 / 3.0,
            5e-324,
            f64::MAX,
            -1e-5,
            9.99e15,
        ] {
            assert_eq!(format_number(x).parse::<f64>().unwrap(), x);
        }
    }

    #[test]
    fn tokens_carry_lines() {
        let t: Vec<_> = Tokens::new("1 2\n\n 3\t4\n").collect();
        assert_eq!(t, vec![(1, "1"), (1, "2"), (3, "3"), (3, "4")]);
    }
}
