//! Three-way merge of two restorations from their merge base: per segment and per channel
//! (location, rotation, scale), the rig, the weights, the axes and the reconstruction stack.
//! Changes to different parts combine; the same part changed differently on both sides is a
//! conflict, kept as data (base, ours, theirs) until resolved.

use super::HistoryError;
use crate::ops::recon::{ReconData, ReconStep};
use crate::ops::retro;
use crate::rig::{Channel, RotationMode};
use crate::store::{self, Axes, ChunkKind, CommitId, ObjectStore, RigId, State, StoreResult, WeightsId};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;

/// The parameters of a merge commit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MergeOp {
    /// The commit merged into.
    #[serde(rename = "ours")]
    pub ours: CommitId,
    /// The commit merged in.
    #[serde(rename = "theirs")]
    pub theirs: CommitId,
    /// Their merge base.
    #[serde(rename = "base")]
    pub base: CommitId,
    /// Conflicts and how each was resolved (`seg4.rotation: theirs`).
    #[serde(rename = "resolved")]
    pub resolved: Vec<String>,
}

/// One pose channel part.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Part {
    /// `location`.
    Location,
    /// `rotation` (mode and value).
    Rotation,
    /// `scale`.
    Scale,
}

impl Part {
    /// Every part.
    pub const ALL: [Part; 3] = [Part::Location, Part::Rotation, Part::Scale];

    /// Its name in paths (`seg4.rotation`).
    pub fn name(self) -> &'static str {
        match self {
            Part::Location => "location",
            Part::Rotation => "rotation",
            Part::Scale => "scale",
        }
    }

    fn same(self, a: &Channel, b: &Channel) -> bool {
        match self {
            Part::Location => a.location == b.location,
            Part::Scale => a.scale == b.scale,
            Part::Rotation => {
                a.rotation_mode == b.rotation_mode
                    && match a.rotation_mode {
                        RotationMode::Quaternion => a.quaternion == b.quaternion,
                        RotationMode::AxisAngle => a.axis_angle == b.axis_angle,
                        _ => a.euler == b.euler,
                    }
            }
        }
    }

    /// Copies this part from `from` into `to`.
    pub fn copy(self, from: &Channel, to: &mut Channel) {
        match self {
            Part::Location => to.location = from.location,
            Part::Scale => to.scale = from.scale,
            Part::Rotation => {
                to.rotation_mode = from.rotation_mode;
                to.quaternion = from.quaternion;
                to.euler = from.euler;
                to.axis_angle = from.axis_angle;
            }
        }
    }
}

/// A conflict: what the base, ours and theirs hold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Conflict {
    /// `SEGMENT.PART`, or `rig`, `weights`, `axes`, `recon`.
    pub path: String,
    /// The base's channel (for a channel conflict).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base: Option<Channel>,
    /// Ours.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ours: Option<Channel>,
    /// Theirs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theirs: Option<Channel>,
    /// In words.
    pub description: String,
}

/// A merge in progress (`.relic/MERGE`): the merged parts so far and what is left to resolve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pending {
    /// Ours, theirs and the base.
    pub ours: CommitId,
    /// Theirs.
    pub theirs: CommitId,
    /// The merge base.
    pub base: CommitId,
    /// The merge commit's message.
    pub message: String,
    /// The merged state without its pose.
    pub state: State,
    /// The three sides' states, for structural resolutions.
    pub sides: [State; 3],
    /// Merged channels (rig order of the merged rig); a conflict holds ours until resolved.
    pub channels: Vec<Channel>,
    /// Open conflicts.
    pub conflicts: Vec<Conflict>,
    /// Resolutions so far.
    pub resolved: Vec<String>,
}

fn pick<T: PartialEq + Clone>(base: &T, ours: &T, theirs: &T) -> Option<T> {
    if ours == theirs || theirs == base {
        Some(ours.clone())
    } else if ours == base {
        Some(theirs.clone())
    } else {
        None
    }
}

/// Vertices a displacement or added-triangles step touches; `None` for steps that renumber.
fn touched(store: &dyn ObjectStore, step: &ReconStep) -> StoreResult<Option<BTreeSet<u32>>> {
    Ok(match &step.data {
        ReconData::Displace { count, offsets, pinned_count, pinned } => {
            let v = |e: &[u8]| u32::from_le_bytes([e[0], e[1], e[2], e[3]]);
            let mut s: BTreeSet<u32> =
                store::read_elements(store, offsets, ChunkKind::Offsets, *count, v)?.into_iter().collect();
            s.extend(store::read_elements(store, pinned, ChunkKind::Pins, *pinned_count, v)?);
            Some(s)
        }
        ReconData::AddTriangles { count, triangles } => {
            let t = store::read_elements(store, triangles, ChunkKind::Triangles, *count, |e| {
                [0, 4, 8].map(|k| u32::from_le_bytes([e[k], e[k + 1], e[k + 2], e[k + 3]]))
            })?;
            Some(t.into_iter().flatten().collect())
        }
        _ => None,
    })
}

/// A direction (unit, armature space) in words: the nearest anatomical direction of `relic
/// axes` ("anterior", "medial"; with how far off it when oblique), or the armature's axes.
fn direction_words(v: [f64; 3], axes: Option<&Axes>) -> String {
    let d = |a: [f32; 3]| v[0] * f64::from(a[0]) + v[1] * f64::from(a[1]) + v[2] * f64::from(a[2]);
    let named: Vec<(&str, f64)> = match axes {
        Some(a) => vec![
            ("anterior", d(a.anterior)),
            ("posterior", -d(a.anterior)),
            ("dorsal", d(a.dorsal)),
            ("ventral", -d(a.dorsal)),
            ("lateral", d(a.lateral)),
            ("medial", -d(a.lateral)),
        ],
        None => vec![
            ("armature +X", v[0]),
            ("armature -X", -v[0]),
            ("armature +Y", v[1]),
            ("armature -Y", -v[1]),
            ("armature +Z", v[2]),
            ("armature -Z", -v[2]),
        ],
    };
    let (name, cos) = named.into_iter().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap_or(("?", 1.0));
    match crate::rig::measure::obliquity_deg(cos) {
        Some(off) => format!("{name} ({off:.0}° off)"),
        None => name.to_string(),
    }
}

/// One part of a pose channel in words, for a conflict: the rotation's angle (degrees) and
/// axis, the location's distance (mm) and direction, or the scale. The channel is in the
/// segment's rest axes (`rest`, its armature-space rest matrix); directions are given in
/// armature space, anatomically with `axes`. A report only: nothing here feeds a hash.
fn part_words(part: Part, ch: &Channel, rest: &crate::rig::math::M4, axes: Option<&Axes>) -> String {
    use crate::rig::measure::{rotation_of, rows};
    // Local (rest axes) → armature space.
    let r = rows(rest);
    let to_armature = |v: [f64; 3]| -> [f64; 3] {
        let w = [0, 1, 2].map(|k| r[k][0] * v[0] + r[k][1] * v[1] + r[k][2] * v[2]);
        let n = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        if n > 0.0 { w.map(|x| x / n) } else { w }
    };
    match part {
        Part::Rotation => {
            let m = crate::rig::pose::rotation_matrix(ch);
            let mut m4 = [[0f64; 4]; 4];
            for c in 0..3 {
                for k in 0..3 {
                    m4[k][c] = f64::from(m[c][k]);
                }
            }
            m4[3][3] = 1.0;
            let (angle, axis) = rotation_of(&m4);
            if angle < 0.05 {
                "0°".into()
            } else {
                format!("{angle:.1}° about {}", direction_words(to_armature(axis), axes))
            }
        }
        Part::Location => {
            let v = ch.location.map(f64::from);
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            if n < 0.0005 {
                "0 mm".into()
            } else {
                format!("{n:.3} mm towards {}", direction_words(to_armature(v), axes))
            }
        }
        Part::Scale => {
            let s = ch.scale;
            if s[0] == s[1] && s[1] == s[2] {
                format!("×{}", s[0])
            } else {
                format!("×{}, {}, {}", s[0], s[1], s[2])
            }
        }
    }
}

/// Merges three states; returns the pending merge (with no conflicts when it merged cleanly).
pub fn merge(
    store: &dyn ObjectStore,
    [base, ours, theirs]: [(&State, CommitId); 3],
    message: &str,
) -> Result<Pending, HistoryError> {
    let (b, o, t) = (base.0, ours.0, theirs.0);
    if b.base != o.base || b.base != t.base {
        return Err(HistoryError::from(
            "the two restorations start from different delineated meshes; compare them with `relic diff`",
        ));
    }
    let mut conflicts = Vec::new();
    let mut state = o.clone();
    state.pose = None;
    let structural = |what: &str, ok: bool, conflicts: &mut Vec<Conflict>| {
        if !ok {
            conflicts.push(Conflict {
                path: what.into(),
                base: None,
                ours: None,
                theirs: None,
                description: format!("both sides changed the {what} differently"),
            });
        }
    };
    let rig: Option<Option<RigId>> = pick(&b.rig, &o.rig, &t.rig);
    structural("rig", rig.is_some(), &mut conflicts);
    state.rig = rig.unwrap_or(o.rig);
    let weights: Option<Option<WeightsId>> = pick(&b.weights, &o.weights, &t.weights);
    structural("weights", weights.is_some(), &mut conflicts);
    state.weights = weights.unwrap_or(o.weights);
    let axes: Option<Option<Axes>> = pick(&b.axes, &o.axes, &t.axes);
    structural("axes", axes.is_some(), &mut conflicts);
    state.axes = axes.unwrap_or(o.axes);
    // The reconstruction stack: both sides' new steps, ours first, when they touch different
    // vertices and renumber none.
    state.recon = match pick(&b.recon, &o.recon, &t.recon) {
        Some(r) => r,
        None => {
            let nb = b.recon.len();
            let prefix = o.recon.len() >= nb
                && t.recon.len() >= nb
                && o.recon[..nb] == b.recon[..]
                && t.recon[..nb] == b.recon[..];
            let mut merged = None;
            if prefix {
                let sets = |steps: &[ReconStep]| -> Result<Option<BTreeSet<u32>>, HistoryError> {
                    let mut all = BTreeSet::new();
                    for s in steps {
                        match touched(store, s)? {
                            Some(v) => all.extend(v),
                            None => return Ok(None),
                        }
                    }
                    Ok(Some(all))
                };
                if let (Some(so), Some(st)) = (sets(&o.recon[nb..])?, sets(&t.recon[nb..])?) {
                    if so.is_disjoint(&st) {
                        let mut r = o.recon.clone();
                        r.extend(t.recon[nb..].iter().cloned());
                        merged = Some(r);
                    }
                }
            }
            match merged {
                Some(r) => r,
                None => {
                    conflicts.push(Conflict {
                        path: "recon".into(),
                        base: None,
                        ours: None,
                        theirs: None,
                        description: "both sides added reconstruction steps on the same vertices (or steps that renumber them)".into(),
                    });
                    o.recon.clone()
                }
            }
        }
    };
    // Pose channels, part by part, for the merged rig's segments.
    let (channels, channel_conflicts) = match state.rig {
        Some(rig_id) => merge_channels(store, [b, o, t], &rig_id, state.axes.as_ref(), None)?,
        None => (Vec::new(), Vec::new()),
    };
    conflicts.extend(channel_conflicts);
    // A rig and weights taken cleanly from different sides may not name the same segments.
    if !conflicts.iter().any(|c| c.path == "rig" || c.path == "weights") {
        if let Some(why) = disagreement(store, [b, o, t], state.rig.as_ref(), state.weights.as_ref())? {
            conflicts.push(Conflict {
                path: "weights".into(),
                base: None,
                ours: None,
                theirs: None,
                description: format!("the merged rig and weights disagree: {why}"),
            });
        }
    }
    Ok(Pending {
        ours: ours.1,
        theirs: theirs.1,
        base: base.1,
        message: message.into(),
        state,
        sides: [b.clone(), o.clone(), t.clone()],
        channels,
        conflicts,
        resolved: vec![],
    })
}

/// The three-way merge of the pose channels of `rig_id`'s segments, with the conflicts it
/// leaves. Segments in `keep` (a merge's channels so far) keep their channel, resolutions
/// included, and get no conflict: only the others are merged.
fn merge_channels(
    store: &dyn ObjectStore,
    [b, o, t]: [&State; 3],
    rig_id: &RigId,
    axes: Option<&Axes>,
    keep: Option<&[Channel]>,
) -> Result<(Vec<Channel>, Vec<Conflict>), HistoryError> {
    let rig = store::read_rig(store, rig_id)?.rig;
    let [ab, ao, at] = [b, o, t].map(|s| retro::armature(store, s));
    let (ab, ao, at) = (ab?, ao?, at?);
    let mut channels = Vec::with_capacity(rig.segments.len());
    let mut conflicts = Vec::new();
    for s in &rig.segments {
        if let Some(kept) = keep.and_then(|k| k.iter().find(|c| c.segment == s.name)) {
            channels.push(kept.clone());
            continue;
        }
        let (cb, co, ct) = (
            retro::channel_or_rest(ab.as_ref(), &s.name),
            retro::channel_or_rest(ao.as_ref(), &s.name),
            retro::channel_or_rest(at.as_ref(), &s.name),
        );
        let mut m = co.clone();
        for part in Part::ALL {
            if part.same(&co, &ct) || part.same(&ct, &cb) {
                continue;
            }
            if part.same(&co, &cb) {
                part.copy(&ct, &mut m);
            } else {
                let rest = rig.index_of(&s.name).map(|i| rig.rest[i].arm_mat).unwrap_or(crate::rig::math::I4);
                let words = |c: &Channel| part_words(part, c, &rest, axes);
                conflicts.push(Conflict {
                    path: format!("{}.{}", s.name, part.name()),
                    description: format!(
                        "segment {}: {} base {}, ours {}, theirs {}",
                        s.name,
                        part.name(),
                        words(&cb),
                        words(&co),
                        words(&ct)
                    ),
                    base: Some(cb.clone()),
                    ours: Some(co.clone()),
                    theirs: Some(ct.clone()),
                });
            }
        }
        channels.push(m);
    }
    Ok((channels, conflicts))
}

/// Where a merged rig and merged weights taken from different sides disagree, in words: a
/// weight group for a segment some side's rig has but the merged rig does not (its vertices
/// would silently follow the other segments), or a merged segment that some side weighted but
/// the merged weights do not (it would move nothing), both as [`crate::rig::agreement`] pairs
/// names. `None` when they agree.
fn disagreement(
    store: &dyn ObjectStore,
    sides: [&State; 3],
    rig: Option<&RigId>,
    weights: Option<&WeightsId>,
) -> Result<Option<String>, HistoryError> {
    let merged = crate::rig::agreement::pairing(store, rig, weights)?;
    // What a side already had (a group its own rig lacks, a segment its own weights lack) was
    // that side's choice, and is not the merge's doing.
    let (mut side_segs, mut side_paired) = (BTreeSet::new(), BTreeSet::new());
    let (mut had_orphan, mut had_unweighted) = (BTreeSet::new(), BTreeSet::new());
    for s in sides {
        let p = crate::rig::agreement::pairing(store, s.rig.as_ref(), s.weights.as_ref())?;
        side_paired.extend(p.paired().cloned());
        had_orphan.extend(p.orphans);
        had_unweighted.extend(p.unweighted);
        side_segs.extend(p.deforming);
    }
    let orphaned: Vec<&String> =
        merged.orphans.iter().filter(|g| side_segs.contains(*g) && !had_orphan.contains(*g)).collect();
    let unweighted: Vec<&String> = merged
        .unweighted
        .iter()
        .filter(|s| side_paired.contains(*s) && !had_unweighted.contains(*s))
        .collect();
    let names = |v: &[&String]| v.iter().map(|n| format!("{n:?}")).collect::<Vec<_>>().join(", ");
    let mut why = Vec::new();
    if !orphaned.is_empty() {
        why.push(format!("the weights weigh {} but the rig has no such segment", names(&orphaned)));
    }
    if !unweighted.is_empty() {
        why.push(format!(
            "the rig's {} would move nothing: the weights have no group for it",
            names(&unweighted)
        ));
    }
    Ok((!why.is_empty()).then(|| why.join("; ")))
}

/// Which side a resolution takes.
#[derive(Debug, Clone, PartialEq)]
pub enum Choice {
    /// Ours.
    Ours,
    /// Theirs.
    Theirs,
    /// The merge base's.
    Base,
    /// An explicit value: location `X,Y,Z`, rotation `W,X,Y,Z` (quaternion), scale `X,Y,Z`.
    Value(Vec<f32>),
}

/// The segment and part of a channel conflict's path `SEGMENT.PART`. Segment names may contain
/// dots (`seg2.001`), so the part is the known name after the last dot.
fn channel_path(path: &str) -> Option<(&str, Part)> {
    let (seg, part) = path.rsplit_once('.')?;
    let part = Part::ALL.into_iter().find(|x| x.name() == part)?;
    (!seg.is_empty()).then_some((seg, part))
}

/// Resolves the conflicts under `path` (`seg4.rotation`, `seg4` for all its parts, `rig`, …).
pub fn resolve(
    store: &dyn ObjectStore,
    p: &mut Pending,
    path: &str,
    choice: &Choice,
) -> Result<usize, HistoryError> {
    let hits: Vec<usize> = p
        .conflicts
        .iter()
        .enumerate()
        .filter(|(_, c)| c.path == path || channel_path(&c.path).is_some_and(|(seg, _)| seg == path))
        .map(|(i, _)| i)
        .collect();
    if hits.is_empty() {
        let open: Vec<&str> = p.conflicts.iter().map(|c| c.path.as_str()).collect();
        return Err(HistoryError::from(format!(
            "no open conflict at {path:?} (open: {})",
            if open.is_empty() { "none".into() } else { open.join(", ") }
        )));
    }
    let label = match choice {
        Choice::Ours => "ours".to_string(),
        Choice::Theirs => "theirs".to_string(),
        Choice::Base => "base".to_string(),
        Choice::Value(v) => format!("value {v:?}"),
    };
    for &i in hits.iter().rev() {
        let c = p.conflicts.remove(i);
        if let Some((seg, part)) = channel_path(&c.path) {
            let k = p.channels.iter().position(|ch| ch.segment == seg).ok_or("unknown segment")?;
            let side = match choice {
                Choice::Ours => c.ours.clone(),
                Choice::Theirs => c.theirs.clone(),
                Choice::Base => c.base.clone(),
                Choice::Value(_) => None,
            };
            match (side, choice) {
                (Some(from), _) => part.copy(&from, &mut p.channels[k]),
                (None, Choice::Value(v)) => {
                    let ch = &mut p.channels[k];
                    match (part, v.as_slice()) {
                        (Part::Location, [x, y, z]) => ch.location = [*x, *y, *z],
                        (Part::Scale, [x, y, z]) => ch.scale = [*x, *y, *z],
                        (Part::Rotation, [w, x, y, z])
                            if !crate::rig::pose::quat_is_rotation([*w, *x, *y, *z]) =>
                        {
                            p.conflicts.insert(i, c);
                            return Err(HistoryError::Refused(format!(
                                "--value {w},{x},{y},{z}: a rotation needs a non-zero quaternion"
                            )));
                        }
                        (Part::Rotation, [w, x, y, z]) => {
                            ch.rotation_mode = RotationMode::Quaternion;
                            ch.quaternion = [*w, *x, *y, *z];
                        }
                        _ => {
                            p.conflicts.insert(i, c);
                            return Err(HistoryError::from(format!(
                                "--value for {} needs {} numbers",
                                part.name(),
                                if part == Part::Rotation { 4 } else { 3 }
                            )));
                        }
                    }
                    let ch = &p.channels[k];
                    ch.check()
                        .and_then(|()| ch.check_scale())
                        .map_err(|e| HistoryError::Refused(e.to_string()))?;
                }
                (None, _) => {}
            }
        } else {
            let side = match choice {
                Choice::Ours => &p.sides[1],
                Choice::Theirs => &p.sides[2],
                Choice::Base => &p.sides[0],
                Choice::Value(_) => {
                    p.conflicts.insert(i, c);
                    return Err(HistoryError::from(format!("{path} takes --ours, --theirs or --base")));
                }
            };
            match c.path.as_str() {
                "rig" => p.state.rig = side.rig,
                "weights" => p.state.weights = side.weights,
                "axes" => p.state.axes = side.axes,
                "recon" => p.state.recon = side.recon.clone(),
                _ => {}
            }
            if c.path == "rig" {
                // New rig: segments it shares with the merged rig so far keep their channels
                // (and open conflicts); its other segments are merged three ways now.
                let old: BTreeSet<String> = p.channels.iter().map(|c| c.segment.clone()).collect();
                let (channels, added) = match p.state.rig {
                    Some(r) => {
                        let [b, o, t] = &p.sides;
                        merge_channels(store, [b, o, t], &r, p.state.axes.as_ref(), Some(&p.channels))?
                    }
                    None => (Vec::new(), Vec::new()),
                };
                let now: BTreeSet<&str> = channels.iter().map(|c| c.segment.as_str()).collect();
                p.conflicts.retain(|c| channel_path(&c.path).is_none_or(|(seg, _)| now.contains(seg)));
                p.conflicts.extend(
                    added
                        .into_iter()
                        .filter(|c| channel_path(&c.path).is_some_and(|(seg, _)| !old.contains(seg))),
                );
                p.channels = channels;
            }
            if matches!(c.path.as_str(), "rig" | "weights") {
                let other = if c.path == "rig" { "weights" } else { "rig" };
                if !p.conflicts.iter().any(|c| c.path == other) {
                    let [b, o, t] = &p.sides;
                    if let Some(why) =
                        disagreement(store, [b, o, t], p.state.rig.as_ref(), p.state.weights.as_ref())?
                    {
                        // Reopened: the user picks the other half to match.
                        p.conflicts.push(Conflict {
                            path: other.into(),
                            base: None,
                            ours: None,
                            theirs: None,
                            description: format!(
                                "the {} taken ({label}) and the merged {other} disagree: {why}",
                                c.path
                            ),
                        });
                    }
                }
            }
        }
        p.resolved.push(format!("{}: {label}", c.path));
    }
    Ok(hits.len())
}

/// The merged state, once no conflict is open: the pose resolved for the merged rig.
pub fn finish(store: &dyn ObjectStore, p: &Pending) -> Result<State, HistoryError> {
    if !p.conflicts.is_empty() {
        return Err(HistoryError::from(format!("{} conflict(s) still open", p.conflicts.len())));
    }
    let mut state = p.state.clone();
    let [b, o, t] = &p.sides;
    if let Some(why) = disagreement(store, [b, o, t], state.rig.as_ref(), state.weights.as_ref())? {
        return Err(HistoryError::Refused(format!("the merged rig and weights disagree: {why}")));
    }
    if let Some(r) = state.rig {
        let rig = store::read_rig(store, &r)?.rig;
        let channels = crate::rig::pose::carry_over(&rig, &p.channels);
        let pose = retro::make_pose(&rig, channels).map_err(|e| HistoryError::Refused(e.to_string()))?;
        state.pose = Some(store::write_pose(store, &pose)?);
    }
    Ok(state)
}
