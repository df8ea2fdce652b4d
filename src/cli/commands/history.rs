//! `relic diff`, `reset`, `revert`, `undo`, `blame`: comparing and going back.

use crate::cli::Env;
use crate::cli::commands::retro::{record, step_err};
use crate::cli::error::{CliError, CliResult};
use clap::Args;
use relic::history::diff;
use relic::history::refs::{HEAD, HEADS};
use relic::ops::Operation;
use relic::repo::{Head, RefChange, Repo};
use relic::store::RefTarget;
use std::path::PathBuf;
use std::process::ExitCode;

/// Arguments of `relic diff`.
#[derive(Debug, Args)]
pub struct DiffArgs {
    /// The first restoration (a revision)
    pub a: String,
    /// The second restoration (a revision)
    pub b: String,
    /// Write B coloured by its distance to A's surface (PLY; blue 0 → red at the largest)
    #[arg(long, value_name = "FILE.ply")]
    pub heatmap: Option<PathBuf>,
    /// Exit 1 when the Hausdorff distance exceeds MM
    #[arg(long, value_name = "MM")]
    pub fail_over: Option<f64>,
    /// Vertices displaced by more than this count as changed (mm)
    #[arg(long, default_value_t = 0.1, value_name = "MM")]
    pub threshold: f64,
}

/// Runs `relic diff`.
pub fn diff(env: &Env, args: DiffArgs) -> CliResult<ExitCode> {
    if let Some(f) = args.fail_over {
        if !(f.is_finite() && f >= 0.0) {
            return Err(CliError::usage(format!("--fail-over {f} must be a distance of 0 mm or more")));
        }
    }
    let t = args.threshold;
    if !(t.is_finite() && t >= 0.0) {
        return Err(CliError::usage(format!("--threshold {t} must be a distance of 0 mm or more")));
    }
    // The heatmap's file is checked before the surfaces are compared.
    let heatmap = match &args.heatmap {
        Some(path) => {
            let path = env.output_file(path, "--heatmap")?;
            if relic::io::Format::from_path(&path) != Some(relic::io::Format::Ply) {
                return Err(CliError::usage(format!(
                    "--heatmap {}: the heatmap is a .ply file",
                    path.display()
                )));
            }
            Some(path)
        }
        None => None,
    };
    let repo = env.repo()?;
    let a = repo.resolve(&args.a)?;
    let b = repo.resolve(&args.b)?;
    let diff::Compared { diff: d, b_mesh: mb, b_to_a, .. } =
        diff::compare(repo.store(), a, b, t, &crate::cli::progress::Bar::new(env.quiet || env.json))
            .map_err(step_err)?;
    if let Some(path) = &heatmap {
        let (colors, _) = relic::render::colors::distance_map(&b_to_a, String::new());
        let scale = b_to_a.iter().copied().fold(0.0f64, f64::max);
        env.write_output(path, |w| relic::io::write_mesh(w, &mb, relic::io::Format::Ply, Some(&colors)))?;
        env.note(format!(
            "wrote {} (B coloured by distance to A: blue 0 → red {scale:.4} mm)",
            path.display()
        ));
    }
    if env.json {
        env.print_json(&d)?;
    } else {
        out!("diff {} {}", a.0.short(12), b.0.short(12));
        let step = |s: &diff::StepName| format!("{} {} ({})", s.id.0.short(12), s.message, s.summary);
        for s in &d.ops.only_a {
            out!("  only in A: {}", step(s));
        }
        for s in &d.ops.only_b {
            out!("  only in B: {}", step(s));
        }
        for c in &d.ops.changed {
            out!("  changed:   {}\n          vs {}", step(&c.a), step(&c.b));
        }
        if d.ops.only_a.is_empty() && d.ops.only_b.is_empty() && d.ops.changed.is_empty() {
            out!("  the same steps");
        }
        if !d.segments.is_empty() {
            out!("segments (B against A):");
            for s in &d.segments {
                out!(
                    "  {:<16} {:>8.3}°  {:>8.4} mm  scale x{:.5}",
                    s.segment,
                    s.angle_deg,
                    s.distance_mm,
                    s.scale_ratio
                );
            }
        }
        for s in &d.segments_only_a {
            out!("  segment only in A: {s}");
        }
        for s in &d.segments_only_b {
            out!("  segment only in B: {s}");
        }
        out!(
            "rig {}, weights {}",
            if d.same_rig { "the same" } else { "differ" },
            if d.same_weights { "the same" } else { "differ" }
        );
        if let Some(v) = &d.vertices {
            out!(
                "vertices: max {:.4} mm, mean {:.4} mm, RMS {:.4} mm; {} over {} mm",
                v.max_mm,
                v.mean_mm,
                v.rms_mm,
                v.over_threshold,
                v.threshold_mm
            );
        }
        if d.vertices.is_none() {
            out!("vertices: not compared one by one (the two results do not have the same vertices)");
        }
        out!("surfaces: Hausdorff {:.4} mm, mean distance {:.4} mm", d.hausdorff_mm, d.mean_distance_mm);
    }
    if let Some(limit) = args.fail_over {
        if d.hausdorff_mm > limit {
            return Err(CliError::check(format!(
                "the Hausdorff distance {:.4} mm exceeds {limit} mm",
                d.hausdorff_mm
            )));
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// Arguments of `relic reset`.
#[derive(Debug, Args)]
pub struct ResetArgs {
    /// Move the current branch (or detached HEAD) to REV
    #[arg(long, required = true)]
    pub hard: bool,
    /// Where to
    pub rev: String,
}

/// Runs `relic reset --hard REV`.
pub fn reset(env: &Env, args: ResetArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    refuse_during_merge(&repo)?;
    let target = repo.resolve(&args.rev)?;
    let head = repo.head()?;
    let name = match &head {
        Head::Branch(b, _) => format!("{HEADS}{b}"),
        Head::Detached(_) => HEAD.to_string(),
    };
    repo.transact(
        &[RefChange {
            name,
            expected: Some(RefTarget::Commit(head.commit())),
            new: Some(RefTarget::Commit(target)),
        }],
        &env.context()?,
    )?;
    env.note(format!(
        "HEAD is now at {} {} (was {}; `relic undo` takes this back)",
        target.0.short(12),
        repo.commit(&target)?.message.lines().next().unwrap_or(""),
        head.commit().0.short(12)
    ));
    Ok(ExitCode::SUCCESS)
}

/// Refuses to move refs while a merge waits for its conflicts to be resolved.
pub fn refuse_during_merge(repo: &Repo) -> CliResult<()> {
    if repo.pending_merge()?.is_some() {
        return Err(CliError::usage(
            "a merge is in progress: resolve its conflicts (`relic status`, `relic resolve`) or `relic merge --abort`",
        ));
    }
    Ok(())
}

/// Arguments of `relic revert`.
#[derive(Debug, Args)]
pub struct RevertArgs {
    /// The step to undo the effect of
    pub rev: String,
    /// Commit message
    #[arg(short, long)]
    pub message: Option<String>,
}

/// Runs `relic revert REV`: a new commit without that step's effect; later steps stay.
pub fn revert(env: &Env, args: RevertArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    refuse_during_merge(&repo)?;
    let id = repo.resolve(&args.rev)?;
    let plan = relic::history::revert::plan(&repo, id)?;
    let msg = args.message.unwrap_or(plan.message);
    let id = record(env, &repo, Operation::Revert(plan.op), &plan.state, &msg)?;
    super::retro::print_json_commit(env, &repo, &[id])?;
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic undo`: takes back the newest command that moved refs and is not taken back yet.
pub fn undo(env: &Env) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    refuse_during_merge(&repo)?;
    if repo.bisection()?.is_some() {
        return Err(CliError::usage(
            "a bisection is in progress: `relic bisect reset` first (undo never walks through its moves)",
        ));
    }
    let (entry_id, entry, changes) = relic::history::undo::plan(&repo)?;
    let mut ctx = env.context()?;
    ctx.command = format!("{} (undo of: {})", ctx.command, entry.command);
    repo.transact_undo(&changes, &ctx, entry_id)?;
    env.note(format!("undid: {}", entry.command));
    Ok(ExitCode::SUCCESS)
}

/// Arguments of `relic blame`.
#[derive(Debug, Args)]
pub struct BlameArgs {
    /// The commit (default HEAD)
    pub rev: Option<String>,
    /// The PLY to write
    #[arg(short, long, value_name = "FILE.ply")]
    pub output: PathBuf,
}

/// Runs `relic blame`: every vertex coloured by the step (first-parent chain) that last moved it.
pub fn blame(env: &Env, args: BlameArgs) -> CliResult<ExitCode> {
    let out_path = env.output_file(&args.output, "-o")?;
    if relic::io::Format::from_path(&out_path) != Some(relic::io::Format::Ply) {
        return Err(CliError::usage(format!("{}: blame writes a .ply file", out_path.display())));
    }
    let repo = env.repo()?;
    let tip = repo.resolve(args.rev.as_deref().unwrap_or("HEAD"))?;
    let b = relic::history::blame::blame(repo.store(), tip)?;
    let colors: Vec<_> = b.step_of_vertex.iter().map(|&k| relic::render::colors::step_color(k)).collect();
    env.write_output(&out_path, |w| {
        relic::io::write_mesh(w, &b.mesh, relic::io::Format::Ply, Some(&colors))
    })?;
    if env.json {
        let steps = b
            .steps
            .iter()
            .enumerate()
            .filter(|(k, _)| b.counts[*k] > 0)
            .map(|(k, (id, c))| {
                let [r, g, bl] = relic::render::colors::step_color(k);
                relic::json::BlameStep {
                    color: format!("#{r:02x}{g:02x}{bl:02x}"),
                    vertices: b.counts[k],
                    commit: *id,
                    message: c.message.lines().next().unwrap_or("").to_string(),
                }
            })
            .collect();
        env.print_json(&relic::json::BlameOutput {
            commit: tip,
            file: out_path.display().to_string(),
            steps,
        })?;
        env.note(format!("wrote {}", out_path.display()));
        return Ok(ExitCode::SUCCESS);
    }
    out!("legend (colour, vertices, step):");
    for (k, (id, c)) in b.steps.iter().enumerate() {
        if b.counts[k] > 0 {
            let [r, g, bl] = relic::render::colors::step_color(k);
            out!(
                "  #{r:02x}{g:02x}{bl:02x} {:>9}  {} {}",
                b.counts[k],
                id.0.short(12),
                c.message.lines().next().unwrap_or("")
            );
        }
    }
    env.note(format!("wrote {}", out_path.display()));
    Ok(ExitCode::SUCCESS)
}
