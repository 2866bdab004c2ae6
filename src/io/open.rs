//! Opening an input file for reading: gzip and zstd are recognised by
//! their magic bytes (gzip `1f 8b`, RFC 1952; zstd `28 b5 2f fd`, RFC
//! 8878 §3.1.1), never by the file name, and decompressed on the fly
//! (multi-member or multi-frame streams too); a hook sees every raw byte
//! read from disk, in order (progress bars, content fingerprints).
//!
//! A `.csv.gz` renamed to `.csv`, or a plain file named `.gz` or `.zst`,
//! therefore reads the same everywhere (datasets, averages, `allan`).

use crate::error::{Error, Location, Result};
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

/// The two bytes every gzip member starts with.
pub const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];

/// The four bytes every zstd frame starts with (RFC 8878, magic number
/// 0xFD2FB528 little-endian).
pub const ZSTD_MAGIC: [u8; 4] = [0x28, 0xb5, 0x2f, 0xfd];

/// How an input file is compressed (by its magic bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Compression {
    /// Plain bytes.
    None,
    /// gzip (RFC 1952).
    Gzip,
    /// Zstandard (RFC 8878).
    Zstd,
}

impl Compression {
    /// The name used in error messages.
    fn name(self) -> &'static str {
        match self {
            Compression::None => "plain",
            Compression::Gzip => "gzip",
            Compression::Zstd => "zstd",
        }
    }
}

/// Buffer between the file and the gzip or zstd decoder, bytes.
const GZ_BUFFER: usize = 1 << 18;

/// An opened input: the decompressed byte stream of a file.
pub struct Input<'a> {
    path: PathBuf,
    compression: Compression,
    inner: Box<dyn Read + Send + 'a>,
}

impl std::fmt::Debug for Input<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Input")
            .field("path", &self.path)
            .field("compression", &self.compression)
            .finish_non_exhaustive()
    }
}

impl Read for Input<'_> {
    #[inline]
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.inner.read(buf)
    }
}

impl Input<'_> {
    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the file is gzip-compressed.
    pub fn is_gzip(&self) -> bool {
        self.compression == Compression::Gzip
    }

    /// How the file is compressed.
    pub fn compression(&self) -> Compression {
        self.compression
    }

    /// Turn an error of [`Read::read`] on this input into an [`Error`]:
    /// a corrupt gzip or zstd stream is bad input (`file: cannot
    /// decompress: …`), anything else an I/O error.
    pub fn error(&self, e: std::io::Error) -> Error {
        decode_error(&self.path, self.compression, e)
    }
}

/// [`Input::error`] for an input known by its path and compression.
pub fn read_error(path: &Path, gzip: bool, e: std::io::Error) -> Error {
    let c = if gzip {
        Compression::Gzip
    } else {
        Compression::None
    };
    decode_error(path, c, e)
}

/// [`Input::error`] for an input known by its path and compression.
pub fn decode_error(path: &Path, compression: Compression, e: std::io::Error) -> Error {
    use std::io::ErrorKind::{InvalidData, InvalidInput, Other, UnexpectedEof};
    // The zstd decoder reports a corrupt frame as `Other`.
    let corrupt = match compression {
        Compression::None => false,
        Compression::Gzip => matches!(e.kind(), InvalidData | InvalidInput | UnexpectedEof),
        Compression::Zstd => matches!(e.kind(), InvalidData | InvalidInput | UnexpectedEof | Other),
    };
    if corrupt {
        Error::input(
            Location::file(path),
            format!(
                "cannot decompress: {e}: expected a valid {} file",
                compression.name()
            ),
        )
    } else {
        Error::io(path, e)
    }
}

/// Open `path`, decompressing it when it starts with [`GZIP_MAGIC`] or
/// [`ZSTD_MAGIC`].
///
/// # Errors
/// The file cannot be opened or its first bytes cannot be read.
pub fn open(path: &Path) -> Result<Input<'static>> {
    open_with(path, |_| {})
}

/// [`open`], calling `on_raw` with every block of raw (on-disk, still
/// compressed) bytes as it is read, in file order. `on_raw` runs on the
/// thread that reads the input.
///
/// # Errors
/// The file cannot be opened or its first bytes cannot be read.
pub fn open_with<'a>(path: &Path, on_raw: impl FnMut(&[u8]) + Send + 'a) -> Result<Input<'a>> {
    if path.is_dir() {
        return Err(Error::input(
            Location::file(path),
            "is a directory: expected a file",
        ));
    }
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    record_input(path);
    let mut raw = Peeked {
        head: [0; 4],
        head_len: 0,
        head_pos: 0,
        inner: Counting {
            inner: file,
            on_raw,
        },
    };
    raw.peek().map_err(|e| Error::io(path, e))?;
    let compression = if raw.head_len >= 2 && raw.head[..2] == GZIP_MAGIC {
        Compression::Gzip
    } else if raw.head_len == 4 && raw.head == ZSTD_MAGIC {
        Compression::Zstd
    } else {
        Compression::None
    };
    let inner: Box<dyn Read + Send + 'a> = match compression {
        Compression::Gzip => Box::new(flate2::bufread::MultiGzDecoder::new(
            BufReader::with_capacity(GZ_BUFFER, raw),
        )),
        Compression::Zstd => Box::new(
            zstd::stream::read::Decoder::with_buffer(BufReader::with_capacity(GZ_BUFFER, raw))
                .map_err(|e| Error::io(path, e))?,
        ),
        Compression::None => Box::new(raw),
    };
    Ok(Input {
        path: path.to_path_buf(),
        compression,
        inner,
    })
}

/// Read the whole decompressed content of `path`, at most
/// [`MAX_SMALL_FILE_BYTES`] of it.
///
/// # Errors
/// As [`open`]; a corrupt gzip stream; more than [`MAX_SMALL_FILE_BYTES`]
/// (bad input: this reader is for small files).
pub fn read_all(path: &Path) -> Result<Vec<u8>> {
    let mut input = open(path)?;
    let mut out = Vec::new();
    let read = (&mut input)
        .take(MAX_SMALL_FILE_BYTES + 1)
        .read_to_end(&mut out);
    read.map_err(|e| input.error(e))?;
    if out.len() as u64 > MAX_SMALL_FILE_BYTES {
        return Err(Error::input(
            Location::file(path),
            format!(
                "larger than {} MiB, the limit for this kind of file",
                MAX_SMALL_FILE_BYTES >> 20
            ),
        ));
    }
    Ok(out)
}

/// The fingerprint ([`crate::io::fingerprint`], one framed part) of the
/// bytes of `path` as stored (not decompressed), read in blocks: memory
/// stays bounded for any file size.
///
/// # Errors
/// The file cannot be opened or read.
pub fn file_fingerprint(path: &Path) -> Result<u64> {
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    record_input(path);
    let mut fp = crate::io::fingerprint::Fingerprint::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf).map_err(|e| Error::io(path, e))?;
        if n == 0 {
            break;
        }
        fp.update(&buf[..n]);
    }
    fp.frame_end();
    Ok(fp.value())
}

/// Read `path` as stored (not decompressed) in blocks, showing each to
/// `on_raw` (the raw-byte hook of readers that open the file themselves,
/// such as SQLite); records it as an input.
///
/// # Errors
/// The file cannot be opened or read.
pub fn file_fingerprint_with(path: &Path, mut on_raw: impl FnMut(&[u8])) -> Result<()> {
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    record_input(path);
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf).map_err(|e| Error::io(path, e))?;
        if n == 0 {
            return Ok(());
        }
        on_raw(&buf[..n]);
    }
}

/// Canonical paths of every file this process has opened for reading
/// through this module, for the check that no output replaces an input
/// ([`crate::io::atomic`]).
static INPUTS: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Record `path` as an input of this run (its canonical path, symlinks
/// followed; the path as given when it cannot be resolved).
pub fn record_input(path: &Path) {
    let p = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    if let Ok(mut v) = INPUTS.lock() {
        if !v.contains(&p) {
            v.push(p);
        }
    }
}

/// The inputs recorded so far ([`record_input`]).
pub fn inputs_read() -> Vec<PathBuf> {
    INPUTS.lock().map(|v| v.clone()).unwrap_or_default()
}

/// Largest small text file (manifest, procedure, IMU file, calibration,
/// `allan --json`, specification) read whole: 16 MiB.
pub const MAX_SMALL_FILE_BYTES: u64 = 16 << 20;

/// Read a small text file whole: at most [`MAX_SMALL_FILE_BYTES`]
/// (decompressed when gzip), UTF-8; a byte-order mark is kept (see
/// [`read_text`]).
///
/// # Errors
/// Bad input (exit 2) for a directory, a file over the limit, or bytes
/// that are not UTF-8 (with the line and column of the first bad byte);
/// I/O (exit 1) when the file system refuses.
pub fn read_utf8(path: &Path) -> Result<String> {
    let bytes = read_all(path)?;
    let text = match String::from_utf8(bytes) {
        Ok(t) => t,
        Err(e) => {
            let good = e.utf8_error().valid_up_to();
            let bytes = e.into_bytes();
            let before = String::from_utf8_lossy(&bytes[..good]);
            let line = before.matches('\n').count() as u64 + 1;
            let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) as u64 + 1;
            return Err(Error::input(
                Location::file(path).at(line, col),
                format!(
                    "byte 0x{:02x} is not UTF-8: expected UTF-8 text",
                    bytes[good]
                ),
            ));
        }
    };
    Ok(text)
}

/// [`read_utf8`] with a leading byte-order mark removed: the reader of the
/// small text files (manifest, procedure, IMU file, calibration, `allan
/// --json`, specification).
///
/// # Errors
/// As [`read_utf8`].
pub fn read_text(path: &Path) -> Result<String> {
    let text = read_utf8(path)?;
    Ok(match text.strip_prefix('\u{feff}') {
        Some(t) => t.to_string(),
        None => text,
    })
}

/// A reader that hands every byte it reads to a hook.
struct Counting<R, F> {
    inner: R,
    on_raw: F,
}

impl<R: Read, F: FnMut(&[u8])> Read for Counting<R, F> {
    #[inline]
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        (self.on_raw)(&buf[..n]);
        Ok(n)
    }
}

/// A reader whose first four bytes were read ahead (to look for the gzip
/// and zstd magic) and are replayed; then reads go straight to the inner reader,
/// without copying. Works on pipes too (no seeking).
struct Peeked<R> {
    head: [u8; 4],
    head_len: usize,
    head_pos: usize,
    inner: R,
}

impl<R: Read> Peeked<R> {
    fn peek(&mut self) -> std::io::Result<()> {
        while self.head_len < self.head.len() {
            match self.inner.read(&mut self.head[self.head_len..]) {
                Ok(0) => break,
                Ok(n) => self.head_len += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }
}

impl<R: Read> Read for Peeked<R> {
    #[inline]
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        if self.head_pos < self.head_len {
            let n = (self.head_len - self.head_pos).min(buf.len());
            buf[..n].copy_from_slice(&self.head[self.head_pos..self.head_pos + n]);
            self.head_pos += n;
            return Ok(n);
        }
        self.inner.read(buf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn gzip_by_magic_not_by_name() {
        let d = tempfile::tempdir().unwrap();
        let text = b"a,b\n1,2\n".repeat(1000);
        // Compressed, named .csv.
        let gz = d.path().join("renamed.csv");
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        e.write_all(&text).unwrap();
        let packed = e.finish().unwrap();
        std::fs::write(&gz, &packed).unwrap();
        // Plain, named .gz.
        let plain = d.path().join("plain.csv.gz");
        std::fs::write(&plain, &text).unwrap();
        assert_eq!(read_all(&gz).unwrap(), text);
        assert_eq!(read_all(&plain).unwrap(), text);
        assert!(open(&gz).unwrap().is_gzip() && !open(&plain).unwrap().is_gzip());
        // The hook sees the raw bytes, in order.
        let mut seen = Vec::new();
        let mut input = open_with(&gz, |b| seen.extend_from_slice(b)).unwrap();
        let mut out = Vec::new();
        input.read_to_end(&mut out).unwrap();
        drop(input);
        assert_eq!(out, text);
        assert_eq!(seen, packed);
        // Tiny files: empty, one byte, one gzip magic byte.
        for bytes in [&b""[..], b"x", b"\x1f"] {
            let p = d.path().join("tiny");
            std::fs::write(&p, bytes).unwrap();
            assert_eq!(read_all(&p).unwrap(), bytes);
        }
    }

    #[test]
    fn corrupt_gzip_is_bad_input() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("bad");
        std::fs::write(&p, b"\x1f\x8b\x08\x00garbage garbage garbage").unwrap();
        let e = read_all(&p).unwrap_err().to_string();
        assert!(e.contains("cannot decompress"), "{e}");
    }
}
