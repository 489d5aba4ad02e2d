//! Streaming a large file to disk: the byte sink under [`super::npy::NpyWriter`].
//!
//! A 30 deg SCA dataset is a gigabyte of features written once and read later by
//! training. Through the page cache, the kernel's copy of every byte costs about as much
//! CPU as labelling the pairs (0.5 s of system time per GB here), and the final fsync
//! then waits for all of it. On Linux the file is therefore opened with `O_DIRECT`: the
//! bytes are gathered in aligned blocks which a writer thread hands straight to the
//! device while the caller produces the next ones. The last, partial block is padded,
//! written, and the file truncated to its true length. Where the filesystem refuses
//! `O_DIRECT` at open (tmpfs before Linux 6.6, some network filesystems) or reports
//! alignments that 4 KiB blocks do not meet (statx `STATX_DIOALIGN`), off Linux, or
//! with `TANDEM_DIRECT_IO=0` in the environment (for a filesystem that accepts the flag
//! but then fails aligned writes), the file is written through a plain buffered writer;
//! the bytes are the same.

use std::fs::File;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::Path;
use std::sync::mpsc::{self, Receiver, SyncSender};
use std::sync::Arc;
use std::thread::JoinHandle;

/// Alignment of direct I/O buffers, offsets and lengths (the largest logical block size
/// in common use).
const ALIGN: usize = 4096;
/// Bytes per block handed to the writer thread.
const BLOCK: usize = 4 << 20;
/// Blocks in flight besides the one being filled.
const DEPTH: usize = 4;

/// A file being written front to back, whose first bytes may be rewritten at the end
/// (the NPY header's row count).
pub struct StreamFile {
    inner: Inner,
}

enum Inner {
    Buffered(BufWriter<File>),
    #[cfg(target_os = "linux")]
    Direct(DirectFile),
}

impl StreamFile {
    /// Creates (or truncates) `path`.
    pub fn create(path: &Path) -> io::Result<Self> {
        #[cfg(target_os = "linux")]
        if std::env::var_os("TANDEM_DIRECT_IO").is_none_or(|v| v != "0") {
            use std::os::unix::fs::OpenOptionsExt;
            match File::options()
                .write(true)
                .create(true)
                .truncate(true)
                .custom_flags(libc::O_DIRECT)
                .open(path)
            {
                Ok(file) if direct_io_fits(&file) => {
                    return Ok(StreamFile {
                        inner: Inner::Direct(DirectFile::new(file)),
                    })
                }
                // Accepted, but 4 KiB blocks would not meet the reported alignment.
                Ok(_) => {}
                // This filesystem does not do direct I/O.
                Err(e) if e.raw_os_error() == Some(libc::EINVAL) => {}
                Err(e) => return Err(e),
            }
        }
        Self::create_buffered(path)
    }

    /// Creates (or truncates) `path`, written through the page cache.
    pub fn create_buffered(path: &Path) -> io::Result<Self> {
        let file = File::create(path)?;
        Ok(StreamFile {
            inner: Inner::Buffered(BufWriter::with_capacity(1 << 20, file)),
        })
    }

    /// Whether the bytes bypass the page cache.
    pub fn is_direct(&self) -> bool {
        #[cfg(target_os = "linux")]
        return matches!(self.inner, Inner::Direct(_));
        #[cfg(not(target_os = "linux"))]
        false
    }

    /// Appends `bytes`.
    #[inline]
    pub fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        match &mut self.inner {
            Inner::Buffered(w) => w.write_all(bytes),
            #[cfg(target_os = "linux")]
            Inner::Direct(d) => d.write_all(bytes),
        }
    }

    /// Appends `rows` rows of `row_len` bytes, `fill(i, row)` writing every byte of row
    /// `i`. Rows are built in place in the block buffer where they fit.
    #[inline]
    ///
    /// `filled` sees every byte written, in order, in spans as long as the buffering
    /// allows (a checksum over them costs far less than one per row).
    pub fn write_rows(
        &mut self,
        row_len: usize,
        rows: usize,
        mut fill: impl FnMut(usize, &mut [u8]),
        mut filled: impl FnMut(&[u8]),
    ) -> io::Result<()> {
        match &mut self.inner {
            Inner::Buffered(w) => {
                let mut row = vec![0u8; row_len];
                for i in 0..rows {
                    fill(i, &mut row);
                    filled(&row);
                    w.write_all(&row)?;
                }
                Ok(())
            }
            #[cfg(target_os = "linux")]
            Inner::Direct(d) => d.write_rows(row_len, rows, fill, filled),
        }
    }

    /// Replaces the first `head.len()` bytes written (at most one alignment block), then
    /// flushes everything to the device.
    pub fn finish(self, head: &[u8]) -> io::Result<()> {
        if head.len() > ALIGN {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                format!("a patched head of {} bytes (at most {ALIGN})", head.len()),
            ));
        }
        match self.inner {
            Inner::Buffered(w) => {
                let mut file = w.into_inner().map_err(|e| e.into_error())?;
                file.seek(SeekFrom::Start(0))?;
                file.write_all(head)?;
                file.sync_all()
            }
            #[cfg(target_os = "linux")]
            Inner::Direct(d) => d.finish(head),
        }
    }
}

#[cfg(target_os = "linux")]
/// Whether direct writes of [`ALIGN`]-aligned blocks from [`ALIGN`]-aligned memory suit
/// `file`, as far as the kernel says (statx `STATX_DIOALIGN`, Linux 6.1+; where it says
/// nothing, the open that accepted `O_DIRECT` is taken at its word).
#[cfg(target_os = "linux")]
fn direct_io_fits(file: &File) -> bool {
    use std::os::fd::AsRawFd;
    // SAFETY: `statx` only writes into `info`, a plain C struct for which all-zero bytes
    // are a valid value; the empty path with AT_EMPTY_PATH names the open file itself.
    let mut info: libc::statx = unsafe { std::mem::zeroed() };
    let rc = unsafe {
        libc::statx(
            file.as_raw_fd(),
            c"".as_ptr(),
            libc::AT_EMPTY_PATH,
            libc::STATX_DIOALIGN,
            &mut info,
        )
    };
    if rc != 0 || info.stx_mask & libc::STATX_DIOALIGN == 0 {
        return true;
    }
    let fits = |a: u32| a != 0 && ALIGN % a as usize == 0;
    fits(info.stx_dio_mem_align) && fits(info.stx_dio_offset_align)
}

/// A heap buffer whose usable part starts on an [`ALIGN`] boundary (a `Vec<u8>` with
/// slack, so no allocator tricks are needed).
struct AlignedBuf {
    storage: Vec<u8>,
    start: usize,
    len: usize,
}

impl AlignedBuf {
    fn new(capacity: usize) -> Self {
        let storage = vec![0u8; capacity + ALIGN];
        let start = storage.as_ptr().align_offset(ALIGN);
        AlignedBuf {
            storage,
            start,
            len: 0,
        }
    }

    fn capacity(&self) -> usize {
        self.storage.len() - ALIGN
    }

    fn bytes(&self) -> &[u8] {
        &self.storage[self.start..self.start + self.len]
    }

    fn bytes_mut(&mut self) -> &mut [u8] {
        &mut self.storage[self.start..self.start + self.len]
    }

    /// Copies as much of `src` as fits; returns how much.
    fn fill(&mut self, src: &[u8]) -> usize {
        let n = src.len().min(self.capacity() - self.len);
        let at = self.start + self.len;
        self.storage[at..at + n].copy_from_slice(&src[..n]);
        self.len += n;
        n
    }

    /// Zero-pads to a multiple of [`ALIGN`], as direct I/O lengths must be.
    fn pad(&mut self) {
        let padded = self.len.div_ceil(ALIGN) * ALIGN;
        let at = self.start + self.len;
        self.storage[at..self.start + padded].fill(0);
        self.len = padded;
    }
}

#[cfg(target_os = "linux")]
type Job = (u64, AlignedBuf);

#[cfg(target_os = "linux")]
struct DirectFile {
    file: Arc<File>,
    /// The block being filled, and the file offset it starts at: every block before it
    /// was full, so `offset + current.len` is the file's true length.
    current: AlignedBuf,
    offset: u64,
    /// The first [`ALIGN`] bytes as sent, kept to patch the header into at the end.
    first: Option<AlignedBuf>,
    spare: Vec<AlignedBuf>,
    in_flight: usize,
    jobs: Option<SyncSender<Job>>,
    done: Receiver<io::Result<AlignedBuf>>,
    worker: Option<JoinHandle<()>>,
}

#[cfg(target_os = "linux")]
impl DirectFile {
    fn new(file: File) -> Self {
        let file = Arc::new(file);
        let (jobs, inbox) = mpsc::sync_channel::<Job>(DEPTH);
        let (reply, done) = mpsc::channel();
        let target = Arc::clone(&file);
        let worker = std::thread::spawn(move || {
            use std::os::unix::fs::FileExt;
            for (offset, buf) in inbox {
                let r = target
                    .write_all_at(buf.bytes(), offset)
                    .map(|()| buf)
                    .map_err(|e| match e.raw_os_error() {
                        Some(libc::EINVAL) => io::Error::new(
                            e.kind(),
                            format!("{e}: the filesystem refused a direct (O_DIRECT) write; set TANDEM_DIRECT_IO=0 to write through the page cache"),
                        ),
                        _ => e,
                    });
                if reply.send(r).is_err() {
                    break;
                }
            }
        });
        DirectFile {
            file,
            current: AlignedBuf::new(BLOCK),
            offset: 0,
            first: None,
            spare: Vec::new(),
            in_flight: 0,
            jobs: Some(jobs),
            done,
            worker: Some(worker),
        }
    }

    #[inline]
    fn write_all(&mut self, mut bytes: &[u8]) -> io::Result<()> {
        while !bytes.is_empty() {
            let n = self.current.fill(bytes);
            bytes = &bytes[n..];
            if self.current.len == self.current.capacity() {
                self.send_current()?;
            }
        }
        Ok(())
    }

    #[inline]
    fn write_rows(
        &mut self,
        row_len: usize,
        rows: usize,
        mut fill: impl FnMut(usize, &mut [u8]),
        mut filled: impl FnMut(&[u8]),
    ) -> io::Result<()> {
        if row_len == 0 {
            return Ok(());
        }
        let mut i = 0;
        while i < rows {
            let cur = &mut self.current;
            let fit = ((cur.capacity() - cur.len) / row_len).min(rows - i);
            if fit == 0 {
                // This row straddles two blocks.
                let mut row = vec![0u8; row_len];
                fill(i, &mut row);
                filled(&row);
                self.write_all(&row)?;
                i += 1;
                continue;
            }
            let at = cur.start + cur.len;
            let dst = &mut cur.storage[at..at + fit * row_len];
            for (k, row) in dst.chunks_exact_mut(row_len).enumerate() {
                fill(i + k, row);
            }
            filled(dst);
            cur.len += fit * row_len;
            i += fit;
            if self.current.len == self.current.capacity() {
                self.send_current()?;
            }
        }
        Ok(())
    }

    /// Hands the current block to the writer and takes a free one (waiting for the
    /// writer when all are in flight).
    fn send_current(&mut self) -> io::Result<()> {
        let next = match self.spare.pop() {
            Some(b) => b,
            None if self.in_flight < DEPTH => AlignedBuf::new(BLOCK),
            None => self.wait_one()?,
        };
        let mut block = std::mem::replace(&mut self.current, next);
        self.current.len = 0;
        block.pad();
        if self.offset == 0 {
            let mut first = AlignedBuf::new(ALIGN);
            first.fill(&block.bytes()[..ALIGN.min(block.len)]);
            self.first = Some(first);
        }
        let len = block.len as u64;
        let jobs = self.jobs.as_ref().expect("writer open until finish");
        if jobs.send((self.offset, block)).is_err() {
            return Err(self.writer_gone());
        }
        self.in_flight += 1;
        self.offset += len;
        Ok(())
    }

    fn wait_one(&mut self) -> io::Result<AlignedBuf> {
        let r = match self.done.recv() {
            Ok(r) => r,
            Err(_) => return Err(self.writer_gone()),
        };
        self.in_flight -= 1;
        r
    }

    fn writer_gone(&mut self) -> io::Error {
        // The worker only stops early when a reply cannot be delivered; report its panic
        // (if any) as an I/O error rather than propagating it.
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
        io::Error::other("the file writer thread stopped")
    }

    fn finish(mut self, head: &[u8]) -> io::Result<()> {
        let length = self.offset + self.current.len as u64;
        if (head.len() as u64) > length {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "a patched head longer than the file",
            ));
        }
        let short = self.offset == 0;
        if short {
            // Nothing sent yet: the whole file is in the current block.
            self.current.bytes_mut()[..head.len()].copy_from_slice(head);
        }
        if self.current.len > 0 {
            self.send_current()?;
        }
        while self.in_flight > 0 {
            let b = self.wait_one()?;
            self.spare.push(b);
        }
        drop(self.jobs.take());
        if let Some(w) = self.worker.take() {
            w.join()
                .map_err(|_| io::Error::other("the file writer thread panicked"))?;
        }
        use std::os::unix::fs::FileExt;
        if !short {
            let mut first = self.first.take().expect("first block kept when sent");
            first.bytes_mut()[..head.len()].copy_from_slice(head);
            self.file.write_all_at(first.bytes(), 0)?;
        }
        self.file.set_len(length)?;
        self.file.sync_all()
    }
}

#[cfg(target_os = "linux")]
impl Drop for DirectFile {
    fn drop(&mut self) {
        drop(self.jobs.take());
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Writes `total` bytes in pieces of `piece` (alternately as bytes and as rows built
    /// in place), patches a header, and reads back, through both paths.
    fn round_trip(total: usize, piece: usize) {
        let dir = tempfile::tempdir().unwrap();
        let data: Vec<u8> = (0..total).map(|i| (i * 7 + i / 251) as u8).collect();
        let head = [0xAB; 16];
        let n = head.len().min(total);
        let mut want = data.clone();
        want[..n].copy_from_slice(&head[..n]);
        for direct in [true, false] {
            let path = dir.path().join(format!("f-{direct}.bin"));
            let mut f = if direct {
                StreamFile::create(&path).unwrap()
            } else {
                StreamFile::create_buffered(&path).unwrap()
            };
            for (c, chunk) in data.chunks(piece.max(1)).enumerate() {
                if c % 2 == 0 {
                    f.write_all(chunk).unwrap();
                } else {
                    // Rows of 9 bytes, then the remainder as bytes; `filled` must see
                    // exactly the rows' bytes, in order.
                    let rows = chunk.len() / 9;
                    let mut seen = Vec::new();
                    f.write_rows(
                        9,
                        rows,
                        |i, row| row.copy_from_slice(&chunk[9 * i..9 * i + 9]),
                        |bytes| seen.extend_from_slice(bytes),
                    )
                    .unwrap();
                    assert!(seen == chunk[..9 * rows], "total {total} piece {piece}");
                    f.write_all(&chunk[9 * rows..]).unwrap();
                }
            }
            f.finish(&head[..n]).unwrap();
            let back = std::fs::read(&path).unwrap();
            assert_eq!(
                back.len(),
                total,
                "total {total} piece {piece} direct {direct}"
            );
            assert!(back == want, "total {total} piece {piece} direct {direct}");
        }
    }

    #[test]
    fn bytes_and_length_survive_every_block_boundary() {
        for total in [
            0,
            5,
            ALIGN - 1,
            ALIGN,
            ALIGN + 1,
            BLOCK - 1,
            BLOCK,
            BLOCK + 17,
            3 * BLOCK + ALIGN + 3,
        ] {
            for piece in [1 << 16, 144, BLOCK + 5] {
                if piece < 1000 && total > BLOCK + 20 {
                    continue;
                }
                round_trip(total, piece);
            }
        }
    }

    /// A full device: the writer thread's error reaches the caller, as an error.
    #[test]
    fn full_device_is_an_error_not_a_panic() {
        let path = Path::new("/dev/full");
        if !path.exists() {
            return;
        }
        let mut f = StreamFile::create(path).unwrap();
        let chunk = vec![1u8; 1 << 20];
        let mut result = Ok(());
        for _ in 0..(DEPTH + 2) * BLOCK / chunk.len() {
            result = f.write_all(&chunk);
            if result.is_err() {
                break;
            }
        }
        let result = result.and_then(|()| f.finish(&[0; 8]));
        let e = result.expect_err("writing to /dev/full succeeded");
        assert_eq!(e.raw_os_error(), Some(libc::ENOSPC), "{e}");
    }

    #[test]
    fn more_blocks_than_buffers_in_flight() {
        round_trip((DEPTH + 3) * BLOCK + 999, 100_003);
    }
}
