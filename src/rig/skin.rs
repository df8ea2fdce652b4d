//! Linear blend skinning exactly as Blender's Armature modifier (vertex groups, no envelopes,
//! no preserve volume): docs/armature-math.md A.6 and Part B.

use super::math::{self, M4};
use super::weights::VertexWeights;
use crate::mesh::Position;
use rayon::prelude::*;

/// Blender's threshold: a vertex whose usable weights sum to at most this stays put.
pub const WEIGHT_THRESHOLD: f32 = 1e-4;

/// Deforms rest positions (mesh local) with per-segment deform matrices (armature space).
///
/// Per vertex: `a = premat · v`; for each entry `vec += (D·a − a)·w`, `sum += w`; if
/// `sum > 1e-4` then `a = vec·(1/sum) + a`; the result is `postmat · a`. Vertices are
/// independent, so they are computed in parallel; each one's sum runs in a fixed order.
pub fn deform(
    positions: &[Position],
    weights: &VertexWeights,
    deform: &[M4],
    premat: &M4,
    postmat: &M4,
) -> Vec<Position> {
    let mut out = positions.to_vec();
    deform_in_place(&mut out, weights, deform, premat, postmat);
    out
}

/// [`deform`] in place: each vertex is read and then overwritten by its deformed position, so
/// evaluation needs no second position buffer. The results are those of [`deform`], bit for bit.
pub fn deform_in_place(
    positions: &mut [Position],
    weights: &VertexWeights,
    deform: &[M4],
    premat: &M4,
    postmat: &M4,
) {
    // An identity object matrix maps every finite coordinate to itself, up to the sign of a
    // zero, which the result canonicalises anyway: skipping it changes no bit of the result.
    let (pre, post) = ((*premat != math::I4).then_some(premat), (*postmat != math::I4).then_some(postmat));
    const BLOCK: usize = 4096;
    positions.par_chunks_mut(BLOCK).enumerate().for_each(|(b, chunk)| {
        let first = b * BLOCK;
        for (k, o) in chunk.iter_mut().enumerate() {
            let v = first + k;
            let mut a = match pre {
                Some(m) => math::xform(m, *o),
                None => *o,
            };
            let (lo, hi) = (weights.start[v] as usize, weights.start[v + 1] as usize);
            if lo < hi {
                let mut vec = [0f32; 3];
                let mut sum = 0f32;
                for e in lo..hi {
                    let d = &deform[weights.segment[e] as usize];
                    let w = weights.weight[e];
                    let t = math::sub(math::xform(d, a), a);
                    vec = [vec[0] + t[0] * w, vec[1] + t[1] * w, vec[2] + t[2] * w];
                    sum += w;
                }
                if sum > WEIGHT_THRESHOLD {
                    let s = 1.0 / sum;
                    a = [vec[0] * s + a[0], vec[1] * s + a[1], vec[2] * s + a[2]];
                }
            }
            *o = match post {
                Some(m) => math::xform(m, a),
                None => a,
            };
        }
    });
}
