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

pub mod addon;
pub mod export;
pub mod import;

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use thiserror::Error;

/// The script `relic blender import` runs inside Blender.
pub const EXTRACT_SCRIPT: &str = include_str!("scripts/extract.py");

/// The script `relic blender open` runs inside Blender.
pub const OPEN_SCRIPT: &str = include_str!("scripts/open.py");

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

/// Checks the `-o` of `relic blender open`: a `.blend` name in an existing folder, not a folder.
pub fn check_scene_output(out: &Path) -> Result<(), BridgeError> {
    let bad = |m: &str| Err(BridgeError::Input(format!("-o {}: {m}", out.display())));
    if out.extension().and_then(|e| e.to_str()) != Some("blend") {
        return bad("the scene's name must end in .blend");
    }
    if out.is_dir() {
        return bad("is a folder");
    }
    match out.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(p) if !p.is_dir() => bad("its folder does not exist"),
        _ => Ok(()),
    }
}

/// `relic blender open`: writes `inputs` into the scratch folder `work`, runs Blender with the
/// open script, which saves the scene under a temporary name beside `out`, then syncs it and
/// renames it to `out`: `out` is never half-written. On failure the temporary file is removed.
pub fn open_scene(
    exe: &Path,
    inputs: &export::OpenInputs,
    work: &Path,
    out: &Path,
) -> Result<BlenderRun, BridgeError> {
    check_scene_output(out)?;
    let out = &std::path::absolute(out).map_err(BridgeError::io(out))?;
    let work = &std::path::absolute(work).map_err(BridgeError::io(work))?;
    for (name, bytes) in &inputs.files {
        let p = work.join(name);
        std::fs::write(&p, bytes).map_err(BridgeError::io(&p))?;
    }
    let dir = match out.parent().filter(|p| !p.as_os_str().is_empty()) {
        Some(p) => p.to_path_buf(),
        None => PathBuf::from("."),
    };
    let name = out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.relic-{}.blend", std::process::id()));
    let cleanup = |t: &Path| {
        let _ = std::fs::remove_file(t);
        let mut at = t.as_os_str().to_owned();
        at.push("@");
        let _ = std::fs::remove_file(PathBuf::from(at));
    };
    let args = [work.as_os_str().to_owned(), tmp.as_os_str().to_owned()];
    // open.py imports extract.py's OBJ reader from beside itself.
    let extract = work.join("extract.py");
    std::fs::write(&extract, EXTRACT_SCRIPT).map_err(BridgeError::io(&extract))?;
    let run = match run_blender(exe, None, work, "open.py", OPEN_SCRIPT, &args) {
        Ok(r) => r,
        Err(e) => {
            cleanup(&tmp);
            return Err(e);
        }
    };
    let done = (|| -> std::io::Result<()> {
        std::fs::File::open(&tmp)?.sync_all()?;
        std::fs::rename(&tmp, out)?;
        if let Ok(d) = std::fs::File::open(&dir) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if let Err(e) = done {
        cleanup(&tmp);
        return Err(BridgeError::Blender(format!(
            "Blender did not save {} ({e}); its output:\n{}",
            tmp.display(),
            run.stdout
                .lines()
                .rev()
                .take(12)
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .collect::<Vec<_>>()
                .join("\n")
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
