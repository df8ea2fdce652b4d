//! Distances from points to a triangle surface (point-to-triangle, not vertex-to-vertex), with
//! an R*-tree over the triangles (the `rstar` crate).

use super::{Mesh, Position};
use rayon::prelude::*;

type P3 = [f64; 3];

fn sub(a: P3, b: P3) -> P3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: P3, b: P3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Squared distance from `p` to the triangle `a b c` (Ericson, *Real-Time Collision
/// Detection*, 5.1.5), in `f64`.
pub fn point_triangle_distance2(p: P3, a: P3, b: P3, c: P3) -> f64 {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    let closest = if d1 <= 0.0 && d2 <= 0.0 {
        a
    } else {
        let bp = sub(p, b);
        let d3 = dot(ab, bp);
        let d4 = dot(ac, bp);
        if d3 >= 0.0 && d4 <= d3 {
            b
        } else {
            let vc = d1 * d4 - d3 * d2;
            if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
                let v = d1 / (d1 - d3);
                [a[0] + ab[0] * v, a[1] + ab[1] * v, a[2] + ab[2] * v]
            } else {
                let cp = sub(p, c);
                let d5 = dot(ab, cp);
                let d6 = dot(ac, cp);
                if d6 >= 0.0 && d5 <= d6 {
                    c
                } else {
                    let vb = d5 * d2 - d1 * d6;
                    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
                        let w = d2 / (d2 - d6);
                        [a[0] + ac[0] * w, a[1] + ac[1] * w, a[2] + ac[2] * w]
                    } else {
                        let va = d3 * d6 - d5 * d4;
                        if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
                            let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
                            [b[0] + (c[0] - b[0]) * w, b[1] + (c[1] - b[1]) * w, b[2] + (c[2] - b[2]) * w]
                        } else {
                            let denom = 1.0 / (va + vb + vc);
                            let v = vb * denom;
                            let w = vc * denom;
                            [
                                a[0] + ab[0] * v + ac[0] * w,
                                a[1] + ab[1] * v + ac[1] * w,
                                a[2] + ab[2] * v + ac[2] * w,
                            ]
                        }
                    }
                }
            }
        }
    };
    let d = sub(p, closest);
    dot(d, d)
}

#[derive(Debug, Clone, Copy)]
struct Tri {
    v: [P3; 3],
}

impl rstar::RTreeObject for Tri {
    type Envelope = rstar::AABB<[f64; 3]>;
    fn envelope(&self) -> Self::Envelope {
        let lo = [0, 1, 2].map(|k| self.v[0][k].min(self.v[1][k]).min(self.v[2][k]));
        let hi = [0, 1, 2].map(|k| self.v[0][k].max(self.v[1][k]).max(self.v[2][k]));
        rstar::AABB::from_corners(lo, hi)
    }
}

impl rstar::PointDistance for Tri {
    fn distance_2(&self, p: &[f64; 3]) -> f64 {
        point_triangle_distance2(*p, self.v[0], self.v[1], self.v[2])
    }
}

#[derive(Debug, Clone, Copy)]
struct Vertex {
    p: [f64; 3],
    v: u32,
}

impl rstar::RTreeObject for Vertex {
    type Envelope = rstar::AABB<[f64; 3]>;
    fn envelope(&self) -> Self::Envelope {
        rstar::AABB::from_point(self.p)
    }
}

impl rstar::PointDistance for Vertex {
    fn distance_2(&self, q: &[f64; 3]) -> f64 {
        let d = sub(self.p, *q);
        dot(d, d)
    }
}

/// A triangle surface prepared for distance queries.
///
/// A query finds the nearest vertex with an R*-tree, then the nearest point on the triangles
/// around it (its one-ring). That is the exact point-to-triangle distance whenever the nearest
/// surface point lies on a triangle of that ring — the rule on meshes of well-shaped triangles —
/// and never more than one triangle's size above it. [`Surface::exact_distance`] searches every
/// triangle (best-first over a triangle tree) when that bound matters.
pub struct Surface {
    points: rstar::RTree<Vertex>,
    positions: Vec<P3>,
    /// Triangles around each vertex: `tris[start[v]..start[v + 1]]`.
    start: Vec<u32>,
    tris: Vec<[u32; 3]>,
    triangles: std::sync::OnceLock<rstar::RTree<Tri>>,
    mesh_triangles: Vec<[u32; 3]>,
}

impl Surface {
    /// Indexes the vertices and triangles of `mesh`.
    pub fn new(mesh: &Mesh) -> Surface {
        let positions: Vec<P3> = mesh.positions().iter().map(|p| p.map(f64::from)).collect();
        let used = mesh.vertices_used();
        let points = rstar::RTree::bulk_load(
            positions
                .iter()
                .enumerate()
                .filter(|(v, _)| used[*v])
                .map(|(v, &p)| Vertex { p, v: v as u32 })
                .collect(),
        );
        let n = mesh.vertex_count();
        let mut start = vec![0u32; n + 1];
        for t in mesh.triangles() {
            for &v in t {
                start[v as usize + 1] += 1;
            }
        }
        for i in 1..=n {
            start[i] += start[i - 1];
        }
        let mut fill = start.clone();
        let mut tris = vec![[0u32; 3]; start[n] as usize];
        for t in mesh.triangles() {
            for &v in t {
                tris[fill[v as usize] as usize] = *t;
                fill[v as usize] += 1;
            }
        }
        Surface {
            points,
            positions,
            start,
            tris,
            triangles: std::sync::OnceLock::new(),
            mesh_triangles: mesh.triangles().to_vec(),
        }
    }

    /// Distance from `p` to the surface (mm), over the triangles around the nearest vertex.
    pub fn distance(&self, p: Position) -> f64 {
        let q = p.map(f64::from);
        let Some(near) = self.points.nearest_neighbor(q) else { return f64::INFINITY };
        let v = near.v as usize;
        let mut best = rstar::PointDistance::distance_2(near, &q);
        for t in &self.tris[self.start[v] as usize..self.start[v + 1] as usize] {
            let [a, b, c] = t.map(|i| self.positions[i as usize]);
            best = best.min(point_triangle_distance2(q, a, b, c));
        }
        best.sqrt()
    }

    /// The exact distance from `p` to the surface, searching every triangle best-first.
    pub fn exact_distance(&self, p: Position) -> f64 {
        let tree = self.triangles.get_or_init(|| {
            rstar::RTree::bulk_load(
                self.mesh_triangles
                    .iter()
                    .map(|t| Tri { v: t.map(|i| self.positions[i as usize]) })
                    .collect(),
            )
        });
        let q = p.map(f64::from);
        tree.nearest_neighbor(q).map_or(f64::INFINITY, |t| rstar::PointDistance::distance_2(t, &q).sqrt())
    }

    /// Distances from every point (computed in parallel, returned in order).
    pub fn distances(&self, points: &[Position]) -> Vec<f64> {
        points.par_iter().map(|&p| self.distance(p)).collect()
    }
}

/// Mean and maximum of the distances from `points` to `surface` (a one-sided surface distance).
pub fn one_sided(points: &[Position], surface: &Mesh) -> (f64, f64) {
    let d = Surface::new(surface).distances(points);
    let sum: f64 = d.iter().sum();
    let max = d.iter().copied().fold(0.0, f64::max);
    (sum / d.len().max(1) as f64, max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_to_a_triangle() {
        let (a, b, c) = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        assert_eq!(point_triangle_distance2([0.25, 0.25, 2.0], a, b, c), 4.0);
        assert_eq!(point_triangle_distance2([-1.0, 0.0, 0.0], a, b, c), 1.0);
        assert_eq!(point_triangle_distance2([1.0, 1.0, 0.0], a, b, c), 0.5);
        let m = Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]]).expect("mesh");
        let (mean, max) = one_sided(&[[0.25, 0.25, 1.0], [0.25, 0.25, 3.0]], &m);
        assert_eq!((mean, max), (2.0, 3.0));
        let s = Surface::new(&m);
        assert_eq!(s.exact_distance([0.25, 0.25, 2.0]), 2.0);
        assert_eq!(s.distance([-1.0, 0.0, 0.0]), 1.0);
    }
}
