//! The `tandem ...` command line equivalent to a job, for its `Display`: a run prints
//! each stage as the command a user can rerun by hand, and records it in the report.

use std::fmt::{self, Display};
use std::path::Path;

/// A command line assembled word by word (`tandem` first).
#[derive(Debug, Clone, Default)]
pub struct CommandLine {
    words: Vec<String>,
}

impl CommandLine {
    /// `tandem` followed by the subcommand words (`["train", "svm"]`).
    pub fn new(subcommand: &[&str]) -> Self {
        let mut words = vec!["tandem".to_string()];
        words.extend(subcommand.iter().map(|s| s.to_string()));
        CommandLine { words }
    }

    /// A positional argument.
    pub fn arg(mut self, value: impl Display) -> Self {
        self.words.push(value.to_string());
        self
    }

    /// A path argument.
    pub fn path(self, path: &Path) -> Self {
        let text = path.display().to_string();
        self.arg(text)
    }

    /// `flag value`.
    pub fn opt(mut self, flag: &str, value: impl Display) -> Self {
        self.words.push(flag.to_string());
        self.words.push(value.to_string());
        self
    }

    /// `flag value` when the value is set.
    pub fn opt_some<T: Display>(self, flag: &str, value: Option<T>) -> Self {
        match value {
            Some(v) => self.opt(flag, v),
            None => self,
        }
    }

    /// `flag path`.
    pub fn opt_path(self, flag: &str, path: &Path) -> Self {
        let text = path.display().to_string();
        self.opt(flag, text)
    }

    /// `flag path` when the path is set.
    pub fn opt_path_some(self, flag: &str, path: Option<&Path>) -> Self {
        match path {
            Some(p) => self.opt_path(flag, p),
            None => self,
        }
    }

    /// A switch, given when `on`.
    pub fn flag(mut self, flag: &str, on: bool) -> Self {
        if on {
            self.words.push(flag.to_string());
        }
        self
    }

    /// The words without `tandem`.
    pub fn args(&self) -> &[String] {
        &self.words[1..]
    }
}

impl Display for CommandLine {
    /// Words joined by spaces, as `tandem run` has always printed them (paths are not
    /// quoted: the run's own paths hold no spaces unless `--out` does).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.words.join(" "))
    }
}
