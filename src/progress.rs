//! Progress reporting without terminal I/O: the library reports, the CLI draws.

/// Receives progress of long work (imports, exports, verification).
///
/// The library calls it; the CLI implements it with a progress bar on stderr.
pub trait Progress: Sync {
    /// Starts a phase named `what` of `total` units (bytes, vertices, commits).
    fn start(&self, what: &str, total: u64);
    /// Advances the current phase by `delta` units.
    fn advance(&self, delta: u64);
    /// Ends the current phase.
    fn finish(&self);
}

/// A [`Progress`] that ignores everything.
#[derive(Debug, Default, Clone, Copy)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn start(&self, _what: &str, _total: u64) {}
    fn advance(&self, _delta: u64) {}
    fn finish(&self) {}
}
