//! `relic animate`: the retroanimation as glTF 2.0 (`.glb` or a self-contained `.gltf`).

use crate::cli::Env;
use crate::cli::commands::export::{ExportColor, parse_color};
use crate::cli::error::{CliError, CliResult};
use clap::Args;
use relic::animate::{AnimateError, AnimateOptions};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `relic animate`.
#[derive(Debug, Args)]
pub struct AnimateArgs {
    /// The last keyframe's commit (default HEAD)
    pub rev: Option<String>,
    /// The file to write: .glb or .gltf
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// The first keyframe's commit (default: the first commit)
    #[arg(long, value_name = "REV")]
    pub from: Option<String>,
    /// Seconds between keyframes
    #[arg(long, value_name = "S", default_value_t = 1.0)]
    pub seconds_per_step: f32,
    /// Vertex colours of the final result: none, tension, provenance, weights:SEGMENT
    #[arg(long, value_parser = parse_color, default_value = "provenance")]
    pub color: ExportColor,
}

/// Runs `relic animate`.
pub fn animate(env: &Env, args: AnimateArgs) -> CliResult<ExitCode> {
    let ext = args.output.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let gltf = match ext.as_deref() {
        Some("glb") => false,
        Some("gltf") => true,
        _ => {
            return Err(CliError::usage(format!(
                "{}: unknown animation format; use .glb or .gltf",
                args.output.display()
            )));
        }
    };
    if args.color.0.as_ref().is_some_and(|c| !c.of_result()) {
        return Err(CliError::usage(
            "--color: relic animate colours the final result by none, tension, provenance or weights:SEGMENT \
             (blame and diff:REV are maps of the history and of another revision)",
        ));
    }
    let repo = env.repo()?;
    let rev = repo.resolve(args.rev.as_deref().unwrap_or("HEAD"))?;
    let from = args.from.as_deref().map(|f| repo.resolve(f)).transpose()?;
    let opts = AnimateOptions { from, seconds_per_step: args.seconds_per_step, color: args.color.0 };
    let anim = relic::animate::build(repo.store(), rev, &opts).map_err(animate_error)?;
    let bytes = if gltf { anim.to_gltf() } else { anim.to_glb() }.map_err(animate_error)?;
    let out = if args.output.is_absolute() { args.output.clone() } else { env.cwd.join(&args.output) };
    relic::io::atomic_write(&out, |w| std::io::Write::write_all(w, &bytes))
        .map_err(|e| CliError::input(anyhow::anyhow!("{}: cannot write: {e}", out.display())))?;
    let s = &anim.summary;
    env.note(format!(
        "wrote {} ({} bytes): {} keyframes, {} joints, {} morph targets, {} vertices, {} triangles ({} appearing later)",
        out.display(),
        bytes.len(),
        s.keyframes.len(),
        s.joints,
        s.morph_targets.len(),
        s.vertices,
        s.triangles,
        s.late_triangles
    ));
    if !s.flat_segments.is_empty() {
        env.note(format!(
            "note: segments {} have shear against their parent and are placed under the root",
            s.flat_segments.join(", ")
        ));
    }
    Ok(ExitCode::SUCCESS)
}

fn animate_error(e: AnimateError) -> CliError {
    match e {
        AnimateError::Store(s) => CliError::from(s),
        other => CliError::usage(other.to_string()),
    }
}
