//! Retrodeformation steps: what each records, and how it turns one state into the next.
//!
//! Every function here runs when a step is recorded. It may use transcendental functions
//! (through [`crate::rig::math`]); what it computes is stored, so evaluation never does.

use crate::mesh::Mesh;
use crate::rig::formats::SegmentFile;
use crate::rig::math::{self, M3, V3};
use crate::rig::{Channel, Rig, RigError, RotationMode, Weights, auto, pose};
use crate::store::{
    self, Axes, FORMAT_VERSION, ObjectStore, PoseObject, RigObject, Source, State, StoreError,
};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Why a retrodeformation step cannot be recorded.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum StepError {
    /// Bad rig, weights or pose data.
    #[error(transparent)]
    Rig(#[from] RigError),
    /// The state lacks what the step needs.
    #[error("{0}")]
    Missing(String),
    /// The store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
}

/// Parameters of a rig import.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RigImport {
    /// The file name.
    #[serde(rename = "source")]
    pub source: String,
    /// `blender` or `relic`.
    #[serde(rename = "format")]
    pub format: String,
    /// blake3 of the file.
    #[serde(rename = "source_blake3")]
    pub source_blake3: String,
    /// The segments, rig order.
    #[serde(rename = "segments")]
    pub segments: Vec<String>,
    /// Segments whose pose channels were kept from the previous state.
    #[serde(rename = "kept_pose")]
    pub kept_pose: Vec<String>,
}

/// Parameters of `relic rig add`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RigAdd {
    /// The segment as given (roll in degrees).
    #[serde(rename = "segment")]
    pub segment: AddedSegment,
}

/// A segment as `relic rig add` was given it, in the terms of a relic rig file's segment
/// ([`SegmentFile`]) but stored on its own: the rig file format can change without changing
/// the ids of recorded steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AddedSegment {
    /// Unique name.
    #[serde(rename = "name")]
    pub name: String,
    /// Head (armature space, mm).
    #[serde(rename = "head")]
    pub head: [f32; 3],
    /// Tail (armature space, mm).
    #[serde(rename = "tail")]
    pub tail: [f32; 3],
    /// Roll about the axis in degrees.
    #[serde(rename = "roll_deg", default)]
    pub roll_deg: f32,
    /// The parent segment.
    #[serde(rename = "parent", default, skip_serializing_if = "Option::is_none")]
    pub parent: Option<String>,
    /// Head attached to the parent's tail.
    #[serde(rename = "connect", default)]
    pub connect: bool,
    /// Follows the parent's rotation.
    #[serde(rename = "inherit_rotation", default = "yes")]
    pub inherit_rotation: bool,
    /// How it follows the parent's scale.
    #[serde(rename = "inherit_scale", default)]
    pub inherit_scale: crate::rig::InheritScale,
    /// Location channel in the segment's own axes.
    #[serde(rename = "local_location", default = "yes")]
    pub local_location: bool,
    /// Deforms the mesh.
    #[serde(rename = "deform", default = "yes")]
    pub deform: bool,
}

fn yes() -> bool {
    true
}

impl From<SegmentFile> for AddedSegment {
    fn from(f: SegmentFile) -> Self {
        AddedSegment {
            name: f.name,
            head: f.head,
            tail: f.tail,
            roll_deg: f.roll_deg,
            parent: f.parent,
            connect: f.connect,
            inherit_rotation: f.inherit_rotation,
            inherit_scale: f.inherit_scale,
            local_location: f.local_location,
            deform: f.deform,
        }
    }
}

/// Parameters of a plastic step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RigSubdivide {
    /// The segment split.
    #[serde(rename = "segment")]
    pub segment: String,
    /// Number of parts.
    #[serde(rename = "parts")]
    pub parts: u32,
    /// Width of the blended weight zone around each new joint (mm).
    #[serde(rename = "blend_mm")]
    pub blend_mm: f64,
    /// The new subsegments, proximal to distal.
    #[serde(rename = "new_segments")]
    pub new_segments: Vec<String>,
}

/// Parameters of a weights import.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeightsImport {
    /// The file name.
    #[serde(rename = "source")]
    pub source: String,
    /// `blender` or `relic`.
    #[serde(rename = "format")]
    pub format: String,
    /// blake3 of the file.
    #[serde(rename = "source_blake3")]
    pub source_blake3: String,
    /// Number of groups.
    #[serde(rename = "groups")]
    pub groups: u64,
    /// Number of `(vertex, weight)` entries.
    #[serde(rename = "entries")]
    pub entries: u64,
    /// Groups that name no deforming segment (kept, contributing nothing).
    #[serde(rename = "unused_groups")]
    pub unused_groups: Vec<String>,
}

/// How many vertices one segment weighs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentVertices {
    /// The segment.
    #[serde(rename = "segment")]
    pub segment: String,
    /// Its vertices.
    #[serde(rename = "vertices")]
    pub vertices: u64,
}

/// Parameters and outcome of automatic weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeightsAuto {
    /// Width of the blend zone (mm).
    #[serde(rename = "blend_mm")]
    pub blend_mm: f64,
    /// Connected components (fragments) found.
    #[serde(rename = "components")]
    pub components: u64,
    /// Vertices per segment.
    #[serde(rename = "vertices_per_segment")]
    pub vertices_per_segment: Vec<SegmentVertices>,
    /// Vertices weighed to two segments.
    #[serde(rename = "blended_vertices")]
    pub blended_vertices: u64,
}

/// A rotation as the user gave it and as it was recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rotate {
    /// The axis as given (`Z`, `0,0.3,1`, `dorsal`).
    #[serde(rename = "axis_given")]
    pub axis_given: String,
    /// The angle (degrees, right-handed about the axis).
    #[serde(rename = "degrees")]
    pub degrees: f64,
    /// The unit axis in the segment's channel space.
    #[serde(rename = "axis_channel")]
    pub axis_channel: [f32; 3],
    /// The rotation as a quaternion (w, x, y, z), composed onto the channel's.
    #[serde(rename = "quaternion")]
    pub quaternion: [f32; 4],
}

/// One segment's change in a pose step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseChange {
    /// The segment.
    #[serde(rename = "segment")]
    pub segment: String,
    /// `local`, `armature` or `anatomical`.
    #[serde(rename = "space")]
    pub space: String,
    /// The translation as given (mm, in `space`).
    #[serde(rename = "translate", default, skip_serializing_if = "Option::is_none")]
    pub translate: Option<[f64; 3]>,
    /// The translation added to the location channel (mm, channel space).
    #[serde(rename = "translate_channel", default, skip_serializing_if = "Option::is_none")]
    pub translate_channel: Option<[f32; 3]>,
    /// The rotation.
    #[serde(rename = "rotate", default, skip_serializing_if = "Option::is_none")]
    pub rotate: Option<Rotate>,
    /// The scale factors multiplied onto the channel's.
    #[serde(rename = "scale", default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<[f32; 3]>,
    /// The channel after the step.
    #[serde(rename = "channel")]
    pub channel: Channel,
}

impl PoseChange {
    /// One line for `relic log`.
    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        if let Some(r) = &self.rotate {
            parts.push(format!("rotate {}° about {}", trim(r.degrees), r.axis_given));
        }
        if let Some(t) = self.translate {
            parts.push(format!("translate {},{},{}", trim(t[0]), trim(t[1]), trim(t[2])));
        }
        if let Some(s) = self.scale {
            parts.push(format!("scale {},{},{}", s[0], s[1], s[2]));
        }
        if parts.len() == 1 && self.scale.is_some() {
            return format!("{} {}", self.segment, parts.join(""));
        }
        format!("{} {} ({} frame)", self.segment, parts.join(", then "), self.space)
    }
}

fn trim(x: f64) -> String {
    let s = format!("{x:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// A pose step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseStep {
    /// What changed, per segment.
    #[serde(rename = "changes")]
    pub changes: Vec<PoseChange>,
}

/// One step imported from a pose file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseImport {
    /// The file name.
    #[serde(rename = "source")]
    pub source: String,
    /// `blender` or `relic`.
    #[serde(rename = "format")]
    pub format: String,
    /// blake3 of the file.
    #[serde(rename = "source_blake3")]
    pub source_blake3: String,
    /// The step's index in the file.
    #[serde(rename = "step")]
    pub step: u64,
    /// The step's description, if the file gives one.
    #[serde(rename = "description", default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Segments whose channels changed.
    #[serde(rename = "segments")]
    pub segments: Vec<String>,
}

/// A revert: which step's effect was taken out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RevertOp {
    /// The reverted commit.
    #[serde(rename = "reverted")]
    pub reverted: crate::store::CommitId,
    /// Its message.
    #[serde(rename = "message")]
    pub message: String,
}

/// The anatomical frame as given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AxesOp {
    /// The armature axis pointing anteriorly (`+X`, `-Z`, …).
    #[serde(rename = "anterior")]
    pub anterior: String,
    /// The armature axis pointing dorsally.
    #[serde(rename = "dorsal")]
    pub dorsal: String,
    /// The armature axis pointing laterally.
    #[serde(rename = "lateral")]
    pub lateral: String,
    /// The resolved frame.
    #[serde(rename = "axes")]
    pub axes: Axes,
}

/// What a state's armature is: rig, weights and pose, read from the store.
#[derive(Debug, Clone)]
pub struct Armature {
    /// The rig.
    pub rig: Rig,
    /// Its source.
    pub source: Option<Source>,
    /// The pose.
    pub pose: PoseObject,
}

impl Armature {
    /// The pose channel of `segment`, when the rig has it.
    pub fn channel(&self, segment: &str) -> Option<&Channel> {
        self.pose.channels.iter().find(|c| c.segment == segment)
    }
}

/// The pose channel of `segment` in `arm`, or the rest channel when there is no armature or
/// no such segment (what a state without that pose poses).
pub fn channel_or_rest(arm: Option<&Armature>, segment: &str) -> Channel {
    arm.and_then(|a| a.channel(segment)).cloned().unwrap_or_else(|| Channel::rest(segment))
}

/// Reads the state's rig and pose.
pub fn armature(store: &dyn ObjectStore, state: &State) -> Result<Option<Armature>, StepError> {
    let (Some(r), Some(p)) = (state.rig, state.pose) else { return Ok(None) };
    let rig = store::read_rig(store, &r)?;
    let pose = store::read_pose(store, &p)?;
    Ok(Some(Armature { rig: rig.rig, source: rig.source, pose }))
}

fn require_armature(store: &dyn ObjectStore, state: &State) -> Result<Armature, StepError> {
    armature(store, state)?.ok_or_else(|| {
        StepError::Missing(
            "this state has no armature yet; `relic rig import` or `relic rig add` first".into(),
        )
    })
}

/// Resolves and stores a pose for `rig`; returns the pose object.
pub fn make_pose(rig: &Rig, channels: Vec<Channel>) -> Result<PoseObject, RigError> {
    let r = pose::resolve(rig, &channels)?;
    Ok(PoseObject { version: FORMAT_VERSION, channels, pose: r.pose, deform: r.deform })
}

fn with_rig(
    store: &dyn ObjectStore,
    state: &State,
    rig: Rig,
    source: Option<Source>,
    channels: Vec<Channel>,
) -> Result<State, StepError> {
    let pose = make_pose(&rig, channels)?;
    let rig_id = store::write_rig(store, &RigObject { version: FORMAT_VERSION, rig, source })?;
    let pose_id = store::write_pose(store, &pose)?;
    Ok(State { rig: Some(rig_id), pose: Some(pose_id), ..state.clone() })
}

/// Sets the armature; channels of segments whose names stay are kept, new ones start at rest.
/// Returns the new state and the kept segment names.
pub fn import_rig(
    store: &dyn ObjectStore,
    state: &State,
    rig: Rig,
    source: Option<Source>,
) -> Result<(State, Vec<String>), StepError> {
    let old = armature(store, state)?;
    let keep: Vec<Channel> = old.map(|a| a.pose.channels).unwrap_or_default();
    let old_names: std::collections::BTreeSet<&str> = keep.iter().map(|c| c.segment.as_str()).collect();
    let kept: Vec<String> =
        rig.segments.iter().filter(|s| old_names.contains(s.name.as_str())).map(|s| s.name.clone()).collect();
    let channels = pose::carry_over(&rig, &keep);
    Ok((with_rig(store, state, rig, source, channels)?, kept))
}

/// Adds one segment to the state's armature (creating one when there is none).
pub fn add_segment(
    store: &dyn ObjectStore,
    state: &State,
    segment: crate::rig::Segment,
) -> Result<State, StepError> {
    let old = armature(store, state)?;
    let (mut segments, aw, mw, channels) = match old {
        Some(a) => (a.rig.segments.clone(), a.rig.armature_world, a.rig.mesh_world, a.pose.channels),
        None => (vec![], math::I4, math::I4, vec![]),
    };
    if segments.iter().any(|s| s.name == segment.name) {
        return Err(RigError::Invalid(format!("a segment named {:?} already exists", segment.name)).into());
    }
    segments.push(segment);
    let rig = Rig::new(segments, aw, mw)?;
    let channels = pose::carry_over(&rig, &channels);
    with_rig(store, state, rig, None, channels)
}

/// A plastic step: splits a segment, keeping the mesh where it is.
pub fn subdivide(
    store: &dyn ObjectStore,
    state: &State,
    name: &str,
    parts: usize,
    blend_mm: f64,
) -> Result<(State, Vec<String>), StepError> {
    let a = require_armature(store, state)?;
    let base = store::read_mesh(store, &state.base)?;
    let weights = match state.weights {
        Some(w) => Some(store::read_weights(store, &w)?.0),
        None => None,
    };
    let (rig, new_weights, names) = auto::subdivide(&a.rig, weights.as_ref(), &base, name, parts, blend_mm)?;
    // The first part keeps the segment's pose; the new parts start at rest; the rest keep theirs.
    let channels = pose::carry_over(&rig, &a.pose.channels);
    let mut next = with_rig(store, state, rig, a.source, channels)?;
    if let Some(w) = new_weights {
        next.weights = Some(store::write_weights(store, &w, base.vertex_count(), None)?);
    }
    Ok((next, names))
}

/// Sets the weights, checking them against the base mesh.
pub fn set_weights(
    store: &dyn ObjectStore,
    state: &State,
    weights: &Weights,
    source: Option<Source>,
) -> Result<State, StepError> {
    let base = store::read_mesh_object(store, &state.base)?;
    weights.check(base.vertex_count as usize)?;
    let id = store::write_weights(store, weights, base.vertex_count as usize, source)?;
    Ok(State { weights: Some(id), ..state.clone() })
}

/// Automatic fragment weights.
pub fn auto_weights(
    store: &dyn ObjectStore,
    state: &State,
    blend_mm: f64,
) -> Result<(State, WeightsAuto), StepError> {
    let a = require_armature(store, state)?;
    let base = store::read_mesh(store, &state.base)?;
    let (w, summary) = auto::auto_weights(&base, &a.rig, blend_mm)?;
    // The weights are written without the mesh (only its vertex count is checked).
    drop(base);
    let next = set_weights(store, state, &w, None)?;
    let op = WeightsAuto {
        blend_mm,
        components: summary.components as u64,
        vertices_per_segment: summary
            .vertices_per_segment
            .into_iter()
            .map(|(segment, vertices)| SegmentVertices { segment, vertices })
            .collect(),
        blended_vertices: summary.blended_vertices,
    };
    Ok((next, op))
}

/// Sets pose channels (the others keep theirs); returns the new state and the segments whose
/// motion changed.
pub fn set_channels(
    store: &dyn ObjectStore,
    state: &State,
    changed: &[Channel],
) -> Result<(State, Vec<String>), StepError> {
    let a = require_armature(store, state)?;
    let mut channels = a.pose.channels.clone();
    let mut moved = Vec::new();
    for c in changed {
        let i = a.rig.find(&c.segment)?;
        c.check()?;
        if !channels[i].same_motion(c) {
            moved.push(c.segment.clone());
        }
        channels[i] = c.clone();
    }
    let pose = make_pose(&a.rig, channels)?;
    let pose_id = store::write_pose(store, &pose)?;
    Ok((State { pose: Some(pose_id), ..state.clone() }, moved))
}

/// A pose change as the user gives it on the command line.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseRequest {
    /// The segment.
    pub segment: String,
    /// `local`, `armature` or `anatomical`.
    pub space: Space,
    /// Translation in `space` (mm).
    pub translate: Option<[f64; 3]>,
    /// Rotation: the axis as given, the axis vector in `space`, and degrees.
    pub rotate: Option<(String, [f64; 3], f64)>,
    /// A quaternion (w, x, y, z) to compose, in `space`.
    pub quaternion: Option<[f64; 4]>,
    /// Scale factors.
    pub scale: Option<[f64; 3]>,
}

/// Which frame a user's vectors are in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Space {
    /// The segment's channel space (its rest axes, carried by its posed parent).
    Local,
    /// The armature's axes.
    Armature,
    /// The anatomical frame of `relic axes` (x anterior, y dorsal, z lateral).
    Anatomical,
}

impl Space {
    fn name(self) -> &'static str {
        match self {
            Space::Local => "local",
            Space::Armature => "armature",
            Space::Anatomical => "anatomical",
        }
    }
}

/// Hamilton product `a · b` of (w, x, y, z) quaternions.
pub fn quat_mul(a: [f32; 4], b: [f32; 4]) -> [f32; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

/// A unit quaternion (w, x, y, z) of a rotation matrix (column-major), by Shepperd's method.
pub fn mat3_to_quat(m: &M3) -> [f32; 4] {
    let r = |row: usize, c: usize| f64::from(m[c][row]);
    let tr = r(0, 0) + r(1, 1) + r(2, 2);
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [0.25 * s, (r(2, 1) - r(1, 2)) / s, (r(0, 2) - r(2, 0)) / s, (r(1, 0) - r(0, 1)) / s]
    } else if r(0, 0) > r(1, 1) && r(0, 0) > r(2, 2) {
        let s = (1.0 + r(0, 0) - r(1, 1) - r(2, 2)).sqrt() * 2.0;
        [(r(2, 1) - r(1, 2)) / s, 0.25 * s, (r(0, 1) + r(1, 0)) / s, (r(0, 2) + r(2, 0)) / s]
    } else if r(1, 1) > r(2, 2) {
        let s = (1.0 + r(1, 1) - r(0, 0) - r(2, 2)).sqrt() * 2.0;
        [(r(0, 2) - r(2, 0)) / s, (r(0, 1) + r(1, 0)) / s, 0.25 * s, (r(1, 2) + r(2, 1)) / s]
    } else {
        let s = (1.0 + r(2, 2) - r(0, 0) - r(1, 1)).sqrt() * 2.0;
        [(r(1, 0) - r(0, 1)) / s, (r(0, 2) + r(2, 0)) / s, (r(1, 2) + r(2, 1)) / s, 0.25 * s]
    };
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let q = if q[0] < 0.0 { q.map(|x| -x / n) } else { q.map(|x| x / n) };
    q.map(|x| x as f32)
}

/// The 3×3 bases a channel's location and rotation act through for segment `i`: vectors in
/// armature space are `L3 · location` and rotations `RS3 · C3`.
fn channel_bases(rig: &Rig, pose: &PoseObject, i: usize) -> (M3, M3) {
    // P = [RS3·C3·s | L·loc]: with the channel at rest, P equals RS (and L's 3×3 for
    // local-location segments). Recover both from the current pose and channel matrices.
    let chan = pose::channel_matrix(&pose.channels[i], rig.segments[i].connect);
    let c3 = math::m3_of(&chan);
    let p3 = math::m3_of(&pose.pose[i]);
    let rs3 = math::mul3(&p3, &math::inv3(&c3));
    let l3 = if rig.segments[i].local_location {
        match rig.parent_of(i) {
            None => math::m3_of(&rig.rest[i].arm_mat),
            Some(p) => {
                let mut t = rig.rest[i].head_l;
                t[1] += rig.rest[p].length;
                math::m3_of(&math::mul4(&pose.pose[p], &math::m4_from(&rig.rest[i].bone_mat, t)))
            }
        }
    } else {
        match rig.parent_of(i) {
            None => math::I3,
            Some(p) => math::m3_of(&pose.pose[p]),
        }
    };
    (l3, rs3)
}

fn to_armature(space: Space, v: [f64; 3], axes: Option<&Axes>) -> Result<[f64; 3], StepError> {
    match space {
        Space::Armature | Space::Local => Ok(v),
        Space::Anatomical => {
            let a =
                axes.ok_or_else(|| StepError::Missing("--space anatomical needs `relic axes` first".into()))?;
            let f = |u: [f32; 3]| u.map(f64::from);
            let (x, y, z) = (f(a.anterior), f(a.dorsal), f(a.lateral));
            Ok([0, 1, 2].map(|k| v[0] * x[k] + v[1] * y[k] + v[2] * z[k]))
        }
    }
}

fn apply_m3_f64(m: &M3, v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| (0..3).map(|c| f64::from(m[c][r]) * v[c]).sum())
}

/// Applies a user's pose change to the current channel of a segment, converting vectors given
/// in armature or anatomical space into the channel's space.
pub fn pose_change(
    store: &dyn ObjectStore,
    state: &State,
    req: &PoseRequest,
) -> Result<PoseChange, StepError> {
    let a = require_armature(store, state)?;
    let i = a.rig.find(&req.segment)?;
    let (l3, rs3) = channel_bases(&a.rig, &a.pose, i);
    let mut ch = a.pose.channels[i].clone();
    let mut change = PoseChange {
        segment: req.segment.clone(),
        space: req.space.name().into(),
        translate: req.translate,
        translate_channel: None,
        rotate: None,
        scale: None,
        channel: ch.clone(),
    };
    if let Some(s) = req.scale {
        let shown = s.map(|x| x.to_string()).join(",");
        if s.iter().any(|x| !x.is_finite()) {
            return Err(
                RigError::Invalid(format!("--scale {shown}: the scale factors must be finite")).into()
            );
        }
        if s.iter().any(|x| *x <= 0.0 || (*x as f32) == 0.0) {
            return Err(RigError::Invalid(format!(
                "--scale {shown}: the scale factors must be positive (a negative scale mirrors the \
                 segment and turns its mesh inside out; zero flattens it)"
            ))
            .into());
        }
        let s = s.map(|x| x as f32);
        ch.scale = [ch.scale[0] * s[0], ch.scale[1] * s[1], ch.scale[2] * s[2]];
        ch.check_scale()?;
        change.scale = Some(s);
    }
    let mut compose = |axis_given: String, q: [f64; 4], degrees: f64, axis_channel: [f64; 3]| {
        if ch.rotation_mode != RotationMode::Quaternion {
            ch.quaternion = mat3_to_quat(&pose::rotation_matrix(&ch));
            ch.rotation_mode = RotationMode::Quaternion;
        }
        let qf = q.map(|x| x as f32);
        ch.quaternion = quat_mul(qf, ch.quaternion);
        change.rotate = Some(Rotate {
            axis_given,
            degrees,
            axis_channel: axis_channel.map(|x| x as f32),
            quaternion: qf,
        });
    };
    let to_channel_axis = |v: [f64; 3]| -> Result<[f64; 3], StepError> {
        let v = match req.space {
            Space::Local => v,
            _ => apply_m3_f64(&math::inv3(&rs3), to_armature(req.space, v, state.axes.as_ref())?),
        };
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !(n.is_finite() && n > 0.0) {
            return Err(RigError::Invalid("a rotation axis must be a non-zero vector".into()).into());
        }
        Ok(v.map(|x| x / n))
    };
    if let Some((given, axis, deg)) = &req.rotate {
        if !deg.is_finite() {
            return Err(RigError::Invalid(format!("rotation angle {deg} is not finite")).into());
        }
        let u = to_channel_axis(*axis)?;
        let half = deg.to_radians() / 2.0;
        let (s, c) = (libm::sin(half), libm::cos(half));
        compose(given.clone(), [c, u[0] * s, u[1] * s, u[2] * s], *deg, u);
    }
    if let Some(q) = req.quaternion {
        let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        if !(n.is_finite() && n > 0.0) {
            return Err(RigError::Invalid(format!("--quat {q:?} must be a non-zero quaternion")).into());
        }
        let v = [q[1] / n, q[2] / n, q[3] / n];
        let vl = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        let w = q[0] / n;
        let deg = 2.0 * libm::atan2(vl, w).to_degrees();
        let (u, given) = if vl > 0.0 {
            (to_channel_axis(v)?, format!("{},{},{}", v[0], v[1], v[2]))
        } else {
            ([0.0, 0.0, 1.0], "none".into())
        };
        let s = vl.min(1.0);
        compose(given, [w, u[0] * s, u[1] * s, u[2] * s], deg, u);
    }
    if let Some(t) = req.translate {
        if t.iter().any(|x| !x.is_finite()) {
            return Err(RigError::Invalid(format!("--translate {t:?} is not finite")).into());
        }
        if let Some(x) = t.iter().find(|x| x.abs() > pose::MAX_MILLIMETRES) {
            return Err(RigError::Invalid(format!(
                "--translate: {x:e} mm is beyond ±{:e} mm, farther than any specimen reaches",
                pose::MAX_MILLIMETRES
            ))
            .into());
        }
        let local = match req.space {
            Space::Local => t,
            _ => apply_m3_f64(&math::inv3(&l3), to_armature(req.space, t, state.axes.as_ref())?),
        };
        let lf = local.map(|x| x as f32);
        if a.rig.segments[i].connect {
            return Err(RigError::Invalid(format!(
                "segment {:?} is connected to its parent, so it cannot be translated; rotate or scale it, or move its parent",
                req.segment
            ))
            .into());
        }
        ch.location = math::add(ch.location, lf);
        change.translate_channel = Some(lf);
    }
    ch.check()?;
    change.channel = ch;
    Ok(change)
}

/// Parses an armature axis (`+X`, `-Y`, `Z`) into a unit vector.
pub fn parse_axis(s: &str) -> Option<[f32; 3]> {
    let (sign, axis) = match s.as_bytes() {
        [b'+', a] | [a] => (1.0, *a),
        [b'-', a] => (-1.0, *a),
        _ => return None,
    };
    let k = match axis.to_ascii_uppercase() {
        b'X' => 0,
        b'Y' => 1,
        b'Z' => 2,
        _ => return None,
    };
    let mut v = [0.0; 3];
    v[k] = sign;
    Some(v)
}

/// Resolves `relic axes`: the lateral axis defaults to anterior × dorsal.
pub fn make_axes(anterior: &str, dorsal: &str, lateral: Option<&str>) -> Result<AxesOp, RigError> {
    let bad = |s: &str| RigError::Invalid(format!("{s:?} is not an axis; use +X, -X, +Y, -Y, +Z or -Z"));
    let a = parse_axis(anterior).ok_or_else(|| bad(anterior))?;
    let d = parse_axis(dorsal).ok_or_else(|| bad(dorsal))?;
    if math::dot(a, d) != 0.0 {
        return Err(RigError::Invalid(format!(
            "--anterior {anterior} and --dorsal {dorsal} must be different axes"
        )));
    }
    let l = match lateral {
        Some(s) => {
            let l = parse_axis(s).ok_or_else(|| bad(s))?;
            if math::dot(l, a) != 0.0 || math::dot(l, d) != 0.0 {
                return Err(RigError::Invalid(format!(
                    "--lateral {s} must differ from the anterior and dorsal axes"
                )));
            }
            l
        }
        None => math::cross(a, d),
    };
    let name = |v: V3| {
        let k = v.iter().position(|x| *x != 0.0).unwrap_or(0);
        format!("{}{}", if v[k] > 0.0 { "+" } else { "-" }, ["X", "Y", "Z"][k])
    };
    Ok(AxesOp {
        anterior: name(a),
        dorsal: name(d),
        lateral: name(l),
        axes: Axes { anterior: a, dorsal: d, lateral: l },
    })
}

/// The base mesh of a state.
pub fn base_mesh(store: &dyn ObjectStore, state: &State) -> Result<Mesh, StepError> {
    Ok(store::read_mesh(store, &state.base)?)
}
