//! Errors at the command-line edge and their exit codes (0 ok, 1 a check failed, 2 bad input).

use relic::repo::RepoError;
use std::io::Write;
use std::process::ExitCode;

/// An error with the exit code it maps to.
#[derive(Debug)]
pub struct CliError {
    code: u8,
    error: anyhow::Error,
}

/// Result of command handlers.
pub type CliResult<T> = Result<T, CliError>;

impl CliError {
    /// Bad usage or bad input: exit 2.
    pub fn usage(msg: impl Into<String>) -> Self {
        CliError { code: 2, error: anyhow::anyhow!(msg.into()) }
    }

    /// Bad input with a cause: exit 2.
    pub fn input(error: anyhow::Error) -> Self {
        CliError { code: 2, error }
    }

    /// A check failed: exit 1.
    pub fn check(msg: impl Into<String>) -> Self {
        CliError { code: 1, error: anyhow::anyhow!(msg.into()) }
    }

    /// Anything else (a corrupt store, a full disk): exit 1.
    pub fn internal(error: anyhow::Error) -> Self {
        CliError { code: 1, error }
    }

    /// Prints the error on stderr and returns its exit code; a closed stdout is success.
    pub fn report(self) -> ExitCode {
        let broken_pipe = self.error.chain().any(|e| {
            e.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
        });
        if broken_pipe {
            return ExitCode::SUCCESS;
        }
        let _ = writeln!(std::io::stderr(), "error: {}", crate::cli::printable(&self.text()));
        ExitCode::from(self.code)
    }

    /// The error and its causes joined by `: `, each cause left out when a message before it
    /// already says it (an error whose message includes its source's, as `git: …` does).
    pub fn text(&self) -> String {
        let mut text = String::new();
        for e in self.error.chain() {
            let s = e.to_string();
            if text.contains(&s) {
                continue;
            }
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&s);
        }
        text
    }
}

impl From<RepoError> for CliError {
    fn from(e: RepoError) -> Self {
        let code = match e {
            RepoError::NotARepository(_)
            | RepoError::AlreadyExists(_)
            | RepoError::UnknownRevision { .. }
            | RepoError::BadRef(_)
            | RepoError::BadInput(_)
            | RepoError::InProgress(_)
            | RepoError::NotFetched(_) => 2,
            _ => 1,
        };
        CliError { code, error: e.into() }
    }
}

impl From<std::io::Error> for CliError {
    fn from(e: std::io::Error) -> Self {
        CliError { code: 1, error: e.into() }
    }
}

impl From<relic::store::StoreError> for CliError {
    fn from(e: relic::store::StoreError) -> Self {
        CliError { code: 1, error: e.into() }
    }
}

impl From<relic::ops::import::ImportError> for CliError {
    fn from(e: relic::ops::import::ImportError) -> Self {
        match e {
            relic::ops::import::ImportError::Input(m) => CliError::input(anyhow::anyhow!(m)),
            relic::ops::import::ImportError::Store(s) => CliError::from(s),
            relic::ops::import::ImportError::Repo(r) => CliError::from(r),
        }
    }
}

impl From<relic::history::HistoryError> for CliError {
    fn from(e: relic::history::HistoryError) -> Self {
        match e {
            relic::history::HistoryError::Refused(m) => CliError::usage(m),
            relic::history::HistoryError::Store(s) => CliError::from(s),
            other => CliError::internal(other.into()),
        }
    }
}
