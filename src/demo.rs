//! The synthetic fragmented rib of `relic demo`: a curved tube about 134 mm long, broken into
//! six fragments along irregular fracture surfaces, each fragment displaced by a small known
//! rigid motion as taphonomy would, with a few pieces missing along the fracture edges.
//!
//! Generation is deterministic from the seed on every machine: trigonometry goes through the
//! `libm` crate, not the platform's maths library, and the rest is + − × ÷ in a fixed order.
//! The ground truth (the undisplaced fragments in the same vertex order, and each fragment's
//! motion) comes with it, so a restoration can be scored against it.

use crate::mesh::{Mesh, MeshError};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Length of the rib's centre line (mm).
pub const LENGTH_MM: f64 = 134.0;
/// Radius of the centre line's arc (mm).
pub const ARC_RADIUS_MM: f64 = 75.0;
/// Where the rib is broken, along the centre line (mm from the head end).
pub const BREAKS_MM: [f64; 5] = [20.0, 43.0, 66.0, 90.0, 112.0];
/// The scale taphonomic swelling applied to the whole rib (the restoration scales by its inverse, 0.98).
pub const SWELLING: f64 = 1.0 / 0.98;

/// What to build.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RibParams {
    /// Seed of the fracture surfaces and the displacements' small variations.
    pub seed: u64,
    /// Approximate number of vertices.
    pub vertices: usize,
}

impl Default for RibParams {
    fn default() -> Self {
        RibParams { seed: 1, vertices: 50_000 }
    }
}

/// A rigid motion with its parameters as a paleontologist would state them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Motion {
    /// Rotation angle (degrees) about `axis` through `pivot`.
    pub angle_deg: f64,
    /// Unit rotation axis.
    pub axis: [f64; 3],
    /// The point the rotation is about (mm).
    pub pivot: [f64; 3],
    /// Translation after the rotation (mm).
    pub translation: [f64; 3],
}

/// One fragment of the synthetic rib and how it was displaced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Fragment {
    /// 1-based fragment number (fragment 1 is the frame of reference).
    pub number: usize,
    /// Centre-line interval (mm from the head end).
    pub s_range_mm: [f64; 2],
    /// Its vertices: `first..end` in mesh vertex order.
    pub vertex_range: [u32; 2],
    /// Its centre line's start and end points before displacement (mm): a segment's head and tail.
    pub axis_points: [[f64; 3]; 2],
    /// Its motion relative to the previous fragment (none for fragment 1).
    pub relative: Option<Motion>,
    /// The full displacement: rows of a 4×4 matrix applied to the true position, swelling included
    /// (`chain · swelling`).
    pub absolute: [[f64; 4]; 4],
    /// The fragment's motions without the swelling: rows of the product of the relative motions
    /// of fragments 1 to this one.
    pub chain: [[f64; 4]; 4],
}

/// The ground truth of a synthetic rib.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GroundTruth {
    /// The seed.
    pub seed: u64,
    /// Centre-line length (mm).
    pub length_mm: f64,
    /// The uniform scale swelling applied about the head end's centre, before the fragments moved.
    pub swelling: f64,
    /// The fragments.
    pub fragments: Vec<Fragment>,
    /// Number of edge pieces cut away (each a strip of quads at a fracture edge).
    pub missing_pieces: usize,
}

/// A generated rib: the fragmented (displaced) mesh, the true mesh in the same vertex order,
/// and the ground truth.
#[derive(Debug, Clone)]
pub struct Rib {
    /// The delineated mesh a CT scan of the fossil would give.
    pub fragmented: Mesh,
    /// The same vertices where they were in life.
    pub truth: Mesh,
    /// The fragments and their motions.
    pub ground_truth: GroundTruth,
    /// The bone in life, missing pieces included: the vertices of `truth`, then those of
    /// `missing`; the triangles of `truth`, then those of `missing`.
    pub complete: Mesh,
    /// What the missing pieces were (in life), for a reconstruction to rebuild.
    pub missing: Missing,
}

/// A vertex of a missing piece: one the fragmented mesh has, or one that was lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PatchRef {
    /// A vertex of the fragmented mesh.
    Existing(u32),
    /// The k-th lost vertex.
    New(u32),
}

impl PatchRef {
    /// The vertex index in a mesh that appends the lost vertices after `existing` vertices.
    pub fn index(self, existing: u32) -> u32 {
        match self {
            PatchRef::Existing(v) => v,
            PatchRef::New(k) => existing + k,
        }
    }
}

/// The missing pieces: the lost vertices (positions in life) and the lost triangles.
#[derive(Debug, Clone, PartialEq)]
pub struct Missing {
    /// Positions in life of the vertices only missing triangles used.
    pub vertices: Vec<[f32; 3]>,
    /// The missing triangles.
    pub triangles: Vec<[PatchRef; 3]>,
}

/// A small deterministic generator (splitmix64).
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A number in [-1, 1).
    fn signed(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

type V3 = [f64; 3];

fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
fn scale(a: V3, k: f64) -> V3 {
    [a[0] * k, a[1] * k, a[2] * k]
}
fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn normalize(a: V3) -> V3 {
    let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    scale(a, 1.0 / l)
}

/// The centre line and its frame at arc length `s`: point, tangent, normal, binormal.
fn frame(s: f64) -> (V3, V3, V3, V3) {
    let rise = 0.04; // a slight helix: 0.04 mm up per mm along
    let th = s / ARC_RADIUS_MM;
    let (sn, cs) = (libm::sin(th), libm::cos(th));
    let c = [ARC_RADIUS_MM * cs, ARC_RADIUS_MM * sn, rise * s];
    let t = normalize([-sn, cs, rise]);
    let n = [-cs, -sn, 0.0];
    let b = normalize(cross(t, n));
    let n = cross(b, t);
    (c, t, n, b)
}

/// The cross-section's semi-axes and twist at `s`: it tapers and twists towards the tail end.
fn section(s: f64) -> (f64, f64, f64) {
    let u = s / LENGTH_MM;
    (5.5 * (1.0 - 0.35 * u), 2.5 * (1.0 - 0.3 * u), 0.5 * u)
}

/// An irregular fracture surface: offset along the centre line as a function of the angle.
struct Fracture {
    terms: [(f64, f64, f64); 3], // (frequency, amplitude mm, phase)
}

impl Fracture {
    fn new(rng: &mut Rng) -> Self {
        let mut t =
            |f: f64, a: f64| (f, a * (0.75 + 0.25 * rng.signed()), std::f64::consts::PI * rng.signed());
        Fracture { terms: [t(1.0, 0.9), t(2.0, 0.45), t(5.0, 0.2)] }
    }

    fn offset(&self, alpha: f64) -> f64 {
        self.terms.iter().map(|&(f, a, p)| a * libm::sin(f * alpha + p)).sum()
    }
}

fn rotation(axis: V3, angle_deg: f64) -> [[f64; 3]; 3] {
    let [x, y, z] = normalize(axis);
    let a = angle_deg.to_radians();
    let (s, c) = (libm::sin(a), libm::cos(a));
    let k = 1.0 - c;
    [
        [c + x * x * k, x * y * k - z * s, x * z * k + y * s],
        [y * x * k + z * s, c + y * y * k, y * z * k - x * s],
        [z * x * k - y * s, z * y * k + x * s, c + z * z * k],
    ]
}

type M4 = [[f64; 4]; 4];

fn identity() -> M4 {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

fn mul(a: &M4, b: &M4) -> M4 {
    let mut m = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            m[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

fn motion_matrix(m: &Motion) -> M4 {
    let r = rotation(m.axis, m.angle_deg);
    let mut out = identity();
    // p' = R (p - pivot) + pivot + t
    for i in 0..3 {
        out[i][..3].copy_from_slice(&r[i]);
        out[i][3] = m.pivot[i] - (0..3).map(|k| r[i][k] * m.pivot[k]).sum::<f64>() + m.translation[i];
    }
    out
}

fn apply(m: &M4, p: V3) -> V3 {
    let mut out = [0.0; 3];
    for (i, o) in out.iter_mut().enumerate() {
        *o = m[i][0] * p[0] + m[i][1] * p[1] + m[i][2] * p[2] + m[i][3];
    }
    out
}

/// Builds the synthetic rib.
pub fn rib(params: RibParams) -> Result<Rib, MeshError> {
    let mut rng = Rng(params.seed ^ 0x005E_ED0F_0B0E);
    let perimeter = 2.0 * std::f64::consts::PI * ((4.5f64 * 4.5 + 2.1 * 2.1) / 2.0).sqrt();
    let m = (((params.vertices.max(500) as f64) * perimeter / LENGTH_MM).sqrt().round() as usize).max(8);
    let fractures: Vec<Fracture> = BREAKS_MM.iter().map(|_| Fracture::new(&mut rng)).collect();
    let bounds: Vec<f64> = std::iter::once(0.0).chain(BREAKS_MM).chain(std::iter::once(LENGTH_MM)).collect();

    // Taphonomic displacement of each fragment relative to the previous one, about the fracture.
    let jitter = |rng: &mut Rng, v: f64| v * (1.0 + 0.15 * rng.signed());
    let mut relatives: Vec<Option<Motion>> = vec![None];
    let plans: [(f64, V3, V3); 5] = [
        (0.0, [0.0, 0.0, 1.0], [0.2, 1.5, 0.6]),   // fragment 2: translated
        (0.0, [0.0, 0.0, 1.0], [-0.9, 1.2, -0.5]), // fragment 3: translated
        (8.2, [0.3, 0.2, 1.0], [0.6, 0.8, 0.4]),   // fragment 4: rotated, then translated
        (0.0, [0.0, 0.0, 1.0], [1.1, 0.9, 0.3]),   // fragment 5: translated
        (0.0, [0.0, 0.0, 1.0], [-0.4, 1.3, -0.8]), // fragment 6: translated
    ];
    for (k, &(angle, axis, t)) in plans.iter().enumerate() {
        let (pivot, _, _, _) = frame(BREAKS_MM[k]);
        relatives.push(Some(Motion {
            angle_deg: if angle == 0.0 { 0.0 } else { jitter(&mut rng, angle) },
            axis: normalize(axis),
            pivot,
            translation: t.map(|x| jitter(&mut rng, x)),
        }));
    }
    let (origin, _, _, _) = frame(0.0);
    let mut swell = identity();
    for i in 0..3 {
        swell[i][i] = SWELLING;
        swell[i][3] = origin[i] * (1.0 - SWELLING);
    }
    let mut chain = identity();
    let mut chains = Vec::new();
    let mut absolutes = Vec::new();
    for r in &relatives {
        if let Some(r) = r {
            chain = mul(&chain, &motion_matrix(r));
        }
        chains.push(chain);
        absolutes.push(mul(&chain, &swell));
    }

    // The topology first (the vertices numbered fragment by fragment, as generated), then the
    // positions, each computed once and stored straight at its place in first-use order: no
    // f64 copy of the rib, and the two meshes share one triangle list.
    let rings: Vec<usize> = (0..6)
        .map(|f| (((bounds[f + 1] - bounds[f]) * m as f64 / perimeter).round() as usize).max(2))
        .collect();
    let generated: usize = rings.iter().map(|r| (r + 1) * m + 2).sum();
    let mut triangles: Vec<[u32; 3]> = Vec::with_capacity(rings.iter().map(|r| 2 * (r + 1) * m).sum());
    let mut missing = 0;
    let mut removed: Vec<[u32; 3]> = Vec::new();
    let mut ranges = Vec::new();
    let mut first = 0u32;
    for (f, &rings) in rings.iter().enumerate() {
        let (s0, s1) = (bounds[f], bounds[f + 1]);
        let cap0 = first + ((rings + 1) * m) as u32;
        let cap1 = cap0 + 1;
        let idx = |j: usize, i: usize| first + (j * m + i % m) as u32;
        // A missing piece at the fracture edge of fragments 2 and 5: two rings of four quads,
        // and with them the three vertices only they used.
        let gap = match f {
            _ if rings < 4 => None,
            1 => Some((0usize, m / 3)),
            4 => Some((rings - 2, (2 * m) / 3)),
            _ => None,
        };
        if gap.is_some() {
            missing += 1;
        }
        for j in 0..rings {
            for i in 0..m {
                let (a, b, c, d) = (idx(j, i), idx(j, i + 1), idx(j + 1, i + 1), idx(j + 1, i));
                if let Some((gj, gi)) = gap {
                    if (gj..gj + 2).contains(&j) && (gi..gi + 4).contains(&i) {
                        removed.push([a, b, c]);
                        removed.push([a, c, d]);
                        continue;
                    }
                }
                triangles.push([a, b, c]);
                triangles.push([a, c, d]);
            }
        }
        for i in 0..m {
            triangles.push([cap0, idx(0, i + 1), idx(0, i)]);
            triangles.push([cap1, idx(rings, i), idx(rings, i + 1)]);
        }
        ranges.push((first, cap1 + 1, s0, s1));
        first = cap1 + 1;
    }

    // Number vertices in first-use order, so a binary STL of the mesh welds back to this order.
    let mut order = vec![u32::MAX; generated];
    let mut next = 0u32;
    for t in &mut triangles {
        for i in t.iter_mut() {
            if order[*i as usize] == u32::MAX {
                order[*i as usize] = next;
                next += 1;
            }
            *i = order[*i as usize];
        }
    }
    let used = next as usize;
    // The generated vertices no triangle uses (the lost ones), in generation order.
    let lost_old: Vec<u32> = (0..generated as u32).filter(|&old| order[old as usize] == u32::MAX).collect();
    let mut truth_pos = vec![[0f32; 3]; used];
    let mut frag_pos = vec![[0f32; 3]; used];
    let mut lost: Vec<[f32; 3]> = Vec::with_capacity(lost_old.len());
    for (f, &rings) in rings.iter().enumerate() {
        let (s0, s1) = (bounds[f], bounds[f + 1]);
        let first = ranges[f].0 as usize;
        let start_fracture = f.checked_sub(1).map(|i| &fractures[i]);
        let end_fracture = fractures.get(f);
        let mut place = |old: usize, p: V3| {
            if order[old] == u32::MAX {
                lost.push(p.map(|x| x as f32));
            } else {
                let new = order[old] as usize;
                truth_pos[new] = p.map(|x| x as f32);
                frag_pos[new] = apply(&absolutes[f], p).map(|x| x as f32);
            }
        };
        for j in 0..=rings {
            let t = j as f64 / rings as f64;
            for i in 0..m {
                let alpha = 2.0 * std::f64::consts::PI * i as f64 / m as f64;
                let d0 = start_fracture.map_or(0.0, |fr| fr.offset(alpha));
                let d1 = end_fracture.map_or(0.0, |fr| fr.offset(alpha));
                let s = s0 + (s1 - s0) * t + d0 * (1.0 - t) + d1 * t;
                let (c, _, n, b) = frame(s);
                let (a, bb, tw) = section(s);
                let (ca, sa) = (libm::cos(alpha), libm::sin(alpha));
                let (ct, st) = (libm::cos(tw), libm::sin(tw));
                let u = a * ca * ct - bb * sa * st;
                let v = a * ca * st + bb * sa * ct;
                place(first + j * m + i, add(c, add(scale(n, u), scale(b, v))));
            }
        }
        let cap0 = first + (rings + 1) * m;
        place(cap0, frame(s0).0);
        place(cap0 + 1, frame(s1).0);
    }
    let patch: Vec<[PatchRef; 3]> = removed
        .iter()
        .map(|t| {
            t.map(|old| match order[old as usize] {
                u32::MAX => PatchRef::New(lost_old.binary_search(&old).unwrap_or_default() as u32),
                new => PatchRef::Existing(new),
            })
        })
        .collect();
    let fragments = ranges
        .iter()
        .enumerate()
        .map(|(f, &(first, end, s0, s1))| Fragment {
            number: f + 1,
            s_range_mm: [s0, s1],
            vertex_range: [order[first as usize], order[end as usize - 1] + 1],
            axis_points: [frame(s0).0, frame(s1).0],
            relative: relatives[f].clone(),
            absolute: absolutes[f],
            chain: chains[f],
        })
        .collect();
    drop(order);
    let complete = {
        let mut pos = Vec::with_capacity(used + lost.len());
        pos.extend_from_slice(&truth_pos);
        pos.extend_from_slice(&lost);
        let mut tris = Vec::with_capacity(triangles.len() + patch.len());
        tris.extend_from_slice(&triangles);
        tris.extend(patch.iter().map(|t| t.map(|r| r.index(used as u32))));
        Mesh::new(pos, tris)?
    };
    let truth = Mesh::new(truth_pos, triangles)?;
    Ok(Rib {
        fragmented: truth.with_positions(frag_pos)?,
        truth,
        complete,
        missing: Missing { vertices: lost, triangles: patch },
        ground_truth: GroundTruth {
            seed: params.seed,
            length_mm: LENGTH_MM,
            swelling: SWELLING,
            fragments,
            missing_pieces: missing,
        },
    })
}

/// One step of the paper's rib workflow, as a preparator would give it (armature space, mm).
#[derive(Debug, Clone, PartialEq)]
pub struct DemoStep {
    /// The commit message, in the paper's words.
    pub message: String,
    /// The segment moved.
    pub segment: String,
    /// Rotation about the segment's head: unit axis (armature space) and degrees.
    pub rotate: Option<([f64; 3], f64)>,
    /// Translation of the segment's head (armature space, mm).
    pub translate: Option<[f64; 3]>,
    /// Uniform scale about the segment's head.
    pub scale: Option<f64>,
}

/// A segment per fragment, on the fragmented (displaced) rib: head and tail are the
/// fragment's centre-line ends where taphonomy left them; fragment 1 is the root and each
/// later one the child of the previous, not connected, so every fragment can be translated.
pub fn rib_segments(truth: &GroundTruth) -> Vec<crate::rig::formats::SegmentFile> {
    truth
        .fragments
        .iter()
        .map(|f| {
            let end = |p: [f64; 3]| apply(&f.absolute, p).map(|x| x as f32);
            crate::rig::formats::SegmentFile {
                name: format!("seg{}", f.number),
                head: end(f.axis_points[0]),
                tail: end(f.axis_points[1]),
                roll_deg: 0.0,
                parent: (f.number > 1).then(|| format!("seg{}", f.number - 1)),
                connect: false,
                inherit_rotation: true,
                inherit_scale: Default::default(),
                local_location: true,
                deform: true,
            }
        })
        .collect()
}

fn invert(m: &M4) -> M4 {
    // Rigid motions only (rotation + translation): the inverse is [Rᵀ | −Rᵀ t].
    let mut r = identity();
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = m[j][i];
        }
        r[i][3] = -(0..3).map(|k| m[k][i] * m[k][3]).sum::<f64>();
    }
    r
}

/// The paper's rib workflow on the synthetic rib, from its ground truth: "translate 2;
/// translate 3; rotate 4 then translate; translate 5; translate 6", then the small global scale
/// of fragment 1 that reverses the swelling. After every step, each restored fragment has moved
/// as a preparator who matched the fracture surfaces would move it.
pub fn rib_steps(truth: &GroundTruth) -> Vec<DemoStep> {
    let f = &truth.fragments;
    let mut steps = Vec::new();
    for k in 1..f.len() {
        // Before this step fragment k+1 sits as its predecessor's restoration left it
        // (deform = chain[k-1]⁻¹); afterwards it is restored too (deform = chain[k]⁻¹).
        let before = invert(&f[k - 1].chain);
        let after = invert(&f[k].chain);
        let head = apply(&f[k].absolute, f[k].axis_points[0]);
        let h0 = apply(&before, head);
        let h1 = apply(&after, head);
        let translate = [h1[0] - h0[0], h1[1] - h0[1], h1[2] - h0[2]];
        let rot = mul(&after, &invert(&before));
        let tr = rot[0][0] + rot[1][1] + rot[2][2];
        // libm, pinned in Cargo.toml, not the platform's acos: the angle goes into a recorded step.
        let angle = libm::acos(((tr - 1.0) / 2.0).clamp(-1.0, 1.0));
        let rotate = (angle > 1e-9).then(|| {
            let v = [rot[2][1] - rot[1][2], rot[0][2] - rot[2][0], rot[1][0] - rot[0][1]];
            (normalize(v), angle.to_degrees())
        });
        let n = f[k].number;
        let message =
            if rotate.is_some() { format!("rotate {n} then translate") } else { format!("translate {n}") };
        steps.push(DemoStep {
            message,
            segment: format!("seg{n}"),
            rotate,
            translate: Some(translate),
            scale: None,
        });
    }
    steps.push(DemoStep {
        message: format!("scale the rib by {:.2} to reverse swelling", 1.0 / truth.swelling),
        segment: "seg1".into(),
        rotate: None,
        translate: None,
        scale: Some(1.0 / truth.swelling),
    });
    steps
}

/// Per-vertex distance between two meshes with the same vertices: `(rms, max)` in mm.
///
/// Returns `None` when the vertex counts differ.
pub fn vertex_distance(a: &Mesh, b: &Mesh) -> Option<(f64, f64)> {
    position_distance(a.positions(), b.positions())
}

/// [`vertex_distance`] of two position lists: `(rms, max)` in mm, `None` when their lengths differ.
pub fn position_distance(a: &[[f32; 3]], b: &[[f32; 3]]) -> Option<(f64, f64)> {
    if a.len() != b.len() {
        return None;
    }
    let mut sum = 0.0f64;
    let mut max = 0.0f64;
    for (p, q) in a.iter().zip(b) {
        let d2: f64 = (0..3).map(|k| (f64::from(p[k]) - f64::from(q[k])).powi(2)).sum();
        sum += d2;
        max = max.max(d2);
    }
    Some(((sum / a.len().max(1) as f64).sqrt(), max.sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rib_is_deterministic_and_sized() {
        let a = rib(RibParams { seed: 7, vertices: 5_000 }).expect("rib");
        let b = rib(RibParams { seed: 7, vertices: 5_000 }).expect("rib");
        assert_eq!(crate::mesh::result_hash(&a.fragmented), crate::mesh::result_hash(&b.fragmented));
        let n = a.fragmented.vertex_count();
        assert!((4_000..6_500).contains(&n), "{n} vertices");
        assert!(a.fragmented.is_stl_order());
        let s = crate::mesh::stats(&a.fragmented);
        assert_eq!(s.components, 6);
        // Two missing pieces of two by four quads each: two loops of 12 edges, 3 vertices lost each.
        assert_eq!(s.boundary_edges, 24);
        assert_eq!(a.missing.vertices.len(), 6);
        assert_eq!(a.missing.triangles.len(), 32);
        let c = crate::mesh::stats(&a.complete);
        assert_eq!((c.boundary_edges, c.components), (0, 6));
        let (rms, max) = vertex_distance(&a.fragmented, &a.truth).expect("same vertices");
        assert!(rms > 0.5 && max < 15.0, "rms {rms} max {max}");
        // Fragment 1 is only swollen: its vertices stay within a few mm of the truth.
        let f1 = &a.ground_truth.fragments[0];
        assert_eq!(f1.vertex_range[0], 0);
        let c = rib(RibParams { seed: 8, vertices: 5_000 }).expect("rib");
        assert_ne!(crate::mesh::result_hash(&a.fragmented), crate::mesh::result_hash(&c.fragmented));
    }
}
