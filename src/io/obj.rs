//! Wavefront OBJ: `v` and `f` lines; the other standard statements (normals, texture
//! coordinates, groups, objects, materials, lines, free-form geometry) are skipped, and lines of
//! an unknown kind are skipped with a warning.
//!
//! Vertex indices are global to the file: the file's i-th `v` line is vertex i, whatever object
//! or group its faces sit in. Negative indices count back from the last `v` line read so far.

use super::{Input, Location, ReadErrorKind, parse_f32};
use crate::mesh::Mesh;
use std::io::Write;

/// The OBJ statements relic skips without a word.
const KNOWN: &[&str] = &[
    "vn",
    "vt",
    "vp",
    "g",
    "o",
    "s",
    "mg",
    "usemtl",
    "mtllib",
    "l",
    "p",
    "cstype",
    "deg",
    "bmat",
    "step",
    "curv",
    "curv2",
    "surf",
    "parm",
    "trim",
    "hole",
    "scrv",
    "sp",
    "end",
    "con",
    "bevel",
    "c_interp",
    "d_interp",
    "lod",
    "shadow_obj",
    "trace_obj",
    "ctech",
    "stech",
    "call",
    "csh",
];

/// Reads an OBJ file a line at a time, keeping the file's vertex order; also returns a warning
/// when lines of an unknown kind were skipped.
pub(super) fn read(input: &mut Input<'_>) -> Result<(Mesh, Vec<String>), ReadErrorKind> {
    // Lines of an unknown kind: how many, and the first one's number and keyword.
    let mut unknown: (u64, Option<(usize, String)>) = (0, None);
    let mut positions: Vec<[f32; 3]> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    // (first triangle, line) of each face with a forward reference, checked at the end.
    let mut pending: Vec<(usize, usize, i64)> = Vec::new();
    let mut poly: Vec<u32> = Vec::new();
    let mut line = String::new();
    while input.line(&mut line)? {
        let lineno = input.line_number();
        let at = || Location::Line(lineno);
        let mut toks = line.split_whitespace();
        match toks.next() {
            Some("v") => {
                let mut p = [0f32; 3];
                for v in &mut p {
                    let tok = toks.next().ok_or_else(|| ReadErrorKind::Syntax {
                        at: at(),
                        message: "a v line needs 3 coordinates".into(),
                    })?;
                    *v = parse_f32(tok, at())?;
                }
                positions.push(p);
            }
            Some("f") => {
                poly.clear();
                let mut max_forward: Option<i64> = None;
                for tok in toks {
                    let first = tok.split('/').next().unwrap_or("");
                    let idx: i64 = first.parse().map_err(|_| ReadErrorKind::Syntax {
                        at: at(),
                        message: format!("face vertex {tok:?} is not an index"),
                    })?;
                    let n = positions.len() as i64;
                    let resolved = if idx > 0 {
                        idx - 1
                    } else if idx < 0 {
                        n + idx
                    } else {
                        -1
                    };
                    if resolved < 0 || resolved > i64::from(u32::MAX) {
                        return Err(ReadErrorKind::IndexOutOfRange {
                            at: at(),
                            index: idx,
                            vertex_count: n as u64,
                        });
                    }
                    if resolved >= n {
                        max_forward = Some(max_forward.map_or(idx, |m: i64| m.max(idx)));
                    }
                    poly.push(resolved as u32);
                }
                if poly.len() < 3 {
                    return Err(ReadErrorKind::ShortFace { at: at(), count: poly.len() as u64 });
                }
                if let Some(idx) = max_forward {
                    pending.push((triangles.len(), lineno, idx));
                }
                super::fan(&poly, &mut triangles);
            }
            Some(word) if word.starts_with('#') || KNOWN.contains(&word) => {}
            Some(word) => {
                unknown.0 += 1;
                if unknown.1.is_none() {
                    let shown: String = word.chars().take(40).collect();
                    unknown.1 = Some((lineno, shown));
                }
            }
            None => {}
        }
    }
    let n = positions.len() as u64;
    for &(_, line, idx) in &pending {
        if idx as u64 > n {
            return Err(ReadErrorKind::IndexOutOfRange {
                at: Location::Line(line),
                index: idx,
                vertex_count: n,
            });
        }
    }
    let mut warnings = Vec::new();
    if let (n, Some((line, word))) = unknown {
        warnings.push(format!(
            "{n} line{} of unknown kind skipped (first: line {line} `{word}`)",
            if n == 1 { "" } else { "s" }
        ));
    }
    Ok((Mesh::new(positions, triangles)?, warnings))
}

/// Writes `v` lines in vertex order with the shortest text that reads back to the same `f32`,
/// then 1-based `f` lines.
pub(super) fn write(out: &mut dyn Write, mesh: &Mesh) -> std::io::Result<()> {
    writeln!(out, "# written by relic {}", crate::VERSION)?;
    writeln!(out, "# {} vertices, {} triangles", mesh.vertex_count(), mesh.triangle_count())?;
    for p in mesh.positions() {
        // Rust's float formatting prints the shortest decimal that round-trips.
        writeln!(out, "v {} {} {}", p[0], p[1], p[2])?;
    }
    for t in mesh.triangles() {
        writeln!(out, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
    }
    Ok(())
}
