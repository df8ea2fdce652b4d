//! Objects as files: `objects/ab/cdef…` holds the zstd-compressed canonical encoding of the
//! object whose id starts with `ab`. Written through a temporary file, fsync and rename.

use super::{ObjectId, ObjectStore, StoreError, StoreResult, codec};
use std::io::Write;
use std::path::{Path, PathBuf};

/// zstd level: fast enough for a 100 MB import in well under a second on two cores.
const ZSTD_LEVEL: i32 = 3;

/// The largest window a stored object's zstd frame may ask for (2^23 bytes; level 3 writes at
/// most 2^21): a hostile frame cannot make the decoder allocate more.
const MAX_WINDOW_LOG: u32 = 23;

/// No object compresses to more than this (zstd's worst-case growth of the largest object).
const MAX_COMPRESSED_BYTES: u64 = (codec::MAX_OBJECT_BYTES + codec::MAX_OBJECT_BYTES / 128 + 4096) as u64;

/// Decompresses a stored object, refusing it as soon as it exceeds the size its kind allows:
/// the frame's declared size is checked before anything is decoded, and the stream is cut at
/// the limit of the kind its first bytes name, so a small file that expands to gigabytes costs
/// at most that limit.
pub fn decompress(compressed: &[u8]) -> Result<Vec<u8>, String> {
    use std::io::Read;
    let declared = zstd::zstd_safe::get_frame_content_size(compressed).ok().flatten();
    if let Some(n) = declared {
        if n > codec::MAX_OBJECT_BYTES as u64 {
            return Err(format!("it declares {n} bytes, more than any object can hold"));
        }
    }
    let fail = |e: std::io::Error| format!("cannot decompress: {e}");
    let mut dec = zstd::stream::read::Decoder::with_buffer(compressed).map_err(fail)?;
    dec.window_log_max(MAX_WINDOW_LOG).map_err(fail)?;
    let mut prefix = [0u8; codec::PREFIX_BYTES];
    let mut got = 0;
    while got < prefix.len() {
        match dec.read(&mut prefix[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(fail(e)),
        }
    }
    let (kind, limit) = codec::limit_of_prefix(&prefix[..got])?;
    let mut out = Vec::with_capacity(declared.map_or(64 << 10, |n| n as usize).min(limit));
    out.extend_from_slice(&prefix[..got]);
    dec.take((limit - got) as u64 + 1).read_to_end(&mut out).map_err(fail)?;
    if out.len() > limit {
        return Err(format!("it expands beyond {limit} bytes, the most a {kind} object can hold"));
    }
    Ok(out)
}

/// Decompresses a stored object in one pass into a buffer of `limit` bytes with this thread's
/// decompression context (no stream window, no growing buffer), checking its kind and size as
/// [`decompress`] does; `None` when it does not decompress that way (larger than `limit`, or
/// not sound: [`decompress`] then says what is wrong).
fn decompress_within(compressed: &[u8], limit: usize) -> Option<Vec<u8>> {
    thread_local! {
        static CONTEXT: std::cell::RefCell<Option<zstd::bulk::Decompressor<'static>>> =
            const { std::cell::RefCell::new(None) };
    }
    let declared = zstd::zstd_safe::get_frame_content_size(compressed).ok().flatten();
    if declared.is_some_and(|n| n > limit as u64) {
        return None;
    }
    let mut out = Vec::with_capacity(limit);
    CONTEXT.with(|c| {
        let mut c = c.borrow_mut();
        if c.is_none() {
            *c = zstd::bulk::Decompressor::new().ok();
        }
        c.as_mut()?.decompress_to_buffer(compressed, &mut out).ok()
    })?;
    let (_, kind_limit) = codec::limit_of_prefix(&out[..out.len().min(codec::PREFIX_BYTES)]).ok()?;
    (out.len() <= kind_limit).then_some(out)
}

/// An [`ObjectStore`] in a directory.
#[derive(Debug, Clone)]
pub struct FsStore {
    dir: PathBuf,
    failpoints: crate::txn::Failpoints,
    /// The commits a partial clone left out ([`ObjectStore::is_shallow_boundary`]).
    shallow: std::sync::Arc<std::sync::RwLock<std::collections::BTreeSet<ObjectId>>>,
}

impl FsStore {
    /// Opens (and creates if needed) the store in `dir`.
    pub fn new(dir: impl Into<PathBuf>) -> StoreResult<Self> {
        let dir = dir.into();
        std::fs::create_dir_all(dir.join("tmp")).map_err(|source| StoreError::Io {
            action: "create",
            path: dir.clone(),
            source,
        })?;
        Ok(FsStore { dir, failpoints: crate::txn::Failpoints::none(), shallow: Default::default() })
    }

    /// Returns the path of the file holding `id`.
    pub fn path_of(&self, id: &ObjectId) -> PathBuf {
        let h = id.to_hex();
        self.dir.join(&h[..2]).join(&h[2..])
    }

    /// Sets the test failpoints (the `object` write point).
    pub fn set_failpoints(&mut self, f: crate::txn::Failpoints) {
        self.failpoints = f;
    }

    /// Returns the directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Reads the compressed bytes of `id`, refusing a file larger than any object compresses to.
    fn read_compressed(&self, id: &ObjectId) -> StoreResult<Vec<u8>> {
        let path = self.path_of(id);
        let not_found_or = |source: std::io::Error| {
            if source.kind() == std::io::ErrorKind::NotFound {
                StoreError::NotFound { id: *id }
            } else {
                StoreError::Io { action: "read", path: path.clone(), source }
            }
        };
        let file = std::fs::File::open(&path).map_err(not_found_or)?;
        let len = file.metadata().map_err(not_found_or)?.len();
        if len > MAX_COMPRESSED_BYTES {
            return Err(StoreError::Corrupt {
                id: *id,
                reason: format!("its file holds {len} bytes, more than any object compresses to"),
            });
        }
        let mut compressed = Vec::with_capacity(len as usize);
        std::io::Read::read_to_end(&mut std::io::Read::take(file, MAX_COMPRESSED_BYTES), &mut compressed)
            .map_err(not_found_or)?;
        Ok(compressed)
    }

    /// The decompressed bytes of `id`, once they are known to hash to it.
    fn verified(&self, id: &ObjectId, bytes: Result<Vec<u8>, String>) -> StoreResult<Vec<u8>> {
        let bytes = bytes.map_err(|reason| StoreError::Corrupt { id: *id, reason })?;
        let actual = codec::id_of(&bytes);
        if actual != *id {
            return Err(StoreError::Corrupt { id: *id, reason: format!("its content hashes to {actual}") });
        }
        Ok(bytes)
    }

    /// Sets the commits a partial clone left out.
    pub fn set_shallow(&self, ids: std::collections::BTreeSet<ObjectId>) {
        if let Ok(mut s) = self.shallow.write() {
            *s = ids;
        }
    }
}

impl ObjectStore for FsStore {
    fn is_shallow_boundary(&self, id: &ObjectId) -> bool {
        // The set first: it is empty in a whole history, so walks cost no file lookups.
        self.shallow.read().is_ok_and(|s| s.contains(id)) && !self.contains(id)
    }

    fn read_bytes(&self, id: &ObjectId) -> StoreResult<Vec<u8>> {
        let compressed = self.read_compressed(id)?;
        self.verified(id, decompress(&compressed))
    }

    fn read_chunk_bytes(&self, id: &ObjectId) -> StoreResult<Vec<u8>> {
        let compressed = self.read_compressed(id)?;
        match decompress_within(&compressed, codec::MAX_CHUNK_BYTES) {
            Some(bytes) => self.verified(id, Ok(bytes)),
            None => self.verified(id, decompress(&compressed)),
        }
    }

    fn write_bytes(&self, id: &ObjectId, bytes: &[u8]) -> StoreResult<()> {
        let path = self.path_of(id);
        let io = |action, path: &Path| {
            let path = path.to_path_buf();
            move |source| StoreError::Io { action, path, source }
        };
        let parent = path.parent().unwrap_or(&self.dir);
        if !parent.is_dir() {
            std::fs::create_dir_all(parent).map_err(io("create", parent))?;
            crate::io::sync_dir(&self.dir);
        }
        let compressed = zstd::encode_all(bytes, ZSTD_LEVEL).map_err(io("compress", &path))?;
        let tmp = self.dir.join("tmp").join(format!(
            "{}-{}-{}",
            id.short(16),
            std::process::id(),
            crate::io::unique_suffix()
        ));
        let result = (|| {
            let mut f = std::fs::OpenOptions::new().write(true).create_new(true).open(&tmp)?;
            f.write_all(&compressed)?;
            f.sync_data()?;
            std::fs::rename(&tmp, &path)?;
            // The rename is durable only once the folder's entry is on disk.
            std::fs::File::open(parent)?.sync_all()
        })();
        if let Err(source) = result {
            let _ = std::fs::remove_file(&tmp);
            return Err(StoreError::Io { action: "write", path, source });
        }
        self.failpoints.hit("object");
        Ok(())
    }

    fn contains(&self, id: &ObjectId) -> bool {
        self.path_of(id).is_file()
    }

    fn list(&self) -> StoreResult<Vec<ObjectId>> {
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| StoreError::Io { action: "list", path, source }
        };
        let mut ids = Vec::new();
        for fan in std::fs::read_dir(&self.dir).map_err(io(&self.dir))? {
            let fan = fan.map_err(io(&self.dir))?;
            let name = fan.file_name().to_string_lossy().into_owned();
            if name.len() != 2 || !fan.path().is_dir() {
                continue;
            }
            for entry in std::fs::read_dir(fan.path()).map_err(io(&fan.path()))? {
                let entry = entry.map_err(io(&fan.path()))?;
                let rest = entry.file_name().to_string_lossy().into_owned();
                if let Some(id) = ObjectId::from_hex(&format!("{name}{rest}")) {
                    ids.push(id);
                }
            }
        }
        ids.sort();
        Ok(ids)
    }
}
