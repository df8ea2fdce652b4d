//! Transactions: one command = one atomic unit (jj's model).
//!
//! A command opens a [`Transaction`] on the repository (taking `.relic/lock`), writes objects,
//! stages ref updates (each with the value it must still have), state files (`MERGE`, `BISECT`,
//! `remotes.json`) and commits them together with one operation-log entry:
//!
//! 1. every object the command wrote — staged in memory until now ([`RepoStore`]), so a command
//!    refused before this point leaves `.relic/` as it was — and the new operation-log entry are
//!    written to the store (each through a temporary file, fsync, rename and a sync of its
//!    folder);
//! 2. **the commit point**: `.relic/journal` — the entry's id, every ref's new value and every
//!    state file's new content — is written through a temporary file, fsync and rename;
//! 3. the refs, the state files and `.relic/oplog` are written from the journal;
//! 4. the journal is removed.
//!
//! A crash before 2 leaves the old operation (and, after 1 began, unreachable objects, which
//! `relic gc` removes); a crash after 2 leaves a journal that the next command replays (under the lock)
//! before it reads anything, so the repository is at the new operation. Nothing in between is
//! ever seen after a crash.
//!
//! The lock file records its owner (pid, host, process start, time, command), written before
//! the lock appears (a hard link of the synced record), so the lock never exists without it. A
//! lock whose process is gone (same host, no such process or another process under that pid)
//! while the lock still holds that record is broken, with a message; a lock is never judged by
//! its age while its holder lives. A live one is waited for, with a progress message, for at
//! most [`Hooks::lock_timeout`]. Within one process the lock is shared, so a command that holds it
//! for its whole run ([`crate::repo::Repo::lock`]) can run transactions inside.

use crate::history::bisect::Bisect;
use crate::history::merge::Pending;
use crate::history::refs::{HEAD, HEADS, RefName};
use crate::repo::{CommandContext, Head, Repo, RepoError, RepoResult};
use crate::store::{
    self, Commit, CommitId, FORMAT_VERSION, Object, ObjectStore, OpEntry, OpEntryId, RefTarget, RefUpdate,
    RepoStore, StageHold, State,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, Weak};
use std::time::{Duration, Instant};

/// The write points a failpoint can stop a command at, in the order a transaction passes them.
///
/// `fetch` (the remote's objects are in the mapping repository, nothing verified yet), `map` (the
/// relic ↔ git mapping is written, by a push or a fetch) and `push` (the remote took the refs)
/// are the write points of `relic::remote`; `gc` is each object `relic gc` removes.
pub const FAILPOINTS: &[&str] =
    &["lock", "fetch", "object", "map", "entry", "journal", "ref", "state", "oplog", "done", "push", "gc"];

/// A test hook: abort the process the `count`-th time the write point `name` is reached.
///
/// The command line builds it from `RELIC_FAILPOINT=name:count`; the library never reads the
/// environment.
#[derive(Debug, Clone, Default)]
pub struct Failpoints {
    point: Option<(String, u64)>,
    hits: Arc<AtomicU64>,
}

impl Failpoints {
    /// No failpoint.
    pub fn none() -> Self {
        Self::default()
    }

    /// Parses `name:count` (count ≥ 1).
    pub fn parse(spec: &str) -> Result<Self, String> {
        let (name, count) = spec.split_once(':').unwrap_or((spec, "1"));
        let count: u64 =
            count.parse().map_err(|_| format!("{spec:?}: the count after ':' is not a number"))?;
        if count == 0 || !FAILPOINTS.contains(&name) {
            return Err(format!(
                "{spec:?}: expected NAME:COUNT (count ≥ 1) with NAME one of {}",
                FAILPOINTS.join(", ")
            ));
        }
        Ok(Failpoints { point: Some((name.to_string(), count)), hits: Arc::new(AtomicU64::new(0)) })
    }

    /// Reached a write point: aborts the process if this is the chosen hit.
    pub fn hit(&self, name: &str) {
        if let Some((p, count)) = &self.point {
            if p == name && self.hits.fetch_add(1, Ordering::SeqCst) + 1 == *count {
                std::process::abort();
            }
        }
    }
}

/// How a repository reports waiting: called with the owner's description and the time waited.
pub type WaitFn = Arc<dyn Fn(&str, Duration) + Send + Sync>;

/// How a repository reports a note (a stale lock broken, a journal replayed).
pub type NoteFn = Arc<dyn Fn(&str) + Send + Sync>;

/// What the caller of the library plugs in: failpoints, the lock wait and its reports.
#[derive(Clone)]
pub struct Hooks {
    /// Test failpoints.
    pub failpoints: Failpoints,
    /// How long to wait for another command's lock.
    pub lock_timeout: Duration,
    /// Called while waiting (about once a second) and when a stale lock is broken.
    pub on_wait: Option<WaitFn>,
    /// Called with a sentence when a stale lock is broken or a journal is replayed.
    pub on_note: Option<NoteFn>,
}

impl Default for Hooks {
    fn default() -> Self {
        Hooks {
            failpoints: Failpoints::none(),
            lock_timeout: Duration::from_secs(120),
            on_wait: None,
            on_note: None,
        }
    }
}

impl std::fmt::Debug for Hooks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Hooks")
            .field("failpoints", &self.failpoints)
            .field("lock_timeout", &self.lock_timeout)
            .finish_non_exhaustive()
    }
}

impl Hooks {
    pub(crate) fn note(&self, msg: &str) {
        if let Some(n) = &self.on_note {
            n(msg);
        }
    }
}

/// Who holds `.relic/lock`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LockOwner {
    /// Process id.
    pub pid: u32,
    /// Host name.
    pub host: String,
    /// The process's start (from the kernel), telling a reused pid apart; empty if unknown.
    #[serde(default)]
    pub start: String,
    /// When the lock was taken (Unix seconds).
    pub since: i64,
    /// The command holding it.
    #[serde(default)]
    pub command: String,
}

impl LockOwner {
    fn me(command: &str) -> LockOwner {
        let pid = std::process::id();
        LockOwner {
            pid,
            host: host_name(),
            start: process_start(pid).unwrap_or_default(),
            since: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs() as i64)
                .unwrap_or(0),
            command: command.chars().take(200).collect(),
        }
    }

    /// Whether the owner is provably gone: same host, and no process with that pid and start.
    pub fn is_gone(&self) -> bool {
        if self.host != host_name() || !Path::new("/proc/self/stat").exists() {
            return false;
        }
        match process_start(self.pid) {
            None => true,
            Some(s) => !self.start.is_empty() && s != self.start,
        }
    }

    /// One line naming the owner.
    pub fn describe(&self) -> String {
        format!("pid {} on {} since {} ({})", self.pid, self.host, self.since, self.command)
    }
}

fn host_name() -> String {
    ["/proc/sys/kernel/hostname", "/etc/hostname"]
        .iter()
        .find_map(|p| std::fs::read_to_string(p).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into())
}

/// The start time of a process in clock ticks since boot (field 22 of `/proc/PID/stat`).
fn process_start(pid: u32) -> Option<String> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let after = &stat[stat.rfind(')')? + 1..];
    after.split_whitespace().nth(19).map(str::to_string)
}

/// Whether `.relic/lock` exists and its owner is provably gone.
pub(crate) fn lock_is_stale(dot: &Path) -> bool {
    let path = dot.join("lock");
    let Ok(bytes) = std::fs::read(&path) else { return false };
    judge(&path, &bytes).1
}

/// Reads the owner record `seen` of the lock at `path` and judges it stale: its process is gone
/// (same host, no process with that pid and start) and the lock still holds that very record.
///
/// The second read is what makes the judgement sound: a holder removes its lock before it
/// exits, so a holder that finished between the first read and the look at `/proc` leaves no
/// lock (or another command's), never its own record. A lock file always carries its owner's
/// record from the moment it exists ([`acquire`] publishes it whole), so a record that does
/// not parse is no live command's: it is judged stale by the same second read once it has
/// stayed unchanged for 5 s (a damaged file, or one left by an older relic).
fn judge(path: &Path, seen: &[u8]) -> (Option<LockOwner>, bool) {
    let owner: Option<LockOwner> = serde_json::from_slice(seen).ok();
    let gone = match &owner {
        Some(o) => o.is_gone(),
        None => std::fs::metadata(path)
            .and_then(|m| m.modified())
            .is_ok_and(|t| t.elapsed().is_ok_and(|d| d > Duration::from_secs(5))),
    };
    let stale = gone && std::fs::read(path).is_ok_and(|again| again == seen);
    (owner, stale)
}

/// The owner record written beside the lock, published as `.relic/lock` by a hard link so the
/// lock never exists without it; removed when acquiring ends.
struct Draft(PathBuf);

impl Drop for Draft {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The held `.relic/lock`; removed when the last holder in this process drops it.
#[derive(Debug)]
pub struct LockGuard {
    path: PathBuf,
}

impl Drop for LockGuard {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

fn held() -> &'static Mutex<BTreeMap<PathBuf, Weak<LockGuard>>> {
    static HELD: std::sync::OnceLock<Mutex<BTreeMap<PathBuf, Weak<LockGuard>>>> = std::sync::OnceLock::new();
    HELD.get_or_init(|| Mutex::new(BTreeMap::new()))
}

/// Takes `.relic/lock` (or shares it if this process holds it), breaking a stale one and
/// waiting for a live one.
pub(crate) fn acquire(dot: &Path, hooks: &Hooks, command: &str) -> RepoResult<Arc<LockGuard>> {
    let path = dot.join("lock");
    let mut map = held().lock().unwrap_or_else(|p| p.into_inner());
    if let Some(g) = map.get(&path).and_then(Weak::upgrade) {
        return Ok(g);
    }
    let me = LockOwner::me(command);
    let text = serde_json::to_vec(&me).map_err(|e| RepoError::Corrupt(e.to_string()))?;
    // The record is written and synced first, then linked into place: whoever reads
    // `.relic/lock` reads its owner, never an empty file of a holder still writing it.
    let draft = Draft(dot.join(format!(".lock.tmp-{}-{}", std::process::id(), crate::io::unique_suffix())));
    {
        use std::io::Write;
        let io = |source| RepoError::Io { action: "write", path: draft.0.clone(), source };
        let mut f = std::fs::OpenOptions::new().write(true).create_new(true).open(&draft.0).map_err(io)?;
        f.write_all(&text).and_then(|_| f.sync_all()).map_err(io)?;
    }
    let began = Instant::now();
    let mut reported = Duration::ZERO;
    loop {
        match std::fs::hard_link(&draft.0, &path) {
            Ok(()) => {
                let guard = Arc::new(LockGuard { path: path.clone() });
                drop(draft);
                crate::io::sync_dir(dot);
                map.insert(path.clone(), Arc::downgrade(&guard));
                hooks.failpoints.hit("lock");
                return Ok(guard);
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(source) => return Err(RepoError::Io { action: "create", path, source }),
        }
        let seen = std::fs::read(&path).unwrap_or_default();
        if seen.is_empty() && !path.exists() {
            continue; // released meanwhile: take it
        }
        let (owner, stale) = judge(&path, &seen);
        if stale && break_stale(&path, &seen) {
            hooks.note(&format!(
                "broke a stale lock {} left by {} (that process is gone)",
                path.display(),
                owner.as_ref().map(LockOwner::describe).unwrap_or_else(|| "an unknown process".into())
            ));
            continue;
        }
        let waited = began.elapsed();
        if waited >= hooks.lock_timeout {
            return Err(RepoError::Locked {
                path,
                owner: owner.map(|o| o.describe()).unwrap_or_else(|| "an unknown process".into()),
                waited: waited.as_secs(),
            });
        }
        if waited >= reported + Duration::from_secs(1) {
            reported = waited;
            if let Some(w) = &hooks.on_wait {
                w(
                    &owner.as_ref().map(LockOwner::describe).unwrap_or_else(|| "another command".into()),
                    waited,
                );
            }
        }
        drop(map);
        std::thread::sleep(Duration::from_millis(10 + u64::from(std::process::id() % 20)));
        map = held().lock().unwrap_or_else(|p| p.into_inner());
    }
}

/// Whether the process whose pid follows `prefix` in the file name `name` (`PREFIXPID-…`) is
/// gone; `false` when the name holds no pid or this system cannot tell (no `/proc`).
pub(crate) fn named_process_gone(name: &str, prefix: &str) -> bool {
    let pid = name.strip_prefix(prefix).and_then(|r| r.split('-').next()).and_then(|p| p.parse::<u32>().ok());
    match pid {
        Some(p) if Path::new("/proc/self").exists() => !Path::new(&format!("/proc/{p}")).exists(),
        _ => false,
    }
}

/// Removes what a command killed while taking or breaking the lock left in `.relic/`: its owner
/// record not yet linked into place (`.lock.tmp-PID-…`) and a stale lock it had set aside
/// (`lock.stale-PID-…`), when process PID is gone. Such a command held no lock, so no stale lock
/// leads the next command to them; they need none either: a file named for a process that is
/// gone is used by no one (a new process with that pid names its files with another suffix).
/// Returns the files removed.
pub(crate) fn remove_dead_lock_drafts(dot: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dot) else { return Vec::new() };
    let mut out = Vec::new();
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let gone = [".lock.tmp-", "lock.stale-"].iter().any(|p| named_process_gone(&name, p));
        if gone && std::fs::remove_file(e.path()).is_ok() {
            out.push(e.path());
        }
    }
    out
}

/// Removes a stale lock whose content is `seen`; a lock taken meanwhile by someone else is put
/// back. Returns whether the stale lock is gone.
fn break_stale(path: &Path, seen: &[u8]) -> bool {
    let aside =
        path.with_file_name(format!("lock.stale-{}-{}", std::process::id(), crate::io::unique_suffix()));
    if std::fs::rename(path, &aside).is_err() {
        return true; // someone else moved it first: try again
    }
    let got = std::fs::read(&aside).unwrap_or_default();
    if got != seen {
        let _ = std::fs::hard_link(&aside, path);
    }
    let _ = std::fs::remove_file(&aside);
    true
}

/// The state files a transaction can write, below `.relic/`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum StateFile {
    /// `MERGE`: a merge waiting for its conflicts.
    Merge,
    /// `BISECT`: a bisection in progress.
    Bisect,
    /// `remotes.json`: remote names and URLs.
    Remotes,
    /// `shallow`: the commits a partial clone left out.
    Shallow,
}

impl StateFile {
    /// The file name below `.relic/`.
    pub fn file_name(self) -> &'static str {
        match self {
            StateFile::Merge => "MERGE",
            StateFile::Bisect => "BISECT",
            StateFile::Remotes => "remotes.json",
            StateFile::Shallow => crate::repo::SHALLOW,
        }
    }
}

/// `.relic/journal`: what a committed transaction writes; replayed if a crash interrupted it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Journal {
    /// The new operation-log head.
    pub(crate) op: Option<OpEntryId>,
    /// Every ref's new value (none: delete).
    pub(crate) refs: Vec<(String, Option<RefTarget>)>,
    /// Every state file's new content (none: delete).
    pub(crate) files: Vec<(StateFile, Option<String>)>,
}

/// Parses the bytes of `.relic/journal`.
pub(crate) fn parse_journal(path: &Path, bytes: &[u8]) -> RepoResult<Journal> {
    serde_json::from_slice(bytes)
        .map_err(|e| RepoError::Corrupt(format!("{} is unreadable: {e}", path.display())))
}

pub(crate) const JOURNAL: &str = "journal";

/// Replays `.relic/journal` if a command was interrupted after its commit point. Needs the lock.
pub(crate) fn replay(repo: &Repo, hooks: &Hooks) -> RepoResult<bool> {
    let path = repo.dot_dir().join(JOURNAL);
    let text = match std::fs::read(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(source) => return Err(RepoError::Io { action: "read", path, source }),
    };
    let j = parse_journal(&path, &text)?;
    apply(repo, hooks, &j)?;
    hooks.note("finished the command a crash interrupted (its journal was replayed)");
    Ok(true)
}

fn apply(repo: &Repo, hooks: &Hooks, j: &Journal) -> RepoResult<()> {
    let fp = &hooks.failpoints;
    for (name, target) in &j.refs {
        let name = RefName::parse(name).map_err(|e| RepoError::Corrupt(format!("journal: {e}")))?;
        repo.refs().write(name.as_str(), target.as_ref()).map_err(|source| RepoError::Io {
            action: "write",
            path: repo.dot_dir().join(name.as_str()),
            source,
        })?;
        fp.hit("ref");
    }
    for (f, content) in &j.files {
        let path = repo.dot_dir().join(f.file_name());
        let r = match content {
            Some(c) => crate::io::atomic_write(&path, |w| w.write_all(c.as_bytes())),
            None => match std::fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
                _ => Ok(()),
            },
        };
        r.map_err(|source| RepoError::Io { action: "write", path: path.clone(), source })?;
        fp.hit("state");
    }
    if let Some(op) = j.op {
        let oplog = repo.dot_dir().join("oplog");
        crate::io::atomic_write(&oplog, |w| writeln!(w, "{op}")).map_err(|source| RepoError::Io {
            action: "write",
            path: oplog,
            source,
        })?;
        fp.hit("oplog");
    }
    let path = repo.dot_dir().join(JOURNAL);
    std::fs::remove_file(&path).map_err(|source| RepoError::Io { action: "remove", path, source })?;
    crate::io::sync_dir(repo.dot_dir());
    fp.hit("done");
    Ok(())
}

/// One command's changes, committed all together or not at all. Dropping it without
/// [`Transaction::commit`] changes nothing (objects written stay unreachable).
#[derive(Debug)]
pub struct Transaction<'r> {
    repo: &'r Repo,
    _lock: Arc<LockGuard>,
    ctx: CommandContext,
    /// Ref name → (value when first touched, staged value).
    refs: BTreeMap<String, (Option<RefTarget>, Option<RefTarget>)>,
    order: Vec<String>,
    files: BTreeMap<StateFile, Option<String>>,
    undoes: Option<OpEntryId>,
    transient: bool,
    /// Objects written meanwhile wait in memory until [`Transaction::commit`].
    _stage: StageHold,
}

impl<'r> Transaction<'r> {
    pub(crate) fn new(repo: &'r Repo, lock: Arc<LockGuard>, ctx: &CommandContext) -> Self {
        Transaction {
            repo,
            _lock: lock,
            _stage: repo.store().hold(),
            ctx: ctx.clone(),
            refs: BTreeMap::new(),
            order: Vec::new(),
            files: BTreeMap::new(),
            undoes: None,
            transient: false,
        }
    }

    /// The repository.
    pub fn repo(&self) -> &'r Repo {
        self.repo
    }

    /// The store: objects written to it are staged in memory, read back from there, and
    /// written to disk only by [`Transaction::commit`].
    pub fn store(&self) -> &'r RepoStore {
        self.repo.store()
    }

    /// A ref's value as this transaction would leave it.
    pub fn read_ref(&self, name: &str) -> RepoResult<Option<RefTarget>> {
        match self.refs.get(name) {
            Some((_, new)) => Ok(new.clone()),
            None => self.repo.read_ref(name),
        }
    }

    /// Where `HEAD` points, staged changes included.
    pub fn head(&self) -> RepoResult<Head> {
        match self.read_ref(HEAD)? {
            Some(RefTarget::Commit(c)) => Ok(Head::Detached(c)),
            Some(RefTarget::Symbolic(name)) => {
                let short = name.strip_prefix(HEADS).unwrap_or(&name).to_string();
                match self.read_ref(&name)? {
                    Some(RefTarget::Commit(c)) => Ok(Head::Branch(short, c)),
                    _ => Err(RepoError::BadRef(format!("HEAD names branch {short:?}, which does not exist"))),
                }
            }
            None => Err(RepoError::BadRef("HEAD is missing".into())),
        }
    }

    /// Stages `name := new`, requiring that the ref holds `expected` (checked under the lock now).
    pub fn update_ref(
        &mut self,
        name: &str,
        expected: Option<RefTarget>,
        new: Option<RefTarget>,
    ) -> RepoResult<()> {
        let parsed = RefName::parse(name).map_err(|e| RepoError::BadRef(e.to_string()))?;
        if let Some(RefTarget::Symbolic(s)) = &new {
            if !RefName::parse(s).is_ok_and(|r| r.is_branch()) {
                return Err(RepoError::BadRef(format!("{name} cannot name {s:?}: it is not a branch")));
            }
        }
        if let Some(RefTarget::Commit(c)) = &new {
            match self.repo.store().read(&c.0) {
                Ok(Object::Commit(_)) => {}
                Ok(o) => {
                    return Err(RepoError::BadRef(format!(
                        "{name} cannot point at a {}: {c}",
                        o.type_name()
                    )));
                }
                Err(e) => return Err(e.into()),
            }
        }
        let current = self.read_ref(parsed.as_str())?;
        if current != expected {
            return Err(RepoError::Conflict { name: name.to_string() });
        }
        let name = parsed.as_str().to_string();
        if current.is_none() && new.is_some() && name != HEAD {
            // A ref's file cannot also be a folder of refs: `a` and `a/b` cannot both exist.
            let below = format!("{name}/");
            let staged = self.refs.iter().find(|(k, (_, v))| {
                v.is_some() && (k.starts_with(&below) || name.starts_with(&format!("{k}/")))
            });
            let other = match staged {
                Some((k, _)) => Some(k.clone()),
                None => self.repo.ref_clash(&name)?,
            };
            if let Some(other) = other {
                return Err(RepoError::BadRef(format!(
                    "cannot create {name}: {other} exists, and a ref's name cannot also be a folder of refs; \
                     delete or rename {other} first"
                )));
            }
        }
        match self.refs.get_mut(&name) {
            Some(entry) => entry.1 = new,
            None => {
                self.refs.insert(name.clone(), (expected, new));
                self.order.push(name);
            }
        }
        Ok(())
    }

    /// Stages `name := new` from whatever value it has now.
    pub fn set_ref(&mut self, name: &str, new: Option<RefTarget>) -> RepoResult<()> {
        let current = self.read_ref(name)?;
        self.update_ref(name, current, new)
    }

    /// Stages a state file's content (none: remove it).
    pub fn set_file(&mut self, file: StateFile, content: Option<String>) {
        self.files.insert(file, content);
    }

    /// A state file as this transaction would leave it.
    fn file(&self, file: StateFile) -> RepoResult<Option<String>> {
        if let Some(c) = self.files.get(&file) {
            return Ok(c.clone());
        }
        let path = self.repo.dot_dir().join(file.file_name());
        match std::fs::read_to_string(&path) {
            Ok(t) => Ok(Some(t)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(source) => Err(RepoError::Io { action: "read", path, source }),
        }
    }

    /// Stages the merge in progress (none: no merge waits).
    pub fn set_merge(&mut self, p: Option<&Pending>) -> RepoResult<()> {
        let text =
            p.map(serde_json::to_string_pretty).transpose().map_err(|e| RepoError::Corrupt(e.to_string()))?;
        self.set_file(StateFile::Merge, text);
        Ok(())
    }

    /// Stages the bisection in progress (none: no bisection).
    pub fn set_bisect(&mut self, b: Option<&Bisect>) -> RepoResult<()> {
        let text =
            b.map(serde_json::to_string_pretty).transpose().map_err(|e| RepoError::Corrupt(e.to_string()))?;
        self.set_file(StateFile::Bisect, text);
        Ok(())
    }

    /// Stages the named remotes.
    pub fn set_remotes(&mut self, remotes: &BTreeMap<String, String>) -> RepoResult<()> {
        for name in remotes.keys() {
            crate::history::refs::check_component("remote", name)
                .map_err(|e| RepoError::BadRef(e.to_string()))?;
        }
        let text = serde_json::to_string_pretty(remotes).map_err(|e| RepoError::Corrupt(e.to_string()))?;
        self.set_file(StateFile::Remotes, Some(text));
        Ok(())
    }

    /// Records that this operation takes back `entry` (`relic undo`).
    pub fn set_undoes(&mut self, entry: OpEntryId) {
        self.undoes = Some(entry);
    }

    /// Marks the operation as a bisection's move, which `relic undo` passes over.
    pub fn set_transient(&mut self) {
        self.transient = true;
    }

    /// Records a step on `HEAD` as this transaction leaves it: evaluates `state`, writes the
    /// commit with HEAD (and `second`, for a merge) as parents and stages the move of the
    /// current branch (or the detached HEAD). Several steps chain into one operation.
    pub fn record(
        &mut self,
        op: crate::ops::Operation,
        state: &State,
        message: &str,
        second: Option<CommitId>,
    ) -> RepoResult<CommitId> {
        let head = self.head()?;
        let mesh = crate::ops::evaluate(self.repo.store(), state)?;
        let state_id = store::write_state(self.repo.store(), state)?;
        let commit = Commit {
            version: FORMAT_VERSION,
            parents: std::iter::once(head.commit()).chain(second).collect(),
            op,
            state: state_id,
            result: crate::mesh::result_hash(&mesh),
            author: self.ctx.author.clone(),
            time: self.ctx.time,
            message: message.to_string(),
            relic_version: crate::VERSION.to_string(),
        };
        let id = store::write_commit(self.repo.store(), &commit)?;
        let name = match &head {
            Head::Branch(b, _) => format!("{HEADS}{b}"),
            Head::Detached(_) => HEAD.to_string(),
        };
        self.update_ref(&name, Some(RefTarget::Commit(head.commit())), Some(RefTarget::Commit(id)))?;
        Ok(id)
    }

    /// Refuses what a merge or a bisection in progress forbids.
    fn check_rules(&self) -> RepoResult<()> {
        let head_moves = |t: &Self| -> RepoResult<bool> {
            let Some((old, new)) = t.refs.get(HEAD) else {
                let on = match t.repo.read_ref(HEAD)? {
                    Some(RefTarget::Symbolic(b)) => b,
                    _ => return Ok(false),
                };
                return Ok(t.refs.get(&on).is_some_and(|(o, n)| o != n));
            };
            Ok(old != new)
        };
        let merging = self.file(StateFile::Merge)?.is_some() && !self.files.contains_key(&StateFile::Merge);
        if merging && head_moves(self)? {
            return Err(RepoError::InProgress(
                "a merge is in progress: resolve its conflicts (`relic status`, `relic resolve`) or `relic merge --abort`"
                    .into(),
            ));
        }
        let bisecting = self.file(StateFile::Bisect)?.is_some() && !self.transient;
        if bisecting && self.refs.get(HEAD).is_some_and(|(o, n)| o != n) {
            return Err(RepoError::InProgress(
                "a bisection is in progress: `relic bisect good|bad|skip` to go on, `relic bisect reset` to end it"
                    .into(),
            ));
        }
        Ok(())
    }

    /// Commits everything: the operation-log entry, then the journal (the commit point), then
    /// refs, state files and the log head. Returns the entry's id (none if nothing changed).
    pub fn commit(self) -> RepoResult<Option<OpEntryId>> {
        self.check_rules()?;
        let fp = self.repo.hooks().failpoints.clone();
        let updates: Vec<RefUpdate> = self
            .order
            .iter()
            .filter_map(|n| {
                let (old, new) = &self.refs[n];
                (old != new).then(|| RefUpdate { name: n.clone(), old: old.clone(), new: new.clone() })
            })
            .collect();
        if updates.is_empty() && self.files.is_empty() {
            // No ref moves, but what the command staged (a deeper history) is kept.
            self.repo.store().flush()?;
            return Ok(None);
        }
        let op = if updates.is_empty() {
            None
        } else {
            let entry = OpEntry {
                version: FORMAT_VERSION,
                parent: self.repo.oplog_head()?,
                time: self.ctx.time,
                author: self.ctx.author.clone(),
                command: self.ctx.command.clone(),
                updates: updates.clone(),
                undoes: self.undoes,
                transient: self.transient,
            };
            let id = OpEntryId(self.repo.store().write(&Object::OpEntry(entry))?);
            Some(id)
        };
        // Every staged object (the entry's too) reaches the disk, synced, before the journal
        // names any of them.
        self.repo.store().flush()?;
        if op.is_some() {
            fp.hit("entry");
        }
        let journal = Journal {
            op,
            refs: updates.into_iter().map(|u| (u.name, u.new)).collect(),
            files: self.files.into_iter().collect(),
        };
        let path = self.repo.dot_dir().join(JOURNAL);
        let text = serde_json::to_vec(&journal).map_err(|e| RepoError::Corrupt(e.to_string()))?;
        crate::io::atomic_write(&path, |w| w.write_all(&text)).map_err(|source| RepoError::Io {
            action: "write",
            path: path.clone(),
            source,
        })?;
        fp.hit("journal");
        apply(self.repo, self.repo.hooks(), &journal)?;
        Ok(op)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The record of a process that has exited (and been reaped), on this host.
    fn gone_owner() -> LockOwner {
        let mut child = std::process::Command::new("true").spawn().expect("spawn true");
        let pid = child.id();
        let start = process_start(pid).unwrap_or_default();
        child.wait().expect("wait");
        LockOwner { pid, host: host_name(), start, since: 0, command: "relic smooth".into() }
    }

    #[test]
    fn a_lock_is_stale_only_while_it_still_holds_the_gone_owners_record() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("lock");
        let gone = serde_json::to_vec(&gone_owner()).expect("json");
        // Left by a command that died holding it: stale.
        std::fs::write(&path, &gone).expect("write");
        assert!(judge(&path, &gone).1);
        assert!(lock_is_stale(dir.path()));
        // Read while its holder was finishing: the holder removed it, then exited. Judging the
        // record read earlier by the process now gone is wrong: nothing is stale.
        std::fs::remove_file(&path).expect("rm");
        assert!(!judge(&path, &gone).1, "a released lock is not stale");
        // … or another command took the lock meanwhile: its lock is live, not stale.
        let live = serde_json::to_vec(&LockOwner::me("relic tag")).expect("json");
        std::fs::write(&path, &live).expect("write");
        assert!(!judge(&path, &gone).1, "a lock retaken by a live command is not stale");
        assert!(!judge(&path, &live).1);
        assert!(!lock_is_stale(dir.path()));
    }

    #[test]
    fn a_taken_lock_always_holds_its_owners_record_and_is_released_on_drop() {
        let dir = tempfile::tempdir().expect("tmp");
        let g = acquire(dir.path(), &Hooks::default(), "relic smooth").expect("acquire");
        let owner: LockOwner =
            serde_json::from_slice(&std::fs::read(dir.path().join("lock")).expect("lock")).expect("record");
        assert_eq!(owner.pid, std::process::id());
        assert!(!owner.is_gone() && !lock_is_stale(dir.path()));
        let names: Vec<String> = std::fs::read_dir(dir.path())
            .expect("dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["lock"], "no draft left beside the lock");
        drop(g);
        assert!(!dir.path().join("lock").exists());
    }
}
