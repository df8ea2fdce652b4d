//! Reverting a step: a new state without that step's effect, later steps kept.
//!
//! A pose step's segments return to their channels before it; a rig, weights or axes step
//! gives back the previous ones (when no later step replaced them again); a reconstruction
//! step leaves the stack (when no later step is built on the topology it made).

use super::HistoryError;
use crate::ops::recon::ReconData;
use crate::ops::retro::{self, RevertOp};
use crate::repo::{Repo, RepoError, RepoResult};
use crate::rig::pose;
use crate::store::{self, CommitId, ObjectStore, State};

/// A revert ready to record on HEAD: its step, the state it gives and its default message.
#[derive(Debug, Clone)]
pub struct Planned {
    /// The step.
    pub op: RevertOp,
    /// HEAD's state without the reverted step's effect.
    pub state: State,
    /// `revert "FIRST LINE OF ITS MESSAGE"`.
    pub message: String,
}

/// Plans reverting commit `id` on top of HEAD. Refused (`RepoError::BadInput`) for the
/// delineation, for a merge, and for a step [`revert`] cannot take out alone.
pub fn plan(repo: &Repo, id: CommitId) -> RepoResult<Planned> {
    let c = repo.commit(&id)?;
    let Some(parent) = c.parents.first().copied() else {
        return Err(RepoError::BadInput(
            "the delineation cannot be reverted: it is the base of every step".into(),
        ));
    };
    if c.parents.len() > 1 {
        return Err(RepoError::BadInput(format!(
            "{} is a merge; revert the steps it brought in one by one",
            id.0.short(12)
        )));
    }
    let state_of = |id: &CommitId| -> RepoResult<State> {
        Ok(store::read_state(repo.store(), &repo.commit(id)?.state)?)
    };
    let before = state_of(&parent)?;
    let after = state_of(&id)?;
    let current = state_of(&repo.head()?.commit())?;
    let state = revert(repo.store(), &before, &after, &current).map_err(|e| match e {
        HistoryError::Refused(m) => RepoError::BadInput(format!("cannot revert {}: {m}", id.0.short(12))),
        HistoryError::Store(s) => RepoError::from(s),
    })?;
    let message = format!("revert \"{}\"", c.message.lines().next().unwrap_or(""));
    Ok(Planned { op: RevertOp { reverted: id, message: c.message }, state, message })
}

/// Builds the state `current` would be without the step that turned `before` into `after`.
pub fn revert(
    store: &dyn ObjectStore,
    before: &State,
    after: &State,
    current: &State,
) -> Result<State, HistoryError> {
    let mut next = current.clone();
    let mut touched = false;
    for (what, b, a, c, slot) in [
        ("rig", before.rig.map(|x| x.0), after.rig.map(|x| x.0), current.rig.map(|x| x.0), 0),
        ("weights", before.weights.map(|x| x.0), after.weights.map(|x| x.0), current.weights.map(|x| x.0), 1),
    ] {
        if a == b {
            continue;
        }
        if c != a {
            return Err(HistoryError::from(format!(
                "a later step changed the {what} again; revert that one first"
            )));
        }
        match slot {
            0 => next.rig = before.rig,
            _ => next.weights = before.weights,
        }
        touched = true;
    }
    if after.axes != before.axes {
        if current.axes != after.axes {
            return Err(HistoryError::from("a later step set the anatomical axes again"));
        }
        next.axes = before.axes;
        touched = true;
    }
    // Pose channels the step changed go back; everything else stays as it is now.
    // A channel a later step set again is not this step's to give back: the later motion would
    // be lost with it.
    let arm_before = retro::armature(store, before)?;
    let arm_after = retro::armature(store, after)?;
    let arm_now = retro::armature(store, current)?;
    let mut restore: Vec<crate::rig::Channel> = Vec::new();
    if let Some(aa) = &arm_after {
        for ch in &aa.pose.channels {
            let back = retro::channel_or_rest(arm_before.as_ref(), &ch.segment);
            if back.same_motion(ch) {
                continue;
            }
            if arm_now.as_ref().and_then(|n| n.channel(&ch.segment)).is_some_and(|n| !n.same_motion(ch)) {
                return Err(HistoryError::from(format!(
                    "a later step moved segment {:?} again; revert that one first",
                    ch.segment
                )));
            }
            restore.push(back);
        }
    }
    // The reconstruction step.
    let (nb, na) = (before.recon.len(), after.recon.len());
    if na == nb + 1 && after.recon[..nb] == before.recon[..] {
        let step = &after.recon[nb];
        if current.recon.get(nb) != Some(step) {
            return Err(HistoryError::from(
                "the reconstruction stack changed below this step since; revert the later steps first",
            ));
        }
        let topology = matches!(step.data, ReconData::Remesh { .. } | ReconData::Reflect { .. });
        if topology && current.recon.len() > nb + 1 {
            return Err(HistoryError::from(
                "later reconstruction steps are built on the topology this step made",
            ));
        }
        // A later remesh holds its own copy of the surface this step made (its triangles, and
        // positions copied from it): without this step it would still give the same result.
        if current.recon[nb + 1..].iter().any(|s| matches!(s.data, ReconData::Remesh { .. })) {
            return Err(HistoryError::from(
                "a later reconstruction step remeshed the surface this step made, so taking this step out alone \
                 would leave its effect in place; revert the later steps first",
            ));
        }
        next.recon.remove(nb);
        touched = true;
    } else if nb == na + 1 && before.recon[..na] == after.recon[..] {
        // The step cancelled a reflection: put it back on top.
        if current.recon != after.recon {
            return Err(HistoryError::from("later reconstruction steps are built on top of this one"));
        }
        next.recon.push(before.recon[na].clone());
        touched = true;
    } else if na != nb || after.recon != before.recon {
        return Err(HistoryError::from(
            "this step rewrote the reconstruction stack; relic cannot take it out alone",
        ));
    }
    // Re-resolve the pose for the rig the new state has.
    if let (Some(rig_id), Some(pose_id)) = (next.rig, next.pose) {
        let rig = store::read_rig(store, &rig_id)?.rig;
        let mut channels = pose::carry_over(&rig, &store::read_pose(store, &pose_id)?.channels);
        for r in &restore {
            if let Some(i) = rig.index_of(&r.segment) {
                channels[i] = r.clone();
                touched = true;
            }
        }
        let p = retro::make_pose(&rig, channels).map_err(|e| HistoryError::Refused(e.to_string()))?;
        next.pose = Some(store::write_pose(store, &p)?);
    } else if next.rig.is_none() {
        next.pose = None;
    }
    if !touched {
        return Err(HistoryError::from("the step changed nothing that is still in place"));
    }
    Ok(next)
}
