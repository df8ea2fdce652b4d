//! What a step did, as `relic show` and `relic report` state it: the motion of every segment
//! it posed (with anatomical words when `relic axes` is set), its result's vertices by
//! provenance, and the tension against the delineated mesh.

use crate::json::{Measurement, Provenance};
use crate::mesh::tension::TensionStats;
use crate::ops::Traced;
use crate::ops::recon::Provenance as VertexProvenance;
use crate::ops::retro::{Armature, StepError};
use crate::store::{self, Commit, CommitId, ObjectStore, State};

/// The facts of one step.
#[derive(Debug, Clone)]
pub struct StepFacts {
    /// The commit's state.
    pub state: State,
    /// The evaluated result, traced back to the delineated mesh.
    pub traced: Traced,
    /// The state's armature, if it has one.
    pub armature: Option<Armature>,
    /// Per segment the step posed, its motion from the parent's pose.
    pub measurements: Vec<Measurement>,
    /// The first parent, when it is a commit this partial clone did not fetch: the step posed
    /// segments (see the op) but its motion could not be measured, so `measurements` is empty.
    pub unmeasured: Option<CommitId>,
    /// The result's vertices by provenance.
    pub provenance: Provenance,
    /// Edge-length ratios against the delineated mesh, when the state deforms (weights) or
    /// reconstructs; added vertices are not covered.
    pub tension: Option<TensionStats>,
}

/// What a step's motion is measured from: its first parent.
#[derive(Debug, Clone)]
pub enum Parent {
    /// The first parent's armature; `None` when the commit has no parent or the parent has no
    /// armature (the motion is then measured from the rest pose).
    Armature(Option<Box<Armature>>),
    /// The first parent is a commit this partial clone did not fetch: the step's motion cannot
    /// be measured until `relic fetch --deepen` brings it.
    NotFetched(CommitId),
}

/// The first parent of `c`, for [`describe`].
pub fn parent(store: &dyn ObjectStore, c: &Commit) -> Result<Parent, StepError> {
    match c.parents.first() {
        Some(p) if store.is_shallow_boundary(&p.0) => Ok(Parent::NotFetched(*p)),
        Some(p) => {
            let ps = store::read_state(store, &store::read_commit(store, p)?.state)?;
            Ok(Parent::Armature(crate::ops::retro::armature(store, &ps)?.map(Box::new)))
        }
        None => Ok(Parent::Armature(None)),
    }
}

/// What `relic show` and `relic report` say of a step whose first parent `p` a partial clone
/// did not fetch ([`Parent::NotFetched`]).
pub fn unmeasured_note(p: &CommitId) -> String {
    format!(
        "not taken: they are measured from the parent commit {}, which this partial clone did not fetch",
        p.0.short(12)
    )
}

/// Describes commit `c`, its motion measured from `parent` (see [`parent`]).
pub fn describe(store: &dyn ObjectStore, c: &Commit, parent: &Parent) -> Result<StepFacts, StepError> {
    let state = store::read_state(store, &c.state)?;
    let traced = crate::ops::evaluate_traced(store, &state)?;
    let armature = crate::ops::retro::armature(store, &state)?;
    let mut measurements = Vec::new();
    let unmeasured = match parent {
        Parent::NotFetched(p) => Some(*p),
        Parent::Armature(_) => None,
    };
    if let (Some(a), Parent::Armature(before)) = (&armature, parent) {
        // A merge or a revert poses what its channels say: every segment whose channel differs
        // from the first parent's is measured, as a pose step's segments are.
        let segments = match &c.op {
            crate::ops::Operation::Merge(_) | crate::ops::Operation::Revert(_) => a
                .pose
                .channels
                .iter()
                .filter(|ch| {
                    !crate::ops::retro::channel_or_rest(before.as_deref(), &ch.segment).same_motion(ch)
                })
                .map(|ch| ch.segment.clone())
                .collect(),
            op => op.posed_segments(),
        };
        for seg in segments {
            let before = before.as_deref().map(|p| (&p.rig, &p.pose));
            if let Some(m) = crate::rig::measure::segment_motion(before, (&a.rig, &a.pose), &seg) {
                measurements.push(Measurement::new(&m, state.axes.as_ref()));
            }
        }
    }
    let prov = &traced.lineage.provenance;
    let count = |p: VertexProvenance| prov.iter().filter(|&&x| x == p).count() as u64;
    let provenance = Provenance {
        original: count(VertexProvenance::Original),
        moved: count(VertexProvenance::Moved),
        reconstructed: count(VertexProvenance::Reconstructed),
    };
    let tension = (state.weights.is_some() || !state.recon.is_empty()).then(|| traced.tension().1);
    Ok(StepFacts { state, traced, armature, measurements, unmeasured, provenance, tension })
}

/// A number with `decimals` decimals, as `relic show` prints it; a value that rounds to zero
/// is written without a minus sign (`0.0000`, never `-0.0000`).
fn fixed(x: f64, decimals: usize) -> String {
    let s = format!("{x:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
        _ => s,
    }
}

/// An angle in degrees as `relic show`, `relic diff` and `relic report` print it: three
/// decimals, no unit (`8.000`).
pub fn degrees(x: f64) -> String {
    fixed(x, 3)
}

/// A length in millimetres as they print it: four decimals, no unit (`0.5000`).
pub fn millimetres(x: f64) -> String {
    fixed(x, 4)
}

/// A scale factor as they print it: five decimals (`0.98000`).
pub fn scale_factor(x: f64) -> String {
    fixed(x, 5)
}

/// An area in mm² as they print it: three decimals, no unit.
pub fn square_millimetres(x: f64) -> String {
    fixed(x, 3)
}

/// A measurement's rotation, when it rotates: `8.000° about (0.0000, 0.0000, 1.0000)` (the
/// unit axis in armature space).
pub fn rotation_text(m: &Measurement) -> Option<String> {
    (m.angle_deg > 0.0).then(|| {
        format!(
            "{}° about ({}, {}, {})",
            degrees(m.angle_deg),
            fixed(m.axis[0], 4),
            fixed(m.axis[1], 4),
            fixed(m.axis[2], 4)
        )
    })
}

/// A measurement's translation of the segment's head: `(0.5000, 0.0000, 0.0000) mm, distance
/// 0.5000 mm` (armature space).
pub fn translation_text(m: &Measurement) -> String {
    format!(
        "({}, {}, {}) mm, distance {} mm",
        millimetres(m.translation[0]),
        millimetres(m.translation[1]),
        millimetres(m.translation[2]),
        millimetres(m.distance_mm)
    )
}

/// A measurement's scale, when it is not 1 on every axis: `0.98000, 0.98000, 0.98000`.
pub fn scale_text(m: &Measurement) -> Option<String> {
    m.scale.iter().any(|s| (s - 1.0).abs() > 1e-9).then(|| {
        format!("{}, {}, {}", scale_factor(m.scale[0]), scale_factor(m.scale[1]), scale_factor(m.scale[2]))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_written_as_show_prints_them() {
        assert_eq!(degrees(8.0), "8.000");
        assert_eq!(degrees(2.00049), "2.000");
        assert_eq!(millimetres(0.5), "0.5000");
        assert_eq!(millimetres(-0.00001), "0.0000");
        assert_eq!(millimetres(-0.25), "-0.2500");
        assert_eq!(scale_factor(0.98), "0.98000");
        assert_eq!(square_millimetres(3289.75821), "3289.758");
        let m = Measurement {
            segment: "seg4".into(),
            angle_deg: 8.0,
            axis: [0.0, -0.0, 1.0],
            translation: [0.5, 0.0, -0.0],
            distance_mm: 0.5,
            scale: [1.0; 3],
            anatomical: None,
        };
        assert_eq!(rotation_text(&m).as_deref(), Some("8.000° about (0.0000, 0.0000, 1.0000)"));
        assert_eq!(translation_text(&m), "(0.5000, 0.0000, 0.0000) mm, distance 0.5000 mm");
        assert_eq!(scale_text(&m), None);
        let s = Measurement { angle_deg: 0.0, scale: [0.98, 0.98, 1.0], ..m };
        assert_eq!(rotation_text(&s), None);
        assert_eq!(scale_text(&s).as_deref(), Some("0.98000, 0.98000, 1.00000"));
    }
}
