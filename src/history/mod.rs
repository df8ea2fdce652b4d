//! History: refs, the operation log, revisions and walking commits.
//!
//! **Invariant:** refs move only through [`crate::repo::Repo::transact`], which compares and
//! swaps under `.relic/lock` and appends one operation-log entry per command.

pub mod bisect;
pub mod blame;
pub mod describe;
pub mod diff;
pub mod merge;
pub mod refname;
pub mod refs;
pub mod revert;
pub mod revision;
pub mod undo;
pub mod walk;

pub use refname::RefName;
