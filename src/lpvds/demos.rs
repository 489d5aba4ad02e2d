//! Demonstrations: reading them from CSV files, validating them, and preparing them for
//! a fit (Savitzky-Golay derivatives where they are missing, target estimation, shift of
//! the target to the origin).
//!
//! File format: one demonstration per file, a header row naming the columns `t` (or
//! `time`), `x1..xd`, optionally `v1..vd` and `a1..ad`, in any order, comma separated;
//! any length and sampling rate (the filter uses the actual time stamps). Blank lines
//! and lines starting with `#` are skipped.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use ndarray::{s, Array2, ArrayView2};

use super::error::LpvDsError;
use super::savgol::SavitzkyGolay;

/// One demonstration as read: absolute positions, optional measured derivatives.
#[derive(Debug, Clone, PartialEq)]
pub struct Demonstration {
    /// Where it came from (file path, or a label for in-memory data); used in errors.
    pub source: PathBuf,
    /// Strictly increasing time stamps (s).
    pub time: Vec<f64>,
    /// `n x d` positions.
    pub position: Array2<f64>,
    /// `n x d` velocities, if recorded.
    pub velocity: Option<Array2<f64>>,
    /// `n x d` accelerations, if recorded.
    pub acceleration: Option<Array2<f64>>,
}

impl Demonstration {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Dimension d of the positions.
    pub fn dim(&self) -> usize {
        self.position.ncols()
    }

    /// Checks shapes, finiteness and monotonic time. Errors name the row as the line it
    /// has (or would have) in a CSV file: row `i` is line `i + 2`.
    pub fn validate(&self) -> Result<(), LpvDsError> {
        let n = self.time.len();
        let d = self.dim();
        let shape_err = |message: String| LpvDsError::Shape {
            file: self.source.clone(),
            message,
        };
        if n == 0 {
            return Err(shape_err("no samples".into()));
        }
        if d == 0 {
            return Err(shape_err("no position columns".into()));
        }
        let blocks = [
            ("x", Some(&self.position)),
            ("v", self.velocity.as_ref()),
            ("a", self.acceleration.as_ref()),
        ];
        for (prefix, block) in blocks {
            if let Some(m) = block {
                if m.nrows() != n || m.ncols() != d {
                    return Err(shape_err(format!(
                        "{prefix} block is {} x {}, expected {n} x {d}",
                        m.nrows(),
                        m.ncols()
                    )));
                }
            }
        }
        for (i, &t) in self.time.iter().enumerate() {
            if !t.is_finite() {
                return Err(self.non_finite(i, 1, "t", t));
            }
            if i > 0 && t <= self.time[i - 1] {
                return Err(LpvDsError::NonMonotonicTime {
                    file: self.source.clone(),
                    line: i + 2,
                    time: t,
                    previous: self.time[i - 1],
                });
            }
        }
        let mut column = 2;
        for (prefix, block) in blocks {
            let Some(m) = block else { continue };
            for c in 0..d {
                if let Some((i, &v)) = m.column(c).iter().enumerate().find(|(_, v)| !v.is_finite())
                {
                    return Err(self.non_finite(i, column, &format!("{prefix}{}", c + 1), v));
                }
                column += 1;
            }
        }
        Ok(())
    }

    fn non_finite(&self, row: usize, column: usize, name: &str, value: f64) -> LpvDsError {
        LpvDsError::NonFinite {
            file: self.source.clone(),
            line: row + 2,
            column,
            name: name.to_string(),
            value,
        }
    }
}

/// Which quantity a CSV column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ColumnKind {
    Time,
    Position(usize),
    Velocity(usize),
    Acceleration(usize),
}

fn parse_header(
    file: &Path,
    header: &str,
) -> Result<(Vec<ColumnKind>, usize, bool, bool), LpvDsError> {
    let err = |message: String| LpvDsError::Header {
        file: file.to_path_buf(),
        message,
    };
    let mut kinds = Vec::new();
    for name in header.split(',') {
        let name = name.trim().trim_matches('"').to_ascii_lowercase();
        let kind = if name == "t" || name == "time" {
            ColumnKind::Time
        } else {
            let (prefix, index) = name.split_at(name.len().min(1));
            let index: usize = index.parse().ok().filter(|&i| i >= 1).ok_or_else(|| {
                err(format!(
                    "unknown column {name:?} (expected t, x1..xd, v1..vd, a1..ad)"
                ))
            })?;
            match prefix {
                "x" => ColumnKind::Position(index - 1),
                "v" => ColumnKind::Velocity(index - 1),
                "a" => ColumnKind::Acceleration(index - 1),
                _ => {
                    return Err(err(format!(
                        "unknown column {name:?} (expected t, x1..xd, v1..vd, a1..ad)"
                    )))
                }
            }
        };
        if kinds.contains(&kind) {
            return Err(err(format!("duplicate column {name:?}")));
        }
        kinds.push(kind);
    }
    let count = |f: fn(&ColumnKind) -> bool| kinds.iter().filter(|k| f(k)).count();
    if count(|k| *k == ColumnKind::Time) != 1 {
        return Err(err("expected a time column t".into()));
    }
    let d = count(|k| matches!(k, ColumnKind::Position(_)));
    if d == 0 {
        return Err(err("expected position columns x1..xd".into()));
    }
    let nv = count(|k| matches!(k, ColumnKind::Velocity(_)));
    let na = count(|k| matches!(k, ColumnKind::Acceleration(_)));
    let in_range = kinds.iter().all(|k| match k {
        ColumnKind::Time => true,
        ColumnKind::Position(i) | ColumnKind::Velocity(i) | ColumnKind::Acceleration(i) => *i < d,
    });
    if !in_range || (nv != 0 && nv != d) || (na != 0 && na != d) {
        return Err(err(format!(
            "expected x1..x{d} and optionally all of v1..v{d} and a1..a{d}, got {nv} velocity and {na} acceleration columns"
        )));
    }
    Ok((kinds, d, nv == d, na == d))
}

/// Reads one demonstration CSV file and validates it.
pub fn read_demonstration(path: &Path) -> Result<Demonstration, LpvDsError> {
    let text = std::fs::read_to_string(path).map_err(|source| LpvDsError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse_demonstration(path, &text)
}

/// Parses the text of one demonstration file; `path` is used in errors only.
pub fn parse_demonstration(path: &Path, text: &str) -> Result<Demonstration, LpvDsError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let Some((_, header)) = lines.next() else {
        return Err(LpvDsError::Header {
            file: path.to_path_buf(),
            message: "empty file".into(),
        });
    };
    let (kinds, d, has_v, has_a) = parse_header(path, header)?;
    let mut time = Vec::new();
    let mut rows: [Vec<f64>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    let mut fields = vec![0.0; kinds.len()];
    for (line, content) in lines {
        let mut got = 0;
        for (column, field) in content.split(',').enumerate() {
            got += 1;
            if column >= kinds.len() {
                continue;
            }
            let field = field.trim();
            fields[column] = field.parse::<f64>().map_err(|_| LpvDsError::Parse {
                file: path.to_path_buf(),
                line,
                column: column + 1,
                text: field.to_string(),
            })?;
        }
        if got != kinds.len() {
            return Err(LpvDsError::RowLength {
                file: path.to_path_buf(),
                line,
                expected: kinds.len(),
                got,
            });
        }
        let base = time.len() * d;
        for r in rows.iter_mut() {
            r.resize(base + d, 0.0);
        }
        for (column, (&kind, &value)) in kinds.iter().zip(&fields).enumerate() {
            if !value.is_finite() {
                return Err(LpvDsError::NonFinite {
                    file: path.to_path_buf(),
                    line,
                    column: column + 1,
                    name: header
                        .split(',')
                        .nth(column)
                        .unwrap_or("?")
                        .trim()
                        .to_string(),
                    value,
                });
            }
            match kind {
                ColumnKind::Time => time.push(value),
                ColumnKind::Position(i) => rows[0][base + i] = value,
                ColumnKind::Velocity(i) => rows[1][base + i] = value,
                ColumnKind::Acceleration(i) => rows[2][base + i] = value,
            }
        }
    }
    let n = time.len();
    let [xs, vs, as_] = rows;
    let to_array = |v: Vec<f64>| {
        Array2::from_shape_vec((n, d), v).map_err(|e| LpvDsError::Shape {
            file: path.to_path_buf(),
            message: e.to_string(),
        })
    };
    let demo = Demonstration {
        source: path.to_path_buf(),
        time,
        position: to_array(xs)?,
        velocity: if has_v { Some(to_array(vs)?) } else { None },
        acceleration: if has_a { Some(to_array(as_)?) } else { None },
    };
    demo.validate()?;
    Ok(demo)
}

/// Reads every `*.csv` file of `dir` (sorted by file name) and checks that all have the
/// same dimension.
pub fn load_demonstrations(dir: &Path) -> Result<Vec<Demonstration>, LpvDsError> {
    let io_err = |source| LpvDsError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut files: Vec<PathBuf> = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io_err)? {
        let path = entry.map_err(io_err)?.path();
        if path.is_file()
            && path
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
        {
            files.push(path);
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(LpvDsError::EmptyDirectory {
            dir: dir.to_path_buf(),
        });
    }
    let demos = files
        .iter()
        .map(|f| read_demonstration(f))
        .collect::<Result<Vec<_>, _>>()?;
    check_same_dimension(&demos)?;
    Ok(demos)
}

fn check_same_dimension(demos: &[Demonstration]) -> Result<(), LpvDsError> {
    let Some(first) = demos.first() else {
        return Err(LpvDsError::NoDemonstrations);
    };
    for demo in &demos[1..] {
        if demo.dim() != first.dim() {
            return Err(LpvDsError::DimensionMismatch {
                file: demo.source.clone(),
                expected: first.dim(),
                got: demo.dim(),
                reference: first.source.clone(),
            });
        }
    }
    Ok(())
}

/// Writes a demonstration as CSV (`t, x1..xd[, v..][, a..]`) with `decimals` digits
/// after the point.
pub fn write_demonstration_csv(
    demo: &Demonstration,
    path: &Path,
    decimals: usize,
) -> Result<(), LpvDsError> {
    let d = demo.dim();
    let mut text = String::from("t");
    let blocks: Vec<(&str, &Array2<f64>)> = [
        Some(("x", &demo.position)),
        demo.velocity.as_ref().map(|v| ("v", v)),
        demo.acceleration.as_ref().map(|a| ("a", a)),
    ]
    .into_iter()
    .flatten()
    .collect();
    for (prefix, _) in &blocks {
        for c in 1..=d {
            let _ = write!(text, ",{prefix}{c}");
        }
    }
    text.push('\n');
    for (i, t) in demo.time.iter().enumerate() {
        let _ = write!(text, "{}", format_fixed(*t, decimals));
        for (_, m) in &blocks {
            for c in 0..d {
                let _ = write!(text, ",{}", format_fixed(m[[i, c]], decimals));
            }
        }
        text.push('\n');
    }
    std::fs::write(path, text).map_err(|source| LpvDsError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Fixed-point text without a negative zero (so regenerated files compare equal).
fn format_fixed(value: f64, decimals: usize) -> String {
    let s = format!("{value:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// A demonstration ready for regression: positions relative to the target and
/// velocities / accelerations (measured or Savitzky-Golay estimates).
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedDemonstration {
    pub source: PathBuf,
    pub time: Vec<f64>,
    /// `n x d`, `x - x*`.
    pub position: Array2<f64>,
    /// `n x d`.
    pub velocity: Array2<f64>,
    /// `n x d`.
    pub acceleration: Array2<f64>,
}

/// All demonstrations of a fit, sharing one target.
#[derive(Debug, Clone, PartialEq)]
pub struct PreparedDemonstrations {
    /// The attractor x* in the files' coordinates.
    pub target: Vec<f64>,
    /// Dimension d.
    pub dim: usize,
    pub demos: Vec<PreparedDemonstration>,
}

impl PreparedDemonstrations {
    /// Total number of samples.
    pub fn n_samples(&self) -> usize {
        self.demos.iter().map(|d| d.time.len()).sum()
    }

    /// Stacks one block of every demonstration (`n_total x d`).
    pub fn stack(
        &self,
        pick: impl Fn(&PreparedDemonstration) -> ArrayView2<'_, f64>,
    ) -> Array2<f64> {
        let mut out = Array2::zeros((self.n_samples(), self.dim));
        let mut row = 0;
        for demo in &self.demos {
            let block = pick(demo);
            out.slice_mut(s![row..row + block.nrows(), ..])
                .assign(&block);
            row += block.nrows();
        }
        out
    }
}

/// Validates `demos`, fills missing derivatives with `filter` (velocity from positions;
/// acceleration from velocities when recorded, else from positions; positions are
/// smoothed only when they are differentiated), sets the target (given, or the mean of
/// the final positions) and shifts it to the origin.
///
/// Positions that are differentiated are also replaced by their smoothed values, so the
/// regression sees states and derivatives from the same local polynomials.
pub fn prepare_demonstrations(
    demos: &[Demonstration],
    filter: &SavitzkyGolay,
    target: Option<&[f64]>,
) -> Result<PreparedDemonstrations, LpvDsError> {
    check_same_dimension(demos)?;
    let d = demos[0].dim();
    for demo in demos {
        demo.validate()?;
    }
    let target: Vec<f64> = match target {
        Some(t) if t.len() != d => {
            return Err(LpvDsError::InvalidParameter {
                name: "target",
                expected: "one coordinate per position column",
                got: format!("{} coordinates for dimension {d}", t.len()),
            })
        }
        Some(t) => t.to_vec(),
        None => (0..d)
            .map(|c| {
                demos
                    .iter()
                    .map(|demo| demo.position[[demo.len() - 1, c]])
                    .sum::<f64>()
                    / demos.len() as f64
            })
            .collect(),
    };
    let mut prepared = Vec::with_capacity(demos.len());
    for demo in demos {
        let needs_filter = demo.velocity.is_none() || demo.acceleration.is_none();
        if needs_filter && demo.len() < filter.window() {
            return Err(LpvDsError::TooFewSamples {
                file: demo.source.clone(),
                samples: demo.len(),
                window: filter.window(),
            });
        }
        let too_few = || LpvDsError::TooFewSamples {
            file: demo.source.clone(),
            samples: demo.len(),
            window: filter.window(),
        };
        let sg = |values: ArrayView2<f64>, deriv: usize| {
            filter.apply(&demo.time, values, deriv).ok_or_else(too_few)
        };
        let mut position = demo.position.clone();
        let velocity = match &demo.velocity {
            Some(v) => v.clone(),
            None => {
                position = sg(demo.position.view(), 0)?;
                sg(demo.position.view(), 1)?
            }
        };
        let acceleration = match (&demo.acceleration, &demo.velocity) {
            (Some(a), _) => a.clone(),
            (None, Some(v)) => sg(v.view(), 1)?,
            (None, None) if filter.order() >= 2 => sg(demo.position.view(), 2)?,
            (None, None) => sg(velocity.view(), 1)?,
        };
        for mut row in position.rows_mut() {
            for (x, t) in row.iter_mut().zip(&target) {
                *x -= t;
            }
        }
        prepared.push(PreparedDemonstration {
            source: demo.source.clone(),
            time: demo.time.clone(),
            position,
            velocity,
            acceleration,
        });
    }
    Ok(PreparedDemonstrations {
        target,
        dim: d,
        demos: prepared,
    })
}
