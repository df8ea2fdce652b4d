//! `relic remote`, `push`, `fetch`, `pull`, `clone`: sharing restorations through any git host.

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use clap::{Args, Subcommand};
use relic::history::refs::{RefName, check_component};
use relic::remote::clone::{ClonedHead, FetchSummary};
use relic::remote::git::{self, RemoteError};
use relic::repo::{Head, Repo};
use std::path::PathBuf;
use std::process::ExitCode;

/// `relic remote …`.
#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct RemoteArgs {
    #[command(subcommand)]
    pub command: Option<RemoteCommand>,
    /// List remotes with their URLs
    #[arg(short, long)]
    pub verbose: bool,
}

/// `relic remote add|remove`.
#[derive(Debug, Subcommand)]
pub enum RemoteCommand {
    /// Name a remote: a path, or a file://, git://, ssh://, http(s):// or user@host:path URL of a
    /// git repository
    Add {
        /// The name (e.g. origin)
        name: String,
        /// The URL
        url: String,
    },
    /// Forget a remote
    Remove {
        /// The name
        name: String,
    },
}

/// Arguments of `relic push`.
#[derive(Debug, Args)]
pub struct PushArgs {
    /// The remote (default origin)
    pub remote: Option<String>,
    /// The branch (default the current one)
    pub branch: Option<String>,
    /// Allow a push that drops the remote's commits
    #[arg(long)]
    pub force: bool,
    /// Push every tag too
    #[arg(long)]
    pub tags: bool,
    /// Give up on a server that does not connect or answer within SECONDS
    #[arg(long, value_name = "SECONDS", default_value_t = 60)]
    pub timeout: u64,
}

/// Arguments of `relic fetch`.
#[derive(Debug, Args)]
pub struct FetchArgs {
    /// The remote (default origin)
    pub remote: Option<String>,
    /// Check object hashes only, without re-evaluating every commit
    #[arg(long)]
    pub no_verify: bool,
    /// Give up on a server that does not connect or answer within SECONDS
    #[arg(long, value_name = "SECONDS", default_value_t = 60)]
    pub timeout: u64,
    /// Fetch N more commits of history than a partial clone holds (N large: all of it)
    #[arg(long, value_name = "N")]
    pub deepen: Option<u32>,
}

/// Arguments of `relic pull`.
#[derive(Debug, Args)]
pub struct PullArgs {
    /// The remote (default origin)
    pub remote: Option<String>,
    /// The remote branch (default the current branch's name)
    pub branch: Option<String>,
    /// Check object hashes only, without re-evaluating every commit
    #[arg(long)]
    pub no_verify: bool,
    /// Give up on a server that does not connect or answer within SECONDS
    #[arg(long, value_name = "SECONDS", default_value_t = 60)]
    pub timeout: u64,
}

/// Arguments of `relic clone`.
#[derive(Debug, Args)]
pub struct CloneArgs {
    /// The git repository
    pub url: String,
    /// Where (default: the URL's last component without .git)
    pub dir: Option<PathBuf>,
    /// Fetch only this tag or branch, along its first parents (a reviewer's clone of a
    /// published revision: a merge's other lines are left out)
    #[arg(long, value_name = "TAG")]
    pub revision: Option<String>,
    /// Fetch only the newest N commits of history (needs a git server: git://, ssh://,
    /// https://); `relic fetch --deepen N` brings more later
    #[arg(long, value_name = "N")]
    pub depth: Option<u32>,
    /// Check object hashes only, without re-evaluating every commit
    #[arg(long)]
    pub no_verify: bool,
    /// Give up on a server that does not connect or answer within SECONDS
    #[arg(long, value_name = "SECONDS", default_value_t = 60)]
    pub timeout: u64,
}

/// Sets the network timeout. Called first thing in each network command, while the process
/// has no other thread (libgit2 keeps the timeout in a process-wide variable).
fn set_timeout(seconds: u64) -> CliResult<()> {
    if seconds == 0 {
        return Err(CliError::usage("--timeout 0: give a positive number of seconds".to_string()));
    }
    #[allow(unsafe_code)]
    // SAFETY: the CLI runs single-threaded until a command starts work; network commands call
    // this before anything that spawns threads (rayon, progress bars).
    unsafe { git::set_network_timeout(std::time::Duration::from_secs(seconds)) }.map_err(remote_err)
}

fn remote_err(e: RemoteError) -> CliError {
    match e {
        RemoteError::Refused(_) | RemoteError::Rejected(_) | RemoteError::RefusedRef(_) => {
            CliError::check(e.to_string())
        }
        RemoteError::BadValue(m) | RemoteError::BadRemoteRef(m) => CliError::usage(m),
        RemoteError::Repo(r) => CliError::from(r),
        other => CliError::internal(other.into()),
    }
}

fn url_of(repo: &Repo, name: &str) -> CliResult<String> {
    check_component("remote", name).map_err(|e| CliError::usage(e.to_string()))?;
    repo.remotes()?.get(name).cloned().ok_or_else(|| {
        CliError::usage(format!("no remote named {name:?}; `relic remote add {name} URL` first"))
    })
}

/// Runs `relic remote`.
pub fn remote(env: &Env, args: RemoteArgs) -> CliResult<ExitCode> {
    let repo = env.repo()?;
    let mut r = repo.remotes()?;
    match args.command {
        Some(RemoteCommand::Add { name, url }) => {
            check_component("remote", &name).map_err(|e| CliError::usage(e.to_string()))?;
            if r.contains_key(&name) {
                return Err(CliError::usage(format!("a remote named {name:?} exists")));
            }
            git::transport(&url).map_err(remote_err)?;
            r.insert(name, url);
            repo.set_remotes(&r, &env.context()?)?;
        }
        Some(RemoteCommand::Remove { name }) => {
            if r.remove(&name).is_none() {
                return Err(CliError::usage(format!("no remote named {name:?}")));
            }
            repo.set_remotes(&r, &env.context()?)?;
        }
        None if env.json => {
            let list: Vec<_> = r
                .iter()
                .map(|(name, url)| relic::json::RemoteEntry { name: name.clone(), url: url.clone() })
                .collect();
            env.print_json(&list)?;
        }
        None => {
            for (name, url) in &r {
                if args.verbose {
                    out!("{name}\t{url}");
                } else {
                    out!("{name}");
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// The branch given, or the current one.
fn branch_or_current(repo: &Repo, given: Option<String>, verb: &str) -> CliResult<String> {
    match given {
        Some(b) => Ok(b),
        None => match repo.head()? {
            Head::Branch(b, _) => Ok(b),
            Head::Detached(_) => Err(CliError::usage(format!("HEAD is detached; name the branch to {verb}"))),
        },
    }
}

/// Runs `relic push`.
pub fn push(env: &Env, args: PushArgs) -> CliResult<ExitCode> {
    set_timeout(args.timeout)?;
    let repo = env.repo()?;
    let name = args.remote.unwrap_or_else(|| "origin".into());
    let url = url_of(&repo, &name)?;
    let branch = branch_or_current(&repo, args.branch, "push")?;
    let mut refs = vec![RefName::branch(&branch).map_err(|e| CliError::usage(e.to_string()))?.to_string()];
    if args.tags {
        refs.extend(repo.list_refs("refs/tags/")?.into_iter().map(|(n, _)| n));
    }
    let bar = crate::cli::progress::Bar::new(env.quiet);
    let pushed =
        git::push(&repo, &name, &url, &refs, args.force, &bar, &env.context()?).map_err(remote_err)?;
    for (r, oid) in pushed.refs {
        out!("{r} -> {name} ({})", &oid[..12]);
    }
    if let Some((now, before)) = pushed.head {
        let short = |r: &str| r.strip_prefix("refs/heads/").unwrap_or(r).to_string();
        let (now, before) = (short(&now), short(&before));
        env.note(format!(
            "{name}: HEAD named {before}, a branch it lacks; it names {now} now, so a plain `git clone` checks {now} out"
        ));
    }
    Ok(ExitCode::SUCCESS)
}

/// Fetches `name` and sets `refs/remotes/NAME/*` (and new tags); returns the remote heads.
fn fetch_into(
    env: &Env,
    repo: &Repo,
    name: &str,
    url: &str,
    scope: &git::FetchScope,
    no_verify: bool,
) -> CliResult<Vec<(String, relic::store::CommitId)>> {
    let bar = crate::cli::progress::Bar::new(env.quiet);
    let s = relic::remote::clone::fetch_remote(repo, name, url, scope, no_verify, &bar, &env.context()?)
        .map_err(remote_err)?;
    report_fetch(env, name, url, &s, no_verify);
    let mut heads = s.heads;
    heads.extend(s.tags);
    Ok(heads)
}

/// The warnings and notes of a fetch: the refs left out, what came, a partial history.
fn report_fetch(env: &Env, name: &str, url: &str, s: &FetchSummary, no_verify: bool) {
    let f = &s.fetched;
    for r in &f.skipped {
        let w = format!("{url} offers {r:?}, a ref name git refuses (or a ref that leads nowhere); left out");
        let _ = std::io::Write::write_fmt(
            &mut std::io::stderr(),
            format_args!("warning: {}\n", crate::cli::printable(&w)),
        );
    }
    let received = if f.bytes == 0 && f.objects > 0 {
        // Nothing travelled this time: an earlier transfer had brought these objects.
        "already transferred by an earlier fetch".to_string()
    } else {
        format!("{} bytes received", f.bytes)
    };
    env.note(format!(
        "fetched {}: {} commit(s), {} object(s), {received}{}",
        name,
        f.commits,
        f.objects,
        if no_verify { " (not re-evaluated)" } else { ", every commit re-evaluated" }
    ));
    if !f.shallow.is_empty() {
        env.note(format!(
            "partial history: it ends at {} parent commit(s) not fetched, and everything before them; `relic fetch --deepen N` brings more",
            f.shallow.len()
        ));
    }
}

/// Runs `relic fetch`.
pub fn fetch(env: &Env, args: FetchArgs) -> CliResult<ExitCode> {
    set_timeout(args.timeout)?;
    let repo = env.repo()?;
    let name = args.remote.unwrap_or_else(|| "origin".into());
    let url = url_of(&repo, &name)?;
    let scope = match args.deepen {
        Some(n) => git::FetchScope::deepen_here(&repo, &name, n).map_err(remote_err)?,
        None => git::FetchScope::default(),
    };
    for (b, id) in fetch_into(env, &repo, &name, &url, &scope, args.no_verify)? {
        if b.starts_with("tags/") {
            continue;
        }
        out!("{name}/{b} {}", id.0.short(12));
    }
    Ok(ExitCode::SUCCESS)
}

/// Runs `relic pull`: fetch, then fast-forward or merge.
pub fn pull(env: &Env, args: PullArgs) -> CliResult<ExitCode> {
    set_timeout(args.timeout)?;
    let repo = env.repo()?;
    let name = args.remote.unwrap_or_else(|| "origin".into());
    let url = url_of(&repo, &name)?;
    let branch = branch_or_current(&repo, args.branch, "pull")?;
    RefName::remote_branch(&name, &branch).map_err(|e| CliError::usage(e.to_string()))?;
    fetch_into(env, &repo, &name, &url, &git::FetchScope::default(), args.no_verify)?;
    super::merge::run(
        env,
        super::merge::MergeArgs {
            branch: Some(format!("{name}/{branch}")),
            message: Some(format!("merge {name}/{branch}")),
            abort: false,
        },
    )
}

/// Runs `relic clone`.
pub fn clone(env: &Env, args: CloneArgs) -> CliResult<ExitCode> {
    set_timeout(args.timeout)?;
    let dir = args.dir.clone().unwrap_or_else(|| relic::remote::clone::default_dir(&args.url));
    let dir = env.output_path(&dir, "the clone's folder")?;
    let options = relic::remote::clone::CloneOptions {
        scope: git::FetchScope {
            only: args.revision.iter().cloned().collect(),
            depth: args.depth,
            deepen: None,
            first_parent: args.revision.is_some(),
        },
        no_verify: args.no_verify,
        hooks: env.hooks(),
    };
    let bar = crate::cli::progress::Bar::new(env.quiet);
    let report = |s: &FetchSummary| report_fetch(env, "origin", &s.url, s, args.no_verify);
    let cloned = relic::remote::clone::clone(&args.url, &dir, options, &bar, &env.context()?, &report)
        .map_err(remote_err)?;
    let url = &cloned.url;
    match &cloned.head {
        ClonedHead::Detached(tag, id) => {
            out!("cloned {url} into {} ({tag} at {}, HEAD detached)", dir.display(), id.0.short(12))
        }
        ClonedHead::Branch(branch, id) => {
            out!("cloned {url} into {} (branch {branch} at {})", dir.display(), id.0.short(12))
        }
    }
    Ok(ExitCode::SUCCESS)
}
