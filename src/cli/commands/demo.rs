//! `relic demo [DIR]`: a synthetic fragmented rib, written as STL, imported into a repository.

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use clap::Args;
use relic::demo::{RibParams, rib, vertex_distance};
use relic::io::{Format, atomic_write, write_mesh};
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `relic demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Where to build it
    #[arg(default_value = "relic-demo")]
    pub dir: PathBuf,
    /// Seed of the fracture surfaces and displacements
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Approximate number of vertices
    #[arg(long, default_value_t = 50_000)]
    pub vertices: usize,
}

/// Runs `relic demo`.
pub fn run(env: &Env, args: DemoArgs) -> CliResult<ExitCode> {
    if !(500..=20_000_000).contains(&args.vertices) {
        return Err(CliError::usage(format!("--vertices {} is outside 500..=20000000", args.vertices)));
    }
    let dir = if args.dir.is_absolute() { args.dir.clone() } else { env.cwd.join(&args.dir) };
    if dir.join(relic::repo::DOT_DIR).exists() {
        return Err(CliError::usage(format!(
            "{} already holds a relic repository; choose another DIR",
            dir.display()
        )));
    }
    std::fs::create_dir_all(&dir)?;
    let r = rib(RibParams { seed: args.seed, vertices: args.vertices })
        .map_err(|e| CliError::internal(e.into()))?;
    let write = |name: &str, mesh: &relic::mesh::Mesh| -> CliResult<()> {
        let path = dir.join(name);
        let format = Format::from_path(&path).ok_or_else(|| CliError::usage("bad demo file name"))?;
        atomic_write(&path, |w| write_mesh(w, mesh, format, None))?;
        Ok(())
    };
    write("rib.stl", &r.fragmented)?;
    write("rib_truth.ply", &r.truth)?;
    let truth_json = serde_json::to_vec_pretty(&r.ground_truth).map_err(|e| CliError::internal(e.into()))?;
    atomic_write(&dir.join("truth.json"), |w| w.write_all(&truth_json))?;
    env.note(format!(
        "Built a synthetic rib of {} vertices and {} triangles in {} fragments (seed {}), {} pieces missing",
        r.fragmented.vertex_count(),
        r.fragmented.triangle_count(),
        r.ground_truth.fragments.len(),
        args.seed,
        r.ground_truth.missing_pieces
    ));
    let sub = Env { cwd: dir.clone(), json: false, quiet: env.quiet, command_line: env.command_line.clone() };
    let init = super::init::InitArgs {
        mesh: PathBuf::from("rib.stl"),
        name: Some(format!("synthetic rib (seed {})", args.seed)),
        units: "mm".into(),
        message: "delineation".into(),
    };
    let (repo, id) = super::init::init_repo(&sub, &dir, &init)?;
    let c = repo.commit(&id)?;
    let delineated = repo.evaluate(&c.state)?;
    let (rms, max) = vertex_distance(&delineated, &r.truth)
        .ok_or_else(|| CliError::internal(anyhow::anyhow!("the imported rib lost vertices")))?;
    if env.json {
        env.print_json(&serde_json::json!({
            "dir": dir.display().to_string(),
            "commits": [{ "id": id, "message": c.message, "result": c.result, "rms_mm": rms, "max_mm": max }],
        }))?;
        return Ok(ExitCode::SUCCESS);
    }
    out!("{:<14} {:<14} {:>10} {:>10}", "step", "commit", "rms mm", "max mm");
    out!("{:<14} {:<14} {:>10.3} {:>10.3}", "delineation", id.0.short(12), rms, max);
    out!("");
    out!("distance to the ground truth (rib_truth.ply): per vertex, the same vertices");
    out!("the repository is {}; try:", dir.display());
    out!("  relic -C {} log", dir.display());
    out!("  relic -C {} show", dir.display());
    out!("  relic -C {} verify --all", dir.display());
    Ok(ExitCode::SUCCESS)
}
