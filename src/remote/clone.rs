//! Fetching a remote into the refs relic keeps for it, and cloning: the repository-state side
//! of `relic fetch`, `pull` and `clone`, which the command line only parses for and prints.

use super::git::{self, FetchScope, Fetched, RemoteError, RemoteResult};
use crate::history::refs::{RefName, RefNameError, check_component};
use crate::progress::Progress;
use crate::repo::{CommandContext, RefChange, Repo, RepoError};
use crate::store::{CommitId, RefTarget, StoreError};
use crate::txn::Hooks;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What [`fetch_remote`] brought and where it put it.
#[derive(Debug, Clone, PartialEq)]
pub struct FetchSummary {
    /// The URL fetched.
    pub url: String,
    /// What the fetch itself brought (counts, partial history, refs left out).
    pub fetched: Fetched,
    /// The remote's branches (`main`) and the commit each names, now `refs/remotes/NAME/*`.
    pub heads: Vec<(String, CommitId)>,
    /// The remote's tags (`tags/v1`) and the commit each names; a tag the repository lacked is
    /// made, one it holds is left as it is.
    pub tags: Vec<(String, CommitId)>,
}

/// Fetches `url` (the remote `name`) into `repo` as `scope` asks ([`git::fetch_scoped`]),
/// sets `refs/remotes/NAME/*` and the tags the repository lacks in one transaction, and keeps
/// the remote's operation logs, checked, under `.relic/remote-oplogs/NAME/`.
///
/// A ref name relic refuses is [`RemoteError::RefusedRef`], before any ref moves.
pub fn fetch_remote(
    repo: &Repo,
    name: &str,
    url: &str,
    scope: &FetchScope,
    no_verify: bool,
    progress: &dyn Progress,
    ctx: &CommandContext,
) -> RemoteResult<FetchSummary> {
    let f = git::fetch_scoped(repo, url, scope, no_verify, progress)?;
    let mut changes = Vec::new();
    let mut heads = Vec::new();
    let mut tags = Vec::new();
    let refused = |e: RefNameError| RemoteError::RefusedRef(format!("{url} offers a ref relic refuses: {e}"));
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
    repo.land_fetch(&changes, &f.shallow_after, ctx)?;
    // The remote's operation logs, checked, kept readable beside the repository.
    for (who, entries) in &f.oplogs {
        let dir = repo.dot_dir().join("remote-oplogs").join(name);
        std::fs::create_dir_all(&dir).map_err(io("create", &dir))?;
        let text = serde_json::to_vec_pretty(entries)
            .map_err(|e| RemoteError::Refused(format!("the operation log of {who}: {e}")))?;
        let path = dir.join(format!("{who}.json"));
        crate::io::atomic_write(&path, |w| w.write_all(&text)).map_err(io("write", &path))?;
    }
    Ok(FetchSummary { url: url.to_string(), fetched: f, heads, tags })
}

fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> RemoteError + use<> {
    let path = path.to_path_buf();
    move |source| RemoteError::Store(StoreError::Io { action, path, source })
}

/// Where a clone left `HEAD`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ClonedHead {
    /// On this branch (`main` when the remote has one, else its first), made at the commit.
    Branch(String, CommitId),
    /// Detached at this tag's commit (`tags/v1`): the remote offered only tags, as a reviewer's
    /// clone of a published revision does.
    Detached(String, CommitId),
}

/// How [`clone`] fetches.
#[derive(Debug, Clone, Default)]
pub struct CloneOptions {
    /// What to fetch (`--revision`, `--depth`).
    pub scope: FetchScope,
    /// Check object hashes only, without re-evaluating every commit.
    pub no_verify: bool,
    /// Failpoints, the lock wait and its reports, for the new repository.
    pub hooks: Hooks,
}

/// What [`clone`] made.
#[derive(Debug)]
pub struct Cloned {
    /// The new repository, in place as `.relic`.
    pub repo: Repo,
    /// The remote's URL as the clone recorded it for `origin` (a path made absolute).
    pub url: String,
    /// Where `HEAD` is.
    pub head: ClonedHead,
}

/// Clones `url` into `dir` (made if missing; a folder that holds `.relic` is refused): a
/// repository staged beside where `.relic` goes ([`Repo::init_staged`]), `origin` set to
/// `url`, fetched as `scope` asks ([`fetch_remote`]; `report` is called with what came as soon
/// as it landed), and `HEAD` on the remote's `main` (else its first branch) or, when it
/// offers only tags, detached at the first; then published as `.relic`. On failure nothing is
/// left: not the staged repository, nor `dir` when this clone made it.
pub fn clone(
    url: &str,
    dir: &Path,
    options: CloneOptions,
    progress: &dyn Progress,
    ctx: &CommandContext,
    report: &dyn Fn(&FetchSummary),
) -> RemoteResult<Cloned> {
    if dir.join(crate::repo::DOT_DIR).exists() {
        return Err(RepoError::AlreadyExists(dir.to_path_buf()).into());
    }
    let CloneOptions { scope, no_verify, hooks } = options;
    scope.check()?;
    git::check_remote(url)?;
    if dir.exists() && !dir.is_dir() {
        return Err(RemoteError::BadValue(format!("{}: not a folder", dir.display())));
    }
    let created = !dir.exists();
    std::fs::create_dir_all(dir)
        .map_err(|e| RemoteError::BadValue(format!("{}: cannot create: {e}", dir.display())))?;
    let url = if Path::new(url).exists() {
        std::path::absolute(url).map_err(io("resolve", Path::new(url)))?.display().to_string()
    } else {
        url.to_string()
    };
    // The repository is filled in a folder of its own and becomes `.relic` only once complete;
    // on failure that folder goes, and the clone's folder if this clone made it.
    let (repo, head) = Repo::build_staged(dir, created, Repo::init_staged, hooks, |staged| {
        fill(staged, &url, &scope, no_verify, progress, ctx, report)
    })?;
    Ok(Cloned { repo, url, head })
}

/// Fills a staged clone: `origin`, the fetch, the branch and `HEAD`.
fn fill(
    repo: &Repo,
    url: &str,
    scope: &FetchScope,
    no_verify: bool,
    progress: &dyn Progress,
    ctx: &CommandContext,
    report: &dyn Fn(&FetchSummary),
) -> RemoteResult<ClonedHead> {
    let mut r = BTreeMap::new();
    r.insert("origin".to_string(), url.to_string());
    repo.set_remotes(&r, ctx)?;
    let summary = fetch_remote(repo, "origin", url, scope, no_verify, progress, ctx)?;
    report(&summary);
    let none = || RemoteError::BadValue(format!("{url} holds no relic branch"));
    let main = RefTarget::Symbolic("refs/heads/main".into());
    let Some((branch, id)) =
        summary.heads.iter().find(|(b, _)| b == "main").or_else(|| summary.heads.first()).cloned()
    else {
        // A tag alone: HEAD detached at it, as a reviewer reads a published revision.
        let (tag, id) = summary.tags.first().cloned().ok_or_else(none)?;
        repo.transact(
            &[RefChange { name: "HEAD".into(), expected: Some(main), new: Some(RefTarget::Commit(id)) }],
            ctx,
        )?;
        return Ok(ClonedHead::Detached(tag, id));
    };
    repo.transact(
        &[
            RefChange {
                name: format!("refs/heads/{branch}"),
                expected: None,
                new: Some(RefTarget::Commit(id)),
            },
            RefChange {
                name: "HEAD".into(),
                expected: Some(main),
                new: Some(RefTarget::Symbolic(format!("refs/heads/{branch}"))),
            },
        ],
        ctx,
    )?;
    Ok(ClonedHead::Branch(branch, id))
}

/// The folder a clone of `url` goes to when none is named: the URL's last component without
/// `.git`.
pub fn default_dir(url: &str) -> PathBuf {
    let last = url.trim_end_matches('/').rsplit(['/', ':']).next().unwrap_or("relic");
    PathBuf::from(last.trim_end_matches(".git"))
}
