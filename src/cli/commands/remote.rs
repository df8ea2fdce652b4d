//! `relic remote`, `push`, `fetch`, `pull`, `clone`: sharing restorations through any git host.

use crate::cli::Env;
use crate::cli::error::{CliError, CliResult};
use clap::{Args, Subcommand};
use relic::history::refs::{RefName, RefNameError, check_component};
use relic::remote::git::{self, RemoteError};
use relic::repo::{Head, RefChange, Repo};
use relic::store::RefTarget;
use std::collections::BTreeMap;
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
        RemoteError::Refused(_) | RemoteError::Rejected(_) => CliError::check(e.to_string()),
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
    let f = git::fetch_scoped(repo, url, scope, no_verify, &bar).map_err(remote_err)?;
    for r in &f.skipped {
        let w = format!("{url} offers {r:?}, a ref name git refuses (or a ref that leads nowhere); left out");
        let _ = std::io::Write::write_fmt(
            &mut std::io::stderr(),
            format_args!("warning: {}\n", crate::cli::printable(&w)),
        );
    }
    let mut changes = Vec::new();
    let mut heads = Vec::new();
    let mut tags = Vec::new();
    let refused = |e: RefNameError| CliError::check(format!("{url} offers a ref relic refuses: {e}"));
    for (who, _) in &f.oplogs {
        check_component("operation-log", who).map_err(refused)?;
    }
    for (r, id) in &f.refs {
        let full = if let Some(b) = r.strip_prefix("heads/") {
            let full = RefName::remote_branch(name, b).map_err(refused)?.to_string();
            heads.push((b.to_string(), *id));
            full
        } else if let Some(t) = r.strip_prefix("tags/") {
            let local = RefName::tag(t).map_err(refused)?.to_string();
            tags.push((format!("tags/{t}"), *id));
            if repo.read_ref(&local)?.is_some() {
                continue;
            }
            local
        } else {
            continue;
        };
        let old = repo.read_ref(&full)?;
        if old != Some(RefTarget::Commit(*id)) {
            changes.push(RefChange { name: full, expected: old, new: Some(RefTarget::Commit(*id)) });
        }
    }
    repo.land_fetch(&changes, &f.shallow_after, &env.context()?)?;
    // The remote's operation logs, checked, kept readable beside the repository.
    for (who, entries) in &f.oplogs {
        let dir = repo.dot_dir().join("remote-oplogs").join(name);
        std::fs::create_dir_all(&dir)?;
        let text = serde_json::to_vec_pretty(entries).map_err(|e| CliError::internal(e.into()))?;
        relic::io::atomic_write(&dir.join(format!("{who}.json")), |w| w.write_all(&text))?;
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
    heads.extend(tags);
    Ok(heads)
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
    let dir = match &args.dir {
        Some(d) => d.clone(),
        None => {
            let last = args.url.trim_end_matches('/').rsplit(['/', ':']).next().unwrap_or("relic");
            PathBuf::from(last.trim_end_matches(".git"))
        }
    };
    let dir = env.output_path(&dir, "the clone's folder")?;
    if dir.join(relic::repo::DOT_DIR).exists() {
        return Err(CliError::from(relic::repo::RepoError::AlreadyExists(dir)));
    }
    let scope = git::FetchScope {
        only: args.revision.iter().cloned().collect(),
        depth: args.depth,
        deepen: None,
        first_parent: args.revision.is_some(),
    };
    scope.check().map_err(remote_err)?;
    git::check_remote(&args.url).map_err(remote_err)?;
    if dir.exists() && !dir.is_dir() {
        return Err(CliError::usage(format!("{}: not a folder", dir.display())));
    }
    let created = !dir.exists();
    std::fs::create_dir_all(&dir)
        .map_err(|e| CliError::input(anyhow::anyhow!("{}: cannot create: {e}", dir.display())))?;
    let url = if std::path::Path::new(&args.url).exists() {
        std::path::absolute(&args.url)?.display().to_string()
    } else {
        args.url.clone()
    };
    // The repository is filled in a folder of its own and becomes `.relic` only once complete;
    // on failure that folder goes, and the clone's folder if this clone made it.
    let staged = match Repo::init_staged(&dir) {
        Ok(r) => r.with_hooks(env.hooks()),
        Err(e) => {
            if created {
                let _ = std::fs::remove_dir(&dir);
            }
            return Err(e.into());
        }
    };
    let result = (|| -> CliResult<String> {
        let repo = &staged;
        let mut r = BTreeMap::new();
        r.insert("origin".to_string(), url.clone());
        repo.set_remotes(&r, &env.context()?)?;
        let fetched = fetch_into(env, repo, "origin", &url, &scope, args.no_verify)?;
        let (tags, heads): (Vec<_>, Vec<_>) = fetched.into_iter().partition(|(r, _)| r.starts_with("tags/"));
        if heads.is_empty() {
            // A tag alone: HEAD detached at it, as a reviewer reads a published revision.
            let (tag, id) = tags
                .first()
                .cloned()
                .ok_or_else(|| CliError::usage(format!("{url} holds no relic branch")))?;
            repo.transact(
                &[RefChange {
                    name: "HEAD".into(),
                    expected: Some(RefTarget::Symbolic("refs/heads/main".into())),
                    new: Some(RefTarget::Commit(id)),
                }],
                &env.context()?,
            )?;
            return Ok(format!(
                "cloned {url} into {} ({tag} at {}, HEAD detached)",
                dir.display(),
                id.0.short(12)
            ));
        }
        let (branch, id) = heads
            .iter()
            .find(|(b, _)| b == "main")
            .or_else(|| heads.first())
            .cloned()
            .ok_or_else(|| CliError::usage(format!("{url} holds no relic branch")))?;
        repo.transact(
            &[
                RefChange {
                    name: format!("refs/heads/{branch}"),
                    expected: None,
                    new: Some(RefTarget::Commit(id)),
                },
                RefChange {
                    name: "HEAD".into(),
                    expected: Some(RefTarget::Symbolic("refs/heads/main".into())),
                    new: Some(RefTarget::Symbolic(format!("refs/heads/{branch}"))),
                },
            ],
            &env.context()?,
        )?;
        Ok(format!("cloned {url} into {} (branch {branch} at {})", dir.display(), id.0.short(12)))
    })();
    match result.and_then(|said| Ok((staged.publish()?, said))) {
        Ok((_, said)) => {
            out!("{said}");
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => {
            staged.discard();
            if created {
                let _ = std::fs::remove_dir(&dir);
            }
            Err(e)
        }
    }
}
