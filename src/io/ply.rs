//! PLY: ASCII, `binary_little_endian` and `binary_big_endian`.
//!
//! The `vertex` element's `x`, `y`, `z` (float or double) and the `face` element's
//! `vertex_indices` (or `vertex_index`) list (any integer types) are read; every other element
//! and property is skipped. Polygons are fan-triangulated.

use super::{Input, Location, ReadErrorKind, Rgb};
use crate::mesh::Mesh;
use std::io::Write;

#[derive(Debug, Clone, Copy, PartialEq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }

    fn is_integer(self) -> bool {
        !matches!(self, Scalar::F32 | Scalar::F64)
    }
}

#[derive(Debug, Clone)]
enum Property {
    Scalar { ty: Scalar, name: String },
    List { count: Scalar, item: Scalar, name: String },
}

impl Property {
    fn name(&self) -> &str {
        match self {
            Property::Scalar { name, .. } | Property::List { name, .. } => name,
        }
    }

    /// Smallest number of bytes the property takes in a binary file.
    fn min_binary_size(&self) -> usize {
        match self {
            Property::Scalar { ty, .. } => ty.size(),
            Property::List { count, .. } => count.size(),
        }
    }
}

#[derive(Debug)]
struct Element {
    name: String,
    count: u64,
    props: Vec<Property>,
    line: usize,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Encoding {
    Ascii,
    Little,
    Big,
}

/// A value read from the body, as the widest type of its kind.
#[derive(Clone, Copy)]
enum Value {
    Int(i64),
    Float(f64),
}

/// Reads the body one value at a time, in ASCII or binary.
trait Body {
    /// Called at the start of each element (ASCII: one element per line).
    fn begin_element(&mut self, _what: &Location) -> Result<(), ReadErrorKind> {
        Ok(())
    }
    fn value(&mut self, ty: Scalar, what: &Location) -> Result<Value, ReadErrorKind>;
    /// Called at the end of each element.
    fn end_element(&mut self, _what: &Location) -> Result<(), ReadErrorKind> {
        Ok(())
    }
    fn remaining(&self) -> usize;
}

struct BinaryBody<'i, 'a> {
    input: &'i mut Input<'a>,
    big: bool,
}

impl Body for BinaryBody<'_, '_> {
    fn value(&mut self, ty: Scalar, what: &Location) -> Result<Value, ReadErrorKind> {
        let n = ty.size();
        let mut b = [0u8; 8];
        self.input.read_exact(&mut b[..n], &|| what.to_string())?;
        if self.big {
            b[..n].reverse();
        }
        Ok(match ty {
            Scalar::I8 => Value::Int(i64::from(b[0] as i8)),
            Scalar::U8 => Value::Int(i64::from(b[0])),
            Scalar::I16 => Value::Int(i64::from(i16::from_le_bytes([b[0], b[1]]))),
            Scalar::U16 => Value::Int(i64::from(u16::from_le_bytes([b[0], b[1]]))),
            Scalar::I32 => Value::Int(i64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
            Scalar::U32 => Value::Int(i64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
            Scalar::F32 => Value::Float(f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
            Scalar::F64 => Value::Float(f64::from_le_bytes(b)),
        })
    }

    fn remaining(&self) -> usize {
        usize::try_from(self.input.remaining()).unwrap_or(usize::MAX)
    }
}

/// The ASCII body: one element per line.
struct AsciiBody<'i, 'a> {
    input: &'i mut Input<'a>,
    /// The current element's line, and how far into it the values have been read.
    current: String,
    pos: usize,
}

impl AsciiBody<'_, '_> {
    fn next_token(&mut self) -> Option<&str> {
        let rest = &self.current[self.pos..];
        let start = rest.find(|c: char| !c.is_ascii_whitespace())?;
        let len = rest[start..].find(|c: char| c.is_ascii_whitespace()).unwrap_or(rest.len() - start);
        let (a, b) = (self.pos + start, self.pos + start + len);
        self.pos = b;
        Some(&self.current[a..b])
    }
}

impl Body for AsciiBody<'_, '_> {
    fn begin_element(&mut self, what: &Location) -> Result<(), ReadErrorKind> {
        loop {
            if !self.input.line(&mut self.current)? {
                return Err(ReadErrorKind::Truncated { what: format!("the file ends before {what}") });
            }
            self.pos = 0;
            if !self.current.trim().is_empty() {
                return Ok(());
            }
        }
    }

    fn value(&mut self, ty: Scalar, what: &Location) -> Result<Value, ReadErrorKind> {
        let line = self.input.line_number();
        // An element may not continue onto the next line.
        let Some(tok) = self.next_token() else {
            return Err(ReadErrorKind::Syntax {
                at: Location::Line(line),
                message: format!("{what} has too few values on its line"),
            });
        };
        let bad = || ReadErrorKind::Syntax {
            at: Location::Line(line),
            message: format!("{tok:?} in {what} is not a valid {ty:?} value"),
        };
        if ty.is_integer() {
            tok.parse::<i64>().map(Value::Int).map_err(|_| bad())
        } else if ty == Scalar::F32 {
            tok.parse::<f32>().map(|v| Value::Float(f64::from(v))).map_err(|_| bad())
        } else {
            tok.parse::<f64>().map(Value::Float).map_err(|_| bad())
        }
    }

    fn end_element(&mut self, what: &Location) -> Result<(), ReadErrorKind> {
        if self.next_token().is_some() {
            return Err(ReadErrorKind::Syntax {
                at: Location::Line(self.input.line_number()),
                message: format!("{what} has more values than its properties"),
            });
        }
        Ok(())
    }

    fn remaining(&self) -> usize {
        let here = self.current.len() - self.pos;
        usize::try_from(self.input.remaining()).unwrap_or(usize::MAX).saturating_add(here)
    }
}

fn header_error(line: usize, message: impl Into<String>) -> ReadErrorKind {
    ReadErrorKind::Syntax { at: Location::Line(line), message: message.into() }
}

/// The most header lines relic reads before `end_header`.
const MAX_HEADER_LINES: usize = 100_000;

/// Reads the header up to and including its `end_header` line; returns the encoding and the
/// elements. The body follows in `input`.
fn parse_header(input: &mut Input<'_>) -> Result<(Encoding, Vec<Element>), ReadErrorKind> {
    let mut line = String::new();
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let more = input.line(&mut line)?;
        let lineno = input.line_number();
        if lineno <= 1 && !(more && line.starts_with("ply")) {
            return Err(header_error(1, "not a PLY file (it does not start with \"ply\")"));
        }
        if !more {
            return Err(ReadErrorKind::Truncated { what: "the PLY header has no end_header".into() });
        }
        if lineno > MAX_HEADER_LINES {
            return Err(header_error(
                lineno,
                format!("the PLY header is longer than {MAX_HEADER_LINES} lines"),
            ));
        }
        let toks: Vec<&str> = line.split_whitespace().collect();
        match toks.as_slice() {
            ["end_header"] => break,
            [] | ["ply"] | ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, _version] => {
                encoding = Some(match *f {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::Little,
                    "binary_big_endian" => Encoding::Big,
                    _ => return Err(header_error(lineno, format!("unknown PLY format {f:?}"))),
                });
            }
            ["element", name, count] => {
                let count = count
                    .parse::<u64>()
                    .map_err(|_| header_error(lineno, format!("element count {count:?} is not a number")))?;
                elements.push(Element { name: name.to_string(), count, props: Vec::new(), line: lineno });
            }
            ["property", "list", count, item, name] => {
                let (Some(count), Some(item)) = (Scalar::parse(count), Scalar::parse(item)) else {
                    return Err(header_error(lineno, format!("unknown type in list property {name:?}")));
                };
                if !count.is_integer() {
                    return Err(header_error(
                        lineno,
                        format!("list property {name:?} has a non-integer count type"),
                    ));
                }
                let el =
                    elements.last_mut().ok_or_else(|| header_error(lineno, "property before any element"))?;
                el.props.push(Property::List { count, item, name: name.to_string() });
            }
            ["property", ty, name] => {
                let ty = Scalar::parse(ty)
                    .ok_or_else(|| header_error(lineno, format!("unknown property type {ty:?}")))?;
                let el =
                    elements.last_mut().ok_or_else(|| header_error(lineno, "property before any element"))?;
                el.props.push(Property::Scalar { ty, name: name.to_string() });
            }
            _ => return Err(header_error(lineno, format!("cannot read header line {line:?}"))),
        }
    }
    let encoding = encoding.ok_or_else(|| header_error(2, "the PLY header has no format line"))?;
    Ok((encoding, elements))
}

/// Reads a PLY file; returns the mesh and the encoding's name.
pub(super) fn read(input: &mut Input<'_>) -> Result<(Mesh, &'static str), ReadErrorKind> {
    let (encoding, elements) = parse_header(input)?;
    let name = match encoding {
        Encoding::Ascii => "ascii",
        Encoding::Little => "binary_little_endian",
        Encoding::Big => "binary_big_endian",
    };
    let mesh = match encoding {
        Encoding::Ascii => {
            let mut b = AsciiBody { input, current: String::new(), pos: 0 };
            read_elements(&elements, &mut b, true)?
        }
        Encoding::Little | Encoding::Big => {
            let mut b = BinaryBody { input, big: encoding == Encoding::Big };
            read_elements(&elements, &mut b, false)?
        }
    };
    Ok((mesh, name))
}

fn read_elements(elements: &[Element], body: &mut dyn Body, ascii: bool) -> Result<Mesh, ReadErrorKind> {
    let mut positions: Vec<[f32; 3]> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let mut have_vertices = false;
    let mut poly: Vec<u32> = Vec::new();
    for el in elements {
        // Check the count against what the rest of the file can hold before allocating.
        let min = if ascii {
            2 * el.props.len().max(1)
        } else {
            el.props.iter().map(Property::min_binary_size).sum::<usize>().max(1)
        };
        let max = (body.remaining() / min) as u64;
        if el.count > max {
            return Err(ReadErrorKind::CountTooLarge {
                what: format!("PLY element {:?} (header line {})", el.name, el.line),
                count: el.count,
                max,
            });
        }
        let is_vertex = el.name == "vertex";
        let is_face = el.name == "face";
        let xyz: Vec<Option<usize>> = el
            .props
            .iter()
            .map(|p| match (p, p.name()) {
                (Property::Scalar { .. }, "x") => Some(0),
                (Property::Scalar { .. }, "y") => Some(1),
                (Property::Scalar { .. }, "z") => Some(2),
                _ => None,
            })
            .collect();
        if is_vertex {
            for axis in 0..3 {
                if !xyz.contains(&Some(axis)) {
                    return Err(header_error(
                        el.line,
                        format!("the vertex element has no {} property", ["x", "y", "z"][axis]),
                    ));
                }
            }
            have_vertices = true;
            positions.reserve(el.count as usize);
        }
        let index_prop = el
            .props
            .iter()
            .position(|p| matches!(p, Property::List { name, .. } if name == "vertex_indices" || name == "vertex_index"));
        if is_face {
            if index_prop.is_none() {
                return Err(header_error(el.line, "the face element has no vertex_indices list"));
            }
            triangles.reserve(el.count as usize);
        }
        for i in 0..el.count {
            let what = Location::Element {
                what: if is_vertex {
                    "vertex"
                } else if is_face {
                    "face"
                } else {
                    "element"
                },
                index: i,
            };
            body.begin_element(&what)?;
            let mut p = [0f32; 3];
            for (k, prop) in el.props.iter().enumerate() {
                match prop {
                    Property::Scalar { ty, .. } => {
                        let v = body.value(*ty, &what)?;
                        if let (true, Some(axis)) = (is_vertex, xyz[k]) {
                            let f = match v {
                                Value::Int(x) => x as f64,
                                Value::Float(x) => x,
                            };
                            let f32v = f as f32;
                            if !f32v.is_finite() {
                                return Err(super::not_f32(what.clone(), f));
                            }
                            p[axis] = f32v;
                        }
                    }
                    Property::List { count, item, .. } => {
                        let n = match body.value(*count, &what)? {
                            Value::Int(n) if n >= 0 => n as u64,
                            _ => {
                                return Err(ReadErrorKind::Syntax {
                                    at: what.clone(),
                                    message: "negative list count".into(),
                                });
                            }
                        };
                        let is_index = is_face && Some(k) == index_prop;
                        if is_index && n < 3 {
                            return Err(ReadErrorKind::ShortFace { at: what.clone(), count: n });
                        }
                        if n as usize > body.remaining() {
                            return Err(ReadErrorKind::Truncated {
                                what: format!("{what} lists {n} values past the end of the file"),
                            });
                        }
                        poly.clear();
                        for _ in 0..n {
                            let v = body.value(*item, &what)?;
                            if is_index {
                                let idx = match v {
                                    Value::Int(x) => x,
                                    Value::Float(_) => {
                                        return Err(ReadErrorKind::Syntax {
                                            at: what.clone(),
                                            message: "face indices must be integers".into(),
                                        });
                                    }
                                };
                                if idx < 0 || idx > i64::from(u32::MAX) {
                                    return Err(ReadErrorKind::IndexOutOfRange {
                                        at: what.clone(),
                                        index: idx,
                                        vertex_count: positions.len() as u64,
                                    });
                                }
                                poly.push(idx as u32);
                            }
                        }
                        if is_index {
                            super::fan(&poly, &mut triangles);
                        }
                    }
                }
            }
            if is_vertex {
                positions.push(p);
            }
            body.end_element(&what)?;
        }
    }
    if !have_vertices {
        return Err(header_error(1, "the PLY file has no vertex element"));
    }
    let n = positions.len() as u64;
    if let Some(bad) = triangles.iter().position(|t| t.iter().any(|&i| u64::from(i) >= n)) {
        let index = triangles[bad].iter().copied().find(|&i| u64::from(i) >= n).unwrap_or(0);
        return Err(ReadErrorKind::IndexOutOfRange {
            at: Location::Element { what: "triangle", index: bad as u64 },
            index: i64::from(index),
            vertex_count: n,
        });
    }
    Ok(Mesh::new(positions, triangles)?)
}

/// Writes a binary little-endian PLY with `float` positions, optional `uchar` colours and a
/// `uchar`/`uint` face list, keeping vertex order. With colours and `faces` (see
/// [`super::write_mesh_with_faces`]), each face gets `uchar` colours too.
pub(super) fn write(
    out: &mut dyn Write,
    mesh: &Mesh,
    colors: Option<&[Rgb]>,
    faces: &[(u32, Rgb)],
) -> std::io::Result<()> {
    let face_colors = colors.filter(|_| !faces.is_empty());
    let mut header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by relic {}\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\n",
        crate::VERSION,
        mesh.vertex_count()
    );
    if colors.is_some() {
        header.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    header.push_str(&format!(
        "element face {}\nproperty list uchar uint vertex_indices\n",
        mesh.triangle_count()
    ));
    if face_colors.is_some() {
        header.push_str("property uchar red\nproperty uchar green\nproperty uchar blue\n");
    }
    header.push_str("end_header\n");
    out.write_all(header.as_bytes())?;
    let mut buf = Vec::with_capacity(1 << 16);
    for (i, p) in mesh.positions().iter().enumerate() {
        for c in p {
            buf.extend_from_slice(&c.to_le_bytes());
        }
        if let Some(c) = colors {
            buf.extend_from_slice(&c[i]);
        }
        if buf.len() > 60_000 {
            out.write_all(&buf)?;
            buf.clear();
        }
    }
    let mut own = faces.iter().peekable();
    for (n, t) in mesh.triangles().iter().enumerate() {
        buf.push(3);
        for i in t {
            buf.extend_from_slice(&i.to_le_bytes());
        }
        if let Some(c) = face_colors {
            while own.peek().is_some_and(|&&(f, _)| (f as usize) < n) {
                own.next();
            }
            let rgb = match own.peek() {
                Some(&&(f, rgb)) if f as usize == n => rgb,
                _ => {
                    let sum = |k: usize| t.iter().map(|&i| u32::from(c[i as usize][k])).sum::<u32>();
                    [0, 1, 2].map(|k| ((sum(k) + 1) / 3) as u8)
                }
            };
            buf.extend_from_slice(&rgb);
        }
        if buf.len() > 60_000 {
            out.write_all(&buf)?;
            buf.clear();
        }
    }
    out.write_all(&buf)
}
