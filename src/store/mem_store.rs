//! Objects in memory, for tests and for evaluation that must not touch the disk.

use super::{ObjectId, ObjectStore, StoreError, StoreResult, codec};
use std::collections::BTreeMap;
use std::sync::Mutex;

/// An [`ObjectStore`] in memory.
#[derive(Debug, Default)]
pub struct MemStore {
    objects: Mutex<BTreeMap<ObjectId, Vec<u8>>>,
}

impl MemStore {
    /// Creates an empty store.
    pub fn new() -> Self {
        Self::default()
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, BTreeMap<ObjectId, Vec<u8>>> {
        self.objects.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// Removes `id` and returns its bytes.
    pub fn take(&self, id: &ObjectId) -> Option<Vec<u8>> {
        self.lock().remove(id)
    }

    /// Replaces the bytes of `id` without changing its id (to test corruption handling).
    pub fn tamper(&self, id: &ObjectId, bytes: Vec<u8>) {
        self.lock().insert(*id, bytes);
    }
}

impl ObjectStore for MemStore {
    fn read_bytes(&self, id: &ObjectId) -> StoreResult<Vec<u8>> {
        let bytes = self.lock().get(id).cloned().ok_or(StoreError::NotFound { id: *id })?;
        let actual = codec::id_of(&bytes);
        if actual != *id {
            return Err(StoreError::Corrupt { id: *id, reason: format!("its content hashes to {actual}") });
        }
        Ok(bytes)
    }

    fn write_bytes(&self, id: &ObjectId, bytes: &[u8]) -> StoreResult<()> {
        self.lock().insert(*id, bytes.to_vec());
        Ok(())
    }

    fn contains(&self, id: &ObjectId) -> bool {
        self.lock().contains_key(id)
    }

    fn list(&self) -> StoreResult<Vec<ObjectId>> {
        Ok(self.lock().keys().copied().collect())
    }
}
