//! `relic export` and `relic hash`: result meshes out, canonical hashes of files.

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use clap::Args;
use relic::io::Format;
use relic::json::HashOutput;
use std::path::PathBuf;
use std::process::ExitCode;

/// How to colour exported vertices.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ColorMode {
    /// No colours.
    None,
    /// The tension map: stretched yellow, shrunk blue, unchanged black.
    Tension,
    /// A segment's normalised weight: blue (0) to red (1).
    Weights(String),
    /// Reconstructed vertices gray, retrodeformed ones tan, original ones ivory.
    Provenance,
}

fn parse_color(s: &str) -> Result<ColorMode, String> {
    match s {
        "none" => Ok(ColorMode::None),
        "tension" => Ok(ColorMode::Tension),
        "provenance" => Ok(ColorMode::Provenance),
        _ => match s.strip_prefix("weights:") {
            Some(seg) if !seg.is_empty() => Ok(ColorMode::Weights(seg.to_string())),
            _ => Err(format!("{s:?}: use none, tension, provenance or weights:SEGMENT")),
        },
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
    let (mesh, prov, base) = (&traced.result, &traced.lineage.provenance, &traced.base);
    if args.color != ColorMode::None && format != Format::Ply {
        return Err(CliError::usage(format!("{}: vertex colours need a .ply file", args.output.display())));
    }
    let colors: Option<Vec<relic::io::Rgb>> = match &args.color {
        ColorMode::None => None,
        ColorMode::Provenance => Some(prov.iter().map(|&p| provenance_color(p)).collect()),
        ColorMode::Tension => {
            let (per_vertex, st) = traced.tension();
            if st.covered_vertices < st.vertices {
                env.note(format!(
                    "tension covers {} of {} vertices; the {} with no original edge to compare \
                     (added by reconstruction) are gray",
                    st.covered_vertices,
                    st.vertices,
                    st.vertices - st.covered_vertices
                ));
            }
            Some(per_vertex.iter().map(|&r| relic::mesh::tension::tension_color_or_gray(r)).collect())
        }
        ColorMode::Weights(seg) => {
            let internal = |e: relic::ops::retro::StepError| CliError::internal(e.into());
            let arm = relic::ops::retro::armature(repo.store(), &state)
                .map_err(internal)?
                .ok_or_else(|| CliError::usage("--color weights:SEGMENT needs an armature"))?;
            let s =
                arm.rig.index_of(seg).ok_or_else(|| CliError::usage(format!("no segment named {seg:?}")))?;
            let w = match state.weights {
                Some(w) => relic::store::read_weights(repo.store(), &w)?.0,
                None => return Err(CliError::usage("--color weights:SEGMENT needs weights")),
            };
            if mesh.vertex_count() != base.vertex_count() {
                return Err(CliError::usage(
                    "--color weights: this result has a new topology; weights belong to the delineated mesh's vertices",
                ));
            }
            let vw = relic::rig::weights::VertexWeights::build(&arm.rig, &w, mesh.vertex_count());
            Some(vw.normalized_for(s as u32).iter().map(|&x| weight_color(x)).collect())
        }
    };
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

/// Provenance colours: reconstructed gray, as the paper marks reconstructed bone; moved tan;
/// original ivory.
fn provenance_color(p: relic::ops::recon::Provenance) -> relic::io::Rgb {
    match p {
        relic::ops::recon::Provenance::Original => [235, 225, 200],
        relic::ops::recon::Provenance::Moved => [205, 160, 100],
        relic::ops::recon::Provenance::Reconstructed => [128, 128, 128],
    }
}

/// A weight as a colour: blue at 0, red at 1, linear in between.
fn weight_color(w: f32) -> relic::io::Rgb {
    let t = (w.clamp(0.0, 1.0) * 255.0).round() as u8;
    [t, 0, 255 - t]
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
