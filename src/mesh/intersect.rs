//! Self-intersection: pairs of triangles, sharing no vertex, whose surfaces cross (an edge of
//! one passes through the other), found with an R*-tree of triangle boxes.

use super::Mesh;

type P3 = [f64; 3];

fn sub(a: P3, b: P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn cross(a: P3, b: P3) -> P3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
fn dot(a: P3, b: P3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Whether the segment `p q` passes through the interior of the triangle `a b c`
/// (Möller–Trumbore, strictly inside, so touching edges do not count).
fn segment_hits(p: P3, q: P3, a: P3, b: P3, c: P3) -> bool {
    let d = sub(q, p);
    let e1 = sub(b, a);
    let e2 = sub(c, a);
    let h = cross(d, e2);
    let det = dot(e1, h);
    if det.abs() < 1e-12 {
        return false;
    }
    let f = 1.0 / det;
    let s = sub(p, a);
    let u = f * dot(s, h);
    if u <= 0.0 || u >= 1.0 {
        return false;
    }
    let qv = cross(s, e1);
    let v = f * dot(d, qv);
    if v <= 0.0 || u + v >= 1.0 {
        return false;
    }
    let t = f * dot(e2, qv);
    t > 0.0 && t < 1.0
}

#[derive(Clone, Copy)]
struct Boxed {
    lo: [f64; 3],
    hi: [f64; 3],
    t: u32,
}

impl rstar::RTreeObject for Boxed {
    type Envelope = rstar::AABB<[f64; 3]>;
    fn envelope(&self) -> Self::Envelope {
        rstar::AABB::from_corners(self.lo, self.hi)
    }
}

/// Counts intersecting triangle pairs, stopping once `limit` are found.
pub fn self_intersections(mesh: &Mesh, limit: usize) -> usize {
    let pos = mesh.positions();
    let tri = |t: u32| mesh.triangles()[t as usize].map(|i| pos[i as usize].map(f64::from));
    let boxes: Vec<Boxed> = (0..mesh.triangle_count() as u32)
        .map(|t| {
            let v = tri(t);
            let lo = [0, 1, 2].map(|k| v[0][k].min(v[1][k]).min(v[2][k]));
            let hi = [0, 1, 2].map(|k| v[0][k].max(v[1][k]).max(v[2][k]));
            Boxed { lo, hi, t }
        })
        .collect();
    let tree = rstar::RTree::bulk_load(boxes.clone());
    let mut found = 0;
    for b in &boxes {
        let ta = mesh.triangles()[b.t as usize];
        let va = tri(b.t);
        for o in tree.locate_in_envelope_intersecting(rstar::AABB::from_corners(b.lo, b.hi)) {
            if o.t <= b.t {
                continue;
            }
            let tb = mesh.triangles()[o.t as usize];
            if ta.iter().any(|v| tb.contains(v)) {
                continue;
            }
            let vb = tri(o.t);
            let crosses = (0..3).any(|k| segment_hits(va[k], va[(k + 1) % 3], vb[0], vb[1], vb[2]))
                || (0..3).any(|k| segment_hits(vb[k], vb[(k + 1) % 3], va[0], va[1], va[2]));
            if crosses {
                found += 1;
                if found >= limit {
                    return found;
                }
            }
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_triangles_are_found_and_neighbours_are_not() {
        // Two triangles sharing an edge (a fan) and a third piercing the first.
        let p = vec![
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 2.0, 0.0],
            [2.0, 2.0, 0.0],
            [0.5, 0.5, -1.0],
            [0.6, 0.5, 1.0],
            [0.5, 0.6, 1.0],
        ];
        let fan = Mesh::new(p.clone(), vec![[0, 1, 2], [1, 3, 2]]).expect("fan");
        assert_eq!(self_intersections(&fan, 10), 0);
        let pierced = Mesh::new(p, vec![[0, 1, 2], [1, 3, 2], [4, 5, 6]]).expect("pierced");
        assert_eq!(self_intersections(&pierced, 10), 1);
    }
}
