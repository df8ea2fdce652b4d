//! One module per group of subcommands.

pub mod animate;
pub mod bisect;
pub mod blender;
pub mod check;
pub mod demo;
pub mod export;
pub mod history;
pub mod init;
pub mod inspect;
pub mod merge;
pub mod recon;
pub mod refs;
pub mod remote;
pub mod render;
pub mod report;
pub mod retro;

use super::error::{CliError, CliResult};
use relic::io::ReadError;
use relic::mesh::Mesh;
use std::io::Write;
use std::path::Path;

/// Reads a mesh file given on the command line; bad input is exit 2. What the reader skipped
/// is printed as a warning naming the file.
pub fn read_mesh_arg(path: &Path) -> CliResult<(Mesh, relic::io::ImportInfo)> {
    let read = relic::io::read_mesh(path).map_err(|e: ReadError| CliError::input(e.into()))?;
    for w in &read.1.warnings {
        let _ = writeln!(std::io::stderr(), "warning: {}: {w}", path.display());
    }
    Ok(read)
}
