//! Undo: the newest command in the operation log that is neither an undo nor undone yet, nor a
//! bisection's move of HEAD (those are passed over: a bisection ends where it began).

use crate::history::refs::HEAD;
use crate::repo::{RefChange, Repo, RepoError, RepoResult};
use crate::store::{OpEntry, OpEntryId, RefTarget};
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

/// What `relic undo` does next: the command it takes back and the ref changes that do it (each
/// ref back to its value before that command). Refused (`RepoError::BadInput`) when there is
/// nothing to take back, or when taking it back would leave `HEAD` on no commit: the command that
/// made the repository (`relic init`, or the last step of `relic clone`, which checks out what it
/// fetched), since there is no state before it to go back to; and when it only moved
/// remote-tracking branches (a push or a fetch), which record what a remote holds.
pub fn plan(repo: &Repo) -> RepoResult<(OpEntryId, OpEntry, Vec<RefChange>)> {
    let (id, entry) = last_undoable(repo)?.ok_or_else(|| {
        RepoError::BadInput("nothing to undo: the operation log holds no command to take back".into())
    })?;
    // A push or fetch only recorded what a remote holds: rewinding that record would misreport
    // the remote, which keeps what it has.
    if !entry.updates.is_empty() && entry.updates.iter().all(|u| u.name.starts_with("refs/remotes/")) {
        return Err(RepoError::BadInput(format!(
            "`{}` only recorded what a remote holds (its remote-tracking branches), which undo cannot take back \
             from the remote; to take a step back use `relic revert` or `relic reset`, and to take a push back push \
             the earlier commit with `relic push --force`",
            entry.command
        )));
    }
    let changes: Vec<RefChange> = entry
        .updates
        .iter()
        .map(|u| RefChange { name: u.name.clone(), expected: u.new.clone(), new: u.old.clone() })
        .collect();
    let after = |name: &str| -> RepoResult<Option<RefTarget>> {
        match changes.iter().find(|c| c.name == name) {
            Some(c) => Ok(c.new.clone()),
            None => repo.read_ref(name),
        }
    };
    let checked_out = match after(HEAD)? {
        Some(RefTarget::Commit(_)) => true,
        Some(RefTarget::Symbolic(branch)) => matches!(after(&branch)?, Some(RefTarget::Commit(_))),
        None => false,
    };
    if !checked_out {
        return Err(RepoError::BadInput(format!(
            "`{}` made this repository and cannot be undone: before it HEAD was on no commit; delete .relic to start over",
            entry.command
        )));
    }
    Ok((id, entry, changes))
}
