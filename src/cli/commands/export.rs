//! `relic export` and `relic hash`: result meshes out, canonical hashes of files.

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use clap::{Args, ValueEnum};
use relic::io::Format;
use relic::json::HashOutput;
use std::path::PathBuf;
use std::process::ExitCode;

/// How to colour exported vertices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ColorMode {
    /// No colours
    None,
}

/// Arguments of `relic export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The commit (default HEAD)
    pub rev: Option<String>,
    /// The file to write; .stl, .ply or .obj
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// Vertex colours (PLY only)
    #[arg(long, value_enum, default_value = "none")]
    pub color: ColorMode,
}

/// Arguments of `relic hash`.
#[derive(Debug, Args)]
pub struct HashArgs {
    /// A mesh file (STL, PLY or OBJ)
    pub file: PathBuf,
}

/// Runs `relic export`.
pub fn export(env: &Env, args: ExportArgs) -> CliResult<ExitCode> {
    let format = Format::from_path(&args.output).ok_or_else(|| {
        CliError::usage(format!("{}: unknown mesh format; use .stl, .ply or .obj", args.output.display()))
    })?;
    let repo = env.repo()?;
    let id = repo.resolve(args.rev.as_deref().unwrap_or("HEAD"))?;
    let c = repo.commit(&id)?;
    let mesh = repo.evaluate(&c.state)?;
    let out = if args.output.is_absolute() { args.output.clone() } else { env.cwd.join(&args.output) };
    if format == Format::Stl && !mesh.is_stl_order() {
        env.note(
            "warning: this mesh's vertex order (or an unused vertex) cannot survive STL, which stores \
             triangles only; `relic hash` of the STL will differ from the result hash. Export .ply or \
             .obj to keep it.",
        );
    }
    relic::io::atomic_write(&out, |w| relic::io::write_mesh(w, &mesh, format, None))
        .map_err(|e| CliError::input(anyhow::anyhow!("{}: cannot write: {e}", out.display())))?;
    env.note(format!(
        "wrote {} ({} vertices, {} triangles) from {}",
        out.display(),
        mesh.vertex_count(),
        mesh.triangle_count(),
        id.0.short(12)
    ));
    out!("{}", c.result);
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic hash`.
pub fn hash(env: &Env, args: HashArgs) -> CliResult<ExitCode> {
    let path = if args.file.is_absolute() { args.file.clone() } else { env.cwd.join(&args.file) };
    let (mesh, _) = super::read_mesh_arg(&path)?;
    let hash = relic::mesh::result_hash(&mesh);
    if env.json {
        env.print_json(&HashOutput {
            hash,
            file: args.file.display().to_string(),
            vertices: mesh.vertex_count() as u64,
            triangles: mesh.triangle_count() as u64,
        })?;
    } else {
        out!("{hash}  {}", args.file.display());
    }
    Ok(ExitCode::SUCCESS)
}
