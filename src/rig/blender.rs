//! The files a Blender export writes (`rig.json`, `weights.json`, `steps.json`; documented in
//! the oracle's README), read exactly as Blender wrote them: Blender's names, spaces and object
//! matrices. Numbers are parsed as `f64` and rounded to the `f32` Blender held.

use super::math::{self, M4};
use super::pose::quat_to_mat3;
use super::{Channel, Group, InheritScale, Rig, RigError, RotationMode, Segment, Weights};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Debug, Deserialize)]
struct BlenderObject {
    name: Option<String>,
    parent: Option<String>,
    location: [f32; 3],
    rotation_mode: String,
    rotation_quaternion: [f32; 4],
    scale: [f32; 3],
    /// The world matrix Blender evaluated (rows); when present it is used as it is, since it is
    /// exactly what the Armature modifier reads, whatever the parent or rotation mode.
    #[serde(default)]
    matrix_world: Option<[[f32; 4]; 4]>,
}

#[derive(Debug, Deserialize)]
struct BlenderBone {
    name: String,
    parent: Option<String>,
    head_local: [f32; 3],
    tail_local: [f32; 3],
    #[serde(default)]
    edit_head: Option<[f32; 3]>,
    #[serde(default)]
    edit_tail: Option<[f32; 3]>,
    roll: f32,
    use_connect: bool,
    use_inherit_rotation: bool,
    inherit_scale: String,
    use_local_location: bool,
    use_deform: bool,
    #[serde(default)]
    bbone_segments: Option<u32>,
}

#[derive(Debug, Deserialize)]
struct BlenderRig {
    armature_object: BlenderObject,
    mesh_object: BlenderObject,
    bones: Vec<BlenderBone>,
    #[serde(default)]
    armature_modifier: Option<serde_json::Value>,
}

/// An object's world matrix: `matrix_world` as Blender evaluated it, else, for an unparented
/// object, `[R(q/|q|) · diag(scale) | location]` (B.3, B.6).
fn object_matrix(o: &BlenderObject) -> Result<M4, RigError> {
    let name = o.name.as_deref().unwrap_or("?");
    if let Some(rows) = &o.matrix_world {
        if rows.iter().flatten().any(|v| !v.is_finite()) || rows[3] != [0.0, 0.0, 0.0, 1.0] {
            return Err(RigError::Invalid(format!(
                "object {name:?} has a matrix_world that is not an affine transform"
            )));
        }
        return Ok(math::m4_from_rows(rows));
    }
    if o.rotation_mode != "QUATERNION" {
        return Err(RigError::Invalid(format!(
            "object {name:?} uses rotation mode {}; relic reads QUATERNION object rotations",
            o.rotation_mode
        )));
    }
    if o.parent.is_some() {
        return Err(RigError::Invalid(format!(
            "object {name:?} is parented; relic reads unparented objects"
        )));
    }
    let r = quat_to_mat3(o.rotation_quaternion);
    let mut m = math::I4;
    for c in 0..3 {
        math::set_col(&mut m, c, math::scale(r[c], o.scale[c]));
    }
    m[3][..3].copy_from_slice(&o.location);
    Ok(m)
}

fn inherit_scale(s: &str, bone: &str) -> Result<InheritScale, RigError> {
    Ok(match s {
        "FULL" => InheritScale::Full,
        "FIX_SHEAR" => InheritScale::FixShear,
        "ALIGNED" => InheritScale::Aligned,
        "AVERAGE" => InheritScale::Average,
        "NONE" => InheritScale::None,
        "NONE_LEGACY" => InheritScale::NoneLegacy,
        other => return Err(RigError::Invalid(format!("bone {bone:?} has unknown inherit_scale {other:?}"))),
    })
}

/// Reads a Blender `rig.json`.
pub fn read_rig(text: &str) -> Result<Rig, RigError> {
    let r: BlenderRig =
        serde_json::from_str(text).map_err(|e| RigError::Invalid(format!("not a Blender rig file: {e}")))?;
    if let Some(m) = &r.armature_modifier {
        for (flag, wanted) in [
            ("use_bone_envelopes", false),
            ("use_deform_preserve_volume", false),
            ("use_multi_modifier", false),
        ] {
            if m.get(flag).and_then(|v| v.as_bool()).is_some_and(|v| v != wanted) {
                return Err(RigError::Invalid(format!(
                    "the Armature modifier has {flag} on; relic evaluates vertex groups only"
                )));
            }
        }
    }
    let mut segments = Vec::with_capacity(r.bones.len());
    for b in &r.bones {
        if b.bbone_segments.is_some_and(|n| n > 1) {
            return Err(RigError::Invalid(format!(
                "bone {:?} is a B-bone; relic evaluates plain bones",
                b.name
            )));
        }
        super::pose::check_degrees_f32(&format!("bone {:?} roll", b.name), b.roll.to_degrees())?;
        segments.push(Segment {
            name: b.name.clone(),
            head: b.edit_head.unwrap_or(b.head_local),
            tail: b.edit_tail.unwrap_or(b.tail_local),
            roll: b.roll,
            parent: b.parent.clone(),
            connect: b.use_connect,
            inherit_rotation: b.use_inherit_rotation,
            inherit_scale: inherit_scale(&b.inherit_scale, &b.name)?,
            local_location: b.use_local_location,
            deform: b.use_deform,
        });
    }
    Rig::new(segments, object_matrix(&r.armature_object)?, object_matrix(&r.mesh_object)?)
}

#[derive(Debug, Deserialize)]
struct BlenderGroup {
    index: u64,
    name: String,
    weights: Vec<(u32, f32)>,
}

#[derive(Debug, Deserialize)]
struct BlenderWeights {
    vertex_count: Option<u64>,
    groups: Vec<BlenderGroup>,
}

/// Reads a Blender `weights.json`; returns the weights and the vertex count it states.
pub fn read_weights(text: &str) -> Result<(Weights, Option<u64>), RigError> {
    let mut w: BlenderWeights = serde_json::from_str(text)
        .map_err(|e| RigError::Invalid(format!("not a Blender weights file: {e}")))?;
    w.groups.sort_by_key(|g| g.index);
    let groups = w.groups.into_iter().map(|g| Group { name: g.name, weights: g.weights }).collect();
    Ok((Weights { groups }, w.vertex_count))
}

/// A pose channel as Blender's `steps.json` stores it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlenderChannel {
    rotation_mode: String,
    location: [f32; 3],
    rotation_quaternion: [f32; 4],
    rotation_euler: [f32; 3],
    rotation_axis_angle: [f32; 4],
    scale: [f32; 3],
}

/// One step of a Blender `steps.json`.
#[derive(Debug, Deserialize)]
pub struct BlenderStep {
    /// 0 is the rest pose.
    pub index: u64,
    /// The step's name (the commit message).
    pub name: String,
    /// The paper's description.
    #[serde(default)]
    pub description: Option<String>,
    /// The rig file this step uses.
    #[serde(default)]
    pub rig_file: Option<String>,
    /// The weights file this step uses.
    #[serde(default)]
    pub weights_file: Option<String>,
    /// Every bone's channel after the step.
    pub pose: BTreeMap<String, BlenderChannel>,
}

#[derive(Debug, Deserialize)]
struct BlenderSteps {
    steps: Vec<BlenderStep>,
}

/// Reads a Blender `steps.json`.
pub fn read_steps(text: &str) -> Result<Vec<BlenderStep>, RigError> {
    let s: BlenderSteps = serde_json::from_str(text)
        .map_err(|e| RigError::Invalid(format!("not a Blender steps file: {e}")))?;
    Ok(s.steps)
}

/// Converts a Blender channel to relic's.
pub fn channel(segment: &str, c: &BlenderChannel) -> Result<Channel, RigError> {
    let mode = RotationMode::parse(&c.rotation_mode).ok_or_else(|| {
        RigError::Invalid(format!("bone {segment:?} has unknown rotation mode {:?}", c.rotation_mode))
    })?;
    let angles = c.rotation_euler.iter().map(|r| ("rotation_euler", r));
    for (what, r) in angles.chain([("rotation_axis_angle", &c.rotation_axis_angle[0])]) {
        super::pose::check_degrees_f32(&format!("bone {segment:?} {what}"), r.to_degrees())?;
    }
    let ch = Channel {
        segment: segment.to_string(),
        location: c.location,
        rotation_mode: mode,
        quaternion: c.rotation_quaternion,
        euler: c.rotation_euler,
        axis_angle: c.rotation_axis_angle,
        scale: c.scale,
    };
    ch.check()?;
    ch.check_scale()?;
    Ok(ch)
}
