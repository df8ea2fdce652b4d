//! History: refs, the operation log, revisions and walking commits.
//!
//! **Invariant:** refs move only through [`crate::repo::Repo::transact`], which compares and
//! swaps under `.relic/lock` and appends one operation-log entry per command.

pub mod refs;
pub mod revision;
pub mod walk;
