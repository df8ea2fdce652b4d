//! `relic animate`: the retroanimation as glTF 2.0 (`.glb` or a self-contained `.gltf`).

use crate::cli::Env;
use crate::cli::commands::export::{ExportColor, parse_color};
use crate::cli::error::{CliError, CliResult};
use clap::Args;
use relic::animate::video::VideoFormat;
use relic::animate::{AnimateError, AnimateOptions};

/// The most frames `relic animate` renders.
const MAX_FRAMES: usize = 100_000;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `relic animate`.
#[derive(Debug, Args)]
pub struct AnimateArgs {
    /// The last keyframe's commit (default HEAD)
    pub rev: Option<String>,
    /// The file to write: .glb or .gltf, or a video (.mp4 or .gif, encoded by ffmpeg from the
    /// frames)
    #[arg(short, long, value_name = "FILE")]
    pub output: PathBuf,
    /// Also write the frames as PNG files into DIR (new or empty): frame-00000.png, …
    #[arg(long, value_name = "DIR")]
    pub frames: Option<PathBuf>,
    /// Frames per second of --frames and of a video (frame i at t = i / N)
    #[arg(long, value_name = "N", default_value_t = 24.0)]
    pub fps: f64,
    /// Size W,H of the frames in pixels
    #[arg(long, value_parser = crate::cli::commands::render::parse_size, default_value = "960,720")]
    pub size: (u32, u32),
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
    let video = VideoFormat::from_path(&args.output);
    let gltf = match ext.as_deref() {
        Some("glb") => false,
        Some("gltf") => true,
        _ if video.is_some() => false,
        _ => {
            return Err(CliError::usage(format!(
                "{}: unknown animation format; use .glb, .gltf, .mp4 or .gif",
                args.output.display()
            )));
        }
    };
    if !(args.fps.is_finite() && args.fps > 0.0 && args.fps <= 1000.0) {
        return Err(CliError::usage(format!(
            "--fps {}: give more than 0 and at most 1000 frames per second",
            args.fps
        )));
    }
    let ffmpeg = match video {
        Some(_) => Some(relic::animate::video::ffmpeg().ok_or_else(|| {
            CliError::usage(format!(
                "{}: encoding a video needs ffmpeg on PATH (apt-get install ffmpeg); or write the frames with --frames DIR",
                args.output.display()
            ))
        })?),
        None => None,
    };
    let out = env.output_file(&args.output, "-o")?;
    let frames_dir = args.frames.as_ref().map(|d| env.output_dir(d, "--frames")).transpose()?;
    if let Some(dir) = &frames_dir {
        if dir.exists() {
            let empty = dir.is_dir()
                && std::fs::read_dir(dir)
                    .map_err(|e| {
                        CliError::input(anyhow::anyhow!("--frames {}: cannot read it: {e}", dir.display()))
                    })?
                    .next()
                    .is_none();
            if !empty {
                return Err(CliError::usage(format!(
                    "--frames {}: not a new or empty folder; name one, so that no frame of another animation is left in it",
                    dir.display()
                )));
            }
        }
    }
    if args.color.0.as_ref().is_some_and(|c| !c.of_result()) {
        return Err(CliError::usage(
            "--color: relic animate colours the final result by none, tension, provenance or weights:SEGMENT \
             (blame and diff:REV are maps of the history and of another revision)",
        ));
    }
    let repo = env.repo()?;
    let rev = repo.resolve(args.rev.as_deref().unwrap_or("HEAD"))?;
    let from = args.from.as_deref().map(|f| repo.resolve(f)).transpose()?;
    let opts = AnimateOptions {
        from,
        seconds_per_step: args.seconds_per_step,
        color: args.color.0,
        preview_vertices: None,
    };
    let bar = crate::cli::progress::Bar::new(env.quiet || env.json);
    let anim =
        bar.phase("animating", || relic::animate::build(repo.store(), rev, &opts)).map_err(animate_error)?;
    let pngs: Vec<Vec<u8>> = if frames_dir.is_some() || video.is_some() {
        let count = anim.playback.frame_count(args.fps);
        if count > MAX_FRAMES {
            return Err(CliError::usage(format!(
                "--fps {}: {count} frames; relic animate writes at most {MAX_FRAMES}",
                args.fps
            )));
        }
        let o = relic::render::RenderOptions {
            width: args.size.0,
            height: args.size.1,
            ..relic::animate::play::frame_options()
        };
        bar.phase("rendering frames", || anim.playback.frames(args.fps, &o))
            .map_err(animate_error)?
            .iter()
            .map(relic::render::encode_png)
            .collect()
    } else {
        Vec::new()
    };
    // Everything is computed; now write.
    let bytes = match video {
        Some(_) => None,
        None => Some(if gltf { anim.to_gltf() } else { anim.to_glb() }.map_err(animate_error)?),
    };
    if let Some(dir) = &frames_dir {
        std::fs::create_dir_all(dir).map_err(|e| {
            CliError::input(anyhow::anyhow!("--frames {}: cannot create it: {e}", dir.display()))
        })?;
        for (i, png) in pngs.iter().enumerate() {
            let path = dir.join(relic::animate::play::frame_name(i));
            relic::io::atomic_write(&path, |w| std::io::Write::write_all(w, png))
                .map_err(|e| CliError::input(anyhow::anyhow!("{}: cannot write: {e}", path.display())))?;
        }
        env.note(format!("wrote {} frames at {} fps into {}", pngs.len(), args.fps, dir.display()));
    }
    let written = match (&bytes, video, &ffmpeg) {
        (Some(b), _, _) => {
            relic::io::atomic_write(&out, |w| std::io::Write::write_all(w, b))
                .map_err(|e| CliError::input(anyhow::anyhow!("{}: cannot write: {e}", out.display())))?;
            b.len()
        }
        (None, Some(format), Some(ff)) => {
            bar.phase("encoding", || relic::animate::video::encode(ff, &pngs, args.fps, format, &out))
                .map_err(animate_error)?;
            std::fs::metadata(&out).map(|m| m.len() as usize).unwrap_or(0)
        }
        _ => 0,
    };
    let bytes = written;
    let s = &anim.summary;
    env.note(format!(
        "wrote {} ({} bytes): {} keyframes, {} joints, {} morph targets, {} vertices, {} triangles ({} appearing later)",
        out.display(),
        bytes,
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
        // An external program failed: exit 1, as when Blender fails.
        AnimateError::Encoder(m) => CliError::check(m),
        other => CliError::usage(other.to_string()),
    }
}
