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
    RefTarget, RepoStore, Signature, StageHold, State, StateId, StoreError, Timestamp,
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
    /// A bad value given to the library (the name of the value and why).
    #[error("{0}")]
    BadInput(String),
    /// A merge or bisection in progress forbids the command.
    #[error("{0}")]
    InProgress(String),
    /// A commit a partial clone did not fetch (the first parent of its oldest commit).
    #[error(
        "commit {} is beyond this partial clone's history; `relic fetch --deepen N` brings older commits",
        .0.0.short(12)
    )]
    NotFetched(CommitId),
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

/// What [`Repo::all_commits`] finds.
#[derive(Debug, Clone)]
pub struct Reachable {
    /// Every commit a ref or `HEAD` reaches, in log order.
    pub commits: Vec<(CommitId, Commit)>,
    /// The refs whose commit is missing or corrupt (history lost or damaged), one sentence each.
    pub unreadable: Vec<String>,
    /// The refs at another type of object (a damaged ref, like a malformed ref file), walked
    /// past; one sentence each.
    pub not_commits: Vec<String>,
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

/// Names the oldest operation-log entry kept by `relic gc --keep-ops`.
const OPLOG_CUT: &str = "oplog-cut";

/// What `relic gc` did.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct GcReport {
    /// Objects removed.
    pub removed: usize,
    /// Their size on disk.
    pub bytes: u64,
    /// Objects kept (reachable).
    pub kept: usize,
    /// Operation-log entries cut off.
    pub dropped_ops: usize,
}

/// A relic repository.
#[derive(Debug, Clone)]
pub struct Repo {
    root: PathBuf,
    dot: PathBuf,
    store: RepoStore,
    refs: RefFiles,
    hooks: Arc<Hooks>,
    /// The lock held for the whole command ([`Repo::lock`]) and its stage, shared by clones.
    session: Arc<Mutex<Option<Session>>>,
    /// A reader's pinned picture of the refs ([`Repo::pin_view`]), shared by clones.
    view: Arc<Mutex<Option<Arc<View>>>>,
}

/// What a command holds while it runs as one writer: the lock, and the stage of its objects.
type Session = (Arc<LockGuard>, StageHold);

/// One operation's refs, log head and state files, read consistently ([`Repo::pin_view`]).
#[derive(Debug, Default)]
struct View {
    /// Every file below `refs/` (its target, or why it is not a valid ref) and `HEAD`.
    refs: std::collections::BTreeMap<String, Result<RefTarget, String>>,
    /// The text of `.relic/oplog`.
    oplog: Option<String>,
    /// `MERGE`, `BISECT`, `remotes.json`.
    files: std::collections::BTreeMap<&'static str, Option<String>>,
}

fn read_optional(path: &Path) -> RepoResult<Option<Vec<u8>>> {
    match std::fs::read(path) {
        Ok(b) => Ok(Some(b)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(io_err("read", path)(e)),
    }
}

impl Repo {
    fn at(root: PathBuf, dot: PathBuf) -> RepoResult<Repo> {
        let store = RepoStore::new(FsStore::new(dot.join("objects"))?);
        store.disk().set_shallow(read_shallow(&dot).into_iter().map(|c| c.0).collect());
        let refs = RefFiles::new(&dot);
        Ok(Repo {
            root,
            dot,
            store,
            refs,
            hooks: Arc::default(),
            session: Arc::default(),
            view: Arc::default(),
        })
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
    /// interrupted command first (replays its journal). Until then, objects the command writes
    /// are staged in memory ([`RepoStore`]) and reach the disk only when a transaction commits,
    /// so a command refused late writes nothing.
    pub fn lock(&self, command: &str) -> RepoResult<()> {
        self.unpin_view();
        let mut s = self.session.lock().unwrap_or_else(|p| p.into_inner());
        if s.is_none() {
            let g = crate::txn::acquire(&self.dot, &self.hooks, command)?;
            crate::txn::replay(self, &self.hooks)?;
            crate::txn::remove_dead_lock_drafts(&self.dot);
            *s = Some((g, self.store.hold()));
        }
        Ok(())
    }

    /// Finishes a command a crash interrupted after its commit point, if any (waiting for the
    /// lock only then). Readers call it before reading refs.
    /// A stale lock (its process is gone) is broken too, and the temporary files of processes
    /// that are gone are removed.
    pub fn recover(&self) -> RepoResult<()> {
        if crate::txn::lock_is_stale(&self.dot) {
            // The killed command's temporary files go with its lock.
            let g = crate::txn::acquire(&self.dot, &self.hooks, "recover")?;
            for line in self.fsck_repair()? {
                self.hooks.note(&line);
            }
            drop(g);
        }
        for path in crate::txn::remove_dead_lock_drafts(&self.dot) {
            self.hooks.note(&format!(
                "removed {}, left by a command killed while it took the lock",
                path.display()
            ));
        }
        self.replay_journal()
    }

    /// Finishes a command a crash interrupted after its commit point (replays its journal),
    /// leaving any stale lock for [`Repo::fsck`] to report. A journal under a live lock is
    /// being applied by its writer right now: a reader does not wait for it ([`Repo::pin_view`]
    /// reads through it).
    pub fn replay_journal(&self) -> RepoResult<()> {
        let live = self.dot.join("lock").exists() && !crate::txn::lock_is_stale(&self.dot);
        if self.dot.join(crate::txn::JOURNAL).exists() && !live {
            let _g = crate::txn::acquire(&self.dot, &self.hooks, "recover")?;
            crate::txn::replay(self, &self.hooks)?;
        }
        Ok(())
    }

    /// Pins one operation's picture of the refs, the operation-log head and the state files for
    /// the rest of this repository value's reads (a reader's command: `log`, `status`, `verify`,
    /// `fsck`), so a writer committing meanwhile is seen entirely or not at all.
    ///
    /// The refs are read between two reads of `.relic/journal` and `.relic/oplog`; when either
    /// changed in between, they are read again. A journal present both times belongs to a writer
    /// between its commit point and its last ref write: its values are laid over what was read,
    /// which gives exactly its new operation (every ref it does not name is untouched by it).
    pub fn pin_view(&self) -> RepoResult<()> {
        let journal = self.dot.join(crate::txn::JOURNAL);
        let oplog = self.dot.join("oplog");
        let began = std::time::Instant::now();
        for attempt in 0u64.. {
            let (j1, o1) = (read_optional(&journal)?, read_optional(&oplog)?);
            let mut view = View::default();
            let scanned = self.refs.scan("refs/").map_err(io_err("list", &self.dot.join("refs")))?;
            view.refs.extend(scanned);
            match self.refs.read(HEAD) {
                Ok(Some(t)) => {
                    view.refs.insert(HEAD.into(), Ok(t));
                }
                Ok(None) => {}
                Err(e) => {
                    view.refs.insert(HEAD.into(), Err(e.to_string()));
                }
            }
            for f in [
                crate::txn::StateFile::Merge,
                crate::txn::StateFile::Bisect,
                crate::txn::StateFile::Remotes,
                crate::txn::StateFile::Shallow,
            ] {
                let bytes = read_optional(&self.dot.join(f.file_name()))?;
                view.files.insert(f.file_name(), bytes.map(|b| String::from_utf8_lossy(&b).into_owned()));
            }
            let (j2, o2) = (read_optional(&journal)?, read_optional(&oplog)?);
            if j1 == j2 && o1 == o2 {
                view.oplog = o1.map(|b| String::from_utf8_lossy(&b).into_owned());
                if let Some(bytes) = j1 {
                    let j = crate::txn::parse_journal(&journal, &bytes)?;
                    for (name, t) in j.refs {
                        match t {
                            Some(t) => view.refs.insert(name, Ok(t)),
                            None => view.refs.remove(&name),
                        };
                    }
                    for (f, content) in j.files {
                        view.files.insert(f.file_name(), content);
                    }
                    if let Some(op) = j.op {
                        view.oplog = Some(format!("{op}\n"));
                    }
                }
                *self.view.lock().unwrap_or_else(|p| p.into_inner()) = Some(Arc::new(view));
                return Ok(());
            }
            if began.elapsed() > self.hooks.lock_timeout {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(attempt.min(20)));
        }
        Err(RepoError::Locked {
            path: self.dot.join("lock"),
            owner: "writers that keep committing".into(),
            waited: began.elapsed().as_secs(),
        })
    }

    /// Forgets the pinned view: reads go to the files again.
    fn unpin_view(&self) {
        *self.view.lock().unwrap_or_else(|p| p.into_inner()) = None;
    }

    fn pinned(&self) -> Option<Arc<View>> {
        self.view.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// Every file below `refs/` with its target or why it is not a valid ref (from the pinned
    /// view when there is one).
    fn scan_refs(&self, prefix: &str) -> RepoResult<Vec<(String, Result<RefTarget, String>)>> {
        match self.pinned() {
            Some(v) => Ok(v
                .refs
                .iter()
                .filter(|(n, _)| n.starts_with(prefix) && n.starts_with("refs/"))
                .map(|(n, r)| (n.clone(), r.clone()))
                .collect()),
            None => self.refs.scan(prefix).map_err(io_err("list", &self.dot.join(prefix))),
        }
    }

    /// A state file's text (from the pinned view when there is one).
    fn read_state_text(&self, name: &str) -> RepoResult<Option<String>> {
        if let Some(v) = self.pinned() {
            if let Some(t) = v.files.get(name) {
                return Ok(t.clone());
            }
        }
        let path = self.dot.join(name);
        match std::fs::read_to_string(&path) {
            Ok(t) => Ok(Some(t)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(io_err("read", &path)(e)),
        }
    }

    /// Opens a transaction: takes the lock (or shares the command's) and replays an interrupted
    /// journal.
    pub fn begin(&self, ctx: &CommandContext) -> RepoResult<Transaction<'_>> {
        self.unpin_view();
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
    /// `mesh` is in `op.units` (one of [`ops::UNITS`]); the repository keeps it in millimetres,
    /// the length every measurement, pose vector and export uses.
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
        check_new_repository(dir)?;
        let mesh = in_millimetres(mesh, &op)?;
        let repo = Repo::stage(dir, INIT_PREFIX)?;
        match repo.first_commit(&mesh, op, ctx, message).and_then(|id| Ok((repo.publish()?, id))) {
            Ok(done) => Ok(done),
            Err(e) => {
                repo.discard();
                Err(e)
            }
        }
    }

    /// Records the first commit of an empty repository that [`Repo::init_staged_demo`] staged:
    /// `mesh` (in `op.units`) imported with `op`, `main` made and `HEAD` naming it, as
    /// [`Repo::init`] does in place.
    pub fn delineate(
        &self,
        mesh: &Mesh,
        op: ops::Delineation,
        ctx: &CommandContext,
        message: &str,
    ) -> RepoResult<CommitId> {
        let mesh = in_millimetres(mesh, &op)?;
        self.first_commit(&mesh, op, ctx, message)
    }

    /// The first commit of an empty repository: `mesh` (in millimetres) imported with `op`.
    fn first_commit(
        &self,
        mesh: &Mesh,
        op: ops::Delineation,
        ctx: &CommandContext,
        message: &str,
    ) -> RepoResult<CommitId> {
        let base = store::write_mesh(&self.store, mesh)?;
        let state = State::of_base(base);
        let state_id = store::write_state(&self.store, &state)?;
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
        let id = store::write_commit(&self.store, &commit)?;
        let main = format!("{HEADS}main");
        self.transact(
            &[
                RefChange { name: main.clone(), expected: None, new: Some(RefTarget::Commit(id)) },
                RefChange { name: HEAD.into(), expected: None, new: Some(RefTarget::Symbolic(main)) },
            ],
            ctx,
        )?;
        Ok(id)
    }

    /// An empty repository for `dir` in a temporary folder `PREFIX`PID-… beside where `.relic`
    /// goes, for [`Repo::publish`] to rename into place once it is complete; the folders
    /// interrupted inits and clones left there go first.
    fn stage(dir: &Path, prefix: &str) -> RepoResult<Repo> {
        check_new_repository(dir)?;
        for (left, _) in staging_leftovers(dir) {
            let _ = std::fs::remove_dir_all(&left);
        }
        let tmp = dir.join(format!("{prefix}{}-{}", std::process::id(), crate::io::unique_suffix()));
        for sub in ["refs/heads", "refs/tags"] {
            std::fs::create_dir_all(tmp.join(sub)).map_err(io_err("create", &tmp))?;
        }
        Repo::at(dir.to_path_buf(), tmp)
    }

    /// Creates an empty repository (no commit; `HEAD` names `refs/heads/main`) for `dir`, for a
    /// clone to fill. It is made in a temporary folder beside where `.relic` goes, which
    /// [`Repo::publish`] renames into place once the clone is complete: an interrupted clone
    /// leaves no `.relic` (so the next clone into `dir` is not refused), and its folder is
    /// removed by the next clone into `dir` or by `relic fsck --repair`, once its process is
    /// gone.
    pub fn init_staged(dir: &Path) -> RepoResult<Repo> {
        let repo = Repo::stage(dir, CLONE_PREFIX)?;
        let head = repo.dot.join(HEAD);
        if let Err(e) = crate::io::atomic_write(&head, |w| w.write_all(b"ref: refs/heads/main\n")) {
            repo.discard();
            return Err(io_err("write", &head)(e));
        }
        Ok(repo)
    }

    /// Creates an empty repository (no commit, no `HEAD`; [`Repo::delineate`] records its first
    /// commit) for `relic demo` to fill, staged as [`Repo::init_staged`] stages a clone's: an
    /// interrupted demo leaves no `.relic`, and its folder is removed by the next demo, clone
    /// or init into `dir`, or by `relic fsck --repair`, once its process is gone. The files
    /// the demo writes beside the repository go to [`Repo::staged_files`] meanwhile, so an
    /// interrupted demo leaves none of them either.
    pub fn init_staged_demo(dir: &Path) -> RepoResult<Repo> {
        Repo::stage(dir, DEMO_PREFIX)
    }

    /// Builds a repository in `dir` staged: `stage` makes it ([`Repo::init_staged`] or
    /// [`Repo::init_staged_demo`]), with `hooks`; `fill` fills it; then it is published as
    /// `.relic`. On any failure the staged folder goes, and `dir` too when `made_dir` says the
    /// caller created it for this repository, so nothing is left.
    pub fn build_staged<T, E: From<RepoError>>(
        dir: &Path,
        made_dir: bool,
        stage: fn(&Path) -> RepoResult<Repo>,
        hooks: Hooks,
        fill: impl FnOnce(&Repo) -> Result<T, E>,
    ) -> Result<(Repo, T), E> {
        let remove_made = || {
            if made_dir {
                let _ = std::fs::remove_dir(dir);
            }
        };
        let staged = match stage(dir) {
            Ok(r) => r.with_hooks(hooks),
            Err(e) => {
                remove_made();
                return Err(e.into());
            }
        };
        match fill(&staged).and_then(|t| Ok((staged.publish()?, t))) {
            Ok(done) => Ok(done),
            Err(e) => {
                staged.discard();
                remove_made();
                Err(e)
            }
        }
    }

    /// The folder, inside a staged repository, of the files that go beside `.relic`:
    /// [`Repo::publish`] moves each into the repository's folder (replacing a file of its
    /// name) before the repository itself. Made if missing; refused for a repository in place.
    pub fn staged_files(&self) -> RepoResult<PathBuf> {
        if self.dot == self.root.join(DOT_DIR) {
            return Err(RepoError::BadInput(format!(
                "{}: the repository is in place; it has no staged files",
                self.dot.display()
            )));
        }
        let dir = self.dot.join(STAGED_FILES);
        std::fs::create_dir_all(&dir).map_err(io_err("create", &dir))?;
        Ok(dir)
    }

    /// Renames a repository [`Repo::init_staged`] or [`Repo::init_staged_demo`] made into place
    /// as `.relic`, and returns it there (on failure, the staged folder is left for
    /// [`Repo::discard`]). The files of [`Repo::staged_files`] go first, each renamed beside
    /// where `.relic` goes: a crash between leaves whole files and no repository, which the
    /// next demo makes again.
    pub fn publish(&self) -> RepoResult<Repo> {
        let dot = self.root.join(DOT_DIR);
        if dot.exists() {
            return Err(RepoError::AlreadyExists(self.root.clone()));
        }
        let files = self.dot.join(STAGED_FILES);
        if self.dot != dot && files.is_dir() {
            let mut names: Vec<_> = std::fs::read_dir(&files)
                .map_err(io_err("read", &files))?
                .map(|e| e.map(|e| e.file_name()))
                .collect::<Result<_, _>>()
                .map_err(io_err("read", &files))?;
            names.sort();
            for name in names {
                let to = self.root.join(&name);
                std::fs::rename(files.join(&name), &to).map_err(io_err("write", &to))?;
            }
            crate::io::sync_dir(&self.root);
            std::fs::remove_dir(&files).map_err(io_err("remove", &files))?;
        }
        std::fs::rename(&self.dot, &dot).map_err(io_err("create", &dot))?;
        crate::io::sync_dir(&self.root);
        Repo::at(self.root.clone(), dot)
    }

    /// Removes a repository [`Repo::init_staged`] or [`Repo::init_staged_demo`] made that is not
    /// to be published (a clone or demo that failed); a repository in place as `.relic` is
    /// never removed.
    pub fn discard(self) {
        if self.dot != self.root.join(DOT_DIR) {
            let _ = std::fs::remove_dir_all(&self.dot);
        }
    }

    /// Returns the folder that holds `.relic`.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Returns the `.relic` directory.
    pub fn dot_dir(&self) -> &Path {
        &self.dot
    }

    /// Returns the object store (staged objects included).
    pub fn store(&self) -> &RepoStore {
        &self.store
    }

    /// Reads a ref by full name.
    pub fn read_ref(&self, name: &str) -> RepoResult<Option<RefTarget>> {
        let name = refs::RefName::parse(name).map_err(|e| RepoError::BadRef(e.to_string()))?;
        if let Some(v) = self.pinned() {
            return match v.refs.get(name.as_str()) {
                None => Ok(None),
                Some(Ok(t)) => Ok(Some(t.clone())),
                Some(Err(e)) => Err(RepoError::Corrupt(e.clone())),
            };
        }
        self.refs.read(name.as_str()).map_err(|e| match e.kind() {
            std::io::ErrorKind::InvalidData => RepoError::Corrupt(e.to_string()),
            _ => io_err("read", &self.dot.join(name.as_str()))(e),
        })
    }

    /// A ref on disk that keeps a new ref `name` from being created ([`RefFiles::clash`]).
    pub(crate) fn ref_clash(&self, name: &str) -> RepoResult<Option<String>> {
        self.refs.clash(name).map_err(io_err("read", &self.dot.join(name)))
    }

    /// Lists refs below a prefix (`refs/heads/`, `refs/tags/`).
    pub fn list_refs(&self, prefix: &str) -> RepoResult<Vec<(String, CommitId)>> {
        Ok(self
            .scan_refs(prefix)?
            .into_iter()
            .filter_map(|(n, r)| match r {
                Ok(RefTarget::Commit(c)) => Some((n, c)),
                _ => None,
            })
            .collect())
    }

    /// The ref files below `refs/` that are not valid refs (a bad name, a truncated id), one
    /// sentence each; [`Repo::list_refs`] leaves them out.
    pub fn bad_refs(&self) -> RepoResult<Vec<String>> {
        let all = self.scan_refs("refs/")?;
        Ok(all.into_iter().filter_map(|(_, r)| r.err()).collect())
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
        let Some(text) = self.read_state_text("remotes.json")? else { return Ok(Default::default()) };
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
        match self.read_state_text(name)? {
            Some(t) => serde_json::from_str(&t)
                .map(Some)
                .map_err(|e| RepoError::Corrupt(format!("{} is not a readable {what}: {e}", path.display()))),
            None => Ok(None),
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

    /// Reads a commit; one a partial clone did not fetch is [`RepoError::NotFetched`].
    pub fn commit(&self, id: &CommitId) -> RepoResult<Commit> {
        store::read_commit(&self.store, id).map_err(|e| match e {
            StoreError::NotFound { .. } if self.store.is_shallow_boundary(&id.0) => {
                RepoError::NotFetched(*id)
            }
            other => other.into(),
        })
    }

    /// Resolves a revision (`HEAD`, `main~2`, `v1^2`, an id prefix) to a commit.
    pub fn resolve(&self, rev: &str) -> RepoResult<CommitId> {
        let unknown = |reason: String| RepoError::UnknownRevision { rev: rev.to_string(), reason };
        let parsed = revision::parse(rev).map_err(unknown)?;
        let mut id = self.resolve_base(parsed.base).map_err(|e| match e {
            RepoError::UnknownRevision { reason, .. } => unknown(reason),
            other => other,
        })?;
        // A partial clone's history ends at commits it did not fetch: naming one is not corruption.
        let shallow = if parsed.steps.is_empty() { Default::default() } else { self.shallow() };
        let fetched = |id: CommitId| {
            if shallow.contains(&id) {
                Err(unknown(format!(
                    "it reaches commit {}, which this partial clone did not fetch; `relic fetch --deepen N` brings older commits",
                    id.0.short(12)
                )))
            } else {
                Ok(id)
            }
        };
        for step in parsed.steps {
            let (n, first_only) = match step {
                Step::Parent(n) => (n, false),
                Step::Ancestor(n) => (n, true),
            };
            if first_only {
                for k in 0..n {
                    let c = self.commit(&id)?;
                    id = fetched(*c.parents.first().ok_or_else(|| {
                        unknown(format!("{} generations back reaches the delineation after {k}", n))
                    })?)?;
                }
            } else if n > 0 {
                let c = self.commit(&id)?;
                id = fetched(*c.parents.get(n - 1).ok_or_else(|| {
                    unknown(format!("commit {} has {} parent(s), not {n}", id.0.short(12), c.parents.len()))
                })?)?;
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
        let short_hex = !lower.is_empty() && lower.len() < 4 && lower.chars().all(|c| c.is_ascii_hexdigit());
        Err(RepoError::UnknownRevision {
            rev: base.into(),
            reason: if short_hex {
                "no branch or tag has that name, and a commit id prefix needs at least 4 hex digits".into()
            } else {
                "no branch, tag or commit has that name".into()
            },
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
        let text = match self.pinned() {
            Some(v) => v.oplog.clone(),
            None => match std::fs::read_to_string(&path) {
                Ok(t) => Some(t),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
                Err(e) => return Err(io_err("read", &path)(e)),
            },
        };
        match text {
            Some(t) => ObjectId::from_hex(t.trim()).map(|id| Some(OpEntryId(id))).ok_or_else(|| {
                RepoError::BadRef(format!("{} holds {:?}, not an entry id", path.display(), t.trim()))
            }),
            None => Ok(None),
        }
    }

    /// Returns the operation log, newest first (back to the oldest entry `relic gc --keep-ops`
    /// kept).
    pub fn oplog(&self) -> RepoResult<Vec<(OpEntryId, OpEntry)>> {
        let cut = self.oplog_cut();
        let mut out = Vec::new();
        let mut next = self.oplog_head()?;
        while let Some(id) = next {
            let e = store::read_op_entry(&self.store, &id)?;
            next = if Some(id) == cut { None } else { e.parent };
            out.push((id, e));
        }
        Ok(out)
    }

    /// The oldest operation-log entry `relic gc --keep-ops` kept, if it cut the log.
    fn oplog_cut(&self) -> Option<OpEntryId> {
        let text = std::fs::read_to_string(self.dot.join(OPLOG_CUT)).ok()?;
        ObjectId::from_hex(text.trim()).map(OpEntryId)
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

    /// Every commit a ref or `HEAD` reaches, in log order, and the refs whose tip cannot be
    /// walked from, one sentence each (each tip is read once).
    pub fn all_commits(&self) -> RepoResult<Reachable> {
        let mut named = self.list_refs("refs/")?;
        if let Ok(Some(RefTarget::Commit(c))) = self.read_ref(HEAD) {
            named.push((HEAD.into(), c));
        }
        let (mut starts, mut unreadable, mut not_commits) = (Vec::new(), Vec::new(), Vec::new());
        for (name, c) in named {
            match self.store.read(&c.0) {
                Ok(Object::Commit(_)) => starts.push(c),
                Ok(o) => not_commits.push(format!("{name} points at a {}, not a commit: {c}", o.type_name())),
                Err(e) => unreadable
                    .push(format!("{name} points at commit {}, which cannot be read: {e}", c.0.short(12))),
            }
        }
        starts.sort();
        starts.dedup();
        let commits = crate::history::walk::ancestors(&self.store, &starts)?;
        Ok(Reachable { commits, unreadable, not_commits })
    }

    /// Checks every object's hash and encoding, every reference between objects, every ref (its
    /// file, its name, its target), the operation log and whether the refs are where it says, and
    /// looks for stale locks and leftovers of interrupted commands. Never stops at the first
    /// problem: each is one sentence of the report.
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
        let cut = self.oplog_cut();
        for (id, o) in &objects {
            let refs = match o {
                // Entries older than a `gc --keep-ops` cut are gone on purpose.
                Object::OpEntry(e) if cut.is_some() => {
                    let mut v = Vec::new();
                    for u in &e.updates {
                        for t in [&u.old, &u.new].into_iter().flatten() {
                            if let RefTarget::Commit(c) = t {
                                v.push(c.0);
                            }
                        }
                    }
                    v
                }
                _ => o.references(),
            };
            for r in refs {
                if !objects.contains_key(&r)
                    && !self.store.contains(&r)
                    && !self.store.is_shallow_boundary(&r)
                {
                    report.problems.push(format!("{} {id} refers to missing object {r}", o.type_name()));
                }
            }
            if let Object::Mesh(_) = o {
                if let Err(e) = store::read_mesh(&self.store, &store::MeshId(*id)) {
                    report.problems.push(format!("mesh {id}: {e}"));
                }
            }
        }
        // Refs: every file below refs/, then HEAD.
        let mut roots: Vec<ObjectId> = Vec::new();
        let mut named: Vec<(String, RefTarget)> = Vec::new();
        match self.scan_refs("refs/") {
            Ok(all) => {
                for (name, r) in all {
                    match r {
                        Ok(RefTarget::Symbolic(s)) => {
                            report.refs += 1;
                            report
                                .problems
                                .push(format!("{name} is a symbolic ref (to {s}); only HEAD may be one"));
                        }
                        Ok(t) => named.push((name, t)),
                        Err(e) => {
                            report.refs += 1;
                            report.problems.push(e);
                        }
                    }
                }
            }
            Err(e) => report.problems.push(format!("cannot list the refs: {e}")),
        }
        match self.read_ref(HEAD) {
            Ok(Some(t)) => named.push((HEAD.into(), t)),
            Ok(None) => report.problems.push("HEAD is missing".into()),
            Err(e) => report.problems.push(e.to_string()),
        }
        let mut actual = std::collections::BTreeMap::new();
        for (name, t) in &named {
            report.refs += 1;
            actual.insert(name.clone(), t.clone());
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
        // The operation log, and the refs it says there are.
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
        match self.oplog() {
            Ok(log) => {
                let mut expected = std::collections::BTreeMap::new();
                let mut touched = std::collections::BTreeSet::new();
                for (_, e) in log.iter().rev() {
                    for u in &e.updates {
                        touched.insert(u.name.clone());
                        match &u.new {
                            Some(t) => expected.insert(u.name.clone(), t.clone()),
                            None => expected.remove(&u.name),
                        };
                    }
                }
                let names: std::collections::BTreeSet<&String> =
                    expected.keys().chain(actual.keys()).collect();
                for name in names {
                    // After a cut, refs no kept entry touched have no recorded value to compare.
                    // HEAD is set by `init`/`clone` to refs/heads/main before any entry.
                    if (cut.is_some() || name == HEAD) && !touched.contains(name) {
                        continue;
                    }
                    let (want, got) = (expected.get(name), actual.get(name));
                    if want != got {
                        let show = |t: Option<&RefTarget>| match t {
                            Some(RefTarget::Commit(c)) => c.0.short(12),
                            Some(RefTarget::Symbolic(s)) => format!("ref: {s}"),
                            None => "absent".into(),
                        };
                        report.problems.push(format!(
                            "{name} is {} but the operation log says {} (a ref moved outside relic, or a crash before this version)",
                            show(got),
                            show(want)
                        ));
                    }
                }
            }
            Err(e) => report.problems.push(format!("the operation log cannot be read: {e}")),
        }
        // Locks, journals and leftovers.
        for g in self.garbage() {
            report.problems.push(g.1);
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

    /// What interrupted commands left that is provably garbage: a stale lock, a lock set aside
    /// while breaking one, temporary files (objects, refs, state files) and `.relic.init-*`
    /// folders of processes that are gone. Each with the sentence fsck reports.
    fn garbage(&self) -> Vec<(PathBuf, String)> {
        let mut out = Vec::new();
        let lock = self.dot.join("lock");
        {
            if crate::txn::lock_is_stale(&self.dot) {
                out.push((
                    lock.clone(),
                    format!("{} is a stale lock: the command that took it is gone", lock.display()),
                ));
            }
        }
        let pid_gone = crate::txn::named_process_gone;
        let mut dirs = vec![self.dot.clone(), self.store.dir().join("tmp")];
        let mut stack = vec![self.dot.join("refs")];
        while let Some(d) = stack.pop() {
            if let Ok(rd) = std::fs::read_dir(&d) {
                for e in rd.flatten() {
                    if e.file_type().is_ok_and(|t| t.is_dir()) {
                        stack.push(e.path());
                        dirs.push(e.path());
                    }
                }
            }
        }
        for d in dirs {
            let in_tmp = d == self.store.dir().join("tmp");
            let Ok(rd) = std::fs::read_dir(&d) else { continue };
            for e in rd.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                let temp = if in_tmp {
                    name.rsplit('-').nth(1).and_then(|p| p.parse::<u32>().ok()).is_some_and(|p| {
                        Path::new("/proc/self").exists() && !Path::new(&format!("/proc/{p}")).exists()
                    })
                } else if let Some(rest) = name.strip_prefix('.').and_then(|n| n.split_once(".tmp-")) {
                    pid_gone(rest.1, "")
                } else {
                    name.starts_with("lock.stale-") && pid_gone(&name, "lock.stale-")
                };
                if temp {
                    out.push((
                        e.path(),
                        format!(
                            "{} is a leftover temporary file of an interrupted command",
                            e.path().display()
                        ),
                    ));
                }
            }
        }
        out.extend(staging_leftovers(&self.root));
        out
    }

    /// Removes what [`Repo::fsck`] reports as provably garbage (stale locks, temporary files and
    /// folders of processes that are gone); returns the sentences of what was removed.
    pub fn fsck_repair(&self) -> RepoResult<Vec<String>> {
        let mut done = Vec::new();
        for (path, why) in self.garbage() {
            let r = if path.is_dir() { std::fs::remove_dir_all(&path) } else { std::fs::remove_file(&path) };
            match r {
                Ok(()) => done.push(format!("removed {}", why)),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(io_err("remove", &path)(e)),
            }
        }
        Ok(done)
    }

    /// Removes the objects nothing reaches: not the refs (branches, tags, remote-tracking refs,
    /// HEAD), nor the operation log's newest `keep_ops` entries (all when `None`) with every commit
    /// they moved a ref from or to, so `undo` still works for what is kept. Runs under the lock;
    /// an entry older than the kept ones is cut from the log (`.relic/oplog-cut` names the oldest
    /// kept entry) before any object is removed, so a crash leaves only more garbage.
    pub fn gc(&self, keep_ops: Option<usize>, ctx: &CommandContext) -> RepoResult<GcReport> {
        let _lock = crate::txn::acquire(&self.dot, &self.hooks, &ctx.command)?;
        crate::txn::replay(self, &self.hooks)?;
        let fp = &self.hooks.failpoints;
        let log = self.oplog()?;
        let kept = keep_ops.map_or(log.len(), |n| n.max(1).min(log.len()));
        let mut roots: Vec<ObjectId> = Vec::new();
        for (_, t) in self.refs.scan("refs/").map_err(io_err("list", &self.dot.join("refs")))? {
            if let Ok(RefTarget::Commit(c)) = t {
                roots.push(c.0);
            }
        }
        if let Ok(Some(RefTarget::Commit(c))) = self.read_ref(HEAD) {
            roots.push(c.0);
        }
        let mut entries = std::collections::BTreeSet::new();
        for (id, e) in log.iter().take(kept) {
            entries.insert(id.0);
            for u in &e.updates {
                for t in [&u.old, &u.new].into_iter().flatten() {
                    if let RefTarget::Commit(c) = t {
                        roots.push(c.0);
                    }
                }
            }
        }
        // Everything reachable from the roots (entries are not followed to their parents).
        let mut seen: std::collections::BTreeSet<ObjectId> = entries.clone();
        let mut stack = roots;
        while let Some(id) = stack.pop() {
            if !seen.insert(id) {
                continue;
            }
            match self.store.read(&id) {
                Ok(o) => stack.extend(o.references()),
                Err(StoreError::NotFound { .. }) => {}
                Err(e) => return Err(e.into()),
            }
        }
        if kept < log.len() {
            if let Some((oldest, _)) = log.get(kept.max(1) - 1) {
                let cut = self.dot.join(OPLOG_CUT);
                crate::io::atomic_write(&cut, |w| writeln!(w, "{oldest}")).map_err(io_err("write", &cut))?;
            }
        }
        let mut report = GcReport { kept: seen.len(), dropped_ops: log.len() - kept, ..Default::default() };
        // Referrers go before what they refer to, so a crash never leaves an object naming a
        // removed one.
        let garbage: Vec<ObjectId> =
            self.store.disk().list()?.into_iter().filter(|id| !seen.contains(id)).collect();
        let set: std::collections::BTreeSet<ObjectId> = garbage.iter().copied().collect();
        let mut out_edges: std::collections::BTreeMap<ObjectId, Vec<ObjectId>> = Default::default();
        let mut referrers: std::collections::BTreeMap<ObjectId, usize> =
            garbage.iter().map(|g| (*g, 0)).collect();
        for g in &garbage {
            let refs: Vec<ObjectId> = match self.store.read(g) {
                Ok(o) => o.references().into_iter().filter(|r| set.contains(r) && r != g).collect(),
                Err(_) => Vec::new(),
            };
            for r in &refs {
                *referrers.entry(*r).or_default() += 1;
            }
            out_edges.insert(*g, refs);
        }
        let mut ready: Vec<ObjectId> =
            referrers.iter().filter(|(_, n)| **n == 0).map(|(id, _)| *id).collect();
        let mut order = Vec::with_capacity(garbage.len());
        while let Some(id) = ready.pop() {
            order.push(id);
            for r in out_edges.get(&id).into_iter().flatten() {
                if let Some(n) = referrers.get_mut(r) {
                    *n -= 1;
                    if *n == 0 {
                        ready.push(*r);
                    }
                }
            }
        }
        for id in order {
            let path = self.store.path_of(&id);
            let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
            match std::fs::remove_file(&path) {
                Ok(()) => {
                    report.removed += 1;
                    report.bytes += bytes;
                    fp.hit("gc");
                }
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(io_err("remove", &path)(e)),
            }
        }
        crate::io::sync_dir(self.store.dir());
        Ok(report)
    }
}

/// The file listing the commits a partial clone left out, one id per line.
pub const SHALLOW: &str = "shallow";

/// Reads `.relic/shallow`; lines that are not commit ids are ignored (fsck reports them).
fn read_shallow(dot: &Path) -> std::collections::BTreeSet<CommitId> {
    std::fs::read_to_string(dot.join(SHALLOW))
        .map(|t| t.lines().filter_map(|l| ObjectId::from_hex(l.trim()).map(CommitId)).collect())
        .unwrap_or_default()
}

impl Repo {
    /// The commits a partial clone (`relic clone --depth`) left out: parents of the oldest
    /// commits it holds. Empty for a whole history.
    pub fn shallow(&self) -> std::collections::BTreeSet<CommitId> {
        read_shallow(&self.dot).into_iter().filter(|c| !self.store.contains(&c.0)).collect()
    }

    /// Moves refs and records the commits a partial clone left out in one transaction: the
    /// fetched objects reach the disk first, then refs and `.relic/shallow` together.
    pub fn land_fetch(
        &self,
        changes: &[RefChange],
        shallow: &std::collections::BTreeSet<CommitId>,
        ctx: &CommandContext,
    ) -> RepoResult<Option<crate::store::OpEntryId>> {
        let mut tx = self.begin(ctx)?;
        for c in changes {
            tx.update_ref(&c.name, c.expected.clone(), c.new.clone())?;
        }
        if *shallow != read_shallow(&self.dot) {
            let text: String = shallow.iter().map(|c| format!("{c}\n")).collect();
            tx.set_file(crate::txn::StateFile::Shallow, (!shallow.is_empty()).then_some(text));
        }
        let op = tx.commit()?;
        self.store.disk().set_shallow(shallow.iter().map(|c| c.0).collect());
        Ok(op)
    }
}

/// `mesh` in millimetres: itself when `op.units` is mm, else scaled; bad input for a unit
/// relic does not know or a coordinate out of range once scaled.
fn in_millimetres<'m>(mesh: &'m Mesh, op: &ops::Delineation) -> RepoResult<std::borrow::Cow<'m, Mesh>> {
    let Some(factor) = ops::units_in_mm(&op.units) else {
        return Err(RepoError::BadInput(format!(
            "--units {:?}: not a unit relic knows (mm, um or µm, cm, m)",
            op.units
        )));
    };
    if factor == 1.0 {
        return Ok(std::borrow::Cow::Borrowed(mesh));
    }
    ops::to_millimetres(mesh, factor)
        .map(std::borrow::Cow::Owned)
        .map_err(|e| out_of_range(mesh, op, factor, e))
}

/// The error of a delineation whose coordinate leaves the float32 range once in millimetres
/// (`relic init --units m` of a coordinate above 3.4e35): bad input naming the file, the
/// coordinate and its value in both units.
fn out_of_range(mesh: &Mesh, op: &ops::Delineation, factor: f64, e: MeshError) -> RepoError {
    let MeshError::NonFinite { vertex, .. } = e else { return RepoError::Mesh(e) };
    let p = mesh.positions()[vertex];
    let (axis, value) = ["x", "y", "z"]
        .into_iter()
        .zip(p)
        .find(|(_, v)| !((f64::from(*v) * factor) as f32).is_finite())
        .unwrap_or(("x", p[0]));
    RepoError::BadInput(format!(
        "{}: the {axis} coordinate of vertex {vertex} (counting from 0), {value:e} {}, is beyond \
         {:e} mm (the largest coordinate relic keeps) once in millimetres; nothing was written",
        op.source,
        op.units,
        f32::MAX
    ))
}

/// The prefix of the folder a clone fills before it becomes `.relic` ([`Repo::init_staged`]).
const CLONE_PREFIX: &str = ".relic.clone-";
/// The prefix of the folder `relic init` fills before it becomes `.relic`.
const INIT_PREFIX: &str = ".relic.init-";
/// The prefix of the folder `relic demo` fills before it becomes `.relic`
/// ([`Repo::init_staged_demo`]).
const DEMO_PREFIX: &str = ".relic.demo-";
/// The folder of a staged repository whose files [`Repo::publish`] moves beside `.relic`.
const STAGED_FILES: &str = "beside";

/// The folders interrupted `relic init`s, clones and demos left in `dir` (their processes gone), each
/// with the sentence fsck reports.
fn staging_leftovers(dir: &Path) -> Vec<(PathBuf, String)> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(dir) else { return out };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        for (prefix, what) in
            [(INIT_PREFIX, "relic init"), (CLONE_PREFIX, "relic clone"), (DEMO_PREFIX, "relic demo")]
        {
            if name.starts_with(prefix) && crate::txn::named_process_gone(&name, prefix) {
                out.push((
                    e.path(),
                    format!("{} is the leftover folder of an interrupted {what}", e.path().display()),
                ));
            }
        }
    }
    out
}

/// Whether `path` lies in a `.relic` folder, as written or as the file system resolves its
/// deepest existing folder (symbolic links, `..`): a repository's store is written by relic
/// alone, so no output and no other repository goes there.
pub fn within_store(path: &Path) -> bool {
    let inside = |q: &Path| q.components().any(|c| c.as_os_str() == DOT_DIR);
    if inside(path) {
        return true;
    }
    let mut at = Some(path);
    while let Some(d) = at {
        if let Ok(real) = std::fs::canonicalize(d) {
            return inside(&real.join(path.strip_prefix(d).unwrap_or(Path::new(""))));
        }
        at = d.parent();
    }
    false
}

/// Refuses a new repository in `dir` when `dir` holds one already, or lies in a `.relic`
/// folder ([`within_store`]).
fn check_new_repository(dir: &Path) -> RepoResult<()> {
    if dir.join(DOT_DIR).exists() {
        return Err(RepoError::AlreadyExists(dir.to_path_buf()));
    }
    if within_store(dir) {
        return Err(RepoError::BadInput(format!(
            "{}: is inside a {DOT_DIR} folder, which only relic itself writes; choose a folder outside it",
            dir.display()
        )));
    }
    Ok(())
}
