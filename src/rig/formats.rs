//! relic's own JSON files for rigs, weights and pose steps (`--format relic`), described by
//! `schema/rig.schema.json`, `schema/weights.schema.json` and `schema/pose.schema.json`.

use super::math;
use super::{Group, InheritScale, Rig, RigError, RotationMode, Segment, Weights};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A segment in a relic rig file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SegmentFile {
    /// Unique name.
    pub name: String,
    /// Head (armature space, mm).
    pub head: [f32; 3],
    /// Tail (armature space, mm).
    pub tail: [f32; 3],
    /// Roll about the axis in degrees (default 0).
    #[serde(default)]
    pub roll_deg: f32,
    /// The parent segment.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parent: Option<String>,
    /// Head attached to the parent's tail.
    #[serde(default)]
    pub connect: bool,
    /// Follows the parent's rotation (default true).
    #[serde(default = "yes")]
    pub inherit_rotation: bool,
    /// How it follows the parent's scale (default FULL).
    #[serde(default)]
    pub inherit_scale: InheritScale,
    /// Location channel in the segment's own axes (default true).
    #[serde(default = "yes")]
    pub local_location: bool,
    /// Deforms the mesh (default true).
    #[serde(default = "yes")]
    pub deform: bool,
}

fn yes() -> bool {
    true
}

/// A relic rig file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RigFile {
    /// Always `relic-rig`.
    pub format: String,
    /// File format version, 1.
    pub version: u32,
    /// Segments; parents may come in any order.
    pub segments: Vec<SegmentFile>,
    /// Armature object to world, rows of a 4×4 matrix (default identity).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub armature_matrix: Option<[[f32; 4]; 4]>,
    /// Mesh object to world, rows of a 4×4 matrix (default identity).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh_matrix: Option<[[f32; 4]; 4]>,
}

/// Converts degrees to radians with one multiplication (no transcendental function).
pub fn radians(deg: f32) -> f32 {
    deg * (std::f32::consts::PI / 180.0)
}

/// Reads a relic rig file.
pub fn read_rig(text: &str) -> Result<Rig, RigError> {
    let f: RigFile =
        serde_json::from_str(text).map_err(|e| RigError::Invalid(format!("not a relic rig file: {e}")))?;
    if f.format != "relic-rig" || f.version != 1 {
        return Err(RigError::Invalid(format!(
            "format {:?} version {} is not relic-rig version 1",
            f.format, f.version
        )));
    }
    for s in &f.segments {
        super::pose::check_degrees_f32(&format!("segment {:?} roll_deg", s.name), s.roll_deg)?;
    }
    let segments = f
        .segments
        .into_iter()
        .map(|s| Segment {
            name: s.name,
            head: s.head,
            tail: s.tail,
            roll: radians(s.roll_deg),
            parent: s.parent,
            connect: s.connect,
            inherit_rotation: s.inherit_rotation,
            inherit_scale: s.inherit_scale,
            local_location: s.local_location,
            deform: s.deform,
        })
        .collect();
    let m = |rows: Option<[[f32; 4]; 4]>| rows.map_or(math::I4, |r| math::m4_from_rows(&r));
    Rig::new(segments, m(f.armature_matrix), m(f.mesh_matrix))
}

/// A relic weights file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WeightsFile {
    /// Always `relic-weights`.
    pub format: String,
    /// File format version, 1.
    pub version: u32,
    /// The mesh's vertex count, checked when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vertex_count: Option<u64>,
    /// Groups in summation order.
    pub groups: Vec<GroupFile>,
}

/// A group in a relic weights file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GroupFile {
    /// The segment's name.
    pub name: String,
    /// `[vertex, weight]` pairs in ascending vertex order.
    pub weights: Vec<(u32, f32)>,
}

/// Reads a relic weights file.
pub fn read_weights(text: &str) -> Result<(Weights, Option<u64>), RigError> {
    let f: WeightsFile = serde_json::from_str(text)
        .map_err(|e| RigError::Invalid(format!("not a relic weights file: {e}")))?;
    if f.format != "relic-weights" || f.version != 1 {
        return Err(RigError::Invalid(format!(
            "format {:?} version {} is not relic-weights version 1",
            f.format, f.version
        )));
    }
    Ok((
        Weights {
            groups: f.groups.into_iter().map(|g| Group { name: g.name, weights: g.weights }).collect(),
        },
        f.vertex_count,
    ))
}

/// Writes weights as a relic weights file.
pub fn write_weights(w: &Weights, vertex_count: usize) -> WeightsFile {
    WeightsFile {
        format: "relic-weights".into(),
        version: 1,
        vertex_count: Some(vertex_count as u64),
        groups: w
            .groups
            .iter()
            .map(|g| GroupFile { name: g.name.clone(), weights: g.weights.clone() })
            .collect(),
    }
}

/// One segment's channel values in a relic pose file; missing values keep the current ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ChannelFile {
    /// Location (mm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub location: Option<[f32; 3]>,
    /// Rotation mode (`QUATERNION`, `XYZ` … `ZYX`, `AXIS_ANGLE`); default: the value given below.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotation_mode: Option<RotationMode>,
    /// Quaternion (w, x, y, z).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quaternion: Option<[f32; 4]>,
    /// Euler angles in degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub euler_deg: Option<[f32; 3]>,
    /// Axis-angle: angle in degrees, then the axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis_angle_deg: Option<[f32; 4]>,
    /// Scale per axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<[f32; 3]>,
}

/// One step in a relic pose file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PoseStepFile {
    /// The commit message.
    pub name: String,
    /// The segments this step sets.
    pub channels: BTreeMap<String, ChannelFile>,
}

/// A relic pose file: steps, each a commit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PoseFile {
    /// Always `relic-pose`.
    pub format: String,
    /// File format version, 1.
    pub version: u32,
    /// The steps, in order; each starts from the previous one's pose.
    pub steps: Vec<PoseStepFile>,
}

/// Reads a relic pose file.
pub fn read_pose(text: &str) -> Result<PoseFile, RigError> {
    let f: PoseFile =
        serde_json::from_str(text).map_err(|e| RigError::Invalid(format!("not a relic pose file: {e}")))?;
    if f.format != "relic-pose" || f.version != 1 {
        return Err(RigError::Invalid(format!(
            "format {:?} version {} is not relic-pose version 1",
            f.format, f.version
        )));
    }
    Ok(f)
}

/// Applies a relic channel description to a channel.
pub fn apply_channel(ch: &mut super::Channel, f: &ChannelFile) -> Result<(), RigError> {
    if let Some(l) = f.location {
        ch.location = l;
    }
    if let Some(s) = f.scale {
        ch.scale = s;
    }
    if let Some(q) = f.quaternion {
        ch.quaternion = q;
        ch.rotation_mode = RotationMode::Quaternion;
    }
    let angles = f.euler_deg.into_iter().flatten().map(|d| ("euler_deg", d));
    for (what, d) in angles.chain(f.axis_angle_deg.map(|a| ("axis_angle_deg", a[0]))) {
        super::pose::check_degrees_f32(&format!("segment {:?} {what}", ch.segment), d)?;
    }
    if let Some(e) = f.euler_deg {
        ch.euler = e.map(radians);
        ch.rotation_mode = f.rotation_mode.unwrap_or(RotationMode::Xyz);
    }
    if let Some(a) = f.axis_angle_deg {
        ch.axis_angle = [radians(a[0]), a[1], a[2], a[3]];
        ch.rotation_mode = RotationMode::AxisAngle;
    }
    if let Some(m) = f.rotation_mode {
        ch.rotation_mode = m;
    }
    ch.check()?;
    ch.check_scale()
}

/// Writes a rig as a relic rig file (rolls in degrees).
pub fn write_rig(rig: &Rig) -> RigFile {
    RigFile {
        format: "relic-rig".into(),
        version: 1,
        segments: rig
            .segments
            .iter()
            .map(|s| SegmentFile {
                name: s.name.clone(),
                head: s.head,
                tail: s.tail,
                roll_deg: s.roll * (180.0 / std::f32::consts::PI),
                parent: s.parent.clone(),
                connect: s.connect,
                inherit_rotation: s.inherit_rotation,
                inherit_scale: s.inherit_scale,
                local_location: s.local_location,
                deform: s.deform,
            })
            .collect(),
        armature_matrix: (rig.armature_world != math::I4).then(|| math::m4_to_rows(&rig.armature_world)),
        mesh_matrix: (rig.mesh_world != math::I4).then(|| math::m4_to_rows(&rig.mesh_world)),
    }
}
