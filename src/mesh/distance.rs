//! Exact distances from points to a triangle surface (point-to-triangle, not vertex-to-vertex)
//! over a bounding-volume hierarchy of the triangles.
//!
//! The hierarchy is built top-down: each node's triangles are split at a multiple of
//! [`LEAF`] near the median of their centroids along the longest axis, so a node of `m`
//! triangles always has `2·⌈m / LEAF⌉ − 1` nodes below it and the two halves can be built in
//! parallel into their own slices of one depth-first array. Every node has an oriented box: in
//! the frame of its patch's normal (or the coordinate axes, whichever box is smaller) it holds
//! the node's vertices, or for large nodes its children's boxes, widened by more than any
//! rounding. A query descends nearest child first and skips every node whose box is not nearer
//! than the best triangle so far, so the answer is the minimum over all triangles — the
//! brute-force value, bit for bit — however the tree is shaped. Points are queried in Morton
//! order, each search seeded with the triangle the previous point found (or, for a point at the
//! surface's vertex of the same index, a triangle at that vertex): the seed changes only how
//! soon the search ends, never its answer, so the numbers do not depend on the thread count.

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
/// Points per query task.
pub const CHUNK: usize = 1024;
/// Subtrees of more triangles than this are built in parallel.
const PAR_BUILD: usize = 1 << 14;
/// Nodes of up to this many triangles get the box of their vertices; larger ones, that of
/// their children's boxes' corners.
const EXACT_FIT: usize = 256;

fn cross(u: P3, w: P3) -> P3 {
    [u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]]
}

fn add(a: P3, b: P3) -> P3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn unit(v: P3) -> Option<P3> {
    let len = dot(v, v).sqrt();
    (len > 0.0 && len.is_finite()).then(|| v.map(|x| x / len))
}

const IDENTITY: [[f32; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// The orthonormal frame of a patch: its normal `n`, and `along` made perpendicular to it;
/// the coordinate axes when either is degenerate.
fn frame(n: P3, along: P3) -> [[f32; 3]; 3] {
    let f = unit(n).and_then(|n| {
        let t1 = unit(sub(along, n.map(|x| x * dot(along, n))))?;
        Some([n, t1, cross(n, t1)])
    });
    f.map_or(IDENTITY, |f| f.map(|a| a.map(|x| x as f32)))
}

/// A node of the hierarchy: an oriented box — in the orthonormal frame `axes` every point of
/// the node's triangles has coordinates within `lo..=hi`, widened so that rounding never makes
/// them too tight — and either a leaf's triangles (`count > 0`: `order[first..first + count]`)
/// or, for an inner node, its children: the next node and node `first`.
#[derive(Debug, Clone, Copy, Default)]
struct Node {
    axes: [[f32; 3]; 3],
    lo: [f32; 3],
    hi: [f32; 3],
    first: u32,
    count: u32,
}

impl Node {
    /// A lower bound on the squared distance from `q` to the node's triangles.
    #[inline]
    fn distance2(&self, q: P3) -> f64 {
        let mut d2 = 0.0;
        for k in 0..3 {
            let a = self.axes[k];
            let s = f64::from(a[0]) * q[0] + f64::from(a[1]) * q[1] + f64::from(a[2]) * q[2];
            let g = (f64::from(self.lo[k]) - s).max(s - f64::from(self.hi[k])).max(0.0);
            d2 += g * g;
        }
        // The f32 axes are orthonormal to within 2e-7, so the three projections of a vector
        // sum to at most (1 + 1e-6) times its squared length; shrink by far more than that.
        d2 * (1.0 - 1e-5)
    }

    /// [`Node::distance2`] in `f32`, for a query point `p` and a surface whose coordinates are
    /// below [`F32_LIMIT`] in magnitude (so nothing overflows). The projection's rounding is at
    /// most 2e-7 of `|p|₁ ≤ |x|₁ + √3·|p − x|` for any point `x` of the node: the widening of the
    /// bounds (1e-6 of the nodes' `|x|₁`) covers the first term, the final shrink the second and
    /// the rounding of the squares and sums.
    #[inline]
    fn distance2_f32(&self, p: Position) -> f64 {
        let mut d2 = 0f32;
        for k in 0..3 {
            let a = self.axes[k];
            let s = a[0] * p[0] + a[1] * p[1] + a[2] * p[2];
            // Comparisons, not `max`: nothing here is NaN, and they compile to fewer steps.
            let (below, above) = (self.lo[k] - s, s - self.hi[k]);
            let g = if below > above { below } else { above };
            let g = if g > 0.0 { g } else { 0.0 };
            d2 += g * g;
        }
        f64::from(d2) * (1.0 - 1e-5)
    }

    /// The corners of the box (world coordinates).
    fn corners(&self) -> [P3; 8] {
        let ax = self.axes.map(|a| a.map(f64::from));
        std::array::from_fn(|i| {
            let c = [0, 1, 2].map(|k| f64::from(if i >> k & 1 == 0 { self.lo[k] } else { self.hi[k] }));
            [0, 1, 2].map(|j| ax[0][j] * c[0] + ax[1][j] * c[1] + ax[2][j] * c[2])
        })
    }
}

/// The box of `points` in the frame `axes`: its bounds and volume. The bounds are widened by
/// 1e-6 of the points' magnitude, far more than the f64 rounding of the projections and the
/// error of rebuilding a box's corners from its not quite orthonormal f32 axes (2e-7 of it).
fn fit(axes: [[f32; 3]; 3], points: &[P3]) -> ([f32; 3], [f32; 3], f64) {
    let ad = axes.map(|a| a.map(f64::from));
    let aligned = axes == IDENTITY;
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    let mut size = 0f64;
    for p in points {
        size = size.max(p[0].abs() + p[1].abs() + p[2].abs());
        for k in 0..3 {
            let s = if aligned { p[k] } else { dot(ad[k], *p) };
            lo[k] = lo[k].min(s);
            hi[k] = hi[k].max(s);
        }
    }
    let m = 1e-6 * size + 1e-30;
    let lo = lo.map(|x| (x - m) as f32);
    let hi = hi.map(|x| (x + m) as f32);
    let volume = (0..3).map(|k| f64::from(hi[k]) - f64::from(lo[k])).product();
    (lo, hi, volume)
}

/// The tighter of the oriented box in `axes` and the axis-aligned box of `points`.
fn best_box(axes: [[f32; 3]; 3], points: &[P3]) -> Node {
    let (lo, hi, v) = fit(axes, points);
    let (alo, ahi, av) = fit(IDENTITY, points);
    if v <= av {
        Node { axes, lo, hi, first: 0, count: 0 }
    } else {
        Node { axes: IDENTITY, lo: alo, hi: ahi, first: 0, count: 0 }
    }
}

/// Coordinates below this in magnitude can be tested against boxes in `f32`.
const F32_LIMIT: f32 = 1e17;

/// Nodes of a subtree over `m` triangles.
fn node_count(m: usize) -> usize {
    2 * m.div_ceil(LEAF) - 1
}

/// Spreads the low 21 bits of `x` to every third bit.
fn spread(x: u64) -> u64 {
    let mut x = x & 0x1f_ffff;
    x = (x | x << 32) & 0x1f_0000_0000_ffff;
    x = (x | x << 16) & 0x1f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    x = (x | x << 2) & 0x1249_2492_4924_9249;
    x
}

/// The indices of `points` in Morton (Z-curve) order of their positions in their bounding
/// box, ties by index: points next to each other in it are near each other in space.
fn morton_order(points: &[Position]) -> Vec<u32> {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(f64::from(p[k]));
            hi[k] = hi[k].max(f64::from(p[k]));
        }
    }
    let scale = [0, 1, 2].map(|k| if hi[k] > lo[k] { 2_097_151.0 / (hi[k] - lo[k]) } else { 0.0 });
    let mut keys: Vec<(u64, u32)> = points
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let c = [0, 1, 2]
                .map(|k| spread(((f64::from(p[k]) - lo[k]) * scale[k]).clamp(0.0, 2_097_151.0) as u64));
            (c[0] | c[1] << 1 | c[2] << 2, i as u32)
        })
        .collect();
    keys.par_sort_unstable();
    keys.into_iter().map(|(_, i)| i).collect()
}

/// A triangle during the build: its centroid and index.
#[derive(Debug, Clone, Copy)]
struct Item {
    c: [f32; 3],
    t: u32,
}

/// Orders `items` for the tree: each node's triangles are split at a multiple of [`LEAF`] near
/// the median of their centroids along the longest axis of the centroids' bounds (ties by
/// index), so a node of `m` triangles always has `node_count(m)` nodes below it.
fn partition(items: &mut [Item]) {
    let m = items.len();
    if m <= LEAF {
        return;
    }
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for it in items.iter() {
        for k in 0..3 {
            lo[k] = lo[k].min(it.c[k]);
            hi[k] = hi[k].max(it.c[k]);
        }
    }
    let ext = [0, 1, 2].map(|k| hi[k] - lo[k]);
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
    if m > PAR_BUILD {
        rayon::join(|| partition(il), || partition(ir));
    } else {
        partition(il);
        partition(ir);
    }
}

/// A triangle surface prepared for exact distance queries.
pub struct Surface<'m> {
    positions: &'m [Position],
    triangles: &'m [Triangle],
    nodes: Vec<Node>,
    /// Triangle indices in leaf order.
    order: Vec<u32>,
    /// Per vertex, a triangle it is a corner of (`u32::MAX` for none).
    incident: Vec<u32>,
    /// Whether every coordinate is below [`F32_LIMIT`] in magnitude.
    f32_boxes: bool,
}

struct Build<'a> {
    positions: &'a [Position],
    triangles: &'a [Triangle],
    order: &'a [u32],
}

/// What a parent needs of a built subtree: its area-weighted normal (the sum of its triangles'
/// cross products) and the centre of its box.
struct Built {
    normal: P3,
    centre: P3,
}

impl Build<'_> {
    fn vertex(&self, v: u32) -> P3 {
        self.positions[v as usize].map(f64::from)
    }

    /// Builds the subtree over `order[first..first + m]` into `nodes` (its `node_count` slots,
    /// the first of which is node `base`).
    fn node(&self, first: usize, m: usize, nodes: &mut [Node], base: usize) -> Built {
        if m <= LEAF {
            let mut n = [0f64; 3];
            let mut longest = ([0f64; 3], 0f64);
            let mut pts = [[0f64; 3]; 3 * LEAF];
            for (i, &t) in self.order[first..first + m].iter().enumerate() {
                let [a, b, c] = self.triangles[t as usize].map(|v| self.vertex(v));
                n = add(n, cross(sub(b, a), sub(c, a)));
                for e in [sub(b, a), sub(c, b), sub(a, c)] {
                    if dot(e, e) > longest.1 {
                        longest = (e, dot(e, e));
                    }
                }
                pts[3 * i..3 * i + 3].copy_from_slice(&[a, b, c]);
            }
            let mut node = best_box(frame(n, longest.0), &pts[..3 * m]);
            node.first = first as u32;
            node.count = m as u32;
            nodes[0] = node;
            return Built { normal: n, centre: centre(&node) };
        }
        let left = LEAF * m.div_ceil(LEAF).div_ceil(2);
        let nl = node_count(left);
        let (head, rest) = nodes.split_at_mut(1);
        let (sl, sr) = rest.split_at_mut(nl);
        let right_base = base + 1 + nl;
        let (bl, br) = if m > PAR_BUILD {
            rayon::join(
                || self.node(first, left, sl, base + 1),
                || self.node(first + left, m - left, sr, right_base),
            )
        } else {
            (self.node(first, left, sl, base + 1), self.node(first + left, m - left, sr, right_base))
        };
        let pts: Vec<P3> = if m <= EXACT_FIT {
            self.order[first..first + m]
                .iter()
                .flat_map(|&t| self.triangles[t as usize].map(|v| self.vertex(v)))
                .collect()
        } else {
            [sl[0].corners(), sr[0].corners()].concat()
        };
        let normal = add(bl.normal, br.normal);
        let mut node = best_box(frame(normal, sub(br.centre, bl.centre)), &pts);
        node.first = right_base as u32;
        head[0] = node;
        Built { normal, centre: centre(&node) }
    }
}

fn centre(n: &Node) -> P3 {
    let c = n.corners();
    [0, 1, 2].map(|k| (c[0][k] + c[7][k]) / 2.0)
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
        partition(&mut items);
        let order: Vec<u32> = items.iter().map(|it| it.t).collect();
        drop(items);
        let mut nodes = Vec::new();
        if !order.is_empty() {
            nodes = vec![Node::default(); node_count(order.len())];
            Build { positions, triangles, order: &order }.node(0, order.len(), &mut nodes, 0);
        }
        let mut incident = vec![u32::MAX; positions.len()];
        for (t, tri) in triangles.iter().enumerate() {
            for &v in tri {
                incident[v as usize] = t as u32;
            }
        }
        let f32_boxes = positions.par_iter().all(|p| p.iter().all(|x| x.abs() < F32_LIMIT));
        Surface { positions, triangles, nodes, order, incident, f32_boxes }
    }

    #[inline]
    fn triangle_distance2(&self, q: P3, t: u32) -> f64 {
        let [a, b, c] = self.triangles[t as usize].map(|v| self.positions[v as usize].map(f64::from));
        point_triangle_distance2(q, a, b, c)
    }

    /// The squared distance from `q` to the nearest triangle and that triangle, starting from
    /// the triangle `seed`. Descends nearest child first and skips every node whose box is not
    /// nearer than the best triangle so far: the answer is the minimum over all triangles.
    fn nearest(&self, p: Position, seed: Option<u32>) -> (f64, u32) {
        let Some(root) = self.nodes.first() else { return (f64::INFINITY, u32::MAX) };
        let q = p.map(f64::from);
        let fast = self.f32_boxes && p.iter().all(|x| x.abs() < F32_LIMIT);
        let bound = |n: &Node| if fast { n.distance2_f32(p) } else { n.distance2(q) };
        let (mut best, mut best_t) = match seed {
            Some(t) => (self.triangle_distance2(q, t), t),
            None => (f64::INFINITY, u32::MAX),
        };
        if bound(root) >= best {
            return (best, best_t);
        }
        let mut stack = [(0u32, 0f64); 64];
        let mut sp = 0;
        let mut node = 0usize;
        loop {
            let n = &self.nodes[node];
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
                let (dl, dr) = (bound(&self.nodes[l]), bound(&self.nodes[r]));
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
        self.nearest(p, None).0.sqrt()
    }

    /// Distances from every point, in order. The points are visited in Morton order, each
    /// search seeded with the triangle the previous point found — and a point that is, bit for
    /// bit, the surface's vertex of the same index starts from a triangle at that vertex, at
    /// distance 0 — so consecutive searches start close to their answer; the answer is the
    /// minimum over all triangles whatever the seed, so it does not depend on the order or the
    /// number of threads.
    pub fn distances(&self, points: &[Position]) -> Vec<f64> {
        self.distances_with(points, &|_| {})
    }

    /// [`Surface::distances`], calling `done(n)` as each block of `n` points is finished (from
    /// any thread), for a progress bar.
    pub fn distances_with(&self, points: &[Position], done: &(dyn Fn(usize) + Sync)) -> Vec<f64> {
        let order = morton_order(points);
        let mut sorted = vec![0.0; points.len()];
        sorted.par_chunks_mut(CHUNK).zip(order.par_chunks(CHUNK)).for_each(|(o, idx)| {
            let mut seed = None;
            for (d, &i) in o.iter_mut().zip(idx) {
                let p = points[i as usize];
                let shared = self.positions.get(i as usize).is_some_and(|&v| v == p);
                let t = if shared { self.incident[i as usize] } else { u32::MAX };
                let s = if t != u32::MAX { Some(t) } else { seed };
                let (d2, t) = self.nearest(p, s);
                seed = (t != u32::MAX).then_some(t);
                *d = d2.sqrt();
            }
            done(o.len());
        });
        let mut out = vec![0.0; points.len()];
        for (&i, d) in order.iter().zip(sorted) {
            out[i as usize] = d;
        }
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
        let mut far: Vec<Position> =
            (0..200).map(|i| [i as f32 * 0.9 - 50.0, 100.0 - i as f32, (i % 7) as f32 * 9.0]).collect();
        // Beyond the f32 box tests' range: the f64 ones.
        far.extend([[2e17, 1.0, -3.0], [5.0, -1e30, 2e20]]);
        let s = Surface::new(&a);
        for pts in [b.positions(), &far[..]] {
            let d = s.distances(pts);
            for (p, d) in pts.iter().zip(&d) {
                assert_eq!(*d, brute_force_distance(*p, &a), "at {p:?}");
            }
        }
    }

    #[test]
    fn reports_every_point_done() {
        let a = sheet(40, 0.0, 0);
        let b = sheet(90, 0.37, 7);
        let s = Surface::new(&a);
        let done = std::sync::atomic::AtomicUsize::new(0);
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let d = s.distances_with(b.positions(), &|n| {
            done.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        });
        assert_eq!(d, s.distances(b.positions()));
        assert_eq!(done.into_inner(), b.vertex_count());
        assert_eq!(calls.into_inner(), b.vertex_count().div_ceil(CHUNK));
    }
}
