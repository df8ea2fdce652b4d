//! The JSON that `relic … --json` writes: stable field names, described by the JSON Schemas in
//! `schema/` (generated from these types by [`schemas`]; a test fails when a committed schema
//! is stale).

use crate::mesh::{MeshStats, ResultHash};
use crate::ops::Operation;
use crate::store::{Commit, CommitId, StateId, Timestamp};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Formats a timestamp as RFC 3339 in the author's offset (`2026-12-13T04:15:37+01:00`).
pub fn format_time(t: Timestamp) -> String {
    let offset =
        jiff::tz::Offset::from_seconds(t.offset_minutes.saturating_mul(60)).unwrap_or(jiff::tz::Offset::UTC);
    match jiff::Timestamp::from_second(t.seconds) {
        Ok(ts) => ts
            .to_zoned_datetime(jiff::tz::TimeZone::fixed(offset))
            .strftime("%Y-%m-%dT%H:%M:%S%:z")
            .to_string(),
        Err(_) => format!("@{}", t.seconds),
    }
}

/// One commit as `relic log --json` lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LogEntry {
    /// The commit id.
    pub id: CommitId,
    /// Parent commit ids.
    pub parents: Vec<CommitId>,
    /// The message.
    pub message: String,
    /// `Name <email>`.
    pub author: String,
    /// RFC 3339 time.
    pub time: String,
    /// The step, with its `kind` and parameters.
    pub op: Operation,
    /// The result hash.
    pub result: ResultHash,
}

impl LogEntry {
    /// Builds the entry of commit `id`.
    pub fn new(id: CommitId, c: &Commit) -> Self {
        LogEntry {
            id,
            parents: c.parents.clone(),
            message: c.message.clone(),
            author: c.author.to_string(),
            time: format_time(c.time),
            op: c.op.clone(),
            result: c.result,
        }
    }
}

/// What one pose step did to one segment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Measurement {
    /// The segment.
    pub segment: String,
    /// Rotation angle in degrees.
    pub angle_deg: f64,
    /// Unit rotation axis, armature space.
    pub axis: [f64; 3],
    /// Translation, armature space (mm).
    pub translation: [f64; 3],
    /// Length of the translation (mm).
    pub distance_mm: f64,
    /// Scale per axis (after / before).
    pub scale: [f64; 3],
    /// The motion in anatomical words, when `relic axes` is set.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub anatomical: Option<String>,
}

impl Measurement {
    /// Builds the measurement of a segment motion, worded with `axes` when given.
    pub fn new(m: &crate::rig::measure::SegmentMotion, axes: Option<&crate::store::Axes>) -> Self {
        Measurement {
            segment: m.segment.clone(),
            angle_deg: m.angle_deg,
            axis: m.axis,
            translation: m.translation,
            distance_mm: m.distance_mm,
            scale: m.scale,
            anatomical: axes.map(|a| crate::rig::measure::anatomical_words(m, a)),
        }
    }
}

/// A segment's evaluated matrices (rows of 4×4 matrices, armature space).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SegmentMatrices {
    /// The segment.
    pub segment: String,
    /// Its pose matrix (Blender's `PoseBone.matrix`).
    pub pose_matrix: [[f32; 4]; 4],
    /// Its deform matrix (pose matrix times the inverse rest matrix).
    pub deform_matrix: [[f32; 4]; 4],
}

/// Vertex counts by provenance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Provenance {
    /// Where the delineation put them.
    pub original: u64,
    /// Moved by retrodeformation.
    pub moved: u64,
    /// Added or displaced by reconstruction.
    pub reconstructed: u64,
}

/// What `relic show --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ShowOutput {
    /// The commit, as in `relic log --json`.
    #[serde(flatten)]
    pub commit: LogEntry,
    /// The state id.
    pub state: StateId,
    /// The relic version that recorded the commit.
    pub relic_version: String,
    /// Per moved segment, what the step did.
    pub measurements: Vec<Measurement>,
    /// The result mesh's measurements.
    pub mesh: MeshStats,
    /// Vertex counts by provenance.
    pub provenance: Provenance,
    /// Edge-length ratios of the result against the delineated mesh, when it is deformed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tension: Option<crate::mesh::tension::TensionStats>,
    /// Every segment's pose and deform matrix, when the state has an armature.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub segments: Vec<SegmentMatrices>,
}

/// A merge conflict, as `relic status --json` lists it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Conflict {
    /// `SEGMENT.CHANNEL` or the reconstruction step.
    pub path: String,
    /// Why.
    pub description: String,
}

/// What `relic status --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StatusOutput {
    /// The current branch; none when detached.
    pub branch: Option<String>,
    /// The commit `HEAD` resolves to.
    pub head: CommitId,
    /// Whether `HEAD` is detached.
    pub detached: bool,
    /// Unresolved merge conflicts (empty when none).
    pub conflicts: Vec<Conflict>,
    /// The state id.
    pub state: StateId,
    /// The result hash.
    pub result: ResultHash,
    /// Vertices of the base mesh.
    pub vertices: u64,
    /// Triangles of the base mesh.
    pub triangles: u64,
    /// Commits on the first-parent chain, the delineation included.
    pub steps: u64,
    /// Segments of the armature (rig order).
    pub segments: Vec<String>,
    /// Number of weight groups.
    pub weight_groups: u64,
    /// Segments whose pose is not the rest pose.
    pub posed_segments: Vec<String>,
}

/// The outcome of `relic verify --json`, one per commit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct VerifyEntry {
    /// The commit.
    pub id: CommitId,
    /// The recorded result hash.
    pub recorded: ResultHash,
    /// The re-evaluated result hash.
    pub evaluated: ResultHash,
    /// Whether they agree.
    pub ok: bool,
}

/// What `relic hash --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct HashOutput {
    /// The canonical result hash.
    pub hash: ResultHash,
    /// The file.
    pub file: String,
    /// Its vertices after import.
    pub vertices: u64,
    /// Its triangles.
    pub triangles: u64,
}

/// What `relic render --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RenderOutput {
    /// The rendered commit.
    pub commit: CommitId,
    /// The PNG files written, in order (one, or a turntable's).
    pub files: Vec<String>,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The view (`anterior`, …, `iso` or `AZ,EL`).
    pub view: String,
    /// Which axes name the view: `anatomical` (`relic axes`) or `armature` (no axes set).
    pub axes: String,
    /// Pixels per millimetre.
    pub pixels_per_mm: f64,
    /// Vertices of the rendered result.
    pub vertices: u64,
    /// Triangles of the rendered result.
    pub triangles: u64,
}

/// What `relic fsck --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FsckOutput {
    /// Objects checked.
    pub objects: u64,
    /// Refs checked.
    pub refs: u64,
    /// Objects nothing reaches (harmless leftovers of interrupted commands).
    pub unreachable: u64,
    /// Everything wrong; empty when the repository is sound.
    pub problems: Vec<String>,
}

/// One segment in `relic rig show --json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RigSegmentOutput {
    /// Name.
    pub name: String,
    /// Head (armature space, mm).
    pub head: [f32; 3],
    /// Tail (armature space, mm).
    pub tail: [f32; 3],
    /// Roll in degrees.
    pub roll_deg: f32,
    /// Roll in radians, as stored.
    pub roll: f32,
    /// The parent segment.
    pub parent: Option<String>,
    /// Head attached to the parent's tail.
    pub connect: bool,
    /// Follows the parent's rotation.
    pub inherit_rotation: bool,
    /// How it follows the parent's scale.
    pub inherit_scale: crate::rig::InheritScale,
    /// Location channel in the segment's own axes.
    pub local_location: bool,
    /// Deforms the mesh.
    pub deform: bool,
    /// Its pose channel at this commit.
    pub channel: crate::rig::Channel,
}

/// What `relic rig show --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RigShowOutput {
    /// The commit shown.
    pub commit: CommitId,
    /// Segments in rig order (depth-first, parents first).
    pub segments: Vec<RigSegmentOutput>,
    /// Armature object to world, rows.
    pub armature_matrix: [[f32; 4]; 4],
    /// Mesh object to world, rows.
    pub mesh_matrix: [[f32; 4]; 4],
    /// The file the rig was imported from, if any.
    pub source: Option<String>,
}

/// What `relic fragments --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct FragmentsOutput {
    /// The commit.
    pub commit: CommitId,
    /// The connected components of its delineated mesh.
    pub fragments: Vec<crate::rig::fragments::Fragment>,
}

/// Every schema relic publishes: `(file name in schema/, schema)`.
pub fn schemas() -> Vec<(&'static str, schemars::Schema)> {
    vec![
        ("log.schema.json", schemars::schema_for!(Vec<LogEntry>)),
        ("show.schema.json", schemars::schema_for!(ShowOutput)),
        ("status.schema.json", schemars::schema_for!(StatusOutput)),
        ("verify.schema.json", schemars::schema_for!(Vec<VerifyEntry>)),
        ("hash.schema.json", schemars::schema_for!(HashOutput)),
        ("fsck.schema.json", schemars::schema_for!(FsckOutput)),
        ("render.schema.json", schemars::schema_for!(RenderOutput)),
        ("demo-truth.schema.json", schemars::schema_for!(crate::demo::GroundTruth)),
        ("rig.schema.json", schemars::schema_for!(crate::rig::formats::RigFile)),
        ("weights.schema.json", schemars::schema_for!(crate::rig::formats::WeightsFile)),
        ("pose.schema.json", schemars::schema_for!(crate::rig::formats::PoseFile)),
        ("diff.schema.json", schemars::schema_for!(crate::history::diff::Diff)),
        ("relic-commit.schema.json", schemars::schema_for!(crate::remote::git::RelicJson)),
        ("rig-show.schema.json", schemars::schema_for!(RigShowOutput)),
        ("fragments.schema.json", schemars::schema_for!(FragmentsOutput)),
    ]
}
