//! The JSON that `relic … --json` writes: stable field names, described by the JSON Schemas in
//! `schema/` (generated from these types by [`schemas`]; a test fails when a committed schema
//! is stale).
//!
//! **These types are not the stored ones.** Objects are hashed into their ids, so their
//! encoding is frozen ([`crate::store`]); what `--json` prints is built from them here (the
//! recorded steps in [`op`]), so the JSON can gain fields or better names without changing any
//! id. No type in this module is ever stored.

pub mod op;

use crate::mesh::{MeshStats, ResultHash};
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
    pub op: op::Operation,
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
            op: (&c.op).into(),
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
    /// When the first parent is a commit this partial clone did not fetch: its id. The step's
    /// motion is measured from that parent, so `measurements` is then empty.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parent_not_fetched: Option<CommitId>,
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
    /// Commits on the first-parent chain, the delineation included; in a partial clone whose
    /// chain stops before the delineation (`partial`), the fetched ones.
    pub steps: u64,
    /// Whether the first-parent chain stops at a commit this partial clone did not fetch.
    #[serde(default)]
    pub partial: bool,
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
    pub inherit_scale: op::InheritScale,
    /// Location channel in the segment's own axes.
    pub local_location: bool,
    /// Deforms the mesh.
    pub deform: bool,
    /// Its pose channel at this commit.
    pub channel: op::Channel,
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

/// A ref's value in `relic oplog --json`: a commit id (64 hex digits) or `ref: NAME` for a
/// symbolic ref (`HEAD` on a branch); none when the ref did not exist (before) or was deleted
/// (after).
pub fn ref_value(t: &Option<crate::store::RefTarget>) -> Option<String> {
    match t {
        None => None,
        Some(crate::store::RefTarget::Commit(c)) => Some(c.to_string()),
        Some(crate::store::RefTarget::Symbolic(s)) => Some(format!("ref: {s}")),
    }
}

/// One ref a command moved, in `relic oplog --json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct OplogUpdate {
    /// The ref (`HEAD`, `refs/heads/main`, `refs/tags/v1`).
    pub name: String,
    /// Its value before: a commit id or `ref: NAME`; none when it did not exist.
    pub old: Option<String>,
    /// Its value after; none when the command deleted it.
    pub new: Option<String>,
}

/// One entry of `relic oplog --json` (newest first).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct OplogEntry {
    /// The entry's id.
    pub id: crate::store::OpEntryId,
    /// RFC 3339 time.
    pub time: String,
    /// `Name <email>`.
    pub author: String,
    /// The command as typed.
    pub command: String,
    /// Every ref it moved.
    pub updates: Vec<OplogUpdate>,
    /// The entry it took back (`relic undo`), if any.
    pub undoes: Option<crate::store::OpEntryId>,
    /// A bisection's move of HEAD, which `relic undo` passes over.
    pub transient: bool,
}

impl OplogEntry {
    /// Builds the entry `id`.
    pub fn new(id: crate::store::OpEntryId, e: &crate::store::OpEntry) -> Self {
        OplogEntry {
            id,
            time: format_time(e.time),
            author: e.author.to_string(),
            command: e.command.clone(),
            updates: e
                .updates
                .iter()
                .map(|u| OplogUpdate { name: u.name.clone(), old: ref_value(&u.old), new: ref_value(&u.new) })
                .collect(),
            undoes: e.undoes,
            transient: e.transient,
        }
    }
}

/// One branch in `relic branch --json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BranchEntry {
    /// The branch name: without `refs/heads/`, or `REMOTE/BRANCH` for a remote-tracking branch
    /// (`relic branch -r` or `-a`).
    pub name: String,
    /// The remote of a remote-tracking branch; absent for a local branch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub remote: Option<String>,
    /// The commit it points at.
    pub commit: CommitId,
    /// Whether it is the current branch.
    pub current: bool,
    /// The first line of that commit's message.
    pub message: String,
}

/// What `relic branch --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BranchList {
    /// The commit of a detached HEAD; none when HEAD is on a branch.
    pub detached: Option<CommitId>,
    /// Every branch listed, by name: local ones, then (`-a`) remote-tracking ones; with `-r`
    /// only the remote-tracking ones.
    pub branches: Vec<BranchEntry>,
}

/// One tag in `relic tag --json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TagEntry {
    /// The tag name (without `refs/tags/`).
    pub name: String,
    /// The commit it names.
    pub commit: CommitId,
}

/// One step of the legend of `relic blame --json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BlameStep {
    /// The step's colour in the PLY, `#rrggbb`.
    pub color: String,
    /// Vertices it changed last.
    pub vertices: u64,
    /// The step's commit.
    pub commit: CommitId,
    /// The first line of its message.
    pub message: String,
}

/// What `relic blame --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BlameOutput {
    /// The commit blamed.
    pub commit: CommitId,
    /// The PLY written.
    pub file: String,
    /// The steps (first parents, oldest first) that changed at least one vertex last.
    pub steps: Vec<BlameStep>,
}

/// What `relic export --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ExportOutput {
    /// The exported commit.
    pub commit: CommitId,
    /// Its result hash.
    pub result: ResultHash,
    /// The file written.
    pub file: String,
    /// `stl`, `ply` or `obj`.
    pub format: String,
    /// Vertices written.
    pub vertices: u64,
    /// Triangles written.
    pub triangles: u64,
    /// The colour map (`tension`, `provenance`, `weights:SEG`, `blame`, `diff:REV`), if any.
    pub color: Option<String>,
    /// What the file cannot keep (STL welding, vertex order), one sentence each.
    pub warnings: Vec<String>,
}

/// What `relic rev-parse --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RevParseOutput {
    /// The revision as given.
    pub rev: String,
    /// The full commit id.
    pub id: CommitId,
}

/// What `relic gc --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GcOutput {
    /// Objects removed.
    pub removed: u64,
    /// Their size on disk (bytes).
    pub bytes: u64,
    /// Objects kept (reachable).
    pub kept: u64,
    /// Operation-log entries cut off (`--keep-ops`).
    pub dropped_ops: u64,
}

/// One remote in `relic remote --json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RemoteEntry {
    /// Its name.
    pub name: String,
    /// The git URL or path.
    pub url: String,
}

/// One recorded step of `relic demo --json`, scored against the ground truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct DemoStep {
    /// The workflow step.
    pub step: String,
    /// Its commit.
    pub id: CommitId,
    /// RMS distance of the delineated vertices to their true positions (mm).
    pub rms_mm: f64,
    /// Largest such distance (mm).
    pub max_mm: f64,
    /// Mean distance of the complete bone in life to the result's surface (mm).
    pub surface_mean_mm: f64,
    /// Largest such distance (mm).
    pub surface_max_mm: f64,
}

/// What `relic demo --json` writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct DemoOutput {
    /// The repository's folder.
    pub dir: String,
    /// The recorded steps, in order.
    pub commits: Vec<DemoStep>,
}

/// Every schema relic publishes: `(file name in schema/, schema)`.
pub fn schemas() -> Vec<(&'static str, schemars::Schema)> {
    vec![
        ("log.schema.json", schemars::schema_for!(Vec<LogEntry>)),
        ("commit.schema.json", schemars::schema_for!(LogEntry)),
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
        ("oplog.schema.json", schemars::schema_for!(Vec<OplogEntry>)),
        ("branch.schema.json", schemars::schema_for!(BranchList)),
        ("tag.schema.json", schemars::schema_for!(Vec<TagEntry>)),
        ("blame.schema.json", schemars::schema_for!(BlameOutput)),
        ("export.schema.json", schemars::schema_for!(ExportOutput)),
        ("rev-parse.schema.json", schemars::schema_for!(RevParseOutput)),
        ("gc.schema.json", schemars::schema_for!(GcOutput)),
        ("remote.schema.json", schemars::schema_for!(Vec<RemoteEntry>)),
        ("demo.schema.json", schemars::schema_for!(DemoOutput)),
        ("report.schema.json", schemars::schema_for!(crate::report::ReportOutput)),
    ]
}
