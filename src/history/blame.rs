//! Blame: for every vertex of a result, the step (along the first-parent chain) that last moved it.

use crate::mesh::Mesh;
use crate::ops::Evaluator;
use crate::store::{self, Commit, CommitId, ObjectStore, StoreResult};

/// The blame of a result.
#[derive(Debug, Clone)]
pub struct Blame {
    /// The result mesh of the tip.
    pub mesh: Mesh,
    /// The first-parent chain, oldest (the delineation) first.
    pub steps: Vec<(CommitId, Commit)>,
    /// Per vertex of `mesh`, the index into `steps` of the step that last changed its position
    /// (a vertex that a step added counts as changed by it).
    pub step_of_vertex: Vec<usize>,
    /// Per step, how many vertices it is the last to have changed.
    pub counts: Vec<u64>,
}

/// Evaluates every commit of the first-parent chain of `tip` and blames each vertex of the
/// tip's result on the last step that changed its position bits.
pub fn blame(store: &dyn ObjectStore, tip: CommitId) -> StoreResult<Blame> {
    let mut steps = crate::history::walk::first_parents(store, tip)?;
    steps.reverse();
    let mut ev = Evaluator::new(store);
    let mut last: Vec<usize> = Vec::new();
    let mut prev: Option<Mesh> = None;
    for (k, (_, c)) in steps.iter().enumerate() {
        let st = store::read_state(store, &c.state)?;
        let mesh = ev.evaluate(&st)?;
        match &prev {
            None => last = vec![0; mesh.vertex_count()],
            Some(p) => {
                let mut next = vec![k; mesh.vertex_count()];
                for (v, slot) in next.iter_mut().enumerate() {
                    if v < p.vertex_count() && p.positions()[v] == mesh.positions()[v] {
                        *slot = last[v];
                    }
                }
                last = next;
            }
        }
        prev = Some(mesh);
    }
    // `first_parents` always returns at least the tip itself.
    let mesh = match prev {
        Some(m) => m,
        None => {
            store::read_mesh(store, &store::read_state(store, &store::read_commit(store, &tip)?.state)?.base)?
        }
    };
    let mut counts = vec![0u64; steps.len()];
    for &k in &last {
        counts[k] += 1;
    }
    Ok(Blame { mesh, steps, step_of_vertex: last, counts })
}
