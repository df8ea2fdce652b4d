//! `relic export` and `relic hash`: result meshes out, canonical hashes of files.

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use clap::Args;
use relic::io::Format;
use relic::json::HashOutput;
use relic::render::ColorSpec;
use relic::render::colors::ColorError;
use std::path::PathBuf;
use std::process::ExitCode;

/// `--color`: `none` or a colour map.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExportColor(pub Option<ColorSpec>);

/// Parses `--color` of `relic export` and `relic animate`.
pub fn parse_color(s: &str) -> Result<ExportColor, String> {
    ColorSpec::parse_or_none(s).map(ExportColor)
}

/// The colour map as `--color` names it.
fn color_name(c: &ColorSpec) -> String {
    match c {
        ColorSpec::Tension => "tension".into(),
        ColorSpec::Provenance => "provenance".into(),
        ColorSpec::Weights(s) => format!("weights:{s}"),
        ColorSpec::Blame => "blame".into(),
        ColorSpec::Diff(r) => format!("diff:{r}"),
    }
}

/// Arguments of `relic export`.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The commit (default HEAD)
    pub rev: Option<String>,
    /// The file to write; .stl, .ply or .obj
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// Vertex colours (PLY only): none, tension, provenance, weights:SEGMENT, blame, diff:REV
    #[arg(long, value_parser = parse_color, default_value = "none")]
    pub color: ExportColor,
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
    if args.color.0.is_some() && format != Format::Ply {
        return Err(CliError::usage(format!("{}: vertex colours need a .ply file", args.output.display())));
    }
    let out = env.output_file(&args.output, "-o")?;
    let repo = env.repo()?;
    let id = repo.resolve(args.rev.as_deref().unwrap_or("HEAD"))?;
    let c = repo.commit(&id)?;
    let bar = crate::cli::progress::Bar::new(env.quiet || env.json);
    let colored =
        bar.phase("evaluating", || relic::render::colors::colored(&repo, &id, args.color.0.as_ref()));
    let colored = colored.map_err(|e| match e {
        ColorError::Input(m) => CliError::usage(m),
        ColorError::Repo(r) => CliError::from(r),
        other => CliError::internal(other.into()),
    })?;
    for n in &colored.notes {
        env.note(n);
    }
    let (mesh, colors) = (&colored.mesh, colored.colors);
    let mut warnings = Vec::new();
    let weld = (format == Format::Stl).then(|| relic::mesh::stl_weld(mesh));
    if let Some(w) = weld {
        if let Some((before, after)) = w.components {
            warnings.push(format!(
                "{} of this mesh share their positions bit for bit with others and weld \
                 in STL, which stores triangle corners only: the STL reads back as {} instead of {}, \
                 {} instead of {}. Export .ply or .obj to keep them apart.",
                relic::ops::plural(w.used_vertices - w.welded_vertices, "vertex"),
                relic::ops::plural(w.welded_vertices, "vertex"),
                w.used_vertices,
                relic::ops::plural(after, "component"),
                before
            ));
        }
    }
    if format == Format::Stl && !mesh.is_stl_order() {
        warnings.push(
            "this mesh's vertex order (or an unused vertex) cannot survive STL, which stores \
             triangles only; `relic hash` of the STL will differ from the result hash. Export .ply or \
             .obj to keep it."
                .to_string(),
        );
    }
    for w in &warnings {
        env.note(format!("warning: {w}"));
    }
    bar.phase("writing", || {
        relic::io::atomic_write(&out, |w| {
            relic::io::write_mesh_with_faces(w, mesh, format, colors.as_deref(), &colored.faces)
        })
    })
    .map_err(|e| CliError::input(anyhow::anyhow!("{}: cannot write: {e}", out.display())))?;
    env.note(format!(
        "wrote {} ({} vertices, {} triangles) from {}",
        out.display(),
        mesh.vertex_count(),
        mesh.triangle_count(),
        id.0.short(12)
    ));
    if env.json {
        env.print_json(&relic::json::ExportOutput {
            commit: id,
            result: c.result,
            file: out.display().to_string(),
            format: format.name().to_string(),
            vertices: mesh.vertex_count() as u64,
            triangles: mesh.triangle_count() as u64,
            color: args.color.0.as_ref().map(color_name),
            warnings,
        })?;
    } else {
        out!("{}", c.result);
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic hash`.
pub fn hash(env: &Env, args: HashArgs) -> CliResult<ExitCode> {
    let path = env.path(&args.file);
    let bar = crate::cli::progress::Bar::new(env.quiet || env.json);
    let (mesh, _) = bar.phase("reading", || super::read_mesh_arg(&path))?;
    let hash = bar.phase("hashing", || relic::mesh::result_hash(&mesh));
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
