//! Imports of armatures, vertex weights and pose files, planned before anything is recorded.
//!
//! A pose file can hold many steps, and a Blender export can switch rig or weights file part
//! way through. Every step is planned first — files read and parsed, names and values checked,
//! the state of each step built — and only then recorded, all in one transaction
//! ([`record_planned`]). A bad step therefore records nothing, the error names the file and the
//! step, and one `relic undo` takes the whole import back.

use super::Operation;
use super::retro::{self, PoseImport, RigImport, StepError, WeightsImport};
use crate::repo::{CommandContext, Repo, RepoError};
use crate::rig::{RigError, blender, formats};
use crate::store::{self, CommitId, ObjectStore, Source, State, StoreError};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The file formats of rigs, weights and poses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// relic's own JSON (`schema/`).
    Relic,
    /// The files a Blender export writes (`rig.json`, `weights.json`, `steps.json`).
    Blender,
}

impl Format {
    /// The name recorded in the operation.
    pub fn name(self) -> &'static str {
        match self {
            Format::Relic => "relic",
            Format::Blender => "blender",
        }
    }
}

/// Why an import cannot be recorded.
#[derive(Debug, Error)]
pub enum ImportError {
    /// Bad input: the message names the file, the step and the value.
    #[error("{0}")]
    Input(String),
    /// The store failed (a missing or corrupt object).
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The repository failed while recording.
    #[error(transparent)]
    Repo(#[from] RepoError),
}

fn input(msg: String) -> ImportError {
    ImportError::Input(msg)
}

/// A file the user named, read whole.
#[derive(Debug, Clone)]
pub struct SourceFile {
    /// Where it was read from.
    pub path: PathBuf,
    /// Its text.
    pub text: String,
    /// Its name and blake3, as recorded.
    pub source: Source,
}

impl SourceFile {
    /// Reads `path` as UTF-8 text.
    pub fn read(path: &Path) -> Result<SourceFile, ImportError> {
        let bytes =
            std::fs::read(path).map_err(|e| input(format!("{}: cannot read: {e}", path.display())))?;
        let source = Source {
            file: path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
            blake3: blake3::hash(&bytes).to_hex().to_string(),
        };
        let text =
            String::from_utf8(bytes).map_err(|_| input(format!("{}: not UTF-8 text", path.display())))?;
        Ok(SourceFile { path: path.to_path_buf(), text, source })
    }

    fn rig_err(&self) -> impl Fn(RigError) -> ImportError + '_ {
        move |e| input(format!("{}: {e}", self.path.display()))
    }
}

/// A step to record: its operation, the state it leads to, its message, and the words that
/// name it in an error.
#[derive(Debug, Clone)]
pub struct PlannedStep {
    /// What the step did.
    pub op: Operation,
    /// The state it leads to.
    pub state: State,
    /// The commit message.
    pub message: String,
    /// The file and step, for errors.
    pub label: String,
    /// What the step will do that the user may not expect (one sentence each, naming the file).
    pub warnings: Vec<String>,
}

/// A step's error, naming the file and the step; a store failure stays one.
fn step_err(file: &SourceFile, label: &str, e: StepError) -> ImportError {
    match e {
        StepError::Store(s) if !matches!(s, StoreError::Invalid { .. }) => ImportError::Store(s),
        other => input(format!("{}: {label}: {other}; nothing was recorded", file.path.display())),
    }
}

/// A step's error outside a multi-step file: the step's own words.
fn plain(e: StepError) -> ImportError {
    match e {
        StepError::Store(s) => ImportError::Store(s),
        other => input(other.to_string()),
    }
}

/// The warning, naming `file`, when the rig and weights of `next` disagree
/// ([`crate::rig::agreement`]).
fn agreement_warnings(
    store: &dyn ObjectStore,
    next: &State,
    file: &SourceFile,
) -> Result<Vec<String>, ImportError> {
    Ok(crate::rig::agreement::warning(store, next)?
        .map(|w| format!("{}: {w}", file.path.display()))
        .into_iter()
        .collect())
}

/// Plans the import of an armature from `file` onto `state`.
pub fn plan_rig(
    store: &dyn ObjectStore,
    state: &State,
    file: &SourceFile,
    format: Format,
    message: Option<String>,
) -> Result<PlannedStep, ImportError> {
    let rig = match format {
        Format::Blender => blender::read_rig(&file.text),
        Format::Relic => formats::read_rig(&file.text),
    }
    .map_err(file.rig_err())?;
    let segments = rig.segments.iter().map(|s| s.name.clone()).collect();
    let (next, kept) = retro::import_rig(store, state, rig, Some(file.source.clone())).map_err(plain)?;
    let warnings = agreement_warnings(store, &next, file)?;
    let op = Operation::RigImport(RigImport {
        source: file.source.file.clone(),
        format: format.name().into(),
        source_blake3: file.source.blake3.clone(),
        segments,
        kept_pose: kept,
    });
    Ok(PlannedStep {
        op,
        state: next,
        message: message.unwrap_or_else(|| format!("rig import {}", file.source.file)),
        label: format!("rig {}", file.source.file),
        warnings,
    })
}

/// Plans the import of vertex weights from `file` onto `state`.
pub fn plan_weights(
    store: &dyn ObjectStore,
    state: &State,
    file: &SourceFile,
    format: Format,
    message: Option<String>,
) -> Result<PlannedStep, ImportError> {
    let (weights, stated) = match format {
        Format::Blender => blender::read_weights(&file.text),
        Format::Relic => formats::read_weights(&file.text),
    }
    .map_err(file.rig_err())?;
    let base = store::read_mesh_object(store, &state.base)?;
    if let Some(n) = stated {
        if n != base.vertex_count {
            return Err(input(format!(
                "{}: the weights are for {n} vertices, the delineated mesh has {}",
                file.path.display(),
                base.vertex_count
            )));
        }
    }
    let unused: Vec<&crate::rig::Group> = match retro::armature(store, state).map_err(plain)? {
        Some(a) => weights
            .groups
            .iter()
            .filter(|g| a.rig.index_of(&g.name).is_none_or(|i| !a.rig.segments[i].deform))
            .collect(),
        None => vec![],
    };
    let unused: Vec<String> = unused.iter().map(|g| g.name.clone()).collect();
    let next =
        retro::set_weights(store, state, &weights, Some(file.source.clone())).map_err(|e| match e {
            StepError::Rig(r) => file.rig_err()(r),
            other => plain(other),
        })?;
    let warnings = agreement_warnings(store, &next, file)?;
    let op = Operation::WeightsImport(WeightsImport {
        source: file.source.file.clone(),
        format: format.name().into(),
        source_blake3: file.source.blake3.clone(),
        groups: weights.groups.len() as u64,
        entries: weights.groups.iter().map(|g| g.weights.len() as u64).sum(),
        unused_groups: unused,
    });
    Ok(PlannedStep {
        op,
        state: next,
        message: message.unwrap_or_else(|| format!("weights import {}", file.source.file)),
        label: format!("weights {}", file.source.file),
        warnings,
    })
}

/// Plans every step of a pose file onto `state`, in order. A Blender export's steps may name
/// the rig and weights files they were made with (beside the pose file); a step whose file
/// differs from the state's imports it first, as a step of its own.
pub fn plan_pose_import(
    store: &dyn ObjectStore,
    state: &State,
    file: &SourceFile,
    format: Format,
) -> Result<Vec<PlannedStep>, ImportError> {
    match format {
        Format::Blender => plan_blender_steps(store, state.clone(), file),
        Format::Relic => plan_relic_steps(store, state.clone(), file),
    }
}

fn plan_blender_steps(
    store: &dyn ObjectStore,
    mut state: State,
    file: &SourceFile,
) -> Result<Vec<PlannedStep>, ImportError> {
    let path = &file.path;
    let folder = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut steps = blender::read_steps(&file.text).map_err(file.rig_err())?;
    steps.sort_by_key(|s| s.index);
    // Every step's channels are checked before any state is built.
    for step in steps.iter().filter(|s| s.index >= 1) {
        if step.pose.is_empty() {
            return Err(input(format!("{}: step {} sets no channel", path.display(), step.index)));
        }
        for (name, ch) in &step.pose {
            blender::channel(name, ch).map_err(file.rig_err())?;
        }
    }
    // The channels each step changes (from the step before), to name them in an error.
    let mut changes = Vec::new();
    for (k, step) in steps.iter().enumerate() {
        let changed: BTreeMap<&String, &blender::BlenderChannel> =
            step.pose.iter().filter(|(n, c)| k == 0 || steps[k - 1].pose.get(*n) != Some(*c)).collect();
        changes.push(serde_json::to_string(&changed).unwrap_or_default());
    }
    let mut plans = Vec::new();
    // The rig and weights files the steps name, each read once however many steps name it.
    let mut named: BTreeMap<String, SourceFile> = BTreeMap::new();
    let mut read_named = |name: &str| -> Result<SourceFile, ImportError> {
        if let Some(f) = named.get(name) {
            return Ok(f.clone());
        }
        let f = SourceFile::read(&folder.join(name))?;
        named.insert(name.to_string(), f.clone());
        Ok(f)
    };
    for (step, sets) in steps.into_iter().zip(changes).filter(|(s, _)| s.index >= 1) {
        if let Some(rf) = &step.rig_file {
            let current = retro::armature(store, &state).map_err(plain)?;
            let rig_file = read_named(rf)?;
            if current.as_ref().and_then(|a| a.source.as_ref()).map(|s| s.blake3.as_str())
                != Some(rig_file.source.blake3.as_str())
            {
                let mut p = plan_rig(store, &state, &rig_file, Format::Blender, None)?;
                p.label = format!("step {} (rig {rf})", step.index);
                state = p.state.clone();
                plans.push(p);
            }
        }
        if let Some(wf) = &step.weights_file {
            let weights_file = read_named(wf)?;
            let current = match state.weights {
                Some(w) => store::read_weights_object(store, &w)?.source.map(|s| s.blake3),
                None => None,
            };
            if current.as_deref() != Some(weights_file.source.blake3.as_str()) {
                let mut p = plan_weights(store, &state, &weights_file, Format::Blender, None)?;
                p.label = format!("step {} (weights {wf})", step.index);
                state = p.state.clone();
                plans.push(p);
            }
        }
        let a = retro::armature(store, &state).map_err(plain)?.ok_or_else(|| {
            input(format!("{}: step {} needs a rig; import one first", path.display(), step.index))
        })?;
        for name in step.pose.keys() {
            if a.rig.index_of(name).is_none() {
                return Err(input(format!(
                    "{}: step {} poses {name:?}, which the rig does not have",
                    path.display(),
                    step.index
                )));
            }
        }
        let mut channels = Vec::new();
        for s in &a.rig.segments {
            if let Some(c) = step.pose.get(&s.name) {
                channels.push(blender::channel(&s.name, c).map_err(file.rig_err())?);
            }
        }
        let label = format!("step {} ({:?}, which sets {sets})", step.index, step.name);
        let (next, moved) =
            retro::set_channels(store, &state, &channels).map_err(|e| step_err(file, &label, e))?;
        let op = Operation::PoseImport(PoseImport {
            source: file.source.file.clone(),
            format: Format::Blender.name().into(),
            source_blake3: file.source.blake3.clone(),
            step: step.index,
            description: step.description.clone(),
            segments: moved,
        });
        plans.push(PlannedStep {
            op,
            state: next.clone(),
            message: step.name.clone(),
            label,
            warnings: Vec::new(),
        });
        state = next;
    }
    Ok(plans)
}

fn plan_relic_steps(
    store: &dyn ObjectStore,
    mut state: State,
    file: &SourceFile,
) -> Result<Vec<PlannedStep>, ImportError> {
    let path = &file.path;
    let f = formats::read_pose(&file.text).map_err(file.rig_err())?;
    let a = retro::armature(store, &state)
        .map_err(plain)?
        .ok_or_else(|| input(format!("{}: no armature yet; `relic rig import` first", path.display())))?;
    // Every step's channels are built first, so a bad step records nothing.
    let mut current = a.pose.channels.clone();
    let mut planned = Vec::new();
    for (k, step) in f.steps.iter().enumerate() {
        let mut changed = Vec::new();
        for (name, cf) in &step.channels {
            let i = a.rig.index_of(name).ok_or_else(|| {
                input(format!(
                    "{}: step {} ({:?}) poses unknown segment {name:?}",
                    path.display(),
                    k + 1,
                    step.name
                ))
            })?;
            let mut ch = current[i].clone();
            formats::apply_channel(&mut ch, cf).map_err(file.rig_err())?;
            current[i] = ch.clone();
            changed.push(ch);
        }
        let label = format!(
            "step {} ({:?}, which sets {})",
            k + 1,
            step.name,
            serde_json::to_string(&step.channels).unwrap_or_default()
        );
        planned.push((step.name.clone(), changed, label));
    }
    let mut plans = Vec::new();
    for (k, (name, changed, label)) in planned.into_iter().enumerate() {
        let (next, moved) =
            retro::set_channels(store, &state, &changed).map_err(|e| step_err(file, &label, e))?;
        let op = Operation::PoseImport(PoseImport {
            source: file.source.file.clone(),
            format: Format::Relic.name().into(),
            source_blake3: file.source.blake3.clone(),
            step: k as u64 + 1,
            description: None,
            segments: moved,
        });
        plans.push(PlannedStep { op, state: next.clone(), message: name, label, warnings: Vec::new() });
        state = next;
    }
    Ok(plans)
}

/// Records planned steps on HEAD in one transaction. A step that does not evaluate to a valid
/// mesh is refused before the transaction commits, so nothing of the import is written; the
/// error names `file` and the step.
pub fn record_planned(
    repo: &Repo,
    ctx: &CommandContext,
    file: &Path,
    plans: Vec<PlannedStep>,
) -> Result<Vec<CommitId>, ImportError> {
    let mut tx = repo.begin(ctx)?;
    let mut ids = Vec::with_capacity(plans.len());
    for p in plans {
        let id = tx.record(p.op, &p.state, &p.message, None).map_err(|e| match e {
            e @ (RepoError::Mesh(_) | RepoError::Store(StoreError::Invalid { .. })) => input(format!(
                "{}: {} gives an invalid result ({e}); nothing was recorded",
                file.display(),
                p.label
            )),
            other => ImportError::Repo(other),
        })?;
        ids.push(id);
    }
    tx.commit()?;
    Ok(ids)
}
