//! `relic commit --mesh`, `fill-holes`, `smooth`, `remove-islands`, `reflect`: recording
//! reconstruction steps on the stack.

use crate::cli::Env;
use crate::cli::commands::retro::{head_state, record};
use crate::cli::error::{CliError, CliResult};
use clap::{Args, ValueEnum};
use relic::mesh::smooth::{Method, SmoothParams};
use relic::ops::Operation;
use relic::ops::recon::{self, ReconData, ReconKind, ReconStep};
use relic::store::State;
use std::path::PathBuf;
use std::process::ExitCode;

/// Kinds of an edit made elsewhere.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum KindArg {
    /// Infilling fractures or missing patches
    Infill,
    /// Sculpting missing pieces or edges
    Sculpt,
    /// Smoothing
    Smooth,
    /// Anything else
    Other,
}

/// Arguments of `relic commit`.
#[derive(Debug, Args)]
pub struct CommitArgs {
    /// The edited mesh (STL, PLY or OBJ), e.g. exported from a Blender sculpt
    #[arg(long)]
    pub mesh: PathBuf,
    /// Commit message
    #[arg(short, long)]
    pub message: String,
    /// What kind of edit it is
    #[arg(long, value_enum, default_value = "other")]
    pub kind: KindArg,
}

/// Arguments of `relic fill-holes`.
#[derive(Debug, Args)]
pub struct FillArgs {
    /// Fill boundary loops of at most N edges
    #[arg(long, default_value_t = 64)]
    pub max_edges: usize,
    /// Commit message
    #[arg(short, long)]
    pub message: Option<String>,
}

/// Smoothing methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Umbrella Laplacian (shrinks)
    Laplacian,
    /// Taubin λ|μ (keeps the volume)
    Taubin,
}

/// Arguments of `relic smooth`.
#[derive(Debug, Args)]
pub struct SmoothArgs {
    /// The method
    #[arg(long, value_enum, default_value = "taubin")]
    pub method: MethodArg,
    /// Iterations
    #[arg(long, default_value_t = 3)]
    pub iterations: u32,
    /// λ, the step factor (0 < F ≤ 1)
    #[arg(long, default_value_t = 0.5, allow_hyphen_values = true)]
    pub factor: f64,
    /// Only this region moves: a sphere X,Y,Z,R (mm) or a file of vertex indices
    #[arg(long, allow_hyphen_values = true)]
    pub region: Option<String>,
    /// Let boundary vertices move too
    #[arg(long)]
    pub move_boundary: bool,
    /// Commit message
    #[arg(short, long)]
    pub message: Option<String>,
}

/// Arguments of `relic remove-islands`.
#[derive(Debug, Args)]
pub struct IslandArgs {
    /// Remove connected components of fewer triangles than this
    #[arg(long, default_value_t = 100)]
    pub min_triangles: u64,
    /// Commit message
    #[arg(short, long)]
    pub message: Option<String>,
}

/// Arguments of `relic reflect`.
#[derive(Debug, Args)]
pub struct ReflectArgs {
    /// The plane: X=0, Y=c, Z=c, or A,B,C,D for Ax + By + Cz + D = 0
    #[arg(long, allow_hyphen_values = true)]
    pub plane: String,
    /// Commit message
    #[arg(short, long)]
    pub message: Option<String>,
}

fn push(state: &State, kind: ReconKind, data: ReconData) -> State {
    let mut next = state.clone();
    next.recon.push(ReconStep { kind, data });
    next
}

fn current(repo: &relic::repo::Repo, state: &State) -> CliResult<relic::mesh::Mesh> {
    Ok(relic::ops::evaluate(repo.store(), state)?)
}

/// Runs `relic commit --mesh`.
pub fn commit(env: &Env, args: CommitArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let (_, state) = head_state(&repo)?;
    let Some((id, _)) = commit_mesh(env, &repo, &state, &args.mesh, args.kind, &args.message)? else {
        // Nothing recorded: no commit to describe.
        if env.json {
            env.print_json(&serde_json::Value::Null)?;
        }
        return Ok(ExitCode::SUCCESS);
    };
    if env.json {
        env.print_json(&relic::json::LogEntry::new(id, &repo.commit(&id)?))?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Records `file` as an edit of the result of `state`; returns the commit and its state, or
/// (after saying so) nothing when the file equals the result.
pub fn commit_mesh(
    env: &Env,
    repo: &relic::repo::Repo,
    state: &State,
    file: &std::path::Path,
    kind: KindArg,
    message: &str,
) -> CliResult<Option<(relic::store::CommitId, State)>> {
    let path = if file.is_absolute() { file.to_path_buf() } else { env.cwd.join(file) };
    let (target, info) = super::read_mesh_arg(&path)?;
    let cur = current(repo, state)?;
    let kind = match kind {
        KindArg::Infill => ReconKind::Infill,
        KindArg::Sculpt => ReconKind::Sculpt,
        KindArg::Smooth => ReconKind::Smooth,
        KindArg::Other => ReconKind::Other,
    };
    let same = cur.vertex_count() == target.vertex_count() && cur.triangles() == target.triangles();
    // The file's size, and the hash the step must reproduce (taken before the remesh takes
    // the mesh itself).
    let (vertices, triangles) = (target.vertex_count() as u64, target.triangle_count() as u64);
    let (data, representation, moved, added, want) = if same {
        let (offsets, pins) = recon::displacement(&cur, &target);
        let moved = (offsets.len() + pins.len()) as u64;
        if moved == 0 {
            env.note(format!("{}: the mesh equals the current result; nothing committed", path.display()));
            return Ok(None);
        }
        let want = relic::mesh::result_hash(&target);
        drop(target);
        (recon::write_displace(repo.store(), &offsets, &pins)?, "displacement", moved, 0, want)
    } else {
        let want = relic::mesh::result_hash(&target);
        let (remesh, added) = recon::remesh_from(&cur, target);
        (recon::write_remesh(repo.store(), &remesh)?, "remesh", 0, added, want)
    };
    drop(cur);
    let next = push(state, kind, data);
    // The step must reproduce the file exactly.
    let got = relic::mesh::result_hash(&current(repo, &next)?);
    if got != want {
        return Err(CliError::internal(anyhow::anyhow!(
            "the recorded delta gives {got}, not the file's {want}; nothing committed"
        )));
    }
    let op = Operation::CommitMesh(recon::CommitMesh {
        source: path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        source_blake3: info.file_blake3,
        edit: format!("{kind:?}").to_lowercase(),
        representation: representation.into(),
        vertices,
        triangles,
        moved_vertices: moved,
        added_vertices: added,
    });
    let id = record(env, repo, op, &next, message)?;
    Ok(Some((id, next)))
}

/// Runs `relic fill-holes`.
pub fn fill_holes(env: &Env, args: FillArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let (_, state) = head_state(&repo)?;
    let Some((id, _, report)) = fill_step(env, &repo, &state, &args)? else {
        // Nothing recorded: no commit to describe.
        if env.json {
            env.print_json(&serde_json::Value::Null)?;
        }
        return Ok(ExitCode::SUCCESS);
    };
    env.note(format!(
        "filled {} with {}; left {} (sizes {:?})",
        relic::ops::plural(report.filled.len() as u64, "loop"),
        relic::ops::plural(report.triangles_added, "triangle"),
        report.left.len(),
        report.left
    ));

    if env.json {
        env.print_json(&relic::json::LogEntry::new(id, &repo.commit(&id)?))?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Says which loops were left because a patch would make an edge non-manifold.
fn non_manifold_note(sizes: &[u32]) -> Option<String> {
    (!sizes.is_empty()).then(|| {
        format!(
            "{} of {} edges left open: each is a pocket beside a non-manifold edge, and any patch \
             would give an edge of the surface a third triangle",
            relic::ops::plural(sizes.len() as u64, "loop"),
            sizes.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", ")
        )
    })
}

/// Records a fill-holes step on `state`; with no loop to fill, says so and records nothing.
/// Says too which loops were left because a patch would make an edge non-manifold.
pub fn fill_step(
    env: &Env,
    repo: &relic::repo::Repo,
    state: &State,
    args: &FillArgs,
) -> CliResult<Option<(relic::store::CommitId, State, recon::FillHoles)>> {
    if args.max_edges < 3 {
        return Err(CliError::usage(format!("--max-edges {}: a hole has at least 3 edges", args.max_edges)));
    }
    let cur = current(repo, state)?;
    let (tris, report) = relic::mesh::fill::fill_holes(&cur, args.max_edges);
    // Recording evaluates the new state: the current mesh goes first.
    drop(cur);
    if tris.is_empty() {
        env.note(if report.left.is_empty() {
            "nothing to fill: the result has no boundary loop (it is closed); nothing committed".to_string()
        } else {
            format!(
                "nothing to fill: no boundary loop of at most {} edges (left: {} of {} edges); \
                 nothing committed",
                args.max_edges,
                relic::ops::plural(report.left.len() as u64, "loop"),
                report.left.iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", ")
            )
        });
        if let Some(why) = non_manifold_note(&report.non_manifold) {
            env.note(why);
        }
        return Ok(None);
    }
    let next = push(state, ReconKind::Infill, recon::write_add_triangles(repo.store(), &tris)?);
    let op = recon::FillHoles {
        max_edges: args.max_edges as u32,
        filled: report.filled.clone(),
        left: report.left.clone(),
        triangles_added: tris.len() as u64,
    };
    let msg = args.message.clone().unwrap_or_else(|| {
        format!("infill: {} holes of at most {} edges", report.filled.len(), args.max_edges)
    });
    let id = record(env, repo, Operation::FillHoles(op.clone()), &next, &msg)?;
    if let Some(why) = non_manifold_note(&report.non_manifold) {
        env.note(why);
    }
    Ok(Some((id, next, op)))
}

/// Parses `--region`: a sphere `X,Y,Z,R` or a file of vertex indices.
fn region(env: &Env, spec: &str, mesh: &relic::mesh::Mesh) -> CliResult<Vec<bool>> {
    let nums: Vec<Option<f64>> = spec.split(',').map(|x| x.trim().parse::<f64>().ok()).collect();
    let inside: Vec<bool> = if nums.len() == 4 && nums.iter().all(|x| x.is_some_and(f64::is_finite)) {
        let [x, y, z, r] = [nums[0], nums[1], nums[2], nums[3]].map(|v| v.unwrap_or(0.0));
        if r <= 0.0 {
            return Err(CliError::usage(format!("--region {spec}: the radius must be positive")));
        }
        mesh.positions()
            .iter()
            .map(|p| {
                (f64::from(p[0]) - x).powi(2) + (f64::from(p[1]) - y).powi(2) + (f64::from(p[2]) - z).powi(2)
                    <= r * r
            })
            .collect()
    } else {
        let path = env.cwd.join(spec);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            CliError::usage(format!(
                "--region {spec}: neither a sphere X,Y,Z,R nor a readable file of vertex indices ({e})"
            ))
        })?;
        let mut inside = vec![false; mesh.vertex_count()];
        for (i, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("");
            for tok in line.split(|c: char| c.is_whitespace() || c == ',').filter(|t| !t.is_empty()) {
                let v: usize = tok.parse().map_err(|_| {
                    CliError::usage(format!(
                        "{}: line {}: {tok:?} is not a vertex index",
                        path.display(),
                        i + 1
                    ))
                })?;
                if v >= mesh.vertex_count() {
                    return Err(CliError::usage(format!(
                        "{}: line {}: vertex {v} is out of range (the result has {} vertices)",
                        path.display(),
                        i + 1,
                        mesh.vertex_count()
                    )));
                }
                inside[v] = true;
            }
        }
        inside
    };
    if !inside.iter().any(|&b| b) {
        return Err(CliError::usage(format!("--region {spec} holds no vertex of the result")));
    }
    Ok(inside)
}

/// Runs `relic smooth`.
pub fn smooth(env: &Env, args: SmoothArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let (_, state) = head_state(&repo)?;
    let (id, _) = smooth_step(env, &repo, &state, &args)?;
    if env.json {
        env.print_json(&relic::json::LogEntry::new(id, &repo.commit(&id)?))?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Records a smoothing step on `state`.
pub fn smooth_step(
    env: &Env,
    repo: &relic::repo::Repo,
    state: &State,
    args: &SmoothArgs,
) -> CliResult<(relic::store::CommitId, State)> {
    if args.iterations == 0 {
        return Err(CliError::usage("--iterations 0 smooths nothing; give 1 or more"));
    }
    if !(args.factor > 0.0 && args.factor <= 1.0) {
        return Err(CliError::usage(format!("--factor {}: λ must be in (0, 1]", args.factor)));
    }
    let cur = current(repo, state)?;
    let region = args.region.as_deref().map(|r| region(env, r, &cur)).transpose()?;
    let method = match args.method {
        MethodArg::Laplacian => Method::Laplacian,
        MethodArg::Taubin => Method::Taubin,
    };
    let params = SmoothParams {
        method,
        iterations: args.iterations,
        factor: args.factor,
        region,
        move_boundary: args.move_boundary,
    };
    let (pos, movable) = relic::mesh::smooth::smooth(&cur, &params);
    if movable == 0 {
        return Err(CliError::usage(
            "no vertex can move: the region holds only boundary or isolated vertices",
        ));
    }
    let target = cur.with_positions(pos).map_err(|e| CliError::internal(e.into()))?;
    let (offsets, pins) = recon::displacement(&cur, &target);
    // Recording evaluates the new state: the current and smoothed meshes go first.
    drop((cur, target));
    let moved = (offsets.len() + pins.len()) as u64;
    let next = push(state, ReconKind::Smooth, recon::write_displace(repo.store(), &offsets, &pins)?);
    let name = match method {
        Method::Laplacian => "laplacian",
        Method::Taubin => "taubin",
    };
    let op = recon::Smooth {
        method: name.into(),
        iterations: args.iterations,
        factor: args.factor,
        mu: (method == Method::Taubin).then(|| relic::mesh::smooth::taubin_mu(args.factor)),
        region: args.region.clone(),
        boundary_kept: !args.move_boundary,
        movable_vertices: movable as u64,
        moved_vertices: moved,
    };
    let msg =
        args.message.clone().unwrap_or_else(|| format!("smooth ({name}, {} iterations)", args.iterations));
    let id = record(env, repo, Operation::Smooth(op), &next, &msg)?;
    Ok((id, next))
}

/// Runs `relic remove-islands`.
pub fn remove_islands(env: &Env, args: IslandArgs) -> CliResult<ExitCode> {
    if args.min_triangles < 2 {
        return Err(CliError::usage(format!(
            "--min-triangles {}: every component has at least 1 triangle, so this removes nothing",
            args.min_triangles
        )));
    }
    let repo = env.repo()?;
    let (_, state) = head_state(&repo)?;
    let cur = current(&repo, &state)?;
    let (remesh, report) = recon::remove_islands(&cur, args.min_triangles);
    if report.components == 0 {
        env.note(format!(
            "nothing to remove: no component has fewer than {} triangles; nothing committed",
            args.min_triangles
        ));
        if env.json {
            env.print_json(&serde_json::Value::Null)?;
        }
        return Ok(ExitCode::SUCCESS);
    }
    if report.kept_components == 0 {
        return Err(CliError::usage(format!(
            "every component has fewer than {} triangles; that would remove the whole mesh",
            args.min_triangles
        )));
    }
    let next = push(&state, ReconKind::RemoveIslands, recon::write_remesh(repo.store(), &remesh)?);
    let op = recon::RemoveIslands {
        min_triangles: args.min_triangles,
        removed_components: report.components,
        removed_triangles: report.triangles,
        removed_vertices: report.vertices,
        kept_components: report.kept_components,
    };
    let msg = args.message.unwrap_or_else(|| {
        format!("remove {} islands of fewer than {} triangles", report.components, args.min_triangles)
    });
    let id = record(env, &repo, Operation::RemoveIslands(op), &next, &msg)?;
    if env.json {
        env.print_json(&relic::json::LogEntry::new(id, &repo.commit(&id)?))?;
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic reflect`.
pub fn reflect(env: &Env, args: ReflectArgs) -> CliResult<ExitCode> {
    let (normal, offset) = recon::parse_plane(&args.plane).map_err(CliError::usage)?;
    let repo = env.repo()?;
    let (_, state) = head_state(&repo)?;
    let data = ReconData::Reflect { normal, offset };
    // A reflection right after the same reflection takes it off the stack: bit-exact return.
    let cancels = matches!(state.recon.last(), Some(ReconStep { data: d, .. }) if *d == data);
    let next = if cancels {
        let mut n = state.clone();
        n.recon.pop();
        n
    } else {
        push(&state, ReconKind::Reflect, data)
    };
    let op = recon::Reflect { plane: args.plane.clone(), normal, offset, cancels_previous: cancels };
    let msg = args.message.unwrap_or_else(|| format!("reflect about {}", args.plane));
    let id = record(env, &repo, Operation::Reflect(op), &next, &msg)?;
    if env.json {
        env.print_json(&relic::json::LogEntry::new(id, &repo.commit(&id)?))?;
    }
    Ok(ExitCode::SUCCESS)
}
