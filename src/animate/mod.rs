//! The retroanimation: a history as one glTF 2.0 asset that plays from the delineated fossil to
//! the restoration (`relic animate`, embedded by `relic report`).
//!
//! **Mapping the rig.** relic's deformation of a vertex `v` (mesh local) is
//! `postmat · (a + Σ wᵢ (Dᵢ a − a) / Σ w)` with `a = premat · v`, i.e. the blend of the
//! mesh-space matrices `Mᵢ = postmat · Dᵢ · premat` with normalised weights. glTF skins a vertex
//! with `Σ ŵᵢ · G(jointᵢ) · IBMᵢ`. So each segment of the final rig is a joint whose inverse bind
//! matrix is `IBMᵢ = (postmat · Restᵢ)⁻¹` (constant) and whose global transform at keyframe `k` is
//! `Jᵢₖ = Mᵢₖ · (postmat · Restᵢ)` — at the segment's own commit this is `postmat · Poseᵢ`. A joint
//! node's local TRS is `J_parent⁻¹ · Jᵢ` split into translation, rotation (a quaternion from the
//! rotation matrix: only square roots) and per-axis scale; a segment whose local matrix has shear at
//! some keyframe (non-uniform scale inherited through a rotated child) is made a child of the root
//! instead, and whatever a TRS still cannot express is corrected by a morph target (below).
//!
//! **Reconstruction and exactness.** Everything that skinning does not reproduce — reconstruction
//! steps (sculpts, smoothing, infill, reflections), vertices without weights, an earlier rig or
//! weights that differ from the final ones — becomes *cumulative morph targets*: for keyframe `k`
//! the displacement in bind space that makes the skinned vertex land on `relic export` of commit
//! `k` (`A⁻¹ · pₖ − bind`, with `A` the vertex's blended joint matrix as a viewer computes it from
//! the written values). A target's weight is 0 up to the previous keyframe and 1 from its own on,
//! so it goes 0 → 1 over its step. Vertices already within `1e-6 ×` the largest coordinate get no
//! entry; targets are sparse accessors when that is smaller.
//!
//! **Topology.** The mesh is the final result's topology. A vertex added by a later step sits on
//! the vertex it is anchored to until its step. Triangles that appear later (infill, a new
//! topology) are a second primitive with their own copies of their corners, each triangle
//! collapsed onto its first corner (zero area) until its step, when its morph target opens it.
//! Triangles that a later step removes (specks) are not shown: the mesh is the final one.
//! Triangles whose colour is their own (the provenance map's new triangles, which may lie
//! between original vertices) are in the second primitive too, so their corners show it.
//!
//! The root node turns millimetres (the mesh data) into glTF's metres and Z-up into Y-up:
//! scale 0.001 and −90° about X, so glTF `(x, y, z) = (x, z, −y)/1000`, which Blender's importer
//! maps back to `(x, y, z)/1000`.

// Matrix code reads best with explicit row and column indices.
#![allow(clippy::needless_range_loop)]

pub mod glb;
pub mod play;
pub mod video;

use crate::history::walk;
use crate::mesh::Mesh;
use crate::render::colors::{self, ColorError, ColorSpec};
use crate::rig::math::M4;
use crate::rig::weights::VertexWeights;
use crate::store::{self, CommitId, ObjectStore, State, StoreError};
use gltf_json as json;
use json::validation::{Checked::Valid, USize64};
use rayon::prelude::*;
use thiserror::Error;

/// What to animate and how.
#[derive(Debug, Clone)]
pub struct AnimateOptions {
    /// The first keyframe's commit (default: the first commit of the first-parent history).
    pub from: Option<CommitId>,
    /// Seconds between keyframes.
    pub seconds_per_step: f32,
    /// Vertex colours of the final result (a map of the result alone: tension, provenance or
    /// weights), or none.
    pub color: Option<ColorSpec>,
    /// A preview of at most about this many vertices of the final topology (see [`decimate`]);
    /// `None` writes every vertex.
    pub preview_vertices: Option<usize>,
}

impl Default for AnimateOptions {
    fn default() -> Self {
        AnimateOptions {
            from: None,
            seconds_per_step: 1.0,
            color: Some(ColorSpec::Provenance),
            preview_vertices: None,
        }
    }
}

/// Why a retroanimation cannot be made.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum AnimateError {
    /// The request or the history cannot be animated; the message says why.
    #[error("{0}")]
    Invalid(String),
    /// The video encoder (ffmpeg) could not be run or failed; the message says how.
    #[error("{0}")]
    Encoder(String),
    /// The store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
}

impl From<ColorError> for AnimateError {
    fn from(e: ColorError) -> Self {
        match e {
            ColorError::Store(s) => AnimateError::Store(s),
            other => AnimateError::Invalid(other.to_string()),
        }
    }
}

/// One keyframe: a commit of the history.
#[derive(Debug, Clone, PartialEq)]
pub struct Keyframe {
    /// The commit.
    pub commit: CommitId,
    /// Its time in the animation (seconds).
    pub time: f32,
    /// Its operation kind.
    pub kind: String,
    /// Its message.
    pub message: String,
}

/// What the asset holds.
#[derive(Debug, Clone, PartialEq)]
pub struct AnimateSummary {
    /// The keyframes, oldest first.
    pub keyframes: Vec<Keyframe>,
    /// Joints (segments of the final rig); 0 when the final state has no armature.
    pub joints: usize,
    /// Segments placed under the root because their local matrix has shear at some keyframe.
    pub flat_segments: Vec<String>,
    /// Morph target names, in order.
    pub morph_targets: Vec<String>,
    /// Vertices of the final result.
    pub vertices: usize,
    /// Triangles of the final result.
    pub triangles: usize,
    /// Triangles that appear after the first keyframe (the second primitive).
    pub late_triangles: usize,
    /// JOINTS_n/WEIGHTS_n sets per vertex.
    pub influence_sets: usize,
    /// For a preview: the vertices of the final topology it keeps (`vertices` is the full count).
    pub preview_vertices: Option<usize>,
}

/// A built retroanimation: the glTF document and its binary buffer.
#[derive(Debug, Clone)]
pub struct Retroanimation {
    /// The document; its one buffer is `bin`.
    pub root: json::Root,
    /// The binary buffer.
    pub bin: Vec<u8>,
    /// What it holds.
    pub summary: AnimateSummary,
    /// The written values, to play it without a viewer (the frames of `--frames`).
    pub playback: play::Playback,
}

impl Retroanimation {
    /// The GLB file.
    pub fn to_glb(&self) -> Result<Vec<u8>, AnimateError> {
        let text = self.root.to_vec().map_err(|e| AnimateError::Invalid(format!("glTF JSON: {e}")))?;
        Ok(glb::glb(&text, &self.bin))
    }

    /// A self-contained `.gltf` file (the buffer as a base64 `data:` URI).
    pub fn to_gltf(&self) -> Result<Vec<u8>, AnimateError> {
        let mut root = self.root.clone();
        if let Some(b) = root.buffers.first_mut() {
            b.uri = Some(format!("data:application/octet-stream;base64,{}", glb::base64(&self.bin)));
        }
        root.to_vec_pretty().map_err(|e| AnimateError::Invalid(format!("glTF JSON: {e}")))
    }
}

/// Builds the retroanimation of `rev` and returns the GLB bytes (for `relic report`).
pub fn build_glb(
    store: &dyn ObjectStore,
    rev: CommitId,
    opts: &AnimateOptions,
) -> Result<Vec<u8>, AnimateError> {
    build(store, rev, opts)?.to_glb()
}

// ---------------------------------------------------------------------------------------------
// f64 affine algebra (column-major 4×4, as the rig's matrices)

type D4 = [[f64; 4]; 4];

const ID4: D4 = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];

fn d4(m: &M4) -> D4 {
    m.map(|c| c.map(f64::from))
}

fn mul(a: &D4, b: &D4) -> D4 {
    let mut r = [[0.0; 4]; 4];
    for c in 0..4 {
        for row in 0..4 {
            r[c][row] = (0..4).map(|k| a[k][row] * b[c][k]).sum();
        }
    }
    r
}

fn det3(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[2][1] * m[1][2]) - m[1][0] * (m[0][1] * m[2][2] - m[2][1] * m[0][2])
        + m[2][0] * (m[0][1] * m[1][2] - m[1][1] * m[0][2])
}

fn inv3(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let d = det3(m);
    if d == 0.0 || !d.is_finite() {
        return None;
    }
    // Column-major: m[c][r]. Inverse = adjugate / det.
    let a = |c: usize, r: usize| m[c][r];
    let mut inv = [[0.0; 3]; 3];
    for c in 0..3 {
        for r in 0..3 {
            // inv[c][r] = cofactor(r, c) / d  (transpose of the cofactor matrix)
            let (c1, c2) = ((r + 1) % 3, (r + 2) % 3);
            let (r1, r2) = ((c + 1) % 3, (c + 2) % 3);
            inv[c][r] = (a(c1, r1) * a(c2, r2) - a(c2, r1) * a(c1, r2)) / d;
        }
    }
    Some(inv)
}

fn inv_affine(m: &D4) -> Option<D4> {
    let l = [[m[0][0], m[0][1], m[0][2]], [m[1][0], m[1][1], m[1][2]], [m[2][0], m[2][1], m[2][2]]];
    let i = inv3(&l)?;
    let t = [m[3][0], m[3][1], m[3][2]];
    let mut r = ID4;
    for c in 0..3 {
        r[c][..3].copy_from_slice(&i[c]);
    }
    for row in 0..3 {
        r[3][row] = -(i[0][row] * t[0] + i[1][row] * t[1] + i[2][row] * t[2]);
    }
    Some(r)
}

/// A node's local transform as glTF stores it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Trs {
    t: [f32; 3],
    /// x, y, z, w.
    q: [f32; 4],
    s: [f32; 3],
}

impl Trs {
    fn matrix(&self) -> D4 {
        trs_matrix(self.t.map(f64::from), self.q.map(f64::from), self.s.map(f64::from))
    }
}

/// The matrix of translation `t`, unit quaternion `q` (x, y, z, w) and per-axis scale `s`, as
/// glTF composes a node's transform.
pub(crate) fn trs_matrix(t: [f64; 3], q: [f64; 4], s: [f64; 3]) -> D4 {
    let [x, y, z, w] = q;
    let r = [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w)],
        [2.0 * (x * y - z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + x * w)],
        [2.0 * (x * z + y * w), 2.0 * (y * z - x * w), 1.0 - 2.0 * (x * x + y * y)],
    ];
    let mut m = ID4;
    for c in 0..3 {
        for row in 0..3 {
            m[c][row] = r[c][row] * s[c];
        }
        m[3][c] = t[c];
    }
    m
}

/// Splits an affine matrix into translation, rotation and per-axis scale; returns the TRS (as
/// `f32`) and the largest deviation of its matrix from `m`, relative to `m`'s size.
fn decompose(m: &D4) -> (Trs, f64) {
    let mut cols = [[m[0][0], m[0][1], m[0][2]], [m[1][0], m[1][1], m[1][2]], [m[2][0], m[2][1], m[2][2]]];
    let mut s = cols.map(|c| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt());
    if det3(&cols) < 0.0 {
        s[0] = -s[0];
    }
    for c in 0..3 {
        if s[c] != 0.0 {
            cols[c] = cols[c].map(|v| v / s[c]);
        }
    }
    // Shepperd's method on the (near) rotation matrix; r(row, col).
    let r = |row: usize, col: usize| cols[col][row];
    let trace = r(0, 0) + r(1, 1) + r(2, 2);
    let q = if trace > 0.0 {
        let k = (trace + 1.0).sqrt() * 2.0;
        [(r(2, 1) - r(1, 2)) / k, (r(0, 2) - r(2, 0)) / k, (r(1, 0) - r(0, 1)) / k, 0.25 * k]
    } else if r(0, 0) > r(1, 1) && r(0, 0) > r(2, 2) {
        let k = (1.0 + r(0, 0) - r(1, 1) - r(2, 2)).sqrt() * 2.0;
        [0.25 * k, (r(0, 1) + r(1, 0)) / k, (r(0, 2) + r(2, 0)) / k, (r(2, 1) - r(1, 2)) / k]
    } else if r(1, 1) > r(2, 2) {
        let k = (1.0 + r(1, 1) - r(0, 0) - r(2, 2)).sqrt() * 2.0;
        [(r(0, 1) + r(1, 0)) / k, 0.25 * k, (r(1, 2) + r(2, 1)) / k, (r(0, 2) - r(2, 0)) / k]
    } else {
        let k = (1.0 + r(2, 2) - r(0, 0) - r(1, 1)).sqrt() * 2.0;
        [(r(0, 2) + r(2, 0)) / k, (r(1, 2) + r(2, 1)) / k, 0.25 * k, (r(1, 0) - r(0, 1)) / k]
    };
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let q = if n > 0.0 && n.is_finite() { q.map(|v| v / n) } else { [0.0, 0.0, 0.0, 1.0] };
    let trs = Trs {
        t: [m[3][0] as f32, m[3][1] as f32, m[3][2] as f32],
        q: q.map(|v| v as f32),
        s: s.map(|v| v as f32),
    };
    let back = trs.matrix();
    let size =
        (0..3).flat_map(|c| (0..3).map(move |r| (c, r))).map(|(c, r)| m[c][r].abs()).fold(1e-30, f64::max);
    let err = (0..3)
        .flat_map(|c| (0..3).map(move |r| (c, r)))
        .map(|(c, r)| (back[c][r] - m[c][r]).abs())
        .fold(0.0, f64::max);
    (trs, err / size)
}

// ---------------------------------------------------------------------------------------------
// Lineage: which vertex of an earlier result each final vertex is

const NONE: u32 = u32::MAX;

/// For every final vertex: its vertex in an earlier result (or `NONE`), and whether it already
/// existed there (false for a vertex anchored to it by a later step).
#[derive(Debug, Clone)]
struct Lineage {
    src: Vec<u32>,
    exists: Vec<bool>,
}

fn step_back(
    store: &dyn ObjectStore,
    step: &crate::ops::recon::ReconStep,
    cur: &mut Lineage,
) -> Result<(), AnimateError> {
    use crate::ops::recon::ReconData;
    let ReconData::Remesh { vertex_count, runs, anchors_count, anchors, .. } = &step.data else {
        return Ok(());
    };
    let m = *vertex_count as usize;
    let mut map = vec![(NONE, false); m];
    for &[dst, src, len] in runs {
        for i in 0..len {
            if let Some(e) = map.get_mut((dst + i) as usize) {
                *e = (src + i, true);
            }
        }
    }
    let anc = store::read_elements(store, anchors, store::ChunkKind::Anchors, *anchors_count, |e| {
        let u = |k: usize| u32::from_le_bytes([e[k], e[k + 1], e[k + 2], e[k + 3]]);
        let f = |k: usize| f32::from_le_bytes([e[k], e[k + 1], e[k + 2], e[k + 3]]);
        (u(0), u(4), [f(8), f(12), f(16)])
    })?;
    for (dst, src, d) in anc {
        if let Some(e) = map.get_mut(dst as usize) {
            *e = (src, src != NONE && d == [0.0; 3]);
        }
    }
    for (s, x) in cur.src.iter_mut().zip(cur.exists.iter_mut()) {
        if *s != NONE {
            let (ns, ne) = map.get(*s as usize).copied().unwrap_or((NONE, false));
            *s = ns;
            *x = *x && ne;
        }
    }
    Ok(())
}

/// Maps the vertices of a later result back through `stack[from..]` (newest step first):
/// `None` when no step renumbers them.
fn back_map(
    store: &dyn ObjectStore,
    stack: &[crate::ops::recon::ReconStep],
    from: usize,
    count: usize,
) -> Result<Option<Vec<(u32, bool)>>, AnimateError> {
    use crate::ops::recon::ReconData;
    if !stack[from..].iter().any(|s| matches!(s.data, ReconData::Remesh { .. })) {
        return Ok(None);
    }
    let mut cur = Lineage { src: (0..count as u32).collect(), exists: vec![true; count] };
    for step in stack[from..].iter().rev() {
        step_back(store, step, &mut cur)?;
    }
    Ok(Some(cur.src.into_iter().zip(cur.exists).collect()))
}

/// `map ∘ cur`: where the vertices `cur` names came from one step further back.
fn compose(
    map: &Option<Vec<(u32, bool)>>,
    cur: &std::sync::Arc<Vec<(u32, bool)>>,
) -> std::sync::Arc<Vec<(u32, bool)>> {
    match map {
        None => cur.clone(),
        Some(m) => std::sync::Arc::new(
            cur.iter()
                .map(|&(s, e)| match m.get(s as usize) {
                    Some(&(ns, ne)) if s != NONE => (ns, e && ne),
                    _ => (NONE, false),
                })
                .collect(),
        ),
    }
}

/// The triangles of the first primitive: those there from the first keyframe to the last,
/// sharing the final vertices, except those with a colour of their own (`coloured`).
fn early_tracks(tracks: &[Track], nk: usize, coloured: &dyn Fn(&Track) -> Option<u32>) -> Vec<[u32; 3]> {
    tracks
        .iter()
        .filter(|t| t.b == 0 && t.d == nk - 1 && coloured(t).is_none())
        .map(|t| t.corners.last().expect("corners").1)
        .collect()
}

fn sorted(mut t: [u32; 3]) -> [u32; 3] {
    t.sort_unstable();
    t
}

/// A morph target: its keyframe and its `(glTF vertex, displacement)` entries.
type MorphTarget = (usize, Vec<(u32, [f32; 3])>);

/// A triangle over the keyframes `b..=d`, with its corners (indices into each keyframe's result)
/// from each keyframe at which they are renumbered.
struct Track {
    b: usize,
    d: usize,
    corners: Vec<(usize, [u32; 3])>,
}

impl Track {
    fn at(&self, k: usize) -> [u32; 3] {
        self.corners.iter().rev().find(|c| c.0 <= k).unwrap_or(&self.corners[0]).1
    }
}

// ---------------------------------------------------------------------------------------------
// The binary buffer

struct Bin {
    data: Vec<u8>,
    views: Vec<json::buffer::View>,
    accessors: Vec<json::Accessor>,
}

fn bytes_f32(v: impl IntoIterator<Item = f32>) -> Vec<u8> {
    v.into_iter().flat_map(f32::to_le_bytes).collect()
}

fn minmax(values: &[f32], n: usize) -> (serde_json::Value, serde_json::Value) {
    let mut lo = vec![f32::INFINITY; n];
    let mut hi = vec![f32::NEG_INFINITY; n];
    for c in values.chunks(n) {
        for k in 0..n {
            lo[k] = lo[k].min(c[k]);
            hi[k] = hi[k].max(c[k]);
        }
    }
    if values.is_empty() {
        lo.fill(0.0);
        hi.fill(0.0);
    }
    (serde_json::json!(lo), serde_json::json!(hi))
}

impl Bin {
    fn view(
        &mut self,
        bytes: &[u8],
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::buffer::View> {
        while self.data.len() % 4 != 0 {
            self.data.push(0);
        }
        let offset = self.data.len();
        self.data.extend_from_slice(bytes);
        self.views.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: target.map(Valid),
            extensions: None,
            extras: Default::default(),
        });
        json::Index::new(self.views.len() as u32 - 1)
    }

    #[allow(clippy::too_many_arguments)]
    fn accessor(
        &mut self,
        view: Option<json::Index<json::buffer::View>>,
        count: usize,
        component: json::accessor::ComponentType,
        type_: json::accessor::Type,
        normalized: bool,
        bounds: Option<(serde_json::Value, serde_json::Value)>,
        sparse: Option<json::accessor::sparse::Sparse>,
    ) -> json::Index<json::Accessor> {
        let (min, max) = match bounds {
            Some((a, b)) => (Some(a), Some(b)),
            None => (None, None),
        };
        self.accessors.push(json::Accessor {
            buffer_view: view,
            byte_offset: None,
            count: USize64::from(count),
            component_type: Valid(json::accessor::GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(type_),
            min,
            max,
            name: None,
            normalized,
            sparse,
        });
        json::Index::new(self.accessors.len() as u32 - 1)
    }

    fn floats(
        &mut self,
        v: &[f32],
        type_: json::accessor::Type,
        n: usize,
        bounds: bool,
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::Accessor> {
        let view = self.view(&bytes_f32(v.iter().copied()), target);
        let b = bounds.then(|| minmax(v, n));
        self.accessor(Some(view), v.len() / n, json::accessor::ComponentType::F32, type_, false, b, None)
    }

    /// A VEC3 morph-target accessor of `count` elements: sparse when that is smaller.
    fn displacement(&mut self, count: usize, entries: &[(u32, [f32; 3])]) -> json::Index<json::Accessor> {
        let mut dense_vals: Vec<f32> = Vec::new();
        let entries: Vec<(u32, [f32; 3])> =
            if entries.is_empty() { vec![(0, [0.0; 3])] } else { entries.to_vec() };
        let flat: Vec<f32> = entries.iter().flat_map(|e| e.1).collect();
        // Elements without an entry are zero.
        let (mut lo, mut hi) = if entries.len() < count {
            ([0f32; 3], [0f32; 3])
        } else {
            ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3])
        };
        for e in &entries {
            for k in 0..3 {
                lo[k] = lo[k].min(e.1[k]);
                hi[k] = hi[k].max(e.1[k]);
            }
        }
        let bounds = Some((serde_json::json!(lo), serde_json::json!(hi)));
        if entries.len() * 16 < count * 12 {
            let idx: Vec<u8> = entries.iter().flat_map(|e| e.0.to_le_bytes()).collect();
            let iv = self.view(&idx, None);
            let vv = self.view(&bytes_f32(flat), None);
            let sparse = json::accessor::sparse::Sparse {
                count: USize64::from(entries.len()),
                indices: json::accessor::sparse::Indices {
                    buffer_view: iv,
                    byte_offset: USize64(0),
                    component_type: Valid(json::accessor::IndexComponentType(
                        json::accessor::ComponentType::U32,
                    )),
                    extensions: None,
                    extras: Default::default(),
                },
                values: json::accessor::sparse::Values {
                    buffer_view: vv,
                    byte_offset: USize64(0),
                    extensions: None,
                    extras: Default::default(),
                },
                extensions: None,
                extras: Default::default(),
            };
            return self.accessor(
                None,
                count,
                json::accessor::ComponentType::F32,
                json::accessor::Type::Vec3,
                false,
                bounds,
                Some(sparse),
            );
        }
        dense_vals.resize(count * 3, 0.0);
        for (v, d) in &entries {
            dense_vals[*v as usize * 3..*v as usize * 3 + 3].copy_from_slice(d);
        }
        let view = self.view(&bytes_f32(dense_vals), Some(json::buffer::Target::ArrayBuffer));
        self.accessor(
            Some(view),
            count,
            json::accessor::ComponentType::F32,
            json::accessor::Type::Vec3,
            false,
            bounds,
            None,
        )
    }
}

fn raw(v: serde_json::Value) -> json::Extras {
    serde_json::value::to_raw_value(&v).ok()
}

// ---------------------------------------------------------------------------------------------
// Building

struct Key {
    id: CommitId,
    commit: crate::store::Commit,
    state: State,
}

/// The deformation a keyframe applies, per final segment, in mesh space.
fn key_matrices(
    store: &dyn ObjectStore,
    state: &State,
    final_rig: &crate::rig::Rig,
) -> Result<Vec<D4>, AnimateError> {
    let n = final_rig.segments.len();
    let (Some(r), Some(_), Some(p)) = (state.rig, state.weights, state.pose) else {
        return Ok(vec![ID4; n]);
    };
    let rig = store::read_rig(store, &r)?.rig;
    let pose = store::read_pose(store, &p)?;
    if pose.deform.len() != rig.segments.len() {
        return Err(StoreError::Corrupt { id: p.0, reason: "pose and rig disagree".into() }.into());
    }
    let (pre, post) = (d4(&rig.premat), d4(&rig.postmat));
    let mut out: Vec<Option<D4>> = vec![None; n];
    for (i, s) in final_rig.segments.iter().enumerate() {
        if let Some(j) = rig.index_of(&s.name) {
            out[i] = Some(mul(&post, &mul(&d4(&pose.deform[j]), &pre)));
        }
    }
    // Segments not yet in this keyframe's rig move with their nearest ancestor that is.
    let mut res = vec![ID4; n];
    for i in 0..n {
        res[i] = match out[i] {
            Some(m) => m,
            None => final_rig.parent_of(i).map_or(ID4, |p| res[p]),
        };
        out[i] = Some(res[i]);
    }
    Ok(res)
}

/// Vertex clustering for a preview: a grid over the positions whose cell size is adjusted until
/// at most about `max` cells are occupied; each vertex's representative is the first vertex in
/// its cell (so the representatives keep their index order). Returns each vertex's
/// representative.
pub fn decimate(positions: &[[f32; 3]], max: usize) -> Vec<u32> {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in positions {
        for c in 0..3 {
            lo[c] = lo[c].min(f64::from(p[c]));
            hi[c] = hi[c].max(f64::from(p[c]));
        }
    }
    let diag = (0..3).map(|c| (hi[c] - lo[c]).max(0.0).powi(2)).sum::<f64>().sqrt().max(1e-9);
    let max = max.max(1);
    let cluster = |cell: f64| -> (Vec<u32>, usize) {
        let mut first: rustc_hash::FxHashMap<[i64; 3], u32> = Default::default();
        let rep = positions
            .iter()
            .enumerate()
            .map(|(i, p)| {
                let key: [i64; 3] =
                    std::array::from_fn(|c| ((f64::from(p[c]) - lo[c]) / cell).floor() as i64);
                *first.entry(key).or_insert(i as u32)
            })
            .collect();
        (rep, first.len())
    };
    // The smallest cell (of a bisection between one with too many cells and one with few
    // enough) that leaves at most `max` cells occupied.
    let (mut small, mut big) = (0.0f64, diag / (max as f64).sqrt());
    let mut best = cluster(big);
    while best.1 > max {
        small = big;
        big *= 2.0;
        best = cluster(big);
    }
    for _ in 0..8 {
        let mid = (small + big) / 2.0;
        let c = cluster(mid);
        if c.1 <= max {
            big = mid;
            best = c;
        } else {
            small = mid;
        }
    }
    best.0
}

/// Whether the op adds a reconstruction step (its morph target is the step itself; any other
/// step's target corrects what skinning alone does not reproduce).
fn is_recon(op: &crate::ops::Operation) -> bool {
    use crate::ops::Operation as O;
    matches!(op, O::CommitMesh(_) | O::FillHoles(_) | O::Smooth(_) | O::RemoveIslands(_) | O::Reflect(_))
}

/// Builds the retroanimation of the first-parent history ending at `rev`.
pub fn build(
    store: &dyn ObjectStore,
    rev: CommitId,
    opts: &AnimateOptions,
) -> Result<Retroanimation, AnimateError> {
    let sps = opts.seconds_per_step;
    if !(sps.is_finite() && sps > 0.0) {
        return Err(AnimateError::Invalid(format!(
            "--seconds-per-step {sps}: give a positive number of seconds"
        )));
    }
    let mut chain = walk::first_parents(store, rev)?;
    chain.reverse();
    let start = match opts.from {
        None => 0,
        Some(f) => chain.iter().position(|(id, _)| *id == f).ok_or_else(|| {
            AnimateError::Invalid(format!(
                "--from {}: not on the first-parent history of {}",
                f.0.short(12),
                rev.0.short(12)
            ))
        })?,
    };
    let mut keys = Vec::new();
    for (id, commit) in chain.into_iter().skip(start) {
        let state = store::read_state(store, &commit.state)?;
        keys.push(Key { id, commit, state });
    }
    let nk = keys.len();
    let last = &keys[nk - 1].state;

    // The final result, its colours and its rig.
    let traced = crate::ops::evaluate_traced(store, last)?;
    // The colour per final vertex, then one per triangle that shows a colour of its own (the
    // provenance map's new triangles, which may lie between original vertices): such triangles
    // get corners of their own below, coloured `colors[nf + j]` for the `j`-th of `faces`.
    let (colors, faces) = match &opts.color {
        Some(spec) => {
            let c = colors::result_colors(store, last, &traced, spec)?;
            let mut v = c.colors;
            v.extend(c.faces.iter().map(|f| f.1));
            (Some(v), c.faces)
        }
        None => (None, Vec::new()),
    };
    let (fin, base) = (traced.result, traced.base);
    let nf = fin.vertex_count();
    let skin_rig = match (last.rig, last.weights, last.pose) {
        (Some(r), Some(_), Some(_)) => Some(store::read_rig(store, &r)?.rig),
        _ => None,
    };

    // Every keyframe's result (shared between keyframes with the same state).
    let mut ev = crate::ops::Evaluator::new(store);
    let mut results: Vec<std::sync::Arc<Mesh>> = Vec::with_capacity(nk);
    for k in 0..nk {
        if k > 0 && keys[k].state == keys[k - 1].state {
            let prev = results[k - 1].clone();
            results.push(prev);
        } else {
            results.push(std::sync::Arc::new(ev.evaluate(&keys[k].state)?));
        }
    }

    // How each keyframe's vertices descend from the previous keyframe's (and keyframe 0's from
    // the delineated mesh): `None` where the indexing is the same.
    let mut back: Vec<Option<Vec<(u32, bool)>>> = Vec::with_capacity(nk);
    back.push(back_map(store, &keys[0].state.recon, 0, results[0].vertex_count())?);
    for k in 1..nk {
        let (prev, cur) = (&keys[k - 1].state, &keys[k].state);
        let l = prev.recon.len();
        if prev.base == cur.base && l <= cur.recon.len() && cur.recon[..l] == prev.recon[..] {
            back.push(back_map(store, &cur.recon, l, results[k].vertex_count())?);
        } else if results[k].vertex_count() == results[k - 1].vertex_count() {
            back.push(None);
        } else {
            return Err(AnimateError::Invalid(format!(
                "commit {} ({}) changes the reconstruction stack of its parent in a way that \
                 leaves {} vertices where there were {}: relic animate cannot relate their vertices",
                keys[k].id.0.short(12),
                keys[k].commit.op.kind(),
                results[k].vertex_count(),
                results[k - 1].vertex_count()
            )));
        }
    }
    let unchanged: Vec<bool> = (0..nk)
        .map(|k| k > 0 && back[k].is_none() && std::sync::Arc::ptr_eq(&results[k], &results[k - 1]))
        .collect();
    // Every final vertex at every keyframe, and in the delineated mesh.
    let mut fsrc: Vec<std::sync::Arc<Vec<(u32, bool)>>> =
        (0..nk).map(|_| std::sync::Arc::new(Vec::new())).collect();
    fsrc[nk - 1] = std::sync::Arc::new((0..nf as u32).map(|f| (f, true)).collect());
    for k in (1..nk).rev() {
        fsrc[k - 1] = compose(&back[k], &fsrc[k]);
    }
    let fbase = compose(&back[0], &fsrc[0]);
    let trace_back = |mut v: u32, from: usize, to: Option<usize>| -> (u32, bool) {
        let mut exists = true;
        let stop = to.map_or(0, |t| t + 1);
        let mut k = from;
        loop {
            if k < stop || v == NONE {
                return (v, exists);
            }
            if let Some(m) = &back[k] {
                let (s, e) = m.get(v as usize).copied().unwrap_or((NONE, false));
                v = s;
                exists &= e;
            }
            if k == 0 {
                return (v, exists);
            }
            k -= 1;
        }
    };

    // Triangle tracks: a triangle from the keyframe it appears at to the last one it is in.
    let mut tracks: Vec<Track> =
        results[0].triangles().iter().map(|&t| Track { b: 0, d: nk - 1, corners: vec![(0, t)] }).collect();
    let mut live: Vec<usize> = (0..tracks.len()).collect();
    for k in 1..nk {
        if back[k].is_none() && results[k].triangles() == results[k - 1].triangles() {
            continue;
        }
        let fwd: Option<Vec<u32>> = back[k].as_ref().map(|m| {
            let mut f = vec![NONE; results[k - 1].vertex_count()];
            for (v, &(s, e)) in m.iter().enumerate() {
                if e && s != NONE && (s as usize) < f.len() {
                    f[s as usize] = v as u32;
                }
            }
            f
        });
        let tk = results[k].triangles();
        let mut index: rustc_hash::FxHashMap<[u32; 3], u32> = Default::default();
        index.reserve(tk.len());
        for (i, t) in tk.iter().enumerate() {
            index.entry(sorted(*t)).or_insert(i as u32);
        }
        let mut claimed = vec![false; tk.len()];
        let mut still = Vec::with_capacity(live.len());
        for &ti in &live {
            let c = tracks[ti].corners.last().expect("a track has corners").1;
            let m = match &fwd {
                Some(f) => c.map(|v| f[v as usize]),
                None => c,
            };
            let hit = (!m.contains(&NONE)).then(|| index.get(&sorted(m)).copied()).flatten();
            match hit {
                Some(i) if !claimed[i as usize] => {
                    claimed[i as usize] = true;
                    let t = tk[i as usize];
                    if t != c {
                        tracks[ti].corners.push((k, t));
                    }
                    still.push(ti);
                }
                _ => tracks[ti].d = k - 1,
            }
        }
        for (i, t) in tk.iter().enumerate() {
            if !claimed[i] {
                tracks.push(Track { b: k, d: nk - 1, corners: vec![(k, *t)] });
                still.push(tracks.len() - 1);
            }
        }
        live = still;
    }
    let own_colour: rustc_hash::FxHashMap<[u32; 3], u32> = faces
        .iter()
        .enumerate()
        .filter_map(|(j, &(t, _))| fin.triangles().get(t as usize).map(|&c| (sorted(c), (nf + j) as u32)))
        .collect();
    let coloured_face = |t: &Track| -> Option<u32> {
        (t.d == nk - 1).then(|| own_colour.get(&sorted(t.at(nk - 1))).copied()).flatten()
    };
    let early: Vec<[u32; 3]> = early_tracks(&tracks, nk, &coloured_face);
    let late: Vec<&Track> =
        tracks.iter().filter(|t| !(t.b == 0 && t.d == nk - 1) || coloured_face(t).is_some()).collect();

    // The glTF vertices: the final ones, then three per other track (its corners, collapsed onto
    // its first corner outside its keyframes).
    let ng = nf + 3 * late.len();
    let position_at = |k: usize, g: usize| -> [f64; 3] {
        let p = if g < nf {
            let (s, _) = fsrc[k][g];
            if s == NONE { fin.positions()[g] } else { results[k].positions()[s as usize] }
        } else {
            let (t, c) = (late[(g - nf) / 3], (g - nf) % 3);
            if k < t.b {
                let v0 = t.at(t.b)[0];
                match trace_back(v0, t.b, Some(k)) {
                    (s, _) if s != NONE => results[k].positions()[s as usize],
                    _ => results[t.b].positions()[v0 as usize],
                }
            } else if k > t.d {
                results[t.d].positions()[t.at(t.d)[0] as usize]
            } else {
                results[k].positions()[t.at(k)[c] as usize]
            }
        };
        p.map(f64::from)
    };
    // The delineated-mesh vertex whose weights each glTF vertex takes (a track's corners take
    // their first corner's, so that a collapsed triangle stays collapsed under every pose), and
    // whether it is that vertex unmoved by reconstruction (then it binds at its position).
    let gbase: Vec<(u32, bool)> = (0..ng)
        .map(|g| {
            if g < nf {
                fbase[g]
            } else {
                let t = late[(g - nf) / 3];
                (trace_back(t.at(t.b)[0], t.b, None).0, false)
            }
        })
        .collect();
    let gcolor: Vec<Option<u32>> = (0..ng)
        .map(|g| {
            if g < nf {
                Some(g as u32)
            } else {
                let t = late[(g - nf) / 3];
                coloured_face(t).or_else(|| (t.d == nk - 1).then(|| t.at(nk - 1)[(g - nf) % 3]))
            }
        })
        .collect();
    let tris = fin.triangles();

    // Skin weights (normalised, at most 4 per set) from the final weights via the base vertex.
    let mut influences: Vec<Vec<(u32, f32)>> = vec![Vec::new(); ng];
    if let Some(rig) = &skin_rig {
        let wid = last.weights.expect("a skinned state has weights");
        let (w, _) = store::read_weights(store, &wid)?;
        let vw = VertexWeights::build(rig, &w, base.vertex_count());
        influences.par_iter_mut().enumerate().for_each(|(g, inf)| {
            // A late triangle's corners move with its first corner, so that it stays collapsed
            // (zero area) under every pose until its step opens it.
            let b = gbase[g].0;
            if b != NONE {
                let r = vw.start[b as usize] as usize..vw.start[b as usize + 1] as usize;
                let sum: f64 = vw.weight[r.clone()].iter().map(|&x| f64::from(x)).sum();
                if sum > f64::from(crate::rig::skin::WEIGHT_THRESHOLD) {
                    let mut e: Vec<(u32, f32)> =
                        r.map(|k| (vw.segment[k], (f64::from(vw.weight[k]) / sum) as f32)).collect();
                    e.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
                    let rest: f32 = e[1..].iter().map(|x| x.1).sum();
                    e[0].1 = 1.0 - rest;
                    *inf = e;
                }
            }
            if inf.is_empty() {
                inf.push((0, 1.0));
            }
        });
    } else {
        influences.iter_mut().for_each(|i| i.push((0, 1.0)));
    }
    let sets = influences.iter().map(|i| i.len().div_ceil(4)).max().unwrap_or(1).max(1);

    // Joints: hierarchy decision, TRS per keyframe, the matrices a viewer composes.
    let nj = skin_rig.as_ref().map_or(0, |r| r.segments.len());
    let mut flat = vec![false; nj];
    let mut ibm_f32: Vec<[f32; 16]> = Vec::new();
    let mut trs: Vec<Vec<Trs>> = vec![Vec::with_capacity(nk); nj]; // [joint][key]
    let mut jm: Vec<Vec<D4>> = vec![Vec::with_capacity(nj); nk]; // [key][joint], mesh space
    if let Some(rig) = &skin_rig {
        let post = d4(&rig.postmat);
        let mut bind = Vec::with_capacity(nj);
        for i in 0..nj {
            let b = mul(&post, &d4(&rig.rest[i].arm_mat));
            let ibm = inv_affine(&b).ok_or_else(|| {
                AnimateError::Invalid(format!(
                    "segment {:?} has a singular rest matrix",
                    rig.segments[i].name
                ))
            })?;
            let mut flat16 = [0f32; 16];
            for c in 0..4 {
                for r in 0..4 {
                    flat16[c * 4 + r] = ibm[c][r] as f32;
                }
            }
            flat16[3] = 0.0;
            flat16[7] = 0.0;
            flat16[11] = 0.0;
            flat16[15] = 1.0;
            ibm_f32.push(flat16);
            let ibm_w: D4 = std::array::from_fn(|c| std::array::from_fn(|r| f64::from(flat16[c * 4 + r])));
            bind.push(inv_affine(&ibm_w).unwrap_or(b));
        }
        let mats: Vec<Vec<D4>> =
            keys.iter().map(|k| key_matrices(store, &k.state, rig)).collect::<Result<_, _>>()?;
        let global = |k: usize, i: usize| mul(&mats[k][i], &bind[i]);
        for i in 0..nj {
            if let Some(p) = rig.parent_of(i) {
                for k in 0..nk {
                    let Some(ip) = inv_affine(&global(k, p)) else {
                        flat[i] = true;
                        break;
                    };
                    if decompose(&mul(&ip, &global(k, i))).1 > 1e-6 {
                        flat[i] = true;
                        break;
                    }
                }
            } else {
                flat[i] = true;
            }
        }
        for k in 0..nk {
            let mut written: Vec<D4> = Vec::with_capacity(nj);
            for i in 0..nj {
                let target = global(k, i);
                let local = match (flat[i], rig.parent_of(i)) {
                    (false, Some(p)) => mul(&inv_affine(&written[p]).unwrap_or(ID4), &target),
                    _ => target,
                };
                let (mut t, _) = decompose(&local);
                if let Some(prev) = trs[i].last() {
                    let dot: f32 = (0..4).map(|c| t.q[c] * prev.q[c]).sum();
                    if dot < 0.0 {
                        t.q = t.q.map(|v| -v);
                    }
                }
                let m = t.matrix();
                let g = match (flat[i], rig.parent_of(i)) {
                    (false, Some(p)) => mul(&written[p], &m),
                    _ => m,
                };
                trs[i].push(t);
                written.push(g);
            }
            jm[k] = (0..nj)
                .map(|i| {
                    let ibm: D4 =
                        std::array::from_fn(|c| std::array::from_fn(|r| f64::from(ibm_f32[i][c * 4 + r])));
                    mul(&written[i], &ibm)
                })
                .collect();
        }
    } else {
        for m in jm.iter_mut() {
            m.push(ID4);
        }
    }

    // Blended joint matrix of vertex g at keyframe k (3×4, column-major).
    let blend = |k: usize, g: usize| -> [[f64; 3]; 4] {
        let mut a = [[0.0; 3]; 4];
        for &(j, w) in &influences[g] {
            let m = &jm[k][j as usize];
            let w = f64::from(w);
            for c in 0..4 {
                for r in 0..3 {
                    a[c][r] += w * m[c][r];
                }
            }
        }
        a
    };
    let apply = |a: &[[f64; 3]; 4], x: [f64; 3]| -> [f64; 3] {
        std::array::from_fn(|r| a[0][r] * x[0] + a[1][r] * x[1] + a[2][r] * x[2] + a[3][r])
    };
    let pull_back = |a: &[[f64; 3]; 4], p: [f64; 3]| -> Option<[f64; 3]> {
        let l = [a[0], a[1], a[2]];
        let i = inv3(&l)?;
        let d = [p[0] - a[3][0], p[1] - a[3][1], p[2] - a[3][2]];
        Some(std::array::from_fn(|r| i[0][r] * d[0] + i[1][r] * d[1] + i[2][r] * d[2]))
    };

    // Bind positions.
    let basep = base.positions();
    let bindp: Vec<[f32; 3]> = (0..ng)
        .into_par_iter()
        .map(|g| {
            if let (b, true) = gbase[g] {
                if b != NONE {
                    return basep[b as usize];
                }
            }
            let p = position_at(0, g);
            pull_back(&blend(0, g), p).unwrap_or(p).map(|v| v as f32)
        })
        .collect();
    let largest =
        fin.positions().iter().chain(basep).flat_map(|p| p.iter()).fold(1.0f32, |m, v| m.max(v.abs()));
    let tol = 1e-6 * f64::from(largest);

    // Cumulative morph targets.
    let mut cum = vec![[0f32; 3]; ng];
    let mut targets: Vec<MorphTarget> = Vec::new();
    for k in 0..nk {
        if k > 0 && unchanged[k] && jm[k] == jm[k - 1] {
            continue;
        }
        let entries: Vec<(u32, [f32; 3])> = (0..ng)
            .into_par_iter()
            .filter_map(|g| {
                let a = blend(k, g);
                let x: [f64; 3] = std::array::from_fn(|c| f64::from(bindp[g][c]) + f64::from(cum[g][c]));
                let want = position_at(k, g);
                let got = apply(&a, x);
                if (0..3).all(|c| (got[c] - want[c]).abs() <= tol) {
                    return None;
                }
                let need = pull_back(&a, want)?;
                let d: [f32; 3] = std::array::from_fn(|c| (need[c] - x[c]) as f32);
                (d != [0.0; 3]).then_some((g as u32, d))
            })
            .collect();
        if entries.is_empty() {
            continue;
        }
        for (g, d) in &entries {
            let c = &mut cum[*g as usize];
            *c = [c[0] + d[0], c[1] + d[1], c[2] + d[2]];
        }
        targets.push((k, entries));
    }

    // A preview keeps some vertices of the final topology (each moving exactly as in the full
    // animation) and re-forms its triangles over them.
    let (mut bindp, mut influences, mut gcolor, mut targets, mut early) =
        (bindp, influences, gcolor, targets, early);
    let full_nf = nf;
    let mut preview = None;
    let (nf, ng) = match opts.preview_vertices.filter(|&m| nf > m) {
        Some(max) => {
            let rep = decimate(&bindp[..nf], max);
            let mut newi = vec![NONE; nf];
            let mut kept = 0u32;
            for g in 0..nf {
                if rep[g] as usize == g {
                    newi[g] = kept;
                    kept += 1;
                }
            }
            let renumber = |g: u32| -> u32 {
                if (g as usize) < nf { newi[rep[g as usize] as usize] } else { g - nf as u32 + kept }
            };
            let keep = |g: usize| g >= nf || rep[g] as usize == g;
            fn pick<T>(v: &mut Vec<T>, keep: &dyn Fn(usize) -> bool) {
                let mut g = 0;
                v.retain(|_| {
                    g += 1;
                    keep(g - 1)
                });
            }
            pick(&mut bindp, &keep);
            pick(&mut influences, &keep);
            pick(&mut gcolor, &keep);
            for (_, e) in targets.iter_mut() {
                e.retain(|(g, _)| keep(*g as usize));
                for (g, _) in e.iter_mut() {
                    *g = renumber(*g);
                }
            }
            targets.retain(|(_, e)| !e.is_empty());
            early = early
                .iter()
                .map(|t| t.map(renumber))
                .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
                .collect();
            preview = Some(kept as usize);
            (kept as usize, kept as usize + (ng - nf))
        }
        None => (nf, ng),
    };

    // ----- the document
    let mut bin = Bin { data: Vec::new(), views: Vec::new(), accessors: Vec::new() };
    let mut root = json::Root {
        asset: json::Asset { generator: Some(format!("relic {}", crate::VERSION)), ..Default::default() },
        ..Default::default()
    };
    let names: Vec<String> = targets
        .iter()
        .map(|(k, _)| {
            let c = &keys[*k].commit;
            let first = c.message.lines().next().unwrap_or("").trim();
            let name = if first.is_empty() { c.op.kind().to_string() } else { first.to_string() };
            if is_recon(&c.op) { name } else { format!("{name} (corrections)") }
        })
        .collect();

    let prim_ranges = [(0usize, nf), (nf, ng)];
    let mut primitives = Vec::new();
    let color_bytes: Option<Vec<[u8; 4]>> = colors.as_ref().map(|cs| {
        let lut: Vec<u8> = (0..256)
            .map(|i| {
                let c = i as f64 / 255.0;
                let l = if c <= 0.04045 { c / 12.92 } else { libm::pow((c + 0.055) / 1.055, 2.4) };
                (l * 255.0).round() as u8
            })
            .collect();
        (0..ng)
            .map(|g| {
                // Triangles a later step removes have no final colour: original ivory.
                let c = gcolor[g].map_or([235, 225, 200], |f| cs[f as usize]);
                [lut[c[0] as usize], lut[c[1] as usize], lut[c[2] as usize], 255]
            })
            .collect()
    });
    let material = {
        let base_color = if colors.is_some() { [1.0, 1.0, 1.0, 1.0] } else { [0.83, 0.75, 0.58, 1.0] };
        root.materials.push(json::Material {
            name: Some("relic-unlit".into()),
            double_sided: true,
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                base_color_factor: json::material::PbrBaseColorFactor(base_color),
                metallic_factor: json::material::StrengthFactor(0.0),
                roughness_factor: json::material::StrengthFactor(1.0),
                ..Default::default()
            },
            extensions: Some(json::extensions::material::Material {
                unlit: Some(json::extensions::material::Unlit {}),
            }),
            ..Default::default()
        });
        root.extensions_used.push("KHR_materials_unlit".into());
        json::Index::new(0)
    };
    for (pi, &(lo, hi)) in prim_ranges.iter().enumerate() {
        if hi == lo {
            continue;
        }
        let cnt = hi - lo;
        let mut attributes = std::collections::BTreeMap::new();
        let pos: Vec<f32> = bindp[lo..hi].iter().flatten().copied().collect();
        attributes.insert(
            Valid(json::mesh::Semantic::Positions),
            bin.floats(&pos, json::accessor::Type::Vec3, 3, true, Some(json::buffer::Target::ArrayBuffer)),
        );
        if let Some(cb) = &color_bytes {
            let v = bin.view(&cb[lo..hi].concat(), Some(json::buffer::Target::ArrayBuffer));
            let a = bin.accessor(
                Some(v),
                cnt,
                json::accessor::ComponentType::U8,
                json::accessor::Type::Vec4,
                true,
                None,
                None,
            );
            attributes.insert(Valid(json::mesh::Semantic::Colors(0)), a);
        }
        if skin_rig.is_some() {
            let wide = nj > 256;
            for s in 0..sets {
                let mut jb = Vec::with_capacity(cnt * 8);
                let mut wv = Vec::with_capacity(cnt * 4);
                for inf in &influences[lo..hi] {
                    for slot in 0..4 {
                        let (j, w) = inf.get(s * 4 + slot).copied().unwrap_or((0, 0.0));
                        if wide {
                            jb.extend_from_slice(&(j as u16).to_le_bytes())
                        } else {
                            jb.push(j as u8)
                        }
                        wv.push(w);
                    }
                }
                let v = bin.view(&jb, Some(json::buffer::Target::ArrayBuffer));
                let ct =
                    if wide { json::accessor::ComponentType::U16 } else { json::accessor::ComponentType::U8 };
                let ja = bin.accessor(Some(v), cnt, ct, json::accessor::Type::Vec4, false, None, None);
                attributes.insert(Valid(json::mesh::Semantic::Joints(s as u32)), ja);
                let wa = bin.floats(
                    &wv,
                    json::accessor::Type::Vec4,
                    4,
                    false,
                    Some(json::buffer::Target::ArrayBuffer),
                );
                attributes.insert(Valid(json::mesh::Semantic::Weights(s as u32)), wa);
            }
        }
        let idx: Vec<u8> = if pi == 0 {
            early.iter().flatten().flat_map(|i| i.to_le_bytes()).collect()
        } else {
            (0..cnt as u32).flat_map(|i| i.to_le_bytes()).collect()
        };
        let icount = idx.len() / 4;
        let iv = bin.view(&idx, Some(json::buffer::Target::ElementArrayBuffer));
        let indices = bin.accessor(
            Some(iv),
            icount,
            json::accessor::ComponentType::U32,
            json::accessor::Type::Scalar,
            false,
            None,
            None,
        );
        let morphs: Vec<json::mesh::MorphTarget> = targets
            .iter()
            .map(|(_, e)| {
                let part: Vec<(u32, [f32; 3])> = e
                    .iter()
                    .filter(|(g, _)| (*g as usize) >= lo && (*g as usize) < hi)
                    .map(|&(g, d)| (g - lo as u32, d))
                    .collect();
                json::mesh::MorphTarget {
                    positions: Some(bin.displacement(cnt, &part)),
                    normals: None,
                    tangents: None,
                }
            })
            .collect();
        primitives.push(json::mesh::Primitive {
            attributes,
            extensions: None,
            extras: Default::default(),
            indices: Some(indices),
            material: Some(material),
            mode: Valid(json::mesh::Mode::Triangles),
            targets: (!morphs.is_empty()).then_some(morphs),
        });
    }
    if early.is_empty() && late.is_empty() {
        return Err(AnimateError::Invalid("the result has no triangles to show".into()));
    }
    let weights_at =
        |k: usize| -> Vec<f32> { targets.iter().map(|(tk, _)| if k >= *tk { 1.0 } else { 0.0 }).collect() };
    root.meshes.push(json::Mesh {
        extensions: None,
        extras: raw(serde_json::json!({ "targetNames": names })),
        name: Some("restoration".into()),
        primitives,
        weights: (!targets.is_empty()).then(|| weights_at(0)),
    });

    // Nodes: 0 the root (mm → m, Z-up → Y-up), 1 the mesh, then one per segment.
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let specimen = keys.iter().find_map(|k| match &k.commit.op {
        crate::ops::Operation::Delineation(d) => d.specimen.clone(),
        _ => None,
    });
    let node = |name: String| json::Node {
        camera: None,
        children: None,
        extensions: None,
        extras: Default::default(),
        matrix: None,
        mesh: None,
        name: Some(name),
        rotation: None,
        scale: None,
        translation: None,
        skin: None,
        weights: None,
    };
    let mut rootn = node("relic (mm, Z up)".into());
    rootn.rotation = Some(json::scene::UnitQuaternion([-h, 0.0, 0.0, h]));
    rootn.scale = Some([0.001; 3]);
    rootn.extras = raw(serde_json::json!({ "units": "mm", "up": "+Z", "specimen": specimen }));
    root.nodes.push(rootn);
    let mut meshn = node("restoration".into());
    meshn.mesh = Some(json::Index::new(0));
    root.nodes.push(meshn);
    let mut scene_nodes = vec![json::Index::new(0)];
    if let Some(rig) = &skin_rig {
        let first = root.nodes.len() as u32;
        let mut root_children = Vec::new();
        for i in 0..nj {
            let mut n = node(rig.segments[i].name.clone());
            let t = trs[i][0];
            n.translation = Some(t.t);
            n.rotation = Some(json::scene::UnitQuaternion(t.q));
            n.scale = Some(t.s);
            root.nodes.push(n);
        }
        for i in 0..nj {
            match (flat[i], rig.parent_of(i)) {
                (false, Some(p)) => root.nodes[first as usize + p]
                    .children
                    .get_or_insert_with(Vec::new)
                    .push(json::Index::new(first + i as u32)),
                _ => root_children.push(json::Index::new(first + i as u32)),
            }
        }
        root.nodes[0].children = Some(root_children);
        let ibm = bin.floats(&ibm_f32.concat(), json::accessor::Type::Mat4, 16, false, None);
        root.skins.push(json::Skin {
            extensions: None,
            extras: Default::default(),
            inverse_bind_matrices: Some(ibm),
            joints: (0..nj as u32).map(|i| json::Index::new(first + i)).collect(),
            name: Some("armature".into()),
            skeleton: Some(json::Index::new(0)),
        });
        root.nodes[1].skin = Some(json::Index::new(0));
        scene_nodes.push(json::Index::new(1));
    } else {
        root.nodes[0].children = Some(vec![json::Index::new(1)]);
    }
    root.scenes.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: Some("relic".into()),
        nodes: scene_nodes,
    });
    root.scene = Some(json::Index::new(0));

    // The animation.
    let times: Vec<f32> = (0..nk).map(|k| k as f32 * sps).collect();
    let keyframes: Vec<Keyframe> = keys
        .iter()
        .zip(&times)
        .map(|(k, &t)| Keyframe {
            commit: k.id,
            time: t,
            kind: k.commit.op.kind().into(),
            message: k.commit.message.clone(),
        })
        .collect();
    if nj > 0 || !targets.is_empty() {
        let input = bin.floats(&times, json::accessor::Type::Scalar, 1, true, None);
        let mut samplers = Vec::new();
        let mut channels = Vec::new();
        let mut add = |bin: &mut Bin,
                       node: u32,
                       path: json::animation::Property,
                       vals: Vec<f32>,
                       ty: json::accessor::Type,
                       n: usize| {
            let out = bin.floats(&vals, ty, n, false, None);
            samplers.push(json::animation::Sampler {
                extensions: None,
                extras: Default::default(),
                input,
                interpolation: Valid(json::animation::Interpolation::Linear),
                output: out,
            });
            channels.push(json::animation::Channel {
                sampler: json::Index::new(samplers.len() as u32 - 1),
                target: json::animation::Target {
                    extensions: None,
                    extras: Default::default(),
                    node: json::Index::new(node),
                    path: Valid(path),
                },
                extensions: None,
                extras: Default::default(),
            });
        };
        for i in 0..nj {
            let node = 2 + i as u32;
            add(
                &mut bin,
                node,
                json::animation::Property::Translation,
                trs[i].iter().flat_map(|t| t.t).collect(),
                json::accessor::Type::Vec3,
                3,
            );
            add(
                &mut bin,
                node,
                json::animation::Property::Rotation,
                trs[i].iter().flat_map(|t| t.q).collect(),
                json::accessor::Type::Vec4,
                4,
            );
            add(
                &mut bin,
                node,
                json::animation::Property::Scale,
                trs[i].iter().flat_map(|t| t.s).collect(),
                json::accessor::Type::Vec3,
                3,
            );
        }
        if !targets.is_empty() {
            let w: Vec<f32> = (0..nk).flat_map(weights_at).collect();
            add(
                &mut bin,
                1,
                json::animation::Property::MorphTargetWeights,
                w,
                json::accessor::Type::Scalar,
                1,
            );
        }
        let steps: Vec<serde_json::Value> = keyframes
            .iter()
            .map(|k| serde_json::json!({ "time": k.time, "commit": k.commit.0.to_hex(), "kind": k.kind, "message": k.message }))
            .collect();
        root.animations.push(json::Animation {
            extensions: None,
            extras: raw(serde_json::json!({ "steps": steps })),
            channels,
            name: Some("retrodeformation".into()),
            samplers,
        });
    }
    root.buffers.push(json::Buffer {
        byte_length: USize64::from(bin.data.len()),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    root.buffer_views = std::mem::take(&mut bin.views);
    root.accessors = std::mem::take(&mut bin.accessors);
    let summary = AnimateSummary {
        keyframes,
        joints: nj,
        flat_segments: skin_rig
            .as_ref()
            .map(|r| {
                (0..nj)
                    .filter(|&i| flat[i] && r.parent_of(i).is_some())
                    .map(|i| r.segments[i].name.clone())
                    .collect()
            })
            .unwrap_or_default(),
        morph_targets: names,
        vertices: full_nf,
        triangles: tris.len(),
        late_triangles: late.iter().filter(|t| !(t.b == 0 && t.d == nk - 1)).count(),
        influence_sets: if nj > 0 { sets } else { 0 },
        preview_vertices: preview,
    };
    let mut triangles = early;
    triangles.extend((0..late.len() as u32).map(|j| {
        let g = nf as u32 + 3 * j;
        [g, g + 1, g + 2]
    }));
    let playback = play::Playback {
        times,
        parents: (0..nj)
            .map(|i| match (flat[i], skin_rig.as_ref().and_then(|r| r.parent_of(i))) {
                (false, Some(p)) => Some(p),
                _ => None,
            })
            .collect(),
        trs,
        ibm: ibm_f32,
        influences,
        bind: bindp,
        targets,
        triangles,
        colors: colors
            .map(|cs| (0..ng).map(|g| gcolor[g].map_or([235, 225, 200], |f| cs[f as usize])).collect()),
        tension: opts.color == Some(ColorSpec::Tension),
        axes: last.axes,
    };
    Ok(Retroanimation { root, bin: bin.data, summary, playback })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decompose_recovers_rotation_scale_translation() {
        // 90° about Z, scale (2, 3, 4), translation (1, 2, 3).
        let m: D4 = [[0.0, 2.0, 0.0, 0.0], [-3.0, 0.0, 0.0, 0.0], [0.0, 0.0, 4.0, 0.0], [1.0, 2.0, 3.0, 1.0]];
        let (t, err) = decompose(&m);
        assert!(err < 1e-7, "{err}");
        assert_eq!(t.t, [1.0, 2.0, 3.0]);
        assert!((t.s[0] - 2.0).abs() < 1e-6 && (t.s[1] - 3.0).abs() < 1e-6 && (t.s[2] - 4.0).abs() < 1e-6);
        let h = std::f32::consts::FRAC_1_SQRT_2;
        assert!((t.q[2] - h).abs() < 1e-6 && (t.q[3] - h).abs() < 1e-6, "{:?}", t.q);
    }

    #[test]
    fn decompose_reports_shear() {
        let m: D4 = [[1.0, 0.0, 0.0, 0.0], [0.5, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
        assert!(decompose(&m).1 > 1e-3);
    }

    #[test]
    fn affine_inverse_inverts() {
        let m: D4 = [[0.0, 2.0, 0.0, 0.0], [-3.0, 0.0, 0.0, 0.0], [0.0, 0.0, 4.0, 0.0], [1.0, 2.0, 3.0, 1.0]];
        let p = mul(&m, &inv_affine(&m).expect("invertible"));
        for c in 0..4 {
            for r in 0..4 {
                assert!((p[c][r] - ID4[c][r]).abs() < 1e-12);
            }
        }
    }
}
