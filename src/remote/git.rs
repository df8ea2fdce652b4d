//! The git mapping, push and fetch.
//!
//! Each relic commit maps to one git commit with the same parent structure. Its tree holds
//! `relic.json` (the commit's id, parents, op, state, result hash, author, time, message) and
//! `objects/ab/cdef…`: the canonical (uncompressed) bytes of the commit object and of every
//! object its state reaches, named by their blake3 id, so git stores shared objects once. The
//! git commit's author, time and message are the relic commit's, so the mapping is
//! deterministic: the same relic history always gives the same git commit ids.
//!
//! Fetched objects are checked against their names, staged in memory, and their commits
//! re-evaluated, before anything is written to the local store or any ref moves.

use crate::repo::{Repo, RepoError};
use crate::store::{
    self, Commit, CommitId, MemStore, Object, ObjectId, ObjectStore, StoreError, StoreResult, codec,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use thiserror::Error;

/// An error of sharing.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RemoteError {
    /// git failed (network, refused push, missing repository).
    #[error("git: {0}")]
    Git(#[from] git2::Error),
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
    pub op: crate::ops::Operation,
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

fn mapping_repo(repo: &Repo) -> RemoteResult<git2::Repository> {
    let path = repo.dot_dir().join("git");
    Ok(match git2::Repository::open_bare(&path) {
        Ok(r) => r,
        Err(_) => git2::Repository::init_bare(&path)?,
    })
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
        let mut fans: BTreeMap<String, git2::TreeBuilder> = BTreeMap::new();
        for (o, blob) in blobs_of(repo.store(), git, &cid, &mut blobs)? {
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
        let json = RelicJson {
            format: "relic-commit".into(),
            version: 1,
            id: cid,
            parents: c.parents.clone(),
            op: c.op.clone(),
            state: c.state,
            result: c.result,
            author: c.author.to_string(),
            time: crate::json::format_time(c.time),
            message: c.message.clone(),
            relic_version: c.relic_version.clone(),
        };
        let text = serde_json::to_vec_pretty(&json).map_err(|e| RemoteError::Refused(e.to_string()))?;
        let mut root = git.treebuilder(None)?;
        root.insert("relic.json", git.blob(&text)?, 0o100644)?;
        root.insert("objects", objects.write()?, 0o040000)?;
        let tree = git.find_tree(root.write()?)?;
        let parents: Vec<git2::Commit> = c
            .parents
            .iter()
            .map(|p| {
                let oid = map
                    .get(&p.to_string())
                    .ok_or_else(|| RemoteError::Refused(format!("parent {p} is not mapped")))?;
                Ok(git.find_commit(git2::Oid::from_str(oid)?)?)
            })
            .collect::<RemoteResult<_>>()?;
        let sig = signature(&c)?;
        let parent_refs: Vec<&git2::Commit> = parents.iter().collect();
        let oid = git.commit(None, &sig, &sig, &c.message, &tree, &parent_refs)?;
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
}

/// Pushes refs (full relic names, `refs/heads/main`) to `url`; `force` allows non-fast-forwards.
pub fn push(
    repo: &Repo,
    url: &str,
    refs: &[String],
    force: bool,
    progress: &dyn crate::progress::Progress,
) -> RemoteResult<Pushed> {
    let git = mapping_repo(repo)?;
    let mut map = read_map(repo);
    let mut specs = Vec::new();
    let mut pushed = Vec::new();
    for name in refs {
        let Some(store::RefTarget::Commit(c)) = repo.read_ref(name)? else {
            return Err(RemoteError::Rejected(format!("{name} does not exist here")));
        };
        let oid = map_commit(repo, &git, &mut map, c)?;
        git.reference(name, oid, true, "relic push")?;
        specs.push(format!("{}{name}:{name}", if force { "+" } else { "" }));
        pushed.push((name.clone(), oid.to_string()));
    }
    write_map(repo, &map)?;
    // The operation log travels too, under a ref of relic's own (replaced on every push).
    if let Some(name) = oplog_ref(repo)? {
        map_oplog(repo, &git, &name)?;
        specs.push(format!("+{name}:{name}"));
    }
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
    Ok(Pushed { refs: pushed })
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
}

/// Fetches `url` into the mapping repository under `refs/relic-fetch/*`, checks every object
/// against its name and (unless `no_verify`) re-evaluates every commit, then writes the objects
/// into the local store. Refs are left to the caller.
pub fn fetch(
    repo: &Repo,
    url: &str,
    no_verify: bool,
    progress: &dyn crate::progress::Progress,
) -> RemoteResult<Fetched> {
    let git = mapping_repo(repo)?;
    let mut remote = git.remote_anonymous(url)?;
    // What an earlier fetch left is not what this remote holds.
    for glob in ["refs/relic-fetch/*", "refs/relic-fetch-oplog/*"] {
        for r in git.references_glob(glob)? {
            r?.delete()?;
        }
    }
    let mut opts = git2::FetchOptions::new();
    opts.remote_callbacks(callbacks(progress));
    remote.fetch(
        &[
            "+refs/heads/*:refs/relic-fetch/heads/*",
            "+refs/tags/*:refs/relic-fetch/tags/*",
            "+refs/relic/oplog/*:refs/relic-fetch-oplog/*",
        ],
        Some(&mut opts),
        None,
    )?;
    let mut oplogs = Vec::new();
    for r in git.references_glob("refs/relic-fetch-oplog/*")? {
        let r = r?;
        let who = r.name().unwrap_or("").trim_start_matches("refs/relic-fetch-oplog/").to_string();
        oplogs.push((who, check_oplog(&git, &r.peel_to_commit()?)?));
    }
    let staged = MemStore::new();
    let mut map = read_map(repo);
    let mut tips = Vec::new();
    let mut new_commits: Vec<CommitId> = Vec::new();
    for reference in git.references_glob("refs/relic-fetch/*")? {
        let reference = reference?;
        let name = reference.name().unwrap_or("").trim_start_matches("refs/relic-fetch/").to_string();
        let commit = reference.peel_to_commit()?;
        let mut walk = git.revwalk()?;
        walk.push(commit.id())?;
        walk.set_sorting(git2::Sort::TOPOLOGICAL | git2::Sort::REVERSE)?;
        let mut tip_id = None;
        for oid in walk {
            let gc = git.find_commit(oid?)?;
            let tree = gc.tree()?;
            let json_entry = tree
                .get_name("relic.json")
                .ok_or_else(|| RemoteError::Refused(format!("git commit {} has no relic.json", gc.id())))?;
            let json_blob = git.find_blob(json_entry.id())?;
            let rj: RelicJson = serde_json::from_slice(json_blob.content()).map_err(|e| {
                RemoteError::Refused(format!("git commit {}: relic.json is unreadable: {e}", gc.id()))
            })?;
            tip_id = Some(rj.id);
            if map.contains_key(&rj.id.to_string()) && repo.store().contains(&rj.id.0) {
                continue;
            }
            let objects = tree
                .get_name("objects")
                .ok_or_else(|| RemoteError::Refused(format!("git commit {} has no objects", gc.id())))?
                .to_object(&git)?
                .peel_to_tree()?;
            for fan in objects.iter() {
                let fan_tree = fan.to_object(&git)?.peel_to_tree()?;
                for e in fan_tree.iter() {
                    let name = format!("{}{}", fan.name().unwrap_or(""), e.name().unwrap_or(""));
                    let id = ObjectId::from_hex(&name).ok_or_else(|| {
                        RemoteError::Refused(format!("git commit {}: {name:?} is not an object id", gc.id()))
                    })?;
                    if staged.contains(&id) || repo.store().contains(&id) {
                        continue;
                    }
                    let blob = git.find_blob(e.id())?;
                    let actual = codec::id_of(blob.content());
                    if actual != id {
                        return Err(RemoteError::Refused(format!(
                            "object {id} does not hash to its name (its content hashes to {actual})"
                        )));
                    }
                    staged.write_bytes(&id, blob.content())?;
                }
            }
            // The commit object must be there and say what relic.json says.
            let overlay = Overlay { staged: &staged, local: repo.store() };
            let c = store::read_commit(&overlay, &rj.id)
                .map_err(|e| RemoteError::Refused(format!("commit {}: {e}", rj.id)))?;
            if c.parents != rj.parents || c.result != rj.result || c.message != rj.message {
                return Err(RemoteError::Refused(format!(
                    "commit {}: relic.json disagrees with the commit object",
                    rj.id
                )));
            }
            map.insert(rj.id.to_string(), gc.id().to_string());
            new_commits.push(rj.id);
        }
        if let Some(t) = tip_id {
            tips.push((name, t));
        }
    }
    let overlay = Overlay { staged: &staged, local: repo.store() };
    if !no_verify {
        let mut ev = crate::ops::Evaluator::new(&overlay);
        for id in &new_commits {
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
    let ids = staged.list()?;
    for id in &ids {
        let bytes = staged.read_bytes(id)?;
        repo.store().write_bytes(id, &bytes)?;
    }
    write_map(repo, &map)?;
    Ok(Fetched { refs: tips, commits: new_commits.len(), objects: ids.len(), oplogs })
}

/// Reads staged objects first, then the local store.
struct Overlay<'a> {
    staged: &'a MemStore,
    local: &'a dyn ObjectStore,
}

impl ObjectStore for Overlay<'_> {
    fn read_bytes(&self, id: &ObjectId) -> StoreResult<Vec<u8>> {
        if self.staged.contains(id) { self.staged.read_bytes(id) } else { self.local.read_bytes(id) }
    }
    fn write_bytes(&self, id: &ObjectId, bytes: &[u8]) -> StoreResult<()> {
        self.staged.write_bytes(id, bytes)
    }
    fn contains(&self, id: &ObjectId) -> bool {
        self.staged.contains(id) || self.local.contains(id)
    }
    fn list(&self) -> StoreResult<Vec<ObjectId>> {
        let mut v = self.staged.list()?;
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
    let entries: Vec<OplogJson> = serde_json::from_slice(git.find_blob(json.id())?.content())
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
        let bytes = git.find_blob(blob.id())?.content().to_vec();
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
