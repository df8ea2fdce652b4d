//! `relic export` and `relic hash`: result meshes out, canonical hashes of files.

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use clap::Args;
use relic::io::Format;
use relic::json::HashOutput;
use std::path::PathBuf;
use std::process::ExitCode;

pub use relic::ops::colors::ColorMode;

fn parse_color(s: &str) -> Result<ColorMode, String> {
    ColorMode::parse(s)
}

/// Arguments of `relic export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The commit (default HEAD)
    pub rev: Option<String>,
    /// The file to write; .stl, .ply or .obj
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// Vertex colours (PLY only): none, tension, provenance, weights:SEGMENT
    #[arg(long, value_parser = parse_color, default_value = "none")]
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
    let state = relic::store::read_state(repo.store(), &c.state)?;
    let traced = relic::ops::evaluate_traced(repo.store(), &state)?;
    let mesh = &traced.result;
    if args.color != ColorMode::None && format != Format::Ply {
        return Err(CliError::usage(format!("{}: vertex colours need a .ply file", args.output.display())));
    }
    let colored =
        relic::ops::colors::vertex_colors(repo.store(), &state, &args.color, &traced).map_err(color_error)?;
    if let Some(st) = colored.as_ref().and_then(|c| c.tension.as_ref()) {
        if st.covered_vertices < st.vertices {
            env.note(format!(
                "tension covers {} of {} vertices; the {} with no original edge to compare \
                 (added by reconstruction) are gray",
                st.covered_vertices,
                st.vertices,
                st.vertices - st.covered_vertices
            ));
        }
    }
    let colors = colored.map(|c| c.colors);
    let out = if args.output.is_absolute() { args.output.clone() } else { env.cwd.join(&args.output) };
    let welded = (format == Format::Stl).then(|| mesh.stl_round_trip());
    if let Some(w) = welded.as_ref().filter(|w| w.vertex_count() < mesh.vertex_count()) {
        let used = mesh.vertices_used().iter().filter(|&&u| u).count();
        if w.vertex_count() < used {
            let (before, after) = (relic::mesh::stats(mesh).components, relic::mesh::stats(w).components);
            env.note(format!(
                "warning: {} of this mesh share their positions bit for bit with others and weld \
                 in STL, which stores triangle corners only: the STL reads back as {} instead of {}, \
                 {} instead of {}. Export .ply or .obj to keep them apart.",
                relic::ops::plural((used - w.vertex_count()) as u64, "vertex"),
                relic::ops::plural(w.vertex_count() as u64, "vertex"),
                used,
                relic::ops::plural(after, "component"),
                before
            ));
        }
    }
    if format == Format::Stl && !mesh.is_stl_order() {
        env.note(
            "warning: this mesh's vertex order (or an unused vertex) cannot survive STL, which stores \
             triangles only; `relic hash` of the STL will differ from the result hash. Export .ply or \
             .obj to keep it.",
        );
    }
    relic::io::atomic_write(&out, |w| relic::io::write_mesh(w, mesh, format, colors.as_deref()))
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

/// Maps a colour-map error to its exit code: 2 when the state cannot give the map.
pub fn color_error(e: relic::ops::colors::ColorError) -> CliError {
    match e {
        relic::ops::colors::ColorError::Store(s) => CliError::from(s),
        other => CliError::usage(other.to_string()),
    }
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
