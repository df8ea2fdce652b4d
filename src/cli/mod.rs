//! The `relic` command line: argument parsing, the environment, output and exit codes.
//!
//! **Boundary:** this is the only module that knows clap, the terminal, environment variables
//! and the process. Handlers turn validated arguments into library calls.

/// Writes a line of data on stdout, its control characters shown as escapes ([`printable`]); a
/// failed write (a closed pipe) ends the command through `?`.
macro_rules! out {
    () => {{
        use std::io::Write as _;
        writeln!(std::io::stdout())?;
    }};
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let line = format!($($t)*);
        writeln!(std::io::stdout(), "{}", crate::cli::printable(&line))?;
    }};
}

/// `text` with every control character but newline and tab shown as its escape (`\u{1b}`,
/// `\r`): a message, author or name from a history (perhaps a remote's) cannot drive the
/// terminal it is printed on, clear it or overwrite a line.
pub fn printable(text: &str) -> std::borrow::Cow<'_, str> {
    if !text.chars().any(|c| c.is_control() && c != '\n' && c != '\t') {
        return std::borrow::Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        if c.is_control() && c != '\n' && c != '\t' {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    std::borrow::Cow::Owned(out)
}

mod commands;
mod error;
mod progress;

use clap::{Parser, Subcommand};
use error::{CliError, CliResult};
use relic::repo::{CommandContext, Repo};
use relic::store::{Signature, Timestamp};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// relic: a version-controlled restoration history store for digital fossil restoration.
#[derive(Debug, Parser)]
#[command(name = "relic", version, about, long_about = None, max_term_width = 100)]
struct Cli {
    /// Run as if relic was started in DIR
    #[arg(short = 'C', global = true, value_name = "DIR")]
    chdir: Option<PathBuf>,
    /// Write data as JSON (see schema/)
    #[arg(long, global = true)]
    json: bool,
    /// Print only data and errors
    #[arg(short, long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Create a repository here and import the delineated mesh as its first commit
    Init(commands::init::InitArgs),
    /// Show the branch, HEAD and a summary of the state
    Status,
    /// List commits, newest first
    Log(commands::inspect::LogArgs),
    /// Show a commit: its step, measurements, result hash and mesh statistics
    Show(commands::inspect::ShowArgs),
    /// Print the full commit id of a revision
    RevParse(commands::inspect::RevParseArgs),
    /// Write a commit's result mesh to an STL, PLY or OBJ file
    Export(commands::export::ExportArgs),
    /// Print the canonical result hash of a mesh file
    Hash(commands::export::HashArgs),
    /// Re-evaluate commits and compare with their recorded result hashes
    Verify(commands::check::VerifyArgs),
    /// Check every object's hash, every reference and every ref
    Fsck(commands::check::FsckArgs),
    /// Remove objects no ref, tag, remote ref or kept operation-log entry reaches
    Gc(commands::check::GcArgs),
    /// List, create or delete branches
    Branch(commands::refs::BranchArgs),
    /// Make a branch current
    Switch(commands::refs::SwitchArgs),
    /// Detach HEAD at a revision
    Checkout(commands::refs::CheckoutArgs),
    /// List tags, or tag a revision
    Tag(commands::refs::TagArgs),
    /// List the commands that moved refs, newest first
    Oplog,
    /// Set or edit the armature (one segment per fragment)
    #[command(subcommand)]
    Rig(commands::retro::RigCommand),
    /// Set the vertex weights (by file or automatically)
    #[command(subcommand)]
    Weights(commands::retro::WeightsCommand),
    /// Move a segment (a retrodeformation step), or import pose steps from a file
    Pose(commands::retro::PoseArgs),
    /// Set the anatomical frame used to word measurements
    Axes(commands::retro::AxesArgs),
    /// Record an edit made elsewhere (e.g. a Blender sculpt) as a delta on the stack
    Commit(commands::recon::CommitArgs),
    /// Infill: triangulate boundary loops of at most N edges
    FillHoles(commands::recon::FillArgs),
    /// Smooth the whole mesh or a region (Laplacian or Taubin)
    Smooth(commands::recon::SmoothArgs),
    /// Remove connected components of fewer than N triangles
    RemoveIslands(commands::recon::IslandArgs),
    /// Mirror about a plane (retrodeformation by symmetry)
    Reflect(commands::recon::ReflectArgs),
    /// Compare two restorations: steps, poses per segment, surfaces
    ///
    /// A and B are revisions (HEAD, a branch, a tag, an id prefix, main~2). Printed: the steps
    /// only one of them has (or has with other parameters); per segment, by name, the motion
    /// from A's posed segment to B's in armature space (angle, distance between the heads,
    /// scale ratio), each including what the segment inherits from its parents; when the two
    /// results have the same vertices, each vertex's displacement (max, mean, RMS); and the
    /// surfaces: the symmetric Hausdorff distance (the largest distance from a vertex of either
    /// result to the other's surface) and the mean distance (the mean of the two one-sided
    /// means), exact point-to-triangle distances in mm.
    Diff(commands::history::DiffArgs),
    /// Three-way merge of another line of restoration into this one
    Merge(commands::merge::MergeArgs),
    /// Resolve a merge conflict
    Resolve(commands::merge::ResolveArgs),
    /// Find the step that first made a result bad
    #[command(subcommand)]
    Bisect(commands::bisect::BisectCommand),
    /// A new commit that undoes one step's effect, later steps kept
    Revert(commands::history::RevertArgs),
    /// Move the current branch to a revision
    Reset(commands::history::ResetArgs),
    /// Take back the last command that moved a ref (repeatable)
    Undo,
    /// Colour each vertex by the step that last changed it
    Blame(commands::history::BlameArgs),
    /// List, add or remove git remotes
    Remote(commands::remote::RemoteArgs),
    /// Send a branch to a git remote (one git commit per relic commit)
    Push(commands::remote::PushArgs),
    /// Bring a remote's branches in, verified on arrival
    Fetch(commands::remote::FetchArgs),
    /// Fetch, then fast-forward or merge
    Pull(commands::remote::PullArgs),
    /// Copy a restoration from a git repository, verified on arrival
    Clone(commands::remote::CloneArgs),
    /// Write the audit report of a restoration (HTML, Markdown or RO-Crate)
    Report(commands::report::ReportArgs),
    /// Draw a result as a PNG (software rasterizer): views, colour maps, scale bar, legend
    Render(commands::render::RenderArgs),
    /// List the fragments (connected components) of the delineated mesh and their segments
    Fragments(commands::retro::FragmentsArgs),
    /// The Blender bridge: import a .blend, export for Blender, open in Blender, the add-on
    #[command(subcommand)]
    Blender(commands::blender::BlenderCommand),
    /// Write the retroanimation (glTF 2.0): the mesh skinned to the armature, one keyframe per step
    Animate(commands::animate::AnimateArgs),
    /// Build a synthetic fragmented rib and record the restoration workflow on it
    Demo(commands::demo::DemoArgs),
}

/// What every handler gets: where to work, how to print, who runs the command.
pub struct Env {
    /// The folder relic runs in (`-C`).
    pub cwd: PathBuf,
    /// `--json`.
    pub json: bool,
    /// `-q`.
    pub quiet: bool,
    /// The command line, for the operation log.
    pub command_line: String,
    /// Whether the command may write: it then holds the repository's lock for its whole run.
    pub writes: bool,
    /// `RELIC_FAILPOINT` (tests only).
    pub failpoints: relic::txn::Failpoints,
}

impl Env {
    /// Opens the repository of the working folder.
    ///
    /// A command that writes takes the lock now and keeps it until it ends, so a second writer
    /// waits (with a message) rather than recording on top of what it read before; a reader only
    /// finishes a command a crash interrupted.
    pub fn repo(&self) -> CliResult<Repo> {
        let repo = self.repo_unlocked()?;
        if self.writes {
            repo.lock(&self.command_line)?;
        } else {
            repo.recover()?;
            // A reader sees one operation, whatever a writer commits meanwhile.
            repo.pin_view()?;
        }
        Ok(repo)
    }

    /// Opens the repository without taking or breaking its lock (for `relic fsck`, which
    /// reports a stale lock); an interrupted command is still finished first.
    pub fn repo_unlocked(&self) -> CliResult<Repo> {
        Ok(Repo::discover(&self.cwd)?.with_hooks(self.hooks()))
    }

    /// What this invocation plugs into a repository: the failpoints, the lock wait and its
    /// reports on stderr.
    pub fn hooks(&self) -> relic::txn::Hooks {
        let quiet = self.quiet;
        relic::txn::Hooks {
            failpoints: self.failpoints.clone(),
            lock_timeout: std::time::Duration::from_secs(600),
            on_wait: Some(std::sync::Arc::new(move |owner: &str, waited: std::time::Duration| {
                let s = waited.as_secs();
                if !quiet && (s == 1 || s % 10 == 0) {
                    let _ = writeln!(std::io::stderr(), "waiting for {owner} to finish ({s} s)…");
                }
            })),
            on_note: Some(std::sync::Arc::new(move |msg: &str| {
                if !quiet {
                    let _ = writeln!(std::io::stderr(), "note: {msg}");
                }
            })),
        }
    }

    /// A path given on the command line, relative to the working folder.
    pub fn path(&self, p: &Path) -> PathBuf {
        if p.is_absolute() { p.to_path_buf() } else { self.cwd.join(p) }
    }

    /// An output file the user named (`what` is its flag), absolute. Refused (exit 2) before
    /// anything is computed or written when it lies in a `.relic` folder, is a folder, or its
    /// folder does not exist.
    pub fn output_file(&self, p: &Path, what: &str) -> CliResult<PathBuf> {
        let path = self.output_path(p, what)?;
        if path.is_dir() {
            return Err(CliError::usage(format!("{what} {}: is a folder", path.display())));
        }
        if path.parent().is_some_and(|d| !d.is_dir()) {
            return Err(CliError::usage(format!("{what} {}: its folder does not exist", path.display())));
        }
        Ok(path)
    }

    /// An output folder the user named, absolute, that relic may create: refused (exit 2) as
    /// [`Env::output_path`] refuses, when it is something other than a folder, or when it does
    /// not exist and neither does the folder it would be made in (relic makes one folder, not
    /// a path of them).
    pub fn output_dir(&self, p: &Path, what: &str) -> CliResult<PathBuf> {
        let path = self.output_path(p, what)?;
        if path.exists() && !path.is_dir() {
            return Err(CliError::usage(format!("{what} {}: not a folder", path.display())));
        }
        if !path.exists() && path.parent().is_some_and(|d| !d.is_dir()) {
            return Err(CliError::usage(format!(
                "{what} {}: the folder it would be made in does not exist",
                path.display()
            )));
        }
        Ok(path)
    }

    /// An output path the user named, absolute; refused (exit 2) when it lies in a `.relic`
    /// folder, as written or as the file system resolves its deepest existing folder (symbolic
    /// links, `..`): a repository's store is written by relic alone.
    pub fn output_path(&self, p: &Path, what: &str) -> CliResult<PathBuf> {
        let path = self.path(p);
        if relic::repo::within_store(&path) {
            return Err(CliError::usage(format!(
                "{what} {}: is inside a {} folder, which only relic itself writes",
                path.display(),
                relic::repo::DOT_DIR
            )));
        }
        Ok(path)
    }

    /// Writes an output file crash-safely; a failure is exit 2 naming the file.
    pub fn write_output(
        &self,
        path: &Path,
        write: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
    ) -> CliResult<()> {
        relic::io::atomic_write(path, write)
            .map_err(|e| CliError::input(anyhow::anyhow!("{}: cannot write: {e}", path.display())))
    }

    /// Returns the author, time and command line of this invocation.
    pub fn context(&self) -> CliResult<CommandContext> {
        Ok(CommandContext { author: author(), time: timestamp()?, command: self.command_line.clone() })
    }

    /// Prints a status line on stderr unless `-q`.
    pub fn note(&self, msg: impl std::fmt::Display) {
        if !self.quiet {
            let _ = writeln!(std::io::stderr(), "{}", printable(&msg.to_string()));
        }
    }

    /// Writes `value` as pretty JSON on stdout.
    pub fn print_json<T: serde::Serialize>(&self, value: &T) -> CliResult<()> {
        let mut out = std::io::stdout().lock();
        serde_json::to_writer_pretty(&mut out, value).map_err(|e| {
            if e.is_io() { CliError::from(std::io::Error::from(e)) } else { CliError::internal(e.into()) }
        })?;
        writeln!(out)?;
        Ok(())
    }
}

/// Reads `RELIC_AUTHOR` (`Name <email>`), else git's `user.name`/`user.email`, else `$USER`.
fn author() -> Signature {
    fn parse(s: &str) -> Signature {
        match (s.find('<'), s.rfind('>')) {
            (Some(a), Some(b)) if a < b => {
                Signature { name: s[..a].trim().to_string(), email: Some(s[a + 1..b].trim().to_string()) }
            }
            _ => Signature { name: s.trim().to_string(), email: None },
        }
    }
    if let Ok(a) = std::env::var("RELIC_AUTHOR") {
        if !a.trim().is_empty() {
            return parse(&a);
        }
    }
    let git = |key: &str| {
        std::process::Command::new("git")
            .args(["config", "--get", key])
            .stdin(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
            .filter(|s| !s.is_empty())
    };
    if let Some(name) = git("user.name") {
        return Signature { name, email: git("user.email") };
    }
    let name =
        std::env::var("USER").or_else(|_| std::env::var("USERNAME")).unwrap_or_else(|_| "unknown".into());
    Signature { name, email: None }
}

/// Reads `RELIC_TIMESTAMP` (Unix seconds or RFC 3339), else the clock with the local offset.
fn timestamp() -> CliResult<Timestamp> {
    if let Ok(t) = std::env::var("RELIC_TIMESTAMP") {
        let t = t.trim();
        if let Ok(seconds) = t.parse::<i64>() {
            return Ok(Timestamp { seconds, offset_minutes: 0 });
        }
        let z: jiff::ZonedDateTime = t
            .parse::<jiff::ZonedDateTime>()
            .or_else(|_| t.parse::<jiff::Timestamp>().map(|ts| ts.to_zoned_datetime(jiff::tz::TimeZone::UTC)))
            .map_err(|e| {
                CliError::usage(format!(
                    "RELIC_TIMESTAMP={t:?} is neither Unix seconds nor an RFC 3339 time: {e}"
                ))
            })?;
        return Ok(Timestamp {
            seconds: z.timestamp().as_second(),
            offset_minutes: z.offset().seconds() / 60,
        });
    }
    let now = jiff::ZonedDateTime::now();
    Ok(Timestamp { seconds: now.timestamp().as_second(), offset_minutes: now.offset().seconds() / 60 })
}

fn quote(arg: &str) -> String {
    if !arg.is_empty() && arg.chars().all(|c| c.is_ascii_alphanumeric() || "-_./,:=+@%^~".contains(c)) {
        arg.to_string()
    } else {
        format!("'{}'", arg.replace('\'', "'\\''"))
    }
}

/// Runs relic with the process's arguments; returns the exit code (0 ok, 1 check failed, 2 bad input).
pub fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let cli = match Cli::try_parse_from(&args) {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { 2 } else { 0 });
        }
    };
    let cwd = match &cli.chdir {
        Some(d) => d.clone(),
        None => PathBuf::from("."),
    };
    let command_line = std::iter::once("relic".to_string())
        .chain(args.iter().skip(1).map(|a| quote(a)))
        .collect::<Vec<_>>()
        .join(" ");
    let failpoints = match std::env::var("RELIC_FAILPOINT") {
        Ok(spec) if !spec.is_empty() => match relic::txn::Failpoints::parse(&spec) {
            Ok(f) => f,
            Err(e) => return CliError::usage(format!("RELIC_FAILPOINT={e}")).report(),
        },
        _ => relic::txn::Failpoints::none(),
    };
    let writes = !matches!(
        cli.command,
        Command::Status
            | Command::Log(_)
            | Command::Show(_)
            | Command::RevParse(_)
            | Command::Export(_)
            | Command::Hash(_)
            | Command::Verify(_)
            | Command::Fsck(commands::check::FsckArgs { repair: false })
            | Command::Oplog
            | Command::Diff(_)
            | Command::Blame(_)
            | Command::Report(_)
    );
    let env = Env { cwd, json: cli.json, quiet: cli.quiet, command_line, writes, failpoints };
    match run(&env, cli.command) {
        Ok(code) => code,
        Err(e) => e.report(),
    }
}

/// The commands that write no JSON: `--json` on them is refused (exit 2) rather than ignored.
/// Each names itself as the refusal says it. Every other command writes the JSON described by
/// its schema in `schema/` (docs/cli.md lists which).
fn refuses_json(command: &Command) -> Option<&'static str> {
    use commands::retro::RigCommand;
    match command {
        Command::Branch(a) if a.name.is_some() || a.delete.is_some() => Some("branch NAME / branch -d"),
        Command::Tag(a) if a.name.is_some() || a.delete.is_some() => Some("tag NAME / tag -d"),
        Command::Remote(a) if a.command.is_some() => Some("remote add / remote remove"),
        Command::Rig(RigCommand::Export { .. }) => Some("rig export"),
        Command::Switch(_) => Some("switch"),
        Command::Checkout(_) => Some("checkout"),
        Command::Merge(_) => Some("merge"),
        Command::Resolve(_) => Some("resolve"),
        Command::Bisect(_) => Some("bisect"),
        Command::Reset(_) => Some("reset"),
        Command::Undo => Some("undo"),
        Command::Push(_) => Some("push"),
        Command::Fetch(_) => Some("fetch"),
        Command::Pull(_) => Some("pull"),
        Command::Clone(_) => Some("clone"),
        Command::Animate(_) => Some("animate"),
        Command::Blender(commands::blender::BlenderCommand::Import { .. }) => None,
        Command::Blender(commands::blender::BlenderCommand::Export { .. }) => Some("blender export"),
        Command::Blender(commands::blender::BlenderCommand::Open { .. }) => Some("blender open"),
        Command::Blender(commands::blender::BlenderCommand::Addon { .. }) => Some("blender addon"),
        Command::Init(_)
        | Command::Status
        | Command::Log(_)
        | Command::Show(_)
        | Command::RevParse(_)
        | Command::Export(_)
        | Command::Hash(_)
        | Command::Verify(_)
        | Command::Fsck(_)
        | Command::Gc(_)
        | Command::Branch(_)
        | Command::Tag(_)
        | Command::Oplog
        | Command::Rig(_)
        | Command::Weights(_)
        | Command::Pose(_)
        | Command::Axes(_)
        | Command::Commit(_)
        | Command::FillHoles(_)
        | Command::Smooth(_)
        | Command::RemoveIslands(_)
        | Command::Reflect(_)
        | Command::Diff(_)
        | Command::Revert(_)
        | Command::Blame(_)
        | Command::Remote(_)
        | Command::Render(_)
        | Command::Fragments(_)
        | Command::Report(_)
        | Command::Demo(_) => None,
    }
}

fn run(env: &Env, command: Command) -> CliResult<ExitCode> {
    if env.json {
        if let Some(name) = refuses_json(&command) {
            return Err(CliError::usage(format!(
                "--json: `relic {name}` writes no JSON (its output is for reading); run it without --json \
                 (`relic status --json` or `relic log --json` give the state it leaves)"
            )));
        }
    }
    if !env.cwd.is_dir() {
        let what = if env.cwd.exists() { "is not a folder" } else { "no such folder" };
        return Err(CliError::usage(format!("-C {}: {what}", env.cwd.display())));
    }
    match command {
        Command::Init(a) => commands::init::run(env, a),
        Command::Status => commands::inspect::status(env),
        Command::Log(a) => commands::inspect::log(env, a),
        Command::Show(a) => commands::inspect::show(env, a),
        Command::RevParse(a) => commands::inspect::rev_parse(env, a),
        Command::Export(a) => commands::export::export(env, a),
        Command::Hash(a) => commands::export::hash(env, a),
        Command::Verify(a) => commands::check::verify(env, a),
        Command::Fsck(a) => commands::check::fsck(env, a),
        Command::Gc(a) => commands::check::gc(env, a),
        Command::Branch(a) => commands::refs::branch(env, a),
        Command::Switch(a) => commands::refs::switch(env, a),
        Command::Checkout(a) => commands::refs::checkout(env, a),
        Command::Tag(a) => commands::refs::tag(env, a),
        Command::Oplog => commands::inspect::oplog(env),
        Command::Rig(c) => commands::retro::rig(env, c),
        Command::Weights(c) => commands::retro::weights(env, c),
        Command::Pose(a) => commands::retro::pose(env, a),
        Command::Axes(a) => commands::retro::axes(env, a),
        Command::Commit(a) => commands::recon::commit(env, a),
        Command::FillHoles(a) => commands::recon::fill_holes(env, a),
        Command::Smooth(a) => commands::recon::smooth(env, a),
        Command::RemoveIslands(a) => commands::recon::remove_islands(env, a),
        Command::Reflect(a) => commands::recon::reflect(env, a),
        Command::Diff(a) => commands::history::diff(env, a),
        Command::Merge(a) => commands::merge::run(env, a),
        Command::Resolve(a) => commands::merge::resolve(env, a),
        Command::Bisect(c) => commands::bisect::run(env, c),
        Command::Revert(a) => commands::history::revert(env, a),
        Command::Reset(a) => commands::history::reset(env, a),
        Command::Undo => commands::history::undo(env),
        Command::Blame(a) => commands::history::blame(env, a),
        Command::Remote(a) => commands::remote::remote(env, a),
        Command::Push(a) => commands::remote::push(env, a),
        Command::Fetch(a) => commands::remote::fetch(env, a),
        Command::Pull(a) => commands::remote::pull(env, a),
        Command::Clone(a) => commands::remote::clone(env, a),
        Command::Report(a) => commands::report::run(env, a),
        Command::Render(a) => commands::render::render(env, a),
        Command::Fragments(a) => commands::retro::fragments(env, a),
        Command::Blender(c) => commands::blender::run(env, c),
        Command::Animate(a) => commands::animate::animate(env, a),
        Command::Demo(a) => commands::demo::run(env, a),
    }
}

/// Keeps glibc's threshold for serving an allocation from its own mapping at its initial
/// 128 KiB. By default every large buffer freed raises it (up to 32 MiB), and from then on
/// mesh-sized tables come from the heap and the threads' arenas, where freed memory stays
/// resident: a command that builds and drops several such tables in turn then holds their sum,
/// not their maximum (`relic demo` of a million vertices: 189 MB instead of 117 MB). Each
/// mapping costs its pages' faults again, though (`verify --all` of that demo: 0.8 s to 1.3 s
/// for 6 % less memory), so only `relic demo`, which builds a whole history in one process,
/// asks for it.
pub(crate) fn keep_mmap_threshold() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    #[allow(unsafe_code)]
    // SAFETY: mallopt only sets an allocator parameter; glibc serialises it with allocation.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 128 * 1024);
    }
}
