//! Exact distances from points to a triangle surface (point-to-triangle, not vertex-to-vertex)
//! over a bounding-volume hierarchy of the triangles.
//!
//! The hierarchy is built top-down: each node's triangles are split at a multiple of
//! [`LEAF`] near the median of their centroids along the longest axis, so a node of `m`
//! triangles always has `2·⌈m / LEAF⌉ − 1` nodes below it and the two halves can be built in
//! parallel into their own slices of one depth-first array. Bounds are the `f32` minima and
//! maxima of the vertices (exact). A query descends nearest child first and skips every node
//! whose box is not nearer than the best triangle so far, so the answer is the minimum over all
//! triangles — the brute-force value — however the tree is shaped. Queries run in fixed chunks
//! of [`CHUNK`] points (each chunk in order, seeded with the triangle the previous point found),
//! so the numbers do not depend on the thread count.

use super::{Mesh, Position, Triangle};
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

/// Triangles per leaf.
const LEAF: usize = 8;
/// Points per query chunk (fixed, so results do not depend on the number of threads).
pub const CHUNK: usize = 512;
/// Subtrees of more triangles than this are built in parallel.
const PAR_BUILD: usize = 1 << 15;

/// A node of the hierarchy: a leaf (`count > 0`) holds `order[first..first + count]`; an inner
/// node's children are the next node and node `first`.
#[derive(Debug, Clone, Copy, Default)]
struct Node {
    lo: [f32; 3],
    hi: [f32; 3],
    first: u32,
    count: u32,
}

/// A leaf's oriented box: in the orthonormal frame `axes` (the patch's normal and two tangents)
/// every point of its triangles has coordinates within `lo..=hi`, widened so that rounding never
/// makes them too tight. The distance to it is a lower bound on the distance to the leaf's
/// triangles, far tighter than the axis-aligned box for a tilted patch.
#[derive(Debug, Clone, Copy, Default)]
struct Obb {
    axes: [[f32; 3]; 3],
    lo: [f32; 3],
    hi: [f32; 3],
}

fn cross(u: P3, w: P3) -> P3 {
    [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]]
}

fn unit(v: P3) -> Option<P3> {
    let len = dot(v, v).sqrt();
    (len > 0.0 && len.is_finite()).then(|| v.map(|x| x / len))
}

impl Obb {
    fn of(positions: &[Position], tris: impl Iterator<Item = Triangle> + Clone) -> Obb {
        let mut n = [0f64; 3];
        let mut longest = ([0f64; 3], 0f64);
        for t in tris.clone() {
            let [a, b, c] = t.map(|v| positions[v as usize].map(f64::from));
            let x = cross(sub(b, a), sub(c, a));
            n = [n[0] + x[0], n[1] + x[1], n[2] + x[2]];
            for e in [sub(b, a), sub(c, b), sub(a, c)] {
                if dot(e, e) > longest.1 {
                    longest = (e, dot(e, e));
                }
            }
        }
        let frame = unit(n).and_then(|n| {
            // The longest edge, made perpendicular to the normal, is the first tangent.
            let e = longest.0;
            let t1 = unit(sub(e, n.map(|x| x * dot(e, n))))?;
            Some([n, t1, cross(n, t1)])
        });
        let axes =
            frame.unwrap_or([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]).map(|a| a.map(|x| x as f32));
        let ad = axes.map(|a| a.map(f64::from));
        let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
        for t in tris {
            for v in t {
                let p = positions[v as usize].map(f64::from);
                for k in 0..3 {
                    let s = dot(ad[k], p);
                    lo[k] = lo[k].min(s);
                    hi[k] = hi[k].max(s);
                }
            }
        }
        // f32 rounding is 6e-8 relative; widen by far more than that and the f64 errors.
        let m = [0, 1, 2].map(|k| 1e-6 * (lo[k].abs() + hi[k].abs()) + 1e-30);
        Obb {
            axes,
            lo: [0, 1, 2].map(|k| (lo[k] - m[k]) as f32),
            hi: [0, 1, 2].map(|k| (hi[k] + m[k]) as f32),
        }
    }

    /// A lower bound on the squared distance from `q` to the leaf's triangles.
    #[inline]
    fn distance2(&self, q: P3) -> f64 {
        let mut d2 = 0.0;
        for k in 0..3 {
            let s = dot(self.axes[k].map(f64::from), q);
            let g = (f64::from(self.lo[k]) - s).max(s - f64::from(self.hi[k])).max(0.0);
            d2 += g * g;
        }
        // The f32 axes are orthonormal to within 1e-7; shrink by far more than that.
        d2 * (1.0 - 1e-5)
    }
}

/// A triangle during the build: its centroid and index.
#[derive(Debug, Clone, Copy)]
struct Item {
    c: [f32; 3],
    t: u32,
}

/// Nodes of a subtree over `m` triangles.
fn node_count(m: usize) -> usize {
    2 * m.div_ceil(LEAF) - 1
}

fn bounds_union(a: ([f32; 3], [f32; 3]), b: ([f32; 3], [f32; 3])) -> ([f32; 3], [f32; 3]) {
    ([0, 1, 2].map(|k| a.0[k].min(b.0[k])), [0, 1, 2].map(|k| a.1[k].max(b.1[k])))
}

/// Squared distance from `q` to the box `lo hi` (0 inside).
#[inline]
fn box_distance2(q: P3, lo: [f32; 3], hi: [f32; 3]) -> f64 {
    let mut d2 = 0.0;
    for k in 0..3 {
        let (l, h) = (f64::from(lo[k]), f64::from(hi[k]));
        let d = if q[k] < l {
            l - q[k]
        } else if q[k] > h {
            q[k] - h
        } else {
            0.0
        };
        d2 += d * d;
    }
    d2
}

/// A triangle surface prepared for exact distance queries.
pub struct Surface<'m> {
    positions: &'m [Position],
    triangles: &'m [Triangle],
    nodes: Vec<Node>,
    /// One per leaf, in leaf order (leaf `k` holds `order[LEAF·k..]`).
    slabs: Vec<Obb>,
    /// Triangle indices in leaf order.
    order: Vec<u32>,
}

struct Build<'a> {
    positions: &'a [Position],
    triangles: &'a [Triangle],
}

impl Build<'_> {
    /// Builds the subtree over `items` into `nodes` (its `node_count` slots), whose first slot
    /// is node `base` and whose first item is `order[first]`; returns its bounds.
    fn node(
        &self,
        items: &mut [Item],
        nodes: &mut [Node],
        base: usize,
        first: usize,
    ) -> ([f32; 3], [f32; 3]) {
        let m = items.len();
        if m <= LEAF {
            let mut b = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
            for it in items.iter() {
                for &v in &self.triangles[it.t as usize] {
                    let p = self.positions[v as usize];
                    b = bounds_union(b, (p, p));
                }
            }
            nodes[0] = Node { lo: b.0, hi: b.1, first: first as u32, count: m as u32 };
            return b;
        }
        let mut cb = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for it in items.iter() {
            cb = bounds_union(cb, (it.c, it.c));
        }
        let ext = [0, 1, 2].map(|k| cb.1[k] - cb.0[k]);
        let axis = if ext[0] >= ext[1] && ext[0] >= ext[2] {
            0
        } else if ext[1] >= ext[2] {
            1
        } else {
            2
        };
        let left = LEAF * m.div_ceil(LEAF).div_ceil(2);
        items.select_nth_unstable_by(left, |a, b| a.c[axis].total_cmp(&b.c[axis]).then(a.t.cmp(&b.t)));
        let (il, ir) = items.split_at_mut(left);
        let nl = node_count(left);
        let (head, rest) = nodes.split_at_mut(1);
        let (sl, sr) = rest.split_at_mut(nl);
        let right_base = base + 1 + nl;
        let (bl, br) = if m > PAR_BUILD {
            rayon::join(|| self.node(il, sl, base + 1, first), || self.node(ir, sr, right_base, first + left))
        } else {
            (self.node(il, sl, base + 1, first), self.node(ir, sr, right_base, first + left))
        };
        let b = bounds_union(bl, br);
        head[0] = Node { lo: b.0, hi: b.1, first: right_base as u32, count: 0 };
        b
    }
}

impl<'m> Surface<'m> {
    /// Indexes the triangles of `mesh`.
    pub fn new(mesh: &'m Mesh) -> Surface<'m> {
        let (positions, triangles) = (mesh.positions(), mesh.triangles());
        let mut items: Vec<Item> = triangles
            .par_iter()
            .enumerate()
            .map(|(t, tri)| {
                let [a, b, c] = tri.map(|v| positions[v as usize]);
                Item { c: [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0), t: t as u32 }
            })
            .collect();
        let mut nodes = Vec::new();
        if !items.is_empty() {
            nodes = vec![Node::default(); node_count(items.len())];
            Build { positions, triangles }.node(&mut items, &mut nodes, 0, 0);
        }
        let order: Vec<u32> = items.iter().map(|it| it.t).collect();
        drop(items);
        let slabs = order
            .par_chunks(LEAF)
            .map(|leaf| Obb::of(positions, leaf.iter().map(|&t| triangles[t as usize])))
            .collect();
        Surface { positions, triangles, nodes, slabs, order }
    }

    /// A lower bound on the squared distance from `q` to node `i`'s triangles.
    #[inline]
    fn node_distance2(&self, q: P3, i: usize) -> f64 {
        let n = &self.nodes[i];
        let d = box_distance2(q, n.lo, n.hi);
        if n.count > 0 { d.max(self.slabs[n.first as usize / LEAF].distance2(q)) } else { d }
    }

    #[inline]
    fn triangle_distance2(&self, q: P3, t: u32) -> f64 {
        let [a, b, c] = self.triangles[t as usize].map(|v| self.positions[v as usize].map(f64::from));
        point_triangle_distance2(q, a, b, c)
    }

    /// The squared distance from `q` to the nearest triangle and that triangle, starting from
    /// the triangle `seed`.
    fn nearest(&self, q: P3, seed: Option<u32>) -> (f64, u32) {
        let Some(root) = self.nodes.first() else { return (f64::INFINITY, u32::MAX) };
        let (mut best, mut best_t) = match seed {
            Some(t) => (self.triangle_distance2(q, t), t),
            None => (f64::INFINITY, u32::MAX),
        };
        let mut stack = [(0u32, 0f64); 64];
        let mut sp = 0;
        let mut node = 0usize;
        if box_distance2(q, root.lo, root.hi) >= best {
            return (best, best_t);
        }
        loop {
            let n = self.nodes[node];
            if n.count > 0 {
                for &t in &self.order[n.first as usize..(n.first + n.count) as usize] {
                    let d = self.triangle_distance2(q, t);
                    if d < best {
                        best = d;
                        best_t = t;
                    }
                }
            } else {
                let (l, r) = (node + 1, n.first as usize);
                let (dl, dr) = (self.node_distance2(q, l), self.node_distance2(q, r));
                let ((near, dn), (far, df)) = if dl <= dr { ((l, dl), (r, dr)) } else { ((r, dr), (l, dl)) };
                if dn < best {
                    if df < best {
                        stack[sp] = (far as u32, df);
                        sp += 1;
                    }
                    node = near;
                    continue;
                }
            }
            loop {
                if sp == 0 {
                    return (best, best_t);
                }
                sp -= 1;
                let (n, d) = stack[sp];
                if d < best {
                    node = n as usize;
                    break;
                }
            }
        }
    }

    /// The exact distance from `p` to the surface (mm); infinite for a surface without triangles.
    pub fn distance(&self, p: Position) -> f64 {
        self.nearest(p.map(f64::from), None).0.sqrt()
    }

    /// Distances from every point, in order (chunks of [`CHUNK`] points in parallel).
    pub fn distances(&self, points: &[Position]) -> Vec<f64> {
        let mut out = vec![0.0; points.len()];
        out.par_chunks_mut(CHUNK).zip(points.par_chunks(CHUNK)).for_each(|(o, ps)| {
            let mut seed = None;
            for (d, p) in o.iter_mut().zip(ps) {
                let (d2, t) = self.nearest(p.map(f64::from), seed);
                seed = (t != u32::MAX).then_some(t);
                *d = d2.sqrt();
            }
        });
        out
    }
}

/// Sum and maximum of `d`, summed in order.
pub fn sum_max(d: &[f64]) -> (f64, f64) {
    d.iter().fold((0.0, 0.0), |(s, m), &x| (s + x, f64::max(m, x)))
}

/// Mean and maximum of the distances from `points` to `surface` (a one-sided surface distance).
pub fn one_sided(points: &[Position], surface: &Mesh) -> (f64, f64) {
    let d = Surface::new(surface).distances(points);
    let (sum, max) = sum_max(&d);
    (sum / d.len().max(1) as f64, max)
}

/// The brute-force distance: every triangle of `mesh` against `p` (for tests and checks).
pub fn brute_force_distance(p: Position, mesh: &Mesh) -> f64 {
    let q = p.map(f64::from);
    let pos = mesh.positions();
    mesh.triangles()
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|v| pos[v as usize].map(f64::from));
            point_triangle_distance2(q, a, b, c)
        })
        .fold(f64::INFINITY, f64::min)
        .sqrt()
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
        assert_eq!(s.distance([0.25, 0.25, 2.0]), 2.0);
        assert_eq!(s.distance([-1.0, 0.0, 0.0]), 1.0);
    }

    /// A wavy sheet of `n × n` vertices; `shift` moves and tilts it.
    fn sheet(n: u32, shift: f32, jitter: u32) -> Mesh {
        let mut pos = Vec::new();
        let mut state = jitter.wrapping_mul(2_654_435_761).max(1);
        for i in 0..n {
            for j in 0..n {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                let r = (state % 1000) as f32 / 1000.0 * 0.3 * (jitter > 0) as u32 as f32;
                let (x, y) = (i as f32 + r, j as f32 - r);
                pos.push([
                    x + shift,
                    y,
                    ((x * 0.7).sin() + (y * 0.4).cos()) * 2.0 + shift * 0.3 * x / n as f32,
                ]);
            }
        }
        let mut tris = Vec::new();
        for i in 0..n - 1 {
            for j in 0..n - 1 {
                let v = i * n + j;
                tris.push([v, v + n, v + 1]);
                tris.push([v + 1, v + n, v + n + 1]);
            }
        }
        Mesh::new(pos, tris).expect("sheet")
    }

    #[test]
    fn equals_brute_force() {
        let a = sheet(40, 0.0, 0);
        let b = sheet(31, 0.37, 7);
        let far: Vec<Position> =
            (0..200).map(|i| [i as f32 * 0.9 - 50.0, 100.0 - i as f32, (i % 7) as f32 * 9.0]).collect();
        let s = Surface::new(&a);
        for pts in [b.positions(), &far[..]] {
            let d = s.distances(pts);
            for (p, d) in pts.iter().zip(&d) {
                assert_eq!(*d, brute_force_distance(*p, &a), "at {p:?}");
            }
        }
    }
}
