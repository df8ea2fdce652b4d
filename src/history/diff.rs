//! Comparing two restorations: their steps, their poses segment by segment, and their result
//! surfaces (per-vertex displacement when they share vertices; always the symmetric Hausdorff
//! and mean surface distances, point-to-triangle).

use crate::mesh::Mesh;
use crate::ops::retro::Armature;
use crate::rig::measure::{inv_affine, mul, rotation_of, rows};
use crate::store::{Commit, CommitId, ObjectStore, StoreResult};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;

/// A step as `relic log` names it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StepName {
    /// The commit.
    pub id: CommitId,
    /// Its message.
    pub message: String,
    /// Its op's kind.
    pub kind: String,
    /// Its op in words.
    pub summary: String,
    /// The segments it concerns (posed, added or subdivided), sorted; empty for a step on the
    /// whole mesh or state.
    pub segments: Vec<String>,
}

/// A step both sides took (the same kind on the same segments) with different parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ChangedStep {
    /// A's version.
    pub a: StepName,
    /// B's version.
    pub b: StepName,
}

/// The op-level difference.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct OpsDiff {
    /// Steps only A's history has.
    pub only_a: Vec<StepName>,
    /// Steps only B's history has.
    pub only_b: Vec<StepName>,
    /// Steps both took, differently: paired by kind and segments (the same message first, then
    /// in history order), never by position alone.
    pub changed: Vec<ChangedStep>,
}

/// How one segment's pose differs between A and B.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct SegmentDiff {
    /// The segment.
    pub segment: String,
    /// Angle of the rotation from A's posed segment to B's, in armature space (degrees). Like
    /// the distance and the scale, it includes what the segment inherits from its parents: a
    /// child of a turned segment turns with it.
    pub angle_deg: f64,
    /// Its axis (armature space).
    pub axis: [f64; 3],
    /// Distance between the two posed heads, in armature space (mm).
    pub distance_mm: f64,
    /// How much larger the posed segment is in B than in A: the cube root of the volume change
    /// of the motion from A's deform to B's (1 for a rigid motion), inherited scales included.
    pub scale_ratio: f64,
}

/// Per-vertex displacement statistics between two results with the same vertices.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct VertexDiff {
    /// Largest displacement (mm).
    pub max_mm: f64,
    /// Mean displacement (mm).
    pub mean_mm: f64,
    /// Root mean square displacement (mm).
    pub rms_mm: f64,
    /// Vertices displaced by more than `threshold_mm`.
    pub over_threshold: u64,
    /// The threshold (mm).
    pub threshold_mm: f64,
}

/// Everything `relic diff` reports.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Diff {
    /// A, resolved.
    pub a: CommitId,
    /// B, resolved.
    pub b: CommitId,
    /// The steps.
    pub ops: OpsDiff,
    /// Every segment both poses have.
    pub segments: Vec<SegmentDiff>,
    /// Segments only A's armature has.
    pub segments_only_a: Vec<String>,
    /// Segments only B's armature has.
    pub segments_only_b: Vec<String>,
    /// Whether the two armatures (rest) are the same object.
    pub same_rig: bool,
    /// Whether the two weight sets are the same object.
    pub same_weights: bool,
    /// Per-vertex statistics, when the results share their vertices.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vertices: Option<VertexDiff>,
    /// Symmetric Hausdorff distance between the result surfaces (mm).
    pub hausdorff_mm: f64,
    /// Mean surface distance, both ways averaged (mm).
    pub mean_distance_mm: f64,
}

/// The segments a step concerns, sorted: those it posed, added or subdivided.
pub fn step_segments(c: &Commit) -> Vec<String> {
    use crate::ops::Operation;
    let mut out = match &c.op {
        Operation::RigAdd(r) => vec![r.segment.name.clone()],
        Operation::RigSubdivide(r) => vec![r.segment.clone()],
        op => op.posed_segments(),
    };
    out.sort();
    out.dedup();
    out
}

fn name(id: CommitId, c: &Commit) -> StepName {
    StepName {
        id,
        message: c.message.clone(),
        kind: c.op.kind().into(),
        summary: c.op.summary(),
        segments: step_segments(c),
    }
}

/// The op-level difference of two histories: commits each reaches that the other does not.
/// A step of A pairs with a step of B of the same kind on the same segments — the one with the
/// same message if there is one, else the oldest unpaired — and is listed as changed when
/// their parameters differ; steps with no such partner are only in A or only in B.
pub fn ops_diff(store: &dyn ObjectStore, a: CommitId, b: CommitId) -> StoreResult<OpsDiff> {
    let ha = crate::history::walk::ancestors(store, &[a])?;
    let hb = crate::history::walk::ancestors(store, &[b])?;
    let ia: BTreeSet<CommitId> = ha.iter().map(|(i, _)| *i).collect();
    let ib: BTreeSet<CommitId> = hb.iter().map(|(i, _)| *i).collect();
    // Oldest first.
    let side = |h: &[(CommitId, Commit)],
                other: &BTreeSet<CommitId>|
     -> Vec<(StepName, crate::ops::Operation)> {
        h.iter().rev().filter(|(i, _)| !other.contains(i)).map(|(i, c)| (name(*i, c), c.op.clone())).collect()
    };
    let (only_a, only_b) = (side(&ha, &ib), side(&hb, &ia));
    let mut partner: Vec<Option<usize>> = vec![None; only_a.len()];
    let mut used_b = vec![false; only_b.len()];
    let same = |x: &StepName, y: &StepName| x.kind == y.kind && x.segments == y.segments;
    // First the same kind, segments and message; then the same kind and segments, in order.
    for by_message in [true, false] {
        for (k, (sa, _)) in only_a.iter().enumerate() {
            if partner[k].is_some() {
                continue;
            }
            let j = only_b.iter().enumerate().position(|(j, (sb, _))| {
                !used_b[j] && same(sa, sb) && (!by_message || sa.message == sb.message)
            });
            if let Some(j) = j {
                used_b[j] = true;
                partner[k] = Some(j);
            }
        }
    }
    let mut changed = Vec::new();
    let mut keep_a = Vec::new();
    for ((sa, op_a), p) in only_a.into_iter().zip(partner) {
        match p {
            Some(j) => {
                let (sb, op_b) = &only_b[j];
                if op_a != *op_b {
                    changed.push(ChangedStep { a: sa, b: sb.clone() });
                }
            }
            None => keep_a.push(sa),
        }
    }
    let keep_b = only_b.into_iter().zip(used_b).filter(|(_, u)| !*u).map(|((s, _), _)| s).collect();
    Ok(OpsDiff { only_a: keep_a, only_b: keep_b, changed })
}

/// Per-segment pose differences of two armatures (segments matched by name).
pub fn segment_diffs(a: &Armature, b: &Armature) -> (Vec<SegmentDiff>, Vec<String>, Vec<String>) {
    let mut out = Vec::new();
    let mut only_a = Vec::new();
    for (i, s) in a.rig.segments.iter().enumerate() {
        let Some(j) = b.rig.index_of(&s.name) else {
            only_a.push(s.name.clone());
            continue;
        };
        let (da, db) = (rows(&a.pose.deform[i]), rows(&b.pose.deform[j]));
        let motion = mul(&db, &inv_affine(&da));
        let (angle_deg, axis) = rotation_of(&motion);
        let (pa, pb) = (rows(&a.pose.pose[i]), rows(&b.pose.pose[j]));
        let distance_mm = (0..3).map(|k| (pb[k][3] - pa[k][3]).powi(2)).sum::<f64>().sqrt();
        // The motion's volume change, so that a scale a segment inherits counts as its angle
        // and distance do.
        let m = &motion;
        let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        let ratio = det.abs().cbrt();
        out.push(SegmentDiff { segment: s.name.clone(), angle_deg, axis, distance_mm, scale_ratio: ratio });
    }
    let only_b =
        b.rig.segments.iter().filter(|s| a.rig.index_of(&s.name).is_none()).map(|s| s.name.clone()).collect();
    (out, only_a, only_b)
}

/// Per-vertex statistics of two meshes with the same vertex count.
pub fn vertex_diff(a: &Mesh, b: &Mesh, threshold_mm: f64) -> Option<VertexDiff> {
    if a.vertex_count() != b.vertex_count() || a.vertex_count() == 0 {
        return None;
    }
    let d: Vec<f64> = a
        .positions()
        .iter()
        .zip(b.positions())
        .map(|(p, q)| (0..3).map(|k| (f64::from(p[k]) - f64::from(q[k])).powi(2)).sum::<f64>().sqrt())
        .collect();
    let n = d.len() as f64;
    Some(VertexDiff {
        max_mm: d.iter().copied().fold(0.0, f64::max),
        mean_mm: d.iter().sum::<f64>() / n,
        rms_mm: (d.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
        over_threshold: d.iter().filter(|&&x| x > threshold_mm).count() as u64,
        threshold_mm,
    })
}

/// Symmetric Hausdorff and mean surface distance: each mesh's vertices against the other's
/// triangles (exact point-to-triangle distances, [`crate::mesh::distance`]). The mean is the
/// average of the two one-sided means, each summed in vertex order. Also returns B's
/// per-vertex distances to A, for a heatmap. One surface index exists at a time.
pub fn surface_distances(a: &Mesh, b: &Mesh) -> (f64, f64, Vec<f64>) {
    surface_distances_with(a, b, &crate::progress::NoProgress)
}

/// [`surface_distances`], reporting the points done (both directions) to `progress`.
pub fn surface_distances_with(
    a: &Mesh,
    b: &Mesh,
    progress: &dyn crate::progress::Progress,
) -> (f64, f64, Vec<f64>) {
    use crate::mesh::distance::{Surface, sum_max};
    progress.start("distances", (a.vertex_count() + b.vertex_count()) as u64);
    let done = |n: usize| progress.advance(n as u64);
    let a_to_b = {
        let sb = Surface::new(b);
        sum_max(&sb.distances_with(a.positions(), &done))
    };
    let b_to_a = Surface::new(a).distances_with(b.positions(), &done);
    progress.finish();
    let ba = sum_max(&b_to_a);
    let mean = |(sum, _): (f64, f64), n: usize| sum / n.max(1) as f64;
    let h = ba.1.max(a_to_b.1);
    let m = (mean(ba, b.vertex_count()) + mean(a_to_b, a.vertex_count())) / 2.0;
    (h, m, b_to_a)
}

/// A comparison of two commits: what `relic diff` reports, B's result, and per vertex of B its
/// distance to A's surface (for the heatmap).
#[derive(Debug, Clone)]
pub struct Compared {
    /// The difference.
    pub diff: Diff,
    /// B's result.
    pub b_mesh: Mesh,
    /// B's state.
    pub b_state: crate::store::State,
    /// Per vertex of B, its distance to A's surface (mm).
    pub b_to_a: Vec<f64>,
}

/// Compares commit `a` with commit `b`: their steps, their poses segment by segment, and their
/// results (per vertex when they share the delineated mesh, vertices displaced by more than
/// `threshold_mm` counted; always the surface distances).
pub fn compare(
    store: &dyn ObjectStore,
    a: CommitId,
    b: CommitId,
    threshold_mm: f64,
    progress: &dyn crate::progress::Progress,
) -> Result<Compared, crate::ops::retro::StepError> {
    let sa = crate::store::read_state(store, &crate::store::read_commit(store, &a)?.state)?;
    let sb = crate::store::read_state(store, &crate::store::read_commit(store, &b)?.state)?;
    let ops = ops_diff(store, a, b)?;
    let arm_a = crate::ops::retro::armature(store, &sa)?;
    let arm_b = crate::ops::retro::armature(store, &sb)?;
    let names = |x: &Armature| x.rig.segments.iter().map(|s| s.name.clone()).collect();
    let (segments, segments_only_a, segments_only_b) = match (&arm_a, &arm_b) {
        (Some(x), Some(y)) => segment_diffs(x, y),
        (Some(x), None) => (vec![], names(x), vec![]),
        (None, Some(y)) => (vec![], vec![], names(y)),
        (None, None) => (vec![], vec![], vec![]),
    };
    progress.start("evaluating", 2);
    let ma = crate::ops::evaluate(store, &sa)?;
    progress.advance(1);
    let mb = crate::ops::evaluate(store, &sb)?;
    progress.advance(1);
    progress.finish();
    let vertices = if sa.base == sb.base { vertex_diff(&ma, &mb, threshold_mm) } else { None };
    let (hausdorff_mm, mean_distance_mm, b_to_a) = surface_distances_with(&ma, &mb, progress);
    let diff = Diff {
        a,
        b,
        ops,
        segments,
        segments_only_a,
        segments_only_b,
        same_rig: sa.rig == sb.rig,
        same_weights: sa.weights == sb.weights,
        vertices,
        hausdorff_mm,
        mean_distance_mm,
    };
    Ok(Compared { diff, b_mesh: mb, b_state: sb, b_to_a })
}
