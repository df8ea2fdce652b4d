//! Objects as files: `objects/ab/cdef…` holds the zstd-compressed canonical encoding of the
//! object whose id starts with `ab`. Written through a temporary file, fsync and rename.

use super::{ObjectId, ObjectStore, StoreError, StoreResult, codec};
use std::io::Write;
use std::path::{Path, PathBuf};

/// zstd level: fast enough for a 100 MB import in well under a second on two cores.
const ZSTD_LEVEL: i32 = 3;

/// An [`ObjectStore`] in a directory.
#[derive(Debug, Clone)]
pub struct FsStore {
    dir: PathBuf,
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
        Ok(FsStore { dir })
    }

    /// Returns the path of the file holding `id`.
    pub fn path_of(&self, id: &ObjectId) -> PathBuf {
        let h = id.to_hex();
        self.dir.join(&h[..2]).join(&h[2..])
    }

    /// Returns the directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

impl ObjectStore for FsStore {
    fn read_bytes(&self, id: &ObjectId) -> StoreResult<Vec<u8>> {
        let path = self.path_of(id);
        let compressed = std::fs::read(&path).map_err(|source| {
            if source.kind() == std::io::ErrorKind::NotFound {
                StoreError::NotFound { id: *id }
            } else {
                StoreError::Io { action: "read", path: path.clone(), source }
            }
        })?;
        let bytes = zstd::decode_all(compressed.as_slice())
            .map_err(|e| StoreError::Corrupt { id: *id, reason: format!("cannot decompress: {e}") })?;
        let actual = codec::id_of(&bytes);
        if actual != *id {
            return Err(StoreError::Corrupt { id: *id, reason: format!("its content hashes to {actual}") });
        }
        Ok(bytes)
    }

    fn write_bytes(&self, id: &ObjectId, bytes: &[u8]) -> StoreResult<()> {
        let path = self.path_of(id);
        let io = |action, path: &Path| {
            let path = path.to_path_buf();
            move |source| StoreError::Io { action, path, source }
        };
        let parent = path.parent().unwrap_or(&self.dir);
        std::fs::create_dir_all(parent).map_err(io("create", parent))?;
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
            std::fs::rename(&tmp, &path)
        })();
        if let Err(source) = result {
            let _ = std::fs::remove_file(&tmp);
            return Err(StoreError::Io { action: "write", path, source });
        }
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
