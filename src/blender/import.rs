//! `relic blender import`: read what the extract script wrote, check all of it, then record
//! init (when there is no repository) + rig import + weights import + one commit per step.

use super::BridgeError;
use crate::mesh::{Mesh, result_hash};
use crate::ops::retro::{self, PoseImport, RigImport, WeightsImport};
use crate::ops::{Delineation, Operation};
use crate::repo::{CommandContext, Repo};
use crate::rig::{Channel, Rig, Weights, agreement::with_warning, blender};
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
    /// Why nothing could be read.
    #[serde(default)]
    pub error: Option<String>,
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
pub fn plan(dir: &Path, blend_name: &str, blend_bytes: &[u8]) -> Result<ImportPlan, BridgeError> {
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
        report: Report {
            warnings: with_warning(report.warnings, &rig, &weights, mesh.vertex_count()),
            ..report
        },
        mesh,
        delineation,
        rig,
        rig_source,
        weights,
        weights_source,
        unused_groups,
        steps_source,
        steps,
    };
    // A dry run: every object built once in memory, so recording cannot fail on the data.
    let scratch = MemStore::new();
    let base_id = store::write_mesh(&scratch, &plan.mesh)?;
    plan.states(&scratch, State::of_base(base_id), false, &mut |_, _, _| Ok(()))?;
    Ok(plan)
}

impl ImportPlan {
    /// Builds each state in turn and hands it to `each` with its op and message.
    ///
    /// Onto an existing history (`onto_history`) whose armature is the file's, the file
    /// continues that history and only what it changes is recorded: the weights when they
    /// differ from `start`'s, then the steps after the last one whose pose is `start`'s (a
    /// `.blend` relic wrote keys the whole history, ending at the pose it was written at),
    /// leaving out any step that moves no segment. An unchanged file records nothing. With
    /// another armature, everything is recorded (rig, weights, every step).
    fn states(
        &self,
        store: &dyn store::ObjectStore,
        start: State,
        onto_history: bool,
        each: &mut dyn FnMut(Operation, &State, &str) -> Result<(), BridgeError>,
    ) -> Result<State, BridgeError> {
        let before = if onto_history { retro::armature(store, &start)? } else { None };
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
            each(
                op,
                &state,
                &format!("rig import: armature {:?} of {}", self.report.armature, self.delineation.source),
            )?;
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
        let mut first = 0;
        if continues && let Some(a) = retro::armature(store, &state)? {
            let at = |s: &PlannedStep| {
                s.channels.len() == a.pose.channels.len()
                    && s.channels.iter().zip(&a.pose.channels).all(|(x, y)| x.same_motion(y))
            };
            first = self.steps.iter().rposition(at).map_or(0, |k| k + 1);
        }
        let mut state = state;
        for s in &self.steps[first..] {
            let (next, moved) = retro::set_channels(store, &state, &s.channels)?;
            if continues && moved.is_empty() {
                continue;
            }
            let op = Operation::PoseImport(PoseImport {
                source: self.steps_source.file.clone(),
                format: "blender".into(),
                source_blake3: self.steps_source.blake3.clone(),
                step: s.index,
                description: Some(format!("{} of {}", self.report.steps_source, self.delineation.source)),
                segments: moved,
            });
            each(op, &next, &s.name)?;
            state = next;
        }
        Ok(state)
    }

    /// Records the import: into `repo` when given (its delineated mesh must be this mesh),
    /// else into a new repository in `dir`. Returns the repository and the new commits.
    pub fn record(
        &self,
        repo: Option<Repo>,
        dir: &Path,
        ctx: &CommandContext,
    ) -> Result<(Repo, Vec<CommitId>), BridgeError> {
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
        self.states(staged, start, onto_history, &mut |op, state, msg| {
            recorded.push(tx.record(op, state, msg, None)?);
            Ok(())
        })?;
        if recorded.is_empty() {
            // Nothing differs from HEAD: no transaction to land, nothing written.
            drop(tx);
        } else {
            tx.commit()?;
        }
        ids.extend(recorded);
        Ok((repo, ids))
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
