//! `relic demo [DIR]`: a synthetic fragmented rib, written as STL, imported into a repository,
//! and restored with the paper's rib workflow, each stage scored against the ground truth.

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use clap::Args;
use relic::demo::{RibParams, position_distance, rib};
use relic::io::{Format, atomic_write, write_mesh};
use relic::repo::Repo;
use relic::store::CommitId;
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
    /// Approximate number of vertices (500 to 20,000,000)
    #[arg(long, default_value_t = 50_000)]
    pub vertices: usize,
}

/// How far a step's result is from the ground truth.
#[derive(Debug, Clone, Copy)]
struct Score {
    /// Per delineated vertex, against its position in life.
    rms: f64,
    max: f64,
    /// From the bone in life (missing pieces included) to the result's surface.
    mean_surface: f64,
    max_surface: f64,
}

struct Row {
    step: String,
    id: CommitId,
    score: Score,
}

/// The files the demo writes beside its repository.
const FILES: [&str; 7] = [
    "rib.stl",
    "rib_truth.ply",
    "rib_truth_complete.ply",
    "truth.json",
    "rig.json",
    "sculpted.ply",
    "patch_region.txt",
];

/// Runs `relic demo`.
///
/// The repository is built staged ([`Repo::init_staged_demo`]) and the files beside it go in
/// its staged folder, so an interrupted demo leaves no `.relic` and none of them: the next
/// demo into `DIR` simply runs again (and removes the folder that one left).
pub fn run(env: &Env, args: DemoArgs) -> CliResult<ExitCode> {
    if !(500..=20_000_000).contains(&args.vertices) {
        return Err(CliError::usage(format!("--vertices {} is outside 500..=20000000", args.vertices)));
    }
    crate::cli::keep_mmap_threshold();
    let dir = env.output_dir(&args.dir, "the demo folder")?;
    let dir = std::path::absolute(&dir)?;
    if dir.join(relic::repo::DOT_DIR).exists() {
        return Err(CliError::usage(format!(
            "{} already holds a relic repository; choose another DIR",
            dir.display()
        )));
    }
    for name in FILES {
        let path = dir.join(name);
        if path.is_dir() {
            return Err(CliError::usage(format!(
                "{}: is a folder; the demo writes its {name} there",
                path.display()
            )));
        }
    }
    let created = !dir.exists();
    std::fs::create_dir_all(&dir)
        .map_err(|e| CliError::input(anyhow::anyhow!("{}: cannot create: {e}", dir.display())))?;
    let (_, rows) = Repo::build_staged(&dir, created, Repo::init_staged_demo, env.hooks(), |repo| {
        record(env, &args, repo)
    })?;
    print(env, &dir, &rows)
}

/// Builds the rib, writes its files into the staged repository's [`Repo::staged_files`] and
/// records the rib workflow in `repo`; returns each step's score.
fn record(env: &Env, args: &DemoArgs, repo: &Repo) -> CliResult<Vec<Row>> {
    let files = repo.staged_files()?;
    let r = rib(RibParams { seed: args.seed, vertices: args.vertices })
        .map_err(|e| CliError::internal(e.into()))?;
    let write = |name: &str, mesh: &relic::mesh::Mesh| -> CliResult<()> {
        let path = files.join(name);
        let format = Format::from_path(&path).ok_or_else(|| CliError::usage("bad demo file name"))?;
        atomic_write(&path, |w| write_mesh(w, mesh, format, None))?;
        Ok(())
    };
    write("rib.stl", &r.fragmented)?;
    write("rib_truth.ply", &r.truth)?;
    write("rib_truth_complete.ply", &r.complete)?;
    let n0 = r.truth.vertex_count();
    // Surface samples of the bone in life: at most about 100,000 of its vertices, evenly
    // strided, and always every lost vertex (where the holes are).
    let stride = r.complete.vertex_count().div_ceil(100_000).max(1);
    let samples: Vec<[f32; 3]> = r.complete.positions()[..n0]
        .iter()
        .step_by(stride)
        .chain(&r.complete.positions()[n0..])
        .copied()
        .collect();
    let truth_json = serde_json::to_vec_pretty(&r.ground_truth).map_err(|e| CliError::internal(e.into()))?;
    atomic_write(&files.join("truth.json"), |w| w.write_all(&truth_json))?;
    env.note(format!(
        "Built a synthetic rib of {} vertices and {} triangles in {} fragments (seed {}), {} pieces missing",
        r.fragmented.vertex_count(),
        r.fragmented.triangle_count(),
        r.ground_truth.fragments.len(),
        args.seed,
        r.ground_truth.missing_pieces
    ));
    let sub = Env {
        cwd: files.clone(),
        json: false,
        quiet: env.quiet,
        command_line: env.command_line.clone(),
        writes: env.writes,
        failpoints: env.failpoints.clone(),
    };
    let init = super::init::InitArgs {
        mesh: PathBuf::from("rib.stl"),
        name: Some(format!("synthetic rib (seed {})", args.seed)),
        units: "mm".into(),
        message: "delineation".into(),
    };
    // Only what scoring and the sculpt step need stays: the positions in life, the samples, the
    // missing pieces and the ground truth. The meshes go before the repository reads rib.stl
    // back, so no two copies of the rib are ever held at once.
    let relic::demo::Rib { fragmented, truth, complete, missing, ground_truth } = r;
    drop((fragmented, complete));
    let truth_positions = truth.into_positions();
    let (mesh, op) = super::init::delineation(&sub, &init)?;
    let id = repo.delineate(&mesh, op, &sub.context()?, &init.message)?;
    drop(mesh);
    let truth = &ground_truth;
    let score = |repo: &Repo, id: &CommitId| -> CliResult<Score> {
        let c = repo.commit(id)?;
        let mesh = repo.evaluate(&c.state)?;
        let (rms, max) = mesh
            .positions()
            .get(..n0)
            .and_then(|delineated| position_distance(delineated, &truth_positions))
            .ok_or_else(|| CliError::internal(anyhow::anyhow!("the rib lost vertices")))?;
        // The result's triangles become the distance index's slots: no copy beside the mesh.
        let (positions, triangles) = mesh.into_parts();
        let (mean_surface, max_surface) =
            relic::mesh::distance::one_sided_to_parts(&samples, &positions, triangles);
        Ok(Score { rms, max, mean_surface, max_surface })
    };
    let mut rows: Vec<Row> = Vec::new();
    let delineated = score(repo, &id)?;
    rows.push(Row { step: "delineation".into(), id, score: delineated });

    // The armature: one segment per fragment, written as a relic rig file and imported.
    let rig_file = relic::rig::formats::RigFile {
        format: "relic-rig".into(),
        version: 1,
        segments: relic::demo::rib_segments(truth),
        armature_matrix: None,
        mesh_matrix: None,
    };
    let rig_text = serde_json::to_vec_pretty(&rig_file).map_err(|e| CliError::internal(e.into()))?;
    atomic_write(&files.join("rig.json"), |w| w.write_all(&rig_text))?;
    let quiet = Env {
        cwd: files.clone(),
        json: true,
        quiet: true,
        command_line: env.command_line.clone(),
        writes: env.writes,
        failpoints: env.failpoints.clone(),
    };
    let (_, state) = super::retro::head_state(repo)?;
    let (id, state) = super::retro::import_rig(
        &quiet,
        repo,
        &state,
        &files.join("rig.json"),
        super::retro::FileFormat::Relic,
        Some("armature: one segment per fragment".into()),
    )?;
    rows.push(Row { step: "armature".into(), id, score: delineated });
    let (next, op) =
        relic::ops::retro::auto_weights(repo.store(), &state, 2.0).map_err(super::retro::step_err)?;
    let id = super::retro::record(
        &quiet,
        repo,
        relic::ops::Operation::WeightsAuto(op),
        &next,
        "automatic fragment weights (blend 2 mm)",
    )?;
    rows.push(Row { step: "weights".into(), id, score: delineated });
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
        let id = super::retro::record(&quiet, repo, op, &next, &step.message)?;
        rows.push(Row { step: step.message.clone(), id, score: score(repo, &id)? });
        state = next;
    }

    // Reconstruction: infill the holes the missing pieces left, sculpt the missing edges back
    // (the lost vertices rebuilt where the ground truth puts them, as a preparator sculpts to a
    // reference), then smooth the rebuilt patches.
    let fill =
        super::recon::FillArgs { max_edges: 16, message: Some("infill the missing edge pieces".into()) };
    let (id, filled, fill_op) = super::recon::fill_step(&quiet, repo, &state, &fill)?
        .ok_or_else(|| CliError::internal(anyhow::anyhow!("the demo rib has no hole to fill")))?;
    rows.push(Row { step: "infill (fill-holes)".into(), id, score: score(repo, &id)? });
    let restored = repo.evaluate(&repo.commit(&id)?.state)?;
    // The infilled result becomes the sculpted mesh in place: the fill's triangles give way to
    // the missing pieces' (the lists grown once, to exactly their new size).
    let (mut sculpt_pos, mut sculpt_tris) = restored.into_parts();
    let kept = sculpt_tris.len() - fill_op.triangles_added as usize;
    let before = sculpt_pos.len() as u32;
    sculpt_pos.reserve_exact(missing.vertices.len());
    sculpt_pos.extend(&missing.vertices);
    sculpt_tris.truncate(kept);
    sculpt_tris.reserve_exact(missing.triangles.len());
    sculpt_tris.extend(missing.triangles.iter().map(|t| t.map(|p| p.index(before))));
    let sculpted =
        relic::mesh::Mesh::new(sculpt_pos, sculpt_tris).map_err(|e| CliError::internal(e.into()))?;
    write("sculpted.ply", &sculpted)?;
    let sculpted_vertices = sculpted.vertex_count() as u32;
    // `commit --mesh` reads the file back: the mesh is not needed twice.
    drop(sculpted);
    let (id, sculpted_state) = super::recon::commit_mesh(
        &quiet,
        repo,
        &filled,
        &files.join("sculpted.ply"),
        super::recon::KindArg::Sculpt,
        "sculpt the missing edges",
    )?
    .ok_or_else(|| CliError::internal(anyhow::anyhow!("the sculpted mesh equals the filled result")))?;
    rows.push(Row { step: "sculpt (commit --mesh)".into(), id, score: score(repo, &id)? });
    // The smoothing region: the rebuilt vertices (their neighbours hold them in place).
    let text: String = (before..sculpted_vertices).map(|v| format!("{v}\n")).collect();
    atomic_write(&files.join("patch_region.txt"), |w| w.write_all(text.as_bytes()))?;
    let smooth = super::recon::SmoothArgs {
        method: super::recon::MethodArg::Taubin,
        iterations: 2,
        factor: 0.5,
        region: Some("patch_region.txt".into()),
        move_boundary: false,
        message: Some("smooth the rebuilt patches".into()),
    };
    let (id, _) = super::recon::smooth_step(&quiet, repo, &sculpted_state, &smooth)?;
    rows.push(Row { step: "smooth (Taubin, patches)".into(), id, score: score(repo, &id)? });
    Ok(rows)
}

/// Prints the steps and their scores (`--json`: [`relic::json::DemoOutput`]).
fn print(env: &Env, dir: &std::path::Path, rows: &[Row]) -> CliResult<ExitCode> {
    if env.json {
        let commits = rows
            .iter()
            .map(|r| relic::json::DemoStep {
                step: r.step.clone(),
                id: r.id,
                rms_mm: r.score.rms,
                max_mm: r.score.max,
                surface_mean_mm: r.score.mean_surface,
                surface_max_mm: r.score.max_surface,
            })
            .collect();
        env.print_json(&relic::json::DemoOutput { dir: dir.display().to_string(), commits })?;
        return Ok(ExitCode::SUCCESS);
    }
    out!("distance of the rib to its ground truth: per delineated vertex (rib_truth.ply), and from");
    out!("the bone in life, missing pieces included (rib_truth_complete.ply), to the result's surface");
    out!(
        "{:<42} {:<13} {:>9} {:>9} {:>10} {:>10}",
        "step",
        "commit",
        "rms mm",
        "max mm",
        "surf mean",
        "surf max"
    );
    let mm = |x: f64| if x != 0.0 && x < 1e-3 { format!("{x:.1e}") } else { format!("{x:.4}") };
    for r in rows {
        let s = &r.score;
        out!(
            "{:<42} {:<13} {:>9} {:>9} {:>10} {:>10}",
            r.step,
            r.id.0.short(12),
            mm(s.rms),
            mm(s.max),
            mm(s.mean_surface),
            mm(s.max_surface)
        );
    }
    out!("");
    out!("the repository is {}; try:", dir.display());
    out!("  relic -C {} log --oneline", dir.display());
    out!("  relic -C {} show HEAD~6", dir.display());
    out!("  relic -C {} export -o restored.ply --color provenance", dir.display());
    out!("  relic -C {} verify --all", dir.display());
    Ok(ExitCode::SUCCESS)
}
