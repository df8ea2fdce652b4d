//! The JSON view of a recorded step: what `relic log/show --json` and a git mirror's
//! `relic.json` write for a commit's [`Operation`](crate::ops::Operation).
//!
//! These types mirror the stored ones field for field, but they are separate: the stored types
//! ([`crate::ops`], [`crate::history::merge::MergeOp`], the rig's channels and segments) are
//! hashed into object ids, so their encoding is frozen; these are the JSON contract described by
//! `schema/*.json`, and can gain fields or better names without changing any id. Each view is
//! built from its stored type (`From<&…>`), and carries the same names as the stored types so
//! the schemas keep their definitions' names.

use crate::ops::{self, recon, retro};
use crate::store::CommitId;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// One recorded step. Encoded with its `kind` beside its parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Operation {
    /// The import of the delineated mesh: the root of every history.
    Delineation(Delineation),
    /// An armature imported from a file.
    RigImport(RigImport),
    /// A segment added to the armature.
    RigAdd(RigAdd),
    /// A plastic step: a segment split into subsegments, its weights revised near the joints.
    RigSubdivide(RigSubdivide),
    /// Vertex weights imported from a file.
    WeightsImport(WeightsImport),
    /// Automatic fragment weights.
    WeightsAuto(WeightsAuto),
    /// A pose step given on the command line: segments translated, rotated or scaled.
    Pose(PoseStep),
    /// A pose step imported from a file.
    PoseImport(PoseImport),
    /// The anatomical frame set.
    Axes(AxesOp),
    /// An edit made elsewhere (e.g. a Blender sculpt), recorded as a delta.
    CommitMesh(CommitMesh),
    /// Infill: boundary loops triangulated.
    FillHoles(FillHoles),
    /// Laplacian or Taubin smoothing.
    Smooth(Smooth),
    /// Small connected components removed.
    RemoveIslands(RemoveIslands),
    /// Mirrored about a plane.
    Reflect(Reflect),
    /// Another step's effect taken out.
    Revert(RevertOp),
    /// Two lines of restoration joined.
    Merge(MergeOp),
}

impl From<&ops::Operation> for Operation {
    fn from(op: &ops::Operation) -> Self {
        match op {
            ops::Operation::Delineation(x) => Operation::Delineation(x.into()),
            ops::Operation::RigImport(x) => Operation::RigImport(x.into()),
            ops::Operation::RigAdd(x) => Operation::RigAdd(x.into()),
            ops::Operation::RigSubdivide(x) => Operation::RigSubdivide(x.into()),
            ops::Operation::WeightsImport(x) => Operation::WeightsImport(x.into()),
            ops::Operation::WeightsAuto(x) => Operation::WeightsAuto(x.into()),
            ops::Operation::Pose(x) => Operation::Pose(x.into()),
            ops::Operation::PoseImport(x) => Operation::PoseImport(x.into()),
            ops::Operation::Axes(x) => Operation::Axes(x.into()),
            ops::Operation::CommitMesh(x) => Operation::CommitMesh(x.into()),
            ops::Operation::FillHoles(x) => Operation::FillHoles(x.into()),
            ops::Operation::Smooth(x) => Operation::Smooth(x.into()),
            ops::Operation::RemoveIslands(x) => Operation::RemoveIslands(x.into()),
            ops::Operation::Reflect(x) => Operation::Reflect(x.into()),
            ops::Operation::Revert(x) => Operation::Revert(x.into()),
            ops::Operation::Merge(x) => Operation::Merge(x.into()),
        }
    }
}

/// Parameters of the delineation: where the base mesh came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Delineation {
    /// The file name the mesh was imported from (without its folder).
    pub source: String,
    /// blake3 of the source file's bytes, 64 hex digits.
    pub source_blake3: String,
    /// Size of the source file in bytes.
    pub source_bytes: u64,
    /// `stl`, `ply` or `obj`.
    pub format: String,
    /// The file's encoding (`binary`, `ascii`, `binary_little_endian`, `binary_big_endian`).
    pub encoding: String,
    /// The specimen's name, when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub specimen: Option<String>,
    /// Units of the coordinates (`mm` by default).
    pub units: String,
    /// Number of vertices imported.
    pub vertices: u64,
    /// Number of triangles imported.
    pub triangles: u64,
    /// For STL: triangle corners before welding bit-identical positions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub welded_corners: Option<u64>,
}

impl From<&ops::Delineation> for Delineation {
    fn from(d: &ops::Delineation) -> Self {
        Delineation {
            source: d.source.clone(),
            source_blake3: d.source_blake3.clone(),
            source_bytes: d.source_bytes,
            format: d.format.clone(),
            encoding: d.encoding.clone(),
            specimen: d.specimen.clone(),
            units: d.units.clone(),
            vertices: d.vertices,
            triangles: d.triangles,
            welded_corners: d.welded_corners,
        }
    }
}

/// Parameters of a rig import.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RigImport {
    /// The file name.
    pub source: String,
    /// `blender` or `relic`.
    pub format: String,
    /// blake3 of the file.
    pub source_blake3: String,
    /// The segments, rig order.
    pub segments: Vec<String>,
    /// Segments whose pose channels were kept from the previous state.
    pub kept_pose: Vec<String>,
}

impl From<&retro::RigImport> for RigImport {
    fn from(r: &retro::RigImport) -> Self {
        RigImport {
            source: r.source.clone(),
            format: r.format.clone(),
            source_blake3: r.source_blake3.clone(),
            segments: r.segments.clone(),
            kept_pose: r.kept_pose.clone(),
        }
    }
}

/// Parameters of `relic rig add`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RigAdd {
    /// The segment as given (roll in degrees).
    pub segment: SegmentFile,
}

impl From<&retro::RigAdd> for RigAdd {
    fn from(r: &retro::RigAdd) -> Self {
        RigAdd { segment: (&r.segment).into() }
    }
}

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

impl From<&retro::AddedSegment> for SegmentFile {
    fn from(s: &retro::AddedSegment) -> Self {
        SegmentFile {
            name: s.name.clone(),
            head: s.head,
            tail: s.tail,
            roll_deg: s.roll_deg,
            parent: s.parent.clone(),
            connect: s.connect,
            inherit_rotation: s.inherit_rotation,
            inherit_scale: s.inherit_scale.into(),
            local_location: s.local_location,
            deform: s.deform,
        }
    }
}

/// How a segment inherits its parent's scale (Blender's `inherit_scale`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, Default)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum InheritScale {
    /// Rotation and scale, shear included.
    #[default]
    Full,
    /// Rotation and scale without shear.
    FixShear,
    /// Scale along the segment's own axes.
    Aligned,
    /// The average scale.
    Average,
    /// No scale.
    None,
    /// Blender's pre-2.81 "no scale".
    NoneLegacy,
}

impl From<crate::rig::InheritScale> for InheritScale {
    fn from(s: crate::rig::InheritScale) -> Self {
        use crate::rig::InheritScale as S;
        match s {
            S::Full => InheritScale::Full,
            S::FixShear => InheritScale::FixShear,
            S::Aligned => InheritScale::Aligned,
            S::Average => InheritScale::Average,
            S::None => InheritScale::None,
            S::NoneLegacy => InheritScale::NoneLegacy,
        }
    }
}

/// Parameters of a plastic step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RigSubdivide {
    /// The segment split.
    pub segment: String,
    /// Number of parts.
    pub parts: u32,
    /// Width of the blended weight zone around each new joint (mm).
    pub blend_mm: f64,
    /// The new subsegments, proximal to distal.
    pub new_segments: Vec<String>,
}

impl From<&retro::RigSubdivide> for RigSubdivide {
    fn from(r: &retro::RigSubdivide) -> Self {
        RigSubdivide {
            segment: r.segment.clone(),
            parts: r.parts,
            blend_mm: r.blend_mm,
            new_segments: r.new_segments.clone(),
        }
    }
}

/// Parameters of a weights import.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct WeightsImport {
    /// The file name.
    pub source: String,
    /// `blender` or `relic`.
    pub format: String,
    /// blake3 of the file.
    pub source_blake3: String,
    /// Number of groups.
    pub groups: u64,
    /// Number of `(vertex, weight)` entries.
    pub entries: u64,
    /// Groups that name no deforming segment (kept, contributing nothing).
    pub unused_groups: Vec<String>,
}

impl From<&retro::WeightsImport> for WeightsImport {
    fn from(w: &retro::WeightsImport) -> Self {
        WeightsImport {
            source: w.source.clone(),
            format: w.format.clone(),
            source_blake3: w.source_blake3.clone(),
            groups: w.groups,
            entries: w.entries,
            unused_groups: w.unused_groups.clone(),
        }
    }
}

/// How many vertices one segment weighs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SegmentVertices {
    /// The segment.
    pub segment: String,
    /// Its vertices.
    pub vertices: u64,
}

/// Parameters and outcome of automatic weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct WeightsAuto {
    /// Width of the blend zone (mm).
    pub blend_mm: f64,
    /// Connected components (fragments) found.
    pub components: u64,
    /// Vertices per segment.
    pub vertices_per_segment: Vec<SegmentVertices>,
    /// Vertices weighed to two segments.
    pub blended_vertices: u64,
}

impl From<&retro::WeightsAuto> for WeightsAuto {
    fn from(w: &retro::WeightsAuto) -> Self {
        WeightsAuto {
            blend_mm: w.blend_mm,
            components: w.components,
            vertices_per_segment: w
                .vertices_per_segment
                .iter()
                .map(|s| SegmentVertices { segment: s.segment.clone(), vertices: s.vertices })
                .collect(),
            blended_vertices: w.blended_vertices,
        }
    }
}

/// A rotation as the user gave it and as it was recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Rotate {
    /// The axis as given (`Z`, `0,0.3,1`, `dorsal`).
    pub axis_given: String,
    /// The angle (degrees, right-handed about the axis).
    pub degrees: f64,
    /// The unit axis in the segment's channel space.
    pub axis_channel: [f32; 3],
    /// The rotation as a quaternion (w, x, y, z), composed onto the channel's.
    pub quaternion: [f32; 4],
}

/// One segment's change in a pose step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PoseChange {
    /// The segment.
    pub segment: String,
    /// `local`, `armature` or `anatomical`.
    pub space: String,
    /// The translation as given (mm, in `space`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub translate: Option<[f64; 3]>,
    /// The translation added to the location channel (mm, channel space).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub translate_channel: Option<[f32; 3]>,
    /// The rotation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotate: Option<Rotate>,
    /// The scale factors multiplied onto the channel's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<[f32; 3]>,
    /// The channel after the step.
    pub channel: Channel,
}

/// A pose step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PoseStep {
    /// What changed, per segment.
    pub changes: Vec<PoseChange>,
}

impl From<&retro::PoseStep> for PoseStep {
    fn from(p: &retro::PoseStep) -> Self {
        PoseStep {
            changes: p
                .changes
                .iter()
                .map(|c| PoseChange {
                    segment: c.segment.clone(),
                    space: c.space.clone(),
                    translate: c.translate,
                    translate_channel: c.translate_channel,
                    rotate: c.rotate.as_ref().map(|r| Rotate {
                        axis_given: r.axis_given.clone(),
                        degrees: r.degrees,
                        axis_channel: r.axis_channel,
                        quaternion: r.quaternion,
                    }),
                    scale: c.scale,
                    channel: (&c.channel).into(),
                })
                .collect(),
        }
    }
}

/// One segment's pose channel: location, rotation and scale in Blender's channel space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Channel {
    /// The segment.
    pub segment: String,
    /// Location (mm, the segment's rest axes carried by its posed parent); ignored when connected.
    pub location: [f32; 3],
    /// Which rotation value applies.
    pub rotation_mode: RotationMode,
    /// Quaternion (w, x, y, z); normalised when used.
    pub quaternion: [f32; 4],
    /// Euler angles (radians).
    pub euler: [f32; 3],
    /// Axis-angle (angle in radians, x, y, z).
    pub axis_angle: [f32; 4],
    /// Scale per axis.
    pub scale: [f32; 3],
}

impl From<&crate::rig::Channel> for Channel {
    fn from(c: &crate::rig::Channel) -> Self {
        Channel {
            segment: c.segment.clone(),
            location: c.location,
            rotation_mode: c.rotation_mode.into(),
            quaternion: c.quaternion,
            euler: c.euler,
            axis_angle: c.axis_angle,
            scale: c.scale,
        }
    }
}

/// Which rotation value of a channel is used (Blender's `rotation_mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, Default)]
pub enum RotationMode {
    /// `quaternion` (w, x, y, z).
    #[default]
    #[serde(rename = "QUATERNION")]
    Quaternion,
    /// Euler angles, X applied first.
    #[serde(rename = "XYZ")]
    Xyz,
    /// Euler angles, X first, then Z, then Y.
    #[serde(rename = "XZY")]
    Xzy,
    /// Euler angles, Y first.
    #[serde(rename = "YXZ")]
    Yxz,
    /// Euler angles, Y first, then Z.
    #[serde(rename = "YZX")]
    Yzx,
    /// Euler angles, Z first, then X.
    #[serde(rename = "ZXY")]
    Zxy,
    /// Euler angles, Z first, then Y.
    #[serde(rename = "ZYX")]
    Zyx,
    /// `axis_angle` (angle, x, y, z).
    #[serde(rename = "AXIS_ANGLE")]
    AxisAngle,
}

impl From<crate::rig::RotationMode> for RotationMode {
    fn from(m: crate::rig::RotationMode) -> Self {
        use crate::rig::RotationMode as M;
        match m {
            M::Quaternion => RotationMode::Quaternion,
            M::Xyz => RotationMode::Xyz,
            M::Xzy => RotationMode::Xzy,
            M::Yxz => RotationMode::Yxz,
            M::Yzx => RotationMode::Yzx,
            M::Zxy => RotationMode::Zxy,
            M::Zyx => RotationMode::Zyx,
            M::AxisAngle => RotationMode::AxisAngle,
        }
    }
}

/// One step imported from a pose file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PoseImport {
    /// The file name.
    pub source: String,
    /// `blender` or `relic`.
    pub format: String,
    /// blake3 of the file.
    pub source_blake3: String,
    /// The step's index in the file.
    pub step: u64,
    /// The step's description, if the file gives one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// Segments whose channels changed.
    pub segments: Vec<String>,
}

impl From<&retro::PoseImport> for PoseImport {
    fn from(p: &retro::PoseImport) -> Self {
        PoseImport {
            source: p.source.clone(),
            format: p.format.clone(),
            source_blake3: p.source_blake3.clone(),
            step: p.step,
            description: p.description.clone(),
            segments: p.segments.clone(),
        }
    }
}

/// A revert: which step's effect was taken out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RevertOp {
    /// The reverted commit.
    pub reverted: CommitId,
    /// Its message.
    pub message: String,
}

impl From<&retro::RevertOp> for RevertOp {
    fn from(r: &retro::RevertOp) -> Self {
        RevertOp { reverted: r.reverted, message: r.message.clone() }
    }
}

/// The anatomical frame as given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct AxesOp {
    /// The armature axis pointing anteriorly (`+X`, `-Z`, …).
    pub anterior: String,
    /// The armature axis pointing dorsally.
    pub dorsal: String,
    /// The armature axis pointing laterally.
    pub lateral: String,
    /// The resolved frame.
    pub axes: Axes,
}

/// The anatomical frame: which armature axis points anteriorly, dorsally and laterally.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Axes {
    /// Unit vector pointing anteriorly (armature space).
    pub anterior: [f32; 3],
    /// Unit vector pointing dorsally.
    pub dorsal: [f32; 3],
    /// Unit vector pointing laterally (away from the midline).
    pub lateral: [f32; 3],
}

impl From<&crate::store::Axes> for Axes {
    fn from(a: &crate::store::Axes) -> Self {
        Axes { anterior: a.anterior, dorsal: a.dorsal, lateral: a.lateral }
    }
}

impl From<&retro::AxesOp> for AxesOp {
    fn from(a: &retro::AxesOp) -> Self {
        AxesOp {
            anterior: a.anterior.clone(),
            dorsal: a.dorsal.clone(),
            lateral: a.lateral.clone(),
            axes: (&a.axes).into(),
        }
    }
}

/// Parameters and outcome of `relic commit --mesh`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CommitMesh {
    /// The file name.
    pub source: String,
    /// blake3 of the file.
    pub source_blake3: String,
    /// `infill`, `sculpt`, `smooth` or `other`.
    pub edit: String,
    /// `displacement` (same vertices and triangles) or `remesh` (new topology).
    pub representation: String,
    /// Vertices of the result.
    pub vertices: u64,
    /// Triangles of the result.
    pub triangles: u64,
    /// Vertices displaced.
    pub moved_vertices: u64,
    /// Vertices at no previous vertex's position (anchored to the nearest one).
    pub added_vertices: u64,
}

impl From<&recon::CommitMesh> for CommitMesh {
    fn from(c: &recon::CommitMesh) -> Self {
        CommitMesh {
            source: c.source.clone(),
            source_blake3: c.source_blake3.clone(),
            edit: c.edit.clone(),
            representation: c.representation.clone(),
            vertices: c.vertices,
            triangles: c.triangles,
            moved_vertices: c.moved_vertices,
            added_vertices: c.added_vertices,
        }
    }
}

/// Parameters and outcome of `relic fill-holes`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FillHoles {
    /// Longest loop filled (edges).
    pub max_edges: u32,
    /// Sizes of the loops filled.
    pub filled: Vec<u32>,
    /// Sizes of the loops left.
    pub left: Vec<u32>,
    /// Triangles added.
    pub triangles_added: u64,
}

impl From<&recon::FillHoles> for FillHoles {
    fn from(f: &recon::FillHoles) -> Self {
        FillHoles {
            max_edges: f.max_edges,
            filled: f.filled.clone(),
            left: f.left.clone(),
            triangles_added: f.triangles_added,
        }
    }
}

/// Parameters and outcome of `relic smooth`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Smooth {
    /// `laplacian` or `taubin`.
    pub method: String,
    /// Iterations.
    pub iterations: u32,
    /// λ.
    pub factor: f64,
    /// μ (Taubin only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mu: Option<f64>,
    /// The region as given, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub region: Option<String>,
    /// Whether boundary vertices were kept in place.
    pub boundary_kept: bool,
    /// Vertices allowed to move.
    pub movable_vertices: u64,
    /// Vertices that moved.
    pub moved_vertices: u64,
}

impl From<&recon::Smooth> for Smooth {
    fn from(s: &recon::Smooth) -> Self {
        Smooth {
            method: s.method.clone(),
            iterations: s.iterations,
            factor: s.factor,
            mu: s.mu,
            region: s.region.clone(),
            boundary_kept: s.boundary_kept,
            movable_vertices: s.movable_vertices,
            moved_vertices: s.moved_vertices,
        }
    }
}

/// Parameters and outcome of `relic remove-islands`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RemoveIslands {
    /// Components with fewer triangles are removed.
    pub min_triangles: u64,
    /// Components removed.
    pub removed_components: u64,
    /// Triangles removed.
    pub removed_triangles: u64,
    /// Vertices removed.
    pub removed_vertices: u64,
    /// Components kept.
    pub kept_components: u64,
}

impl From<&recon::RemoveIslands> for RemoveIslands {
    fn from(r: &recon::RemoveIslands) -> Self {
        RemoveIslands {
            min_triangles: r.min_triangles,
            removed_components: r.removed_components,
            removed_triangles: r.removed_triangles,
            removed_vertices: r.removed_vertices,
            kept_components: r.kept_components,
        }
    }
}

/// Parameters of `relic reflect`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Reflect {
    /// The plane as given (`X=0`, `1,0,0,-5`).
    pub plane: String,
    /// Unit normal.
    pub normal: [f64; 3],
    /// Offset along the normal (mm).
    pub offset: f64,
    /// Whether it mirrored back the reflection right below it in the stack, which it then
    /// removed: two equal reflections give the original bits back.
    pub cancels_previous: bool,
}

impl From<&recon::Reflect> for Reflect {
    fn from(r: &recon::Reflect) -> Self {
        Reflect {
            plane: r.plane.clone(),
            normal: r.normal,
            offset: r.offset,
            cancels_previous: r.cancels_previous,
        }
    }
}

/// The parameters of a merge commit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MergeOp {
    /// The commit merged into.
    pub ours: CommitId,
    /// The commit merged in.
    pub theirs: CommitId,
    /// Their merge base.
    pub base: CommitId,
    /// Conflicts and how each was resolved (`seg4.rotation: theirs`).
    pub resolved: Vec<String>,
}

impl From<&crate::history::merge::MergeOp> for MergeOp {
    fn from(m: &crate::history::merge::MergeOp) -> Self {
        MergeOp { ours: m.ours, theirs: m.theirs, base: m.base, resolved: m.resolved.clone() }
    }
}
