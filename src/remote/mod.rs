//! Sharing through git: relic commits as git commits whose trees hold a readable `relic.json`
//! and the relic objects as blobs named by their blake3 ids.
//!
//! **Boundary:** the only module that knows git2.

pub mod clone;
pub mod git;
