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

/// Why a history operation (merge, resolve, revert) cannot be done.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum HistoryError {
    /// It does not apply here (bad input, exit 2); the message says why.
    #[error("{0}")]
    Refused(String),
    /// The store failed or holds a corrupt object (exit 1).
    #[error(transparent)]
    Store(#[from] crate::store::StoreError),
}

impl From<String> for HistoryError {
    fn from(s: String) -> Self {
        HistoryError::Refused(s)
    }
}

impl From<&str> for HistoryError {
    fn from(s: &str) -> Self {
        HistoryError::Refused(s.to_string())
    }
}

impl From<crate::ops::retro::StepError> for HistoryError {
    fn from(e: crate::ops::retro::StepError) -> Self {
        match e {
            crate::ops::retro::StepError::Store(s) => HistoryError::Store(s),
            other => HistoryError::Refused(other.to_string()),
        }
    }
}
