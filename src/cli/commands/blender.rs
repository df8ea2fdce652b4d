//! `relic blender …`: the Blender bridge (import a .blend, export for Blender).

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use clap::{Subcommand, ValueEnum};
use relic::blender::{self, BridgeError};
use relic::repo::{Repo, RepoError};
use std::ffi::OsString;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Where a .blend's pose steps come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum StepsSource {
    /// The armature's legacy Pose Library (Blender ≤ 3.4): pose markers in frame order
    Poselib,
    /// The armature's action: one step per keyed frame
    Action,
    /// The scene's timeline markers, in frame order
    Markers,
    /// Only the current pose
    Current,
}

impl StepsSource {
    fn name(self) -> &'static str {
        match self {
            StepsSource::Poselib => "poselib",
            StepsSource::Action => "action",
            StepsSource::Markers => "markers",
            StepsSource::Current => "current",
        }
    }
}

/// `relic blender …`.
#[derive(Debug, Subcommand)]
pub enum BlenderCommand {
    /// Record a restoration made in Blender: mesh, armature, weights and one commit per step
    Import {
        /// The .blend file
        scene: PathBuf,
        /// The mesh object (default: the one the armature deforms)
        #[arg(long)]
        mesh: Option<String>,
        /// The armature object (default: the only one)
        #[arg(long)]
        armature: Option<String>,
        /// Where the steps come from (default: the first the file has, in this order)
        #[arg(long, value_enum)]
        steps: Option<StepsSource>,
        /// The Blender executable (else RELIC_BLENDER, else `blender` on PATH)
        #[arg(long, value_name = "PATH")]
        blender: Option<PathBuf>,
        /// Leave out the reconstruction result object of `relic blender open` (by default it is
        /// recorded on the last step, as `relic commit --mesh` would, when made at that pose)
        #[arg(long)]
        no_result: bool,
    },
    /// Write base.obj, rig.json, weights.json and steps.json in the Blender layout
    Export {
        /// The revision (default HEAD)
        rev: Option<String>,
        /// The folder to write into (created when missing)
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Write a .blend of a revision: mesh, armature posed as at REV, pose steps, result, colours
    Open {
        /// The revision (default HEAD)
        rev: Option<String>,
        /// The .blend to write
        #[arg(short, long, value_name = "SCENE.blend")]
        output: PathBuf,
        /// The Blender executable (else RELIC_BLENDER, else `blender` on PATH)
        #[arg(long, value_name = "PATH")]
        blender: Option<PathBuf>,
    },
    /// Write the Blender add-on (Blender 3.4 "Install add-on", 4.2+ "Install from Disk")
    Addon {
        /// The zip to write
        #[arg(short, long, value_name = "relic_addon.zip")]
        output: PathBuf,
    },
}

/// Finds Blender: `--blender`, then `RELIC_BLENDER`, then `blender` on `PATH`.
pub fn find_blender(given: Option<&Path>) -> CliResult<PathBuf> {
    let how = "install Blender (Debian/Ubuntu: `apt-get install blender`; other systems: the \
               download from the Blender Foundation), then put `blender` on PATH, set RELIC_BLENDER \
               or give --blender PATH";
    if let Some(p) = given {
        if p.is_file() {
            return Ok(p.to_path_buf());
        }
        return Err(CliError::usage(format!("--blender {}: no such file; {how}", p.display())));
    }
    if let Some(p) = std::env::var_os("RELIC_BLENDER").filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        if p.is_file() {
            return Ok(p);
        }
        return Err(CliError::usage(format!("RELIC_BLENDER={}: no such file; {how}", p.display())));
    }
    if let Some(path) = std::env::var_os("PATH") {
        for dir in std::env::split_paths(&path) {
            let p = dir.join(if cfg!(windows) { "blender.exe" } else { "blender" });
            if p.is_file() {
                return Ok(p);
            }
        }
    }
    Err(CliError::usage(format!("Blender was not found; {how}")))
}

fn bridge_err(e: BridgeError) -> CliError {
    match e {
        BridgeError::Input(m) => CliError::usage(m),
        // An external program failed (or could not be run): exit 1.
        BridgeError::Blender(m) => CliError::check(m),
        BridgeError::Repo(r) => CliError::from(r),
        BridgeError::Store(s) => CliError::from(s),
        other => CliError::internal(other.into()),
    }
}

/// A scratch folder that is removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new(parent: &Path, tag: &str) -> CliResult<Scratch> {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        let p = parent.join(format!("{tag}-{}-{nanos}", std::process::id()));
        std::fs::create_dir(&p)
            .map_err(|e| CliError::internal(anyhow::anyhow!("{}: cannot create: {e}", p.display())))?;
        Ok(Scratch(p))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn abs(env: &Env, p: &Path) -> PathBuf {
    if p.is_absolute() { p.to_path_buf() } else { env.cwd.join(p) }
}

/// Runs `relic blender …`.
pub fn run(env: &Env, cmd: BlenderCommand) -> CliResult<ExitCode> {
    match cmd {
        BlenderCommand::Import { scene, mesh, armature, steps, blender, no_result } => {
            import(env, &scene, mesh, armature, steps, blender.as_deref(), !no_result)
        }
        BlenderCommand::Export { rev, output } => export(env, rev.as_deref(), &output),
        BlenderCommand::Open { rev, output, blender } => {
            open(env, rev.as_deref(), &output, blender.as_deref())
        }
        BlenderCommand::Addon { output } => addon(env, &output),
    }
}

fn import(
    env: &Env,
    scene: &Path,
    mesh: Option<String>,
    armature: Option<String>,
    steps: Option<StepsSource>,
    exe: Option<&Path>,
    with_result: bool,
) -> CliResult<ExitCode> {
    let scene = abs(env, scene);
    let bytes = std::fs::read(&scene)
        .map_err(|e| CliError::usage(format!("{}: cannot read: {e}", scene.display())))?;
    if !bytes.starts_with(b"BLENDER")
        && !bytes.starts_with(&[0x1f, 0x8b])
        && !bytes.starts_with(&[0x28, 0xb5])
    {
        return Err(CliError::usage(format!("{}: not a .blend file", scene.display())));
    }
    let exe = find_blender(exe)?;
    let repo = match Repo::discover(&env.cwd) {
        Ok(r) => Some(r),
        Err(RepoError::NotARepository(_)) => None,
        Err(e) => return Err(e.into()),
    };
    let scratch_parent = match &repo {
        Some(r) => r.dot_dir().to_path_buf(),
        None => env.cwd.clone(),
    };
    let scratch = Scratch::new(&scratch_parent, ".relic-blender")?;
    let name = scene.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    env.note(format!("reading {} with {}", scene.display(), exe.display()));
    let args: Vec<OsString> = vec![
        scratch.0.clone().into_os_string(),
        mesh.unwrap_or_default().into(),
        armature.unwrap_or_default().into(),
        steps.map(|s| s.name()).unwrap_or_default().into(),
    ];
    let bar = crate::cli::progress::Bar::new(env.quiet || env.json);
    bar.phase("Blender reading the scene", || {
        blender::run_blender(&exe, Some(&scene), &scratch.0, "extract.py", blender::EXTRACT_SCRIPT, &args)
    })
    .map_err(bridge_err)?;
    let plan = bar
        .phase("checking", || blender::import::plan(&scratch.0, &name, &bytes, with_result))
        .map_err(bridge_err)?;
    let r = &plan.report;
    env.note(format!("found ({}): {}", r.blender_version, r.found));
    env.note(format!(
        "mesh {:?}: {} vertices, {} polygons ({} triangles); {} vertex groups, {} vertices weighted",
        r.mesh,
        r.vertices,
        r.polygons,
        plan.mesh.triangle_count(),
        r.vertex_groups.len(),
        r.vertices_in_any_group
    ));
    env.note(format!("armature {:?}: {} bones ({})", r.armature, r.bones.len(), r.bones.join(", ")));
    env.note(format!(
        "steps: {} from {} (the file has: {})",
        plan.steps.len(),
        r.steps_source,
        r.steps_available.join(", ")
    ));
    for w in &r.ignored {
        let _ = writeln!(std::io::stderr(), "warning: ignored {w}");
    }
    for w in r.warnings.iter().chain(&plan.warnings) {
        let _ = writeln!(std::io::stderr(), "warning: {w}");
    }
    let ctx = env.context()?;
    let done = plan.record(repo, &env.cwd, &ctx).map_err(bridge_err)?;
    drop(scratch);
    for n in &done.notes {
        env.note(n);
    }
    for w in &done.warnings {
        let _ = writeln!(std::io::stderr(), "warning: {w}");
    }
    let (repo, ids) = (done.repo, done.ids);
    if let Some(why) = done.nothing {
        env.note(why);
        if env.json {
            env.print_json(&Vec::<relic::json::LogEntry>::new())?;
        }
        return Ok(ExitCode::SUCCESS);
    }
    if env.json {
        let entries: Vec<_> = ids
            .iter()
            .map(|id| repo.commit(id).map(|c| relic::json::LogEntry::new(*id, &c)))
            .collect::<Result<_, _>>()?;
        env.print_json(&entries)?;
    } else {
        for id in &ids {
            let c = repo.commit(id)?;
            out!("{} {}  {}", id.0.short(12), c.message, c.result);
        }
    }
    env.note(format!("{} commit(s) recorded in {}", ids.len(), repo.root().display()));
    Ok(ExitCode::SUCCESS)
}

fn export(env: &Env, rev: Option<&str>, output: &Path) -> CliResult<ExitCode> {
    let dir = env.output_dir(output, "-o")?;
    let repo = env.repo()?;
    let id = repo.resolve(rev.unwrap_or("HEAD"))?;
    let ex = blender::export::export(repo.store(), id).map_err(bridge_err)?;
    if dir.exists() && !dir.is_dir() {
        return Err(CliError::usage(format!("-o {}: not a folder", dir.display())));
    }
    std::fs::create_dir_all(&dir)
        .map_err(|e| CliError::input(anyhow::anyhow!("{}: cannot create: {e}", dir.display())))?;
    for (name, bytes) in &ex.files {
        let p = dir.join(name);
        env.write_output(&p, |w| w.write_all(bytes))?;
        if !env.json {
            out!("{}", p.display());
        }
    }
    env.note(format!("{} pose step(s), {} rig(s) written to {}", ex.steps, ex.rigs, dir.display()));
    if ex.recon_steps > 0 {
        let _ = writeln!(
            std::io::stderr(),
            "warning: {} reconstruction step(s) are not in these files (they hold poses); `relic export` writes the result",
            ex.recon_steps
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn open(env: &Env, rev: Option<&str>, output: &Path, exe: Option<&Path>) -> CliResult<ExitCode> {
    let out = env.output_file(output, "-o")?;
    let repo = env.repo()?;
    let id = repo.resolve(rev.unwrap_or("HEAD"))?;
    blender::check_scene_output(&out).map_err(bridge_err)?;
    let inputs = blender::export::open_inputs(repo.store(), id).map_err(bridge_err)?;
    let exe = find_blender(exe)?;
    for w in &inputs.warnings {
        let _ = writeln!(std::io::stderr(), "warning: {w}");
    }
    let scratch = Scratch::new(repo.dot_dir(), "blender-open")?;
    env.note(format!("building {} with {}", out.display(), exe.display()));
    blender::open_scene(&exe, &inputs, &scratch.0, &out).map_err(bridge_err)?;
    drop(scratch);
    if !env.json {
        out!("{}", out.display());
    }
    env.note(format!(
        "{} vertices, {} pose step(s) keyed{}{}",
        inputs.vertices,
        inputs.steps,
        if inputs.recon_steps > 0 {
            format!(
                ", the result of {} reconstruction step(s) as {:?} ({} vertices)",
                inputs.recon_steps,
                format!("{}_result", blender::export::OPEN_MESH),
                inputs.result_vertices
            )
        } else {
            String::new()
        },
        if inputs.other_rig_steps > 0 {
            format!("; {} step(s) with another armature left out", inputs.other_rig_steps)
        } else {
            String::new()
        }
    ));
    Ok(ExitCode::SUCCESS)
}

fn addon(env: &Env, output: &Path) -> CliResult<ExitCode> {
    let out = env.output_file(output, "-o")?;
    let zip = blender::addon::zip();
    env.write_output(&out, |w| w.write_all(&zip))?;
    if !env.json {
        out!("{}", out.display());
    }
    env.note(format!(
        "the relic add-on ({} bytes): Blender 3.4 Preferences > Add-ons > Install; Blender 4.2+ \
         Get Extensions > Install from Disk; then the 3D viewport's sidebar tab \"relic\"",
        zip.len()
    ));
    Ok(ExitCode::SUCCESS)
}
