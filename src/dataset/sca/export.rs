//! Export of a dataset as text for other tools: CSV with a header, or SVM-light.

use std::io::Write;
use std::path::{Path, PathBuf};

use super::super::npy::{decode_f64, Dtype};
use super::super::output::AtomicFile;
use super::error::{io, DatasetError};
use super::read::ScaDataset;

/// Text formats for other tools.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExportFormat {
    /// Header row of feature names then `label`; one row per pair.
    Csv,
    /// SVM-light / libsvm: `+1 1:x 2:y ...` (1-based feature indices).
    SvmLight,
}

/// Writes the dataset as CSV or SVM-light text.
pub fn export(
    ds: &ScaDataset,
    format: ExportFormat,
    dest: &Path,
    force: bool,
) -> Result<PathBuf, DatasetError> {
    let (out, file) = AtomicFile::create(dest, force)?;
    let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
    let labels = ds.labels()?;
    let mut r = ds.features_reader()?;
    let mut buf = vec![0u8; r.row_len()];
    let mut row = Vec::with_capacity(ds.meta.feature_dim());
    let werr = io(dest);
    let mut line = String::with_capacity(1024);
    if format == ExportFormat::Csv {
        line.push_str(&ds.meta.feature_names.join(","));
        line.push_str(",label\n");
    }
    for l in labels {
        r.next_raw(&mut buf)?;
        row.clear();
        decode_f64(Dtype::F32, &buf, &mut row);
        use std::fmt::Write as _;
        match format {
            ExportFormat::Csv => {
                for v in &row {
                    let _ = write!(line, "{},", *v as f32);
                }
                let _ = writeln!(line, "{l}");
            }
            ExportFormat::SvmLight => {
                line.push_str(if l > 0 { "+1" } else { "-1" });
                for (k, v) in row.iter().enumerate() {
                    let _ = write!(line, " {}:{}", k + 1, *v as f32);
                }
                line.push('\n');
            }
        }
        if line.len() > 1 << 16 {
            w.write_all(line.as_bytes()).map_err(io(dest))?;
            line.clear();
        }
    }
    w.write_all(line.as_bytes()).map_err(io(dest))?;
    let file = w.into_inner().map_err(|e| DatasetError::Io {
        path: dest.to_path_buf(),
        source: e.into_error(),
    })?;
    file.sync_all().map_err(werr)?;
    Ok(out.commit()?)
}
