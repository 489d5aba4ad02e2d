//! Report sections: one per evaluated model (a heading, a markdown table, a one-line
//! verdict, its SVG plots), and their assembly into one document with the overall
//! verdict at the top. `tandem eval` writes one section; `tandem run` stitches the
//! sections of everything it trained.
//!
//! ```
//! use tandem::report::{assemble, Section, Verdict};
//! let ok = Section::new(
//!     "Workspace GMM `left`",
//!     Verdict::pass(),
//!     "| metric | value |\n|---|---|\n| K | 6 |\n",
//! );
//! let bad = Section::new(
//!     "LPV-DS `ds`",
//!     Verdict::from_failures(vec!["RMSE 0.2 is above the maximum 0.1 (by 0.1)".into()]),
//!     "| metric | value |\n|---|---|\n| RMSE | 0.2 |\n",
//! )
//! .with_plot("reproductions.svg", "<svg xmlns=\"http://www.w3.org/2000/svg\"/>");
//! let doc = assemble("tandem run", &[ok, bad]);
//! assert!(doc.starts_with("# tandem run\n\n**FAIL**: 1 of 2 sections failed"));
//! assert!(doc.contains("\n## Workspace GMM `left`\n") && doc.contains("\n## LPV-DS `ds`\n"));
//! assert!(doc.contains("**FAIL**: RMSE 0.2 is above the maximum 0.1 (by 0.1).\n"));
//! ```

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::dataset::{write_file_atomic, OutputError};

/// Whether every gate of a section held, and one sentence per failed gate.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Verdict {
    pub passed: bool,
    /// One sentence per failed gate, with the margin.
    pub failures: Vec<String>,
}

impl Verdict {
    pub fn pass() -> Self {
        Verdict {
            passed: true,
            failures: Vec::new(),
        }
    }

    /// Passed exactly when `failures` is empty.
    pub fn from_failures(failures: Vec<String>) -> Self {
        Verdict {
            passed: failures.is_empty(),
            failures,
        }
    }

    /// The failure of a rate gate when `rate` (a fraction) is NaN or below `min`, in
    /// percent with its margin; the one wording of every minimum-rate gate.
    pub(crate) fn rate_below(what: &str, rate: f64, min: Option<f64>) -> Option<String> {
        let min = min?;
        (rate.is_nan() || rate < min).then(|| {
            format!(
                "{what} {:.4}% is below the minimum {:.4}% (by {:.4} points)",
                100.0 * rate,
                100.0 * min,
                100.0 * (min - rate)
            )
        })
    }

    /// The failure of a rate gate when `rate` is NaN (nothing to judge by) or above
    /// `max`, worded like [`Verdict::rate_below`].
    pub(crate) fn rate_above(what: &str, rate: f64, max: Option<f64>) -> Option<String> {
        let max = max?;
        (rate.is_nan() || rate > max).then(|| {
            format!(
                "{what} {:.4}% is above the maximum {:.4}% (by {:.4} points)",
                100.0 * rate,
                100.0 * max,
                100.0 * (rate - max)
            )
        })
    }

    /// The bold one-line verdict of a section (without a newline).
    pub fn line(&self) -> String {
        if self.passed {
            "**PASS**: every gate holds.".into()
        } else {
            format!("**FAIL**: {}.", self.failures.join("; "))
        }
    }
}

/// One model's part of a report.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// Heading text (markdown, without the `#`s).
    pub title: String,
    pub verdict: Verdict,
    /// The table (and any notes) between the heading and the verdict line.
    pub body_markdown: String,
    /// `(file name, SVG text)` of the section's plots.
    pub plots: Vec<(String, String)>,
}

impl Section {
    pub fn new(
        title: impl Into<String>,
        verdict: Verdict,
        body_markdown: impl Into<String>,
    ) -> Self {
        Section {
            title: title.into(),
            verdict,
            body_markdown: body_markdown.into(),
            plots: Vec::new(),
        }
    }

    pub fn with_plot(mut self, file_name: impl Into<String>, svg: impl Into<String>) -> Self {
        self.plots.push((file_name.into(), svg.into()));
        self
    }

    /// The section as markdown under a heading of `level` `#`s (2 in an assembled
    /// report; `tandem eval` writes level 3, so a CI job summary can hold several under
    /// its own title): heading, body, verdict line.
    pub fn to_markdown(&self, level: usize) -> String {
        self.to_markdown_linked(level, &|_| None)
    }

    /// [`Section::to_markdown`] with an image, before the verdict, for every plot
    /// `link` gives a path for.
    pub fn to_markdown_linked(
        &self,
        level: usize,
        link: &dyn Fn(&str) -> Option<String>,
    ) -> String {
        let mut s = format!("{} {}\n\n", "#".repeat(level.max(1)), self.title);
        s.push_str(&self.body_markdown);
        if !self.body_markdown.is_empty() && !self.body_markdown.ends_with("\n\n") {
            s.push_str(if self.body_markdown.ends_with('\n') {
                "\n"
            } else {
                "\n\n"
            });
        }
        let links: Vec<String> = self
            .plots
            .iter()
            .filter_map(|(name, _)| link(name).map(|p| format!("![{name}]({p})")))
            .collect();
        if !links.is_empty() {
            s.push_str(&links.join("\n"));
            s.push_str("\n\n");
        }
        s.push_str(&self.verdict.line());
        s.push('\n');
        s
    }

    /// A file-name-safe form of the title (lowercase ASCII letters, digits and `-`).
    pub fn slug(&self) -> String {
        let mut out = String::new();
        for c in self.title.chars() {
            if c.is_ascii_alphanumeric() {
                out.push(c.to_ascii_lowercase());
            } else if !out.is_empty() && !out.ends_with('-') {
                out.push('-');
            }
        }
        let out = out.trim_end_matches('-').to_string();
        if out.is_empty() {
            "section".into()
        } else {
            out
        }
    }
}

/// The overall verdict of several sections: passed when every section passed.
pub fn overall(sections: &[Section]) -> Verdict {
    Verdict::from_failures(
        sections
            .iter()
            .filter(|s| !s.verdict.passed)
            .map(|s| s.title.clone())
            .collect(),
    )
}

/// One markdown document: `# title`, the overall verdict (which sections failed), a
/// table of the sections' verdicts, then every section under a `##` heading.
pub fn assemble(title: &str, sections: &[Section]) -> String {
    assemble_with_links(title, sections, &|_, _| None)
}

/// [`assemble`], with a markdown image under each section for every plot `link`
/// returns a relative path for.
fn assemble_with_links(
    title: &str,
    sections: &[Section],
    link: &dyn Fn(&Section, &str) -> Option<String>,
) -> String {
    let v = overall(sections);
    let mut s = format!("# {title}\n\n");
    if sections.is_empty() {
        s.push_str("**PASS**: nothing to report.\n");
        return s;
    }
    if v.passed {
        s.push_str(&format!(
            "**PASS**: all {} sections pass.\n\n",
            sections.len()
        ));
    } else {
        s.push_str(&format!(
            "**FAIL**: {} of {} sections failed: {}.\n\n",
            v.failures.len(),
            sections.len(),
            v.failures.join("; ")
        ));
    }
    s.push_str("| section | verdict |\n|---|---|\n");
    for sec in sections {
        s.push_str(&format!(
            "| {} | {} |\n",
            sec.title.replace('|', "\\|"),
            if sec.verdict.passed { "pass" } else { "FAIL" }
        ));
    }
    for sec in sections {
        s.push('\n');
        s.push_str(&sec.to_markdown_linked(2, &|name| link(sec, name)));
    }
    s
}

/// The path of `target` as a markdown link written in a file in directory `from_dir`:
/// relative, with `/` separators, so it works wherever the two are viewed from
/// (GitHub, GitLab, a local viewer). Both are taken relative to the working directory
/// when they are not absolute.
pub fn relative_link(from_dir: &Path, target: &Path) -> String {
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let (from, to) = (abs(from_dir), abs(target));
    let (from, to): (Vec<_>, Vec<_>) = (from.components().collect(), to.components().collect());
    let common = from.iter().zip(&to).take_while(|(a, b)| a == b).count();
    let mut parts: Vec<String> = vec!["..".into(); from.len() - common];
    parts.extend(
        to[common..]
            .iter()
            .map(|c| c.as_os_str().to_string_lossy().into_owned()),
    );
    parts.join("/")
}

/// Writes [`assemble`]'s document to `dir/report.md`, linking every plot, and each
/// section's plots to `dir/plots/<section slug>/<file>` (atomically; existing files are
/// refused unless `force`). Returns the paths written, the report first.
pub fn write_report(
    dir: &Path,
    title: &str,
    sections: &[Section],
    force: bool,
) -> Result<Vec<PathBuf>, OutputError> {
    let slugs = unique_slugs(sections);
    let index = |sec: &Section| {
        sections
            .iter()
            .position(|s| std::ptr::eq(s, sec))
            .unwrap_or(0)
    };
    let text = assemble_with_links(title, sections, &|sec, name| {
        Some(format!("plots/{}/{name}", slugs[index(sec)]))
    });
    let mut written = vec![dir.join("report.md")];
    write_file_atomic(&written[0], text.as_bytes(), force)?;
    for (sec, slug) in sections.iter().zip(&slugs) {
        for (name, svg) in &sec.plots {
            let path = dir.join("plots").join(slug).join(name);
            write_file_atomic(&path, svg.as_bytes(), force)?;
            written.push(path);
        }
    }
    Ok(written)
}

/// Slugs made distinct by a `-2`, `-3`, ... suffix.
fn unique_slugs(sections: &[Section]) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for sec in sections {
        let base = sec.slug();
        let mut slug = base.clone();
        let mut n = 2;
        while out.contains(&slug) {
            slug = format!("{base}-{n}");
            n += 1;
        }
        out.push(slug);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section(title: &str, failures: Vec<String>) -> Section {
        Section::new(
            title,
            Verdict::from_failures(failures),
            "| a | b |\n|---|---|\n",
        )
    }

    #[test]
    fn overall_verdict_names_failed_sections() {
        let secs = [
            section("Boundary `b`", vec![]),
            section("LPV-DS `ds`", vec!["RMSE too high".into()]),
            section("Workspace `w`", vec!["x".into(), "y".into()]),
        ];
        let doc = assemble("run", &secs);
        let first = doc.lines().nth(2).unwrap();
        assert_eq!(
            first,
            "**FAIL**: 2 of 3 sections failed: LPV-DS `ds`; Workspace `w`."
        );
        assert!(doc.contains("| Boundary `b` | pass |\n| LPV-DS `ds` | FAIL |"));
        assert!(doc.contains("## Workspace `w`\n\n| a | b |\n|---|---|\n\n**FAIL**: x; y.\n"));
        let pass = assemble("run", &secs[..1]);
        assert!(pass.contains("**PASS**: all 1 sections pass."));
        assert!(assemble("run", &[]).contains("**PASS**: nothing to report."));
    }

    #[test]
    fn slugs_are_safe_and_unique() {
        let a = section("Self-collision boundary `m.tndm` on `d/x`", vec![]);
        assert_eq!(a.slug(), "self-collision-boundary-m-tndm-on-d-x");
        assert_eq!(section("***", vec![]).slug(), "section");
        let s = unique_slugs(&[a.clone(), a.clone(), a]);
        assert_eq!(s[1], format!("{}-2", s[0]));
        assert_eq!(s[2], format!("{}-3", s[0]));
    }

    #[test]
    fn write_report_links_and_writes_plots() {
        let dir = tempfile::tempdir().unwrap();
        let secs = [
            section("A", vec![]).with_plot("p.svg", "<svg/>"),
            section("A", vec![]).with_plot("p.svg", "<svg></svg>"),
        ];
        let written = write_report(dir.path(), "T", &secs, false).unwrap();
        assert_eq!(written.len(), 3);
        let md = std::fs::read_to_string(dir.path().join("report.md")).unwrap();
        assert!(md.contains("![p.svg](plots/a/p.svg)") && md.contains("![p.svg](plots/a-2/p.svg)"));
        assert_eq!(
            std::fs::read_to_string(dir.path().join("plots/a-2/p.svg")).unwrap(),
            "<svg></svg>"
        );
        assert!(write_report(dir.path(), "T", &secs, false).is_err());
        assert!(write_report(dir.path(), "T", &secs, true).is_ok());
    }
}
