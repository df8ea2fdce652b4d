//! Weights without a brush: automatic fragment weights, and the weight split of a plastic
//! (subdivide) step. Both use only + − × ÷ √ and run in a fixed order, so they are
//! deterministic; both scale linearly with the vertex count.

use super::math::{self, V3};
use super::{Group, Rig, RigError, Weights};
use crate::mesh::Mesh;
use rayon::prelude::*;

/// Distance from `p` to the segment `a`–`b` (f64).
fn dist_to_segment(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let ap = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
    let l2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    let t =
        if l2 > 0.0 { ((ap[0] * ab[0] + ap[1] * ab[1] + ap[2] * ab[2]) / l2).clamp(0.0, 1.0) } else { 0.0 };
    let d = [ap[0] - ab[0] * t, ap[1] - ab[1] * t, ap[2] - ab[2] * t];
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

fn f64v(v: V3) -> [f64; 3] {
    v.map(f64::from)
}

fn sub3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot3(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn lerp3(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t]
}

fn unit3(a: [f64; 3]) -> Option<[f64; 3]> {
    let l = dot3(a, a).sqrt();
    (l > 1e-12).then(|| a.map(|x| x / l))
}

/// The closest points of segments `p1`–`q1` and `p2`–`q2` (Ericson, *Real-Time Collision
/// Detection*, 5.1.9), in f64 with + − × ÷ only.
fn closest_points(p1: [f64; 3], q1: [f64; 3], p2: [f64; 3], q2: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let (d1, d2, r) = (sub3(q1, p1), sub3(q2, p2), sub3(p1, p2));
    let (a, e, f) = (dot3(d1, d1), dot3(d2, d2), dot3(d2, r));
    let eps = 1e-18;
    let (s, t) = if a <= eps && e <= eps {
        (0.0, 0.0)
    } else if a <= eps {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let c = dot3(d1, r);
        if e <= eps {
            ((-c / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = dot3(d1, d2);
            let denom = a * e - b * b;
            let mut s = if denom > eps { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (lerp3(p1, q1, s), lerp3(p2, q2, t))
}

/// A plane: a point on it and its unit normal (armature space, f64).
pub type Plane = ([f64; 3], [f64; 3]);

/// The plane that parts segment 1's vertices from segment 2's: a point on it and its unit
/// normal, pointing towards segment 2. Segments apart: the plane halfway between their closest
/// points, facing from one to the other. Segments that touch (a joint): the plane through the
/// point of contact that bisects the angle between them (for a straight chain, the plane across
/// the joint). `None` when the segments overlap along a line.
pub fn parting_plane(s1: ([f64; 3], [f64; 3]), s2: ([f64; 3], [f64; 3])) -> Option<Plane> {
    let (c1, c2) = closest_points(s1.0, s1.1, s2.0, s2.1);
    let gap = sub3(c2, c1);
    if dot3(gap, gap).sqrt() > 1e-6 {
        return unit3(gap).map(|n| (lerp3(c1, c2, 0.5), n));
    }
    // Touching at c1: each segment's direction away from the contact, towards its far part.
    let away = |(h, t): ([f64; 3], [f64; 3])| {
        let mid = lerp3(h, t, 0.5);
        unit3(sub3(mid, c1))
    };
    let (u1, u2) = (away(s1)?, away(s2)?);
    unit3(sub3(u2, u1)).map(|n| (c1, n))
}

/// What [`auto_weights`] decided, for the commit record.
#[derive(Debug, Clone, PartialEq)]
pub struct AutoSummary {
    /// Connected components of the mesh.
    pub components: usize,
    /// Per deforming segment (rig order): its name and the vertices it weighs.
    pub vertices_per_segment: Vec<(String, u64)>,
    /// Vertices in a blend zone (two segments).
    pub blended_vertices: u64,
}

/// Assigns weights by fragment: every connected component goes to the segment(s) whose midpoint
/// lies nearest to one of its vertices; a component with one segment is weighted 1.0 to it, a
/// component shared by several is split by nearest segment, blended linearly across a band
/// `blend_mm` wide (in millimetres, measured across the plane that parts the two nearest
/// segments: at a joint of a straight chain, along the chain) — from 1 : 0 at one edge of the
/// band through 1/2 : 1/2 on the plane to 0 : 1 at the other; a component no segment claims
/// goes wholly to its nearest segment.
pub fn auto_weights(mesh: &Mesh, rig: &Rig, blend_mm: f64) -> Result<(Weights, AutoSummary), RigError> {
    let segs: Vec<usize> = (0..rig.segments.len()).filter(|&i| rig.segments[i].deform).collect();
    if segs.is_empty() {
        return Err(RigError::Invalid("the rig has no deforming segment to weigh vertices to".into()));
    }
    if !(blend_mm.is_finite() && blend_mm >= 0.0) {
        return Err(RigError::Invalid(format!("--blend {blend_mm} must be a distance of 0 mm or more")));
    }
    // A vertex's position in armature space, computed where it is used (the same + − × ÷ each
    // time): no per-vertex table of positions or of distances to the segments is held.
    let point = |v: usize| f64v(math::xform(&rig.premat, mesh.positions()[v]));
    let ends: Vec<([f64; 3], [f64; 3])> =
        segs.iter().map(|&i| (f64v(rig.segments[i].head), f64v(rig.segments[i].tail))).collect();
    let dist = |p: [f64; 3], k: usize| dist_to_segment(p, ends[k].0, ends[k].1);
    let roots = crate::mesh::vertex_components(mesh);
    let used = mesh.vertices_used();
    // Each segment claims the component of the vertex nearest its midpoint (ties: lowest index).
    let mut claims: std::collections::BTreeMap<u32, Vec<usize>> = Default::default();
    for (k, (a, b)) in ends.iter().enumerate() {
        let mid = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0, (a[2] + b[2]) / 2.0];
        let best = (0..mesh.vertex_count())
            .into_par_iter()
            .filter(|&v| used[v])
            .map(|v| {
                let p = point(v);
                let d = (p[0] - mid[0]).powi(2) + (p[1] - mid[1]).powi(2) + (p[2] - mid[2]).powi(2);
                (d, v)
            })
            .min_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        if let Some((_, v)) = best {
            claims.entry(roots[v]).or_default().push(k);
        }
    }
    // Unclaimed components: their nearest segment (smallest distance over their vertices).
    let mut nearest_of_component: std::collections::BTreeMap<u32, (f64, usize)> = Default::default();
    for v in 0..mesh.vertex_count() {
        if claims.contains_key(&roots[v]) {
            continue;
        }
        let p = point(v);
        let (k, dk) = (0..ends.len())
            .map(|k| dist(p, k))
            .enumerate()
            .fold((0, f64::INFINITY), |acc, (k, x)| if x < acc.1 { (k, x) } else { acc });
        let e = nearest_of_component.entry(roots[v]).or_insert((f64::INFINITY, 0));
        if dk < e.0 {
            *e = (dk, k);
        }
    }
    // For every pair of segments, the plane that parts them.
    let planes: Vec<Vec<Option<Plane>>> =
        ends.iter().map(|&a| ends.iter().map(|&b| parting_plane(a, b)).collect()).collect();
    let mut entries: Vec<Vec<(u32, f32)>> = vec![Vec::new(); segs.len()];
    let mut blended = 0u64;
    for v in 0..mesh.vertex_count() {
        let r = roots[v];
        let cands: Vec<usize> = match claims.get(&r) {
            Some(c) => c.clone(),
            None => vec![nearest_of_component.get(&r).map_or(0, |&(_, k)| k)],
        };
        if cands.len() == 1 {
            entries[cands[0]].push((v as u32, 1.0));
            continue;
        }
        let p = point(v);
        let mut order: Vec<(f64, usize)> = cands.iter().map(|&k| (dist(p, k), k)).collect();
        order.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
        let (k1, k2) = (order[0].1, order[1].1);
        // The signed distance (mm) from the plane that parts the two nearest segments,
        // positive on the second one's side: the blend zone is the slab |s| < blend/2.
        let s = planes[k1][k2].map(|(o, n)| dot3(sub3(p, o), n));
        match s {
            Some(s) if blend_mm > 0.0 && s.abs() < blend_mm / 2.0 => {
                let w2 = (0.5 + s / blend_mm) as f32;
                let w1 = 1.0 - w2;
                if w1 > 0.0 {
                    entries[k1].push((v as u32, w1));
                }
                if w2 > 0.0 {
                    entries[k2].push((v as u32, w2));
                }
                blended += 1;
            }
            _ => entries[k1].push((v as u32, 1.0)),
        }
    }
    let components = roots.iter().enumerate().filter(|&(v, &r)| used[v] && r as usize == v).count();
    let summary = AutoSummary {
        components,
        vertices_per_segment: segs
            .iter()
            .zip(&entries)
            .map(|(&i, e)| (rig.segments[i].name.clone(), e.len() as u64))
            .collect(),
        blended_vertices: blended,
    };
    let groups = segs
        .iter()
        .zip(entries)
        .map(|(&i, weights)| Group { name: rig.segments[i].name.clone(), weights })
        .collect();
    Ok((Weights { groups }, summary))
}

/// The parts a segment is split into by a plastic step: names, heads and tails.
pub fn subdivide_names(rig: &Rig, name: &str, parts: usize) -> Vec<String> {
    let mut out = vec![name.to_string()];
    let mut n = 1;
    while out.len() < parts {
        let candidate = format!("{name}.{n:03}");
        if rig.index_of(&candidate).is_none() {
            out.push(candidate);
        }
        n += 1;
    }
    out
}

/// Splits segment `name` into `parts` along its axis (a plastic step): the first part keeps the
/// name, the others are connected children in a chain, the segment's children move to the last
/// part; its weights are split at the joints with a linear blend `blend_mm` wide around each.
/// Returns the new rig, the new weights and the new parts' names.
pub fn subdivide(
    rig: &Rig,
    weights: Option<&Weights>,
    mesh: &Mesh,
    name: &str,
    parts: usize,
    blend_mm: f64,
) -> Result<(Rig, Option<Weights>, Vec<String>), RigError> {
    let i = rig.find(name)?;
    if parts < 2 {
        return Err(RigError::Invalid(format!("--parts {parts}: a subdivision needs at least 2 parts")));
    }
    if !(blend_mm.is_finite() && blend_mm >= 0.0) {
        return Err(RigError::Invalid(format!("--blend {blend_mm} must be a distance of 0 mm or more")));
    }
    let s = rig.segments[i].clone();
    let names = subdivide_names(rig, name, parts);
    let (h, t) = (s.head, s.tail);
    let point = |k: usize| -> V3 {
        if k == parts {
            return t;
        }
        let f = k as f32 / parts as f32;
        [h[0] + (t[0] - h[0]) * f, h[1] + (t[1] - h[1]) * f, h[2] + (t[2] - h[2]) * f]
    };
    let mut segments = Vec::with_capacity(rig.segments.len() + parts - 1);
    for seg in &rig.segments {
        if seg.name == name {
            for (k, n) in names.iter().enumerate() {
                let mut part = s.clone();
                part.name = n.clone();
                part.head = point(k);
                part.tail = point(k + 1);
                if k > 0 {
                    part.parent = Some(names[k - 1].clone());
                    part.connect = true;
                }
                segments.push(part);
            }
        } else {
            let mut seg = seg.clone();
            if seg.parent.as_deref() == Some(name) {
                seg.parent = Some(names[parts - 1].clone());
            }
            segments.push(seg);
        }
    }
    let new_rig = Rig::new(segments, rig.armature_world, rig.mesh_world)?;
    let new_weights = weights.map(|w| {
        let mut groups: Vec<Group> = w.groups.clone();
        let Some(gi) = groups.iter().position(|g| g.name == name) else {
            return Weights { groups };
        };
        let (hd, td) = (f64v(h), f64v(t));
        let axis = [td[0] - hd[0], td[1] - hd[1], td[2] - hd[2]];
        let l2 = axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2];
        let length = l2.sqrt();
        let mut split: Vec<Vec<(u32, f32)>> = vec![Vec::new(); parts];
        for &(v, w) in &groups[gi].weights {
            let a = f64v(math::xform(&rig.premat, mesh.positions()[v as usize]));
            let u = ((a[0] - hd[0]) * axis[0] + (a[1] - hd[1]) * axis[1] + (a[2] - hd[2]) * axis[2]) / l2
                * parts as f64;
            let k = (u.floor().max(0.0) as usize).min(parts - 1);
            // The nearest interior joint and the signed distance to it along the axis (mm).
            let j = (u.round().max(1.0) as usize).min(parts - 1);
            let d = (u - j as f64) * length / parts as f64;
            if blend_mm > 0.0 && d.abs() < blend_mm / 2.0 {
                let upper = (0.5 + d / blend_mm) as f32;
                let wu = w * upper;
                let wl = w - wu;
                if wl > 0.0 {
                    split[j - 1].push((v, wl));
                }
                if wu > 0.0 {
                    split[j].push((v, wu));
                }
            } else {
                split[k].push((v, w));
            }
        }
        let mut parts_iter = split.into_iter();
        groups[gi].weights = parts_iter.next().unwrap_or_default();
        for (n, ws) in names.iter().skip(1).zip(parts_iter) {
            groups.push(Group { name: n.clone(), weights: ws });
        }
        Weights { groups }
    });
    Ok((new_rig, new_weights, names[1..].to_vec()))
}
