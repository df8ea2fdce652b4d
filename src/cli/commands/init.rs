//! `relic init MESH`: create `.relic` and commit the delineation.

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use crate::cli::progress::Bar;
use clap::Args;
use relic::ops::Delineation;
use relic::repo::Repo;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Arguments of `relic init`.
#[derive(Debug, Args)]
pub struct InitArgs {
    /// The delineated mesh (STL, PLY or OBJ)
    pub mesh: PathBuf,
    /// The specimen's name (e.g. a catalogue number)
    #[arg(long = "name", value_name = "SPECIMEN")]
    pub name: Option<String>,
    /// Units of the mesh's coordinates: mm, um (µm), cm or m; the repository keeps millimetres
    #[arg(long, default_value = "mm")]
    pub units: String,
    /// Message of the first commit
    #[arg(short, long, default_value = "delineation")]
    pub message: String,
}

/// Imports `mesh` into a new repository in `dir`; returns it and the first commit.
pub fn init_repo(env: &Env, dir: &Path, args: &InitArgs) -> CliResult<(Repo, relic::store::CommitId)> {
    let (mesh, op) = delineation(env, args)?;
    let ctx = env.context()?;
    Ok(Repo::init(dir, &mesh, op, &ctx, &args.message)?)
}

/// Reads the mesh `args` names and the delineation step that imports it.
pub fn delineation(env: &Env, args: &InitArgs) -> CliResult<(relic::mesh::Mesh, Delineation)> {
    let Some(units) = relic::ops::parse_units(&args.units) else {
        return Err(CliError::usage(format!(
            "--units {:?}: not a unit relic knows; give mm, um (or µm), cm or m",
            args.units
        )));
    };
    let mesh_path = if args.mesh.is_absolute() { args.mesh.clone() } else { env.cwd.join(&args.mesh) };
    let bar = Bar::new(env.quiet || env.json);
    let (mesh, info) = bar.phase("importing", || super::read_mesh_arg(&mesh_path))?;
    let op = Delineation {
        source: mesh_path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        source_blake3: info.file_blake3.clone(),
        source_bytes: info.file_bytes,
        format: info.format.name().to_string(),
        encoding: info.encoding.to_string(),
        specimen: args.name.clone(),
        units: units.to_string(),
        vertices: mesh.vertex_count() as u64,
        triangles: mesh.triangle_count() as u64,
        welded_corners: info.corners_welded,
    };
    Ok((mesh, op))
}

/// Runs `relic init`.
pub fn run(env: &Env, args: InitArgs) -> CliResult<ExitCode> {
    let (repo, id) = init_repo(env, &env.cwd, &args)?;
    let c = repo.commit(&id)?;
    if env.json {
        env.print_json(&relic::json::LogEntry::new(id, &c))?;
    } else if !env.quiet {
        env.note(format!("Initialized relic repository in {}", repo.dot_dir().display()));
        out!("{} {}", id.0.short(12), c.op.summary());
        out!("result {}", c.result);
    }
    Ok(ExitCode::SUCCESS)
}
