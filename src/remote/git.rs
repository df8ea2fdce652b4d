//! The git mapping, push and fetch.
//!
//! Each relic commit maps to one git commit with the same parent structure. Its tree holds
//! `relic.json` (the commit's id, parents, op, state, result hash, author, time, message) and
//! `objects/ab/cdef…`: the canonical (uncompressed) bytes of the commit object and of every
//! object its state reaches, named by their blake3 id, so git stores shared objects once. The
//! git commit's author, time and message are the relic commit's, so the mapping is
//! deterministic: the same relic history always gives the same git commit ids.
//!
//! Fetched objects are checked against their names and their commits re-evaluated before
//! anything is written to the local store or any ref moves. Until then they wait on disk, in a
//! folder of the mapping repository (`Staged`), and are read back (and hashed again) one at a
//! time when a check needs them: a clone never holds the whole history in memory.

use crate::repo::{Repo, RepoError};
use crate::store::{self, Commit, CommitId, Object, ObjectId, ObjectStore, StoreError, StoreResult, codec};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// An error of sharing.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RemoteError {
    /// git failed (network, refused push, missing repository). The message is git's, once:
    /// not also given as the error's source, which would print it twice in a chain.
    #[error("git: {0}")]
    Git(git2::Error),
    /// The repository failed.
    #[error(transparent)]
    Repo(#[from] RepoError),
    /// The store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// What arrived is not a valid relic history; nothing was changed.
    #[error("refused: {0}; the local repository is unchanged")]
    Refused(String),
    /// A push the remote would not take.
    #[error("{0}")]
    Rejected(String),
    /// A value the caller gave that cannot be used (a depth of 0, a revision the remote lacks).
    #[error("{0}")]
    BadValue(String),
    /// A ref of the remote that names no object it holds, or an object that is not a commit;
    /// the message names the ref and the remote. Nothing was fetched.
    #[error("{0}")]
    BadRemoteRef(String),
    /// A ref name of the remote that relic refuses (outside its namespaces, or a name it does
    /// not write); nothing moved.
    #[error("{0}")]
    RefusedRef(String),
}

impl From<git2::Error> for RemoteError {
    fn from(e: git2::Error) -> Self {
        RemoteError::Git(e)
    }
}

/// Result of sharing.
pub type RemoteResult<T> = Result<T, RemoteError>;

/// `relic.json`: a commit in readable form.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct RelicJson {
    /// Always `relic-commit`.
    pub format: String,
    /// Format version, 1.
    pub version: u32,
    /// The relic commit id.
    pub id: CommitId,
    /// Its parents.
    pub parents: Vec<CommitId>,
    /// The step.
    pub op: crate::json::op::Operation,
    /// The state id.
    pub state: crate::store::StateId,
    /// The result hash.
    pub result: crate::mesh::ResultHash,
    /// `Name <email>`.
    pub author: String,
    /// RFC 3339.
    pub time: String,
    /// The message.
    pub message: String,
    /// The relic version that recorded it.
    pub relic_version: String,
}

/// Objects larger than this are packed whole, without a delta search: relic's object blobs
/// (chunks of 2^16 elements, states, rigs) share no byte runs git could reuse (a push of the
/// 1M-vertex demo found 16 deltas, 4.5 kB of its 44.7 MB), and searching them cost half of a
/// push's CPU. The small objects (trees, `relic.json`) keep their deltas.
pub const DELTA_SEARCH_LIMIT: i64 = 64 << 10;

fn mapping_repo(repo: &Repo) -> RemoteResult<git2::Repository> {
    let path = repo.dot_dir().join("git");
    let git = match git2::Repository::open_bare(&path) {
        Ok(r) => r,
        Err(_) => git2::Repository::init_bare(&path)?,
    };
    // The pack a push builds honours these: libgit2 1.9 reads its big-file threshold (objects
    // above it skip the delta search) from `pack.deltaCacheSize`; git itself, and libgit2
    // once that is mended, from `pack.bigFileThreshold`.
    let mut config = git.config()?;
    for key in ["pack.deltaCacheSize", "pack.bigFileThreshold"] {
        if config.get_i64(key).ok() != Some(DELTA_SEARCH_LIMIT) {
            config.set_i64(key, DELTA_SEARCH_LIMIT)?;
        }
    }
    drop(config);
    Ok(git)
}

fn map_path(repo: &Repo) -> PathBuf {
    repo.dot_dir().join("git").join("relic-map.json")
}

fn read_map(repo: &Repo) -> BTreeMap<String, String> {
    std::fs::read_to_string(map_path(repo))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
}

fn write_map(repo: &Repo, map: &BTreeMap<String, String>) -> RemoteResult<()> {
    let text = serde_json::to_vec_pretty(map).map_err(|e| RemoteError::Refused(e.to_string()))?;
    crate::io::atomic_write(&map_path(repo), |w| w.write_all(&text)).map_err(|e| StoreError::Io {
        action: "write",
        path: map_path(repo),
        source: e,
    })?;
    Ok(())
}

/// Every object a commit needs besides other commits: itself, its state and all they reach,
/// with their git blobs. `blobs` remembers what earlier commits of the same push wrote, so each
/// object is read and written once per push.
fn blobs_of(
    store: &dyn ObjectStore,
    git: &git2::Repository,
    id: &CommitId,
    blobs: &mut BTreeMap<ObjectId, (git2::Oid, Vec<ObjectId>)>,
) -> RemoteResult<BTreeMap<ObjectId, git2::Oid>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![id.0];
    while let Some(o) = stack.pop() {
        if out.contains_key(&o) {
            continue;
        }
        if let Some((oid, refs)) = blobs.get(&o) {
            out.insert(o, *oid);
            stack.extend(refs.iter().copied());
            continue;
        }
        let bytes = store.read_bytes(&o)?;
        let refs = match codec::decode(&bytes).map_err(|reason| StoreError::Corrupt { id: o, reason })? {
            Object::Commit(c) => vec![c.state.0],
            other => other.references(),
        };
        let oid = git.blob(&bytes)?;
        blobs.insert(o, (oid, refs.clone()));
        out.insert(o, oid);
        stack.extend(refs);
    }
    Ok(out)
}

fn signature(c: &Commit) -> RemoteResult<git2::Signature<'static>> {
    let email = c.author.email.clone().unwrap_or_else(|| "unknown@relic.invalid".into());
    let name = if c.author.name.is_empty() { "unknown".to_string() } else { c.author.name.clone() };
    Ok(git2::Signature::new(&name, &email, &git2::Time::new(c.time.seconds, c.time.offset_minutes))?)
}

/// The `relic.json` relic writes for commit `cid`: the exact bytes, so they can be compared.
pub fn relic_json(cid: CommitId, c: &Commit) -> RemoteResult<Vec<u8>> {
    let json = RelicJson {
        format: "relic-commit".into(),
        version: 1,
        id: cid,
        parents: c.parents.clone(),
        op: (&c.op).into(),
        state: c.state,
        result: c.result,
        author: c.author.to_string(),
        time: crate::json::format_time(c.time),
        message: c.message.clone(),
        relic_version: c.relic_version.clone(),
    };
    serde_json::to_vec_pretty(&json).map_err(|e| RemoteError::Refused(e.to_string()))
}

/// Writes the one git commit relic maps relic commit `cid` to, over the git commits `parents`
/// (those of `c.parents`, in order), reading objects from `store`. Deterministic: the same
/// commit, objects and parents always give the same git commit id.
fn write_git_commit(
    store: &dyn ObjectStore,
    git: &git2::Repository,
    cid: CommitId,
    c: &Commit,
    parents: &[git2::Oid],
    blobs: &mut BTreeMap<ObjectId, (git2::Oid, Vec<ObjectId>)>,
) -> RemoteResult<git2::Oid> {
    let tree = git.find_tree(write_git_tree(store, git, cid, c, blobs)?)?;
    let parents: Vec<git2::Commit> = parents.iter().map(|p| git.find_commit(*p)).collect::<Result<_, _>>()?;
    let sig = signature(c)?;
    let parent_refs: Vec<&git2::Commit> = parents.iter().collect();
    Ok(git.commit(None, &sig, &sig, &c.message, &tree, &parent_refs)?)
}

/// Writes the git tree of relic commit `cid`: `relic.json` and `objects/` (every object the
/// commit reaches).
fn write_git_tree(
    store: &dyn ObjectStore,
    git: &git2::Repository,
    cid: CommitId,
    c: &Commit,
    blobs: &mut BTreeMap<ObjectId, (git2::Oid, Vec<ObjectId>)>,
) -> RemoteResult<git2::Oid> {
    let mut fans: BTreeMap<String, git2::TreeBuilder> = BTreeMap::new();
    for (o, blob) in blobs_of(store, git, &cid, blobs)? {
        let h = o.to_hex();
        let fan = match fans.entry(h[..2].to_string()) {
            std::collections::btree_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::btree_map::Entry::Vacant(v) => v.insert(git.treebuilder(None)?),
        };
        fan.insert(&h[2..], blob, 0o100644)?;
    }
    let mut objects = git.treebuilder(None)?;
    for (name, fan) in fans {
        objects.insert(&name, fan.write()?, 0o040000)?;
    }
    let mut root = git.treebuilder(None)?;
    root.insert("relic.json", git.blob(&relic_json(cid, c)?)?, 0o100644)?;
    root.insert("objects", objects.write()?, 0o040000)?;
    Ok(root.write()?)
}

/// Maps a relic commit (and its ancestors) to git commits in the mapping repository.
fn map_commit(
    repo: &Repo,
    git: &git2::Repository,
    map: &mut BTreeMap<String, String>,
    id: CommitId,
) -> RemoteResult<git2::Oid> {
    let history = crate::history::walk::ancestors(repo.store(), &[id])?;
    let mut blobs = BTreeMap::new();
    for (cid, c) in history.into_iter().rev() {
        if map.contains_key(&cid.to_string()) {
            continue;
        }
        let parents: Vec<git2::Oid> = c
            .parents
            .iter()
            .map(|p| {
                let oid = map
                    .get(&p.to_string())
                    .ok_or_else(|| RemoteError::Refused(format!("parent {p} is not mapped")))?;
                Ok(git2::Oid::from_str(oid)?)
            })
            .collect::<RemoteResult<_>>()?;
        let oid = write_git_commit(repo.store(), git, cid, &c, &parents, &mut blobs)?;
        map.insert(cid.to_string(), oid.to_string());
    }
    let oid = map.get(&id.to_string()).ok_or_else(|| RemoteError::Refused(format!("{id} is not mapped")))?;
    Ok(git2::Oid::from_str(oid)?)
}

/// Returns the git commit id a relic commit maps to.
pub fn git_id(repo: &Repo, id: CommitId) -> RemoteResult<String> {
    let git = mapping_repo(repo)?;
    let mut map = read_map(repo);
    let oid = map_commit(repo, &git, &mut map, id)?;
    write_map(repo, &map)?;
    Ok(oid.to_string())
}

/// The network timeout when none is given: for connecting, and for each read and write.
pub const DEFAULT_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(60);

/// How much of a pack file libgit2 maps at once, and in all: the pages it maps count in the
/// process's memory, and by default it keeps a whole pack (hundreds of MB at 10M vertices)
/// mapped while a fetch reads it.
const PACK_WINDOW_BYTES: usize = 8 << 20;
const PACK_MAPPED_BYTES: usize = 64 << 20;

/// Sets libgit2's connect and read/write timeouts for every later fetch, push and clone, so a
/// server that accepts and never answers fails after `timeout` instead of hanging; and caps
/// how much of a pack it keeps mapped in memory (8 MiB windows, 64 MiB in all).
///
/// # Safety
/// libgit2 keeps these in process-wide variables without synchronisation: call this before
/// the process starts any other thread (the CLI does, right after parsing its arguments).
#[allow(unsafe_code)]
pub unsafe fn set_network_timeout(timeout: std::time::Duration) -> RemoteResult<()> {
    let ms = i32::try_from(timeout.as_millis()).unwrap_or(i32::MAX).max(1);
    // SAFETY: the caller guarantees no other thread exists (see above); the values are plain
    // integers libgit2 reads when it opens and uses a socket or maps a pack.
    unsafe {
        git2::opts::set_server_connect_timeout_in_milliseconds(ms)?;
        git2::opts::set_server_timeout_in_milliseconds(ms)?;
        git2::opts::set_mwindow_size(PACK_WINDOW_BYTES)?;
        git2::opts::set_mwindow_mapped_limit(PACK_MAPPED_BYTES)?;
    }
    Ok(())
}

/// Callbacks with the usual credentials: the ssh agent for ssh, git's credential helpers for
/// https, libgit2's defaults otherwise.
fn callbacks<'a>(progress: &'a dyn crate::progress::Progress) -> git2::RemoteCallbacks<'a> {
    let mut cb = git2::RemoteCallbacks::new();
    cb.credentials(|url, username, allowed| {
        if allowed.contains(git2::CredentialType::SSH_KEY) {
            return git2::Cred::ssh_key_from_agent(username.unwrap_or("git"));
        }
        if allowed.contains(git2::CredentialType::USER_PASS_PLAINTEXT) {
            let config = git2::Config::open_default()?;
            return git2::Cred::credential_helper(&config, url, username);
        }
        git2::Cred::default()
    });
    let started = std::cell::Cell::new(false);
    cb.transfer_progress(move |p| {
        if !started.get() && p.total_objects() > 0 {
            progress.start("transferring", p.total_objects() as u64);
            started.set(true);
        }
        progress.advance(0);
        if p.received_objects() == p.total_objects() && started.get() {
            progress.finish();
        }
        true
    });
    cb
}

/// What a push sent.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Pushed {
    /// `refs/heads/NAME` (or tags) and the git commit it points at.
    pub refs: Vec<(String, String)>,
    /// A remote on this machine whose `HEAD` named a branch it lacks (a new bare repository's
    /// `master`): the branch `HEAD` names now, the one pushed (`refs/heads/main`), and the
    /// name it had. A plain `git clone` then checks that branch out.
    pub head: Option<(String, String)>,
}

/// Pushes refs (full relic names, `refs/heads/main`) to the remote `remote` at `url`; `force`
/// allows non-fast-forwards. Once the remote took them, each branch pushed moves its
/// remote-tracking ref (`refs/remotes/REMOTE/BRANCH`) to what was pushed, in one transaction,
/// as git does: `relic branch -r` then shows the remote as the push left it.
pub fn push(
    repo: &Repo,
    remote: &str,
    url: &str,
    refs: &[String],
    force: bool,
    progress: &dyn crate::progress::Progress,
    ctx: &crate::repo::CommandContext,
) -> RemoteResult<Pushed> {
    let transport = check_remote(url)?;
    let mut tracking = Vec::new();
    for name in refs {
        let Some(branch) = name.strip_prefix(crate::history::refname::HEADS) else { continue };
        let full = crate::history::refs::RefName::remote_branch(remote, branch)
            .map_err(|e| RemoteError::Rejected(e.to_string()))?
            .to_string();
        if let Some(store::RefTarget::Commit(c)) = repo.read_ref(name)? {
            let old = repo.read_ref(&full)?;
            if old != Some(store::RefTarget::Commit(c)) {
                tracking.push(crate::repo::RefChange {
                    name: full,
                    expected: old,
                    new: Some(store::RefTarget::Commit(c)),
                });
            }
        }
    }
    let git = mapping_repo(repo)?;
    let mut map = read_map(repo);
    // Per ref: its name, the git commit it is to name, and whether it may move other than
    // forwards.
    let mut updates: Vec<(String, git2::Oid, bool)> = Vec::new();
    let mut pushed = Vec::new();
    for name in refs {
        let Some(store::RefTarget::Commit(c)) = repo.read_ref(name)? else {
            return Err(RemoteError::Rejected(format!("{name} does not exist here")));
        };
        let oid = map_commit(repo, &git, &mut map, c)?;
        git.reference(name, oid, true, "relic push")?;
        updates.push((name.clone(), oid, force));
        pushed.push((name.clone(), oid.to_string()));
    }
    write_map(repo, &map)?;
    repo.hooks().failpoints.hit("map");
    // The operation log travels too, under a ref of relic's own (replaced on every push).
    if let Some(name) = oplog_ref(repo)? {
        map_oplog(repo, &git, &name)?;
        let oid = git.refname_to_id(&name)?;
        updates.push((name, oid, true));
    }
    match &transport {
        Transport::Local(path) => push_local(&git, path, &updates)?,
        Transport::Network => push_network(&git, url, &updates, progress)?,
    }
    repo.hooks().failpoints.hit("push");
    if !tracking.is_empty() {
        repo.transact(&tracking, ctx)?;
    }
    // git's protocol has no way to set a server's HEAD; a folder's can be set directly. The
    // push is done by now: a HEAD that cannot be set is left as it was.
    let head = match &transport {
        Transport::Local(path) => point_head_at_pushed(path, refs).unwrap_or_default(),
        Transport::Network => None,
    };
    Ok(Pushed { refs: pushed, head })
}

/// The refusal of a push that would move `name` other than forwards.
fn would_drop(name: &str, detail: &str) -> RemoteError {
    RemoteError::Rejected(format!(
        "the remote has commits this push would drop ({name}{detail}); pull first, or push --force"
    ))
}

/// Pushes to a repository on this machine: the objects the pushed commits reach and its refs
/// do not go into one pack in its object database, then each ref moves by compare-and-swap
/// under the repository's lock on it — checked to be a fast-forward of the value it is swapped
/// from, unless forced. Two pushes at once therefore never both succeed when one would drop
/// the other's commits (git's local transport checks the refs it listed and then overwrites
/// them, so one of the two was lost).
fn push_local(
    git: &git2::Repository,
    path: &Path,
    updates: &[(String, git2::Oid, bool)],
) -> RemoteResult<()> {
    let target = git2::Repository::open(path)?;
    let mut walk = git.revwalk()?;
    for (_, oid, _) in updates {
        walk.push(*oid)?;
    }
    // What the target's refs reach (as far as this side has it) need not travel again.
    for r in target.references()? {
        if let Some(o) = r?.target() {
            if git.find_commit(o).is_ok() {
                walk.hide(o)?;
            }
        }
    }
    let mut pack = git.packbuilder()?;
    pack.insert_walk(&mut walk)?;
    write_pack(&mut pack, &target.odb()?)?.map_err(|e| {
        RemoteError::Git(git2::Error::from_str(&format!("cannot write to {}: {e}", path.display())))
    })?;
    for (name, new, force) in updates {
        // Another writer may move the ref between the read and the swap: then read it again.
        let mut attempts = 0;
        loop {
            attempts += 1;
            let current = match target.find_reference(name) {
                Ok(r) => Some(r.target().ok_or_else(|| would_drop(name, ": it is a symbolic ref there"))?),
                Err(e) if e.code() == git2::ErrorCode::NotFound => None,
                Err(e) => return Err(e.into()),
            };
            let swapped = match current {
                Some(cur) if cur == *new => break,
                Some(cur) => {
                    if !force && !target.graph_descendant_of(*new, cur).unwrap_or(false) {
                        return Err(would_drop(name, &format!(": it is at {cur} there")));
                    }
                    target.reference_matching(name, *new, true, cur, "relic push").map(|_| ())
                }
                None => target.reference(name, *new, false, "relic push").map(|_| ()),
            };
            match swapped {
                Ok(()) => break,
                Err(e)
                    if attempts < 20
                        && matches!(
                            e.code(),
                            git2::ErrorCode::Modified | git2::ErrorCode::Exists | git2::ErrorCode::Locked
                        ) =>
                {
                    std::thread::sleep(std::time::Duration::from_millis(10 * attempts));
                }
                Err(e) => return Err(e.into()),
            }
        }
    }
    Ok(())
}

/// Writes what `pack` holds into `odb` as one pack (nothing when it is empty) and returns its
/// size in bytes. A failure to write the pack's bytes is the inner `Err`, for the caller to
/// word; git's own errors (reading an object, indexing the pack) are the outer one.
fn write_pack(
    pack: &mut git2::PackBuilder<'_>,
    odb: &git2::Odb<'_>,
) -> RemoteResult<Result<u64, std::io::Error>> {
    if pack.object_count() == 0 {
        return Ok(Ok(0));
    }
    let mut writer = odb.packwriter()?;
    let (mut bytes, mut failed) = (0u64, None);
    pack.foreach(|chunk| {
        bytes += chunk.len() as u64;
        std::io::Write::write_all(&mut writer, chunk).map_err(|e| failed = Some(e)).is_ok()
    })?;
    if let Some(e) = failed {
        return Ok(Err(e));
    }
    writer.commit()?;
    Ok(Ok(bytes))
}

/// Pushes to a git server, which moves each ref by compare-and-swap itself.
fn push_network(
    git: &git2::Repository,
    url: &str,
    updates: &[(String, git2::Oid, bool)],
    progress: &dyn crate::progress::Progress,
) -> RemoteResult<()> {
    let specs: Vec<String> = updates
        .iter()
        .map(|(name, _, force)| format!("{}{name}:{name}", if *force { "+" } else { "" }))
        .collect();
    let mut remote = git.remote_anonymous(url)?;
    let rejected = std::rc::Rc::new(std::cell::RefCell::new(Vec::new()));
    let sink = rejected.clone();
    let mut cb = callbacks(progress);
    cb.push_update_reference(|refname, status| {
        if let Some(s) = status {
            sink.borrow_mut().push(format!("{refname}: {s}"));
        }
        Ok(())
    });
    let mut opts = git2::PushOptions::new();
    opts.remote_callbacks(cb);
    let specs_ref: Vec<&str> = specs.iter().map(String::as_str).collect();
    remote.push(&specs_ref, Some(&mut opts)).map_err(|e| {
        if e.code() == git2::ErrorCode::NotFastForward || e.message().contains("fast-forward") {
            RemoteError::Rejected(format!(
                "the remote has commits this push would drop ({}); pull first, or push --force",
                e.message()
            ))
        } else {
            RemoteError::Git(e)
        }
    })?;
    drop(remote);
    let r = rejected.borrow().clone();
    if !r.is_empty() {
        return Err(RemoteError::Rejected(format!(
            "the remote refused {}; pull first, or push --force",
            r.join(", ")
        )));
    }
    Ok(())
}

/// Points the `HEAD` of the bare repository at `path` at a branch just pushed (`main` when it
/// is among them), when `HEAD` names a branch the repository lacks: `git init --bare` names
/// `master`, relic pushes `main`, and a plain `git clone` of it would check nothing out.
/// A `HEAD` that names a branch there, or a repository with a work tree, is left alone.
/// Returns the branch named now and the one named before.
fn point_head_at_pushed(path: &Path, refs: &[String]) -> RemoteResult<Option<(String, String)>> {
    let target = git2::Repository::open_bare(path)?;
    if !target.is_bare() {
        return Ok(None);
    }
    let head = target.find_reference("HEAD")?;
    let Some(named) = head.symbolic_target().map(str::to_string) else { return Ok(None) };
    if target.find_reference(&named).is_ok() {
        return Ok(None);
    }
    let heads = || refs.iter().filter(|r| r.starts_with(crate::history::refname::HEADS));
    let Some(branch) = heads().find(|r| r.as_str() == "refs/heads/main").or_else(|| heads().next()) else {
        return Ok(None);
    };
    if target.find_reference(branch).is_err() {
        return Ok(None);
    }
    target.set_head(branch)?;
    Ok(Some((branch.clone(), named)))
}

/// What a fetch brought.
#[derive(Debug, Clone, PartialEq)]
pub struct Fetched {
    /// Remote refs (`heads/main`, `tags/v1`) and the relic commit each names.
    pub refs: Vec<(String, CommitId)>,
    /// Relic commits imported.
    pub commits: usize,
    /// Objects imported.
    pub objects: usize,
    /// The operation logs the remote holds, per author, checked.
    pub oplogs: Vec<(String, Vec<OplogJson>)>,
    /// Bytes the transfers of this fetch received (libgit2's `received_bytes`). 0 with objects
    /// imported when every git object was in the mapping repository already: a fetch from a
    /// path copies a ref's whole history, of which a first-parent fetch keeps only the path,
    /// and a later `--deepen` finds the rest there without a transfer.
    pub bytes: u64,
    /// The commits left out (parents of the oldest commits fetched), when the fetch was partial.
    pub shallow: Vec<CommitId>,
    /// Every commit the repository lacks on purpose after this fetch: what
    /// [`Repo::land_fetch`] records with the refs.
    pub shallow_after: std::collections::BTreeSet<CommitId>,
    /// Refs of the remote left out because git refuses their names (`refs/tags/a..b`, or a
    /// name that is not UTF-8), as the remote spells them; the caller warns of each.
    pub skipped: Vec<String>,
}

/// What a fetch asks for: everything (the default), or one branch or tag, and how deep.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FetchScope {
    /// Only these remote refs (`heads/NAME`, `tags/NAME`, or a bare name: the tag, else the
    /// branch), with the operation logs; empty: every branch and tag.
    pub only: Vec<String>,
    /// At most this many commits deep from the tips (a partial clone for a reviewer);
    /// needs a git server (git://, ssh://, https://): fetching from a path brings everything.
    pub depth: Option<u32>,
    /// This many commits deeper than the history here already goes.
    pub deepen: Option<u32>,
    /// Only the first-parent path of each ref (a reviewer's clone of a revision): a merge's
    /// other parents are left out like the oldest commit's parent, and history ends there.
    /// Implied by `depth` and `deepen`.
    pub first_parent: bool,
}

impl FetchScope {
    /// Refuses a scope that fetches nothing (`--depth 0`, `--deepen 0`), naming the value:
    /// checked before anything is written.
    pub fn check(&self) -> RemoteResult<()> {
        if self.depth == Some(0) {
            return Err(RemoteError::BadValue(
                "--depth 0: a depth of 0 commits fetches nothing; give 1 or more".into(),
            ));
        }
        if self.deepen == Some(0) {
            return Err(RemoteError::BadValue(
                "--deepen 0: deepening by 0 commits fetches nothing; give 1 or more".into(),
            ));
        }
        Ok(())
    }

    /// Deepens the history here by `n` commits: the same refs again (the branches tracked from
    /// `remote` and the tags), `n` commits deeper than the deepest of them goes now.
    pub fn deepen_here(repo: &Repo, remote: &str, n: u32) -> RemoteResult<FetchScope> {
        let mut only = Vec::new();
        for (name, _) in repo.list_refs(&format!("refs/remotes/{remote}/"))? {
            if let Some(b) = name.strip_prefix(&format!("refs/remotes/{remote}/")) {
                only.push(format!("heads/{b}"));
            }
        }
        for (name, _) in repo.list_refs("refs/tags/")? {
            if let Some(t) = name.strip_prefix("refs/") {
                only.push(t.to_string());
            }
        }
        Ok(FetchScope { only, depth: None, deepen: Some(n), first_parent: true })
    }
}

/// The largest `relic.json` or `oplog.json` read from a remote (pretty JSON of the largest commit).
const MAX_JSON_BYTES: usize = 4 * (16 << 20);

/// Reads a blob of a fetched tree, refusing it before it is read whole when it is larger than
/// `limit` or is not a blob.
fn read_blob_bounded(
    git: &git2::Repository,
    oid: git2::Oid,
    limit: usize,
    what: &dyn Fn() -> String,
) -> RemoteResult<Vec<u8>> {
    let (size, kind) = git.odb()?.read_header(oid)?;
    if kind != git2::ObjectType::Blob {
        return Err(RemoteError::Refused(format!("{} is a git {kind}, not a file", what())));
    }
    if size > limit {
        return Err(RemoteError::Refused(format!(
            "{} holds {size} bytes, more than relic ever writes there ({limit})",
            what()
        )));
    }
    Ok(git.find_blob(oid)?.content().to_vec())
}

/// Checks a fetched ref's short name (`heads/B`, `tags/T`, or an operation-log author).
fn check_remote_ref(name: &str) -> RemoteResult<()> {
    use crate::history::refs::{RefName, check_component};
    let checked = if let Some(b) = name.strip_prefix("heads/") {
        RefName::branch(b).map(|_| ())
    } else if let Some(t) = name.strip_prefix("tags/") {
        RefName::tag(t).map(|_| ())
    } else if let Some(w) = name.strip_prefix("relic/oplog/") {
        check_component("operation-log", w)
    } else {
        return Err(RemoteError::Refused(format!(
            "the remote offers refs/{name}, which relic does not fetch"
        )));
    };
    checked.map_err(|e| {
        RemoteError::Refused(format!("the remote offers refs/{name}, a name relic refuses: {e}"))
    })
}

/// What a fetch verifies once per git commit and keeps for the commits after it.
struct Verifier<'a> {
    repo: &'a Repo,
    git: &'a git2::Repository,
    staged: Staged,
    /// The relic → git mapping, growing as commits are verified.
    map: BTreeMap<String, String>,
    /// git commits known to be exactly what relic writes, with their relic commit.
    known: BTreeMap<git2::Oid, CommitId>,
    /// git blobs already checked, with the object they hold.
    blobs: BTreeMap<git2::Oid, ObjectId>,
    /// The builder's cache of object blobs.
    written: BTreeMap<ObjectId, (git2::Oid, Vec<ObjectId>)>,
    new_commits: Vec<CommitId>,
    /// git commits the transfer left without their parents (the mapping repository's shallow list).
    shallow_git: std::collections::BTreeSet<git2::Oid>,
    /// A first-parent fetch: a commit's parents that did not come are left out on purpose.
    first_parent: bool,
    /// Relic commits left out: parents of shallow commits.
    boundary: std::collections::BTreeSet<CommitId>,
}

impl Verifier<'_> {
    fn overlay(&self) -> Overlay<'_> {
        Overlay { staged: &self.staged, local: self.repo.store() }
    }

    /// The objects this fetch brings, each after the objects it names (a commit after its
    /// state and its parents): the order they reach the store in, so an interrupted import
    /// never leaves an object naming a missing one.
    fn import_order(&self) -> Vec<ObjectId> {
        let mut order = Vec::with_capacity(self.staged.ids.len());
        let mut done = std::collections::BTreeSet::new();
        for c in &self.new_commits {
            // Depth first, an object once all it names is placed.
            let mut stack = vec![(c.0, false)];
            while let Some((o, expanded)) = stack.pop() {
                if expanded {
                    if self.staged.ids.contains(&o) {
                        order.push(o);
                    }
                    continue;
                }
                if !done.insert(o) {
                    continue;
                }
                stack.push((o, true));
                for r in self.written.get(&o).map(|(_, refs)| refs.as_slice()).unwrap_or_default() {
                    if !done.contains(r) {
                        stack.push((*r, false));
                    }
                }
            }
        }
        // Anything a check read that no new commit reaches (none, for what relic writes).
        let placed: std::collections::BTreeSet<ObjectId> = order.iter().copied().collect();
        order.extend(self.staged.ids.iter().filter(|o| !placed.contains(*o)));
        order
    }

    /// The git commit relic writes for relic commit `p`, when it is verified or local.
    fn git_of(&mut self, p: CommitId) -> RemoteResult<Option<git2::Oid>> {
        if let Some(o) = self.map.get(&p.to_string()) {
            return Ok(Some(git2::Oid::from_str(o)?));
        }
        if self.repo.store().contains(&p.0) {
            return Ok(Some(map_commit(self.repo, self.git, &mut self.map, p)?));
        }
        Ok(None)
    }

    /// Checks one fetched git commit (its parents are checked already): every blob hashes to
    /// its name and decodes, the tree holds exactly the objects the commit reaches, and the git
    /// commit is the one relic writes for it. Returns the relic commit.
    fn verify(&mut self, gc: &git2::Commit) -> RemoteResult<CommitId> {
        if let Some(id) = self.known.get(&gc.id()) {
            return Ok(*id);
        }
        let at = gc.id();
        let refuse = |msg: String| RemoteError::Refused(format!("git commit {at}: {msg}"));
        let tree = gc.tree()?;
        let json_entry = tree.get_name("relic.json").ok_or_else(|| refuse("it has no relic.json".into()))?;
        let json_bytes = read_blob_bounded(self.git, json_entry.id(), MAX_JSON_BYTES, &|| {
            format!("git commit {at}: relic.json")
        })?;
        let rj: RelicJson = serde_json::from_slice(&json_bytes)
            .map_err(|e| refuse(format!("relic.json is unreadable: {e}")))?;
        // Every object in the tree: a blob named by its blake3 id that hashes to it and decodes.
        let objects = tree.get_name("objects").ok_or_else(|| refuse("it has no objects folder".into()))?;
        let objects = objects
            .to_object(self.git)?
            .peel_to_tree()
            .map_err(|_| refuse("objects is not a folder".into()))?;
        let mut present: BTreeMap<ObjectId, git2::Oid> = BTreeMap::new();
        for fan in objects.iter() {
            let fan_name = fan.name().unwrap_or("").to_string();
            let fan_tree = fan
                .to_object(self.git)?
                .peel_to_tree()
                .map_err(|_| refuse(format!("objects/{fan_name} is not a folder")))?;
            for e in fan_tree.iter() {
                let path = format!("objects/{fan_name}/{}", e.name().unwrap_or(""));
                let id = ObjectId::from_hex(&format!("{fan_name}{}", e.name().unwrap_or("")))
                    .filter(|_| fan_name.len() == 2)
                    .ok_or_else(|| refuse(format!("{path} is not named by an object id")))?;
                match self.blobs.get(&e.id()) {
                    Some(known) if *known == id => {}
                    Some(known) => {
                        return Err(refuse(format!("{path} holds object {known}, not {id}")));
                    }
                    None => {
                        let bytes = read_blob_bounded(self.git, e.id(), codec::MAX_OBJECT_BYTES, &|| {
                            format!("git commit {at}: {path}")
                        })?;
                        let actual = codec::id_of(&bytes);
                        if actual != id {
                            return Err(refuse(format!(
                                "{path}: object {id} does not hash to its name (its content hashes to {actual})"
                            )));
                        }
                        codec::decode(&bytes)
                            .map_err(|e| refuse(format!("{path}: object {id} does not decode: {e}")))?;
                        if !self.repo.store().contains(&id) {
                            self.staged.write_bytes(&id, &bytes)?;
                        }
                        self.blobs.insert(e.id(), id);
                    }
                }
                present.insert(id, e.id());
            }
        }
        if !present.contains_key(&rj.id.0) {
            return Err(refuse(format!("relic.json names commit {}, which its objects do not hold", rj.id)));
        }
        let c = store::read_commit(&self.overlay(), &rj.id).map_err(|e| refuse(format!("{e}")))?;
        // relic.json must be what relic writes for that commit object.
        let expected_json = relic_json(rj.id, &c)?;
        if expected_json != json_bytes {
            let got: serde_json::Value = serde_json::from_slice(&json_bytes).unwrap_or_default();
            let want: serde_json::Value = serde_json::from_slice(&expected_json).unwrap_or_default();
            let mut fields: Vec<String> = Vec::new();
            if let (Some(g), Some(w)) = (got.as_object(), want.as_object()) {
                for k in g.keys().chain(w.keys()) {
                    if g.get(k) != w.get(k) && !fields.contains(k) {
                        fields.push(k.clone());
                    }
                }
            }
            return Err(refuse(format!(
                "relic.json disagrees with commit object {} in {}",
                rj.id,
                if fields.is_empty() { "its layout".to_string() } else { fields.join(", ") }
            )));
        }
        // Exactly the objects the commit reaches, no more.
        let overlay = Overlay { staged: &self.staged, local: self.repo.store() };
        let expected = blobs_of(&overlay, self.git, &rj.id, &mut self.written).map_err(|e| match e {
            RemoteError::Store(StoreError::NotFound { id }) => {
                let h = id.to_hex();
                refuse(format!("objects/{}/{} is missing (commit {} needs it)", &h[..2], &h[2..], rj.id))
            }
            other => refuse(other.to_string()),
        })?;
        let path = |o: &ObjectId| {
            let h = o.to_hex();
            format!("objects/{}/{}", &h[..2], &h[2..])
        };
        if let Some(missing) = expected.keys().find(|o| !present.contains_key(*o)) {
            return Err(refuse(format!("{} is missing (commit {} needs it)", path(missing), rj.id)));
        }
        if let Some(extra) = present.keys().find(|o| !expected.contains_key(*o)) {
            return Err(refuse(format!("{} is not part of commit {}", path(extra), rj.id)));
        }
        // Its parents: those here (verified or local) exactly the git commits relic writes for
        // them; the others left out, when this fetch or the transfer left them out.
        let actual_parents = header_parents(gc)?;
        let mut parents = Vec::with_capacity(c.parents.len());
        let mut missing = Vec::new();
        for p in &c.parents {
            match self.git_of(*p)? {
                Some(o) => parents.push(Some(o)),
                None if self.first_parent || self.shallow_git.contains(&at) => {
                    parents.push(None);
                    missing.push(*p);
                }
                None => {
                    return Err(refuse(format!(
                        "parent {p} of commit {} is missing (neither fetched nor here)",
                        rj.id
                    )));
                }
            }
        }
        let agree = actual_parents.len() == parents.len()
            && actual_parents.iter().zip(&parents).all(|(a, p)| p.is_none_or(|p| p == *a));
        if !agree {
            let list = |v: &mut dyn Iterator<Item = String>| v.collect::<Vec<_>>().join(", ");
            return Err(refuse(format!(
                "its git parents are [{}], but commit {} has parents [{}] (git [{}])",
                list(&mut actual_parents.iter().map(|o| o.to_string())),
                rj.id,
                list(&mut c.parents.iter().map(|p| p.to_string())),
                list(&mut parents.iter().map(|o| o.map_or("not here".to_string(), |o| o.to_string())))
            )));
        }
        if !missing.is_empty() {
            return self.verify_boundary(gc, rj.id, &c, &tree, &missing);
        }
        let parents: Vec<git2::Oid> = parents.into_iter().flatten().collect();
        // Finally the whole commit (tree, author, time, message) must be relic's own.
        let store = Overlay { staged: &self.staged, local: self.repo.store() };
        let expected = write_git_commit(&store, self.git, rj.id, &c, &parents, &mut self.written)?;
        if expected != at {
            let want = self.git.find_commit(expected)?;
            let what = if want.tree_id() != tree.id() {
                "its tree (a file, mode or name under objects/)"
            } else if want.message_bytes() != gc.message_bytes() {
                "its message"
            } else {
                "its author, committer or time"
            };
            return Err(refuse(format!(
                "it is not the git commit relic writes for commit {} ({expected}): {what} differs",
                rj.id
            )));
        }
        self.map.insert(rj.id.to_string(), at.to_string());
        self.known.insert(at, rj.id);
        self.new_commits.push(rj.id);
        Ok(rj.id)
    }

    /// Checks a commit a partial fetch brought without some of its parents, `missing` (its
    /// tree, relic.json and the git parents of the parents here are checked already): every
    /// other part of the git commit (tree, author, committer, time, message, no other header)
    /// exactly what relic writes. The missing parents are recorded as left out.
    fn verify_boundary(
        &mut self,
        gc: &git2::Commit,
        id: CommitId,
        c: &Commit,
        tree: &git2::Tree,
        missing: &[CommitId],
    ) -> RemoteResult<CommitId> {
        let at = gc.id();
        let refuse = |msg: String| RemoteError::Refused(format!("git commit {at}: {msg}"));
        let store = Overlay { staged: &self.staged, local: self.repo.store() };
        let expected_tree = write_git_tree(&store, self.git, id, c, &mut self.written)?;
        let sig = signature(c)?;
        let same = |s: git2::Signature<'_>| {
            s.name_bytes() == sig.name_bytes()
                && s.email_bytes() == sig.email_bytes()
                && s.when().seconds() == sig.when().seconds()
                && s.when().offset_minutes() == sig.when().offset_minutes()
        };
        let headers_ok =
            gc.raw_header_bytes().split(|&b| b == b'\n').filter(|l| !l.is_empty()).all(|l| {
                [&b"tree "[..], b"parent ", b"author ", b"committer "].iter().any(|h| l.starts_with(h))
            });
        let what = if expected_tree != tree.id() {
            Some("its tree (a file, mode or name under objects/)")
        } else if gc.message_bytes() != c.message.as_bytes() {
            Some("its message")
        } else if !same(gc.author()) || !same(gc.committer()) {
            Some("its author, committer or time")
        } else if !headers_ok {
            Some("its headers")
        } else {
            None
        };
        if let Some(what) = what {
            return Err(refuse(format!(
                "it is not the git commit relic writes for commit {id}: {what} differs"
            )));
        }
        self.boundary.extend(missing.iter().copied());
        self.map.insert(id.to_string(), at.to_string());
        self.known.insert(at, id);
        self.new_commits.push(id);
        Ok(id)
    }
}

/// The refs `remote` offers (`refs/heads/main`, `refs/tags/v1`, ...).
fn remote_refs(
    remote: &mut git2::Remote<'_>,
    progress: &dyn crate::progress::Progress,
) -> RemoteResult<std::collections::BTreeSet<String>> {
    let conn = remote.connect_auth(git2::Direction::Fetch, Some(callbacks(progress)), None)?;
    let names = conn.list()?.iter().map(|h| h.name().to_string()).collect();
    drop(conn);
    Ok(names)
}

/// The remote ref a bare name means: the tag of that name, else the branch.
fn resolve_remote_ref(
    names: &std::collections::BTreeSet<String>,
    name: &str,
    url: &str,
) -> RemoteResult<String> {
    ["tags", "heads"]
        .iter()
        .map(|kind| format!("{kind}/{name}"))
        .find(|r| names.contains(&format!("refs/{r}")))
        .ok_or_else(|| RemoteError::BadValue(format!("{url} has no tag or branch named {name:?}")))
}

/// The parents a git commit's header names, in order: a shallow commit's too, which git
/// otherwise hides.
fn header_parents(gc: &git2::Commit<'_>) -> RemoteResult<Vec<git2::Oid>> {
    gc.raw_header_bytes()
        .split(|&b| b == b'\n')
        .filter_map(|l| l.strip_prefix(b"parent "))
        .map(|h| {
            std::str::from_utf8(h).ok().and_then(|h| git2::Oid::from_str(h).ok()).ok_or_else(|| {
                RemoteError::Refused(format!(
                    "git commit {}: a parent line names {:?}, not a commit id",
                    gc.id(),
                    String::from_utf8_lossy(h)
                ))
            })
        })
        .collect()
}

/// The mapping repository's shallow list: git commits fetched without their parents.
fn shallow_git(git: &git2::Repository) -> std::collections::BTreeSet<git2::Oid> {
    std::fs::read_to_string(git.path().join("shallow"))
        .map(|t| t.lines().filter_map(|l| git2::Oid::from_str(l.trim()).ok()).collect())
        .unwrap_or_default()
}

/// How many commits deep the history here goes along first parents, from the deepest ref.
fn local_depth(repo: &Repo) -> RemoteResult<u32> {
    let mut deepest = 0usize;
    for (_, c) in repo.list_refs("refs/")? {
        deepest = deepest.max(crate::history::walk::first_parents(repo.store(), c)?.len());
    }
    Ok(u32::try_from(deepest).unwrap_or(u32::MAX))
}

/// Fetches `url` into the mapping repository under `refs/relic-fetch/*` and verifies what came
/// before anything is written to the local store: ref names are valid, every git commit is
/// exactly the one relic writes for its relic commit (every blob hashes to its name and
/// decodes, the tree holds exactly the objects the commit reaches, relic.json, parents, author,
/// time and message match), every parent is present, the operation logs check out, and
/// (unless `no_verify`) every new commit re-evaluates to its result hash. Only then are the
/// objects written. Refs are left to the caller.
pub fn fetch(
    repo: &Repo,
    url: &str,
    no_verify: bool,
    progress: &dyn crate::progress::Progress,
) -> RemoteResult<Fetched> {
    fetch_scoped(repo, url, &FetchScope::default(), no_verify, progress)
}

/// How relic reaches a remote: the transports its git library has.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Transport {
    /// A git repository on this machine: a path or a `file://` URL (git's local transport).
    Local(PathBuf),
    /// A git server: `git://`, `ssh://` (or scp-like `user@host:path`), `http://`, `https://`.
    Network,
}

/// The URL schemes relic pushes and fetches through, besides paths and scp-like
/// `user@host:path` (which is ssh).
pub const SCHEMES: [&str; 7] = ["file", "git", "ssh", "ssh+git", "git+ssh", "http", "https"];

/// What the refusal of a URL says relic accepts.
const ACCEPTED: &str =
    "give a path, or a file://, git://, ssh://, http:// or https:// URL, or user@host:path";

/// The transport `url` names, or a [`RemoteError::BadValue`] naming it when it is none relic
/// has (`ftp://`, an empty URL). A URL with `://` is named by its scheme (any case); without,
/// a colon before any slash makes it scp-like (`[user@]host:path`, ssh), as git reads it,
/// and anything else is a path. Whether a path exists is [`check_remote`]'s question.
pub fn transport(url: &str) -> RemoteResult<Transport> {
    if url.trim().is_empty() {
        return Err(RemoteError::BadValue(format!("an empty remote URL; {ACCEPTED}")));
    }
    if let Some((scheme, rest)) = url.split_once("://") {
        let scheme = scheme.to_ascii_lowercase();
        if scheme == "file" {
            let path = rest.strip_prefix("localhost").unwrap_or(rest);
            if !path.starts_with('/') {
                return Err(RemoteError::BadValue(format!(
                    "{url}: a file:// URL names an absolute path (file:///srv/specimen.git)"
                )));
            }
            return Ok(Transport::Local(PathBuf::from(path)));
        }
        if SCHEMES.contains(&scheme.as_str()) {
            return Ok(Transport::Network);
        }
        return Err(RemoteError::BadValue(format!(
            "{url}: relic cannot push or fetch through {scheme}://; {ACCEPTED}"
        )));
    }
    // An existing folder is a path whatever its name holds.
    if Path::new(url).is_dir() {
        return Ok(Transport::Local(PathBuf::from(url)));
    }
    if let Some((host, path)) = url.split_once(':').filter(|(host, _)| !host.contains('/')) {
        let host = host.rsplit('@').next().unwrap_or(host);
        if host.is_empty() || path.is_empty() {
            return Err(RemoteError::BadValue(format!(
                "{url}: an scp-like URL names a host and a path (user@host:path); {ACCEPTED}"
            )));
        }
        return Ok(Transport::Network);
    }
    Ok(Transport::Local(PathBuf::from(url)))
}

/// [`transport`], and for a remote on this machine that its folder is there and holds a git
/// repository: otherwise a [`RemoteError::BadValue`] naming the path, before anything is sent.
pub fn check_remote(url: &str) -> RemoteResult<Transport> {
    let t = transport(url)?;
    if let Transport::Local(path) = &t {
        let shown = if url == path.display().to_string() {
            url.to_string()
        } else {
            format!("{url} ({})", path.display())
        };
        if !path.exists() {
            return Err(RemoteError::BadValue(format!(
                "{shown} does not exist; a remote on this machine is the folder of a git repository"
            )));
        }
        if !path.is_dir() {
            return Err(RemoteError::BadValue(format!(
                "{shown} is a file, not the folder of a git repository"
            )));
        }
        if git2::Repository::open(path).is_err() {
            return Err(RemoteError::BadValue(format!(
                "{shown} is not a git repository (`git init --bare` makes an empty one to push to)"
            )));
        }
    }
    Ok(t)
}

/// [`fetch`] of what `scope` asks for. A partial fetch checks the commits it brings the same
/// way; the parents it leaves out are recorded (`Repo::shallow`), and history ends there.
///
/// A first-parent fetch (`scope.first_parent`, `depth` or `deepen`) brings each ref's tip, then
/// its first parent, and so on, one commit at a time by id, so a merge's other lines never
/// travel. A server that does not hand out commits by id (git's
/// `uploadpack.allowReachableSHA1InWant` off) sends the ref as deep as asked along every
/// parent instead; either way only the first-parent path is checked and kept.
///
/// A fetch that fails or is refused leaves the mapping repository as it found it: the packs the
/// transfer wrote are removed and `FETCH_HEAD` and the shallow list restored, so "the local
/// repository is unchanged" holds for every file under `.relic`. A crash before that leaves
/// only a pack no ref names, which changes nothing relic reads.
pub fn fetch_scoped(
    repo: &Repo,
    url: &str,
    scope: &FetchScope,
    no_verify: bool,
    progress: &dyn crate::progress::Progress,
) -> RemoteResult<Fetched> {
    scope.check()?;
    check_remote(url)?;
    let git = mapping_repo(repo)?;
    let before = MappingFiles::read(&git);
    let result = fetch_into_mapping(repo, &git, url, scope, no_verify, progress);
    if result.is_err() {
        before.restore(&git)?;
    }
    result
}

/// What a failed fetch must put back in the mapping repository: its pack files, `FETCH_HEAD`
/// and the shallow list.
struct MappingFiles {
    packs: std::collections::BTreeSet<std::ffi::OsString>,
    files: Vec<(&'static str, Option<Vec<u8>>)>,
}

impl MappingFiles {
    const RESTORED: [&'static str; 2] = ["FETCH_HEAD", "shallow"];

    fn pack_names(git: &git2::Repository) -> std::collections::BTreeSet<std::ffi::OsString> {
        std::fs::read_dir(git.path().join("objects").join("pack"))
            .map(|d| d.filter_map(|e| e.ok().map(|e| e.file_name())).collect())
            .unwrap_or_default()
    }

    fn read(git: &git2::Repository) -> MappingFiles {
        MappingFiles {
            packs: Self::pack_names(git),
            files: Self::RESTORED.iter().map(|n| (*n, std::fs::read(git.path().join(n)).ok())).collect(),
        }
    }

    /// The files as they were (each atomically), then the new packs removed: index first, so
    /// no index ever names a missing pack.
    fn restore(&self, git: &git2::Repository) -> RemoteResult<()> {
        let io = |action: &'static str, path: PathBuf| {
            move |e: std::io::Error| RemoteError::Store(StoreError::Io { action, path, source: e })
        };
        for (name, old) in &self.files {
            let path = git.path().join(name);
            let now = std::fs::read(&path).ok();
            if now == *old {
                continue;
            }
            match old {
                Some(bytes) => crate::io::atomic_write(&path, |w| w.write_all(bytes))
                    .map_err(io("write", path.clone()))?,
                None => std::fs::remove_file(&path).map_err(io("remove", path.clone()))?,
            }
        }
        let dir = git.path().join("objects").join("pack");
        let mut new: Vec<_> = Self::pack_names(git).difference(&self.packs).cloned().collect();
        new.sort_by_key(|n| !n.to_string_lossy().ends_with(".idx"));
        for name in new {
            let path = dir.join(&name);
            std::fs::remove_file(&path).map_err(io("remove", path.clone()))?;
        }
        crate::io::sync_dir(&dir);
        Ok(())
    }
}

/// [`fetch_scoped`] into the mapping repository `git`.
fn fetch_into_mapping(
    repo: &Repo,
    git: &git2::Repository,
    url: &str,
    scope: &FetchScope,
    no_verify: bool,
    progress: &dyn crate::progress::Progress,
) -> RemoteResult<Fetched> {
    let mut remote = git.remote_anonymous(url)?;
    // What an earlier fetch left is not what this remote holds.
    let clear = |git: &git2::Repository| -> RemoteResult<()> {
        for glob in ["refs/relic-fetch/*", "refs/relic-fetch-oplog/*", "refs/relic-fetch-chain/*"] {
            for r in git.references_glob(glob)? {
                r?.delete()?;
            }
        }
        Ok(())
    };
    clear(git)?;
    let depth = match (scope.depth, scope.deepen) {
        (Some(d), _) => Some(d),
        (None, Some(n)) => Some(local_depth(repo)?.saturating_add(n)),
        (None, None) => None,
    };
    let first_parent = scope.first_parent || depth.is_some();
    let bare = |n: &String| !(n.starts_with("heads/") || n.starts_with("tags/"));
    let offered = if scope.only.iter().any(bare) || (first_parent && scope.only.is_empty()) {
        Some(remote_refs(&mut remote, progress)?)
    } else {
        None
    };
    let mut resolved = Vec::new();
    for n in &scope.only {
        let name = match &offered {
            Some(names) if bare(n) => resolve_remote_ref(names, n, url)?,
            _ => n.clone(),
        };
        check_remote_ref(&name)?;
        resolved.push(name);
    }
    if first_parent && scope.only.is_empty() {
        // Every branch and tag, each along its own first parents.
        for full in offered.iter().flatten() {
            if let Some(n) = full
                .strip_prefix("refs/")
                .filter(|n| (n.starts_with("heads/") || n.starts_with("tags/")) && !n.ends_with("^{}"))
            {
                check_remote_ref(n)?;
                resolved.push(n.to_string());
            }
        }
    }
    // A fetch from a path or file:// (`local_transfer`) is never shallow: it copies the ref's
    // history whole, which costs no network, and only the first-parent path is checked and kept.
    let local = match transport(url)? {
        Transport::Local(path) => Some(path),
        Transport::Network => None,
    };
    let skipped = std::cell::RefCell::new(std::collections::BTreeSet::new());
    let transfer = |remote: &mut git2::Remote<'_>, specs: &[String], depth: Option<u32>| {
        if let Some(path) = &local {
            return local_transfer(git, path, url, specs, &mut skipped.borrow_mut());
        }
        let mut opts = git2::FetchOptions::new();
        opts.remote_callbacks(callbacks(progress));
        if let Some(d) = depth {
            opts.depth(i32::try_from(d).unwrap_or(i32::MAX));
        }
        let specs: Vec<&str> = specs.iter().map(String::as_str).collect();
        remote
            .fetch(&specs, Some(&mut opts), None)
            .map(|()| remote.stats().received_bytes() as u64)
            .map_err(RemoteError::from)
    };
    let spec = |n: &String| format!("+refs/{n}:refs/relic-fetch/{n}");
    let mut specs: Vec<String> = resolved.iter().map(spec).collect();
    if resolved.is_empty() && !first_parent {
        specs.push("+refs/heads/*:refs/relic-fetch/heads/*".into());
        specs.push("+refs/tags/*:refs/relic-fetch/tags/*".into());
    }
    specs.push("+refs/relic/oplog/*:refs/relic-fetch-oplog/*".into());
    let mut bytes = transfer(&mut remote, &specs, if first_parent { Some(1) } else { depth })?;
    for name in &resolved {
        if git.find_reference(&format!("refs/relic-fetch/{name}")).is_err() {
            clear(git)?;
            return Err(RemoteError::BadValue(format!("{url} has no refs/{name}")));
        }
    }
    // The first-parent path of each ref, as deep as asked: what is checked and kept.
    let mut chains: BTreeMap<String, Vec<git2::Oid>> = BTreeMap::new();
    if first_parent {
        let limit = depth.map_or(usize::MAX, |d| d as usize);
        let mut by_id = true;
        for name in &resolved {
            let Ok(tip) = git.find_reference(&format!("refs/relic-fetch/{name}"))?.peel_to_commit() else {
                continue; // refused below, naming the ref
            };
            let mut chain = vec![tip.id()];
            let mut deep = false;
            while chain.len() < limit {
                let cur = git.find_commit(chain[chain.len() - 1])?;
                let Some(&next) = header_parents(&cur)?.first() else { break };
                if git.find_commit(next).is_err() && by_id && !deep {
                    match transfer(&mut remote, &[format!("+{next}:refs/relic-fetch-chain/{next}")], Some(1))
                    {
                        Ok(b) => bytes += b,
                        Err(_) => by_id = false,
                    }
                }
                if git.find_commit(next).is_err() && !deep {
                    // As deep as asked (all of it: git's unshallow), along every parent.
                    bytes += transfer(&mut remote, &[spec(name)], Some(depth.unwrap_or(u32::MAX)))?;
                    deep = true;
                }
                if git.find_commit(next).is_err() {
                    clear(git)?;
                    return Err(RemoteError::Refused(format!(
                        "the remote did not send git commit {next}, the first parent of {}",
                        cur.id()
                    )));
                }
                chain.push(next);
            }
            chains.insert(name.clone(), chain);
        }
    }
    drop(remote);
    repo.hooks().failpoints.hit("fetch");
    let result = verify_fetched(repo, git, url, no_verify, first_parent.then_some(&chains)).map(|mut f| {
        f.bytes = bytes;
        f.skipped = skipped.take().into_iter().collect();
        f
    });
    if result.is_ok() {
        // What was fetched and verified stays named (`refs/relic-have/*`), so the next fetch
        // tells the remote it has it: git then sends only what is new, not the history again.
        for r in git.references_glob("refs/relic-fetch/*")? {
            let r = r?;
            if let (Some(name), Some(oid)) =
                (r.name().and_then(|n| n.strip_prefix("refs/relic-fetch/")), r.target())
            {
                git.reference(&format!("refs/relic-have/{name}"), oid, true, "relic fetch")?;
            }
        }
    }
    clear(git)?;
    result
}

/// A fetch from a git repository on this machine (`path`), in place of libgit2's local
/// transport. That one builds its pack with the delta search on every blob, as it reads the
/// size above which to skip it from the remote's config, which relic does not write: a third
/// of a 1M-vertex clone's CPU, and a growing share as the mesh grows, for deltas that relic's
/// compressed chunks never have. Here the pack is built from the remote with the mapping
/// repository's config laid over the remote's ([`DELTA_SEARCH_LIMIT`]), and indexed into the
/// mapping repository (checking every object's id) as a fetched pack is; then the refs `specs`
/// map (`+SRC:DST`, a trailing `*` a glob, a SRC of 40 hex digits an object id) are set.
/// A ref a spec names that the remote lacks is left unset, for the caller to refuse; a ref a
/// glob meets whose name git refuses (`refs/tags/a..b`), or a symbolic one that leads nowhere,
/// is left out and its name added to `skipped`, as a fetch from a git server leaves it out;
/// a ref that names an object the remote lacks, or one that is no commit (nor a tag of one,
/// nor a tree), is a [`RemoteError::BadRemoteRef`] naming it and `url`. Returns the bytes of
/// the pack.
fn local_transfer(
    git: &git2::Repository,
    path: &Path,
    url: &str,
    specs: &[String],
    skipped: &mut std::collections::BTreeSet<String>,
) -> RemoteResult<u64> {
    let src =
        git2::Repository::open_ext(path, git2::RepositoryOpenFlags::NO_SEARCH, std::iter::empty::<&str>())?;
    // (the ref as the remote names it, where it goes here, its object)
    let mut updates: Vec<(String, String, git2::Oid)> = Vec::new();
    for spec in specs {
        let Some((from, to)) = spec.trim_start_matches('+').split_once(':') else { continue };
        if let Some(prefix) = from.strip_suffix('*') {
            let to_prefix = to.strip_suffix('*').unwrap_or(to);
            for r in src.references_glob(&format!("{prefix}*"))? {
                let r = r?;
                let shown = String::from_utf8_lossy(r.name_bytes()).into_owned();
                let Some(name) = r.name().filter(|n| git2::Reference::is_valid_name(n)) else {
                    skipped.insert(shown);
                    continue;
                };
                let Ok(resolved) = r.resolve() else {
                    skipped.insert(shown);
                    continue;
                };
                if let (Some(rest), Some(oid)) = (name.strip_prefix(prefix), resolved.target()) {
                    updates.push((name.to_string(), format!("{to_prefix}{rest}"), oid));
                }
            }
        } else if from.len() == 40 && from.bytes().all(|b| b.is_ascii_hexdigit()) {
            let oid = git2::Oid::from_str(from)?;
            if src.odb()?.exists(oid) {
                updates.push((from.to_string(), to.to_string(), oid));
            }
        } else if let Ok(r) = src.find_reference(from)
            && let Some(oid) = r.resolve()?.target()
        {
            updates.push((from.to_string(), to.to_string(), oid));
        }
    }
    // Every object the wanted refs reach that the mapping repository lacks: the new commits,
    // and of each every tree and blob the mapping repository lacks, looked up one by one.
    let have = git.odb()?;
    let theirs = src.odb()?;
    // Every object is sized from its header before it is read or packed: packing reads it
    // whole, so one huge object in a small repository would otherwise cost its size in memory.
    let limit = codec::MAX_OBJECT_BYTES.max(MAX_JSON_BYTES);
    let bounded = |oid: git2::Oid| -> RemoteResult<()> {
        let (size, kind) = theirs.read_header(oid)?;
        if size > limit {
            return Err(RemoteError::Refused(format!(
                "{} holds a git {kind} {oid} of {size} bytes, more than relic ever writes ({limit})",
                path.display()
            )));
        }
        Ok(())
    };
    // The pack is built by a second handle on the mapping repository, which reads the remote's
    // objects through an alternate (in memory only): libgit2 orders a pack by the tags of the
    // repository that builds it, looking each up by name, so a pack built by the remote itself
    // fails on a tag name git refuses that the remote holds (`refs/tags/a..b`). The mapping
    // repository's own config (`DELTA_SEARCH_LIMIT`) applies, and `have` sees none of this.
    let packer = git2::Repository::open_bare(git.path())?;
    packer.odb()?.add_disk_alternate(&src.path().join("objects").display().to_string())?;
    let mut pack = packer.packbuilder()?;
    let mut seen = std::collections::HashSet::new();
    let mut commits: Vec<git2::Oid> = Vec::new();
    let mut trees: Vec<git2::Oid> = Vec::new();
    let mut add =
        |pack: &mut git2::PackBuilder<'_>, oid: git2::Oid, name: Option<&str>| -> RemoteResult<bool> {
            if !seen.insert(oid) {
                return Ok(false);
            }
            bounded(oid)?;
            if !have.exists(oid) {
                pack.insert_object(oid, name)?;
            }
            Ok(true)
        };
    for (name, _, oid) in &updates {
        let missing = |oid: git2::Oid| {
            RemoteError::BadRemoteRef(format!(
                "{url}: {name} points at git object {oid}, which that repository does not hold; nothing was fetched"
            ))
        };
        let present = |oid: git2::Oid| -> RemoteResult<()> {
            if theirs.exists(oid) { bounded(oid) } else { Err(missing(oid)) }
        };
        present(*oid)?;
        let mut object = src.find_object(*oid, None)?;
        // An annotated tag, and any tag it names in turn.
        while let Some(tag) = object.as_tag() {
            add(&mut pack, tag.id(), None)?;
            present(tag.target_id())?;
            object = tag.target()?;
        }
        match object.kind() {
            Some(git2::ObjectType::Commit) => commits.push(object.id()),
            Some(git2::ObjectType::Tree) => trees.push(object.id()),
            kind => {
                let kind = kind.map_or("object of an unknown kind".to_string(), |k| format!("{k}"));
                return Err(RemoteError::BadRemoteRef(format!(
                    "{url}: {name} points at a git {kind} ({}), not a commit; nothing was fetched",
                    object.id()
                )));
            }
        }
    }
    // The commits the wanted refs reach and the mapping repository's refs do not: those
    // were fetched (or pushed) with all they reach. Whether a commit object is present says
    // less (checking a fetch writes some, and a refused fetch's objects need not all go).
    let mut walk = src.revwalk()?;
    for c in &commits {
        walk.push(*c)?;
    }
    for r in git.references()? {
        if let Ok(commit) = r?.peel_to_commit()
            && src.find_commit(commit.id()).is_ok()
        {
            walk.hide(commit.id())?;
        }
    }
    for c in walk {
        let c = c?;
        bounded(c)?;
        if !have.exists(c) {
            pack.insert_object(c, None)?;
        }
        trees.push(src.find_commit(c)?.tree_id());
    }
    while let Some(t) = trees.pop() {
        if !add(&mut pack, t, None)? {
            continue;
        }
        for entry in src.find_tree(t)?.iter() {
            match entry.kind() {
                Some(git2::ObjectType::Tree) => trees.push(entry.id()),
                Some(git2::ObjectType::Blob) => {
                    add(&mut pack, entry.id(), entry.name())?;
                }
                _ => {}
            }
        }
    }
    let bytes = write_pack(&mut pack, &have)?.map_err(|e| {
        RemoteError::Refused(format!("the pack from {} could not be indexed: {e}", path.display()))
    })?;
    for (_, to, oid) in updates {
        git.reference(&to, oid, true, "relic fetch")?;
    }
    Ok(bytes)
}

/// Verifies what the fetch brought: every commit the refs reach, or (`chains`, a first-parent
/// fetch) only each ref's first-parent path, whose other parents are then left out.
fn verify_fetched(
    repo: &Repo,
    git: &git2::Repository,
    url: &str,
    no_verify: bool,
    chains: Option<&BTreeMap<String, Vec<git2::Oid>>>,
) -> RemoteResult<Fetched> {
    // Names first: nothing below depends on a name relic would refuse.
    let mut tips = Vec::new();
    let mut logs = Vec::new();
    for r in git.references_glob("refs/relic-fetch*")? {
        let r = r?;
        let full = r
            .name()
            .ok_or_else(|| RemoteError::Refused("the remote offers a ref that is not UTF-8".into()))?;
        if let Some(n) = full.strip_prefix("refs/relic-fetch/") {
            check_remote_ref(n)?;
            tips.push((
                n.to_string(),
                r.target().ok_or_else(|| RemoteError::Refused(format!("refs/{n} is symbolic")))?,
            ));
        } else if let Some(w) = full.strip_prefix("refs/relic-fetch-oplog/") {
            check_remote_ref(&format!("relic/oplog/{w}"))?;
            logs.push((w.to_string(), r.peel_to_commit()?));
        }
    }
    let mut oplogs = Vec::new();
    for (who, commit) in &logs {
        oplogs.push((who.clone(), check_oplog(git, commit)?));
    }
    let map = read_map(repo);
    let known = map
        .iter()
        .filter(|(r, _)| ObjectId::from_hex(r).is_some_and(|id| repo.store().contains(&id)))
        .filter_map(|(r, g)| Some((git2::Oid::from_str(g).ok()?, CommitId(ObjectId::from_hex(r)?))))
        .collect();
    let mut v = Verifier {
        repo,
        git,
        staged: Staged::new(git)?,
        map,
        known,
        blobs: BTreeMap::new(),
        written: BTreeMap::new(),
        new_commits: Vec::new(),
        shallow_git: shallow_git(git),
        first_parent: chains.is_some(),
        boundary: Default::default(),
    };
    let mut refs = Vec::new();
    for (name, tip) in tips {
        let object = git.find_object(tip, None)?;
        let commit = object.peel_to_commit().map_err(|_| {
            let kind = object.kind().map_or("object of an unknown kind".to_string(), |k| format!("{k}"));
            RemoteError::BadRemoteRef(format!(
                "{url}: refs/{name} points at a git {kind} ({tip}), not a commit; nothing was fetched"
            ))
        })?;
        match chains {
            Some(chains) => {
                // Oldest first: each commit's first parent is checked before it.
                for oid in chains.get(&name).into_iter().flatten().rev() {
                    v.verify(&git.find_commit(*oid)?)?;
                }
            }
            None => {
                let mut walk = git.revwalk()?;
                walk.push(commit.id())?;
                walk.set_sorting(git2::Sort::TOPOLOGICAL | git2::Sort::REVERSE)?;
                for oid in walk {
                    let gc = git.find_commit(oid?)?;
                    v.verify(&gc)?;
                }
            }
        }
        refs.push((name, v.verify(&commit)?));
    }
    let overlay = v.overlay();
    if !no_verify {
        let mut ev = crate::ops::Evaluator::new(&overlay);
        for id in &v.new_commits {
            let c = store::read_commit(&overlay, id)?;
            let state = store::read_state(&overlay, &c.state)
                .map_err(|e| RemoteError::Refused(format!("commit {id}: {e}")))?;
            let mesh = ev.evaluate(&state).map_err(|e| RemoteError::Refused(format!("commit {id}: {e}")))?;
            let got = crate::mesh::result_hash(&mesh);
            if got != c.result {
                return Err(RemoteError::Refused(format!(
                    "commit {id} records result {} but re-evaluates to {got}",
                    c.result
                )));
            }
        }
    }
    // Into the repository's object folder, each after the objects it names, moved from where
    // the checks staged it. Straight to disk, not through the command's in-memory stage:
    // everything here is checked, the refs move only with the transaction after this, and an
    // object no ref reaches is harmless (`gc` removes it) — the history is never held in
    // memory whole.
    let ids = v.import_order();
    for id in &ids {
        v.staged.land(repo, id)?;
    }
    write_map(repo, &v.map)?;
    repo.hooks().failpoints.hit("map");
    // The parents left out, beside those left out before that are still not here.
    let mut shallow = repo.shallow();
    shallow.extend(v.boundary.iter().copied());
    shallow.retain(|c| !repo.store().contains(&c.0));
    Ok(Fetched {
        refs,
        commits: v.new_commits.len(),
        objects: ids.len(),
        oplogs,
        bytes: 0,
        shallow: v.boundary.into_iter().filter(|c| !repo.store().contains(&c.0)).collect(),
        shallow_after: shallow,
        skipped: Vec::new(),
    })
}

/// The fetched objects checked so far, in a folder of the mapping repository laid out (and
/// read, hashes checked again) as `.relic/objects` is; removed when the fetch ends.
struct Staged {
    store: crate::store::FsStore,
    /// Every object staged.
    ids: std::collections::BTreeSet<ObjectId>,
}

impl Staged {
    /// The folder, emptied of what an interrupted fetch left there.
    fn new(git: &git2::Repository) -> RemoteResult<Staged> {
        let dir = git.path().join("relic-incoming");
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|source| StoreError::Io {
                action: "remove",
                path: dir.clone(),
                source,
            })?;
        }
        Ok(Staged { store: crate::store::FsStore::new(dir)?, ids: Default::default() })
    }

    fn write_bytes(&mut self, id: &ObjectId, bytes: &[u8]) -> StoreResult<()> {
        self.store.write_bytes(id, bytes)?;
        self.ids.insert(*id);
        Ok(())
    }

    fn contains(&self, id: &ObjectId) -> bool {
        self.ids.contains(id) || self.store.contains(id)
    }

    fn read_bytes(&self, id: &ObjectId) -> StoreResult<Vec<u8>> {
        self.store.read_bytes(id)
    }

    /// Moves `id` into `repo`'s object folder (nothing to do when it is there already).
    fn land(&self, repo: &Repo, id: &ObjectId) -> StoreResult<()> {
        if repo.store().contains(id) {
            return Ok(());
        }
        let (from, to) = (self.store.path_of(id), repo.store().path_of(id));
        let io = |action, path: &Path| {
            let path = path.to_path_buf();
            move |source| StoreError::Io { action, path, source }
        };
        let parent = to.parent().unwrap_or(repo.store().dir());
        if !parent.is_dir() {
            std::fs::create_dir_all(parent).map_err(io("create", parent))?;
            crate::io::sync_dir(repo.store().dir());
        }
        std::fs::rename(&from, &to).map_err(io("move", &to))?;
        // The rename is durable only once the folder's entry is on disk.
        crate::io::sync_dir(parent);
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(self.store.dir());
    }
}

/// Reads staged objects first, then the local store.
struct Overlay<'a> {
    staged: &'a Staged,
    local: &'a dyn ObjectStore,
}

impl ObjectStore for Overlay<'_> {
    fn read_bytes(&self, id: &ObjectId) -> StoreResult<Vec<u8>> {
        if self.staged.contains(id) { self.staged.read_bytes(id) } else { self.local.read_bytes(id) }
    }
    fn write_bytes(&self, id: &ObjectId, bytes: &[u8]) -> StoreResult<()> {
        self.staged.store.write_bytes(id, bytes)
    }
    fn contains(&self, id: &ObjectId) -> bool {
        self.staged.contains(id) || self.local.contains(id)
    }
    fn is_shallow_boundary(&self, id: &ObjectId) -> bool {
        !self.staged.contains(id) && self.local.is_shallow_boundary(id)
    }
    fn list(&self) -> StoreResult<Vec<ObjectId>> {
        let mut v = self.staged.store.list()?;
        v.extend(self.local.list()?);
        v.sort();
        v.dedup();
        Ok(v)
    }
}

/// One operation-log entry as the host shows it (`oplog.json` under `refs/relic/oplog/*`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct OplogJson {
    /// The entry's id.
    pub id: crate::store::OpEntryId,
    /// The command as typed.
    pub command: String,
    /// `Name <email>`.
    pub author: String,
    /// RFC 3339.
    pub time: String,
    /// Every ref it moved: `name`, `old`, `new` (commit ids or `ref: NAME`, or null).
    pub updates: Vec<(String, Option<String>, Option<String>)>,
}

fn target_text(t: &Option<store::RefTarget>) -> Option<String> {
    t.as_ref().map(|t| match t {
        store::RefTarget::Commit(c) => c.to_string(),
        store::RefTarget::Symbolic(s) => format!("ref: {s}"),
    })
}

/// The ref the operation log of this repository travels under: `refs/relic/oplog/<author>`.
pub fn oplog_ref(repo: &Repo) -> RemoteResult<Option<String>> {
    let log = repo.oplog()?;
    let Some((_, newest)) = log.first() else { return Ok(None) };
    let slug: String = newest
        .author
        .name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_lowercase() } else { '-' })
        .collect::<String>()
        .trim_matches('-')
        .to_string();
    Ok(Some(format!("refs/relic/oplog/{}", if slug.is_empty() { "unknown".into() } else { slug })))
}

/// Writes the operation log as a git commit (`oplog.json` and the entries' canonical bytes
/// under `objects/`) and points `name` at it in the mapping repository.
fn map_oplog(repo: &Repo, git: &git2::Repository, name: &str) -> RemoteResult<()> {
    let log = repo.oplog()?;
    let mut fans: BTreeMap<String, git2::TreeBuilder> = BTreeMap::new();
    let mut readable = Vec::new();
    for (id, e) in &log {
        let bytes = repo.store().read_bytes(&id.0)?;
        let blob = git.blob(&bytes)?;
        let h = id.0.to_hex();
        let fan = match fans.entry(h[..2].to_string()) {
            std::collections::btree_map::Entry::Occupied(o) => o.into_mut(),
            std::collections::btree_map::Entry::Vacant(v) => v.insert(git.treebuilder(None)?),
        };
        fan.insert(&h[2..], blob, 0o100644)?;
        readable.push(OplogJson {
            id: *id,
            command: e.command.clone(),
            author: e.author.to_string(),
            time: crate::json::format_time(e.time),
            updates: e
                .updates
                .iter()
                .map(|u| (u.name.clone(), target_text(&u.old), target_text(&u.new)))
                .collect(),
        });
    }
    let mut objects = git.treebuilder(None)?;
    for (n, fan) in fans {
        objects.insert(&n, fan.write()?, 0o040000)?;
    }
    let text = serde_json::to_vec_pretty(&readable).map_err(|e| RemoteError::Refused(e.to_string()))?;
    let mut root = git.treebuilder(None)?;
    root.insert("oplog.json", git.blob(&text)?, 0o100644)?;
    root.insert("objects", objects.write()?, 0o040000)?;
    let tree = git.find_tree(root.write()?)?;
    let (newest_id, newest) =
        log.first().ok_or_else(|| RemoteError::Refused("the operation log is empty".into()))?;
    let email = newest.author.email.clone().unwrap_or_else(|| "unknown@relic.invalid".into());
    let sig = git2::Signature::new(
        &newest.author.name,
        &email,
        &git2::Time::new(newest.time.seconds, newest.time.offset_minutes),
    )?;
    let oid = git.commit(
        None,
        &sig,
        &sig,
        &format!("relic operation log up to {}", newest_id.0.short(12)),
        &tree,
        &[],
    )?;
    git.reference(name, oid, true, "relic push")?;
    Ok(())
}

/// Checks a fetched operation log: every entry's bytes hash to its name and decode to what
/// `oplog.json` says. Returns the readable entries.
fn check_oplog(git: &git2::Repository, commit: &git2::Commit) -> RemoteResult<Vec<OplogJson>> {
    let tree = commit.tree()?;
    let json = tree
        .get_name("oplog.json")
        .ok_or_else(|| RemoteError::Refused("an operation log without oplog.json".into()))?;
    let text = read_blob_bounded(git, json.id(), MAX_JSON_BYTES, &|| "oplog.json".to_string())?;
    let entries: Vec<OplogJson> = serde_json::from_slice(&text)
        .map_err(|e| RemoteError::Refused(format!("oplog.json is unreadable: {e}")))?;
    let objects = tree
        .get_name("objects")
        .ok_or_else(|| RemoteError::Refused("an operation log without objects".into()))?;
    let objects = objects.to_object(git)?.peel_to_tree()?;
    for e in &entries {
        let h = e.id.0.to_hex();
        let fan = objects
            .get_name(&h[..2])
            .ok_or_else(|| RemoteError::Refused(format!("operation-log entry {h} is missing")))?;
        let fan = fan.to_object(git)?.peel_to_tree()?;
        let blob = fan
            .get_name(&h[2..])
            .ok_or_else(|| RemoteError::Refused(format!("operation-log entry {h} is missing")))?;
        let bytes = read_blob_bounded(git, blob.id(), codec::MAX_OBJECT_BYTES, &|| {
            format!("operation-log entry {h}")
        })?;
        if codec::id_of(&bytes) != e.id.0 {
            return Err(RemoteError::Refused(format!("operation-log entry {h} does not hash to its name")));
        }
        match codec::decode(&bytes) {
            Ok(Object::OpEntry(o)) if o.command == e.command => {}
            _ => {
                return Err(RemoteError::Refused(format!(
                    "operation-log entry {h} disagrees with oplog.json"
                )));
            }
        }
    }
    Ok(entries)
}
