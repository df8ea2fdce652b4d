//! Mesh files: STL (binary and ASCII), PLY (ASCII and binary, either endianness) and OBJ.
//!
//! Readers stream the file through a buffer ([`Input`]): the file is never held whole, and its
//! blake3 is computed as the bytes pass. No reader allocates from a count before checking it
//! against the bytes that remain, and no text line may grow beyond [`MAX_LINE`]. Every error
//! names the file and the line, element or value. Writers go through [`atomic_write`], so a
//! failed export leaves nothing behind.

mod obj;
mod ply;
mod stl;

use crate::mesh::{Mesh, MeshError};
use std::fmt;
use std::io::{BufRead, Read, Write};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// A mesh file format, chosen by file extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// STL; binary or ASCII on input, binary on output.
    Stl,
    /// PLY; ASCII or binary on input, binary little-endian on output.
    Ply,
    /// Wavefront OBJ (`v` and `f` lines).
    Obj,
}

impl Format {
    /// Chooses the format from the extension of `path` (case-insensitive).
    pub fn from_path(path: &Path) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "stl" => Some(Format::Stl),
            "ply" => Some(Format::Ply),
            "obj" => Some(Format::Obj),
            _ => None,
        }
    }

    /// Returns the lower-case name (`stl`, `ply`, `obj`).
    pub fn name(self) -> &'static str {
        match self {
            Format::Stl => "stl",
            Format::Ply => "ply",
            Format::Obj => "obj",
        }
    }
}

impl fmt::Display for Format {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Where in a file a problem is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// A 1-based line of a text file.
    Line(usize),
    /// A 0-based element of a binary file: `what` number `index` (e.g. triangle 7).
    Element {
        /// The kind of element (`triangle`, `vertex`, `face`).
        what: &'static str,
        /// Its 0-based index.
        index: u64,
    },
    /// A byte offset.
    Byte(u64),
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Line(n) => write!(f, "line {n}"),
            Location::Element { what, index } => write!(f, "{what} {index}"),
            Location::Byte(b) => write!(f, "byte {b}"),
        }
    }
}

/// What is wrong with a mesh file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ReadErrorKind {
    /// The file could not be read.
    #[error("cannot read: {0}")]
    Io(#[from] std::io::Error),
    /// The extension is none of `.stl`, `.ply`, `.obj`.
    #[error("unknown mesh format (extension {0:?}); relic reads .stl, .ply and .obj")]
    UnknownExtension(String),
    /// The file is empty.
    #[error("the file is empty")]
    Empty,
    /// The file ends before the data its header announces.
    #[error("truncated: {what}")]
    Truncated {
        /// What was expected.
        what: String,
    },
    /// A count in a header is larger than the file can hold.
    #[error("{what} count {count} is larger than the file can hold (at most {max})")]
    CountTooLarge {
        /// Which count.
        what: String,
        /// The count in the header.
        count: u64,
        /// The largest count the remaining bytes allow.
        max: u64,
    },
    /// Malformed text or header.
    #[error("{at}: {message}")]
    Syntax {
        /// Where.
        at: Location,
        /// What.
        message: String,
    },
    /// A NaN or infinite coordinate.
    #[error("{at}: coordinate {value} is not finite")]
    NonFinite {
        /// Where.
        at: Location,
        /// The value.
        value: f64,
    },
    /// A face refers to a vertex that does not exist.
    #[error("{at}: vertex index {index} is out of range (the file has {vertex_count} vertices)")]
    IndexOutOfRange {
        /// Where.
        at: Location,
        /// The index as written (1-based for OBJ).
        index: i64,
        /// Number of vertices.
        vertex_count: u64,
    },
    /// A face with fewer than three vertices.
    #[error("{at}: a face has {count} vertices; a face needs at least 3")]
    ShortFace {
        /// Where.
        at: Location,
        /// Its number of vertices.
        count: u64,
    },
    /// Valid file, invalid mesh.
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

/// A mesh file that could not be read.
#[derive(Debug, Error)]
#[error("{}: {kind}", path.display())]
pub struct ReadError {
    /// The file.
    pub path: PathBuf,
    /// What is wrong.
    pub kind: ReadErrorKind,
}

/// What an import found beside the mesh.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImportInfo {
    /// The format read.
    pub format: Format,
    /// The variant (`binary`, `ascii`, `binary_little_endian`, `binary_big_endian`).
    pub encoding: &'static str,
    /// For STL: the number of triangle corners before welding.
    pub corners_welded: Option<u64>,
    /// blake3 of the file's bytes (64 hex digits).
    pub file_blake3: String,
    /// Size of the file in bytes.
    pub file_bytes: u64,
    /// What the reader skipped that the user may want to know about (one sentence each).
    pub warnings: Vec<String>,
}

/// Reads a mesh from `bytes` in `format` (the same readers as [`read_mesh`], over memory).
pub fn parse_mesh(bytes: &[u8], format: Format) -> Result<(Mesh, &'static str, Option<u64>), ReadErrorKind> {
    let mut r = bytes;
    read_from(&mut Input::new(&mut r, bytes.len() as u64), format).map(|(m, e, c, _)| (m, e, c))
}

/// The mesh, its encoding, STL's corner count, and warnings.
type Read4 = (Mesh, &'static str, Option<u64>, Vec<String>);

fn read_from(input: &mut Input<'_>, format: Format) -> Result<Read4, ReadErrorKind> {
    if input.remaining() == 0 {
        return Err(ReadErrorKind::Empty);
    }
    match format {
        Format::Stl => stl::read(input).map(|(m, e, c)| (m, e, c, Vec::new())),
        Format::Ply => ply::read(input).map(|(m, e)| (m, e, None, Vec::new())),
        Format::Obj => obj::read(input).map(|(m, w)| (m, "ascii", None, w)),
    }
}

/// Reads the mesh file at `path`, choosing the format by extension.
///
/// The file is streamed: what is held at any time is the mesh being built and a buffer.
pub fn read_mesh(path: &Path) -> Result<(Mesh, ImportInfo), ReadError> {
    let err = |kind| ReadError { path: path.to_path_buf(), kind };
    let format = Format::from_path(path).ok_or_else(|| {
        let ext = path.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or_default();
        err(ReadErrorKind::UnknownExtension(ext))
    })?;
    let file = std::fs::File::open(path).map_err(|e| err(ReadErrorKind::Io(e)))?;
    let len = file.metadata().map_err(|e| err(ReadErrorKind::Io(e)))?.len();
    let mut hashing = Hashing { inner: file, hasher: blake3::Hasher::new(), bytes: 0 };
    let (mesh, encoding, corners_welded, warnings) = {
        let mut buf = std::io::BufReader::with_capacity(1 << 16, &mut hashing);
        let read = read_from(&mut Input::new(&mut buf, len), format).map_err(err)?;
        // Whatever the reader did not need (trailing bytes) is still part of the file's hash.
        std::io::copy(&mut buf, &mut std::io::sink()).map_err(|e| err(ReadErrorKind::Io(e)))?;
        read
    };
    let info = ImportInfo {
        format,
        encoding,
        corners_welded,
        file_blake3: hashing.hasher.finalize().to_hex().to_string(),
        file_bytes: hashing.bytes,
        warnings,
    };
    Ok((mesh, info))
}

/// A reader that hashes what passes through it.
struct Hashing<R> {
    inner: R,
    hasher: blake3::Hasher,
    bytes: u64,
}

impl<R: Read> Read for Hashing<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.hasher.update(&buf[..n]);
        self.bytes += n as u64;
        Ok(n)
    }
}

/// The longest text line a reader accepts (a face of ~100,000 vertices).
pub const MAX_LINE: usize = 1 << 20;

/// A mesh file being read front to back: a buffered reader that knows how many bytes remain
/// (from the file's size), so header counts are checked against them before anything is
/// allocated, and that reads text a line at a time with the line's number.
pub(crate) struct Input<'a> {
    r: &'a mut dyn BufRead,
    remaining: u64,
    /// Lines read so far (the number of the last line returned).
    line: usize,
}

impl<'a> Input<'a> {
    pub(crate) fn new(r: &'a mut dyn BufRead, len: u64) -> Self {
        Input { r, remaining: len, line: 0 }
    }

    /// Bytes not read yet.
    pub(crate) fn remaining(&self) -> u64 {
        self.remaining
    }

    /// The number of the last line [`Input::line`] returned (1-based).
    pub(crate) fn line_number(&self) -> usize {
        self.line
    }

    /// Fills `buf` whole, or says what the file ended inside.
    pub(crate) fn read_exact(
        &mut self,
        buf: &mut [u8],
        inside: &dyn Fn() -> String,
    ) -> Result<(), ReadErrorKind> {
        if (buf.len() as u64) > self.remaining {
            return Err(ReadErrorKind::Truncated { what: format!("the file ends inside {}", inside()) });
        }
        self.r.read_exact(buf).map_err(|e| {
            if e.kind() == std::io::ErrorKind::UnexpectedEof {
                ReadErrorKind::Truncated { what: format!("the file ends inside {}", inside()) }
            } else {
                ReadErrorKind::Io(e)
            }
        })?;
        self.remaining -= buf.len() as u64;
        Ok(())
    }

    /// Reads up to `n` bytes (fewer only at the end of the file).
    pub(crate) fn read_up_to(&mut self, n: usize) -> Result<Vec<u8>, ReadErrorKind> {
        let mut out = Vec::with_capacity(n.min(self.remaining as usize));
        (&mut self.r).take(n as u64).read_to_end(&mut out).map_err(ReadErrorKind::Io)?;
        self.remaining = self.remaining.saturating_sub(out.len() as u64);
        Ok(out)
    }

    /// Reads the next line into `buf` without its line break (`\n` or `\r\n`), as text.
    /// Returns `false` at the end of the file.
    pub(crate) fn line(&mut self, buf: &mut String) -> Result<bool, ReadErrorKind> {
        buf.clear();
        let mut bytes = std::mem::take(buf).into_bytes();
        let n = (&mut self.r)
            .take(MAX_LINE as u64 + 1)
            .read_until(b'\n', &mut bytes)
            .map_err(ReadErrorKind::Io)?;
        if n == 0 {
            *buf = String::from_utf8(bytes).unwrap_or_default();
            return Ok(false);
        }
        self.line += 1;
        self.remaining = self.remaining.saturating_sub(n as u64);
        if bytes.last() == Some(&b'\n') {
            bytes.pop();
            if bytes.last() == Some(&b'\r') {
                bytes.pop();
            }
        } else if bytes.len() > MAX_LINE {
            return Err(ReadErrorKind::Syntax {
                at: Location::Line(self.line),
                message: format!("the line is longer than {MAX_LINE} bytes"),
            });
        }
        match String::from_utf8(bytes) {
            Ok(mut s) => {
                // A UTF-8 byte order mark before the first line is not part of it.
                if self.line == 1 && s.starts_with('\u{feff}') {
                    s.drain(..'\u{feff}'.len_utf8());
                }
                *buf = s;
                Ok(true)
            }
            Err(e) => Err(ReadErrorKind::Syntax {
                at: Location::Line(self.line),
                message: format!("byte {} of the line is not UTF-8 text", e.utf8_error().valid_up_to() + 1),
            }),
        }
    }
}

/// An RGB colour per vertex, for PLY export.
pub type Rgb = [u8; 3];

/// Writes `mesh` to `out` in `format` (binary STL, binary little-endian PLY, or OBJ).
///
/// `colors`, when given, has one entry per vertex and is written as PLY `red green blue`;
/// other formats refuse it.
pub fn write_mesh(
    out: &mut dyn Write,
    mesh: &Mesh,
    format: Format,
    colors: Option<&[Rgb]>,
) -> std::io::Result<()> {
    if colors.is_some() && format != Format::Ply {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "vertex colours can only be written to .ply",
        ));
    }
    write_mesh_with_faces(out, mesh, format, colors, &[])
}

/// [`write_mesh`], with colours of their own for some triangles (ascending triangle index; a
/// colour map's `faces`, such as the provenance map's new triangles). With any, a `.ply` also
/// gets a colour per face: the given one, or else the mean of its corners'.
pub fn write_mesh_with_faces(
    out: &mut dyn Write,
    mesh: &Mesh,
    format: Format,
    colors: Option<&[Rgb]>,
    faces: &[(u32, Rgb)],
) -> std::io::Result<()> {
    if (colors.is_some() || !faces.is_empty()) && format != Format::Ply {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "vertex colours can only be written to .ply",
        ));
    }
    match format {
        Format::Stl => stl::write(out, mesh),
        Format::Ply => ply::write(out, mesh, colors, faces),
        Format::Obj => obj::write(out, mesh),
    }
}

/// Writes a file crash-safely: a temporary file beside `path`, fsync, rename.
///
/// When `write` fails, the temporary file is removed and `path` is untouched.
pub fn atomic_write(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}-{}", std::process::id(), unique_suffix()));
    let result = (|| {
        let file = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)?;
        sync_dir(&dir);
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Flushes a directory's entries to disk where the platform allows it.
pub(crate) fn sync_dir(dir: &Path) {
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Returns a number that differs between calls in one process.
pub(crate) fn unique_suffix() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos() as u64)
        .unwrap_or(0);
    (COUNTER.fetch_add(1, Ordering::Relaxed) << 32) ^ t
}

/// Parses a decimal float token as `f32` (correctly rounded), naming the location on failure.
pub(crate) fn parse_f32(tok: &str, at: Location) -> Result<f32, ReadErrorKind> {
    let v: f32 = tok
        .parse()
        .map_err(|_| ReadErrorKind::Syntax { at: at.clone(), message: format!("{tok:?} is not a number") })?;
    if !v.is_finite() {
        // A finite number written in the file that only overflows f32 is named as written.
        return Err(match tok.parse::<f64>() {
            Ok(x) if x.is_finite() => ReadErrorKind::Syntax { at, message: beyond_f32(tok) },
            _ => ReadErrorKind::NonFinite { at, value: f64::from(v) },
        });
    }
    Ok(v)
}

fn beyond_f32(value: &str) -> String {
    format!("coordinate {value} is beyond the 32-bit float range (±3.4e38) meshes are read in")
}

/// The error for a coordinate `value`, read as a wider number, that is not a finite `f32`.
pub(crate) fn not_f32(at: Location, value: f64) -> ReadErrorKind {
    if value.is_finite() {
        ReadErrorKind::Syntax { at, message: beyond_f32(&format!("{value:e}")) }
    } else {
        ReadErrorKind::NonFinite { at, value }
    }
}

/// Fan-triangulates a polygon `(v0, v1, v2), (v0, v2, v3), …`.
pub(crate) fn fan(poly: &[u32], out: &mut Vec<[u32; 3]>) {
    for k in 1..poly.len() - 1 {
        out.push([poly[0], poly[k], poly[k + 1]]);
    }
}
