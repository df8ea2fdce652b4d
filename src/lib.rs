//! relic: a version-controlled restoration history store for digital fossil restoration.
//!
//! Every step that turns a delineated (CT-segmented, surfaced) fossil mesh into the restored
//! bone is recorded as a commit of deltas against that delineated mesh, in a content-addressed
//! store. Every rebuild is deterministic: the same history gives the same result hash, bit for
//! bit, on any machine.
//!
//! The library never prints and never reads the environment; the `relic` binary does both.
//! Start at [`repo::Repo`].

#![warn(missing_docs)]
#![warn(clippy::print_stdout, clippy::print_stderr)]

pub mod animate;
pub mod blender;
pub mod demo;
pub mod fuzz;
pub mod history;
pub mod io;
pub mod json;
pub mod mesh;
pub mod ops;
pub mod progress;
pub mod remote;
pub mod render;
pub mod repo;
pub mod report;
pub mod rig;
pub mod store;
pub mod txn;

/// The version of relic recorded in every commit.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
