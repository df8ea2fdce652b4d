//! What a step did, as `relic show` and `relic report` state it: the motion of every segment
//! it posed (with anatomical words when `relic axes` is set), its result's vertices by
//! provenance, and the tension against the delineated mesh.

use crate::json::{Measurement, Provenance};
use crate::mesh::tension::TensionStats;
use crate::ops::Traced;
use crate::ops::recon::Provenance as VertexProvenance;
use crate::ops::retro::{Armature, StepError};
use crate::store::{self, Commit, ObjectStore, State};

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
    /// The result's vertices by provenance.
    pub provenance: Provenance,
    /// Edge-length ratios against the delineated mesh, when the state deforms (weights) or
    /// reconstructs; added vertices are not covered.
    pub tension: Option<TensionStats>,
}

/// The armature of the first parent of `c`, if any.
pub fn parent_armature(store: &dyn ObjectStore, c: &Commit) -> Result<Option<Armature>, StepError> {
    match c.parents.first() {
        Some(p) => {
            let ps = store::read_state(store, &store::read_commit(store, p)?.state)?;
            crate::ops::retro::armature(store, &ps)
        }
        None => Ok(None),
    }
}

/// Describes commit `c`; `parent` is its first parent's armature (see [`parent_armature`]),
/// which the measurements are taken from.
pub fn describe(
    store: &dyn ObjectStore,
    c: &Commit,
    parent: Option<&Armature>,
) -> Result<StepFacts, StepError> {
    let state = store::read_state(store, &c.state)?;
    let traced = crate::ops::evaluate_traced(store, &state)?;
    let armature = crate::ops::retro::armature(store, &state)?;
    let mut measurements = Vec::new();
    if let Some(a) = &armature {
        for seg in c.op.posed_segments() {
            let before = parent.map(|p| (&p.rig, &p.pose));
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
    Ok(StepFacts { state, traced, armature, measurements, provenance, tension })
}
