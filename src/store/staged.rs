//! The repository's store: objects on disk ([`FsStore`]) with an in-memory stage in front.
//!
//! While a command holds the repository's lock (a [`Stage`] hold: [`crate::repo::Repo::lock`]
//! or an open [`crate::txn::Transaction`]), every object written is kept in memory, as its
//! encoded bytes, and reads see it. Only a transaction's commit writes the staged objects to disk
//! ([`RepoStore::flush`]: each synced, with its folder), just before its commit point. A command
//! refused after it built some objects — the last step of an import fails to evaluate — leaves
//! nothing behind: the stage is dropped with the last hold.
//!
//! The stage is shared by every `RepoStore` of the same `.relic/objects` in the process, as the
//! lock is, so objects staged through one handle are committed by a transaction on another.
//! Each staged object is held once (its encoding); flushing moves them out one by one.

use super::{FsStore, ObjectId, ObjectStore, StoreError, StoreResult, codec};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};

#[derive(Debug, Default)]
struct Staging {
    /// How many holds are open (staging is on while > 0).
    holders: usize,
    objects: BTreeMap<ObjectId, Vec<u8>>,
    /// The order they were written in: an object's parts come before it.
    order: std::collections::VecDeque<ObjectId>,
    bytes: usize,
}

/// The shared stage of one object folder.
#[derive(Debug, Default)]
pub struct Stage {
    inner: Mutex<Staging>,
}

impl Stage {
    fn lock(&self) -> MutexGuard<'_, Staging> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// While alive, objects written to the store are staged in memory; dropping the last hold
/// forgets whatever was staged and not flushed.
#[derive(Debug)]
pub struct StageHold {
    stage: Arc<Stage>,
}

impl Drop for StageHold {
    fn drop(&mut self) {
        let mut s = self.stage.lock();
        s.holders = s.holders.saturating_sub(1);
        if s.holders == 0 {
            s.objects.clear();
            s.order.clear();
            s.bytes = 0;
        }
    }
}

fn stage_of(dir: &Path) -> Arc<Stage> {
    static STAGES: std::sync::OnceLock<Mutex<BTreeMap<PathBuf, std::sync::Weak<Stage>>>> =
        std::sync::OnceLock::new();
    let mut map = STAGES.get_or_init(Default::default).lock().unwrap_or_else(|p| p.into_inner());
    let key = std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf());
    if let Some(s) = map.get(&key).and_then(std::sync::Weak::upgrade) {
        return s;
    }
    map.retain(|_, w| w.strong_count() > 0);
    let s = Arc::new(Stage::default());
    map.insert(key, Arc::downgrade(&s));
    s
}

/// The object store of a repository: [`FsStore`] with the stage in front.
#[derive(Debug, Clone)]
pub struct RepoStore {
    disk: FsStore,
    stage: Arc<Stage>,
}

impl RepoStore {
    /// The store of the objects in `disk`'s folder.
    pub fn new(disk: FsStore) -> Self {
        let stage = stage_of(disk.dir());
        RepoStore { disk, stage }
    }

    /// The objects on disk, without the stage.
    pub fn disk(&self) -> &FsStore {
        &self.disk
    }

    /// Sets the test failpoints of the disk store.
    pub fn set_failpoints(&mut self, f: crate::txn::Failpoints) {
        self.disk.set_failpoints(f);
    }

    /// Returns the directory of the objects on disk.
    pub fn dir(&self) -> &Path {
        self.disk.dir()
    }

    /// Returns the path of the file that holds (or will hold) `id`.
    pub fn path_of(&self, id: &ObjectId) -> PathBuf {
        self.disk.path_of(id)
    }

    /// Turns staging on until the hold is dropped.
    pub fn hold(&self) -> StageHold {
        self.stage.lock().holders += 1;
        StageHold { stage: self.stage.clone() }
    }

    /// How many objects, and how many encoded bytes, wait in the stage.
    pub fn staged(&self) -> (usize, usize) {
        let s = self.stage.lock();
        (s.objects.len(), s.bytes)
    }

    /// Writes every staged object to disk (each through a temporary file, fsync, rename and a
    /// sync of its folder) in the order they were written — an object's parts before it, so an
    /// interrupted flush never leaves an object naming a missing one — and empties the stage;
    /// returns how many were written.
    pub fn flush(&self) -> StoreResult<usize> {
        let mut n = 0;
        loop {
            // One object out of the stage at a time: it is held once, here or there.
            let next = {
                let mut s = self.stage.lock();
                let Some(id) = s.order.pop_front() else { break };
                let Some(bytes) = s.objects.remove(&id) else { continue };
                s.bytes -= bytes.len();
                (id, bytes)
            };
            let (id, bytes) = next;
            if !self.disk.contains(&id) {
                if let Err(e) = self.disk.write_bytes(&id, &bytes) {
                    let mut s = self.stage.lock();
                    s.bytes += bytes.len();
                    s.objects.insert(id, bytes);
                    s.order.push_front(id);
                    return Err(e);
                }
            }
            n += 1;
        }
        Ok(n)
    }
}

impl ObjectStore for RepoStore {
    fn is_shallow_boundary(&self, id: &ObjectId) -> bool {
        self.disk.is_shallow_boundary(id) && !self.contains(id)
    }

    fn read_chunk_bytes(&self, id: &ObjectId) -> StoreResult<Vec<u8>> {
        if self.stage.lock().objects.contains_key(id) {
            return self.read_bytes(id);
        }
        self.disk.read_chunk_bytes(id)
    }

    fn read_bytes(&self, id: &ObjectId) -> StoreResult<Vec<u8>> {
        let staged = self.stage.lock().objects.get(id).cloned();
        match staged {
            Some(bytes) => {
                let actual = codec::id_of(&bytes);
                if actual != *id {
                    return Err(StoreError::Corrupt {
                        id: *id,
                        reason: format!("its content hashes to {actual}"),
                    });
                }
                Ok(bytes)
            }
            None => self.disk.read_bytes(id),
        }
    }

    fn write_bytes(&self, id: &ObjectId, bytes: &[u8]) -> StoreResult<()> {
        {
            let mut s = self.stage.lock();
            if s.holders > 0 {
                if !s.objects.contains_key(id) {
                    s.bytes += bytes.len();
                    s.objects.insert(*id, bytes.to_vec());
                    s.order.push_back(*id);
                }
                return Ok(());
            }
        }
        self.disk.write_bytes(id, bytes)
    }

    fn contains(&self, id: &ObjectId) -> bool {
        self.stage.lock().objects.contains_key(id) || self.disk.contains(id)
    }

    fn list(&self) -> StoreResult<Vec<ObjectId>> {
        let mut v = self.disk.list()?;
        v.extend(self.stage.lock().objects.keys().copied());
        v.sort();
        v.dedup();
        Ok(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::{Chunk, ChunkKind, Object};

    fn chunk(n: u8) -> Object {
        Object::Chunk(Chunk { version: 1, kind: ChunkKind::Positions, count: 1, data: vec![n; 12] })
    }

    #[test]
    fn objects_wait_in_memory_until_flushed_and_go_with_the_last_hold() {
        let dir = tempfile::tempdir().expect("tmp");
        let store = RepoStore::new(FsStore::new(dir.path().join("objects")).expect("store"));
        // No hold: straight to disk.
        let direct = store.write(&chunk(0)).expect("write");
        assert!(store.disk().contains(&direct));
        let hold = store.hold();
        let a = store.write(&chunk(1)).expect("write");
        let b = store.write(&chunk(2)).expect("write");
        // Another handle on the same folder shares the stage.
        let other = RepoStore::new(FsStore::new(dir.path().join("objects")).expect("store"));
        assert!(other.contains(&a) && !store.disk().contains(&a));
        assert_eq!(other.read(&b).expect("staged read"), chunk(2));
        assert_eq!(store.staged().0, 2);
        assert_eq!(store.list().expect("list").len(), 3);
        assert_eq!(store.flush().expect("flush"), 2);
        assert!(store.disk().contains(&a) && store.disk().contains(&b));
        assert_eq!(store.staged(), (0, 0));
        // What is staged and never flushed is forgotten with the last hold.
        let c = store.write(&chunk(3)).expect("write");
        let second = other.hold();
        drop(hold);
        assert!(store.contains(&c), "a hold remains");
        drop(second);
        assert!(!store.contains(&c) && !store.disk().contains(&c));
        assert!(store.disk().list().expect("list").len() == 3);
    }
}
