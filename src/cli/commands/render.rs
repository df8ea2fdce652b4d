//! `relic render`: a picture (PNG) of a result, with no GPU and no display.

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use clap::Args;
use relic::json::RenderOutput;
use relic::render::colors::ColorError;
use relic::render::{ColorSpec, RenderRequest, View};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Parses `--size W,H`.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("{s:?} is not a size; give W,H in pixels, e.g. 1600,1200");
    let (w, h) = s.split_once(',').ok_or_else(bad)?;
    let w: u32 = w.trim().parse().map_err(|_| bad())?;
    let h: u32 = h.trim().parse().map_err(|_| bad())?;
    let max = relic::render::MAX_SIDE;
    if !(1..=max).contains(&w) || !(1..=max).contains(&h) {
        return Err(format!("{s:?}: width and height must be between 1 and {max} pixels"));
    }
    Ok((w, h))
}

fn parse_turntable(s: &str) -> Result<u32, String> {
    let max = relic::render::MAX_TURNTABLE;
    match s.parse::<u32>() {
        Ok(n) if (1..=max).contains(&n) => Ok(n),
        _ => Err(format!("{s:?}: give the number of pictures, 1 to {max}")),
    }
}

/// Arguments of `relic render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// The commit (default HEAD)
    pub rev: Option<String>,
    /// The PNG to write (with --turntable N: FILE_000.png … FILE_{N-1}.png beside it)
    #[arg(short, long, value_name = "FILE.png")]
    pub output: PathBuf,
    /// anterior, posterior, dorsal, ventral, lateral, medial, iso, or AZ,EL in degrees
    /// (azimuth from anterior towards lateral, elevation towards dorsal)
    #[arg(long, value_parser = View::parse, default_value = "iso", allow_hyphen_values = true)]
    pub view: View,
    /// Colour map: tension, provenance, weights:SEGMENT, blame or diff:REV (default: bone)
    #[arg(long, value_parser = ColorSpec::parse)]
    pub color: Option<ColorSpec>,
    /// Picture size W,H in pixels
    #[arg(long, value_parser = parse_size, default_value = "1600,1200")]
    pub size: (u32, u32),
    /// N pictures around the dorsal (vertical) axis, 360°/N apart, one framing for all
    #[arg(long, value_name = "N", value_parser = parse_turntable)]
    pub turntable: Option<u32>,
}

/// The files a render writes: FILE, or FILE_000.png … for a turntable.
fn output_files(out: &Path, turntable: Option<u32>) -> Vec<PathBuf> {
    match turntable {
        None => vec![out.to_path_buf()],
        Some(n) => {
            let stem = out.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
            (0..n as usize).map(|i| out.with_file_name(relic::render::numbered_name(&stem, i))).collect()
        }
    }
}

/// Runs `relic render`.
pub fn render(env: &Env, args: RenderArgs) -> CliResult<ExitCode> {
    let out = env.output_file(&args.output, "-o")?;
    let is_png = out.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !is_png {
        return Err(CliError::usage(format!("{}: relic render writes a .png file", args.output.display())));
    }
    let req = RenderRequest {
        view: args.view,
        color: args.color.clone(),
        width: args.size.0,
        height: args.size.1,
        turntable: args.turntable,
    };
    req.check().map_err(CliError::usage)?;
    let repo = env.repo()?;
    let id = repo.resolve(args.rev.as_deref().unwrap_or("HEAD"))?;
    let pics = relic::render::render_commit(&repo, &id, &req).map_err(|e| match e {
        ColorError::Input(m) => CliError::usage(m),
        ColorError::Repo(r) => CliError::from(r),
        other => CliError::internal(other.into()),
    })?;
    for n in &pics.notes {
        env.note(n);
    }
    let files = output_files(&out, args.turntable);
    let pngs: Vec<Vec<u8>> = pics.images.iter().map(relic::render::encode_png).collect();
    for (path, bytes) in files.iter().zip(&pngs) {
        env.write_output(path, |w| w.write_all(bytes))?;
    }
    let frame = relic::render::describe_frame(pics.options.axes.as_ref());
    if env.json {
        env.print_json(&RenderOutput {
            commit: id,
            files: files.iter().map(|f| f.display().to_string()).collect(),
            width: req.width,
            height: req.height,
            view: req.view.name(),
            axes: if pics.options.axes.is_some() { "anatomical".into() } else { "armature".into() },
            pixels_per_mm: pics.scale,
            vertices: pics.vertices as u64,
            triangles: pics.triangles as u64,
        })?;
    } else {
        env.note(format!("{} view in {frame}", req.view.name()));
        for f in &files {
            out!("{}", f.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}
