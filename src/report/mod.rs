//! The audit report of a restoration, for a publication: every step along the first-parent
//! history with its measurements and hashes, pictures, the retroanimation in a WebGL viewer,
//! comparisons with other lines of restoration, and how to verify it — as one self-contained
//! HTML page, as Markdown with PNG files beside it, or as an RO-Crate with W3C PROV.
//!
//! [`collect`] gathers the history's data from the store (through
//! [`crate::history::describe`] and [`crate::history::diff::compare`], as `relic show` and
//! `relic diff`); [`build`] turns it into files in memory. Nothing here writes to disk:
//! the caller writes the returned files, after everything has been computed, so a failure
//! writes nothing.
//!
//! **Invariant:** the output is a pure function of the history and the options — no clock, no
//! machine name, no temporary path. The only times in it are the commits' own.

mod html;
mod license;
mod markdown;
mod prov;
mod rocrate;
pub mod sha256;

pub use license::License;

use crate::history::diff::Diff;
use crate::json::{Measurement, Provenance, format_time};
use crate::mesh::ResultHash;
use crate::mesh::tension::TensionStats;
use crate::ops::Operation;
use crate::render::{ColorSpec, RenderOptions, RenderRequest, View};
use crate::repo::{Repo, RepoError};
use crate::store::{CommitId, StateId, StoreError};

/// The report's formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReportFormat {
    /// One self-contained `index.html`.
    Html,
    /// `README.md` with PNG files beside it.
    Markdown,
    /// An RO-Crate (Process Run Crate) with PROV-JSON, the meshes and the pictures.
    RoCrate,
}

/// What to report and how.
#[derive(Debug, Clone)]
pub struct ReportOptions {
    /// The format.
    pub format: ReportFormat,
    /// Other lines of restoration to compare the reported one with (revisions, usually branches).
    pub compare: Vec<String>,
    /// The license the report is published under, when the user states one.
    pub license: Option<License>,
}

/// Errors of the report.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReportError {
    /// A revision or the repository failed.
    #[error(transparent)]
    Repo(#[from] RepoError),
    /// The store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// An armature or pose could not be read.
    #[error(transparent)]
    Step(#[from] crate::ops::retro::StepError),
    /// The same branch given twice.
    #[error("--compare {0}: {1}")]
    BadCompare(String, String),
    /// A file of the report could not be encoded.
    #[error("cannot encode {0}: {1}")]
    Encode(String, String),
}

/// Results of report functions.
pub type ReportResult<T> = Result<T, ReportError>;

/// One step of the reported history.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// Its position along the first-parent history (0 = the delineation).
    pub index: usize,
    /// The commit.
    pub id: CommitId,
    /// Its parents (two for a merge).
    pub parents: Vec<CommitId>,
    /// The state the step leads to.
    pub state: StateId,
    /// The message.
    pub message: String,
    /// The author's name.
    pub author_name: String,
    /// The author's e-mail address, when known.
    pub author_email: Option<String>,
    /// RFC 3339 time, in the author's offset.
    pub time: String,
    /// The op's kind (`pose`, `fill-holes`, …).
    pub kind: String,
    /// The op in words (`relic log`'s summary).
    pub summary: String,
    /// Per moved segment, the motion (with anatomical words when `relic axes` is set).
    pub measurements: Vec<Measurement>,
    /// The first parent, when a partial clone did not fetch it: the motion is measured from it,
    /// so `measurements` is empty.
    pub unmeasured: Option<CommitId>,
    /// Edge-length ratios against the delineated mesh, when the state deforms (weights) or
    /// reconstructs (as `relic show` states them).
    pub tension: Option<TensionStats>,
    /// Vertex counts by provenance.
    pub provenance: Provenance,
    /// Share of the result's surface area that is reconstructed (0..1): a triangle an infill
    /// or remesh added counts whole, any other by its reconstructed corners
    /// ([`crate::ops::Traced::reconstructed_area`]).
    pub reconstructed_share: f64,
    /// The recorded result hash.
    pub result: ResultHash,
    /// Whether the result differs from the previous step's.
    pub changes_result: bool,
    /// Vertices of the result.
    pub vertices: u64,
    /// Triangles of the result.
    pub triangles: u64,
    /// Surface area of the result (mm²).
    pub area: f64,
    /// MorphoSource processing activity types of this step (empty when it does not change the
    /// mesh, e.g. an armature or weights step).
    pub activities: Vec<&'static str>,
    /// The parents off the first-parent history (a merge's merged-in line) that this
    /// repository holds, with their states: the merge used them too.
    pub merged: Vec<(CommitId, StateId)>,
}

/// A comparison of the reported restoration (A) with another line (B).
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// The revision as given.
    pub name: String,
    /// What `relic diff` reports (A = the reported revision, B = this one).
    pub diff: Diff,
}

/// Everything the report says, before it is formatted.
#[derive(Debug, Clone, PartialEq)]
pub struct History {
    /// The specimen's name (from the delineation), or its source file.
    pub specimen: String,
    /// The delineated mesh's source file, its blake3 and its size (empty and 0 when the
    /// delineation was not fetched).
    pub source: (String, String, u64),
    /// The delineated mesh's vertices, triangles and area (mm²), from the base mesh every
    /// state holds, so also known when the delineation was not fetched.
    pub delineated: (u64, u64, f64),
    /// In a partial clone, the parent of the oldest step here, which was not fetched: the
    /// steps from the delineation up to it are missing.
    pub not_fetched: Option<CommitId>,
    /// The revision as given.
    pub rev: String,
    /// The reported commit.
    pub head: CommitId,
    /// Oldest first: the delineation, then every step along first parents.
    pub steps: Vec<Step>,
    /// The comparisons, in the order given.
    pub comparisons: Vec<Comparison>,
    /// The relic that wrote the report.
    pub relic_version: String,
    /// The license the report is published under, when stated ([`ReportOptions::license`]).
    pub license: Option<License>,
}

/// A picture the report shows.
#[derive(Debug, Clone, PartialEq)]
pub struct Picture {
    /// Its file name (`img/step-03-after.png`).
    pub file: String,
    /// What it shows.
    pub caption: String,
    /// The PNG bytes.
    pub png: Vec<u8>,
}

/// A file of the report: its path relative to the output folder (`/`-separated) and bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputFile {
    /// Relative path.
    pub path: String,
    /// Contents.
    pub bytes: Vec<u8>,
}

/// The MorphoSource processing activity types a step's op amounts to.
fn activities(op: &Operation, measurements: &[Measurement], changes_result: bool) -> Vec<&'static str> {
    match op {
        Operation::Pose(_) | Operation::PoseImport(_) | Operation::Revert(_) | Operation::Merge(_) => {
            let mut out = Vec::new();
            if measurements.iter().any(|m| m.angle_deg > 0.0) {
                out.push("TransformRotation");
            }
            if measurements.iter().any(|m| m.distance_mm > 0.0) {
                out.push("TransformTranslation");
            }
            if measurements.iter().any(|m| m.scale.iter().any(|s| (s - 1.0).abs() > 1e-9)) {
                out.push("TransformScale");
            }
            match op {
                Operation::Merge(_) => out.insert(0, "Merge"),
                // A revert that changes the mesh and moves no segment took a reconstruction out.
                Operation::Revert(_) if out.is_empty() && changes_result => out.push("Reconstruction"),
                _ => {}
            }
            out
        }
        Operation::CommitMesh(c) => match c.edit.as_str() {
            "infill" => vec!["Patch"],
            "smooth" => vec!["SmoothingNoiseReduction"],
            _ => vec!["Reconstruction"],
        },
        Operation::FillHoles(_) => vec!["Patch"],
        Operation::Smooth(_) => vec!["SmoothingNoiseReduction"],
        Operation::RemoveIslands(_) => vec!["Reconstruction"],
        Operation::Reflect(_) => vec!["TransformReflection"],
        _ => vec![],
    }
}

/// The most vertices of the final topology the embedded retroanimation shows; a larger result
/// gets a preview (the HTML page would otherwise grow by tens of bytes per vertex).
pub const PREVIEW_VERTICES: usize = 100_000;

/// The size of the report's pictures (width, height in pixels).
pub const PICTURE_SIZE: (u32, u32) = (480, 360);

/// The render options of a report picture: the iso view in the state's anatomical frame (or
/// the armature's), [`PICTURE_SIZE`].
fn picture_options(axes: Option<crate::store::Axes>, caption: String) -> RenderOptions {
    RenderOptions {
        width: PICTURE_SIZE.0,
        height: PICTURE_SIZE.1,
        view: View::Iso,
        axes,
        caption: Some(caption),
        ..Default::default()
    }
}

/// A step's picture `when` ("before" or "after") of `mesh`: what differs from `other`, the
/// step's other side, in [`crate::render::colors::CHANGED`] with a legend that counts it.
fn step_picture(
    mesh: &crate::mesh::Mesh,
    other: Option<&crate::mesh::Mesh>,
    index: usize,
    when: &str,
    id: &CommitId,
    axes: Option<crate::store::Axes>,
    framing: crate::render::Framing,
) -> crate::render::Image {
    use crate::render::colors::{CHANGED, Legend, LegendBody};
    let opts = picture_options(axes, format!("step {index} {when} - {}", id.0.short(12)));
    let n = |k: usize| k.to_string();
    let (colors, faces, swatches) = match other {
        None => (
            None,
            Vec::new(),
            vec![(opts.bone, format!("the delineated mesh ({} vertices)", n(mesh.vertex_count())))],
        ),
        Some(o) => {
            let ch = crate::render::colors::step_change(mesh, o, opts.bone);
            let what = if when == "before" { "moved or removed" } else { "moved or added" };
            let triangles = if ch.faces.is_empty() {
                String::new()
            } else {
                format!(", and {} new triangles", n(ch.faces.len()))
            };
            let label = format!(
                "{what} by step {index}: {} of {} vertices{triangles}",
                n(ch.vertices),
                n(mesh.vertex_count())
            );
            (Some(ch.colors), ch.faces, vec![(CHANGED, label), (opts.bone, "unchanged".to_string())])
        }
    };
    let legend = Legend { title: format!("step {index} {when}"), body: LegendBody::Swatches(swatches) };
    let opts = RenderOptions { legend: Some(legend), framing: Some(framing), ..opts };
    match colors {
        Some(c) if !faces.is_empty() => {
            let (m, c) = crate::render::with_face_colors(mesh, &c, &faces);
            crate::render::render(&m, Some(&c), &opts)
        }
        c => crate::render::render(mesh, c.as_deref(), &opts),
    }
}

fn png_picture(file: String, caption: String, img: &crate::render::Image) -> Picture {
    Picture { file, caption, png: crate::render::encode_png(img) }
}

/// Gathers the report's data for `rev` and the `compare` revisions.
pub fn collect(repo: &Repo, rev: &str, compare: &[String]) -> ReportResult<History> {
    Ok(gather(repo, rev, compare, false)?.0)
}

/// Gathers the report's data and, when `pictures` is set, renders its pictures: before and
/// after each step that changes the result (one framing for the pair), the final tension and
/// provenance maps, and a distance heatmap per comparison.
fn gather(
    repo: &Repo,
    rev: &str,
    compare: &[String],
    pictures: bool,
) -> ReportResult<(History, Vec<Picture>)> {
    let head = repo.resolve(rev)?;
    let mut others = Vec::new();
    for name in compare {
        let id = repo.resolve(name)?;
        if others.iter().any(|(n, _): &(String, CommitId)| n == name) {
            return Err(ReportError::BadCompare(name.clone(), "given twice".into()));
        }
        others.push((name.clone(), id));
    }
    let store = repo.store();
    let mut chain = crate::history::walk::first_parents(store, head)?;
    chain.reverse();
    let mut steps: Vec<Step> = Vec::with_capacity(chain.len());
    let mut parent = match chain.first() {
        Some((_, c)) => crate::history::describe::parent(store, c)?,
        None => crate::history::describe::Parent::Armature(None),
    };
    let mut pics: Vec<Picture> = Vec::new();
    // Every picture is drawn in one view and at one scale, the framing that fits every result
    // of the history and every compared restoration, so a reader can set any two side by side.
    // The view is the reported state's anatomical frame.
    let head_axes = match chain.last() {
        Some((_, c)) => crate::store::read_state(store, &c.state)?.axes,
        None => None,
    };
    let framed = RenderOptions {
        // Every picture has a legend column, of a fixed width whatever it says: any legend gives
        // the drawing area they share.
        legend: Some(crate::render::colors::tension_legend()),
        ..picture_options(head_axes, String::new())
    };
    let cam = framed.camera();
    let mut extent = crate::render::Extent::default();
    let mut drawn: Vec<usize> = Vec::new();
    let mut delineated = (0, 0, 0.0);
    for (index, (id, c)) in chain.iter().enumerate() {
        let facts = crate::history::describe::describe(store, c, &parent)?;
        if index == 0 {
            let b = &facts.traced.base;
            delineated = (b.vertex_count() as u64, b.triangle_count() as u64, crate::mesh::surface_area(b));
        }
        let mut merged = Vec::new();
        for p in c.parents.iter().skip(1) {
            if let Ok(pc) = crate::store::read_commit(store, p) {
                merged.push((*p, pc.state));
            }
        }
        let crate::history::describe::StepFacts {
            state: _,
            traced,
            armature,
            measurements,
            unmeasured,
            provenance,
            tension,
        } = facts;
        let (area, recon_area) = traced.reconstructed_area();
        let mesh = traced.result;
        let changes_result = index == 0 || steps.last().is_some_and(|p| p.result != c.result);
        let activities = activities(&c.op, &measurements, changes_result);
        steps.push(Step {
            index,
            id: *id,
            parents: c.parents.clone(),
            state: c.state,
            message: c.message.clone(),
            author_name: c.author.name.clone(),
            author_email: c.author.email.clone(),
            time: format_time(c.time),
            kind: c.op.kind().to_string(),
            summary: c.op.summary(),
            measurements,
            unmeasured,
            tension,
            provenance,
            reconstructed_share: if area > 0.0 { recon_area / area } else { 0.0 },
            result: c.result,
            changes_result,
            vertices: mesh.vertex_count() as u64,
            triangles: mesh.triangle_count() as u64,
            area,
            activities,
            merged,
        });
        parent = crate::history::describe::Parent::Armature(armature.map(Box::new));
        if pictures {
            extent.add(&mesh, &cam);
            if changes_result {
                drawn.push(index);
            }
        }
    }
    let (specimen, source) = match chain.first().map(|(_, c)| &c.op) {
        Some(Operation::Delineation(d)) => (
            d.specimen.clone().unwrap_or_else(|| d.source.clone()),
            (d.source.clone(), d.source_blake3.clone(), d.source_bytes),
        ),
        _ => (
            "a specimen whose delineation this clone did not fetch".to_string(),
            (String::new(), String::new(), 0),
        ),
    };
    let not_fetched = steps.first().and_then(|s| s.unmeasured);
    let mut comparisons = Vec::new();
    let mut heatmaps = Vec::new();
    for (name, id) in others {
        let crate::history::diff::Compared { diff, b_mesh: mb, b_state: _, b_to_a } =
            crate::history::diff::compare(store, head, id, 0.1, &crate::progress::NoProgress)?;
        if pictures {
            extent.add(&mb, &cam);
            heatmaps.push((name.clone(), id, mb, b_to_a));
        }
        comparisons.push(Comparison { name, diff });
    }
    let framing = extent.framing(&cam, &framed);
    if pictures {
        let mut ev = crate::ops::Evaluator::new(store);
        let mut evaluate = |j: usize| -> ReportResult<crate::mesh::Mesh> {
            let state = crate::store::read_state(store, &chain[j].1.state)?;
            Ok(ev.evaluate(&state)?)
        };
        let mut last: Option<(usize, crate::mesh::Mesh)> = None;
        for &index in &drawn {
            let (id, c) = &chain[index];
            let first = c.message.lines().next().unwrap_or("");
            let after = evaluate(index)?;
            let before = match (index.checked_sub(1), last.take()) {
                (None, _) => None,
                (Some(p), Some((i, m))) if i == p => Some(m),
                (Some(p), _) => Some(evaluate(p)?),
            };
            let shot = |m: &crate::mesh::Mesh, other: Option<&crate::mesh::Mesh>, when: &str| {
                step_picture(m, other, index, when, id, head_axes, framing)
            };
            if let Some(b) = &before {
                pics.push(png_picture(
                    step_picture_file(index, "before"),
                    format!("Step {index} before: {first}"),
                    &shot(b, Some(&after), "before"),
                ));
            }
            pics.push(png_picture(
                step_picture_file(index, "after"),
                format!("Step {index} after: {first}"),
                &shot(&after, before.as_ref(), "after"),
            ));
            last = Some((index, after));
        }
        drop(last);
        let maps = [
            (ColorSpec::Tension, "img/tension.png", "Tension map of the restored mesh"),
            (ColorSpec::Provenance, "img/provenance.png", "Provenance of the restored mesh"),
        ];
        for (spec, file, caption) in maps {
            let req = RenderRequest {
                view: View::Iso,
                color: Some(spec),
                width: PICTURE_SIZE.0,
                height: PICTURE_SIZE.1,
                turntable: None,
            };
            let p = crate::render::render_commit_framed(repo, &head, &req, Some(framing)).map_err(
                |e| match e {
                    crate::render::colors::ColorError::Repo(r) => ReportError::Repo(r),
                    crate::render::colors::ColorError::Store(s) => ReportError::Store(s),
                    other => ReportError::Encode(file.into(), other.to_string()),
                },
            )?;
            if let Some(img) = p.images.first() {
                pics.push(png_picture(file.into(), caption.into(), img));
            }
        }
        for (name, id, mb, b_to_a) in heatmaps {
            let (colors, legend) = crate::render::colors::distance_map(
                &b_to_a,
                format!("distance to {} ({})", head.0.short(12), rev),
            );
            let o = RenderOptions {
                legend: Some(legend),
                framing: Some(framing),
                ..picture_options(head_axes, format!("{name} - {} - iso view", id.0.short(12)))
            };
            pics.push(png_picture(
                heatmap_file(&name),
                format!("{name} coloured by its distance to this restoration"),
                &crate::render::render(&mb, Some(&colors), &o),
            ));
        }
    }
    let history = History {
        specimen,
        source,
        delineated,
        not_fetched,
        rev: rev.to_string(),
        head,
        steps,
        comparisons,
        relic_version: crate::VERSION.to_string(),
        license: None,
    };
    Ok((history, pics))
}

/// The retroanimation the report carries: the `.glb` of `relic animate` from the first commit
/// to the reported one, reduced to a preview of [`PREVIEW_VERTICES`] when the result is larger.
pub struct Animation {
    /// The `.glb` file.
    pub glb: Vec<u8>,
    /// Seconds per step (commit k at t = k · S).
    pub seconds_per_step: f64,
    /// What the reader should know about it (that it is a reduced preview), if anything.
    pub note: Option<String>,
}

/// The file of the retroanimation in the Markdown report and the RO-Crate.
pub const ANIMATION_FILE: &str = "retroanimation.glb";

/// Builds the report's retroanimation, or says why there is none (e.g. a partial clone).
fn animation(repo: &Repo, h: &History) -> ReportResult<Result<Animation, String>> {
    let opts =
        crate::animate::AnimateOptions { preview_vertices: Some(PREVIEW_VERTICES), ..Default::default() };
    let built = match crate::animate::build(repo.store(), h.head, &opts) {
        Ok(a) => a.to_glb().map(|glb| (glb, a.summary)).map_err(|e| e.to_string()),
        Err(crate::animate::AnimateError::Store(e)) => return Err(e.into()),
        Err(e) => Err(e.to_string()),
    };
    let last = h.steps.last().map(|s| s.result.to_string()).unwrap_or_default();
    Ok(built.map(|(glb, summary)| Animation {
        glb,
        seconds_per_step: f64::from(opts.seconds_per_step),
        note: summary.preview_vertices.map(|kept| {
            format!(
                "A preview: {kept} of the restored mesh's {} vertices (each moves exactly as in the full animation; \
                 the triangles are re-formed over them), so that the report stays small. The full-resolution result \
                 has the hash {last}; relic animate writes the full animation.",
                summary.vertices
            )
        }),
    }))
}

/// The command that writes the full retroanimation of the report's revision.
pub fn animate_command(h: &History) -> String {
    format!("relic animate {} -o retroanimation.glb", h.head.0.short(12))
}

/// A report built in memory: its files, in the order to list them (the main file first).
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// The format.
    pub format: ReportFormat,
    /// The reported commit.
    pub commit: CommitId,
    /// Its result hash (none for an empty history).
    pub result: Option<ResultHash>,
    /// The license stated.
    pub license: Option<License>,
    /// The files to write into the output folder.
    pub files: Vec<OutputFile>,
}

/// What `relic report --json` writes: the report's commit and the files written.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct ReportOutput {
    /// `html`, `md` or `ro-crate`.
    pub format: String,
    /// The output folder, as given.
    pub dir: String,
    /// The main file (`index.html`, `README.md` or `ro-crate-metadata.json`), relative to `dir`.
    pub main: String,
    /// The reported commit.
    pub commit: CommitId,
    /// Its result hash.
    pub result: Option<ResultHash>,
    /// The license's URL (an SPDX identifier's is `http://spdx.org/licenses/ID`), if stated.
    pub license: Option<String>,
    /// Every file written, in the order written.
    pub files: Vec<ReportFile>,
}

/// One file of `relic report --json`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
pub struct ReportFile {
    /// Its path relative to the output folder, `/`-separated.
    pub path: String,
    /// Its size in bytes.
    pub bytes: u64,
    /// The SHA-256 of its bytes (64 lowercase hexadecimal digits).
    pub sha256: String,
}

impl ReportFormat {
    /// The format's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            ReportFormat::Html => "html",
            ReportFormat::Markdown => "md",
            ReportFormat::RoCrate => "ro-crate",
        }
    }
}

impl Report {
    /// The JSON summary of the report written into `dir`.
    pub fn summary(&self, dir: &str) -> ReportOutput {
        ReportOutput {
            format: self.format.name().into(),
            dir: dir.into(),
            main: self.files.first().map(|f| f.path.clone()).unwrap_or_default(),
            commit: self.commit,
            result: self.result,
            license: self.license.as_ref().map(License::url),
            files: self
                .files
                .iter()
                .map(|f| ReportFile {
                    path: f.path.clone(),
                    bytes: f.bytes.len() as u64,
                    sha256: sha256::hex(&f.bytes),
                })
                .collect(),
        }
    }
}

/// Builds the report of `rev` in memory: the files to write into the output folder.
pub fn build(repo: &Repo, rev: &str, opts: &ReportOptions) -> ReportResult<Report> {
    let (mut history, pictures) = gather(repo, rev, &opts.compare, true)?;
    history.license = opts.license.clone();
    let animation = animation(repo, &history)?;
    let files = match opts.format {
        ReportFormat::Html => vec![OutputFile {
            path: "index.html".into(),
            bytes: html::page(&history, &pictures, animation.as_ref()).into_bytes(),
        }],
        ReportFormat::Markdown => {
            let mut files = vec![OutputFile {
                path: "README.md".into(),
                bytes: markdown::page(&history, &pictures, animation.as_ref()).into_bytes(),
            }];
            files.extend(pictures.iter().map(|p| OutputFile { path: p.file.clone(), bytes: p.png.clone() }));
            if let Ok(a) = animation {
                files.push(OutputFile { path: ANIMATION_FILE.into(), bytes: a.glb });
            }
            files
        }
        ReportFormat::RoCrate => rocrate::files(repo, &history, &pictures, animation)?,
    };
    Ok(Report {
        format: opts.format,
        commit: history.head,
        result: history.steps.last().map(|s| s.result),
        license: history.license,
        files,
    })
}

/// The license sentence of the html and md reports.
fn license_sentence(h: &History) -> String {
    match &h.license {
        Some(l) => format!("License: {}.", l.text()),
        None => "License: none was stated for this report (`relic report --license ID-OR-URL` states one: an SPDX \
                 identifier such as CC-BY-4.0, or a URL)."
            .into(),
    }
}

/// The commands that let a reader check the reported history.
pub fn verify_commands(h: &History) -> Vec<String> {
    vec![
        "relic clone URL specimen        # URL: where the restoration is published (a git remote)".into(),
        "cd specimen".into(),
        format!(
            "relic verify --all               # re-evaluates every step; {} must be among them",
            h.head.0.short(12)
        ),
        format!("relic rev-parse {}", h.head.0.short(12)),
        format!(
            "relic show {}             # result {}",
            h.head.0.short(12),
            h.steps.last().map(|s| s.result.to_string()).unwrap_or_default()
        ),
    ]
}

/// A length in millimetres, as `relic show` and `relic diff` print it (four decimals).
fn mm(x: f64) -> String {
    crate::history::describe::millimetres(x)
}

/// An area in mm², as `relic show` prints it (three decimals).
fn area(x: f64) -> String {
    crate::history::describe::square_millimetres(x)
}

/// How much of the history the report covers, as a sentence: every step from the delineated
/// mesh, or in a partial clone the newest ones and what is missing.
fn scope_sentence(h: &History) -> String {
    match h.not_fetched {
        None => format!(
            "{} steps from the delineated mesh, along first parents.",
            h.steps.len().saturating_sub(1)
        ),
        Some(p) => format!(
            "The newest {} of its steps along first parents: this clone did not fetch commit {} or the history \
             before it (`relic fetch --deepen N` brings N more commits), so the delineation and the steps up to \
             there are not in this report.",
            h.steps.len(),
            p.0.short(12)
        ),
    }
}

/// The delineated mesh in words: its source file when the delineation is here, and its size.
fn delineated_sentence(h: &History) -> String {
    let (v, t, a) = h.delineated;
    if h.not_fetched.is_some() {
        format!(
            "Delineated mesh: {v} vertices, {t} triangles, area {} mm² (its source file, blake3 and the specimen's \
             name are recorded by the delineation, which this clone did not fetch).",
            area(a)
        )
    } else {
        format!(
            "Delineated mesh {} ({} bytes, blake3 {}): {v} vertices, {t} triangles, area {} mm².",
            h.source.0,
            h.source.2,
            h.source.1,
            area(a)
        )
    }
}

/// Percent with two decimals.
fn percent(x: f64) -> String {
    format!("{:.2} %", x * 100.0)
}

/// The measurements of a step, one line per moved segment.
fn measurement_lines(s: &Step) -> Vec<String> {
    let unmeasured = s.unmeasured.as_ref().map(crate::history::describe::unmeasured_note);
    let lines = s.measurements.iter().map(|m| {
        use crate::history::describe::{rotation_text, scale_text, translation_text};
        let mut parts = Vec::new();
        if let Some(r) = rotation_text(m) {
            parts.push(format!("rotated {r}"));
        }
        if m.distance_mm > 0.0 {
            parts.push(format!("head moved {}", translation_text(m)));
        }
        if let Some(sc) = scale_text(m) {
            parts.push(format!("scaled {sc}"));
        }
        if parts.is_empty() {
            parts.push("back to rest".into());
        }
        let words = m.anatomical.as_ref().map(|w| format!(" — {w}")).unwrap_or_default();
        format!("{}: {} (armature axes){words}", m.segment, parts.join(", "))
    });
    unmeasured.into_iter().chain(lines).collect()
}

/// The tension statistics in words.
fn tension_line(t: &TensionStats) -> String {
    format!(
        "edge length ratio {:.5} .. {:.5} (mean {:.5}); {} stretched and {} shrunk by more than 0.1 % of {} edges",
        t.min_ratio, t.max_ratio, t.mean_ratio, t.stretched_edges, t.shrunk_edges, t.edges
    )
}

/// The file of a comparison's heatmap.
fn heatmap_file(name: &str) -> String {
    let safe: String = name
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '.' { c } else { '_' })
        .collect();
    format!("img/compare-{safe}.png")
}

/// The file of a step's picture: `img/step-03-before.png`, `img/step-03-after.png`.
fn step_picture_file(index: usize, when: &str) -> String {
    format!("img/step-{index:02}-{when}.png")
}

/// The file of a distinct result mesh in the RO-Crate.
fn mesh_file(result: &ResultHash) -> String {
    format!("meshes/{}.ply", &result.to_hex()[..16])
}
