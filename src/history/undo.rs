//! Undo: the newest command in the operation log that is neither an undo nor undone yet, nor a
//! bisection's move of HEAD (those are passed over: a bisection ends where it began).

use crate::repo::{Repo, RepoResult};
use crate::store::{OpEntry, OpEntryId};
use std::collections::BTreeSet;

/// Finds the command `relic undo` takes back next.
pub fn last_undoable(repo: &Repo) -> RepoResult<Option<(OpEntryId, OpEntry)>> {
    let mut undone: BTreeSet<OpEntryId> = BTreeSet::new();
    for (id, e) in repo.oplog()? {
        if let Some(target) = e.undoes {
            undone.insert(target);
            undone.insert(id);
            continue;
        }
        if !undone.contains(&id) && !e.transient {
            return Ok(Some((id, e)));
        }
    }
    Ok(None)
}
