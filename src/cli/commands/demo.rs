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
    let dir = std::path::absolute(&dir)?;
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
    let truth = &r.ground_truth;
    let mut rows: Vec<(String, relic::store::CommitId, f64, f64)> = Vec::new();
    let score = |repo: &relic::repo::Repo, id: &relic::store::CommitId| -> CliResult<(f64, f64)> {
        let c = repo.commit(id)?;
        let mesh = repo.evaluate(&c.state)?;
        vertex_distance(&mesh, &r.truth)
            .ok_or_else(|| CliError::internal(anyhow::anyhow!("the rib lost vertices")))
    };
    let (rms, max) = score(&repo, &id)?;
    rows.push(("delineation".into(), id, rms, max));

    // The armature: one segment per fragment, written as a relic rig file and imported.
    let rig_file = relic::rig::formats::RigFile {
        format: "relic-rig".into(),
        version: 1,
        segments: relic::demo::rib_segments(truth),
        armature_matrix: None,
        mesh_matrix: None,
    };
    let rig_text = serde_json::to_vec_pretty(&rig_file).map_err(|e| CliError::internal(e.into()))?;
    atomic_write(&dir.join("rig.json"), |w| w.write_all(&rig_text))?;
    let quiet = Env { cwd: dir.clone(), json: true, quiet: true, command_line: env.command_line.clone() };
    let (_, state) = super::retro::head_state(&repo)?;
    let (id, state) = super::retro::import_rig(
        &quiet,
        &repo,
        &state,
        &dir.join("rig.json"),
        super::retro::FileFormat::Relic,
        Some("armature: one segment per fragment".into()),
    )?;
    rows.push(("armature".into(), id, rms, max));
    let (next, op) =
        relic::ops::retro::auto_weights(repo.store(), &state, 2.0).map_err(super::retro::step_err)?;
    let id = super::retro::record(
        &quiet,
        &repo,
        relic::ops::Operation::WeightsAuto(op),
        &next,
        "automatic fragment weights (blend 2 mm)",
    )?;
    rows.push(("weights".into(), id, rms, max));
    let mut state = next;

    // The paper's brittle steps and the small global scale, each a commit.
    for step in relic::demo::rib_steps(truth) {
        let req = relic::ops::retro::PoseRequest {
            segment: step.segment.clone(),
            space: relic::ops::retro::Space::Armature,
            translate: step.translate,
            rotate: step
                .rotate
                .map(|(axis, deg)| (format!("{:.4},{:.4},{:.4}", axis[0], axis[1], axis[2]), axis, deg)),
            quaternion: None,
            scale: step.scale.map(|s| [s; 3]),
        };
        let change =
            relic::ops::retro::pose_change(repo.store(), &state, &req).map_err(super::retro::step_err)?;
        let (next, _) =
            relic::ops::retro::set_channels(repo.store(), &state, std::slice::from_ref(&change.channel))
                .map_err(super::retro::step_err)?;
        let op = relic::ops::Operation::Pose(relic::ops::retro::PoseStep { changes: vec![change] });
        let id = super::retro::record(&quiet, &repo, op, &next, &step.message)?;
        let (rms, max) = score(&repo, &id)?;
        rows.push((step.message.clone(), id, rms, max));
        state = next;
    }
    if env.json {
        let commits: Vec<_> = rows
            .iter()
            .map(|(step, id, rms, max)| serde_json::json!({ "step": step, "id": id, "rms_mm": rms, "max_mm": max }))
            .collect();
        env.print_json(&serde_json::json!({ "dir": dir.display().to_string(), "commits": commits }))?;
        return Ok(ExitCode::SUCCESS);
    }
    out!("distance of the rib to its ground truth (rib_truth.ply, per vertex):");
    out!("{:<42} {:<13} {:>9} {:>9}", "step", "commit", "rms mm", "max mm");
    let mm = |x: f64| if x != 0.0 && x < 1e-3 { format!("{x:.1e}") } else { format!("{x:.4}") };
    for (step, id, rms, max) in &rows {
        out!("{:<42} {:<13} {:>9} {:>9}", step, id.0.short(12), mm(*rms), mm(*max));
    }
    out!("");
    out!("the repository is {}; try:", dir.display());
    out!("  relic -C {} log --oneline", dir.display());
    out!("  relic -C {} show HEAD~2", dir.display());
    out!("  relic -C {} export -o restored.ply --color tension", dir.display());
    out!("  relic -C {} verify --all", dir.display());
    Ok(ExitCode::SUCCESS)
}
