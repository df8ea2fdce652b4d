//! `relic blender export` and the inputs of `relic blender open`: a history's delineated mesh,
//! rigs, weights and pose steps in the Blender layout that `rig::blender` reads, so that
//! `init base.obj` + `pose import --format blender steps.json` gives the same result hashes.

use super::BridgeError;
use crate::history::walk;
use crate::io::Format;
use crate::render::colors::{self, ColorSpec};
use crate::rig::math::{self, M4};
use crate::rig::{Channel, Rig, Weights};
use crate::store::{self, CommitId, ObjectStore, PoseId, RigId, WeightsId};
use serde_json::{Value, json};

/// Files to write, by name, and what they hold.
#[derive(Debug, Clone)]
pub struct Exported {
    /// `(file name, bytes)`, in writing order.
    pub files: Vec<(String, Vec<u8>)>,
    /// Pose steps in `steps.json`.
    pub steps: usize,
    /// Distinct rigs (`rig.json`, `rig_2.json`, …).
    pub rigs: usize,
    /// Reconstruction steps on the stack at the revision, which the files do not carry.
    pub recon_steps: usize,
}

fn f(v: f32) -> Value {
    json!(f64::from(v))
}

fn fv(v: &[f32]) -> Value {
    Value::Array(v.iter().map(|&x| f(x)).collect())
}

fn rows(m: &M4) -> Value {
    Value::Array(math::m4_to_rows(m).iter().map(|r| fv(r)).collect())
}

/// Location, unit quaternion (w, x, y, z) and scale of an affine matrix without shear: what
/// Blender's object properties hold. Only + − × ÷ √.
fn decompose(m: &M4) -> ([f32; 3], [f32; 4], [f32; 3]) {
    let r = math::m4_to_rows(m);
    let loc = [r[0][3], r[1][3], r[2][3]];
    let mut s = [0f32; 3];
    let mut q3 = [[0f64; 3]; 3];
    for c in 0..3 {
        let n = (0..3).map(|i| f64::from(r[i][c]).powi(2)).sum::<f64>().sqrt();
        s[c] = n as f32;
        for i in 0..3 {
            q3[i][c] = if n > 0.0 {
                f64::from(r[i][c]) / n
            } else if i == c {
                1.0
            } else {
                0.0
            };
        }
    }
    let t = q3[0][0] + q3[1][1] + q3[2][2];
    let q = if t > 0.0 {
        let k = (t + 1.0).sqrt() * 2.0;
        [k / 4.0, (q3[2][1] - q3[1][2]) / k, (q3[0][2] - q3[2][0]) / k, (q3[1][0] - q3[0][1]) / k]
    } else if q3[0][0] > q3[1][1] && q3[0][0] > q3[2][2] {
        let k = (1.0 + q3[0][0] - q3[1][1] - q3[2][2]).sqrt() * 2.0;
        [(q3[2][1] - q3[1][2]) / k, k / 4.0, (q3[0][1] + q3[1][0]) / k, (q3[0][2] + q3[2][0]) / k]
    } else if q3[1][1] > q3[2][2] {
        let k = (1.0 + q3[1][1] - q3[0][0] - q3[2][2]).sqrt() * 2.0;
        [(q3[0][2] - q3[2][0]) / k, (q3[0][1] + q3[1][0]) / k, k / 4.0, (q3[1][2] + q3[2][1]) / k]
    } else {
        let k = (1.0 + q3[2][2] - q3[0][0] - q3[1][1]).sqrt() * 2.0;
        [(q3[1][0] - q3[0][1]) / k, (q3[0][2] + q3[2][0]) / k, (q3[1][2] + q3[2][1]) / k, k / 4.0]
    };
    (loc, q.map(|x| x as f32), s)
}

fn object(name: &str, m: &M4) -> Value {
    let (loc, q, s) = decompose(m);
    json!({
        "name": name,
        "parent": null,
        "location": fv(&loc),
        "rotation_mode": "QUATERNION",
        "rotation_quaternion": fv(&q),
        "scale": fv(&s),
        "matrix_world": rows(m),
    })
}

fn name_of<T: serde::Serialize>(v: &T) -> Value {
    serde_json::to_value(v).unwrap_or(Value::Null)
}

/// A rig in the layout of `rig.json`.
pub fn rig_json(rig: &Rig, mesh_name: &str) -> Value {
    let bones: Vec<Value> = rig
        .segments
        .iter()
        .enumerate()
        .map(|(i, s)| {
            json!({
                "index": i,
                "name": s.name,
                "parent": s.parent,
                "children": rig.segments.iter().filter(|c| c.parent.as_deref() == Some(&s.name)).map(|c| c.name.clone()).collect::<Vec<_>>(),
                "head_local": fv(&s.head),
                "tail_local": fv(&s.tail),
                "roll": f(s.roll),
                "matrix_local": rows(&rig.rest[i].arm_mat),
                "use_connect": s.connect,
                "use_inherit_rotation": s.inherit_rotation,
                "inherit_scale": name_of(&s.inherit_scale),
                "use_local_location": s.local_location,
                "use_deform": s.deform,
                "edit_head": fv(&s.head),
                "edit_tail": fv(&s.tail),
                "use_envelope_multiply": false,
                "bbone_segments": 1,
            })
        })
        .collect();
    json!({
        "format": "blender-armature-oracle-v1",
        "units": "1 Blender unit = 1 mm",
        "matrix_convention": "row-major M[row][col], column vectors (p' = M @ p), translation in column 3",
        "generator": "relic blender export",
        "armature_object": object(OPEN_ARMATURE, &rig.armature_world),
        "mesh_object": object(mesh_name, &rig.mesh_world),
        "armature_modifier": {
            "name": "Armature", "type": "ARMATURE", "object": OPEN_ARMATURE, "use_vertex_groups": true,
            "use_bone_envelopes": false, "use_deform_preserve_volume": false, "use_multi_modifier": false,
            "vertex_group": "", "invert_vertex_group": false, "stack_position": 0, "other_modifiers": []
        },
        "pose_position": "POSE",
        "pose_bone_order": rig.segments.iter().map(|s| s.name.clone()).collect::<Vec<_>>(),
        "bones": bones,
    })
}

/// Weights in the layout of `weights.json`.
pub fn weights_json(w: &Weights, vertex_count: usize) -> Value {
    let groups: Vec<Value> = w
        .groups
        .iter()
        .enumerate()
        .map(|(i, g)| {
            json!({
                "index": i,
                "name": g.name,
                "weights": g.weights.iter().map(|&(v, x)| json!([v, f64::from(x)])).collect::<Vec<_>>(),
            })
        })
        .collect();
    json!({ "format": "blender-armature-oracle-v1", "vertex_count": vertex_count, "groups": groups })
}

/// A pose channel in the layout of `steps.json`.
pub fn channel_json(c: &Channel) -> Value {
    json!({
        "rotation_mode": name_of(&c.rotation_mode),
        "location": fv(&c.location),
        "rotation_quaternion": fv(&c.quaternion),
        "rotation_euler": fv(&c.euler),
        "rotation_axis_angle": fv(&c.axis_angle),
        "scale": fv(&c.scale),
    })
}

fn pretty(v: &Value) -> Vec<u8> {
    let mut b = serde_json::to_vec_pretty(v).unwrap_or_default();
    b.push(b'\n');
    b
}

/// Whether channel `c` read in rotation mode `mode` rotates nothing.
pub(crate) fn no_rotation(c: &Channel, mode: crate::rig::RotationMode) -> bool {
    use crate::rig::RotationMode as M;
    match mode {
        M::Quaternion => c.quaternion == [1.0, 0.0, 0.0, 0.0],
        M::AxisAngle => c.axis_angle[0] == 0.0,
        _ => c.euler == [0.0; 3],
    }
}

/// Whether a channel moves nothing (any rotation mode).
fn at_rest(c: &Channel) -> bool {
    c.location == [0.0; 3] && c.scale == [1.0; 3] && no_rotation(c, c.rotation_mode)
}

/// One pose step of a history: its commit, message and the objects it evaluates.
#[derive(Debug, Clone)]
pub struct HistoryStep {
    /// The commit.
    pub commit: CommitId,
    /// Its message.
    pub message: String,
    /// Rig, weights and pose.
    pub rig: RigId,
    /// The weights.
    pub weights: WeightsId,
    /// The pose.
    pub pose: PoseId,
}

/// The first-parent history up to `rev`, oldest first, reduced to the commits that changed the
/// armature, weights or pose of a state that has all three.
pub fn pose_history(store: &dyn ObjectStore, rev: CommitId) -> Result<Vec<HistoryStep>, BridgeError> {
    let mut chain = walk::first_parents(store, rev)?;
    chain.reverse();
    let mut out: Vec<HistoryStep> = Vec::new();
    for (id, c) in chain {
        let s = store::read_state(store, &c.state)?;
        let (Some(rig), Some(weights), Some(pose)) = (s.rig, s.weights, s.pose) else { continue };
        if out.last().is_some_and(|l| l.rig == rig && l.weights == weights && l.pose == pose) {
            continue;
        }
        out.push(HistoryStep { commit: id, message: c.message.clone(), rig, weights, pose });
    }
    Ok(out)
}

/// Builds the files of `relic blender export REV`: `base.obj` (the delineated mesh, vertex
/// order kept), `rig.json` (+ `rig_N.json` when the rig changed), `weights.json` (+
/// `weights_N.json`) and `steps.json` (one step per pose commit, message as the name).
pub fn export(store: &dyn ObjectStore, rev: CommitId) -> Result<Exported, BridgeError> {
    let c = store::read_commit(store, &rev)?;
    let state = store::read_state(store, &c.state)?;
    let history = pose_history(store, rev)?;
    if history.is_empty() {
        return Err(BridgeError::Input(format!(
            "{}: no armature with weights in this history; nothing to export for Blender",
            rev.0.short(12)
        )));
    }
    let base = store::read_mesh(store, &state.base)?;
    let mut files = Vec::new();
    let mut obj = Vec::new();
    crate::io::write_mesh(&mut obj, &base, Format::Obj, None)
        .map_err(|e| BridgeError::Input(format!("base.obj: {e}")))?;
    files.push(("base.obj".to_string(), obj));
    let mut rig_files: Vec<(RigId, String)> = Vec::new();
    let mut weight_files: Vec<(WeightsId, String)> = Vec::new();
    let mut steps = Vec::new();
    // The first state with an armature and weights is step 0 when it is at rest (as in the
    // oracle files, whose step 0 `pose import` skips); every later one is a step.
    let first_at_rest = store::read_pose(store, &history[0].pose)?.channels.iter().all(at_rest);
    let offset = if first_at_rest { 0 } else { 1 };
    for (k, h) in history.iter().enumerate() {
        let rig = store::read_rig(store, &h.rig)?.rig;
        let rig_file = match rig_files.iter().find(|(id, _)| *id == h.rig) {
            Some((_, n)) => n.clone(),
            None => {
                let n = if rig_files.is_empty() {
                    "rig.json".into()
                } else {
                    format!("rig_{}.json", rig_files.len() + 1)
                };
                files.push((n.clone(), pretty(&rig_json(&rig, "delineation"))));
                rig_files.push((h.rig, n.clone()));
                n
            }
        };
        let weights_file = match weight_files.iter().find(|(id, _)| *id == h.weights) {
            Some((_, n)) => n.clone(),
            None => {
                let (w, _) = store::read_weights(store, &h.weights)?;
                let n = if weight_files.is_empty() {
                    "weights.json".into()
                } else {
                    format!("weights_{}.json", weight_files.len() + 1)
                };
                files.push((n.clone(), pretty(&weights_json(&w, base.vertex_count()))));
                weight_files.push((h.weights, n.clone()));
                n
            }
        };
        let pose = store::read_pose(store, &h.pose)?;
        let mut p = serde_json::Map::new();
        for ch in &pose.channels {
            p.insert(ch.segment.clone(), channel_json(ch));
        }
        steps.push(json!({
            "index": k + offset,
            "name": h.message,
            "description": format!("relic commit {}", h.commit.0),
            "stage": "A",
            "rig_file": rig_file,
            "weights_file": weights_file,
            "pose": Value::Object(p),
        }));
    }
    let n = steps.len() - (1 - offset);
    files.push((
        "steps.json".into(),
        pretty(&json!({
            "format": "blender-armature-oracle-v1",
            "note": "poses are cumulative; 'pose' is the full channel state of every bone after the step",
            "steps": steps,
        })),
    ));
    Ok(Exported { files, steps: n, rigs: rig_files.len(), recon_steps: state.recon.len() })
}

/// What `relic blender open` hands to Blender.
#[derive(Debug, Clone)]
pub struct OpenInputs {
    /// `base.obj`, `rig.json`, `weights.json`, `steps.json`, `result.obj` (when the
    /// reconstruction stack is not empty), `colors.bin` and `open.json`.
    pub files: Vec<(String, Vec<u8>)>,
    /// Pose steps keyed (those with the revision's rig).
    pub steps: usize,
    /// Pose steps left out because they use another rig.
    pub other_rig_steps: usize,
    /// Reconstruction steps at the revision.
    pub recon_steps: usize,
    /// Vertices of the delineated mesh.
    pub vertices: usize,
    /// Vertices of the result.
    pub result_vertices: usize,
    /// What the scene cannot hold exactly (a bone whose rotation mode changes between steps).
    pub warnings: Vec<String>,
}

/// The object names `relic blender open` gives: the mesh, the armature and the result.
pub const OPEN_MESH: &str = "delineation";
/// The armature object of `relic blender open`.
pub const OPEN_ARMATURE: &str = "Armature";

/// Builds the inputs of `relic blender open REV`: the revision's rig and weights, the history's
/// pose steps that use that rig (the last is the revision's pose), the evaluated result when
/// reconstruction changed it, per result vertex the tension and provenance colours of
/// `render::colors` (`colors.bin`: u32 LE count, then count × RGB tension, then count × RGB
/// provenance), and `open.json` (object names, counts, the revision).
pub fn open_inputs(store: &dyn ObjectStore, rev: CommitId) -> Result<OpenInputs, BridgeError> {
    let c = store::read_commit(store, &rev)?;
    let state = store::read_state(store, &c.state)?;
    let (Some(rig_id), Some(w_id), Some(pose_id)) = (state.rig, state.weights, state.pose) else {
        return Err(BridgeError::Input(format!(
            "{}: this state has no armature with weights; `relic blender open` needs both",
            rev.0.short(12)
        )));
    };
    let history = pose_history(store, rev)?;
    let base = store::read_mesh(store, &state.base)?;
    let rig = store::read_rig(store, &rig_id)?.rig;
    let (w, _) = store::read_weights(store, &w_id)?;
    let mut files = Vec::new();
    let mut obj = Vec::new();
    crate::io::write_mesh(&mut obj, &base, Format::Obj, None)
        .map_err(|e| BridgeError::Input(format!("base.obj: {e}")))?;
    files.push(("base.obj".to_string(), obj));
    files.push(("rig.json".into(), pretty(&rig_json(&rig, OPEN_MESH))));
    files.push(("weights.json".into(), pretty(&weights_json(&w, base.vertex_count()))));
    let mut steps = Vec::new();
    let mut other = 0;
    // Blender has one rotation mode per bone, not per keyframe: the revision's.
    let final_modes = store::read_pose(store, &pose_id)?.channels;
    let mut warnings = Vec::new();
    for h in history.iter() {
        if h.rig != rig_id {
            other += 1;
            continue;
        }
        let pose = store::read_pose(store, &h.pose)?;
        let changed: Vec<String> = pose
            .channels
            .iter()
            .zip(&final_modes)
            .filter(|(a, b)| {
                a.rotation_mode != b.rotation_mode
                    && !(no_rotation(a, a.rotation_mode) && no_rotation(a, b.rotation_mode))
            })
            .map(|(a, b)| {
                format!("{} ({:?}, at the revision {:?})", a.segment, a.rotation_mode, b.rotation_mode)
            })
            .collect();
        if !changed.is_empty() {
            warnings.push(format!(
                "step {:?}: {}; a Blender bone has one rotation mode, so this keyframe evaluates in \
                 the revision's mode and differs from the step's result",
                h.message,
                changed.join(", ")
            ));
        }
        let mut p = serde_json::Map::new();
        for ch in &pose.channels {
            p.insert(ch.segment.clone(), channel_json(ch));
        }
        steps.push(json!({
            "index": steps.len() + 1,
            "name": h.message,
            "description": format!("relic commit {}", h.commit.0),
            "rig_file": "rig.json",
            "weights_file": "weights.json",
            "pose": Value::Object(p),
        }));
    }
    let n = steps.len();
    files.push((
        "steps.json".into(),
        pretty(&json!({"format": "blender-armature-oracle-v1", "steps": steps})),
    ));
    let traced = crate::ops::evaluate_traced(store, &state)?;
    let has_result = !state.recon.is_empty();
    // What `relic blender import` needs to record the result object back: the result's hash,
    // the hash of the posed mesh it was computed from, and what made it.
    let posed_hash = if has_result {
        crate::mesh::result_hash(&crate::ops::deform(store, &state, base.clone())?).to_string()
    } else {
        String::new()
    };
    let recon_kinds: Vec<Value> = state.recon.iter().map(|r| name_of(&r.kind)).collect();
    if has_result {
        let mut obj = Vec::new();
        crate::io::write_mesh(&mut obj, &traced.result, Format::Obj, None)
            .map_err(|e| BridgeError::Input(format!("result.obj: {e}")))?;
        files.push(("result.obj".into(), obj));
    }
    let mut maps = Vec::new();
    for spec in [ColorSpec::Tension, ColorSpec::Provenance] {
        let vc = colors::result_colors(store, &state, &traced, &spec).map_err(|e| match e {
            colors::ColorError::Store(s) => BridgeError::Store(s),
            other => BridgeError::Input(other.to_string()),
        })?;
        maps.push(vc.colors);
    }
    let nr = traced.result.vertex_count();
    let mut bin = Vec::with_capacity(4 + 6 * nr);
    bin.extend((nr as u32).to_le_bytes());
    for m in &maps {
        if m.len() != nr {
            return Err(BridgeError::Input(format!("{} colours for {nr} result vertices", m.len())));
        }
        bin.extend(m.iter().flatten());
    }
    files.push(("colors.bin".into(), bin));
    files.push((
        "open.json".into(),
        pretty(&json!({
            "revision": rev.0.to_string(),
            "message": c.message,
            "mesh": OPEN_MESH,
            "armature": OPEN_ARMATURE,
            "result": if has_result { Value::from(format!("{OPEN_MESH}_result")) } else { Value::Null },
            "result_hash": if has_result { Value::from(c.result.to_string()) } else { Value::Null },
            "posed_hash": if has_result { Value::from(posed_hash) } else { Value::Null },
            "recon_kinds": recon_kinds,
            "colors_on": if has_result { format!("{OPEN_MESH}_result") } else { OPEN_MESH.to_string() },
            "color_attributes": ["relic_tension", "relic_provenance"],
            "steps": n,
        })),
    ));
    Ok(OpenInputs {
        files,
        steps: n,
        other_rig_steps: other,
        recon_steps: state.recon.len(),
        vertices: base.vertex_count(),
        result_vertices: nr,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decompose_recovers_trs() {
        let m = math::m4_from_rows(&[
            [0.0, -2.0, 0.0, 1.0],
            [2.0, 0.0, 0.0, -3.0],
            [0.0, 0.0, 2.0, 0.5],
            [0.0, 0.0, 0.0, 1.0],
        ]);
        let (loc, q, s) = decompose(&m);
        assert_eq!(loc, [1.0, -3.0, 0.5]);
        assert_eq!(s, [2.0, 2.0, 2.0]);
        let h = std::f32::consts::FRAC_1_SQRT_2;
        assert!((q[0] - h).abs() < 1e-6 && (q[3] - h).abs() < 1e-6 && q[1].abs() < 1e-6);
        let (_, q, s) = decompose(&math::I4);
        assert_eq!((q, s), ([1.0, 0.0, 0.0, 0.0], [1.0, 1.0, 1.0]));
    }
}
