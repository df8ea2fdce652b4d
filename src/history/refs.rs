//! Refs on disk: `HEAD`, `refs/heads/*`, `refs/tags/*`, each a file holding a commit id or
//! `ref: NAME`.

use crate::store::{CommitId, ObjectId, RefTarget};
use std::path::{Path, PathBuf};

pub use super::refname::{HEAD, HEADS, REMOTES, RefName, RefNameError, TAGS, check_component, check_name};

fn invalid(e: RefNameError) -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::InvalidInput, e.to_string())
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

    /// The file of a ref; refuses (`InvalidInput`) a name that is not a valid full ref name, so
    /// no name can reach a path outside the ref namespaces.
    fn path(&self, name: &str) -> std::io::Result<PathBuf> {
        let name = RefName::parse(name).map_err(invalid)?;
        Ok(self.dir.join(name.as_str()))
    }

    /// Reads a ref; `Ok(None)` when it does not exist.
    pub fn read(&self, name: &str) -> std::io::Result<Option<RefTarget>> {
        let path = self.path(name)?;
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) if e.kind() == std::io::ErrorKind::IsADirectory => return Ok(None),
            // A leading part of the name is a ref (`a` for `a/b`): no ref `a/b` exists.
            Err(e) if e.kind() == std::io::ErrorKind::NotADirectory => return Ok(None),
            Err(e) => return Err(e),
        };
        let text = text.trim();
        if let Some(target) = text.strip_prefix("ref: ") {
            if !RefName::parse(target).is_ok_and(|r| r.is_branch()) {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!("{} names {target:?}, which is not a branch", path.display()),
                ));
            }
            return Ok(Some(RefTarget::Symbolic(target.to_string())));
        }
        ObjectId::from_hex(text).map(|id| Some(RefTarget::Commit(CommitId(id)))).ok_or_else(|| {
            std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                format!("{} holds {text:?}, not a commit id", path.display()),
            )
        })
    }

    /// A ref on disk that keeps a ref `name` from being created: one named by a leading part of
    /// it (`refs/heads/a` for `refs/heads/a/b`) or one below it (`refs/heads/a/b` for
    /// `refs/heads/a`), since a ref's file cannot also be a folder of refs.
    pub fn clash(&self, name: &str) -> std::io::Result<Option<String>> {
        let full = RefName::parse(name).map_err(invalid)?.as_str().to_string();
        let parts: Vec<&str> = full.split('/').collect();
        for k in 2..parts.len() {
            let prefix = parts[..k].join("/");
            if self.dir.join(&prefix).is_file() {
                return Ok(Some(prefix));
            }
        }
        let path = self.dir.join(&full);
        if path.is_dir() {
            let mut stack = vec![path];
            while let Some(d) = stack.pop() {
                for e in std::fs::read_dir(&d)? {
                    let p = e?.path();
                    if p.is_dir() {
                        stack.push(p);
                    } else {
                        let rel = p.strip_prefix(&self.dir).unwrap_or(&p);
                        return Ok(Some(rel.to_string_lossy().into_owned()));
                    }
                }
            }
        }
        Ok(None)
    }

    /// Writes (or with `None` deletes) a ref crash-safely.
    pub fn write(&self, name: &str, target: Option<&RefTarget>) -> std::io::Result<()> {
        let path = self.path(name)?;
        if let Some(RefTarget::Symbolic(s)) = target {
            if !RefName::parse(s).is_ok_and(|r| r.is_branch()) {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidInput,
                    format!("{name} cannot name {s:?}: a symbolic ref names a branch"),
                ));
            }
        }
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

    /// Every file below `prefix` (`refs/`, `refs/heads/`) as a full name in ascending order, with
    /// its target or the sentence saying why it is not a valid ref (a bad name, a truncated id).
    /// Temporary files of interrupted writes (`.NAME.tmp-…`) are listed by [`RefFiles::temp_files`].
    pub fn scan(&self, prefix: &str) -> std::io::Result<Vec<(String, Result<RefTarget, String>)>> {
        if !prefix.starts_with("refs/") || prefix.contains("..") {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!("{prefix:?} is not a ref namespace"),
            ));
        }
        let mut out = Vec::new();
        for (name, path) in self.files(prefix)? {
            if is_temp(&name) {
                continue;
            }
            let r = match RefName::parse(&name) {
                Err(e) => Err(format!("{} is not a valid ref: {e}", path.display())),
                Ok(_) => match self.read(&name) {
                    Ok(Some(t)) => Ok(t),
                    Ok(None) => continue,
                    Err(e) => Err(e.to_string()),
                },
            };
            out.push((name, r));
        }
        out.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(out)
    }

    /// The temporary files left below `refs/` by interrupted writes.
    pub fn temp_files(&self) -> std::io::Result<Vec<PathBuf>> {
        Ok(self.files("refs/")?.into_iter().filter(|(n, _)| is_temp(n)).map(|(_, p)| p).collect())
    }

    fn files(&self, prefix: &str) -> std::io::Result<Vec<(String, PathBuf)>> {
        let mut out = Vec::new();
        let mut stack = vec![self.dir.join(prefix)];
        while let Some(d) = stack.pop() {
            let entries = match std::fs::read_dir(&d) {
                Ok(e) => e,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => continue,
                Err(e) => return Err(e),
            };
            for e in entries {
                let e = e?;
                let p = e.path();
                if e.file_type()?.is_dir() {
                    stack.push(p);
                    continue;
                }
                let rel = p.strip_prefix(&self.dir).unwrap_or(&p);
                out.push((rel.to_string_lossy().replace('\\', "/"), p));
            }
        }
        Ok(out)
    }

    /// Lists the valid refs below `prefix` that name a commit, as full names in ascending order;
    /// a bad ref file is left out (`relic fsck` reports it), so one bad file stops nothing.
    pub fn list(&self, prefix: &str) -> std::io::Result<Vec<(String, CommitId)>> {
        Ok(self
            .scan(prefix)?
            .into_iter()
            .filter_map(|(n, r)| match r {
                Ok(RefTarget::Commit(c)) => Some((n, c)),
                _ => None,
            })
            .collect())
    }
}

/// Which branches [`list_branches`] lists, as `relic branch`, `branch -r` and `branch -a` do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BranchScope {
    /// This repository's branches (`refs/heads/`).
    Local,
    /// The remote-tracking branches (`refs/remotes/REMOTE/BRANCH`), as the last fetch left them.
    Remote,
    /// Both, local first.
    All,
}

/// One branch of a [`list_branches`] listing.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ListedBranch {
    /// The short name: `main`, or `REMOTE/BRANCH` for a remote-tracking branch.
    pub name: String,
    /// The remote of a remote-tracking branch; `None` for a local one.
    pub remote: Option<String>,
    /// The commit it names.
    pub commit: CommitId,
    /// Whether it is the branch HEAD is on.
    pub current: bool,
}

/// Lists the branches `scope` asks for, each group in ascending order of full name; a bad
/// ref file is left out, as [`RefFiles::list`] does.
pub fn list_branches(
    repo: &crate::repo::Repo,
    scope: BranchScope,
) -> crate::repo::RepoResult<Vec<ListedBranch>> {
    let current = match repo.head()? {
        crate::repo::Head::Branch(b, _) => Some(b),
        crate::repo::Head::Detached(_) => None,
    };
    let mut out = Vec::new();
    if scope != BranchScope::Remote {
        for (full, commit) in repo.list_refs(HEADS)? {
            let name = full.trim_start_matches(HEADS).to_string();
            let current = current.as_deref() == Some(name.as_str());
            out.push(ListedBranch { name, remote: None, commit, current });
        }
    }
    if scope != BranchScope::Local {
        for (full, commit) in repo.list_refs(REMOTES)? {
            let name = full.trim_start_matches(REMOTES).to_string();
            let Some((remote, _)) = name.split_once('/') else { continue };
            let remote = Some(remote.to_string());
            out.push(ListedBranch { name, remote, commit, current: false });
        }
    }
    Ok(out)
}

fn is_temp(name: &str) -> bool {
    name.rsplit('/').next().is_some_and(|f| f.starts_with('.') && f.contains(".tmp-"))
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
