//! `relic rig …`, `relic weights …`, `relic pose …`, `relic axes`: recording retrodeformation.

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use clap::{Args, Subcommand, ValueEnum};
use relic::ops::Operation;
use relic::ops::import::{self, SourceFile};
use relic::ops::retro::{self, PoseRequest, RigAdd, RigSubdivide, Space, StepError};
use relic::repo::Repo;
use relic::rig::formats::{self, SegmentFile};
use relic::store::{self, CommitId, State};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// File formats of rigs, weights and poses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FileFormat {
    /// relic's own JSON (schema/)
    Relic,
    /// The files a Blender export writes (rig.json, weights.json, steps.json)
    Blender,
}

impl From<FileFormat> for import::Format {
    fn from(f: FileFormat) -> Self {
        match f {
            FileFormat::Relic => import::Format::Relic,
            FileFormat::Blender => import::Format::Blender,
        }
    }
}

/// `relic rig …`.
#[derive(Debug, Subcommand)]
pub enum RigCommand {
    /// Set the armature from a file (pose channels of segments whose names stay are kept)
    Import {
        /// The rig file
        file: PathBuf,
        /// Its format
        #[arg(long, value_enum, default_value = "relic")]
        format: FileFormat,
        /// Record it even when no vertex would be weighted to any segment (the mesh goes back
        /// to rest and no pose moves it); without this that is refused
        #[arg(long)]
        allow_unweighted: bool,
        /// Commit message
        #[arg(short, long)]
        message: Option<String>,
    },
    /// Add a segment to the armature
    Add(RigAddArgs),
    /// Show the segments (head, tail, roll, parent, flags) and their pose channels
    Show {
        /// The revision (default HEAD)
        rev: Option<String>,
    },
    /// Write the armature as a relic rig file (schema/rig.schema.json)
    Export {
        /// The revision (default HEAD)
        rev: Option<String>,
        /// The file to write
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Plastic step: split a segment, revise its weights near the new joint(s); the mesh stays put
    Subdivide {
        /// The segment
        segment: String,
        /// Number of parts
        #[arg(long, default_value_t = 2)]
        parts: usize,
        /// Width of the blended weight zone around each new joint (mm)
        #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
        blend: f64,
        /// Commit message
        #[arg(short, long)]
        message: Option<String>,
    },
}

/// Arguments of `relic rig add`.
#[derive(Debug, Args)]
pub struct RigAddArgs {
    /// Name of the new segment
    pub segment: String,
    /// Head X,Y,Z (mm, armature space)
    #[arg(long, allow_hyphen_values = true)]
    pub head: String,
    /// Tail X,Y,Z (mm, armature space)
    #[arg(long, allow_hyphen_values = true)]
    pub tail: String,
    /// Parent segment
    #[arg(long)]
    pub parent: Option<String>,
    /// Attach the head to the parent's tail
    #[arg(long, requires = "parent")]
    pub connect: bool,
    /// Roll about the segment's axis (degrees)
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub roll: f32,
    /// The segment does not deform the mesh
    #[arg(long)]
    pub no_deform: bool,
    /// Record it even when no vertex would be weighted to any segment (the weights name none of
    /// the rig's deforming segments); without this that is refused
    #[arg(long)]
    pub allow_unweighted: bool,
    /// Commit message
    #[arg(short, long)]
    pub message: Option<String>,
}

/// `relic weights …`.
#[derive(Debug, Subcommand)]
pub enum WeightsCommand {
    /// Set the vertex weights from a file
    Import {
        /// The weights file
        file: PathBuf,
        /// Its format
        #[arg(long, value_enum, default_value = "relic")]
        format: FileFormat,
        /// Record it even when no vertex would be weighted to any segment (the mesh goes back
        /// to rest and no pose moves it); without this that is refused
        #[arg(long)]
        allow_unweighted: bool,
        /// Commit message
        #[arg(short, long)]
        message: Option<String>,
    },
    /// Weigh each fragment (connected component) to its segment, blending across fracture zones
    Auto {
        /// Width (mm) of the blend band between segments sharing a fragment, across the plane that
        /// parts them (at a joint, along the chain): weights go 1 → 0 over it
        #[arg(long, default_value_t = 2.0, allow_hyphen_values = true)]
        blend: f64,
        /// Commit message
        #[arg(short, long)]
        message: Option<String>,
    },
}

/// `relic pose …`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct PoseArgs {
    #[command(subcommand)]
    pub import: Option<PoseSub>,
    /// The segment to move
    pub segment: Option<String>,
    /// Translate by X,Y,Z (mm, in the frame of --space: the segment's local axes unless given)
    #[arg(long, allow_hyphen_values = true)]
    pub translate: Option<String>,
    /// Rotate by DEG degrees about AXIS: X, -Y or 0,0.3,1 in the frame of --space (local unless
    /// given), or a named anatomical axis (dorsal, lateral, … with `relic axes`)
    #[arg(long, value_name = "AXIS:DEG", allow_hyphen_values = true)]
    pub rotate: Option<String>,
    /// Rotate by the quaternion W,X,Y,Z
    #[arg(long, value_name = "W,X,Y,Z", allow_hyphen_values = true)]
    pub quat: Option<String>,
    /// Scale by S or SX,SY,SZ
    #[arg(long, allow_hyphen_values = true)]
    pub scale: Option<String>,
    /// The frame of --translate and of a vector --rotate axis [default: local]. A named axis is
    /// anatomical; it is never taken as a reason to read --translate in another frame
    #[arg(long, value_enum)]
    pub space: Option<SpaceArg>,
    /// Commit message
    #[arg(short, long)]
    pub message: Option<String>,
}

/// `relic pose import`.
#[derive(Debug, Subcommand)]
pub enum PoseSub {
    /// Record every step of a pose file as a commit
    Import {
        /// The pose file (relic) or steps.json (blender)
        file: PathBuf,
        /// Its format
        #[arg(long, value_enum, default_value = "relic")]
        format: FileFormat,
        /// Record a rig or weights file the steps name even when no vertex would be weighted to
        /// any segment; without this that is refused
        #[arg(long)]
        allow_unweighted: bool,
    },
}

/// Frames for `--space`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SpaceArg {
    /// The segment's own channel axes
    Local,
    /// The armature's axes
    Armature,
    /// x anterior, y dorsal, z lateral (set by `relic axes`)
    Anatomical,
}

/// Arguments of `relic axes`.
#[derive(Debug, Args)]
pub struct AxesArgs {
    /// The armature axis pointing anteriorly (+X, -X, +Y, -Y, +Z, -Z)
    #[arg(long, allow_hyphen_values = true)]
    pub anterior: String,
    /// The armature axis pointing dorsally
    #[arg(long, allow_hyphen_values = true)]
    pub dorsal: String,
    /// The armature axis pointing laterally (default: anterior × dorsal)
    #[arg(long, allow_hyphen_values = true)]
    pub lateral: Option<String>,
    /// Commit message
    #[arg(short, long)]
    pub message: Option<String>,
}

pub fn step_err(e: StepError) -> CliError {
    match e {
        StepError::Store(s) => CliError::from(s),
        other => CliError::input(other.into()),
    }
}

pub fn head_state(repo: &Repo) -> CliResult<(CommitId, State)> {
    let head = repo.head()?.commit();
    let c = repo.commit(&head)?;
    Ok((head, store::read_state(repo.store(), &c.state)?))
}

/// Records a commit on HEAD and prints it.
pub fn record(env: &Env, repo: &Repo, op: Operation, state: &State, message: &str) -> CliResult<CommitId> {
    super::history::refuse_during_merge(repo)?;
    let id = repo.record(op, state, message, &env.context()?).map_err(|e| match e {
        e @ (relic::repo::RepoError::Mesh(_)
        | relic::repo::RepoError::Store(relic::store::StoreError::Invalid { .. })) => CliError::input(
            anyhow::anyhow!("{message}: the step gives an invalid result ({e}); nothing was recorded"),
        ),
        other => CliError::from(other),
    })?;
    let c = repo.commit(&id)?;
    if !env.json {
        out!("{} {}", id.0.short(12), c.op.summary());
    }
    Ok(id)
}

pub fn print_json_commit(env: &Env, repo: &Repo, ids: &[CommitId]) -> CliResult<()> {
    if env.json {
        let entries: Vec<_> = ids
            .iter()
            .map(|id| repo.commit(id).map(|c| relic::json::LogEntry::new(*id, &c)))
            .collect::<Result<_, _>>()?;
        env.print_json(&entries)?;
    }
    Ok(())
}

/// Imports a rig file and records it; a rig that leaves every vertex unweighted is refused.
pub fn import_rig(
    env: &Env,
    repo: &Repo,
    state: &State,
    file: &Path,
    format: FileFormat,
    message: Option<String>,
) -> CliResult<(CommitId, State)> {
    import_rig_checked(env, repo, state, file, format, message, false)
}

fn import_rig_checked(
    env: &Env,
    repo: &Repo,
    state: &State,
    file: &Path,
    format: FileFormat,
    message: Option<String>,
    allow_unweighted: bool,
) -> CliResult<(CommitId, State)> {
    let p =
        import::plan_rig(repo.store(), state, &SourceFile::read(&env.path(file))?, format.into(), message)?;
    refuse_unweighted(repo, &p.state, allow_unweighted, &file.display().to_string())?;
    let id = record(env, repo, p.op, &p.state, &p.message)?;
    warn_all(&p.warnings);
    Ok((id, p.state))
}

/// Refuses (exit 2, nothing recorded) a step leading to `next` that leaves every vertex
/// unweighted, unless `allow`; `what` names the file or step.
fn refuse_unweighted(repo: &Repo, next: &State, allow: bool, what: &str) -> CliResult<()> {
    relic::rig::agreement::check_step(repo.store(), next, allow).map_err(|e| match e {
        StepError::Store(s) => CliError::from(s),
        other => CliError::input(anyhow::anyhow!(
            "{what}: {other}; nothing was recorded (give --allow-unweighted to record it anyway)"
        )),
    })
}

/// Prints the warning when the rig and weights of `next` disagree.
fn warn_agreement(repo: &Repo, next: &State) -> CliResult<()> {
    warn_all(relic::rig::agreement::warning(repo.store(), next)?.as_slice());
    Ok(())
}

fn import_weights(
    env: &Env,
    repo: &Repo,
    state: &State,
    file: &Path,
    format: FileFormat,
    message: Option<String>,
    allow_unweighted: bool,
) -> CliResult<(CommitId, State)> {
    let p = import::plan_weights(
        repo.store(),
        state,
        &SourceFile::read(&env.path(file))?,
        format.into(),
        message,
    )?;
    refuse_unweighted(repo, &p.state, allow_unweighted, &file.display().to_string())?;
    let id = record(env, repo, p.op, &p.state, &p.message)?;
    warn_all(&p.warnings);
    Ok((id, p.state))
}

/// Prints each warning on stderr (also under `-q`: they are about the user's data).
fn warn_all(warnings: &[String]) {
    for w in warnings {
        let _ = std::io::Write::write_fmt(&mut std::io::stderr(), format_args!("warning: {w}\n"));
    }
}

fn parse_vec<const N: usize>(s: &str, what: &str) -> CliResult<[f64; N]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(CliError::usage(format!("{what} {s:?}: expected {N} comma-separated numbers")));
    }
    let mut out = [0f64; N];
    for (o, p) in out.iter_mut().zip(parts) {
        *o = p
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| CliError::usage(format!("{what} {s:?}: {p:?} is not a finite number")))?;
        // Poses, rigs and axes are stored in 32-bit floats.
        if !(*o as f32).is_finite() {
            return Err(CliError::usage(format!(
                "{what} {s:?}: {p} is beyond the 32-bit float range (±3.4e38) poses are stored in"
            )));
        }
    }
    Ok(out)
}

/// Reads the armature of a revision; a revision without one is exit 2.
fn armature_at(repo: &Repo, rev: Option<&str>) -> CliResult<(CommitId, State, retro::Armature)> {
    let id = repo.resolve(rev.unwrap_or("HEAD"))?;
    let state = store::read_state(repo.store(), &repo.commit(&id)?.state)?;
    let a = retro::armature(repo.store(), &state).map_err(step_err)?.ok_or_else(|| {
        CliError::usage(format!(
            "{}: no armature at this commit; `relic rig import` or `relic rig add` first",
            rev.unwrap_or("HEAD")
        ))
    })?;
    Ok((id, state, a))
}

fn rig_show(env: &Env, repo: &Repo, rev: Option<&str>) -> CliResult<ExitCode> {
    let (id, _, a) = armature_at(repo, rev)?;
    let file = formats::write_rig(&a.rig);
    let out = relic::json::RigShowOutput {
        commit: id,
        segments: a
            .rig
            .segments
            .iter()
            .zip(&file.segments)
            .zip(&a.pose.channels)
            .map(|((s, f), c)| relic::json::RigSegmentOutput {
                name: s.name.clone(),
                head: s.head,
                tail: s.tail,
                roll_deg: f.roll_deg,
                roll: s.roll,
                parent: s.parent.clone(),
                connect: s.connect,
                inherit_rotation: s.inherit_rotation,
                inherit_scale: s.inherit_scale.into(),
                local_location: s.local_location,
                deform: s.deform,
                channel: c.into(),
            })
            .collect(),
        armature_matrix: relic::rig::math::m4_to_rows(&a.rig.armature_world),
        mesh_matrix: relic::rig::math::m4_to_rows(&a.rig.mesh_world),
        source: a.source.as_ref().map(|s| s.file.clone()),
    };
    if env.json {
        env.print_json(&out)?;
        return Ok(ExitCode::SUCCESS);
    }
    out!("commit {}", id.0.short(12));
    if let Some(s) = &out.source {
        out!("imported from {s}");
    }
    out!("{} segment(s):", out.segments.len());
    let v = |p: [f32; 3]| format!("{:.3},{:.3},{:.3}", p[0], p[1], p[2]);
    // Angles in the bounded form `relic show` prints them in (relic refuses any beyond 1e9°).
    let deg = |radians: f32| relic::history::describe::degrees(f64::from(radians).to_degrees());
    for s in &out.segments {
        let mut flags = Vec::new();
        if s.connect {
            flags.push("connected".to_string());
        }
        if !s.inherit_rotation {
            flags.push("no inherited rotation".into());
        }
        if s.inherit_scale != relic::json::op::InheritScale::Full {
            flags.push(format!("inherit scale {:?}", s.inherit_scale));
        }
        if !s.local_location {
            flags.push("armature-space location".into());
        }
        if !s.deform {
            flags.push("no deform".into());
        }
        out!(
            "  {}  head {}  tail {}  roll {}°{}{}",
            s.name,
            v(s.head),
            v(s.tail),
            deg(s.roll),
            s.parent.as_ref().map(|p| format!("  parent {p}")).unwrap_or_default(),
            if flags.is_empty() { String::new() } else { format!("  ({})", flags.join(", ")) }
        );
        let c = &s.channel;
        let rot = match c.rotation_mode {
            relic::json::op::RotationMode::Quaternion => format!(
                "quaternion {:.6},{:.6},{:.6},{:.6}",
                c.quaternion[0], c.quaternion[1], c.quaternion[2], c.quaternion[3]
            ),
            relic::json::op::RotationMode::AxisAngle => format!(
                "axis-angle {}° about {:.4},{:.4},{:.4}",
                deg(c.axis_angle[0]),
                c.axis_angle[1],
                c.axis_angle[2],
                c.axis_angle[3]
            ),
            m => format!("euler {:?} {}°,{}°,{}°", m, deg(c.euler[0]), deg(c.euler[1]), deg(c.euler[2])),
        };
        out!("      location {}  {}  scale {}", v(c.location), rot, v(c.scale));
    }
    Ok(ExitCode::SUCCESS)
}

fn rig_export(env: &Env, repo: &Repo, rev: Option<&str>, output: &Path) -> CliResult<ExitCode> {
    let path = env.output_file(output, "-o")?;
    let (_, _, a) = armature_at(repo, rev)?;
    let file = formats::write_rig(&a.rig);
    let mut text = serde_json::to_vec_pretty(&file).map_err(|e| CliError::internal(e.into()))?;
    text.push(b'\n');
    env.write_output(&path, |w| w.write_all(&text))?;
    env.note(format!(
        "wrote {} ({})",
        path.display(),
        relic::ops::plural(file.segments.len() as u64, "segment")
    ));
    Ok(ExitCode::SUCCESS)
}

/// Arguments of `relic fragments`.
#[derive(Debug, Args)]
pub struct FragmentsArgs {
    /// The revision (default HEAD)
    pub rev: Option<String>,
}

/// Runs `relic fragments`.
pub fn fragments(env: &Env, args: FragmentsArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let id = repo.resolve(args.rev.as_deref().unwrap_or("HEAD"))?;
    let state = store::read_state(repo.store(), &repo.commit(&id)?.state)?;
    let base = store::read_mesh(repo.store(), &state.base)?;
    let arm = retro::armature(repo.store(), &state).map_err(step_err)?;
    let weights = match state.weights {
        Some(w) => Some(store::read_weights(repo.store(), &w)?.0),
        None => None,
    };
    let list = relic::rig::fragments::fragments(&base, arm.as_ref().map(|a| &a.rig), weights.as_ref());
    if env.json {
        env.print_json(&relic::json::FragmentsOutput { commit: id, fragments: list })?;
        return Ok(ExitCode::SUCCESS);
    }
    out!("{} fragment(s) in the delineated mesh of {}:", list.len(), id.0.short(12));
    for f in &list {
        out!(
            "  {:>3}  {} vertices, {} triangles  centroid {:.3},{:.3},{:.3}  bbox {:.3},{:.3},{:.3} .. {:.3},{:.3},{:.3}{}",
            f.index,
            f.vertices,
            f.triangles,
            f.centroid[0],
            f.centroid[1],
            f.centroid[2],
            f.bbox[0][0],
            f.bbox[0][1],
            f.bbox[0][2],
            f.bbox[1][0],
            f.bbox[1][1],
            f.bbox[1][2],
            match (&f.segment, f.segment_share) {
                (Some(s), Some(x)) => format!("  segment {s} ({:.0}%)", x * 100.0),
                _ => String::new(),
            }
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic rig …`.
pub fn rig(env: &Env, cmd: RigCommand) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let id = match cmd {
        RigCommand::Show { rev } => return rig_show(env, &repo, rev.as_deref()),
        RigCommand::Export { rev, output } => return rig_export(env, &repo, rev.as_deref(), &output),
        RigCommand::Import { file, format, allow_unweighted, message } => {
            let (_, state) = head_state(&repo)?;
            import_rig_checked(env, &repo, &state, &file, format, message, allow_unweighted)?.0
        }
        RigCommand::Add(a) => {
            let (_, state) = head_state(&repo)?;
            let head = parse_vec::<3>(&a.head, "--head")?.map(|x| x as f32);
            let tail = parse_vec::<3>(&a.tail, "--tail")?.map(|x| x as f32);
            relic::rig::pose::check_degrees_f32("--roll", a.roll)
                .map_err(|e| CliError::usage(e.to_string()))?;
            let file = SegmentFile {
                name: a.segment.clone(),
                head,
                tail,
                roll_deg: a.roll,
                parent: a.parent.clone(),
                connect: a.connect,
                inherit_rotation: true,
                inherit_scale: Default::default(),
                local_location: true,
                deform: !a.no_deform,
            };
            let seg = relic::rig::Segment {
                name: file.name.clone(),
                head,
                tail,
                roll: formats::radians(a.roll),
                parent: file.parent.clone(),
                connect: file.connect,
                inherit_rotation: true,
                inherit_scale: Default::default(),
                local_location: true,
                deform: file.deform,
            };
            let next = retro::add_segment(repo.store(), &state, seg).map_err(step_err)?;
            refuse_unweighted(&repo, &next, a.allow_unweighted, &format!("rig add {}", a.segment))?;
            let msg = a.message.unwrap_or_else(|| format!("rig add {}", a.segment));
            let id = record(env, &repo, Operation::RigAdd(RigAdd { segment: file.into() }), &next, &msg)?;
            warn_agreement(&repo, &next)?;
            id
        }
        RigCommand::Subdivide { segment, parts, blend, message } => {
            if !(2..=64).contains(&parts) {
                return Err(CliError::usage(format!("--parts {parts}: give 2 to 64 parts")));
            }
            let (_, state) = head_state(&repo)?;
            let (next, names) =
                retro::subdivide(repo.store(), &state, &segment, parts, blend).map_err(step_err)?;
            let op = Operation::RigSubdivide(RigSubdivide {
                segment: segment.clone(),
                parts: parts as u32,
                blend_mm: blend,
                new_segments: names,
            });
            let msg = message.unwrap_or_else(|| format!("subdivide {segment} into {parts}"));
            let id = record(env, &repo, op, &next, &msg)?;
            warn_agreement(&repo, &next)?;
            id
        }
    };
    print_json_commit(env, &repo, &[id])?;
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic weights …`.
pub fn weights(env: &Env, cmd: WeightsCommand) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let (_, state) = head_state(&repo)?;
    let id = match cmd {
        WeightsCommand::Import { file, format, allow_unweighted, message } => {
            import_weights(env, &repo, &state, &file, format, message, allow_unweighted)?.0
        }
        WeightsCommand::Auto { blend, message } => {
            let (next, op) = retro::auto_weights(repo.store(), &state, blend).map_err(step_err)?;
            let msg = message.unwrap_or_else(|| format!("automatic weights (blend {blend} mm)"));
            let id = record(env, &repo, Operation::WeightsAuto(op), &next, &msg)?;
            warn_agreement(&repo, &next)?;
            id
        }
    };
    print_json_commit(env, &repo, &[id])?;
    Ok(ExitCode::SUCCESS)
}

/// Parses `--rotate AXIS:DEG`: returns the axis as given, its vector and the space it implies.
fn parse_rotate(s: &str) -> CliResult<(String, [f64; 3], f64, Option<Space>)> {
    let (axis, deg) = s.rsplit_once(':').ok_or_else(|| {
        CliError::usage(format!("--rotate {s:?}: expected AXIS:DEG, e.g. Z:8.2 or 0,0.3,1:-5"))
    })?;
    let deg: f64 = deg
        .trim()
        .parse()
        .ok()
        .filter(|d: &f64| d.is_finite())
        .ok_or_else(|| CliError::usage(format!("--rotate {s:?}: {deg:?} is not an angle in degrees")))?;
    relic::rig::pose::check_degrees(&format!("--rotate {s}"), deg)
        .map_err(|e| CliError::usage(e.to_string()))?;
    let anatomical = match axis.trim().to_ascii_lowercase().as_str() {
        "anterior" => Some([1.0, 0.0, 0.0]),
        "posterior" => Some([-1.0, 0.0, 0.0]),
        "dorsal" => Some([0.0, 1.0, 0.0]),
        "ventral" => Some([0.0, -1.0, 0.0]),
        "lateral" => Some([0.0, 0.0, 1.0]),
        "medial" => Some([0.0, 0.0, -1.0]),
        _ => None,
    };
    if let Some(v) = anatomical {
        return Ok((axis.trim().to_string(), v, deg, Some(Space::Anatomical)));
    }
    if let Some(v) = retro::parse_axis(axis.trim()) {
        return Ok((axis.trim().to_string(), v.map(f64::from), deg, None));
    }
    if !axis.contains(',') {
        return Err(CliError::usage(format!(
            "--rotate {s:?}: {:?} is not an axis; give X, Y, Z (or -X, -Y, -Z), anterior, posterior, dorsal, \
             ventral, lateral, medial, or a vector X,Y,Z",
            axis.trim()
        )));
    }
    let v = parse_vec::<3>(axis, "--rotate axis")?;
    Ok((axis.trim().to_string(), v, deg, None))
}

/// Runs `relic pose`.
pub fn pose(env: &Env, args: PoseArgs) -> CliResult<ExitCode> {
    if let Some(PoseSub::Import { file, format, allow_unweighted }) = args.import {
        return pose_import(env, &file, format, allow_unweighted);
    }
    let segment = args
        .segment
        .ok_or_else(|| CliError::usage("relic pose needs a SEGMENT (or `relic pose import FILE`)"))?;
    if args.translate.is_none() && args.rotate.is_none() && args.quat.is_none() && args.scale.is_none() {
        return Err(CliError::usage("relic pose needs --translate, --rotate, --quat or --scale"));
    }
    let repo = env.repo()?;
    let (parent, state) = head_state(&repo)?;
    let mut space = args.space.map(|s| match s {
        SpaceArg::Local => Space::Local,
        SpaceArg::Armature => Space::Armature,
        SpaceArg::Anatomical => Space::Anatomical,
    });
    let rotate = args.rotate.as_deref().map(parse_rotate).transpose()?;
    if let Some((ref given, _, _, Some(implied))) = rotate {
        match space {
            None if args.translate.is_some() => {
                return Err(CliError::usage(format!(
                    "--rotate {given} names an anatomical axis, but --translate would be read in \
                     the segment's local axes (the default --space); give --space anatomical to read \
                     both in the anatomical frame, or make the translation a separate step"
                )));
            }
            None => space = Some(implied),
            Some(s) if s != implied => {
                return Err(CliError::usage(format!(
                    "--rotate {given}: an anatomical axis needs --space anatomical"
                )));
            }
            _ => {}
        }
    }
    let scale = match args.scale.as_deref() {
        None => None,
        Some(s) if !s.contains(',') => {
            let v: f64 = s
                .trim()
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| CliError::usage(format!("--scale {s:?} is not a number")))?;
            Some([v; 3])
        }
        Some(s) => Some(parse_vec::<3>(s, "--scale")?),
    };
    let req = PoseRequest {
        segment: segment.clone(),
        space: space.unwrap_or(Space::Local),
        translate: args.translate.as_deref().map(|t| parse_vec::<3>(t, "--translate")).transpose()?,
        rotate: rotate.map(|(g, v, d, _)| (g, v, d)),
        quaternion: args.quat.as_deref().map(|q| parse_vec::<4>(q, "--quat")).transpose()?,
        scale,
    };
    let change = retro::pose_change(repo.store(), &state, &req).map_err(step_err)?;
    let (next, _) =
        retro::set_channels(repo.store(), &state, std::slice::from_ref(&change.channel)).map_err(step_err)?;
    let effect = relic::rig::agreement::pose_effect(repo.store(), &state, &next, None)?;
    if effect == relic::rig::agreement::PoseEffect::Unchanged {
        super::history::refuse_during_merge(&repo)?;
        env.note(format!(
            "nothing to record: {} leaves the pose as it is; nothing committed",
            change.describe()
        ));
        print_json_commit(env, &repo, &[])?;
        return Ok(ExitCode::SUCCESS);
    }
    let msg = args.message.unwrap_or_else(|| change.describe());
    let id = record(env, &repo, Operation::Pose(retro::PoseStep { changes: vec![change] }), &next, &msg)?;
    let same_result = repo.commit(&id)?.result == repo.commit(&parent)?.result;
    let effect = relic::rig::agreement::pose_effect(repo.store(), &state, &next, Some(same_result))?;
    warn_all(effect.warning().as_slice());
    print_json_commit(env, &repo, &[id])?;
    Ok(ExitCode::SUCCESS)
}

fn pose_import(env: &Env, file: &Path, format: FileFormat, allow_unweighted: bool) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let file = SourceFile::read(&env.path(file))?;
    super::history::refuse_during_merge(&repo)?;
    let (_, state) = head_state(&repo)?;
    let plans = import::plan_pose_import(repo.store(), &state, &file, format.into())?;
    for p in plans.iter().filter(|p| matches!(p.op, Operation::RigImport(_) | Operation::WeightsImport(_))) {
        let what = format!("{}: {}", file.path.display(), p.label);
        refuse_unweighted(&repo, &p.state, allow_unweighted, &what)?;
    }
    let warnings: Vec<String> = plans.iter().flat_map(|p| p.warnings.iter().cloned()).collect();
    let ids = import::record_planned(&repo, &env.context()?, &file.path, plans)?;
    warn_all(&warnings);
    if !env.json {
        for id in &ids {
            out!("{} {}", id.0.short(12), repo.commit(id)?.op.summary());
        }
    }
    print_json_commit(env, &repo, &ids)?;
    env.note(format!(
        "{} recorded from {}",
        relic::ops::plural(ids.len() as u64, "commit"),
        file.path.display()
    ));
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic axes`.
pub fn axes(env: &Env, args: AxesArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let (_, state) = head_state(&repo)?;
    let op = retro::make_axes(&args.anterior, &args.dorsal, args.lateral.as_deref())
        .map_err(|e| CliError::usage(e.to_string()))?;
    let next = State { axes: Some(op.axes), ..state };
    let msg = args.message.unwrap_or_else(|| {
        format!("anatomical axes: anterior {}, dorsal {}, lateral {}", op.anterior, op.dorsal, op.lateral)
    });
    let id = record(env, &repo, Operation::Axes(op), &next, &msg)?;
    print_json_commit(env, &repo, &[id])?;
    Ok(ExitCode::SUCCESS)
}
