//! The content-addressed object store.
//!
//! Objects ([`Object`]) are immutable and named by the blake3 hash of their canonical
//! MessagePack encoding ([`codec`]). Reads verify that hash, so a flipped byte is an error,
//! never a wrong result. Large arrays are split into [`Chunk`]s of at most [`CHUNK_ELEMENTS`]
//! elements, so no object exceeds about 1 MiB and unchanged chunks are shared between meshes.
//!
//! A repository reads and writes through [`RepoStore`]: while a command holds the lock, new
//! objects wait in memory until its transaction commits.
//!
//! **Invariant:** only [`codec`] knows MessagePack; only [`FsStore`] knows the file layout.

pub mod codec;
mod fs_store;
mod id;
mod mem_store;
mod object;
mod staged;

pub use fs_store::{FsStore, decompress};
pub use id::{ObjectId, deserialize_hash32, hex, parse_hex32};
pub use mem_store::MemStore;
pub use object::*;
pub use staged::{RepoStore, Stage, StageHold};

use std::path::PathBuf;
use thiserror::Error;

/// An error of the object store.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum StoreError {
    /// No object has that id.
    #[error("object {id} is missing")]
    NotFound {
        /// The missing object.
        id: ObjectId,
    },
    /// The stored bytes do not hash to the id, or do not decode.
    #[error("object {id} is corrupt: {reason}")]
    Corrupt {
        /// The object.
        id: ObjectId,
        /// What is wrong.
        reason: String,
    },
    /// The objects are sound but evaluating them gives no valid mesh (a pose that moves a
    /// vertex beyond the finite numbers): refused when a step is recorded.
    #[error("evaluating with {id} gives an invalid mesh: {reason}")]
    Invalid {
        /// The object whose values break the evaluation.
        id: ObjectId,
        /// What is wrong.
        reason: String,
    },
    /// An object of another type was found where one was expected.
    #[error("object {id} is a {found}, not a {expected}")]
    WrongType {
        /// The object.
        id: ObjectId,
        /// The expected type.
        expected: &'static str,
        /// The type found.
        found: &'static str,
    },
    /// A file-system error.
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

/// Result of store operations.
pub type StoreResult<T> = Result<T, StoreError>;

/// A place that keeps objects by id.
pub trait ObjectStore: Sync {
    /// Reads and verifies the encoded bytes of `id`.
    fn read_bytes(&self, id: &ObjectId) -> StoreResult<Vec<u8>>;
    /// Reads and verifies the encoded bytes of `id`, an object expected to be a [`Chunk`]:
    /// the same bytes (and errors) as [`ObjectStore::read_bytes`], which a store may get more
    /// cheaply knowing how large a chunk can be.
    fn read_chunk_bytes(&self, id: &ObjectId) -> StoreResult<Vec<u8>> {
        self.read_bytes(id)
    }
    /// Stores encoded bytes under their id (computed by the caller with [`codec::id_of`]).
    fn write_bytes(&self, id: &ObjectId, bytes: &[u8]) -> StoreResult<()>;
    /// Returns whether `id` is stored (without verifying it).
    fn contains(&self, id: &ObjectId) -> bool;
    /// Lists every stored id in ascending order.
    fn list(&self) -> StoreResult<Vec<ObjectId>>;

    /// Whether `id` is a commit a partial clone left out on purpose (a parent of the oldest
    /// commits it fetched): history walks end there instead of failing, and fsck does not
    /// report it missing.
    fn is_shallow_boundary(&self, _id: &ObjectId) -> bool {
        false
    }

    /// Reads, verifies and decodes `id`.
    fn read(&self, id: &ObjectId) -> StoreResult<Object> {
        let bytes = self.read_bytes(id)?;
        codec::decode(&bytes).map_err(|reason| StoreError::Corrupt { id: *id, reason })
    }

    /// Encodes and stores `obj`; returns its id. Writing an object that exists is a no-op.
    fn write(&self, obj: &Object) -> StoreResult<ObjectId> {
        let bytes = codec::encode(obj);
        let id = codec::id_of(&bytes);
        if !self.contains(&id) {
            self.write_bytes(&id, &bytes)?;
        }
        Ok(id)
    }
}
