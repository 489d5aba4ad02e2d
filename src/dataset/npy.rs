//! NPY files (numpy's format, version 1.0), written as a stream whose row count is
//! patched into the header at the end, and read row by row.
//!
//! ndarray-npy writes whole arrays only; a dataset of 10^8 rows must be streamed, and
//! the format is a fixed header (magic, a Python dict literal padded to 64 bytes) in
//! front of raw little-endian C-order data, so tandem writes it directly.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use super::stream::StreamFile;

/// Element types tandem stores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dtype {
    F32,
    F64,
    I8,
    U64,
}

impl Dtype {
    pub fn descr(self) -> &'static str {
        match self {
            Dtype::F32 => "<f4",
            Dtype::F64 => "<f8",
            Dtype::I8 => "|i1",
            Dtype::U64 => "<u8",
        }
    }

    pub fn size(self) -> usize {
        match self {
            Dtype::F32 => 4,
            Dtype::F64 => 8,
            Dtype::I8 => 1,
            Dtype::U64 => 8,
        }
    }

    fn from_descr(d: &str) -> Option<Self> {
        match d {
            "<f4" => Some(Dtype::F32),
            "<f8" => Some(Dtype::F64),
            "|i1" | "<i1" => Some(Dtype::I8),
            "<u8" => Some(Dtype::U64),
            _ => None,
        }
    }
}

/// Errors reading or writing NPY files; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum NpyError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{}: not a supported NPY file: {message}", path.display())]
    Format { path: PathBuf, message: String },
    /// The data differ from what was written (the CRC-32 recorded beside the file).
    #[error("{}: data checksum mismatch (crc32 recorded {expected:08x}, computed {found:08x}): the file was modified or is corrupt", path.display())]
    Checksum {
        path: PathBuf,
        expected: u32,
        found: u32,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> NpyError + '_ {
    move |source| NpyError::Io {
        path: path.to_path_buf(),
        source,
    }
}

const MAGIC: &[u8] = b"\x93NUMPY\x01\x00";
/// Header bytes reserved so any row count fits when the header is patched.
const HEADER_LEN: usize = 128;

fn header(dtype: Dtype, rows: u64, cols: Option<usize>) -> Vec<u8> {
    let shape = match cols {
        Some(c) => format!("({rows}, {c})"),
        None => format!("({rows},)"),
    };
    let mut dict = format!(
        "{{'descr': '{}', 'fortran_order': False, 'shape': {shape}, }}",
        dtype.descr()
    );
    let total = MAGIC.len() + 2 + dict.len() + 1;
    let padded = total.max(HEADER_LEN).div_ceil(64) * 64;
    dict.push_str(&" ".repeat(padded - total));
    dict.push('\n');
    let mut out = MAGIC.to_vec();
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out
}

/// Streams rows of a 1-D (`cols = None`) or 2-D array into an NPY file.
pub struct NpyWriter {
    path: PathBuf,
    out: StreamFile,
    dtype: Dtype,
    cols: Option<usize>,
    rows: u64,
    /// CRC-32 of the data bytes (after the header), for the dataset's meta.json.
    crc: crc32fast::Hasher,
}

impl NpyWriter {
    pub fn create(path: &Path, dtype: Dtype, cols: Option<usize>) -> Result<Self, NpyError> {
        let mut out = StreamFile::create(path).map_err(io(path))?;
        out.write_all(&header(dtype, 0, cols)).map_err(io(path))?;
        Ok(NpyWriter {
            path: path.to_path_buf(),
            out,
            dtype,
            cols,
            rows: 0,
            crc: crc32fast::Hasher::new(),
        })
    }

    pub fn rows(&self) -> u64 {
        self.rows
    }

    fn row_bytes(&mut self, bytes: &[u8]) -> Result<(), NpyError> {
        self.crc.update(bytes);
        self.out.write_all(bytes).map_err(io(&self.path))
    }

    /// Appends `rows` rows, `fill(i, bytes)` writing every byte of row `i` (little
    /// endian): rows are built in place in the output buffer, not copied into it.
    #[inline]
    pub fn extend_rows_with(
        &mut self,
        rows: usize,
        fill: impl FnMut(usize, &mut [u8]),
    ) -> Result<(), NpyError> {
        let row_len = self.cols.unwrap_or(1) * self.dtype.size();
        let crc = &mut self.crc;
        self.out
            .write_rows(row_len, rows, fill, |bytes| crc.update(bytes))
            .map_err(io(&self.path))?;
        self.rows += rows as u64;
        Ok(())
    }

    /// Appends one row of f32 values.
    pub fn push_f32(&mut self, row: &[f32]) -> Result<(), NpyError> {
        debug_assert_eq!(self.dtype, Dtype::F32);
        debug_assert_eq!(Some(row.len()), self.cols);
        self.extend_rows_with(1, |_, dst| {
            for (d, v) in dst.chunks_exact_mut(4).zip(row) {
                d.copy_from_slice(&v.to_le_bytes());
            }
        })
    }

    pub fn push_i8(&mut self, v: i8) -> Result<(), NpyError> {
        self.row_bytes(&v.to_le_bytes())?;
        self.rows += 1;
        Ok(())
    }

    /// Appends one row given as raw little-endian bytes (copying between files).
    pub fn push_raw(&mut self, bytes: &[u8]) -> Result<(), NpyError> {
        self.row_bytes(bytes)?;
        self.rows += 1;
        Ok(())
    }

    /// Writes the final row count into the header and flushes to disk. Returns the
    /// CRC-32 of the data bytes.
    pub fn finish(self) -> Result<u32, NpyError> {
        let h = header(self.dtype, self.rows, self.cols);
        if h.len() != header(self.dtype, 0, self.cols).len() {
            return Err(NpyError::Format {
                path: self.path,
                message: "row count too large for the reserved header".into(),
            });
        }
        let crc = self.crc.finalize();
        self.out.finish(&h).map_err(io(&self.path))?;
        Ok(crc)
    }
}

/// Reads an NPY file's header, then rows in order.
pub struct NpyReader {
    path: PathBuf,
    file: File,
    pub dtype: Dtype,
    pub rows: u64,
    /// Columns of a 2-D array (`None` for 1-D).
    pub cols: Option<usize>,
    data_start: u64,
    /// Read-ahead of the data: `chunk[pos..]` comes next, `left` bytes are still in the
    /// file. Reading in large chunks lets the checksum run over whole chunks.
    chunk: Vec<u8>,
    pos: usize,
    left: u64,
    /// Armed by [`NpyReader::expect_crc`]: the recorded CRC-32 and the running one,
    /// compared once the last data byte has been read.
    check: Option<(u32, crc32fast::Hasher)>,
}

/// Bytes read from the file at a time.
const READ_CHUNK: usize = 1 << 20;

impl NpyReader {
    pub fn open(path: &Path) -> Result<Self, NpyError> {
        let mut file = File::open(path).map_err(io(path))?;
        let file_len = file.metadata().map_err(io(path))?.len();
        let input = &mut file;
        let bad = |m: &str| NpyError::Format {
            path: path.to_path_buf(),
            message: m.to_string(),
        };
        let mut magic = [0u8; 10];
        input
            .read_exact(&mut magic)
            .map_err(|_| bad("shorter than an NPY header"))?;
        if &magic[..6] != b"\x93NUMPY" || magic[6] != 1 {
            return Err(bad("expected NPY version 1 magic"));
        }
        let hlen = u16::from_le_bytes([magic[8], magic[9]]) as usize;
        let mut h = vec![0u8; hlen];
        input
            .read_exact(&mut h)
            .map_err(|_| bad("truncated header"))?;
        let h = String::from_utf8(h).map_err(|_| bad("header is not text"))?;
        let field = |key: &str| -> Option<&str> {
            let i = h.find(&format!("'{key}':"))? + key.len() + 3;
            Some(h[i..].trim_start())
        };
        let descr = field("descr")
            .and_then(|s| s.strip_prefix('\''))
            .and_then(|s| s.split('\'').next())
            .ok_or_else(|| bad("no descr"))?;
        let dtype =
            Dtype::from_descr(descr).ok_or_else(|| bad(&format!("unsupported dtype '{descr}'")))?;
        if !field("fortran_order").is_some_and(|s| s.starts_with("False")) {
            return Err(bad("expected C order (fortran_order: False)"));
        }
        let shape = field("shape")
            .and_then(|s| s.strip_prefix('('))
            .and_then(|s| s.split(')').next())
            .ok_or_else(|| bad("no shape"))?;
        let dims: Vec<u64> = shape
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<u64>().map_err(|_| bad("bad shape")))
            .collect::<Result<_, _>>()?;
        let (rows, cols) = match dims[..] {
            [r] => (r, None),
            [r, c] => (r, Some(c as usize)),
            _ => return Err(bad("expected a 1-D or 2-D array")),
        };
        let data_start = 10 + hlen as u64;
        let row_len = cols.unwrap_or(1) as u64 * dtype.size() as u64;
        if file_len != data_start + rows * row_len {
            return Err(bad(&format!(
                "expected {} data bytes for shape {shape}, found {}",
                rows * row_len,
                file_len.saturating_sub(data_start)
            )));
        }
        Ok(NpyReader {
            path: path.to_path_buf(),
            file,
            dtype,
            rows,
            cols,
            data_start,
            chunk: Vec::new(),
            pos: 0,
            left: rows * row_len,
            check: None,
        })
    }

    /// Loads the next chunk of data (checksumming it when armed).
    fn refill(&mut self) -> Result<(), NpyError> {
        let n = (READ_CHUNK as u64).min(self.left) as usize;
        if n == 0 {
            return Err(io(&self.path)(std::io::ErrorKind::UnexpectedEof.into()));
        }
        self.chunk.resize(n, 0);
        self.file
            .read_exact(&mut self.chunk)
            .map_err(io(&self.path))?;
        self.pos = 0;
        self.left -= n as u64;
        if let Some((_, crc)) = &mut self.check {
            crc.update(&self.chunk);
            if self.left == 0 {
                let (expected, crc) = self.check.take().expect("armed");
                let found = crc.finalize();
                if found != expected {
                    return Err(NpyError::Checksum {
                        path: self.path.clone(),
                        expected,
                        found,
                    });
                }
            }
        }
        Ok(())
    }

    /// Checks the data against `crc` (CRC-32 of every data byte) as the rows are read in
    /// order from the first: reading the last row fails with [`NpyError::Checksum`] on
    /// a difference. A seek ends the check.
    pub fn expect_crc(mut self, crc: u32) -> Result<Self, NpyError> {
        if self.rows == 0 {
            let found = crc32fast::Hasher::new().finalize();
            if found != crc {
                return Err(NpyError::Checksum {
                    path: self.path,
                    expected: crc,
                    found,
                });
            }
        }
        self.check = Some((crc, crc32fast::Hasher::new()));
        Ok(self)
    }

    /// Bytes per row.
    pub fn row_len(&self) -> usize {
        self.cols.unwrap_or(1) * self.dtype.size()
    }

    /// Reads the next row's raw bytes into `buf` (length [`NpyReader::row_len`]).
    pub fn next_raw(&mut self, buf: &mut [u8]) -> Result<(), NpyError> {
        let mut done = 0;
        while done < buf.len() {
            if self.pos == self.chunk.len() {
                self.refill()?;
            }
            let take = (self.chunk.len() - self.pos).min(buf.len() - done);
            buf[done..done + take].copy_from_slice(&self.chunk[self.pos..self.pos + take]);
            self.pos += take;
            done += take;
        }
        Ok(())
    }

    /// Moves to row `row` (a partial read: the checksum is no longer checked).
    pub fn seek_row(&mut self, row: u64) -> Result<(), NpyError> {
        self.check = None;
        let offset = row * self.row_len() as u64;
        self.file
            .seek(SeekFrom::Start(self.data_start + offset))
            .map_err(io(&self.path))?;
        self.chunk.clear();
        self.pos = 0;
        self.left = (self.rows * self.row_len() as u64).saturating_sub(offset);
        Ok(())
    }

    /// Reads the next `n` rows and appends their values to `out` as f64, row after row:
    /// the one place rows are decoded for callers that compute on them.
    pub fn next_rows_f64(&mut self, n: usize, out: &mut Vec<f64>) -> Result<(), NpyError> {
        let mut buf = vec![0u8; self.row_len()];
        for _ in 0..n {
            self.next_raw(&mut buf)?;
            decode_f64(self.dtype, &buf, out);
        }
        Ok(())
    }

    /// Reads every remaining element as f64 (for small arrays such as labels).
    pub fn read_all_f64(&mut self) -> Result<Vec<f64>, NpyError> {
        let mut out = Vec::with_capacity(self.rows as usize * self.cols.unwrap_or(1));
        self.next_rows_f64(self.rows as usize, &mut out)?;
        Ok(out)
    }
}

/// Appends the values in `bytes` (little-endian `dtype`) to `out` as f64.
pub fn decode_f64(dtype: Dtype, bytes: &[u8], out: &mut Vec<f64>) {
    match dtype {
        Dtype::F32 => out.extend(
            bytes
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64),
        ),
        Dtype::F64 => out.extend(
            bytes
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))),
        ),
        Dtype::I8 => out.extend(bytes.iter().map(|&b| b as i8 as f64)),
        Dtype::U64 => out.extend(
            bytes
                .chunks_exact(8)
                .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")) as f64),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_aligned_and_patchable() {
        let h0 = header(Dtype::F32, 0, Some(36));
        let h1 = header(Dtype::F32, 123_456_789_012, Some(36));
        assert_eq!(h0.len() % 64, 0);
        assert_eq!(h0.len(), h1.len());
        assert!(String::from_utf8_lossy(&h1).contains("'shape': (123456789012, 36)"));
    }

    #[test]
    fn round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        let mut w = NpyWriter::create(&p, Dtype::F32, Some(3)).unwrap();
        w.push_f32(&[1.0, 2.0, 3.0]).unwrap();
        w.push_f32(&[4.0, 5.0, 6.0]).unwrap();
        w.finish().unwrap();
        let mut r = NpyReader::open(&p).unwrap();
        assert_eq!((r.rows, r.cols, r.dtype), (2, Some(3), Dtype::F32));
        assert_eq!(
            r.read_all_f64().unwrap(),
            vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
        );
        // A truncated file is refused.
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 1]).unwrap();
        assert!(matches!(NpyReader::open(&p), Err(NpyError::Format { .. })));
    }
}
