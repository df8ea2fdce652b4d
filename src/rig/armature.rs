//! The armature: segments with Blender's bone semantics and their rest matrices, computed by
//! Blender's algorithm (`armature_finalize_restpose`, docs/armature-math.md A.2 and Part B).

use super::RigError;
use super::math::{self, M3, M4, V3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// How a segment inherits its parent's scale (Blender's `inherit_scale`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, Default)]
pub enum InheritScale {
    /// Rotation and scale, shear included.
    #[default]
    #[serde(rename = "FULL")]
    Full,
    /// Rotation and scale without shear.
    #[serde(rename = "FIX_SHEAR")]
    FixShear,
    /// Scale along the segment's own axes.
    #[serde(rename = "ALIGNED")]
    Aligned,
    /// The average scale.
    #[serde(rename = "AVERAGE")]
    Average,
    /// No scale.
    #[serde(rename = "NONE")]
    None,
    /// Blender's pre-2.81 "no scale".
    #[serde(rename = "NONE_LEGACY")]
    NoneLegacy,
}

/// One segment (a Blender bone): usually one per fossil fragment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Segment {
    /// Unique name.
    #[serde(rename = "name")]
    pub name: String,
    /// Head (armature space, mm).
    #[serde(rename = "head")]
    pub head: V3,
    /// Tail (armature space, mm); the segment's Y axis points from head to tail.
    #[serde(rename = "tail")]
    pub tail: V3,
    /// Roll about the segment's axis (radians, armature space, Blender's edit-bone roll).
    #[serde(rename = "roll")]
    pub roll: f32,
    /// The parent segment.
    #[serde(rename = "parent", default)]
    pub parent: Option<String>,
    /// Whether the head sticks to the parent's tail (its location channel is then ignored).
    #[serde(rename = "connect", default)]
    pub connect: bool,
    /// Whether it follows the parent's rotation.
    #[serde(rename = "inherit_rotation", default = "yes")]
    pub inherit_rotation: bool,
    /// How it follows the parent's scale.
    #[serde(rename = "inherit_scale", default)]
    pub inherit_scale: InheritScale,
    /// Whether its location channel is in its own axes (else in armature axes).
    #[serde(rename = "local_location", default = "yes")]
    pub local_location: bool,
    /// Whether it deforms the mesh.
    #[serde(rename = "deform", default = "yes")]
    pub deform: bool,
}

fn yes() -> bool {
    true
}

/// A segment's rest data as Blender derives it (`Bone.arm_mat`, `bone_mat`, `head`, `length`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rest {
    /// Rest matrix in armature space (`matrix_local`), column-major.
    #[serde(rename = "arm_mat")]
    pub arm_mat: M4,
    /// Rest orientation relative to the parent (`Bone.matrix`), column-major.
    #[serde(rename = "bone_mat")]
    pub bone_mat: M3,
    /// Head relative to the parent's tail, in the parent's frame (`Bone.head`).
    #[serde(rename = "head_l")]
    pub head_l: V3,
    /// Length.
    #[serde(rename = "length")]
    pub length: f32,
}

/// Orders segments depth-first, parents before children, children in their given order
/// (Blender's `Armature.bones` order); checks names, parents, cycles and lengths.
pub fn order_segments(segments: Vec<Segment>) -> Result<Vec<Segment>, RigError> {
    let mut seen = std::collections::BTreeSet::new();
    for s in &segments {
        if s.name.is_empty() {
            return Err(RigError::Invalid("a segment has an empty name".into()));
        }
        if !seen.insert(s.name.clone()) {
            return Err(RigError::Invalid(format!("two segments are named {:?}", s.name)));
        }
        for v in s.head.iter().chain(&s.tail).chain(std::iter::once(&s.roll)) {
            if !v.is_finite() {
                return Err(RigError::Invalid(format!(
                    "segment {:?} has a non-finite head, tail or roll",
                    s.name
                )));
            }
        }
        if math::len(math::sub(s.tail, s.head)) < 1e-6 {
            return Err(RigError::Invalid(format!(
                "segment {:?} has zero length (head {:?} = tail {:?})",
                s.name, s.head, s.tail
            )));
        }
    }
    for s in &segments {
        if let Some(p) = &s.parent {
            if !seen.contains(p) {
                return Err(RigError::Invalid(format!(
                    "segment {:?} names parent {p:?}, which does not exist",
                    s.name
                )));
            }
        }
    }
    // A connected segment starts where its parent ends, as Blender keeps it: Blender moves such
    // a head onto the parent's tail, so any other head would deform differently there.
    let tails: std::collections::BTreeMap<&str, [f32; 3]> =
        segments.iter().map(|s| (s.name.as_str(), s.tail)).collect();
    for s in &segments {
        if let (true, Some(p)) = (s.connect, s.parent.as_deref()) {
            let tail = tails[p];
            if s.head != tail {
                return Err(RigError::Invalid(format!(
                    "segment {:?} is connected to {p:?}, so its head must be {p:?}'s tail {tail:?} (where \
                     Blender puts it), not {:?}; give that head, or do not connect it",
                    s.name, s.head
                )));
            }
        }
    }
    // Children of each segment (and of the root, index `n`), in their given order; then a
    // depth-first walk with an explicit stack, so any depth of parenting is fine and the
    // work is linear in the number of segments.
    let n = segments.len();
    let index: std::collections::BTreeMap<&str, usize> =
        segments.iter().enumerate().map(|(i, s)| (s.name.as_str(), i)).collect();
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n + 1];
    for (i, s) in segments.iter().enumerate() {
        let p = s.parent.as_deref().map_or(n, |p| index[p]);
        children[p].push(i);
    }
    let mut order = Vec::with_capacity(n);
    let mut placed = vec![false; n];
    let mut stack: Vec<usize> = children[n].iter().rev().copied().collect();
    while let Some(i) = stack.pop() {
        if std::mem::replace(&mut placed[i], true) {
            continue;
        }
        order.push(i);
        stack.extend(children[i].iter().rev().copied());
    }
    if order.len() != n {
        let cyc: Vec<&str> = segments
            .iter()
            .zip(&placed)
            .filter(|(_, p)| !**p)
            .map(|(s, _)| s.name.as_str())
            .take(10)
            .collect();
        let more = n - order.len();
        return Err(RigError::Invalid(format!(
            "segments {cyc:?}{} form a cycle of parents",
            if more > cyc.len() { format!(" (and {} more)", more - cyc.len()) } else { String::new() }
        )));
    }
    let mut slots: Vec<Option<Segment>> = segments.into_iter().map(Some).collect();
    Ok(order.into_iter().filter_map(|i| slots[i].take()).collect())
}

/// The parent index of each segment, from a name lookup built once (linear in the rig).
pub fn parent_indices(segments: &[Segment]) -> Vec<Option<usize>> {
    let index: std::collections::BTreeMap<&str, usize> =
        segments.iter().enumerate().map(|(i, s)| (s.name.as_str(), i)).collect();
    segments.iter().map(|s| s.parent.as_deref().and_then(|p| index.get(p).copied())).collect()
}

fn where_is(head_l: V3, tail_l: V3, roll_l: f32, parent: Option<&Rest>) -> Rest {
    let vec = math::sub(tail_l, head_l);
    let length = math::len(vec);
    let bone_mat = math::vec_roll_to_mat3(vec, roll_l);
    let arm_mat = match parent {
        Some(p) => {
            let mut t = head_l;
            t[1] += p.length;
            math::mul4(&p.arm_mat, &math::m4_from(&bone_mat, t))
        }
        None => math::m4_from(&bone_mat, head_l),
    };
    Rest { arm_mat, bone_mat, head_l, length }
}

/// Computes every segment's rest data from head, tail and roll, as leaving edit mode does in
/// Blender (`armature_finalize_restpose`). `segments` must be in rig order.
pub fn rest_matrices(segments: &[Segment]) -> Vec<Rest> {
    let mut out: Vec<Rest> = Vec::with_capacity(segments.len());
    for (s, parent) in segments.iter().zip(parent_indices(segments)) {
        let (head_l, tail_l) = match parent {
            Some(pi) => {
                let inv = math::inv4(&out[pi].arm_mat);
                let ptail = segments[pi].tail;
                (math::xform3(&inv, math::sub(s.head, ptail)), math::xform3(&inv, math::sub(s.tail, ptail)))
            }
            None => (s.head, s.tail),
        };
        let prest = parent.map(|pi| out[pi]);
        let first = where_is(head_l, tail_l, 0.0, prest.as_ref());
        let premat = math::vec_roll_to_mat3(math::sub(s.tail, s.head), s.roll);
        let dif = math::mul3(&math::inv3(&premat), &math::m3_of(&first.arm_mat));
        let roll_l = -math::atan2f(dif[2][0], dif[2][2]);
        out.push(where_is(head_l, tail_l, roll_l, prest.as_ref()));
    }
    out
}
