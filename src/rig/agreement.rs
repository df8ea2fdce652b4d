//! Whether a rig and its weights agree: a weight group moves its vertices only with the
//! deforming segment of the same name, so a segment no group weighs moves nothing, a group no
//! deforming segment is named after moves nothing, and a vertex with no usable weight stays at
//! rest whatever the pose. [`compare`] counts all three; the steps that change the rig or the
//! weights warn with [`Agreement::warning`] and refuse what [`Agreement::refusal`] names.

use super::skin::WEIGHT_THRESHOLD;
use super::weights::VertexWeights;
use super::{Rig, Weights};
use crate::store::{self, ObjectStore, RigId, State, StoreResult, WeightsId};
use std::collections::BTreeSet;

/// How many names a warning lists before it says how many more there are.
const LISTED: usize = 12;

/// The disagreements between a rig and weights (empty lists and no unweighted vertex when
/// they agree).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Agreement {
    /// Deforming segments no group gives a non-zero weight, in rig order: they move no vertex.
    pub unweighted_segments: Vec<String>,
    /// Groups naming no deforming segment, with how many vertices each lists, in group order:
    /// they move nothing.
    pub orphan_groups: Vec<(String, u64)>,
    /// Vertices whose weights for deforming segments sum to at most
    /// [`WEIGHT_THRESHOLD`]: the Armature modifier leaves them at rest.
    pub unweighted_vertices: u64,
    /// The mesh's vertex count.
    pub vertex_count: u64,
    /// How many segments deform.
    pub deforming_segments: u64,
}

/// Compares a rig with weights for a mesh of `vertex_count` vertices. Weights that fail
/// [`Weights::check`] against it are not compared (an agreement with nothing listed): the step
/// that would store them refuses them with its own message.
pub fn compare(rig: &Rig, weights: &Weights, vertex_count: usize) -> Agreement {
    if weights.check(vertex_count).is_err() {
        return Agreement { vertex_count: vertex_count as u64, ..Agreement::default() };
    }
    let vw = VertexWeights::build(rig, weights, vertex_count);
    let mut weighted_segment = vec![false; rig.segments.len()];
    for &s in &vw.segment {
        weighted_segment[s as usize] = true;
    }
    let unweighted_segments = rig
        .segments
        .iter()
        .zip(&weighted_segment)
        .filter(|(s, w)| s.deform && !**w)
        .map(|(s, _)| s.name.clone())
        .collect();
    let index = rig.name_index();
    let orphan_groups = weights
        .groups
        .iter()
        .filter(|g| index.get(g.name.as_str()).is_none_or(|&i| !rig.segments[i].deform))
        .map(|g| (g.name.clone(), g.weights.len() as u64))
        .collect();
    // The sum the skinning kernel forms, in its order, against its threshold.
    let unweighted_vertices = (0..vertex_count)
        .filter(|&v| {
            let r = vw.start[v] as usize..vw.start[v + 1] as usize;
            vw.weight[r].iter().sum::<f32>() <= WEIGHT_THRESHOLD
        })
        .count() as u64;
    Agreement {
        unweighted_segments,
        orphan_groups,
        unweighted_vertices,
        vertex_count: vertex_count as u64,
        deforming_segments: rig.segments.iter().filter(|s| s.deform).count() as u64,
    }
}

/// Compares the rig and weights of `state`; `None` when it lacks either.
pub fn of_state(store: &dyn ObjectStore, state: &State) -> StoreResult<Option<Agreement>> {
    let (Some(r), Some(w)) = (state.rig, state.weights) else { return Ok(None) };
    let rig = store::read_rig(store, &r)?.rig;
    let (weights, obj) = store::read_weights(store, &w)?;
    Ok(Some(compare(&rig, &weights, obj.vertex_count as usize)))
}

/// The names a rig and weights pair up, as [`compare`] judges them; either may be missing
/// (every deforming segment is then unweighted, or every group names no segment).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Pairing {
    /// The rig's deforming segments.
    pub deforming: BTreeSet<String>,
    /// Those no group gives a weight ([`Agreement::unweighted_segments`]).
    pub unweighted: BTreeSet<String>,
    /// The groups naming no deforming segment ([`Agreement::orphan_groups`]).
    pub orphans: BTreeSet<String>,
}

impl Pairing {
    /// The deforming segments some group weighs.
    pub fn paired(&self) -> impl Iterator<Item = &String> {
        self.deforming.difference(&self.unweighted)
    }
}

/// The [`Pairing`] of a rig and weights in the store.
pub fn pairing(
    store: &dyn ObjectStore,
    rig: Option<&RigId>,
    weights: Option<&WeightsId>,
) -> StoreResult<Pairing> {
    let rig = rig.map(|r| store::read_rig(store, r)).transpose()?.map(|o| o.rig);
    let weights = weights.map(|w| store::read_weights(store, w)).transpose()?;
    let deforming = |r: &Rig| r.segments.iter().filter(|s| s.deform).map(|s| s.name.clone()).collect();
    Ok(match (rig, weights) {
        (Some(r), Some((w, obj))) => {
            let a = compare(&r, &w, obj.vertex_count as usize);
            Pairing {
                deforming: deforming(&r),
                unweighted: a.unweighted_segments.into_iter().collect(),
                orphans: a.orphan_groups.into_iter().map(|(g, _)| g).collect(),
            }
        }
        (Some(r), None) => {
            Pairing { deforming: deforming(&r), unweighted: deforming(&r), orphans: BTreeSet::new() }
        }
        (None, Some((w, _))) => Pairing {
            deforming: BTreeSet::new(),
            unweighted: BTreeSet::new(),
            orphans: w.groups.into_iter().map(|g| g.name).collect(),
        },
        (None, None) => Pairing::default(),
    })
}

/// The warning for `state`'s rig and weights ([`Agreement::warning`]), when they disagree.
pub fn warning(store: &dyn ObjectStore, state: &State) -> StoreResult<Option<String>> {
    Ok(of_state(store, state)?.and_then(|a| a.warning()))
}

/// Refuses a step that leads to `state` when it leaves every vertex unweighted
/// ([`Agreement::refusal`]), unless `allow_unweighted`; the error is the refusal's words.
pub fn check_step(
    store: &dyn ObjectStore,
    state: &State,
    allow_unweighted: bool,
) -> Result<(), crate::ops::retro::StepError> {
    if allow_unweighted {
        return Ok(());
    }
    match of_state(store, state)?.and_then(|a| a.refusal()) {
        Some(why) => Err(super::RigError::Invalid(why).into()),
        None => Ok(()),
    }
}

/// What a pose step does to the mesh.
#[derive(Debug, Clone, PartialEq)]
pub enum PoseEffect {
    /// Every segment's pose and deform matrix is the parent's, bit for bit (the step's
    /// rotation normalises to the identity, its translation is zero, its scale one): the
    /// result is the parent's.
    Unchanged,
    /// Some segments' deform matrices change, but the result is the parent's bit for bit: no
    /// vertex is weighted to any of them.
    MovesNoVertex {
        /// The segments whose deform matrix changes, in rig order.
        segments: Vec<String>,
        /// Whether the state has no weights at all.
        no_weights: bool,
    },
    /// Some vertex moves.
    Moves,
}

impl PoseEffect {
    /// The warning for [`PoseEffect::MovesNoVertex`].
    pub fn warning(&self) -> Option<String> {
        let PoseEffect::MovesNoVertex { segments, no_weights } = self else { return None };
        let moved = names(segments.iter().map(|s| format!("{s:?}")));
        Some(if *no_weights {
            format!(
                "this pose moves no vertex: it moves {moved}, but there are no weights yet (`relic weights auto` or `relic weights import`)"
            )
        } else {
            format!(
                "this pose moves no vertex: no vertex is weighted to {} it moves, {moved}",
                if segments.len() == 1 { "the segment" } else { "any of the segments" }
            )
        })
    }
}

/// What moving from the pose of `before` to that of `after` (the same rig) does to the mesh,
/// given whether the two states' results are equal (`same_result`; `None` before the result is
/// known, when only [`PoseEffect::Unchanged`] can be told from the rest). The result is what
/// the Armature modifier gives, so equal results are the exact test of "moves no vertex".
pub fn pose_effect(
    store: &dyn ObjectStore,
    before: &State,
    after: &State,
    same_result: Option<bool>,
) -> StoreResult<PoseEffect> {
    let (Some(r), Some(pb), Some(pa)) = (after.rig, before.pose, after.pose) else {
        return Ok(PoseEffect::Moves);
    };
    if pb == pa {
        return Ok(PoseEffect::Unchanged);
    }
    let (old, new) = (store::read_pose(store, &pb)?, store::read_pose(store, &pa)?);
    if old.deform.len() != new.deform.len() {
        return Ok(PoseEffect::Moves);
    }
    if old.pose == new.pose && old.deform == new.deform {
        return Ok(PoseEffect::Unchanged);
    }
    if same_result != Some(true) {
        return Ok(PoseEffect::Moves);
    }
    let rig = store::read_rig(store, &r)?.rig;
    let segments = rig
        .segments
        .iter()
        .zip(old.deform.iter().zip(&new.deform))
        .filter(|(_, (a, b))| a != b)
        .map(|(s, _)| s.name.clone())
        .collect();
    Ok(PoseEffect::MovesNoVertex { segments, no_weights: after.weights.is_none() })
}

fn names<'a>(v: impl ExactSizeIterator<Item = String> + 'a) -> String {
    let n = v.len();
    let mut shown: Vec<String> = v.take(LISTED).collect();
    if n > LISTED {
        shown.push(format!("and {} more", n - LISTED));
    }
    shown.join(", ")
}

impl Agreement {
    /// Whether every deforming segment and every group is paired and every vertex weighted.
    pub fn agrees(&self) -> bool {
        self.unweighted_segments.is_empty() && self.orphan_groups.is_empty() && self.unweighted_vertices == 0
    }

    /// Whether no vertex is weighted to any segment although the rig has a deforming segment
    /// and the mesh vertices: the mesh is at rest whatever the pose.
    pub fn every_vertex_unweighted(&self) -> bool {
        self.deforming_segments > 0 && self.vertex_count > 0 && self.unweighted_vertices == self.vertex_count
    }

    /// One sentence naming the segments without weights, the groups naming no segment and how
    /// many vertices stay at rest; `None` when they agree.
    pub fn warning(&self) -> Option<String> {
        if self.agrees() {
            return None;
        }
        let mut parts = Vec::new();
        let n = self.unweighted_segments.len();
        if n > 0 {
            parts.push(format!(
                "{} no weights and {} no vertex: {}",
                if n == 1 {
                    "1 deforming segment has".to_string()
                } else {
                    format!("{n} deforming segments have")
                },
                if n == 1 { "moves" } else { "move" },
                names(self.unweighted_segments.iter().map(|s| format!("{s:?}")))
            ));
        }
        let n = self.orphan_groups.len();
        if n > 0 {
            parts.push(format!(
                "{} no deforming segment and {} nothing: {}",
                if n == 1 { "1 group names".to_string() } else { format!("{n} groups name") },
                if n == 1 { "moves" } else { "move" },
                names(
                    self.orphan_groups
                        .iter()
                        .map(|(g, k)| format!("{g:?} ({})", crate::ops::plural(*k, "vertex")))
                )
            ));
        }
        if self.unweighted_vertices > 0 {
            parts.push(format!(
                "{} of {} {} no weight and {} at rest whatever the pose",
                self.unweighted_vertices,
                self.vertex_count,
                if self.unweighted_vertices == 1 { "vertex has" } else { "vertices have" },
                if self.unweighted_vertices == 1 { "stays" } else { "stay" },
            ));
        }
        Some(format!("the rig and the weights disagree: {}", parts.join("; ")))
    }

    /// Why a step that leaves these rig and weights should not be recorded: every vertex is
    /// unweighted ([`Agreement::every_vertex_unweighted`]), so the mesh goes back to rest and
    /// no pose moves it — almost surely a rig or weights for another specimen, or a renamed
    /// segment. `None` otherwise.
    pub fn refusal(&self) -> Option<String> {
        if !self.every_vertex_unweighted() {
            return None;
        }
        let groups = if self.orphan_groups.is_empty() {
            "the weights weigh no vertex".to_string()
        } else {
            format!(
                "the weights' groups ({}) name none of the rig's deforming segments ({})",
                names(self.orphan_groups.iter().map(|(g, _)| format!("{g:?}"))),
                names(self.unweighted_segments.iter().map(|s| format!("{s:?}")))
            )
        };
        Some(format!(
            "no vertex of the {} would be weighted to a segment: {groups}, so the mesh would go back to \
             rest and no pose would move it",
            crate::ops::plural(self.vertex_count, "vertex")
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rig::math::I4;
    use crate::rig::{Group, Segment};

    fn seg(name: &str, deform: bool) -> Segment {
        Segment {
            name: name.into(),
            head: [0.0; 3],
            tail: [0.0, 1.0, 0.0],
            roll: 0.0,
            parent: None,
            connect: false,
            inherit_rotation: true,
            inherit_scale: Default::default(),
            local_location: true,
            deform,
        }
    }

    fn group(name: &str, w: &[(u32, f32)]) -> Group {
        Group { name: name.into(), weights: w.to_vec() }
    }

    #[test]
    fn counts_unweighted_segments_orphan_groups_and_vertices() {
        let rig = Rig::new(vec![seg("a", true), seg("b", true), seg("c", false)], I4, I4).expect("rig");
        let w = Weights {
            groups: vec![
                group("a", &[(0, 1.0), (1, 0.00005)]),
                group("b", &[(2, 0.0)]),
                group("c", &[(3, 1.0)]),
                group("z", &[(4, 1.0)]),
            ],
        };
        let a = compare(&rig, &w, 6);
        assert_eq!(a.unweighted_segments, vec!["b".to_string()]);
        assert_eq!(a.orphan_groups, vec![("c".to_string(), 1), ("z".to_string(), 1)]);
        // Vertex 1's weight is below Blender's threshold; 2 weighs zero; 3 and 4 name no
        // deforming segment; 5 is in no group.
        assert_eq!(a.unweighted_vertices, 5);
        assert!(!a.every_vertex_unweighted() && a.refusal().is_none());
        let text = a.warning().expect("a warning");
        assert!(text.contains("1 deforming segment has no weights and moves no vertex: \"b\""), "{text}");
        assert!(
            text.contains("2 groups name no deforming segment and move nothing: \"c\" (1 vertex), \"z\""),
            "{text}"
        );
        assert!(text.contains("5 of 6 vertices have no weight"), "{text}");
    }

    #[test]
    fn weights_beyond_the_mesh_are_not_compared() {
        let rig = Rig::new(vec![seg("a", true)], I4, I4).expect("rig");
        let w = Weights { groups: vec![group("z", &[(0, 1.0), (7, 1.0)])] };
        assert_eq!(compare(&rig, &w, 2), Agreement { vertex_count: 2, ..Agreement::default() });
    }

    #[test]
    fn every_vertex_unweighted_is_a_refusal_and_agreement_is_silent() {
        let rig = Rig::new(vec![seg("a", true)], I4, I4).expect("rig");
        let other = Weights { groups: vec![group("x", &[(0, 1.0), (1, 1.0)])] };
        let a = compare(&rig, &other, 2);
        let why = a.refusal().expect("refused");
        assert!(why.contains("(\"x\") name none of the rig's deforming segments (\"a\")"), "{why}");
        let same = Weights { groups: vec![group("a", &[(0, 1.0), (1, 0.5)])] };
        let a = compare(&rig, &same, 2);
        assert!(a.agrees() && a.warning().is_none() && a.refusal().is_none(), "{a:?}");
        // A rig with no deforming segment (a control root) weighs nothing by design.
        let root = Rig::new(vec![seg("root", false)], I4, I4).expect("rig");
        assert!(compare(&root, &same, 2).refusal().is_none());
    }
}
