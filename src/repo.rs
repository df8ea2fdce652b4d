//! The repository façade: a `.relic/` directory with its object store, refs and operation log.
//!
//! ```text
//! .relic/
//!   HEAD             "ref: refs/heads/main" or a commit id (detached)
//!   refs/heads/NAME  a commit id per branch
//!   refs/tags/NAME   a commit id per tag
//!   oplog            the id of the newest operation-log entry
//!   objects/ab/cd…   zstd-compressed objects, named by the blake3 of their encoding
//!   lock             present while a command moves refs
//! ```

use crate::history::refs::{self, HEAD, HEADS, RefFiles, TAGS};
use crate::history::revision::{self, Step};
use crate::mesh::{Mesh, MeshError, ResultHash, result_hash};
use crate::ops::{self, Operation};
use crate::store::{
    self, Commit, CommitId, FORMAT_VERSION, FsStore, Object, ObjectId, ObjectStore, OpEntry, OpEntryId,
    RefTarget, Signature, State, StateId, StoreError, Timestamp,
};
use crate::txn::{Hooks, LockGuard, Transaction};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use thiserror::Error;

/// The name of the repository directory.
pub const DOT_DIR: &str = ".relic";

/// An error of a repository command.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum RepoError {
    /// No `.relic` directory here or above.
    #[error("not a relic repository (no .relic in {} or any folder above it); run `relic init MESH` first", .0.display())]
    NotARepository(PathBuf),
    /// `relic init` where a repository exists.
    #[error("{} already holds a relic repository", .0.display())]
    AlreadyExists(PathBuf),
    /// The revision names nothing.
    #[error("unknown revision {rev:?}: {reason}")]
    UnknownRevision {
        /// The revision as given.
        rev: String,
        /// Why it names nothing.
        reason: String,
    },
    /// A bad ref name, or a ref that exists or is missing.
    #[error("{0}")]
    BadRef(String),
    /// Another command held the lock for longer than this one waits.
    #[error("another relic command is updating this repository: {owner} holds {} (waited {waited} s); retry when it is done", path.display())]
    Locked {
        /// The lock file.
        path: PathBuf,
        /// Who holds it.
        owner: String,
        /// Seconds waited.
        waited: u64,
    },
    /// A merge or bisection in progress forbids the command.
    #[error("{0}")]
    InProgress(String),
    /// The repository's own files are damaged (a truncated ref, an unreadable state file).
    #[error("the repository is damaged: {0} (`relic fsck` lists every problem)")]
    Corrupt(String),
    /// A ref changed between read and update: another writer won.
    #[error(
        "{name} moved while this command ran (another relic command updated it); nothing was changed, retry"
    )]
    Conflict {
        /// The ref.
        name: String,
    },
    /// The store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The evaluated mesh is invalid.
    #[error("evaluation failed: {0}")]
    Mesh(#[from] MeshError),
    /// A file-system error outside the store.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// What was being done.
        action: &'static str,
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Result of repository operations.
pub type RepoResult<T> = Result<T, RepoError>;

fn io_err(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> RepoError + use<> {
    let path = path.to_path_buf();
    move |source| RepoError::Io { action, path, source }
}

/// Who runs a command, when, and what they typed: recorded in commits and the operation log.
#[derive(Debug, Clone)]
pub struct CommandContext {
    /// The author.
    pub author: Signature,
    /// The time.
    pub time: Timestamp,
    /// The command line as typed.
    pub command: String,
}

/// Where `HEAD` points.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Head {
    /// On a branch (short name) and its commit.
    Branch(String, CommitId),
    /// Detached at a commit.
    Detached(CommitId),
}

impl Head {
    /// Returns the commit.
    pub fn commit(&self) -> CommitId {
        match self {
            Head::Branch(_, c) | Head::Detached(c) => *c,
        }
    }
}

/// One ref change requested of [`Repo::transact`]: `expected` must still hold when it runs.
#[derive(Debug, Clone)]
pub struct RefChange {
    /// Full ref name.
    pub name: String,
    /// The value it must have now.
    pub expected: Option<RefTarget>,
    /// The value to give it.
    pub new: Option<RefTarget>,
}

/// The outcome of verifying one commit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Verified {
    /// The commit.
    pub commit: CommitId,
    /// Its recorded result hash.
    pub recorded: ResultHash,
    /// The hash of its re-evaluated state.
    pub evaluated: ResultHash,
    /// A recorded derived value (pose matrices) that its inputs no longer give, if any.
    pub problem: Option<String>,
}

impl Verified {
    /// Returns whether the hashes agree and every recorded derived value re-derives.
    pub fn ok(&self) -> bool {
        self.recorded == self.evaluated && self.problem.is_none()
    }
}

/// What `relic fsck` found.
#[derive(Debug, Default, Clone)]
pub struct FsckReport {
    /// Objects read.
    pub objects: usize,
    /// Objects per type, in a fixed order.
    pub by_type: std::collections::BTreeMap<&'static str, usize>,
    /// Refs checked.
    pub refs: usize,
    /// Objects no ref or log entry reaches (left by an interrupted command; harmless).
    pub unreachable: usize,
    /// Everything that is wrong, one sentence each.
    pub problems: Vec<String>,
}

/// A relic repository.
#[derive(Debug, Clone)]
pub struct Repo {
    root: PathBuf,
    dot: PathBuf,
    store: FsStore,
    refs: RefFiles,
    hooks: Arc<Hooks>,
    /// The lock held for the whole command ([`Repo::lock`]), shared by clones.
    session: Arc<Mutex<Option<Arc<LockGuard>>>>,
}

impl Repo {
    fn at(root: PathBuf, dot: PathBuf) -> RepoResult<Repo> {
        let store = FsStore::new(dot.join("objects"))?;
        let refs = RefFiles::new(&dot);
        Ok(Repo { root, dot, store, refs, hooks: Arc::default(), session: Arc::default() })
    }

    /// Plugs in failpoints, the lock timeout and the wait reports.
    pub fn with_hooks(mut self, hooks: Hooks) -> Repo {
        self.store.set_failpoints(hooks.failpoints.clone());
        self.hooks = Arc::new(hooks);
        self
    }

    /// The hooks in use.
    pub fn hooks(&self) -> &Hooks {
        &self.hooks
    }

    pub(crate) fn refs(&self) -> &RefFiles {
        &self.refs
    }

    /// Holds `.relic/lock` until this repository value (and its clones) is dropped, so a whole
    /// command — its reads, its computation and its transactions — runs as one writer: a second
    /// writer waits for it instead of recording on top of a state it read before. Finishes an
    /// interrupted command first (replays its journal).
    pub fn lock(&self, command: &str) -> RepoResult<()> {
        let mut s = self.session.lock().unwrap_or_else(|p| p.into_inner());
        if s.is_none() {
            let g = crate::txn::acquire(&self.dot, &self.hooks, command)?;
            crate::txn::replay(self, &self.hooks)?;
            *s = Some(g);
        }
        Ok(())
    }

    /// Finishes a command a crash interrupted after its commit point, if any (waiting for the
    /// lock only then). Readers call it before reading refs.
    pub fn recover(&self) -> RepoResult<()> {
        if self.dot.join(crate::txn::JOURNAL).exists() {
            let _g = crate::txn::acquire(&self.dot, &self.hooks, "recover")?;
            crate::txn::replay(self, &self.hooks)?;
        }
        Ok(())
    }

    /// Opens a transaction: takes the lock (or shares the command's) and replays an interrupted
    /// journal.
    pub fn begin(&self, ctx: &CommandContext) -> RepoResult<Transaction<'_>> {
        let g = crate::txn::acquire(&self.dot, &self.hooks, &ctx.command)?;
        crate::txn::replay(self, &self.hooks)?;
        Ok(Transaction::new(self, g, ctx))
    }

    /// Finds the repository in `start` or the nearest folder above it.
    pub fn discover(start: &Path) -> RepoResult<Repo> {
        let abs = std::path::absolute(start).map_err(io_err("resolve", start))?;
        let mut dir = Some(abs.as_path());
        while let Some(d) = dir {
            let dot = d.join(DOT_DIR);
            if dot.join("HEAD").is_file() {
                return Repo::at(d.to_path_buf(), dot);
            }
            dir = d.parent();
        }
        Err(RepoError::NotARepository(abs))
    }

    /// Creates a repository in `dir` whose first commit imports `mesh` with `op`.
    ///
    /// Everything is built in a temporary folder and renamed into place last, so a failure
    /// leaves no `.relic`.
    pub fn init(
        dir: &Path,
        mesh: &Mesh,
        op: ops::Delineation,
        ctx: &CommandContext,
        message: &str,
    ) -> RepoResult<(Repo, CommitId)> {
        let dot = dir.join(DOT_DIR);
        if dot.exists() {
            return Err(RepoError::AlreadyExists(dir.to_path_buf()));
        }
        let tmp = dir.join(format!(".relic.init-{}-{}", std::process::id(), crate::io::unique_suffix()));
        let result = (|| {
            for sub in ["refs/heads", "refs/tags"] {
                std::fs::create_dir_all(tmp.join(sub)).map_err(io_err("create", &tmp))?;
            }
            let repo = Repo::at(dir.to_path_buf(), tmp.clone())?;
            let base = store::write_mesh(&repo.store, mesh)?;
            let state = State::of_base(base);
            let state_id = store::write_state(&repo.store, &state)?;
            let commit = Commit {
                version: FORMAT_VERSION,
                parents: vec![],
                op: Operation::Delineation(op),
                state: state_id,
                result: result_hash(mesh),
                author: ctx.author.clone(),
                time: ctx.time,
                message: message.to_string(),
                relic_version: crate::VERSION.to_string(),
            };
            let id = store::write_commit(&repo.store, &commit)?;
            let main = format!("{HEADS}main");
            repo.transact(
                &[
                    RefChange { name: main.clone(), expected: None, new: Some(RefTarget::Commit(id)) },
                    RefChange { name: HEAD.into(), expected: None, new: Some(RefTarget::Symbolic(main)) },
                ],
                ctx,
            )?;
            Ok(id)
        })();
        match result {
            Ok(id) => {
                std::fs::rename(&tmp, &dot).map_err(io_err("create", &dot))?;
                crate::io::sync_dir(dir);
                Ok((Repo::at(dir.to_path_buf(), dot)?, id))
            }
            Err(e) => {
                let _ = std::fs::remove_dir_all(&tmp);
                Err(e)
            }
        }
    }

    /// Creates an empty repository (no commit; `HEAD` names `refs/heads/main`) in `dir`, for a
    /// clone to fill.
    pub fn init_empty(dir: &Path) -> RepoResult<Repo> {
        let dot = dir.join(DOT_DIR);
        if dot.exists() {
            return Err(RepoError::AlreadyExists(dir.to_path_buf()));
        }
        for sub in ["refs/heads", "refs/tags", "objects"] {
            std::fs::create_dir_all(dot.join(sub)).map_err(io_err("create", &dot))?;
        }
        let head = dot.join(HEAD);
        crate::io::atomic_write(&head, |w| w.write_all(b"ref: refs/heads/main\n"))
            .map_err(io_err("write", &head))?;
        Repo::at(dir.to_path_buf(), dot)
    }

    /// Returns the folder that holds `.relic`.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Returns the `.relic` directory.
    pub fn dot_dir(&self) -> &Path {
        &self.dot
    }

    /// Returns the object store.
    pub fn store(&self) -> &FsStore {
        &self.store
    }

    /// Reads a ref by full name.
    pub fn read_ref(&self, name: &str) -> RepoResult<Option<RefTarget>> {
        let name = refs::RefName::parse(name).map_err(|e| RepoError::BadRef(e.to_string()))?;
        self.refs.read(name.as_str()).map_err(|e| match e.kind() {
            std::io::ErrorKind::InvalidData => RepoError::Corrupt(e.to_string()),
            _ => io_err("read", &self.dot.join(name.as_str()))(e),
        })
    }

    /// Lists refs below a prefix (`refs/heads/`, `refs/tags/`).
    pub fn list_refs(&self, prefix: &str) -> RepoResult<Vec<(String, CommitId)>> {
        self.refs.list(prefix).map_err(io_err("list", &self.dot.join(prefix)))
    }

    /// Returns where `HEAD` points.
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

    /// The named remotes (`.relic/remotes.json`: name → URL). A file that is not such a map is
    /// an error, never read as "no remotes" (the next write would lose them).
    pub fn remotes(&self) -> RepoResult<std::collections::BTreeMap<String, String>> {
        let path = self.dot.join("remotes.json");
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Default::default()),
            Err(e) => return Err(io_err("read", &path)(e)),
        };
        let map: std::collections::BTreeMap<String, String> = serde_json::from_str(&text).map_err(|e| {
            RepoError::Corrupt(format!("{} is not a JSON map of remote names to URLs: {e}", path.display()))
        })?;
        for name in map.keys() {
            refs::check_component("remote", name)
                .map_err(|e| RepoError::Corrupt(format!("{}: {e}", path.display())))?;
        }
        Ok(map)
    }

    /// Replaces the named remotes, in one transaction.
    pub fn set_remotes(
        &self,
        remotes: &std::collections::BTreeMap<String, String>,
        ctx: &CommandContext,
    ) -> RepoResult<()> {
        let mut tx = self.begin(ctx)?;
        tx.set_remotes(remotes)?;
        tx.commit()?;
        Ok(())
    }

    fn state_file<T: serde::de::DeserializeOwned>(&self, name: &str, what: &str) -> RepoResult<Option<T>> {
        let path = self.dot.join(name);
        match std::fs::read_to_string(&path) {
            Ok(t) => serde_json::from_str(&t)
                .map(Some)
                .map_err(|e| RepoError::Corrupt(format!("{} is not a readable {what}: {e}", path.display()))),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(io_err("read", &path)(e)),
        }
    }

    /// The merge waiting for its conflicts to be resolved (`.relic/MERGE`), if any.
    pub fn pending_merge(&self) -> RepoResult<Option<crate::history::merge::Pending>> {
        self.state_file("MERGE", "merge state")
    }

    /// The bisection in progress (`.relic/BISECT`), if any.
    pub fn bisection(&self) -> RepoResult<Option<crate::history::bisect::Bisect>> {
        self.state_file("BISECT", "bisection state")
    }

    /// Reads a commit.
    pub fn commit(&self, id: &CommitId) -> RepoResult<Commit> {
        Ok(store::read_commit(&self.store, id)?)
    }

    /// Resolves a revision (`HEAD`, `main~2`, `v1^2`, an id prefix) to a commit.
    pub fn resolve(&self, rev: &str) -> RepoResult<CommitId> {
        let unknown = |reason: String| RepoError::UnknownRevision { rev: rev.to_string(), reason };
        let parsed = revision::parse(rev).map_err(unknown)?;
        let mut id = self.resolve_base(parsed.base).map_err(|e| match e {
            RepoError::UnknownRevision { reason, .. } => unknown(reason),
            other => other,
        })?;
        for step in parsed.steps {
            let (n, first_only) = match step {
                Step::Parent(n) => (n, false),
                Step::Ancestor(n) => (n, true),
            };
            if first_only {
                for k in 0..n {
                    let c = self.commit(&id)?;
                    id = *c.parents.first().ok_or_else(|| {
                        unknown(format!("{} generations back reaches the delineation after {k}", n))
                    })?;
                }
            } else if n > 0 {
                let c = self.commit(&id)?;
                id = *c.parents.get(n - 1).ok_or_else(|| {
                    unknown(format!("commit {} has {} parent(s), not {n}", id.0.short(12), c.parents.len()))
                })?;
            }
        }
        Ok(id)
    }

    fn resolve_base(&self, base: &str) -> RepoResult<CommitId> {
        if base == HEAD || base == "@" {
            return Ok(self.head()?.commit());
        }
        let candidates = [
            base.to_string(),
            format!("{HEADS}{base}"),
            format!("{TAGS}{base}"),
            format!("refs/remotes/{base}"),
        ];
        for name in candidates.iter().filter(|n| n.starts_with("refs/")) {
            if refs::RefName::parse(name).is_ok() {
                if let Some(RefTarget::Commit(c)) = self.read_ref(name)? {
                    return Ok(c);
                }
            }
        }
        let lower = base.to_ascii_lowercase();
        if lower.len() >= 4 && lower.len() <= 64 && lower.chars().all(|c| c.is_ascii_hexdigit()) {
            let matches = self.commits_with_prefix(&lower)?;
            return match matches.as_slice() {
                [one] => Ok(*one),
                [] => Err(RepoError::UnknownRevision {
                    rev: base.into(),
                    reason: "no branch, tag or commit has that name or id prefix".into(),
                }),
                many => Err(RepoError::UnknownRevision {
                    rev: base.into(),
                    reason: format!(
                        "the prefix is ambiguous: {}",
                        many.iter().map(|c| c.0.short(16)).collect::<Vec<_>>().join(", ")
                    ),
                }),
            };
        }
        Err(RepoError::UnknownRevision {
            rev: base.into(),
            reason: "no branch, tag or commit has that name".into(),
        })
    }

    fn commits_with_prefix(&self, prefix: &str) -> RepoResult<Vec<CommitId>> {
        let mut out = Vec::new();
        for id in self.store.list()? {
            if id.to_hex().starts_with(prefix) {
                if let Ok(Object::Commit(_)) = self.store.read(&id) {
                    out.push(CommitId(id));
                }
            }
        }
        Ok(out)
    }

    /// Moves refs in one transaction: under `.relic/lock`, checks that every ref still has its
    /// expected value, then commits the new values with one operation-log entry. Returns the
    /// entry's id (none when no ref changes).
    pub fn transact(&self, changes: &[RefChange], ctx: &CommandContext) -> RepoResult<Option<OpEntryId>> {
        let mut tx = self.begin(ctx)?;
        for c in changes {
            tx.update_ref(&c.name, c.expected.clone(), c.new.clone())?;
        }
        tx.commit()
    }

    /// Like [`Repo::transact`], recording that the entry takes back `undone`.
    pub fn transact_undo(
        &self,
        changes: &[RefChange],
        ctx: &CommandContext,
        undone: OpEntryId,
    ) -> RepoResult<Option<OpEntryId>> {
        let mut tx = self.begin(ctx)?;
        for c in changes {
            tx.update_ref(&c.name, c.expected.clone(), c.new.clone())?;
        }
        tx.set_undoes(undone);
        tx.commit()
    }

    /// Records a step on `HEAD`: evaluates `state`, writes the commit with `HEAD` as its
    /// parent and moves the current branch (or the detached `HEAD`) to it, compare-and-swap.
    pub fn record(
        &self,
        op: Operation,
        state: &State,
        message: &str,
        ctx: &CommandContext,
    ) -> RepoResult<CommitId> {
        self.record_with(op, state, message, ctx, None)
    }

    /// Records a merge commit on `HEAD` whose second parent is `theirs`.
    pub fn record_merge(
        &self,
        op: Operation,
        state: &State,
        message: &str,
        ctx: &CommandContext,
        theirs: CommitId,
    ) -> RepoResult<CommitId> {
        self.record_with(op, state, message, ctx, Some(theirs))
    }

    fn record_with(
        &self,
        op: Operation,
        state: &State,
        message: &str,
        ctx: &CommandContext,
        second: Option<CommitId>,
    ) -> RepoResult<CommitId> {
        let mut tx = self.begin(ctx)?;
        let id = tx.record(op, state, message, second)?;
        tx.commit()?;
        Ok(id)
    }

    /// Returns the newest operation-log entry.
    pub fn oplog_head(&self) -> RepoResult<Option<OpEntryId>> {
        let path = self.dot.join("oplog");
        match std::fs::read_to_string(&path) {
            Ok(t) => ObjectId::from_hex(t.trim()).map(|id| Some(OpEntryId(id))).ok_or_else(|| {
                RepoError::BadRef(format!("{} holds {:?}, not an entry id", path.display(), t.trim()))
            }),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(io_err("read", &path)(e)),
        }
    }

    /// Returns the operation log, newest first.
    pub fn oplog(&self) -> RepoResult<Vec<(OpEntryId, OpEntry)>> {
        let mut out = Vec::new();
        let mut next = self.oplog_head()?;
        while let Some(id) = next {
            let e = store::read_op_entry(&self.store, &id)?;
            next = e.parent;
            out.push((id, e));
        }
        Ok(out)
    }

    /// Evaluates a state.
    pub fn evaluate(&self, state: &StateId) -> RepoResult<Mesh> {
        let s = store::read_state(&self.store, state)?;
        Ok(ops::evaluate(&self.store, &s)?)
    }

    /// Re-evaluates a commit's state and compares the hash with the recorded one.
    pub fn verify(&self, id: &CommitId) -> RepoResult<Verified> {
        let c = self.commit(id)?;
        let state = store::read_state(&self.store, &c.state)?;
        let mesh = ops::evaluate(&self.store, &state)?;
        let problem = ops::check_resolved(&self.store, &state)?;
        Ok(Verified { commit: *id, recorded: c.result, evaluated: result_hash(&mesh), problem })
    }

    /// Verifies many commits, reading shared objects once; calls `progress` after each.
    pub fn verify_all(
        &self,
        ids: &[CommitId],
        progress: &dyn crate::progress::Progress,
    ) -> RepoResult<Vec<Verified>> {
        let mut ev = ops::Evaluator::new(&self.store);
        let mut out = Vec::with_capacity(ids.len());
        for id in ids {
            let c = self.commit(id)?;
            let state = store::read_state(&self.store, &c.state)?;
            let mesh = ev.evaluate(&state)?;
            let problem = ops::check_resolved(&self.store, &state)?;
            out.push(Verified { commit: *id, recorded: c.result, evaluated: result_hash(&mesh), problem });
            progress.advance(1);
        }
        Ok(out)
    }

    /// The merge base of two commits: the newest common ancestor (log order of `b`).
    pub fn merge_base(&self, a: CommitId, b: CommitId) -> RepoResult<Option<CommitId>> {
        let ours: std::collections::BTreeSet<CommitId> =
            crate::history::walk::ancestors(&self.store, &[a])?.into_iter().map(|(id, _)| id).collect();
        Ok(crate::history::walk::ancestors(&self.store, &[b])?
            .into_iter()
            .map(|(id, _)| id)
            .find(|id| ours.contains(id)))
    }

    /// Returns every commit a ref or `HEAD` reaches, in log order.
    pub fn all_commits(&self) -> RepoResult<Vec<(CommitId, Commit)>> {
        let mut starts: Vec<CommitId> = Vec::new();
        starts.extend(self.list_refs("refs/")?.into_iter().map(|(_, c)| c));
        if let Ok(h) = self.head() {
            starts.push(h.commit());
        }
        starts.sort();
        starts.dedup();
        Ok(crate::history::walk::ancestors(&self.store, &starts)?)
    }

    /// Checks every object's hash and encoding, every reference between objects, every ref and
    /// the operation log.
    pub fn fsck(&self) -> RepoResult<FsckReport> {
        use rayon::prelude::*;
        let mut report = FsckReport::default();
        let ids = self.store.list()?;
        report.objects = ids.len();
        let decoded: Vec<(ObjectId, Result<Object, StoreError>)> =
            ids.par_iter().map(|id| (*id, self.store.read(id))).collect();
        let mut objects = std::collections::BTreeMap::new();
        for (id, r) in decoded {
            match r {
                Ok(o) => {
                    *report.by_type.entry(o.type_name()).or_default() += 1;
                    objects.insert(id, o);
                }
                Err(e) => report.problems.push(e.to_string()),
            }
        }
        for (id, o) in &objects {
            for r in o.references() {
                if !objects.contains_key(&r) && !self.store.contains(&r) {
                    report.problems.push(format!("{} {id} refers to missing object {r}", o.type_name()));
                }
            }
            if let Object::Mesh(_) = o {
                if let Err(e) = store::read_mesh(&self.store, &store::MeshId(*id)) {
                    report.problems.push(format!("mesh {id}: {e}"));
                }
            }
        }
        // Refs.
        let mut roots: Vec<ObjectId> = Vec::new();
        let mut named: Vec<(String, RefTarget)> = Vec::new();
        for (name, c) in self.list_refs("refs/")? {
            named.push((name, RefTarget::Commit(c)));
        }
        match self.read_ref(HEAD) {
            Ok(Some(t)) => named.push((HEAD.into(), t)),
            Ok(None) => report.problems.push("HEAD is missing".into()),
            Err(e) => report.problems.push(e.to_string()),
        }
        for (name, t) in &named {
            report.refs += 1;
            match t {
                RefTarget::Commit(c) => {
                    roots.push(c.0);
                    match objects.get(&c.0) {
                        Some(Object::Commit(_)) => {}
                        Some(o) => report
                            .problems
                            .push(format!("{name} points at a {}, not a commit: {c}", o.type_name())),
                        None => report.problems.push(format!("{name} points at missing commit {c}")),
                    }
                }
                RefTarget::Symbolic(s) => {
                    if !matches!(self.read_ref(s), Ok(Some(RefTarget::Commit(_)))) {
                        report.problems.push(format!("{name} names {s}, which does not exist"));
                    }
                }
            }
        }
        match self.oplog_head() {
            Ok(Some(h)) => {
                if objects.contains_key(&h.0) {
                    roots.push(h.0);
                } else {
                    report.problems.push(format!("the operation log's head {h} is missing"));
                }
            }
            Ok(None) => report.problems.push("the operation log is missing".into()),
            Err(e) => report.problems.push(e.to_string()),
        }
        // Reachability.
        let mut seen = std::collections::BTreeSet::new();
        let mut stack = roots;
        while let Some(id) = stack.pop() {
            if !seen.insert(id) {
                continue;
            }
            if let Some(o) = objects.get(&id) {
                stack.extend(o.references());
            }
        }
        report.unreachable = objects.keys().filter(|id| !seen.contains(id)).count();
        Ok(report)
    }
}
