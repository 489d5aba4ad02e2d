//! Shared plumbing of the text exports: the number format, a whitespace tokenizer that
//! remembers line numbers, and atomic (temporary file + rename) writes of files and
//! directories that refuse to overwrite unless forced.

use std::fmt::Write as _;
use std::fs;
use std::path::Path;

use crate::dataset::output;

use super::error::ModelError;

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

/// Writes `bytes` to `path` atomically (temporary file, fsync, rename), refusing an
/// existing `path` unless `force`, and refusing anything but a regular file even then.
pub(crate) fn write_file_atomic(path: &Path, bytes: &[u8], force: bool) -> Result<(), ModelError> {
    Ok(output::write_file_atomic(path, bytes, force)?)
}

/// Writes a directory of `(file name, contents)` atomically (a temporary directory
/// renamed into place); an existing `dir` is replaced (with `force`) only when it holds
/// nothing but files named in `names`.
pub(crate) fn write_dir_atomic(
    dir: &Path,
    files: &[(&str, String)],
    names: &'static [&'static str],
    force: bool,
) -> Result<(), ModelError> {
    Ok(output::write_dir_atomic(dir, files, names, force)?)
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
