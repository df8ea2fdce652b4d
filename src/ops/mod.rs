//! Operations: the recorded steps, as plain data, and the evaluation of a state.
//!
//! The step types here (and in [`retro`], [`recon`], [`crate::history::merge::MergeOp`]) are
//! stored in commits: their keys are written out (`#[serde(rename)]`) and frozen, because they
//! are hashed into commit ids. `--json` prints [`crate::json::op::Operation`], built from them.
//!
//! **Invariant:** evaluation is a pure function of the stored objects and uses only
//! addition, subtraction, multiplication, division and square root in a fixed order
//! (docs/cli.md, "Determinism"); any transcendental value an operation
//! needs is computed when it is recorded and stored in it.

pub mod import;
pub mod recon;
pub mod retro;

use crate::mesh::Mesh;
use crate::store::{self, ObjectStore, State, StoreError, StoreResult};
use serde::{Deserialize, Serialize};

/// One recorded step. Encoded with its `kind` beside its parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind")]
#[non_exhaustive]
pub enum Operation {
    /// The import of the delineated mesh: the root of every history.
    #[serde(rename = "delineation")]
    Delineation(Delineation),
    /// An armature imported from a file.
    #[serde(rename = "rig-import")]
    RigImport(retro::RigImport),
    /// A segment added to the armature.
    #[serde(rename = "rig-add")]
    RigAdd(retro::RigAdd),
    /// A plastic step: a segment split into subsegments, its weights revised near the joints.
    #[serde(rename = "rig-subdivide")]
    RigSubdivide(retro::RigSubdivide),
    /// Vertex weights imported from a file.
    #[serde(rename = "weights-import")]
    WeightsImport(retro::WeightsImport),
    /// Automatic fragment weights.
    #[serde(rename = "weights-auto")]
    WeightsAuto(retro::WeightsAuto),
    /// A pose step given on the command line: segments translated, rotated or scaled.
    #[serde(rename = "pose")]
    Pose(retro::PoseStep),
    /// A pose step imported from a file.
    #[serde(rename = "pose-import")]
    PoseImport(retro::PoseImport),
    /// The anatomical frame set.
    #[serde(rename = "axes")]
    Axes(retro::AxesOp),
    /// An edit made elsewhere (e.g. a Blender sculpt), recorded as a delta.
    #[serde(rename = "commit-mesh")]
    CommitMesh(recon::CommitMesh),
    /// Infill: boundary loops triangulated.
    #[serde(rename = "fill-holes")]
    FillHoles(recon::FillHoles),
    /// Laplacian or Taubin smoothing.
    #[serde(rename = "smooth")]
    Smooth(recon::Smooth),
    /// Small connected components removed.
    #[serde(rename = "remove-islands")]
    RemoveIslands(recon::RemoveIslands),
    /// Mirrored about a plane.
    #[serde(rename = "reflect")]
    Reflect(recon::Reflect),
    /// Another step's effect taken out.
    #[serde(rename = "revert")]
    Revert(retro::RevertOp),
    /// Two lines of restoration joined.
    #[serde(rename = "merge")]
    Merge(crate::history::merge::MergeOp),
}

/// Parameters of the delineation: where the base mesh came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Delineation {
    /// The file name the mesh was imported from (without its folder).
    #[serde(rename = "source")]
    pub source: String,
    /// blake3 of the source file's bytes, 64 hex digits.
    #[serde(rename = "source_blake3")]
    pub source_blake3: String,
    /// Size of the source file in bytes.
    #[serde(rename = "source_bytes")]
    pub source_bytes: u64,
    /// `stl`, `ply` or `obj`.
    #[serde(rename = "format")]
    pub format: String,
    /// The file's encoding (`binary`, `ascii`, `binary_little_endian`, `binary_big_endian`).
    #[serde(rename = "encoding")]
    pub encoding: String,
    /// The specimen's name, when given.
    #[serde(rename = "specimen", default, skip_serializing_if = "Option::is_none")]
    pub specimen: Option<String>,
    /// Units of the coordinates (`mm` by default).
    #[serde(rename = "units")]
    pub units: String,
    /// Number of vertices imported.
    #[serde(rename = "vertices")]
    pub vertices: u64,
    /// Number of triangles imported.
    #[serde(rename = "triangles")]
    pub triangles: u64,
    /// For STL: triangle corners before welding bit-identical positions.
    #[serde(rename = "welded_corners", default, skip_serializing_if = "Option::is_none")]
    pub welded_corners: Option<u64>,
}

impl Operation {
    /// Returns the op's kind as it appears in `relic log`.
    pub fn kind(&self) -> &'static str {
        match self {
            Operation::Delineation(_) => "delineation",
            Operation::RigImport(_) => "rig-import",
            Operation::RigAdd(_) => "rig-add",
            Operation::RigSubdivide(_) => "rig-subdivide",
            Operation::WeightsImport(_) => "weights-import",
            Operation::WeightsAuto(_) => "weights-auto",
            Operation::Pose(_) => "pose",
            Operation::PoseImport(_) => "pose-import",
            Operation::Axes(_) => "axes",
            Operation::CommitMesh(_) => "commit-mesh",
            Operation::FillHoles(_) => "fill-holes",
            Operation::Smooth(_) => "smooth",
            Operation::RemoveIslands(_) => "remove-islands",
            Operation::Reflect(_) => "reflect",
            Operation::Revert(_) => "revert",
            Operation::Merge(_) => "merge",
        }
    }

    /// Returns the segments whose pose channels this step set (empty for other steps).
    pub fn posed_segments(&self) -> Vec<String> {
        match self {
            Operation::Pose(p) => p.changes.iter().map(|c| c.segment.clone()).collect(),
            Operation::PoseImport(p) => p.segments.clone(),
            _ => vec![],
        }
    }

    /// Whether this step touched `segment`: a rig import that defines it, `rig add` that added
    /// it, `rig subdivide` that split it or made it, or a pose step that set its channel. These
    /// are the steps `relic log --segment` lists.
    pub fn touches_segment(&self, segment: &str) -> bool {
        match self {
            Operation::RigImport(r) => r.segments.iter().any(|s| s == segment),
            Operation::RigAdd(a) => a.segment.name == segment,
            Operation::RigSubdivide(s) => s.segment == segment || s.new_segments.iter().any(|n| n == segment),
            op => op.posed_segments().iter().any(|s| s == segment),
        }
    }

    /// Returns a one-line description in the user's words.
    pub fn summary(&self) -> String {
        match self {
            Operation::Delineation(d) => format!(
                // Every delineation says its units, millimetres too: a reader never has to
                // know that no mention means mm.
                "delineation: {} ({}, {}{}, read in {} and kept in mm)",
                d.source,
                plural(d.vertices, "vertex"),
                plural(d.triangles, "triangle"),
                d.specimen.as_ref().map(|s| format!(", specimen {s}")).unwrap_or_default(),
                d.units
            ),
            Operation::RigImport(r) => {
                format!(
                    "rig import: {} ({}, {} format)",
                    r.source,
                    plural(r.segments.len() as u64, "segment"),
                    r.format
                )
            }
            Operation::RigAdd(r) => format!(
                "rig add: segment {}{}",
                r.segment.name,
                r.segment.parent.as_ref().map(|p| format!(" (child of {p})")).unwrap_or_default()
            ),
            Operation::RigSubdivide(r) => format!(
                "rig subdivide: {} into {} parts ({}), blend {} mm",
                r.segment,
                r.parts,
                r.new_segments.join(", "),
                r.blend_mm
            ),
            Operation::WeightsImport(w) => {
                format!(
                    "weights import: {} ({}, {})",
                    w.source,
                    plural(w.groups, "group"),
                    plural(w.entries, "entry")
                )
            }
            Operation::WeightsAuto(w) => format!(
                "weights auto: {} to {}, blend {} mm ({} blended)",
                plural(w.components, "component"),
                plural(w.vertices_per_segment.len() as u64, "segment"),
                w.blend_mm,
                plural(w.blended_vertices, "vertex"),
            ),
            Operation::Pose(p) => {
                format!("pose: {}", p.changes.iter().map(|c| c.describe()).collect::<Vec<_>>().join("; "))
            }
            Operation::PoseImport(p) => {
                format!(
                    "pose import: {} step {} ({} set)",
                    p.source,
                    p.step,
                    plural(p.segments.len() as u64, "segment")
                )
            }
            Operation::Axes(a) => {
                format!("axes: anterior {}, dorsal {}, lateral {}", a.anterior, a.dorsal, a.lateral)
            }
            Operation::CommitMesh(c) => format!(
                "commit {} ({}) as a {}; {} moved, {} added",
                c.source,
                c.edit,
                c.representation,
                plural(c.moved_vertices, "vertex"),
                c.added_vertices
            ),
            Operation::FillHoles(f) => format!(
                "fill-holes (max {} edges): {} filled with {}, {} left",
                f.max_edges,
                plural(f.filled.len() as u64, "loop"),
                plural(f.triangles_added, "triangle"),
                f.left.len()
            ),
            Operation::Smooth(s) => format!(
                "smooth: {} x{} (factor {}){}; {} moved",
                s.method,
                s.iterations,
                s.factor,
                s.region.as_ref().map(|r| format!(" in {r}")).unwrap_or_default(),
                plural(s.moved_vertices, "vertex")
            ),
            Operation::RemoveIslands(r) => format!(
                "remove-islands (< {} triangles): {}, {}, {} removed",
                r.min_triangles,
                plural(r.removed_components, "component"),
                plural(r.removed_triangles, "triangle"),
                plural(r.removed_vertices, "vertex")
            ),
            Operation::Reflect(r) => format!(
                "reflect about {}{}",
                r.plane,
                if r.cancels_previous { " (undoes the previous reflection)" } else { "" }
            ),
            Operation::Revert(r) => format!("revert {} ({})", r.reverted.0.short(12), r.message),
            Operation::Merge(m) => format!(
                "merge {} into {} (base {}{})",
                m.theirs.0.short(12),
                m.ours.0.short(12),
                m.base.0.short(12),
                if m.resolved.is_empty() {
                    String::new()
                } else {
                    format!("; resolved {}", m.resolved.join(", "))
                }
            ),
        }
    }
}

/// The units `relic init --units` accepts, as recorded in the delineation: a spelling for each
/// (`um` also as `µm`) and how many millimetres one unit is.
pub const UNITS: [(&str, f64); 4] = [("mm", 1.0), ("um", 0.001), ("cm", 10.0), ("m", 1000.0)];

/// The recorded name of the units `given` spells (`mm`, `um` or `µm`, `cm`, `m`; case
/// ignored), or `None` for anything else.
pub fn parse_units(given: &str) -> Option<&'static str> {
    let g = given.trim().to_ascii_lowercase();
    let g = g.replace(['µ', 'μ'], "u");
    UNITS.iter().find(|(name, _)| *name == g).map(|(name, _)| *name)
}

/// How many millimetres one of the recorded `units` is ([`UNITS`]); `None` for others.
pub fn units_in_mm(units: &str) -> Option<f64> {
    UNITS.iter().find(|(name, _)| *name == units).map(|(_, f)| *f)
}

/// Returns `mesh` with its coordinates, `mm_per_unit` millimetres each, in millimetres. Each
/// coordinate is rounded once from the exact value (a factor below 1 is applied as a division
/// by its reciprocal, 1000 for micrometres); a coordinate out of `f32` range is an error.
pub fn to_millimetres(mesh: &Mesh, mm_per_unit: f64) -> Result<Mesh, crate::mesh::MeshError> {
    if mm_per_unit == 1.0 {
        return Ok(mesh.clone());
    }
    let scale = |x: f32| -> f32 {
        if mm_per_unit < 1.0 {
            (f64::from(x) / (1.0 / mm_per_unit)) as f32
        } else {
            (f64::from(x) * mm_per_unit) as f32
        }
    };
    let positions = mesh.positions().iter().map(|p| p.map(scale)).collect();
    Mesh::new(positions, mesh.triangles().to_vec())
}

/// `n` and the noun, in the plural unless `n` is 1 ("1 component", "2 vertices").
pub fn plural(n: u64, noun: &str) -> String {
    match (n, noun) {
        (1, _) => format!("1 {noun}"),
        (_, "vertex") => format!("{n} vertices"),
        (_, "entry") => format!("{n} entries"),
        _ => format!("{n} {noun}s"),
    }
}

/// Evaluates `state`: the reconstruction stack applied to the armature-deformed base mesh.
pub fn evaluate(store: &dyn ObjectStore, state: &State) -> StoreResult<Mesh> {
    let base = store::read_mesh(store, &state.base)?;
    let deformed = deform(store, state, base)?;
    recon::apply_stack(store, &state.recon, deformed, None)
}

/// A result with its lineage: where each vertex comes from and which delineated vertex it
/// descends from, and the delineated (base) mesh.
#[derive(Debug, Clone)]
pub struct Traced {
    /// The result mesh.
    pub result: Mesh,
    /// Per vertex of the result: provenance and origin.
    pub lineage: recon::Lineage,
    /// The delineated mesh.
    pub base: Mesh,
}

impl Traced {
    /// The tension map against the delineated mesh: per vertex of the result the mean edge
    /// ratio of its descended edges (`None` for added vertices), and the statistics.
    pub fn tension(&self) -> (Vec<Option<f64>>, crate::mesh::tension::TensionStats) {
        crate::mesh::tension::tension_by_origin(&self.base, &self.result, &self.lineage.origin)
    }

    /// The result's surface area (mm²) and its reconstructed part. A triangle that does not
    /// descend from a delineated one (its corners' origins are not the three corners of a
    /// triangle of the delineated mesh: an infill's or a remesh's new triangle) counts whole,
    /// even between original vertices; any other has its area split equally among its three
    /// corners, and the parts of the reconstructed (displaced or added) corners count.
    pub fn reconstructed_area(&self) -> (f64, f64) {
        let descent = self.descent();
        let prov = &self.lineage.provenance;
        let p = self.result.positions();
        let (mut total, mut recon) = (0f64, 0f64);
        for (n, &t) in self.result.triangles().iter().enumerate() {
            let area = crate::mesh::triangle_area(t.map(|i| p[i as usize]));
            total += area;
            if descent.descends(n, t) {
                let k = t
                    .iter()
                    .filter(|&&i| prov.get(i as usize) == Some(&recon::Provenance::Reconstructed))
                    .count();
                recon += area * k as f64 / 3.0;
            } else {
                recon += area;
            }
        }
        (total, recon)
    }

    /// The result's new triangles, in order: those that do not descend from a delineated
    /// triangle (an infill's or a remesh's), as [`Traced::reconstructed_area`] counts them whole.
    pub fn new_triangles(&self) -> Vec<u32> {
        let descent = self.descent();
        (0u32..)
            .zip(self.result.triangles())
            .filter(|&(n, &t)| !descent.descends(n as usize, t))
            .map(|(n, _)| n)
            .collect()
    }

    fn descent(&self) -> Descent<'_> {
        let origin = &self.lineage.origin;
        let (base, result) = (self.base.triangles(), self.result.triangles());
        // Most results keep the delineated triangles first, on the same vertices (every step but
        // a remesh): those descend without a look-up, and only what follows them is looked up,
        // in the delineated triangles sorted once, when there is anything to look up.
        let identity = origin.iter().enumerate().all(|(i, &o)| o as usize == i);
        let kept = if identity && result.len() >= base.len() && result[..base.len()] == *base {
            base.len()
        } else {
            0
        };
        let delineated: Vec<[u32; 3]> = if kept < result.len() {
            let mut d: Vec<[u32; 3]> = base.iter().map(|&t| sorted(t)).collect();
            d.sort_unstable();
            d
        } else {
            Vec::new()
        };
        Descent { origin, kept, delineated }
    }
}

/// Which of a result's triangles descend from a delineated triangle ([`Traced::descent`]).
struct Descent<'a> {
    origin: &'a [u32],
    /// The first `kept` result triangles are the delineated ones, on the same vertices.
    kept: usize,
    /// The delineated triangles, corners sorted, sorted (empty when all are kept).
    delineated: Vec<[u32; 3]>,
}

impl Descent<'_> {
    /// Whether result triangle `n`, with corners `t`, descends from a delineated triangle.
    fn descends(&self, n: usize, t: [u32; 3]) -> bool {
        if n < self.kept {
            return true;
        }
        let o = t.map(|i| self.origin.get(i as usize).copied().unwrap_or(recon::NO_ORIGIN));
        o.iter().all(|&v| v != recon::NO_ORIGIN) && self.delineated.binary_search(&sorted(o)).is_ok()
    }
}

fn sorted(t: [u32; 3]) -> [u32; 3] {
    let mut k = t;
    k.sort_unstable();
    k
}

/// Evaluates `state` and traces every vertex of the result back: its provenance and the
/// delineated vertex it descends from.
pub fn evaluate_traced(store: &dyn ObjectStore, state: &State) -> StoreResult<Traced> {
    let base = store::read_mesh(store, &state.base)?;
    let deformed = deform(store, state, base.clone())?;
    let prov: Vec<recon::Provenance> = base
        .positions()
        .iter()
        .zip(deformed.positions())
        .map(|(a, b)| {
            let t = crate::mesh::MOVED_TOLERANCE_MM;
            let d2: f64 = (0..3).map(|k| (f64::from(a[k]) - f64::from(b[k])).powi(2)).sum();
            if d2 > t * t { recon::Provenance::Moved } else { recon::Provenance::Original }
        })
        .collect();
    let mut lineage = recon::Lineage::identity(prov);
    let result = recon::apply_stack(store, &state.recon, deformed, Some(&mut lineage))?;
    Ok(Traced { result, lineage, base })
}

/// Evaluates `state` and says where every vertex of the result comes from; also returns the
/// base mesh.
pub fn evaluate_with_provenance(
    store: &dyn ObjectStore,
    state: &State,
) -> StoreResult<(Mesh, Vec<recon::Provenance>, Mesh)> {
    let t = evaluate_traced(store, state)?;
    Ok((t.result, t.lineage.provenance, t.base))
}

/// Evaluates many states, reading each base mesh and building each weight table once (a
/// history shares them). The results are those of [`evaluate`], bit for bit.
pub struct Evaluator<'a> {
    store: &'a dyn ObjectStore,
    meshes: std::collections::BTreeMap<store::MeshId, Mesh>,
    tables: std::collections::BTreeMap<(store::RigId, store::WeightsId), crate::rig::weights::VertexWeights>,
}

impl<'a> Evaluator<'a> {
    /// An evaluator reading from `store`.
    pub fn new(store: &'a dyn ObjectStore) -> Self {
        Evaluator { store, meshes: Default::default(), tables: Default::default() }
    }

    /// Evaluates `state`.
    pub fn evaluate(&mut self, state: &State) -> StoreResult<Mesh> {
        // A stack that adds or replaces triangles would copy the shared triangle list while the
        // cached base holds it: such a state takes the base (the next state reads it again), so
        // at most one triangle list of the base's size is alive at a time.
        let new_triangles = state.recon.iter().any(|s| !matches!(s.data, recon::ReconData::Displace { .. }));
        let cached = self.meshes.remove(&state.base);
        // The previous base goes before the next one is read.
        self.meshes.clear();
        let base = match cached {
            Some(b) => b,
            None => store::read_mesh(self.store, &state.base)?,
        };
        let base = if new_triangles {
            base
        } else {
            // A clone copies the positions (the deformation overwrites them) and shares the
            // triangles.
            let copy = base.clone();
            self.meshes.insert(state.base, base);
            copy
        };
        let deformed = self.deform(state, base)?;
        recon::apply_stack(self.store, &state.recon, deformed, None)
    }

    /// Applies the state's armature deformation to `base` in place (unchanged without rig,
    /// weights and pose), reusing the weight table of the previous call when rig and weights are
    /// the same.
    pub fn deform(&mut self, state: &State, base: Mesh) -> StoreResult<Mesh> {
        let (Some(r), Some(w), Some(p)) = (state.rig, state.weights, state.pose) else {
            return Ok(base);
        };
        let rig = store::read_rig(self.store, &r)?.rig;
        let pose = store::read_pose(self.store, &p)?;
        if pose.deform.len() != rig.segments.len() {
            return Err(StoreError::Corrupt {
                id: p.0,
                reason: format!("{} deform matrices for {} segments", pose.deform.len(), rig.segments.len()),
            });
        }
        if !self.tables.contains_key(&(r, w)) {
            // The previous table goes before the next one is built.
            self.tables.clear();
            let (weights, _) = store::read_weights(self.store, &w)?;
            weights
                .check(base.vertex_count())
                .map_err(|e| StoreError::Corrupt { id: w.0, reason: e.to_string() })?;
            let vw = crate::rig::weights::VertexWeights::build(&rig, &weights, base.vertex_count());
            drop(weights);
            self.tables.insert((r, w), vw);
        }
        let table = &self.tables[&(r, w)];
        base.update_positions(|pos| {
            crate::rig::skin::deform_in_place(pos, table, &pose.deform, &rig.premat, &rig.postmat)
        })
        .map_err(|e| StoreError::Invalid { id: p.0, reason: e.to_string() })
    }
}

/// Applies the state's armature deformation to its base mesh (unchanged without rig, weights
/// and pose).
pub fn deform(store: &dyn ObjectStore, state: &State, base: Mesh) -> StoreResult<Mesh> {
    Evaluator::new(store).deform(state, base)
}

/// Re-derives the state's recorded pose and deform matrices from its pose channels and rig,
/// and returns a description of the first segment whose stored matrices differ.
pub fn check_resolved(store: &dyn ObjectStore, state: &State) -> StoreResult<Option<String>> {
    let (Some(rig_id), Some(pose_id)) = (state.rig, state.pose) else { return Ok(None) };
    let rig = store::read_rig(store, &rig_id)?.rig;
    let pose = store::read_pose(store, &pose_id)?;
    let again = match crate::rig::pose::resolve(&rig, &pose.channels) {
        Ok(r) => r,
        Err(e) => return Ok(Some(format!("its pose channels do not resolve: {e}"))),
    };
    for (i, s) in rig.segments.iter().enumerate() {
        if pose.pose.get(i) != again.pose.get(i) || pose.deform.get(i) != again.deform.get(i) {
            return Ok(Some(format!(
                "the recorded matrices of segment {:?} differ from its pose channel",
                s.name
            )));
        }
    }
    Ok(None)
}
