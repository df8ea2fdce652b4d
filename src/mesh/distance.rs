//! Exact distances from points to a triangle surface (point-to-triangle, not vertex-to-vertex)
//! over a bounding-volume hierarchy of the triangles.
//!
//! The hierarchy is built top-down: each range of triangles is split at a multiple of
//! [`LEAF`] near the median of their centroids along the longest axis, and a node takes two
//! levels of these splits, so it has up to four children and the tree's shape depends only on
//! the number of triangles: the children can be built in parallel into their own slices of one
//! depth-first array. Every child has an oriented box: in the frame of its patch's normal (or
//! the coordinate axes, whichever box is smaller) it holds the child's vertices, or for large
//! children its own children's boxes, widened by more than any rounding. The four boxes of a
//! node sit side by side, lane by lane, and are tested at once. Within a leaf, each triangle has
//! its own box in the leaf's frame, 8 bits a side, so the exact point-to-triangle distance is
//! computed only for triangles whose box is nearer than the best so far. A query visits the
//! nearest child first and skips every child whose box is not nearer than the best triangle so
//! far, so the answer is the minimum over all triangles — the brute-force value, bit for bit —
//! however the tree is shaped. Points are queried in Morton order, each search seeded with the
//! triangle the previous point found (or, for a point at the surface's vertex of the same
//! index, a triangle at that vertex): the seed changes only how soon the search ends, never its
//! answer, so the numbers do not depend on the thread count.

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
const LEAF: usize = 16;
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

/// An oriented box: in the orthonormal frame `axes` every point of what it bounds has
/// coordinates within `lo..=hi`, widened so that rounding never makes them too tight.
#[derive(Debug, Clone, Copy)]
struct Bounds {
    axes: [[f32; 3]; 3],
    lo: [f32; 3],
    hi: [f32; 3],
}

impl Bounds {
    /// The corners of the box (world coordinates).
    fn corners(&self) -> [P3; 8] {
        let ax = self.axes.map(|a| a.map(f64::from));
        std::array::from_fn(|i| {
            let c = [0, 1, 2].map(|k| f64::from(if i >> k & 1 == 0 { self.lo[k] } else { self.hi[k] }));
            [0, 1, 2].map(|j| ax[0][j] * c[0] + ax[1][j] * c[1] + ax[2][j] * c[2])
        })
    }

    fn centre(&self) -> P3 {
        let c = self.corners();
        [0, 1, 2].map(|k| (c[0][k] + c[7][k]) / 2.0)
    }
}

/// Children of a node.
const W: usize = 4;

/// A node of the hierarchy: the oriented boxes of up to four children side by side (lane `k`
/// of every array is child `k`, so the four are tested at once), and per child either a leaf's
/// triangles (`count[k] > 0`: slots `first[k]..first[k] + count[k]`) or an inner node
/// (`count[k] == 0`: node `first[k]`). An empty lane has the empty box (`lo` = +∞, `hi` = −∞),
/// whose distance is infinite.
#[derive(Debug, Clone, Copy)]
struct Node {
    /// `axes[a][j][k]`: component `j` of axis `a` of child `k`'s frame.
    axes: [[[f32; W]; 3]; 3],
    lo: [[f32; W]; 3],
    hi: [[f32; W]; 3],
    first: [u32; W],
    count: [u32; W],
}

impl Default for Node {
    fn default() -> Node {
        Node {
            axes: [[[0.0; W]; 3]; 3],
            lo: [[f32::INFINITY; W]; 3],
            hi: [[f32::NEG_INFINITY; W]; 3],
            first: [0; W],
            count: [0; W],
        }
    }
}

impl Node {
    fn set(&mut self, k: usize, b: &Bounds, first: usize, count: usize) {
        for a in 0..3 {
            for j in 0..3 {
                self.axes[a][j][k] = b.axes[a][j];
            }
            self.lo[a][k] = b.lo[a];
            self.hi[a][k] = b.hi[a];
        }
        self.first[k] = first as u32;
        self.count[k] = count as u32;
    }

    /// Lower bounds on the squared distance from `q` to each child's triangles (infinite for
    /// an empty lane).
    #[inline]
    fn distance2(&self, q: P3) -> [f64; W] {
        let mut d2 = [0f64; W];
        for a in 0..3 {
            for (k, d) in d2.iter_mut().enumerate() {
                let ax = [0, 1, 2].map(|j| f64::from(self.axes[a][j][k]));
                let s = ax[0] * q[0] + ax[1] * q[1] + ax[2] * q[2];
                let g = (f64::from(self.lo[a][k]) - s).max(s - f64::from(self.hi[a][k])).max(0.0);
                *d += g * g;
            }
        }
        // The f32 axes are orthonormal to within 2e-7, so the three projections of a vector
        // sum to at most (1 + 1e-6) times its squared length; shrink by far more than that.
        d2.map(|d| d * (1.0 - 1e-5))
    }

    /// [`Node::distance2`] in `f32`, for a query point `p` and a surface whose coordinates are
    /// below [`F32_LIMIT`] in magnitude (so nothing overflows). The projection's rounding is at
    /// most 2e-7 of `|p|₁ ≤ |x|₁ + √3·|p − x|` for any point `x` of the child: the widening of
    /// the bounds (1e-6 of the boxed points' `|x|₁`) covers the first term, the final shrink the
    /// second and the rounding of the squares and sums — and below `f32`'s normal range, where
    /// that rounding is not relative, [`F32_TINY`] does.
    #[inline]
    fn distance2_f32(&self, p: Position) -> [f64; W] {
        let mut d2 = [0f32; W];
        for a in 0..3 {
            let ax = &self.axes[a];
            let mut s = [0f32; W];
            for k in 0..W {
                s[k] = ax[0][k] * p[0] + ax[1][k] * p[1] + ax[2][k] * p[2];
            }
            for k in 0..W {
                // Comparisons, not `max`: nothing here is NaN, and they compile to fewer steps.
                let (below, above) = (self.lo[a][k] - s[k], s[k] - self.hi[a][k]);
                let g = if below > above { below } else { above };
                let g = if g > 0.0 { g } else { 0.0 };
                d2[k] += g * g;
            }
        }
        d2.map(|d| (f64::from(d) * (1.0 - 1e-5) - F32_TINY).max(0.0))
    }
}

/// The box of `points` in the frame `axes`: its bounds and volume. The bounds are widened by
/// 1e-6 of the points' magnitude, far more than the f64 rounding of the projections and the
/// error of rebuilding a box's corners from its not quite orthonormal f32 axes (2e-7 of it).
fn fit(axes: [[f32; 3]; 3], points: &[P3]) -> ([f32; 3], [f32; 3], f64) {
    let ad = axes.map(|a| a.map(f64::from));
    let aligned = axes == IDENTITY;
    let size = points.iter().map(|p| p[0].abs() + p[1].abs() + p[2].abs()).fold(0.0, f64::max);
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in points {
        let s = if aligned { *p } else { project(&ad, *p) };
        for k in 0..3 {
            lo[k] = lo[k].min(s[k]);
            hi[k] = hi[k].max(s[k]);
        }
    }
    widen(lo, hi, size)
}

/// The coordinates of `p` in the frame `ad`.
#[inline]
fn project(ad: &[P3; 3], p: P3) -> P3 {
    [dot(ad[0], p), dot(ad[1], p), dot(ad[2], p)]
}

/// The bounds `lo..=hi` of projections, widened by 1e-6 of `size` (the projected points'
/// largest `|x|₁`, see [`fit`]), in `f32`, and the volume of the result.
fn widen(lo: P3, hi: P3, size: f64) -> ([f32; 3], [f32; 3], f64) {
    let m = 1e-6 * size + 1e-30;
    let lo = lo.map(|x| (x - m) as f32);
    let hi = hi.map(|x| (x + m) as f32);
    let volume = (0..3).map(|k| f64::from(hi[k]) - f64::from(lo[k])).product();
    (lo, hi, volume)
}

/// The bounds of already projected points (see [`fit`]).
fn fit_projected(proj: &[P3], size: f64) -> ([f32; 3], [f32; 3], f64) {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for s in proj {
        for k in 0..3 {
            lo[k] = lo[k].min(s[k]);
            hi[k] = hi[k].max(s[k]);
        }
    }
    widen(lo, hi, size)
}

/// The tighter of the oriented box in `axes` and the axis-aligned box of `points`.
fn best_box(axes: [[f32; 3]; 3], points: &[P3]) -> Bounds {
    tighter(axes, fit(axes, points), fit(IDENTITY, points))
}

/// The tighter of the box `oriented` in `axes` and the axis-aligned box `aligned` (each as
/// [`fit`] gives it).
fn tighter(
    axes: [[f32; 3]; 3],
    oriented: ([f32; 3], [f32; 3], f64),
    aligned: ([f32; 3], [f32; 3], f64),
) -> Bounds {
    let ((lo, hi, v), (alo, ahi, av)) = (oriented, aligned);
    if v <= av { Bounds { axes, lo, hi } } else { Bounds { axes: IDENTITY, lo: alo, hi: ahi } }
}

/// The step of a leaf box side's 8-bit grid.
#[inline]
fn step(lo: f32, hi: f32) -> f32 {
    (hi - lo) / 255.0
}

/// A triangle's box inside its leaf's box, 8 bits a side: per axis `k` of the leaf's frame,
/// `lo[k] + q[k]·step` and `hi[k] − q[3 + k]·step` (computed in `f32`, as a query computes
/// them) bound the triangle's projections `proj` widened by half a node's widening (5e-7 of
/// its corners' largest `|x|₁`, `size`), which still covers the rounding
/// [`Node::distance2_f32`] allows for. Rounding down to the grid only loosens the box; `q = 0`
/// is the leaf's own side. `grid` holds per axis the leaf's step and its inverse.
fn quantize(b: &Bounds, grid: &[(f32, f64); 3], proj: &[P3], size: f64) -> [u8; 6] {
    let m = 5e-7 * size + 1e-30;
    let mut out = [0u8; 6];
    for k in 0..3 {
        let (st, inv) = grid[k];
        if !(st > 0.0 && st.is_finite()) {
            continue;
        }
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for s in proj {
            lo = lo.min(s[k]);
            hi = hi.max(s[k]);
        }
        let (want_lo, want_hi) = (lo - m, hi + m);
        // The estimate can be one step too far either way; step back until the side holds.
        let mut q = ((want_lo - f64::from(b.lo[k])) * inv).clamp(0.0, 255.0) as u8;
        while q > 0 && f64::from(b.lo[k] + f32::from(q) * st) > want_lo {
            q -= 1;
        }
        out[k] = q;
        let mut q = ((f64::from(b.hi[k]) - want_hi) * inv).clamp(0.0, 255.0) as u8;
        while q > 0 && f64::from(b.hi[k] - f32::from(q) * st) < want_hi {
            q -= 1;
        }
        out[3 + k] = q;
    }
    out
}

/// More than the rounding of the `f32` box tests' squares and sums where they are below
/// `f32`'s normal range (half a step of 2⁻¹⁴⁹ each, five of them).
const F32_TINY: f64 = 1e-44;

/// A bound in `f32` that a squared distance `d2` of the `f32` box tests must be below for a
/// triangle in the box to be nearer than `best`: `d2 · (1 − 1e-5) − F32_TINY` is a lower
/// bound (see [`Node::distance2_f32`]), so a box whose `d2` is at least
/// `(best + F32_TINY) / (1 − 1e-5)` holds nothing nearer. This is above that after the rounding
/// to `f32` (6e-8 of it, or below `f32`'s normal range up to a step, which the step up makes
/// good), and infinite for a `best` beyond `f32`.
#[inline]
fn f32_limit(best: f64) -> f32 {
    let want = best + F32_TINY;
    let l = (want * (1.0 + 2e-5)) as f32;
    // `l` is finite and not negative here, so the next float up is the next bit pattern.
    if f64::from(l) * (1.0 - 1e-5) < want { f32::from_bits(l.to_bits() + 1) } else { l }
}

/// Coordinates below this in magnitude can be tested against boxes in `f32`.
const F32_LIMIT: f32 = 1e17;

/// Where a node of `m` triangles (`m > LEAF`) is split in two: at a multiple of [`LEAF`] near
/// the middle.
fn split(m: usize) -> usize {
    LEAF * m.div_ceil(LEAF).div_ceil(2)
}

/// The children of a node over `m > LEAF` triangles, as (offset, size): the two halves of
/// [`split`], each split once more if it is larger than a leaf — two levels of the binary
/// partition in one node.
fn children(m: usize) -> ([(usize, usize); W], usize) {
    let mut out = [(0, 0); W];
    let mut n = 0;
    let l = split(m);
    for (off, size) in [(0, l), (l, m - l)] {
        if size > LEAF {
            let h = split(size);
            out[n] = (off, h);
            out[n + 1] = (off + h, size - h);
            n += 2;
        } else {
            out[n] = (off, size);
            n += 1;
        }
    }
    (out, n)
}

/// A child's build: its first slot and size, for an inner child its nodes and the index of the
/// first, and its triangles' boxes.
type Job<'a> = (usize, usize, Option<(&'a mut [Node], usize)>, &'a mut [LeafBoxes]);

/// Nodes of a subtree over `m > LEAF` triangles (its own and its inner children's).
fn node_count(m: usize) -> usize {
    let (ch, n) = children(m);
    1 + ch[..n].iter().filter(|c| c.1 > LEAF).map(|c| node_count(c.1)).sum::<usize>()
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

/// The indices of `points` in Morton (Z-curve) order of their positions in the cube on their
/// bounding box's corner and longest side, ties by index: points next to each other in it are
/// near each other in space. The grid's cells are cubes whatever the specimen's shape, so along
/// a long bone consecutive points are as near as across it, and each search's seed is tighter.
fn morton_order(points: &[Position]) -> Vec<u32> {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(f64::from(p[k]));
            hi[k] = hi[k].max(f64::from(p[k]));
        }
    }
    let extent = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    let scale = if extent > 0.0 { 2_097_151.0 / extent } else { 0.0 };
    let mut keys: Vec<(u64, u32)> = points
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let c =
                [0, 1, 2].map(|k| spread(((f64::from(p[k]) - lo[k]) * scale).clamp(0.0, 2_097_151.0) as u64));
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

/// The triangles' order in the tree's leaves ([`partition`] of their centroids); only this
/// order (4 bytes a triangle) outlives the centroids.
fn leaf_order(positions: &[Position], triangles: &[Triangle]) -> Vec<u32> {
    let mut items: Vec<Item> = triangles
        .par_iter()
        .enumerate()
        .map(|(t, tri)| {
            let [a, b, c] = tri.map(|v| positions[v as usize]);
            Item { c: [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0), t: t as u32 }
        })
        .collect();
    partition(&mut items);
    items.par_iter().map(|it| it.t).collect()
}

/// Orders `items` for the tree: each range of triangles is split at [`split`], near the median
/// of their centroids along the longest axis of the centroids' bounds (ties by index), so the
/// tree's shape depends only on the number of triangles.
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
    let left = split(m);
    items.select_nth_unstable_by(left, |a, b| a.c[axis].total_cmp(&b.c[axis]).then(a.t.cmp(&b.t)));
    let (il, ir) = items.split_at_mut(left);
    if m > PAR_BUILD {
        rayon::join(|| partition(il), || partition(ir));
    } else {
        partition(il);
        partition(ir);
    }
}

/// The boxes of a leaf's triangles inside the leaf's ([`quantize`]): `q[i][j]` is number `i`
/// of [`quantize`]'s six for the leaf's triangle `j`, side by side so that a query tests all
/// of them at once. Every leaf starts at a multiple of [`LEAF`] (see [`split`]).
type LeafBoxes = [[u8; LEAF]; 6];

/// A triangle surface prepared for exact distance queries.
pub struct Surface<'m> {
    positions: &'m [Position],
    /// The nodes, depth first; node 0 is the root.
    nodes: Vec<Node>,
    /// The triangles in leaf order: a leaf's triangles are consecutive slots.
    slots: Vec<Triangle>,
    /// Per leaf (slot / [`LEAF`]), its triangles' boxes inside its own ([`quantize`]).
    boxes: Vec<LeafBoxes>,
    /// Per vertex, the slot of a triangle it is a corner of (`u32::MAX` for none).
    incident: Vec<u32>,
    /// Whether every coordinate is below [`F32_LIMIT`] in magnitude.
    f32_boxes: bool,
}

struct Build<'a> {
    positions: &'a [Position],
    slots: &'a [Triangle],
}

/// What a parent needs of a built subtree: its box, its area-weighted normal (the sum of its
/// triangles' cross products) and the centre of its box.
struct Built {
    bounds: Bounds,
    normal: P3,
    centre: P3,
}

impl Build<'_> {
    fn vertex(&self, v: u32) -> P3 {
        self.positions[v as usize].map(f64::from)
    }

    fn points(&self, first: usize, m: usize) -> impl Iterator<Item = P3> + '_ {
        self.slots[first..first + m].iter().flat_map(|t| t.map(|v| self.vertex(v)))
    }

    /// The box of a leaf: slots `first..first + m`, `m <= LEAF`, and its triangles' boxes.
    fn leaf(&self, first: usize, m: usize, boxes: &mut LeafBoxes) -> Built {
        let mut n = [0f64; 3];
        let mut longest = ([0f64; 3], 0f64);
        let mut pts = [[0f64; 3]; 3 * LEAF];
        for (i, t) in self.slots[first..first + m].iter().enumerate() {
            let [a, b, c] = t.map(|v| self.vertex(v));
            n = add(n, cross(sub(b, a), sub(c, a)));
            for e in [sub(b, a), sub(c, b), sub(a, c)] {
                if dot(e, e) > longest.1 {
                    longest = (e, dot(e, e));
                }
            }
            pts[3 * i..3 * i + 3].copy_from_slice(&[a, b, c]);
        }
        // Every corner is projected once into the patch's frame; the leaf takes the tighter of
        // that box and the axis-aligned one, and its triangles' boxes reuse the projections.
        let pts = &pts[..3 * m];
        let axes = frame(n, longest.0);
        let ad = axes.map(|a| a.map(f64::from));
        let aligned = axes == IDENTITY;
        let mut proj = [[0f64; 3]; 3 * LEAF];
        let mut norm1 = [0f64; 3 * LEAF];
        for (i, p) in pts.iter().enumerate() {
            norm1[i] = p[0].abs() + p[1].abs() + p[2].abs();
            proj[i] = if aligned { *p } else { project(&ad, *p) };
        }
        let size = norm1[..3 * m].iter().copied().fold(0.0, f64::max);
        let bounds = tighter(axes, fit_projected(&proj[..3 * m], size), fit_projected(pts, size));
        let proj = if bounds.axes == axes { &proj[..3 * m] } else { pts };
        let grid = [0, 1, 2].map(|k| {
            let st = step(bounds.lo[k], bounds.hi[k]);
            (st, 1.0 / f64::from(st))
        });
        for i in 0..m {
            let size = norm1[3 * i].max(norm1[3 * i + 1]).max(norm1[3 * i + 2]);
            let q = quantize(&bounds, &grid, &proj[3 * i..3 * i + 3], size);
            for (side, q) in boxes.iter_mut().zip(q) {
                side[i] = q;
            }
        }
        Built { bounds, normal: n, centre: bounds.centre() }
    }

    /// Builds the subtree over slots `first..first + m` (`m > LEAF`) into `nodes` (its
    /// `node_count(m)` slots, the first of which is node `base`) and `boxes` (its leaves'
    /// triangle boxes), and returns its box.
    fn node(
        &self,
        first: usize,
        m: usize,
        nodes: &mut [Node],
        base: usize,
        boxes: &mut [LeafBoxes],
    ) -> Built {
        let (ch, n) = children(m);
        let (head, mut rest) = nodes.split_at_mut(1);
        let mut boxes = boxes;
        let mut next = base + 1;
        let mut jobs: [Option<Job>; W] = [None, None, None, None];
        for (i, &(off, size)) in ch[..n].iter().enumerate() {
            let (q, tail) = std::mem::take(&mut boxes).split_at_mut(size.div_ceil(LEAF));
            boxes = tail;
            if size > LEAF {
                let count = node_count(size);
                let (mine, tail) = std::mem::take(&mut rest).split_at_mut(count);
                rest = tail;
                jobs[i] = Some((first + off, size, Some((mine, next)), q));
                next += count;
            } else {
                jobs[i] = Some((first + off, size, None, q));
            }
        }
        let build = |(f, size, sub, q): Job| match sub {
            Some((slice, b)) => (self.node(f, size, slice, b, q), b),
            None => (self.leaf(f, size, &mut q[0]), f),
        };
        let jobs = jobs.into_iter().flatten();
        let built: Vec<(Built, usize)> = if m > PAR_BUILD {
            jobs.collect::<Vec<_>>().into_par_iter().map(build).collect()
        } else {
            jobs.map(build).collect()
        };
        let node = &mut head[0];
        let mut normal = [0f64; 3];
        for (k, ((b, at), &(_, size))) in built.iter().zip(&ch[..n]).enumerate() {
            let leaf = size <= LEAF;
            node.set(k, &b.bounds, *at, if leaf { size } else { 0 });
            normal = add(normal, b.normal);
        }
        let pts: Vec<P3> = if m <= EXACT_FIT {
            self.points(first, m).collect()
        } else {
            built.iter().flat_map(|(b, _)| b.bounds.corners()).collect()
        };
        let along = sub(built[n - 1].0.centre, built[0].0.centre);
        let bounds = best_box(frame(normal, along), &pts);
        Built { bounds, normal, centre: bounds.centre() }
    }
}

impl<'m> Surface<'m> {
    /// Indexes the triangles of `mesh`.
    pub fn new(mesh: &'m Mesh) -> Surface<'m> {
        let (positions, triangles) = (mesh.positions(), mesh.triangles());
        let order = leaf_order(positions, triangles);
        let slots: Vec<Triangle> = order.par_iter().map(|&t| triangles[t as usize]).collect();
        drop(order);
        Surface::from_slots(positions, slots)
    }

    /// Indexes `triangles` over `positions`, taking the list for its slots: it is put in leaf
    /// order in place, so no copy of it is made. The surface is that of [`Surface::new`] of a
    /// mesh of these positions and triangles.
    pub fn from_triangles(positions: &'m [Position], mut triangles: Vec<Triangle>) -> Surface<'m> {
        let mut order = leaf_order(positions, &triangles);
        // Slot i takes triangle order[i]: each cycle of the permutation followed once, a done
        // entry marked u32::MAX.
        for start in 0..order.len() {
            if order[start] == u32::MAX {
                continue;
            }
            let first = triangles[start];
            let mut i = start;
            loop {
                let j = order[i] as usize;
                order[i] = u32::MAX;
                if j == start {
                    triangles[i] = first;
                    break;
                }
                triangles[i] = triangles[j];
                i = j;
            }
        }
        drop(order);
        Surface::from_slots(positions, triangles)
    }

    /// The tree over `slots`, triangles already in leaf order ([`leaf_order`]).
    fn from_slots(positions: &'m [Position], slots: Vec<Triangle>) -> Surface<'m> {
        let m = slots.len();
        let build = Build { positions, slots: &slots };
        let mut boxes = vec![[[0u8; LEAF]; 6]; m.div_ceil(LEAF)];
        let nodes = if m == 0 {
            Vec::new()
        } else if m <= LEAF {
            let mut root = Node::default();
            root.set(0, &build.leaf(0, m, &mut boxes[0]).bounds, 0, m);
            vec![root]
        } else {
            let mut nodes = vec![Node::default(); node_count(m)];
            build.node(0, m, &mut nodes, 0, &mut boxes);
            nodes
        };
        let mut incident = vec![u32::MAX; positions.len()];
        for (s, tri) in slots.iter().enumerate() {
            for &v in tri {
                incident[v as usize] = s as u32;
            }
        }
        let f32_boxes = positions.par_iter().all(|p| p.iter().all(|x| x.abs() < F32_LIMIT));
        Surface { positions, nodes, slots, boxes, incident, f32_boxes }
    }

    #[inline]
    fn slot_distance2(&self, q: P3, s: u32) -> f64 {
        let [a, b, c] = self.slots[s as usize].map(|v| self.positions[v as usize].map(f64::from));
        point_triangle_distance2(q, a, b, c)
    }

    /// The squared distance from `p` to the nearest triangle and that triangle's slot, starting
    /// from the slot `seed`. Visits children nearest first and skips every child whose box is
    /// not nearer than the best triangle so far: the answer is the minimum over all triangles.
    fn nearest(&self, p: Position, seed: Option<u32>) -> (f64, u32) {
        if self.nodes.is_empty() {
            return (f64::INFINITY, u32::MAX);
        }
        let q = p.map(f64::from);
        let fast = self.f32_boxes && p.iter().all(|x| x.abs() < F32_LIMIT);
        let bounds = |n: &Node| if fast { n.distance2_f32(p) } else { n.distance2(q) };
        let (mut best, mut best_s) = match seed {
            Some(s) => (self.slot_distance2(q, s), s),
            None => (f64::INFINITY, u32::MAX),
        };
        // Each node pushes at most W − 1 entries and the tree is at most 32 nodes deep (a
        // node halves its triangles at least once).
        let mut stack_d = [0f64; 4 * 32];
        let mut stack_n = [0u32; 4 * 32];
        let mut stack_k = [0u8; 4 * 32];
        let mut sp = 0;
        let mut at = 0u32;
        loop {
            let node = &self.nodes[at as usize];
            let d = bounds(node);
            // The nearest child nearer than the best so far is visited next, the others wait.
            let mut near = W;
            let mut nd = best;
            for (k, &dk) in d.iter().enumerate() {
                if dk < nd {
                    nd = dk;
                    near = k;
                }
            }
            for (k, &dk) in d.iter().enumerate() {
                if k != near && dk < best {
                    stack_d[sp] = dk;
                    stack_n[sp] = at;
                    stack_k[sp] = k as u8;
                    sp += 1;
                }
            }
            let mut next = (near < W).then_some((at, near));
            loop {
                let (n, k) = match next.take() {
                    Some((n, k)) => (&self.nodes[n as usize], k),
                    None => loop {
                        if sp == 0 {
                            return (best, best_s);
                        }
                        sp -= 1;
                        if stack_d[sp] < best {
                            break (&self.nodes[stack_n[sp] as usize], usize::from(stack_k[sp]));
                        }
                    },
                };
                let (first, count) = (n.first[k], n.count[k]);
                if count == 0 {
                    at = first;
                    break;
                }
                if fast {
                    self.leaf_f32(n, k, p, q, &mut best, &mut best_s);
                } else {
                    for s in first..first + count {
                        let d = self.slot_distance2(q, s);
                        if d < best {
                            best = d;
                            best_s = s;
                        }
                    }
                }
            }
        }
    }

    /// Tests the triangles of leaf `k` of `n` against the best so far: all their boxes at once
    /// (in `f32`, conservatively as [`Node::distance2_f32`]), the exact distance only for a
    /// triangle whose box is nearer than the best.
    #[inline]
    fn leaf_f32(&self, n: &Node, k: usize, p: Position, q: P3, best: &mut f64, best_s: &mut u32) {
        let (first, count) = (n.first[k] as usize, n.count[k] as usize);
        let b = &self.boxes[first / LEAF];
        let mut d2 = [0f32; LEAF];
        for a in 0..3 {
            let ax = &n.axes[a];
            let s = ax[0][k] * p[0] + ax[1][k] * p[1] + ax[2][k] * p[2];
            let (lo, hi) = (n.lo[a][k], n.hi[a][k]);
            let st = step(lo, hi);
            for (j, d2) in d2.iter_mut().enumerate() {
                let l = lo + f32::from(b[a][j]) * st;
                let h = hi - f32::from(b[3 + a][j]) * st;
                let (below, above) = (l - s, s - h);
                let g = if below > above { below } else { above };
                let g = if g > 0.0 { g } else { 0.0 };
                *d2 += g * g;
            }
        }
        let mut limit = f32_limit(*best);
        let mut near = d2.iter().enumerate().fold(0u32, |m, (j, &d)| m | u32::from(d < limit) << j);
        near &= (1 << count) - 1;
        // With several candidates the one whose box is nearest goes first, so that the best so
        // far tightens before the others are looked at.
        let mut nearest_first = if near.count_ones() > 1 {
            (0..count).filter(|&j| near >> j & 1 == 1).min_by(|&i, &j| d2[i].total_cmp(&d2[j]))
        } else {
            None
        };
        while near != 0 {
            let j = nearest_first.take().unwrap_or(near.trailing_zeros() as usize);
            near &= !(1 << j);
            if d2[j] < limit {
                let slot = (first + j) as u32;
                let d = self.slot_distance2(q, slot);
                if d < *best {
                    *best = d;
                    *best_s = slot;
                    limit = f32_limit(d);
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
    mean_max(&Surface::new(surface).distances(points))
}

/// [`one_sided`] to the surface of `triangles` over `positions`, the list taken rather than
/// copied ([`Surface::from_triangles`]): the same numbers, without a second triangle list.
pub fn one_sided_to_parts(
    points: &[Position],
    positions: &[Position],
    triangles: Vec<Triangle>,
) -> (f64, f64) {
    mean_max(&Surface::from_triangles(positions, triangles).distances(points))
}

fn mean_max(d: &[f64]) -> (f64, f64) {
    let (sum, max) = sum_max(d);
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

    /// The triangles of an `n × n` grid of vertices, row by row.
    fn grid(n: u32) -> Vec<Triangle> {
        let mut tris = Vec::new();
        for i in 0..n - 1 {
            for j in 0..n - 1 {
                let v = i * n + j;
                tris.push([v, v + n, v + 1]);
                tris.push([v + 1, v + n, v + n + 1]);
            }
        }
        tris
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
        Mesh::new(pos, grid(n)).expect("sheet")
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

    /// A flat sheet (boxes as thin as the widening), queried on its own vertices, edge midpoints
    /// and just off them: the triangle boxes never skip the nearest triangle.
    #[test]
    fn flat_and_touching_points_equal_brute_force() {
        let n = 30u32;
        let pos: Vec<Position> =
            (0..n * n).map(|v| [(v / n) as f32 * 0.1 + 1000.0, (v % n) as f32 * 0.1, 0.0]).collect();
        let m = Mesh::new(pos.clone(), grid(n)).expect("sheet");
        let mut pts = pos.clone();
        for w in pos.windows(2) {
            pts.push([(w[0][0] + w[1][0]) / 2.0, (w[0][1] + w[1][1]) / 2.0, 0.0]);
            pts.push([w[0][0] + 0.013, w[0][1] - 0.007, 1e-4]);
            pts.push([w[0][0] - 0.05, w[1][1] + 0.031, -3e-7]);
        }
        let s = Surface::new(&m);
        // The sheet's own vertices first (each search starts at a triangle there), then the rest.
        let d = s.distances(&pts);
        for (p, d) in pts.iter().zip(&d) {
            assert_eq!(*d, brute_force_distance(*p, &m), "at {p:?}");
        }
        assert!(d[..pos.len()].iter().all(|&d| d == 0.0));
    }

    /// A surface so small that squared distances are below `f32`'s normal range: the box
    /// tests' bounds still never skip the nearest triangle.
    #[test]
    fn tiny_surfaces_equal_brute_force() {
        let n = 12u32;
        let pos: Vec<Position> = (0..n * n)
            .map(|v| [(v / n) as f32 * 1e-21, (v % n) as f32 * 1e-21, ((v * 7) % 5) as f32 * 3e-22])
            .collect();
        let m = Mesh::new(pos.clone(), grid(n)).expect("sheet");
        let pts: Vec<Position> = pos.iter().map(|p| [p[0] + 3e-23, p[1] - 2e-23, p[2] + 1e-23]).collect();
        let d = Surface::new(&m).distances(&pts);
        for (p, d) in pts.iter().zip(&d) {
            assert_eq!(*d, brute_force_distance(*p, &m), "at {p:?}");
        }
        assert!(d.iter().any(|&d| d > 0.0));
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
