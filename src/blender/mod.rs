//! The Blender bridge: a restoration made in Blender comes in whole (`import`), goes back out as
//! files or a `.blend` (`export`), and is recorded from inside Blender (the add-on, `addon`).
//!
//! Blender itself runs headless with Python scripts embedded here; the caller finds the Blender
//! executable and passes its path. The scripts write plain files into a temporary folder
//! (the oracle layout of `fixtures/blender/`, see `rig::blender`), which this module reads and
//! checks completely before anything is written to a repository.
//!
//! *Boundary:* the library never prints and never reads the environment; `run_blender` runs the
//! executable it is given with an argument list (no shell) and returns its output.

pub mod export;
pub mod import;

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use thiserror::Error;

/// The script `relic blender import` runs inside Blender.
pub const EXTRACT_SCRIPT: &str = include_str!("scripts/extract.py");

/// What can go wrong on the bridge.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BridgeError {
    /// Bad input: the message names the file, object or value. Nothing was written.
    #[error("{0}")]
    Input(String),
    /// Blender could not be run or failed.
    #[error("{0}")]
    Blender(String),
    /// The repository.
    #[error(transparent)]
    Repo(#[from] crate::repo::RepoError),
    /// The object store.
    #[error(transparent)]
    Store(#[from] crate::store::StoreError),
    /// A file could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

impl BridgeError {
    pub(crate) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> BridgeError + '_ {
        move |source| BridgeError::Io { path: path.to_path_buf(), source }
    }
}

impl From<crate::ops::retro::StepError> for BridgeError {
    fn from(e: crate::ops::retro::StepError) -> Self {
        match e {
            crate::ops::retro::StepError::Store(s) => BridgeError::Store(s),
            other => BridgeError::Input(other.to_string()),
        }
    }
}

/// Blender's output of one run.
#[derive(Debug, Clone)]
pub struct BlenderRun {
    /// Standard output.
    pub stdout: String,
    /// Standard error.
    pub stderr: String,
}

/// Runs `blender -b --factory-startup [BLEND] --python-exit-code 1 --python SCRIPT -- ARGS`.
///
/// `script` is written into `work` first. A failure names the executable and quotes the end of
/// Blender's output.
pub fn run_blender(
    exe: &Path,
    blend: Option<&Path>,
    work: &Path,
    script_name: &str,
    script: &str,
    args: &[OsString],
) -> Result<BlenderRun, BridgeError> {
    let script_path = work.join(script_name);
    std::fs::write(&script_path, script).map_err(BridgeError::io(&script_path))?;
    let mut cmd = Command::new(exe);
    cmd.arg("-b").arg("--factory-startup");
    if let Some(b) = blend {
        cmd.arg(b);
    }
    cmd.arg("--python-exit-code").arg("1").arg("--python").arg(&script_path).arg("--").args(args);
    let out = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .output()
        .map_err(|e| BridgeError::Blender(format!("cannot run Blender {}: {e}", exe.display())))?;
    let run = BlenderRun {
        stdout: String::from_utf8_lossy(&out.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
    };
    if !out.status.success() {
        let tail = |s: &str| {
            let lines: Vec<&str> = s.lines().collect();
            lines[lines.len().saturating_sub(12)..].join("\n")
        };
        return Err(BridgeError::Blender(format!(
            "Blender ({}) failed ({}):\n{}\n{}",
            exe.display(),
            out.status,
            tail(&run.stdout),
            tail(&run.stderr)
        )));
    }
    Ok(run)
}

/// Parses Blender's `--version` output (`Blender 3.4.1`) into `(major, minor)`.
pub fn parse_version(text: &str) -> Option<(u32, u32)> {
    let line = text.lines().find(|l| l.trim_start().starts_with("Blender "))?;
    let v = line.trim_start().strip_prefix("Blender ")?.split_whitespace().next()?;
    let mut it = v.split('.');
    let major = it.next()?.parse().ok()?;
    let minor = it.next()?.parse().ok()?;
    Some((major, minor))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions() {
        assert_eq!(parse_version("Blender 3.4.1\n\tbuild date: …"), Some((3, 4)));
        assert_eq!(parse_version("Blender 4.2.0 LTS"), Some((4, 2)));
        assert_eq!(parse_version("nothing"), None);
    }
}
