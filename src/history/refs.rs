//! Refs on disk: `HEAD`, `refs/heads/*`, `refs/tags/*`, each a file holding a commit id or
//! `ref: NAME`.

use crate::store::{CommitId, ObjectId, RefTarget};
use std::path::{Path, PathBuf};

/// The symbolic ref that names the current branch or commit.
pub const HEAD: &str = "HEAD";
/// Where branches live.
pub const HEADS: &str = "refs/heads/";
/// Where tags live.
pub const TAGS: &str = "refs/tags/";

/// Checks a short branch or tag name by git's rules; returns why it is refused.
pub fn check_name(name: &str) -> Result<(), String> {
    let bad = name.is_empty()
        || name == "HEAD"
        || name.starts_with('-')
        || name.starts_with('/')
        || name.ends_with('/')
        || name.ends_with(".lock")
        || name.ends_with('.')
        || name.contains("..")
        || name.contains("//")
        || name.contains("@{")
        || name.split('/').any(|c| c.starts_with('.'))
        || name.chars().any(|c| c.is_control() || " ~^:?*[\\".contains(c));
    if bad {
        Err(format!(
            "{name:?} is not a valid name (no spaces, ~ ^ : ? * [ \\, '..', leading '-' or '.', trailing '.lock')"
        ))
    } else {
        Ok(())
    }
}

/// Reads and writes ref files below a `.relic` directory.
#[derive(Debug, Clone)]
pub struct RefFiles {
    dir: PathBuf,
}

impl RefFiles {
    /// Refs of the repository whose `.relic` directory is `dir`.
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        RefFiles { dir: dir.into() }
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Reads a ref; `Ok(None)` when it does not exist.
    pub fn read(&self, name: &str) -> std::io::Result<Option<RefTarget>> {
        let path = self.path(name);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) if e.kind() == std::io::ErrorKind::IsADirectory => return Ok(None),
            Err(e) => return Err(e),
        };
        let text = text.trim();
        if let Some(target) = text.strip_prefix("ref: ") {
            return Ok(Some(RefTarget::Symbolic(target.to_string())));
        }
        ObjectId::from_hex(text).map(|id| Some(RefTarget::Commit(CommitId(id)))).ok_or_else(|| {
            std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("{} holds {text:?}, not a commit id", path.display()),
            )
        })
    }

    /// Writes (or with `None` deletes) a ref crash-safely.
    pub fn write(&self, name: &str, target: Option<&RefTarget>) -> std::io::Result<()> {
        let path = self.path(name);
        match target {
            None => match std::fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
                _ => {
                    remove_empty_parents(&self.dir, &path);
                    Ok(())
                }
            },
            Some(t) => {
                if let Some(parent) = path.parent() {
                    std::fs::create_dir_all(parent)?;
                }
                let text = match t {
                    RefTarget::Commit(c) => format!("{c}\n"),
                    RefTarget::Symbolic(s) => format!("ref: {s}\n"),
                };
                crate::io::atomic_write(&path, |w| w.write_all(text.as_bytes()))
            }
        }
    }

    /// Lists the refs below `prefix` (`refs/heads/`), as full names in ascending order.
    pub fn list(&self, prefix: &str) -> std::io::Result<Vec<(String, CommitId)>> {
        let mut out = Vec::new();
        let root = self.path(prefix);
        let mut stack = vec![root.clone()];
        while let Some(d) = stack.pop() {
            let entries = match std::fs::read_dir(&d) {
                Ok(e) => e,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
                Err(e) => return Err(e),
            };
            for e in entries {
                let p = e?.path();
                if p.is_dir() {
                    stack.push(p);
                    continue;
                }
                let rel = p.strip_prefix(&self.dir).unwrap_or(&p);
                let name = rel.to_string_lossy().replace('\\', "/");
                if name.contains(".tmp-") || name.starts_with('.') || name.contains("/.") {
                    continue;
                }
                if let Some(RefTarget::Commit(c)) = self.read(&name)? {
                    out.push((name, c));
                }
            }
        }
        out.sort();
        Ok(out)
    }
}

fn remove_empty_parents(root: &Path, path: &Path) {
    let mut p = path.parent();
    while let Some(d) = p {
        if d == root || d.file_name().is_some_and(|n| n == "heads" || n == "tags" || n == "refs") {
            break;
        }
        if std::fs::remove_dir(d).is_err() {
            break;
        }
        p = d.parent();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names() {
        for ok in ["main", "team-a/rib", "v1.0", "stage_B"] {
            assert!(check_name(ok).is_ok(), "{ok}");
        }
        for bad in ["", "HEAD", "-x", "a..b", "a b", "x.lock", "a~1", "a^", ".hidden", "a/.b", "a:b"] {
            assert!(check_name(bad).is_err(), "{bad}");
        }
    }
}
