//! Walking commits: ancestors in log order (newest first, every commit before its parents).

use crate::ops::Operation;
use crate::store::{Commit, CommitId, ObjectStore, StoreResult, read_commit, read_rig, read_state};
use std::collections::{BTreeMap, BTreeSet};

/// The parents of `c` that are here: a partial clone's oldest commits have parents it left out
/// on purpose ([`ObjectStore::is_shallow_boundary`]), where history ends.
pub fn present_parents<'a>(store: &'a dyn ObjectStore, c: &'a Commit) -> impl Iterator<Item = CommitId> + 'a {
    c.parents.iter().copied().filter(move |p| !store.is_shallow_boundary(&p.0))
}

/// Returns `start` and all its ancestors, newest first, each before its parents (ties broken by
/// id, so the order is the same on every machine).
pub fn ancestors(store: &dyn ObjectStore, start: &[CommitId]) -> StoreResult<Vec<(CommitId, Commit)>> {
    let mut commits: BTreeMap<CommitId, Commit> = BTreeMap::new();
    let mut stack: Vec<CommitId> = start.to_vec();
    while let Some(id) = stack.pop() {
        if commits.contains_key(&id) {
            continue;
        }
        let c = read_commit(store, &id)?;
        stack.extend(present_parents(store, &c));
        commits.insert(id, c);
    }
    // Number of not-yet-emitted children of each commit.
    let mut pending: BTreeMap<CommitId, usize> = commits.keys().map(|k| (*k, 0)).collect();
    for c in commits.values() {
        for p in &c.parents {
            if let Some(n) = pending.get_mut(p) {
                *n += 1;
            }
        }
    }
    let key = |id: &CommitId, c: &Commit| (std::cmp::Reverse(c.time.seconds), *id);
    let mut ready: BTreeSet<(std::cmp::Reverse<i64>, CommitId)> =
        commits.iter().filter(|(id, _)| pending[*id] == 0).map(|(id, c)| key(id, c)).collect();
    let mut out = Vec::with_capacity(commits.len());
    while let Some(first) = ready.iter().next().copied() {
        ready.remove(&first);
        let id = first.1;
        let c = commits[&id].clone();
        for p in &c.parents {
            if let Some(n) = pending.get_mut(p) {
                *n -= 1;
                if *n == 0 {
                    ready.insert(key(p, &commits[p]));
                }
            }
        }
        out.push((id, c));
    }
    Ok(out)
}

/// Returns the first-parent chain from `start` back to the root, newest first.
pub fn first_parents(store: &dyn ObjectStore, start: CommitId) -> StoreResult<Vec<(CommitId, Commit)>> {
    let mut out = Vec::new();
    let mut next = Some(start);
    while let Some(id) = next {
        let c = read_commit(store, &id)?;
        next = c.parents.first().copied().filter(|p| !store.is_shallow_boundary(&p.0));
        out.push((id, c));
    }
    Ok(out)
}

/// The parents of `commits` that a partial clone did not fetch, each once, in id order: where a
/// walk of its history stopped short of the delineation. Empty in a complete history.
pub fn unfetched_parents(store: &dyn ObjectStore, commits: &[(CommitId, Commit)]) -> Vec<CommitId> {
    let set: BTreeSet<CommitId> = commits
        .iter()
        .flat_map(|(_, c)| c.parents.iter().copied())
        .filter(|p| store.is_shallow_boundary(&p.0))
        .collect();
    set.into_iter().collect()
}

/// A note for a listing of a partial clone's history that stopped at `unfetched` (see
/// [`unfetched_parents`]); `None` when it reached the delineation.
pub fn partial_history_note(unfetched: &[CommitId]) -> Option<String> {
    let first = unfetched.first()?;
    let more = match unfetched.len() {
        1 => String::new(),
        n => format!(" and {} more", n - 1),
    };
    Some(format!(
        "this partial clone's history stops at commit {}{more}, which it did not fetch: older steps are \
         not listed or counted (`relic fetch --deepen N` brings N more commits)",
        first.0.short(12)
    ))
}

/// The commits reachable from `from` but from none of `kept` (the branches and tags), newest
/// first: what leaving a detached HEAD at `from` would leave behind.
pub fn left_behind(
    store: &dyn ObjectStore,
    from: CommitId,
    kept: &[CommitId],
) -> StoreResult<Vec<(CommitId, Commit)>> {
    let mut reachable: BTreeSet<CommitId> = BTreeSet::new();
    let mut stack: Vec<CommitId> = kept.to_vec();
    while let Some(id) = stack.pop() {
        if reachable.insert(id) {
            let c = read_commit(store, &id)?;
            stack.extend(present_parents(store, &c));
        }
    }
    if reachable.contains(&from) {
        return Ok(vec![]);
    }
    let mut out = Vec::new();
    let mut seen: BTreeSet<CommitId> = BTreeSet::new();
    let mut stack = vec![from];
    while let Some(id) = stack.pop() {
        if reachable.contains(&id) || !seen.insert(id) {
            continue;
        }
        let c = read_commit(store, &id)?;
        stack.extend(present_parents(store, &c));
        out.push((id, c));
    }
    out.sort_by_key(|(id, c)| (std::cmp::Reverse(c.time.seconds), *id));
    Ok(out)
}

/// Every segment name the rigs of `commits` (a walk's commits) have had: those their steps
/// define (a rig import, `rig add`, `rig subdivide`), and where the walk ends at parents left
/// out (a partial clone), those of that commit's rig, which steps not fetched defined.
pub fn segment_names(
    store: &dyn ObjectStore,
    commits: &[(CommitId, Commit)],
) -> StoreResult<BTreeSet<String>> {
    let mut names = BTreeSet::new();
    for (_, c) in commits {
        match &c.op {
            Operation::RigImport(r) => names.extend(r.segments.iter().cloned()),
            Operation::RigAdd(a) => {
                names.insert(a.segment.name.clone());
            }
            Operation::RigSubdivide(s) => {
                names.insert(s.segment.clone());
                names.extend(s.new_segments.iter().cloned());
            }
            _ => {}
        }
        if c.parents.iter().any(|p| store.is_shallow_boundary(&p.0)) {
            if let Some(rig) = read_state(store, &c.state)?.rig {
                names.extend(read_rig(store, &rig)?.rig.segments.into_iter().map(|s| s.name));
            }
        }
    }
    Ok(names)
}

/// The commits of `commits` (a walk, kept in its order) whose step touched `segment`
/// ([`Operation::touches_segment`]): what `relic log --segment` lists. A segment no rig of
/// these commits has had is refused, naming the segments they have.
pub fn touching_segment(
    store: &dyn ObjectStore,
    mut commits: Vec<(CommitId, Commit)>,
    segment: &str,
) -> Result<Vec<(CommitId, Commit)>, super::HistoryError> {
    let names = segment_names(store, &commits)?;
    if !names.contains(segment) {
        let known = if names.is_empty() {
            "this history has no rig (`relic rig import` or `relic rig add` makes one)".to_string()
        } else {
            format!("its segments are {}", names.into_iter().collect::<Vec<_>>().join(", "))
        };
        return Err(super::HistoryError::Refused(format!(
            "--segment {segment:?}: no rig in this history has a segment of that name; {known}"
        )));
    }
    commits.retain(|(_, c)| c.op.touches_segment(segment));
    Ok(commits)
}
