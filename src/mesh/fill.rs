//! Hole filling: each boundary loop of at most N edges triangulated by ear clipping in the
//! loop's best-fit plane, oriented like the surrounding surface.

use super::Mesh;
use super::topology::boundary_loops;
use std::collections::BTreeMap;

/// What [`fill_holes`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FillReport {
    /// Sizes (vertices, the edges of the patch's outline) of the loops filled.
    pub filled: Vec<u32>,
    /// Sizes of the loops left (too long, not simple, or in `non_manifold`).
    pub left: Vec<u32>,
    /// Sizes of the loops left because every patch relic makes for them would give an edge of
    /// the surface a third triangle (a pocket beside a non-manifold edge); also in `left`.
    pub non_manifold: Vec<u32>,
}

/// Triangulates every simple boundary loop of at most `max_edges` edges; returns the new
/// triangles (over existing vertices) and what was filled and left.
///
/// A patch never makes an edge non-manifold: a loop whose only closing would add a third
/// triangle to an edge that had one or two (a chain closed through an ordinary surface edge, or
/// a diagonal that is already an edge of the surface) is left, and counted in `left`.
pub fn fill_holes(mesh: &Mesh, max_edges: usize) -> (Vec<[u32; 3]>, FillReport) {
    let mut out = Vec::new();
    let mut report = FillReport { filled: vec![], left: vec![], non_manifold: vec![] };
    let loops = boundary_loops(mesh);
    if loops.is_empty() {
        return (out, report);
    }
    // Uses of each edge of the surface, looked up in the sorted edge list itself (an edge once
    // per triangle using it): no table of counts is built beside it.
    // Edges are keyed by `metrics::edge_key` throughout.
    use super::metrics::edge_key as key;
    let edges = super::metrics::sorted_edges(mesh);
    let base = |k: u64| super::metrics::edge_uses(&edges, k) as u32;
    let boundary = |a: u32, b: u32| base(key(a, b)) == 1;
    // Uses of each edge by the patches accepted so far (loops may share vertices and edges).
    let mut added: BTreeMap<u64, u32> = BTreeMap::new();
    // Accepts `patch` when no edge goes from at most two triangles to more than two.
    let accept = |patch: &[[u32; 3]], added: &mut BTreeMap<u64, u32>| -> bool {
        let mut inc: BTreeMap<u64, u32> = BTreeMap::new();
        for t in patch {
            if t[0] == t[1] || t[1] == t[2] || t[2] == t[0] {
                return false;
            }
            for k in 0..3 {
                *inc.entry(key(t[k], t[(k + 1) % 3])).or_default() += 1;
            }
        }
        let fits = inc.iter().all(|(&k, &n)| {
            let before = base(k) + added.get(&k).copied().unwrap_or(0);
            before > 2 || before + n <= 2
        });
        if fits {
            for (e, n) in inc {
                *added.entry(e).or_default() += n;
            }
        }
        fits
    };
    for l in loops {
        let n = l.vertices.len();
        if n > max_edges || n < 2 {
            report.left.push(n as u32);
            continue;
        }
        if !l.simple {
            // Branching boundaries are fins of a non-manifold surface: close each triangle that
            // carries one of their boundary edges with its reversed copy, a two-sided sheet.
            let members: std::collections::BTreeSet<u32> = l.vertices.iter().copied().collect();
            let fins: Vec<[u32; 3]> = mesh
                .triangles()
                .iter()
                .filter(|t| {
                    (0..3).any(|k| {
                        let (a, b) = (t[k], t[(k + 1) % 3]);
                        members.contains(&a) && members.contains(&b) && boundary(a, b)
                    })
                })
                .map(|t| [t[0], t[2], t[1]])
                .filter(|t| accept(std::slice::from_ref(t), &mut added))
                .collect();
            if fins.is_empty() {
                report.left.push(n as u32);
                continue;
            }
            out.extend(fins);
            report.filled.push(n as u32);
            continue;
        }
        if n < 3 {
            report.left.push(n as u32);
            continue;
        }
        // A diagonal must be a new edge: one the surface already has would gain two triangles.
        let known = |a: u32, b: u32| {
            let k = key(a, b);
            base(k) + added.get(&k).copied().unwrap_or(0) > 0
        };
        let patch = ear_clip(mesh, &l.vertices, &known);
        if !accept(&patch, &mut added) {
            report.left.push(n as u32);
            report.non_manifold.push(n as u32);
            continue;
        }
        out.extend(patch);
        report.filled.push(n as u32);
    }
    (out, report)
}

/// Ear clipping of a (roughly planar) polygon, counter-clockwise about its Newell normal; an ear
/// whose diagonal joins two vertices `known` calls joined already is not clipped while another is.
fn ear_clip(mesh: &Mesh, poly: &[u32], known: &dyn Fn(u32, u32) -> bool) -> Vec<[u32; 3]> {
    let pts: Vec<[f64; 3]> = poly.iter().map(|&v| mesh.positions()[v as usize].map(f64::from)).collect();
    let n = pts.len();
    let mut normal = [0f64; 3];
    for i in 0..n {
        let (a, b) = (pts[i], pts[(i + 1) % n]);
        normal[0] += (a[1] - b[1]) * (a[2] + b[2]);
        normal[1] += (a[2] - b[2]) * (a[0] + b[0]);
        normal[2] += (a[0] - b[0]) * (a[1] + b[1]);
    }
    let len = (normal[0] * normal[0] + normal[1] * normal[1] + normal[2] * normal[2]).sqrt();
    if len == 0.0 || n == 3 {
        return fan(poly);
    }
    let nz = normal.map(|x| x / len);
    // An orthonormal basis (u, v) of the plane with u × v = n.
    let helper = if nz[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    };
    let u = {
        let c = cross(helper, nz);
        let l = (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt();
        c.map(|x| x / l)
    };
    let v = cross(nz, u);
    let p2: Vec<[f64; 2]> = pts
        .iter()
        .map(|p| [p[0] * u[0] + p[1] * u[1] + p[2] * u[2], p[0] * v[0] + p[1] * v[1] + p[2] * v[2]])
        .collect();
    let area2 =
        |a: [f64; 2], b: [f64; 2], c: [f64; 2]| (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    let mut idx: Vec<usize> = (0..n).collect();
    let mut tris = Vec::with_capacity(n - 2);
    while idx.len() > 3 {
        let m = idx.len();
        let mut best: Option<(usize, f64)> = None;
        for k in 0..m {
            let (a, b, c) = (idx[(k + m - 1) % m], idx[k], idx[(k + 1) % m]);
            let ar = area2(p2[a], p2[b], p2[c]);
            if ar <= 0.0 || known(poly[a], poly[c]) {
                continue;
            }
            let inside = idx.iter().any(|&o| {
                o != a && o != b && o != c && {
                    let p = p2[o];
                    area2(p2[a], p2[b], p) >= 0.0
                        && area2(p2[b], p2[c], p) >= 0.0
                        && area2(p2[c], p2[a], p) >= 0.0
                }
            });
            if inside {
                continue;
            }
            // Prefer the ear whose triangle is least thin (largest minimum angle proxy).
            let q = ar / (dist2(p2[a], p2[b]) + dist2(p2[b], p2[c]) + dist2(p2[c], p2[a]));
            if best.is_none_or(|(_, bq)| q > bq) {
                best = Some((k, q));
            }
        }
        // No valid ear (a badly non-planar loop): clip the most convex corner to make progress.
        let k = match best {
            Some((k, _)) => k,
            None => (0..m)
                .max_by(|&x, &y| {
                    let f = |k: usize| area2(p2[idx[(k + m - 1) % m]], p2[idx[k]], p2[idx[(k + 1) % m]]);
                    f(x).total_cmp(&f(y)).then(y.cmp(&x))
                })
                .unwrap_or(0),
        };
        let (a, b, c) = (idx[(k + m - 1) % m], idx[k], idx[(k + 1) % m]);
        tris.push([poly[a], poly[b], poly[c]]);
        idx.remove(k);
    }
    tris.push([poly[idx[0]], poly[idx[1]], poly[idx[2]]]);
    tris
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

fn fan(poly: &[u32]) -> Vec<[u32; 3]> {
    (1..poly.len() - 1).map(|k| [poly[0], poly[k], poly[k + 1]]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cube_with_a_missing_face_is_closed_outwards() {
        let cube = crate::mesh::metrics::tests::unit_cube();
        let (p, all) = cube.into_parts();
        let t = all[..10].to_vec();
        let open = Mesh::new(p, t.clone()).expect("open cube");
        let (add, report) = fill_holes(&open, 8);
        assert_eq!(report.filled, vec![4]);
        assert_eq!(add.len(), 2);
        let mut all = t;
        all.extend(add);
        let closed = Mesh::new(open.positions().to_vec(), all).expect("closed");
        let s = crate::mesh::stats(&closed);
        assert_eq!(s.boundary_edges, 0);
        assert_eq!(s.volume, Some(1.0), "the patch faces outwards");
        let (none, report) = fill_holes(&open, 3);
        assert!(none.is_empty() && report.left == vec![4]);
    }
}
