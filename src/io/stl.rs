//! STL: binary (detected by `84 + 50·n == file size`) or ASCII; welded on import.

use super::{Input, Location, ReadErrorKind, parse_f32};
use crate::mesh::{Mesh, canonical_zero};
use rustc_hash::FxHashMap;
use std::io::{Read, Write};

/// Reads an STL file, welding bit-identical positions in first-occurrence order.
///
/// Binary when the file's size is `84 + 50·n` for the count `n` in its header; ASCII when it
/// starts with `solid` (in any case) and its first 84 bytes are text (a binary header may start
/// with `solid` too, but its count holds a zero byte). ASCII keywords are read in any case.
pub(super) fn read(input: &mut Input<'_>) -> Result<(Mesh, &'static str, Option<u64>), ReadErrorKind> {
    let len = input.remaining();
    let head = input.read_up_to(84)?;
    let count =
        (head.len() == 84).then(|| u64::from(u32::from_le_bytes([head[80], head[81], head[82], head[83]])));
    if let Some(n) = count {
        if 84 + 50 * n == len {
            let (m, c) = read_binary(input, n as usize)?;
            return Ok((m, "binary", Some(c)));
        }
    }
    // After a UTF-8 byte order mark and white space.
    let bom = if head.starts_with(b"\xef\xbb\xbf") { 3 } else { 0 };
    let start = head[bom..].iter().position(|b| !b.is_ascii_whitespace()).map_or(head.len(), |p| bom + p);
    let text = match std::str::from_utf8(&head) {
        Ok(_) => true,
        // A character cut by the 84-byte boundary is still text.
        Err(e) => e.error_len().is_none(),
    };
    let solid = head[start..].get(..5).is_some_and(|w| w.eq_ignore_ascii_case(b"solid"));
    if solid && text && !head.contains(&0) {
        let mut rest = (&head[..]).chain(&mut *input.r);
        let (m, c) = parse_ascii(&mut Input::new(&mut rest, len))?;
        return Ok((m, "ascii", Some(c)));
    }
    match count {
        None => Err(ReadErrorKind::Truncated {
            what: format!(
                "a binary STL needs at least 84 bytes, the file has {len}, and it is not ASCII STL"
            ),
        }),
        Some(n) => Err(ReadErrorKind::Truncated {
            what: format!(
                "binary STL header announces {n} triangles ({} bytes), but the file has {len} bytes{}",
                84 + 50 * n,
                if solid {
                    "; the file starts like ASCII STL (`solid`), but its first 84 bytes are not \
                     plain text (a zero byte or a broken UTF-8 character)"
                } else {
                    ""
                }
            ),
        }),
    }
}

/// Triangles read per block when streaming.
const BLOCK: usize = 4096;

/// Reads the `n` 50-byte triangle records of a binary STL from `r` (the header already read),
/// a block at a time: the file is never held whole.
fn read_binary(r: &mut Input<'_>, n: usize) -> Result<(Mesh, u64), ReadErrorKind> {
    let mut welder = Welder::with_capacity(n / 2 + 16);
    let mut triangles = Vec::with_capacity(n);
    let mut block = vec![0u8; 50 * BLOCK.min(n.max(1))];
    let mut t = 0;
    while t < n {
        let m = BLOCK.min(n - t);
        let buf = &mut block[..50 * m];
        r.read_exact(buf, &|| format!("triangle {t}"))?;
        for rec in buf.chunks_exact(50) {
            let mut tri = [0u32; 3];
            for (k, slot) in tri.iter_mut().enumerate() {
                let mut p = [0f32; 3];
                for (c, v) in p.iter_mut().enumerate() {
                    let o = 12 + 12 * k + 4 * c;
                    *v = f32::from_le_bytes([rec[o], rec[o + 1], rec[o + 2], rec[o + 3]]);
                    if !v.is_finite() {
                        return Err(ReadErrorKind::NonFinite {
                            at: Location::Element { what: "triangle", index: t as u64 },
                            value: f64::from(*v),
                        });
                    }
                }
                *slot = welder.index(p);
            }
            triangles.push(tri);
            t += 1;
        }
    }
    let Welder { map, positions } = welder;
    drop(map);
    let mesh = Mesh::new(positions, triangles)?;
    Ok((mesh, 3 * n as u64))
}

fn parse_ascii(input: &mut Input<'_>) -> Result<(Mesh, u64), ReadErrorKind> {
    let mut welder = Welder::with_capacity(1024);
    let mut triangles = Vec::new();
    let mut corners: Vec<u32> = Vec::with_capacity(3);
    let mut facet_line = 0;
    let mut in_facet = false;
    let syntax = |line: usize, message: String| ReadErrorKind::Syntax { at: Location::Line(line), message };
    let mut line = String::new();
    while input.line(&mut line)? {
        let lineno = input.line_number();
        let mut toks = line.split_whitespace();
        let Some(word) = toks.next() else { continue };
        let lower = word.to_ascii_lowercase();
        match lower.as_str() {
            "solid" | "endsolid" | "outer" | "endloop" => {}
            "facet" => {
                if in_facet {
                    return Err(syntax(lineno, "facet inside a facet (missing endfacet)".into()));
                }
                in_facet = true;
                facet_line = lineno;
                corners.clear();
            }
            "vertex" => {
                if !in_facet {
                    return Err(syntax(lineno, "vertex outside a facet".into()));
                }
                let mut p = [0f32; 3];
                for v in &mut p {
                    let tok =
                        toks.next().ok_or_else(|| syntax(lineno, "vertex needs 3 coordinates".into()))?;
                    *v = parse_f32(tok, Location::Line(lineno))?;
                }
                corners.push(welder.index(p));
            }
            "endfacet" => {
                if !in_facet {
                    return Err(syntax(lineno, "endfacet without facet".into()));
                }
                in_facet = false;
                if corners.len() < 3 {
                    return Err(ReadErrorKind::ShortFace {
                        at: Location::Line(facet_line),
                        count: corners.len() as u64,
                    });
                }
                super::fan(&corners, &mut triangles);
            }
            _ => {
                return Err(syntax(lineno, format!("unexpected {word:?} in ASCII STL")));
            }
        }
    }
    if in_facet {
        return Err(ReadErrorKind::Truncated {
            what: format!("the facet at line {facet_line} has no endfacet"),
        });
    }
    let corners = triangles.len() as u64 * 3;
    let mesh = Mesh::new(welder.positions, triangles)?;
    Ok((mesh, corners))
}

/// Merges bit-identical positions (after `-0.0` → `+0.0`), numbering them in first-occurrence order.
struct Welder {
    map: FxHashMap<[u32; 3], u32>,
    positions: Vec<[f32; 3]>,
}

impl Welder {
    fn with_capacity(n: usize) -> Self {
        Welder {
            map: FxHashMap::with_capacity_and_hasher(n, Default::default()),
            positions: Vec::with_capacity(n),
        }
    }

    fn index(&mut self, p: [f32; 3]) -> u32 {
        let p = p.map(canonical_zero);
        let key = p.map(f32::to_bits);
        let next = self.positions.len() as u32;
        *self.map.entry(key).or_insert_with(|| {
            self.positions.push(p);
            next
        })
    }
}

/// Writes a binary STL: an 80-byte header, the count, and per triangle its unit normal and corners.
pub(super) fn write(out: &mut dyn Write, mesh: &Mesh) -> std::io::Result<()> {
    let mut header = [b' '; 80];
    let label = format!("relic {} binary STL", crate::VERSION);
    header[..label.len()].copy_from_slice(label.as_bytes());
    out.write_all(&header)?;
    out.write_all(&(mesh.triangle_count() as u32).to_le_bytes())?;
    let pos = mesh.positions();
    let mut rec = [0u8; 50];
    for t in mesh.triangles() {
        let [a, b, c] = t.map(|i| pos[i as usize]);
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let mut n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
        let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        if l > 0.0 {
            n = n.map(|x| x / l);
        }
        for (k, val) in n.iter().chain(a.iter()).chain(b.iter()).chain(c.iter()).enumerate() {
            rec[4 * k..4 * k + 4].copy_from_slice(&val.to_le_bytes());
        }
        out.write_all(&rec)?;
    }
    Ok(())
}
