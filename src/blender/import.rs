//! `relic blender import`: read what the extract script wrote, check all of it, then record
//! init (when there is no repository) + rig import + weights import + one commit per step.

use super::BridgeError;
use crate::mesh::{Mesh, result_hash};
use crate::ops::recon::{self, ReconKind};
use crate::ops::retro::{self, PoseImport, RigImport, WeightsImport};
use crate::ops::{Delineation, Operation};
use crate::repo::{CommandContext, Repo};
use crate::rig::{Channel, Rig, Weights, blender};
use crate::store::{self, CommitId, MemStore, Source, State};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What the extract script found in the `.blend`, and what it ignored.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Report {
    /// Blender's version string.
    #[serde(default)]
    pub blender_version: String,
    /// Every object of the file, with its type.
    #[serde(default)]
    pub found: String,
    /// The armature object used.
    #[serde(default)]
    pub armature: String,
    /// The mesh object used.
    #[serde(default)]
    pub mesh: String,
    /// Vertex count.
    #[serde(default)]
    pub vertices: u64,
    /// Polygon count.
    #[serde(default)]
    pub polygons: u64,
    /// Bone names, Blender's order.
    #[serde(default)]
    pub bones: Vec<String>,
    /// Vertex-group names, index order.
    #[serde(default)]
    pub vertex_groups: Vec<String>,
    /// Vertices in at least one group.
    #[serde(default)]
    pub vertices_in_any_group: u64,
    /// `poselib`, `action`, `markers` or `current`.
    #[serde(default)]
    pub steps_source: String,
    /// The step sources the file has, in the order of preference.
    #[serde(default)]
    pub steps_available: Vec<String>,
    /// What relic does not evaluate (other modifiers, shape keys, constraints, B-bones).
    #[serde(default)]
    pub ignored: Vec<String>,
    /// Other remarks.
    #[serde(default)]
    pub warnings: Vec<String>,
    /// The file's other mesh objects.
    #[serde(default)]
    pub other_meshes: Vec<OtherMesh>,
    /// Why nothing could be read.
    #[serde(default)]
    pub error: Option<String>,
}

/// A mesh object of the file other than the restored one.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct OtherMesh {
    /// Its name.
    #[serde(default)]
    pub name: String,
    /// Vertices of its evaluated mesh.
    #[serde(default)]
    pub vertices: u64,
    /// Triangles of its evaluated mesh (polygons fanned).
    #[serde(default)]
    pub triangles: u64,
    /// Whether its world matrix is the restored mesh's.
    #[serde(default)]
    pub same_matrix: bool,
    /// Its modifiers (evaluated into the mesh).
    #[serde(default)]
    pub modifiers: Vec<String>,
    /// The custom properties `relic blender open` gives the result object (`relic_result`,
    /// `relic_posed`, `relic_revision`, `relic_message`, `relic_recon`).
    #[serde(default)]
    pub tags: std::collections::BTreeMap<String, String>,
    /// `result.bin` when the script wrote its mesh there (the reconstruction result object).
    #[serde(default)]
    pub result_file: Option<String>,
}

/// One step to record.
#[derive(Debug, Clone)]
pub struct PlannedStep {
    /// The step's index in steps.json (1-based).
    pub index: u64,
    /// Its name: the commit message.
    pub name: String,
    /// Every segment's channel, rig order.
    pub channels: Vec<Channel>,
}

/// A complete, checked import, ready to record.
#[derive(Debug, Clone)]
pub struct ImportPlan {
    /// What the script found.
    pub report: Report,
    /// The delineated mesh, Blender's vertex order.
    pub mesh: Mesh,
    /// The delineation record.
    pub delineation: Delineation,
    rig: Rig,
    rig_source: Source,
    weights: Weights,
    weights_source: Source,
    unused_groups: Vec<String>,
    steps_source: Source,
    /// The steps.
    pub steps: Vec<PlannedStep>,
    /// The reconstruction result object (its index in `report.other_meshes`) and its mesh.
    result: Option<(usize, Mesh)>,
    /// Whether the result object is recorded (as a `commit --mesh` step on the last pose step).
    record_result: bool,
    /// What the file holds that is not recorded, found while checking it.
    pub warnings: Vec<String>,
}

/// What an import recorded, and what it says about the rest.
#[derive(Debug)]
pub struct Recorded {
    /// The repository.
    pub repo: Repo,
    /// The new commits, oldest first.
    pub ids: Vec<CommitId>,
    /// What was left out because it is already recorded or changes nothing.
    pub notes: Vec<String>,
    /// What the file holds that was not recorded and needs the user's attention.
    pub warnings: Vec<String>,
    /// When nothing was recorded: why, naming the commit the file's last step is.
    pub nothing: Option<String>,
}

#[derive(Default)]
struct Said {
    notes: Vec<String>,
    warnings: Vec<String>,
    /// The steps found already recorded: (step name, commit, its message).
    known: Vec<(String, CommitId, String)>,
}

fn read(dir: &Path, name: &str) -> Result<(Vec<u8>, Source), BridgeError> {
    let path = dir.join(name);
    let bytes = std::fs::read(&path)
        .map_err(|e| BridgeError::Blender(format!("Blender wrote no {name} ({}): {e}", path.display())))?;
    let source = Source { file: name.to_string(), blake3: blake3::hash(&bytes).to_hex().to_string() };
    Ok((bytes, source))
}

fn text(bytes: Vec<u8>, name: &str) -> Result<String, BridgeError> {
    String::from_utf8(bytes).map_err(|_| BridgeError::Input(format!("{name}: not UTF-8 text")))
}

/// Reads the report alone (an error the script found is [`BridgeError::Input`]).
pub fn read_report(dir: &Path) -> Result<Report, BridgeError> {
    let (bytes, _) = read(dir, "report.json")?;
    let report: Report = serde_json::from_slice(&bytes)
        .map_err(|e| BridgeError::Blender(format!("report.json from Blender is not readable: {e}")))?;
    match &report.error {
        Some(e) => Err(BridgeError::Input(e.clone())),
        None => Ok(report),
    }
}

/// Parses `base.bin`: `RELICMSH`, vertex, polygon and loop counts (u32 LE), then the f32
/// coordinates, the polygons' loop starts and totals and the loops' vertex indices (u32 LE).
/// Polygons are fan-triangulated like OBJ faces. Counts are checked against the length first.
pub fn parse_base(bytes: &[u8]) -> Result<Mesh, BridgeError> {
    let bad = |m: String| BridgeError::Input(format!("base.bin: {m}"));
    if bytes.len() < 20 || &bytes[..8] != b"RELICMSH" {
        return Err(bad("not a relic mesh dump".into()));
    }
    let u = |at: usize| u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    let (nv, np, nl) = (u(8) as u64, u(12) as u64, u(16) as u64);
    let want = 20 + 12 * nv + 8 * np + 4 * nl;
    if bytes.len() as u64 != want {
        return Err(bad(format!(
            "{nv} vertices, {np} polygons and {nl} loops need {want} bytes, the file has {}",
            bytes.len()
        )));
    }
    let (nv, np, nl) = (nv as usize, np as usize, nl as usize);
    let co = &bytes[20..20 + 12 * nv];
    let f = |at: usize| f32::from_le_bytes([co[at], co[at + 1], co[at + 2], co[at + 3]]);
    let positions: Vec<[f32; 3]> = (0..nv).map(|i| [f(12 * i), f(12 * i + 4), f(12 * i + 8)]).collect();
    let starts = 20 + 12 * nv;
    let totals = starts + 4 * np;
    let loops = totals + 4 * np;
    let mut triangles = Vec::with_capacity(nl.saturating_sub(2 * np));
    let mut poly = Vec::new();
    for p in 0..np {
        let (s, t) = (u(starts + 4 * p) as usize, u(totals + 4 * p) as usize);
        if t < 3 || s.checked_add(t).is_none_or(|e| e > nl) {
            return Err(bad(format!("polygon {p} has loops {s}..{} of {nl}", s.saturating_add(t))));
        }
        poly.clear();
        poly.extend((s..s + t).map(|l| u(loops + 4 * l)));
        for k in 1..poly.len() - 1 {
            triangles.push([poly[0], poly[k], poly[k + 1]]);
        }
    }
    Mesh::new(positions, triangles).map_err(|e| bad(e.to_string()))
}

/// Reads and checks everything the extract script wrote into `dir`; writes nothing.
///
/// `blend_name`, `blend_bytes` name the `.blend` in the delineation record. Every step is
/// recorded into a scratch store first, so any error surfaces here.
///
/// With `record_result`, the reconstruction result object `relic blender open` wrote is
/// recorded on top of the steps when it fits their last pose (see [`ImportPlan::record`]).
pub fn plan(
    dir: &Path,
    blend_name: &str,
    blend_bytes: &[u8],
    record_result: bool,
) -> Result<ImportPlan, BridgeError> {
    let report = read_report(dir)?;
    let (base, _) = read(dir, "base.bin")?;
    let mesh = parse_base(&base)?;
    let (rig_bytes, rig_source) = read(dir, "rig.json")?;
    let rig = blender::read_rig(&text(rig_bytes, "rig.json")?)
        .map_err(|e| BridgeError::Input(format!("{blend_name}: armature {:?}: {e}", report.armature)))?;
    let (w_bytes, weights_source) = read(dir, "weights.json")?;
    let (weights, stated) = blender::read_weights(&text(w_bytes, "weights.json")?)
        .map_err(|e| BridgeError::Input(format!("{blend_name}: mesh {:?}: {e}", report.mesh)))?;
    if stated.is_some_and(|n| n != mesh.vertex_count() as u64) {
        return Err(BridgeError::Input(format!(
            "{blend_name}: the weights of {:?} are for {} vertices, the mesh has {}",
            report.mesh,
            stated.unwrap_or(0),
            mesh.vertex_count()
        )));
    }
    let unused_groups = weights
        .groups
        .iter()
        .filter(|g| rig.index_of(&g.name).is_none_or(|i| !rig.segments[i].deform))
        .map(|g| g.name.clone())
        .collect();
    let mut warnings = Vec::new();
    // The rig and weights agree as every other step that brings them in checks it; a bone
    // without weights moves nothing, so a step that turns only it changes no vertex.
    let agreement = crate::rig::agreement::compare(&rig, &weights, mesh.vertex_count());
    if let Some(w) = agreement.warning() {
        let hint = if agreement.unweighted_segments.is_empty() {
            ""
        } else {
            "; in Blender, give those bones vertex groups with weights (Weight Paint, or \
             Parent with Automatic Weights) and import again"
        };
        warnings
            .push(format!("{blend_name}: armature {:?}, mesh {:?}: {w}{hint}", report.armature, report.mesh));
    }
    let mut result = None;
    for (i, o) in report.other_meshes.iter().enumerate() {
        if o.result_file.is_some() {
            let (bytes, _) = read(dir, "result.bin")?;
            let m = parse_base(&bytes)
                .map_err(|e| BridgeError::Input(format!("{blend_name}: mesh object {:?}: {e}", o.name)))?;
            result = Some((i, m));
        } else {
            warnings.push(format!(
                "{blend_name}: mesh object {:?} ({} vertices, {} triangles) is not imported: relic records \
                 one mesh, {:?}, and its restoration; {}",
                o.name, o.vertices, o.triangles, report.mesh, HOW_TO_COMMIT
            ));
        }
    }
    let (s_bytes, steps_source) = read(dir, "steps.json")?;
    let file_steps = blender::read_steps(&text(s_bytes, "steps.json")?)
        .map_err(|e| BridgeError::Input(format!("steps.json from Blender: {e}")))?;
    let mut steps = Vec::with_capacity(file_steps.len());
    for s in &file_steps {
        let mut channels = Vec::with_capacity(rig.segments.len());
        for seg in &rig.segments {
            let c = s.pose.get(&seg.name).ok_or_else(|| {
                BridgeError::Input(format!(
                    "{blend_name}: step {:?} has no channel for bone {:?}",
                    s.name, seg.name
                ))
            })?;
            channels.push(
                blender::channel(&seg.name, c)
                    .map_err(|e| BridgeError::Input(format!("{blend_name}: step {:?}: {e}", s.name)))?,
            );
        }
        steps.push(PlannedStep { index: s.index, name: s.name.clone(), channels });
    }
    let delineation = Delineation {
        source: blend_name.to_string(),
        source_blake3: blake3::hash(blend_bytes).to_hex().to_string(),
        source_bytes: blend_bytes.len() as u64,
        format: "blend".into(),
        encoding: format!("Blender {} mesh object {:?}", report.blender_version, report.mesh),
        specimen: None,
        units: "mm".into(),
        vertices: mesh.vertex_count() as u64,
        triangles: mesh.triangle_count() as u64,
        welded_corners: None,
    };
    let plan = ImportPlan {
        report,
        mesh,
        delineation,
        rig,
        rig_source,
        weights,
        weights_source,
        unused_groups,
        steps_source,
        steps,
        result,
        record_result,
        warnings,
    };
    // A dry run: every object built once in memory, so recording cannot fail on the data.
    let scratch = MemStore::new();
    let base_id = store::write_mesh(&scratch, &plan.mesh)?;
    plan.states(&scratch, State::of_base(base_id), None, &mut Said::default(), &mut |_, _, _| Ok(()))?;
    Ok(plan)
}

/// How a mesh made in Blender is recorded by hand.
const HOW_TO_COMMIT: &str = "to record it as an edit of the restored result, select it and press \
     Commit mesh in the relic add-on's sidebar, or export it in its own object space (PLY or OBJ, \
     Forward Y, Up Z) and run `relic commit --mesh FILE -m MESSAGE`";

/// Whether two poses move every segment alike: the same channels, or channels that differ only
/// in the rotation mode of a segment neither rotates (Blender keeps one rotation mode per bone,
/// so the rest pose of a `.blend` relic wrote has the modes of the revision's pose).
fn same_pose(a: &[Channel], b: &[Channel]) -> bool {
    use super::export::no_rotation;
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            x.same_motion(y)
                || (x.segment == y.segment
                    && x.location == y.location
                    && x.scale == y.scale
                    && no_rotation(x, x.rotation_mode)
                    && no_rotation(y, y.rotation_mode))
        })
}

/// The reconstruction kind of a result made by `kinds` (comma-separated): theirs when all agree
/// on one `commit --mesh` knows, else `other`.
fn kind_of(kinds: &str) -> ReconKind {
    let mut it = kinds.split(',').filter(|k| !k.is_empty()).map(|k| match k {
        "infill" => ReconKind::Infill,
        "sculpt" => ReconKind::Sculpt,
        "smooth" => ReconKind::Smooth,
        _ => ReconKind::Other,
    });
    match it.next() {
        Some(first) if it.all(|k| k == first) => first,
        _ => ReconKind::Other,
    }
}

/// `state` plus the step `relic commit --mesh` records for `target`, and its op; the step
/// reproduces `target`'s result hash exactly (checked).
fn mesh_step(
    store: &dyn store::ObjectStore,
    state: &State,
    target: &Mesh,
    kind: ReconKind,
    source: &Delineation,
) -> Result<(State, Operation), BridgeError> {
    let cur = crate::ops::evaluate(store, state)?;
    let want = result_hash(target);
    let same = cur.vertex_count() == target.vertex_count() && cur.triangles() == target.triangles();
    let (data, representation, moved, added) = if same {
        let (offsets, pins) = recon::displacement(&cur, target);
        let moved = (offsets.len() + pins.len()) as u64;
        (recon::write_displace(store, &offsets, &pins)?, "displacement", moved, 0)
    } else {
        let (remesh, added) = recon::remesh_from(&cur, target.clone());
        (recon::write_remesh(store, &remesh)?, "remesh", 0, added)
    };
    let mut next = state.clone();
    next.recon.push(recon::ReconStep { kind, data });
    let got = result_hash(&crate::ops::evaluate(store, &next)?);
    if got != want {
        return Err(BridgeError::Input(format!(
            "the recorded reconstruction gives {got}, not the object's {want}; nothing written"
        )));
    }
    let op = Operation::CommitMesh(recon::CommitMesh {
        source: source.source.clone(),
        source_blake3: source.source_blake3.clone(),
        edit: format!("{kind:?}").to_lowercase(),
        representation: representation.into(),
        vertices: target.vertex_count() as u64,
        triangles: target.triangle_count() as u64,
        moved_vertices: moved,
        added_vertices: added,
    });
    Ok((next, op))
}

impl ImportPlan {
    /// Builds each state in turn and hands it to `each` with its op and message.
    ///
    /// Onto an existing history (`head`) whose armature is the file's, the file continues that
    /// history and only what it changes is recorded: the weights when they differ from
    /// `start`'s, then the steps whose pose the history does not hold yet (a `.blend` relic
    /// wrote keys the whole history, ending at the pose it was written at). New steps are
    /// recorded on top of HEAD only when the steps before them end at HEAD's pose, and only
    /// after every step already recorded: a change in the middle of a recorded sequence, or
    /// after an older revision, is bad input (exit 2, nothing written). With another armature,
    /// everything is recorded (rig, weights, every step). Everywhere a step that moves no bone
    /// (such as the rest pose a `.blend` relic wrote keys first) is left out, and said so.
    /// Last comes the reconstruction result object, see [`ImportPlan::result_step`].
    fn states(
        &self,
        store: &dyn store::ObjectStore,
        start: State,
        head: Option<CommitId>,
        said: &mut Said,
        each: &mut dyn FnMut(Operation, &State, &str) -> Result<(), BridgeError>,
    ) -> Result<State, BridgeError> {
        let blend = &self.delineation.source;
        let before = if head.is_some() { retro::armature(store, &start)? } else { None };
        // The file continues this history: its armature is HEAD's.
        let continues = before.as_ref().is_some_and(|a| a.rig == self.rig);
        let state = if continues {
            start
        } else {
            let (state, kept) =
                retro::import_rig(store, &start, self.rig.clone(), Some(self.rig_source.clone()))?;
            let op = Operation::RigImport(RigImport {
                source: self.rig_source.file.clone(),
                format: "blender".into(),
                source_blake3: self.rig_source.blake3.clone(),
                segments: self.rig.segments.iter().map(|s| s.name.clone()).collect(),
                kept_pose: kept,
            });
            each(op, &state, &format!("rig import: armature {:?} of {blend}", self.report.armature))?;
            state
        };
        let same_weights = match (continues, state.weights) {
            (true, Some(w)) => store::read_weights(store, &w)?.0 == self.weights,
            _ => false,
        };
        let state = if same_weights {
            state
        } else {
            let state = retro::set_weights(store, &state, &self.weights, Some(self.weights_source.clone()))?;
            let op = Operation::WeightsImport(WeightsImport {
                source: self.weights_source.file.clone(),
                format: "blender".into(),
                source_blake3: self.weights_source.blake3.clone(),
                groups: self.weights.groups.len() as u64,
                entries: self.weights.groups.iter().map(|g| g.weights.len() as u64).sum(),
                unused_groups: self.unused_groups.clone(),
            });
            each(op, &state, &format!("weights import: vertex groups of {:?}", self.report.mesh))?;
            state
        };
        // The poses the history already holds with this rig: (channels, commit, message).
        let mut recorded: Vec<(Vec<Channel>, CommitId, String)> = Vec::new();
        if continues && let Some(h) = head {
            for step in super::export::pose_history(store, h)? {
                if Some(step.rig) == state.rig {
                    recorded.push((store::read_pose(store, &step.pose)?.channels, step.commit, step.message));
                }
            }
        }
        let known: Vec<Option<usize>> =
            self.steps.iter().map(|s| recorded.iter().rposition(|r| same_pose(&s.channels, &r.0))).collect();
        let step_name = |k: usize| format!("step {} {:?}", self.steps[k].index, self.steps[k].name);
        if let Some(first_new) = known.iter().position(Option::is_none) {
            if let Some(later) = (first_new + 1..known.len()).find(|&k| known[k].is_some()) {
                let r = &recorded[known[later].unwrap_or_default()];
                return Err(BridgeError::Input(format!(
                    "{blend}: {} differs from the history, but the later {} is already recorded as commit {} \
                     ({:?}); relic adds steps after the last recorded one and cannot change a step in the \
                     middle of a history: to redo the restoration from there, branch from the commit before \
                     it (`relic branch NAME REV && relic switch NAME`) and import again, or key the change \
                     as a new step after the last one",
                    step_name(first_new),
                    step_name(later),
                    r.1.0.short(12),
                    r.2
                )));
            }
            if first_new > 0
                && let Some(a) = retro::armature(store, &state)?
            {
                let at = known[first_new - 1].unwrap_or_default();
                let r = &recorded[at];
                // The new steps follow HEAD's pose, or the first takes the place of HEAD's own
                // step (its keyframe, under its name, changed in Blender): both continue HEAD.
                let follows_head = same_pose(&r.0, &a.pose.channels)
                    || (at + 2 == recorded.len()
                        && same_pose(&recorded[at + 1].0, &a.pose.channels)
                        && self.steps[first_new].name == recorded[at + 1].2);
                if !follows_head {
                    return Err(BridgeError::Input(format!(
                        "{blend}: its steps up to {} are those of commit {} ({:?}), an older pose than HEAD's; \
                         the new steps from {} on would undo HEAD's later steps: to record them after that \
                         commit, `relic branch NAME {} && relic switch NAME` and import again",
                        step_name(first_new - 1),
                        r.1.0.short(12),
                        r.2,
                        step_name(first_new),
                        r.1.0.short(12)
                    )));
                }
            }
        }
        let mut state = state;
        for (k, s) in self.steps.iter().enumerate() {
            if let Some(r) = known[k] {
                let r = &recorded[r];
                said.known.push((s.name.clone(), r.1, r.2.clone()));
                continue;
            }
            let before = retro::armature(store, &state)?.map(|a| a.pose.channels).unwrap_or_default();
            let (next, moved) = retro::set_channels(store, &state, &s.channels)?;
            if moved.is_empty() || same_pose(&before, &s.channels) {
                said.notes.push(format!(
                    "{} of {blend} moves no bone from the pose before it; not recorded",
                    step_name(k)
                ));
                continue;
            }
            let op = Operation::PoseImport(PoseImport {
                source: self.steps_source.file.clone(),
                format: "blender".into(),
                source_blake3: self.steps_source.blake3.clone(),
                step: s.index,
                description: Some(format!("{} of {blend}", self.report.steps_source)),
                segments: moved,
            });
            // A step keyed from a commit and changed in Blender keeps that commit's name: say so.
            let message = if recorded.iter().any(|r| r.2 == s.name) {
                format!("{} (changed in Blender, {blend})", s.name)
            } else {
                s.name.clone()
            };
            each(op, &next, &message)?;
            state = next;
        }
        if self.record_result {
            state = self.result_step(store, state, head, said, each)?;
        } else if let Some((i, mesh)) = &self.result {
            said.warnings.push(format!(
                "{blend}: mesh object {:?} ({} vertices, {} triangles) is not imported (--no-result); {HOW_TO_COMMIT}",
                self.report.other_meshes[*i].name,
                mesh.vertex_count(),
                mesh.triangle_count()
            ));
        }
        Ok(state)
    }

    /// The reconstruction result object (`delineation_result` of `relic blender open`). It is
    /// recorded, as `relic commit --mesh` records an edit made elsewhere, on top of `state`
    /// when relic's tags say it was computed from `state`'s pose (the file's pose steps came in
    /// unchanged): its result hash is then the object's, which for an unchanged object is the
    /// original revision's. It is left out, and said so, when `state` already has that result
    /// or the history already recorded it; it is not imported, with a warning naming it, when
    /// it was made at another pose, has no relic tags or another object placement.
    fn result_step(
        &self,
        store: &dyn store::ObjectStore,
        state: State,
        head: Option<CommitId>,
        said: &mut Said,
        each: &mut dyn FnMut(Operation, &State, &str) -> Result<(), BridgeError>,
    ) -> Result<State, BridgeError> {
        let Some((i, mesh)) = &self.result else { return Ok(state) };
        let o = &self.report.other_meshes[*i];
        let blend = &self.delineation.source;
        let what = format!(
            "{blend}: mesh object {:?} ({} vertices, {} triangles)",
            o.name,
            mesh.vertex_count(),
            mesh.triangle_count()
        );
        let h = result_hash(mesh);
        // The state's result is its reconstruction stack on its deformed mesh (this plan's
        // mesh is the repository's delineated one): deformed once for both checks below.
        let deformed = crate::ops::deform(store, &state, self.mesh.clone())?;
        let here = result_hash(&deformed).to_string();
        let current = if state.recon.is_empty() {
            result_hash(&deformed)
        } else {
            result_hash(&crate::ops::recon::apply_stack(store, &state.recon, deformed, None)?)
        };
        if current == h {
            said.notes.push(format!("{what} is the result already; nothing to record for it"));
            return Ok(state);
        }
        if let Some(head) = head
            && let Some((id, c)) =
                crate::history::walk::first_parents(store, head)?.into_iter().find(|(_, c)| c.result == h)
        {
            said.known.push((o.name.clone(), id, c.message.clone()));
            return Ok(state);
        }
        let not = |why: String| format!("{what} is not imported: {why}; {HOW_TO_COMMIT}");
        let Some(posed) = o.tags.get("relic_posed") else {
            said.warnings.push(not(
                "it carries no tags of `relic blender open`, so the pose it was made at \
                                    is not known"
                    .into(),
            ));
            return Ok(state);
        };
        if !o.same_matrix {
            said.warnings.push(not(format!("it is placed otherwise than {:?}", self.report.mesh)));
            return Ok(state);
        }
        let from = match (o.tags.get("relic_revision"), o.tags.get("relic_message")) {
            (Some(r), Some(m)) => format!("commit {} ({m:?})", &r[..r.len().min(12)]),
            _ => "another revision".into(),
        };
        if *posed != here {
            said.warnings.push(not(format!(
                "it was computed at the pose of {from} and the imported steps end at another pose, so \
                 recording it would undo them"
            )));
            return Ok(state);
        }
        let recon = o.tags.get("relic_recon").map(String::as_str).unwrap_or_default();
        let unchanged = o.tags.get("relic_result").is_some_and(|r| *r == h.to_string());
        let (kind, message) = if unchanged {
            (
                kind_of(recon),
                format!(
                    "reconstruction: object {:?} of {blend}, the result of {from} ({})",
                    o.name,
                    recon.replace(',', ", ")
                ),
            )
        } else {
            (
                ReconKind::Other,
                format!("reconstruction: object {:?} of {blend}, edited in Blender from {from}", o.name),
            )
        };
        let (next, op) = mesh_step(store, &state, mesh, kind, &self.delineation)?;
        each(op, &next, &message)?;
        Ok(next)
    }

    /// Records the import: into `repo` when given (its delineated mesh must be this mesh),
    /// else into a new repository in `dir`.
    pub fn record(
        &self,
        repo: Option<Repo>,
        dir: &Path,
        ctx: &CommandContext,
    ) -> Result<Recorded, BridgeError> {
        let mut ids = Vec::new();
        let onto_history = repo.is_some();
        let repo = match repo {
            Some(r) => {
                let head = r.head()?.commit();
                let c = r.commit(&head)?;
                let state = store::read_state(r.store(), &c.state)?;
                let base = store::read_mesh(r.store(), &state.base)?;
                if result_hash(&base) != result_hash(&self.mesh) {
                    return Err(BridgeError::Input(format!(
                        "the repository in {} holds another delineated mesh ({} vertices) than {:?} of {} ({} vertices); \
                         import into an empty folder",
                        r.root().display(),
                        base.vertex_count(),
                        self.report.mesh,
                        self.delineation.source,
                        self.mesh.vertex_count()
                    )));
                }
                r
            }
            None => {
                let (r, id) = Repo::init(dir, &self.mesh, self.delineation.clone(), ctx, "delineation")?;
                ids.push(id);
                r
            }
        };
        let head = repo.head()?.commit();
        let start = store::read_state(repo.store(), &repo.commit(&head)?.state)?;
        // Every step in one transaction: one operation, and one `relic undo`, for the import.
        let mut tx = repo.begin(ctx)?;
        let staged = tx.store();
        let mut recorded = Vec::new();
        let mut said = Said::default();
        self.states(staged, start, onto_history.then_some(head), &mut said, &mut |op, state, msg| {
            recorded.push(tx.record(op, state, msg, None)?);
            Ok(())
        })?;
        let mut nothing = None;
        if recorded.is_empty() {
            // Nothing differs from the history: no transaction to land, nothing written.
            drop(tx);
            let last = match said.known.last() {
                Some((_, id, msg)) => format!(" (the last as commit {} {msg:?})", id.0.short(12)),
                None => String::new(),
            };
            nothing = Some(format!(
                "nothing to import: the armature, weights and {} of {} are already recorded{last}",
                crate::ops::plural(self.steps.len() as u64, "step"),
                self.delineation.source
            ));
        } else {
            tx.commit()?;
            if !said.known.is_empty() {
                said.notes.insert(
                    0,
                    format!(
                        "{} of {} already recorded, not again",
                        crate::ops::plural(said.known.len() as u64, "step"),
                        self.delineation.source
                    ),
                );
            }
        }
        ids.extend(recorded);
        Ok(Recorded { repo, ids, notes: said.notes, warnings: said.warnings, nothing })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dump(co: &[[f32; 3]], polys: &[&[u32]]) -> Vec<u8> {
        let mut b = b"RELICMSH".to_vec();
        let nl: usize = polys.iter().map(|p| p.len()).sum();
        for n in [co.len(), polys.len(), nl] {
            b.extend((n as u32).to_le_bytes());
        }
        for p in co.iter().flatten() {
            b.extend(p.to_le_bytes());
        }
        let mut s = 0u32;
        for p in polys {
            b.extend(s.to_le_bytes());
            s += p.len() as u32;
        }
        for p in polys {
            b.extend((p.len() as u32).to_le_bytes());
        }
        for v in polys.iter().flat_map(|p| p.iter()) {
            b.extend(v.to_le_bytes());
        }
        b
    }

    #[test]
    fn base_dump_fans_polygons_and_rejects_bad_counts() {
        let co = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
        let m = parse_base(&dump(&co, &[&[0, 1, 2, 3]])).expect("quad");
        assert_eq!(m.triangles(), &[[0, 1, 2], [0, 2, 3]]);
        let mut b = dump(&co, &[&[0, 1, 2, 3]]);
        b[8] = 200; // claims 200 vertices
        assert!(parse_base(&b).is_err());
        assert!(parse_base(&dump(&co, &[&[0, 1]])).is_err());
        assert!(parse_base(&dump(&co, &[&[0, 1, 9]])).is_err());
        for n in 0..b.len() {
            let _ = parse_base(&b[..n]);
        }
    }
}
