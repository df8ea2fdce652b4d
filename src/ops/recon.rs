//! Reconstruction: the stack of steps applied to the armature-deformed mesh — displacements
//! (sculpt, smooth), added triangles (infill), new topology (remesh, island removal) and
//! reflection — and the record-time work that produces them.
//!
//! A step refers to vertices by their index at its place in the stack, so a pose change
//! earlier in the history flows through it: a displacement stays on its vertices, added
//! geometry follows the vertices it was anchored to. Evaluation only adds, copies and, for a
//! reflection, multiplies and subtracts; everything else is decided when the step is recorded.

use crate::mesh::{Mesh, Position, canonical_zero};
use crate::store::{self, ChunkId, ChunkKind, ObjectStore, StoreError, StoreResult};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Where a vertex of a result comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Provenance {
    /// Where the delineation put it.
    Original,
    /// Moved by retrodeformation (the armature or a reflection).
    Moved,
    /// Added, or displaced by a reconstruction step, beyond [`crate::mesh::MOVED_TOLERANCE_MM`].
    Reconstructed,
}

/// No origin: a vertex added by reconstruction, not descended from the delineated mesh.
pub const NO_ORIGIN: u32 = u32::MAX;

/// Per-vertex lineage of a result: where each vertex comes from, and which vertex of the
/// delineated mesh it descends from ([`NO_ORIGIN`] for added vertices).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Lineage {
    /// Original, moved or reconstructed.
    pub provenance: Vec<Provenance>,
    /// The delineated vertex each vertex descends from, or [`NO_ORIGIN`].
    pub origin: Vec<u32>,
}

impl Lineage {
    /// The lineage of the delineated mesh itself: every vertex its own origin.
    pub fn identity(provenance: Vec<Provenance>) -> Self {
        let origin = (0..provenance.len() as u32).collect();
        Lineage { provenance, origin }
    }
}

/// What kind of reconstruction a step is, as the user calls it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ReconKind {
    /// Infilling fractures or missing patches.
    #[serde(rename = "infill")]
    Infill,
    /// Sculpting missing pieces or edges.
    #[serde(rename = "sculpt")]
    Sculpt,
    /// Smoothing surface disturbances.
    #[serde(rename = "smooth")]
    Smooth,
    /// Removing segmentation specks.
    #[serde(rename = "remove-islands")]
    RemoveIslands,
    /// Mirroring about a plane.
    #[serde(rename = "reflect")]
    Reflect,
    /// Anything else.
    #[serde(rename = "other")]
    Other,
}

/// One step of the reconstruction stack.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReconStep {
    /// What the user called it.
    #[serde(rename = "kind")]
    pub kind: ReconKind,
    /// What it does to the mesh.
    #[serde(rename = "data")]
    pub data: ReconData,
}

/// What a reconstruction step does.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ReconData {
    /// Adds an `f32` offset to some vertices, then sets some (rare) to absolute positions.
    #[serde(rename = "displace")]
    Displace {
        /// Number of offsets.
        #[serde(rename = "count")]
        count: u64,
        /// Chunks of `(vertex, dx, dy, dz)`.
        #[serde(rename = "offsets")]
        offsets: Vec<ChunkId>,
        /// Number of pinned vertices.
        #[serde(rename = "pinned_count")]
        pinned_count: u64,
        /// Chunks of `(vertex, x, y, z)`: vertices no offset reproduces bit-exactly.
        #[serde(rename = "pinned")]
        pinned: Vec<ChunkId>,
    },
    /// Appends triangles over the existing vertices.
    #[serde(rename = "add-triangles")]
    AddTriangles {
        /// Number of triangles.
        #[serde(rename = "count")]
        count: u64,
        /// Chunks of triangles.
        #[serde(rename = "triangles")]
        triangles: Vec<ChunkId>,
    },
    /// Replaces the mesh: each new vertex copies a previous one (runs) or is anchored to one
    /// with an offset; the triangles are new.
    #[serde(rename = "remesh")]
    Remesh {
        /// Vertices of the new mesh.
        #[serde(rename = "vertex_count")]
        vertex_count: u64,
        /// `[first new vertex, first previous vertex, length]`: copied runs.
        #[serde(rename = "runs")]
        runs: Vec<[u32; 3]>,
        /// Number of anchored vertices.
        #[serde(rename = "anchors_count")]
        anchors_count: u64,
        /// Chunks of `(new vertex, previous vertex or u32::MAX, dx, dy, dz)`.
        #[serde(rename = "anchors")]
        anchors: Vec<ChunkId>,
        /// Number of triangles.
        #[serde(rename = "triangle_count")]
        triangle_count: u64,
        /// Chunks of triangles.
        #[serde(rename = "triangles")]
        triangles: Vec<ChunkId>,
    },
    /// Mirrors every vertex about the plane `normal · p = offset` (unit normal) and reverses
    /// every triangle, so the surface keeps facing outwards.
    #[serde(rename = "reflect")]
    Reflect {
        /// Unit plane normal.
        #[serde(rename = "normal")]
        normal: [f64; 3],
        /// Plane offset along the normal (mm).
        #[serde(rename = "offset")]
        offset: f64,
    },
}

impl ReconData {
    /// Every chunk the step refers to.
    pub fn chunks(&self) -> Vec<ChunkId> {
        match self {
            ReconData::Displace { offsets, pinned, .. } => offsets.iter().chain(pinned).copied().collect(),
            ReconData::AddTriangles { triangles, .. } => triangles.clone(),
            ReconData::Remesh { anchors, triangles, .. } => {
                anchors.iter().chain(triangles).copied().collect()
            }
            ReconData::Reflect { .. } => vec![],
        }
    }
}

fn u32_at(e: &[u8], k: usize) -> u32 {
    u32::from_le_bytes([e[k], e[k + 1], e[k + 2], e[k + 3]])
}
fn f32_at(e: &[u8], k: usize) -> f32 {
    f32::from_le_bytes([e[k], e[k + 1], e[k + 2], e[k + 3]])
}

fn push_vertex_xyz(v: u32, p: [f32; 3], out: &mut Vec<u8>) {
    out.extend_from_slice(&v.to_le_bytes());
    for c in p {
        out.extend_from_slice(&c.to_le_bytes());
    }
}

fn read_vertex_xyz(e: &[u8]) -> (u32, [f32; 3]) {
    (u32_at(e, 0), [f32_at(e, 4), f32_at(e, 8), f32_at(e, 12)])
}

/// Stores a displacement step.
pub fn write_displace(
    store: &dyn ObjectStore,
    offsets: &[(u32, [f32; 3])],
    pinned: &[(u32, [f32; 3])],
) -> StoreResult<ReconData> {
    let (count, offsets) =
        store::write_elements(store, offsets, ChunkKind::Offsets, |&(v, d), out| push_vertex_xyz(v, d, out))?;
    let (pinned_count, pinned) =
        store::write_elements(store, pinned, ChunkKind::Pins, |&(v, p), out| push_vertex_xyz(v, p, out))?;
    Ok(ReconData::Displace { count, offsets, pinned_count, pinned })
}

/// Stores an add-triangles step.
pub fn write_add_triangles(store: &dyn ObjectStore, triangles: &[[u32; 3]]) -> StoreResult<ReconData> {
    let (count, triangles) = store::write_elements(store, triangles, ChunkKind::Triangles, |t, out| {
        for i in t {
            out.extend_from_slice(&i.to_le_bytes());
        }
    })?;
    Ok(ReconData::AddTriangles { count, triangles })
}

/// A new topology, as [`remesh_from`] or [`remove_islands`] computes it.
#[derive(Debug, Clone, PartialEq)]
pub struct Remesh {
    /// Vertices of the new mesh.
    pub vertex_count: u32,
    /// Copied runs `[new, previous, length]`.
    pub runs: Vec<[u32; 3]>,
    /// Anchored vertices `(new, previous or u32::MAX, offset or absolute position)`.
    pub anchors: Vec<(u32, u32, [f32; 3])>,
    /// The triangles.
    pub triangles: Vec<[u32; 3]>,
}

/// Stores a remesh step.
pub fn write_remesh(store: &dyn ObjectStore, r: &Remesh) -> StoreResult<ReconData> {
    let (anchors_count, anchors) =
        store::write_elements(store, &r.anchors, ChunkKind::Anchors, |&(n, s, d), out| {
            out.extend_from_slice(&n.to_le_bytes());
            push_vertex_xyz(s, d, out);
        })?;
    let (triangle_count, triangles) =
        store::write_elements(store, &r.triangles, ChunkKind::Triangles, |t, out| {
            for i in t {
                out.extend_from_slice(&i.to_le_bytes());
            }
        })?;
    Ok(ReconData::Remesh {
        vertex_count: u64::from(r.vertex_count),
        runs: r.runs.clone(),
        anchors_count,
        anchors,
        triangle_count,
        triangles,
    })
}

fn corrupt(msg: String) -> StoreError {
    StoreError::Corrupt { id: crate::store::ObjectId([0; 32]), reason: msg }
}

fn read_triangles(store: &dyn ObjectStore, ids: &[ChunkId], count: u64) -> StoreResult<Vec<[u32; 3]>> {
    store::read_elements(store, ids, ChunkKind::Triangles, count, |e| {
        [u32_at(e, 0), u32_at(e, 4), u32_at(e, 8)]
    })
}

/// Checks, before anything is allocated from it, that a remesh's vertex count is what its data
/// holds: every new vertex comes from exactly one run or one anchor, runs copy in-range vertices
/// and no two runs write the same new vertex. (The anchors' own ranges are checked as they are
/// applied.)
fn check_remesh_sources(vertex_count: u64, runs: &[[u32; 3]], anchors: usize, n: usize) -> StoreResult<()> {
    let mut spans: Vec<(u64, u64)> = Vec::with_capacity(runs.len());
    let mut copied = 0u64;
    for &[dst, src, len] in runs {
        let (d, s, l) = (u64::from(dst), u64::from(src), u64::from(len));
        if d + l > vertex_count || s + l > n as u64 || vertex_count > 1 << 32 {
            return Err(corrupt(format!("a remesh run {dst}+{len} from {src} is out of range")));
        }
        spans.push((d, l));
        copied += l;
    }
    spans.sort_unstable();
    if let Some(w) = spans.windows(2).find(|w| w[0].0 + w[0].1 > w[1].0) {
        return Err(corrupt(format!("two remesh runs both write vertex {}", w[1].0)));
    }
    if copied + anchors as u64 != vertex_count {
        return Err(corrupt(format!(
            "a remesh of {vertex_count} vertices holds {copied} copied and {anchors} anchored ones"
        )));
    }
    Ok(())
}

fn moved_beyond_tolerance(a: Position, b: Position) -> bool {
    let t = crate::mesh::MOVED_TOLERANCE_MM;
    (0..3).map(|k| (f64::from(a[k]) - f64::from(b[k])).powi(2)).sum::<f64>() > t * t
}

/// Applies one step to `mesh`, updating the per-vertex lineage when given.
///
/// Copied and anchored vertices keep the origin of the vertex they come from; when several
/// vertices of a remesh come from the same one, the copy keeps the origin (else the anchor with
/// the smallest offset, then the lowest index) and the others count as added.
pub fn apply(
    store: &dyn ObjectStore,
    step: &ReconStep,
    mesh: Mesh,
    lineage: Option<&mut Lineage>,
) -> StoreResult<Mesh> {
    let (prov, origin) = match lineage {
        Some(l) => (Some(&mut l.provenance), Some(&mut l.origin)),
        None => (None, None),
    };
    let n = mesh.vertex_count();
    match &step.data {
        ReconData::Displace { count, offsets, pinned_count, pinned } => {
            let offs = store::read_elements(store, offsets, ChunkKind::Offsets, *count, read_vertex_xyz)?;
            let pins = store::read_elements(store, pinned, ChunkKind::Pins, *pinned_count, read_vertex_xyz)?;
            for &(v, _) in offs.iter().chain(&pins) {
                if v as usize >= n {
                    return Err(corrupt(format!("a displacement names vertex {v} of a mesh of {n}")));
                }
            }
            // Only the displaced vertices' previous positions are kept (for the provenance).
            let before: Option<Vec<Position>> = prov
                .as_ref()
                .map(|_| offs.iter().chain(&pins).map(|&(v, _)| mesh.positions()[v as usize]).collect());
            // In place: the triangles stay shared, the positions are not copied.
            let moved = mesh
                .update_positions(|pos| {
                    for &(v, d) in &offs {
                        let p = &mut pos[v as usize];
                        *p = [p[0] + d[0], p[1] + d[1], p[2] + d[2]];
                    }
                    for &(v, p) in &pins {
                        pos[v as usize] = p;
                    }
                })
                .map_err(|e| corrupt(format!("a displacement gives {e}")))?;
            if let (Some(prov), Some(before)) = (prov, before) {
                for (&(v, _), b) in offs.iter().chain(&pins).zip(&before) {
                    if moved_beyond_tolerance(*b, moved.positions()[v as usize]) {
                        prov[v as usize] = Provenance::Reconstructed;
                    }
                }
            }
            Ok(moved)
        }
        ReconData::AddTriangles { count, triangles } => {
            let add = read_triangles(store, triangles, *count)?;
            // Exactly the room needed, not a doubled list.
            let (pos, mut tris) = mesh.into_parts_with_room(add.len());
            tris.extend(add);
            Mesh::new(pos, tris).map_err(|e| corrupt(format!("added triangles give {e}")))
        }
        ReconData::Remesh { vertex_count, runs, anchors_count, anchors, triangle_count, triangles } => {
            let m = *vertex_count as usize;
            let anc = store::read_elements(store, anchors, ChunkKind::Anchors, *anchors_count, |e| {
                let (s, d) = read_vertex_xyz(&e[4..]);
                (u32_at(e, 0), s, d)
            })?;
            // The previous triangles go before the new ones are read (when no other mesh
            // shares them).
            let prev = mesh.into_positions();
            let tris = read_triangles(store, triangles, *triangle_count)?;
            check_remesh_sources(*vertex_count, runs, anc.len(), n)?;
            let mut pos = vec![[0f32; 3]; m];
            let mut filled = vec![false; m];
            // Lineage, only when it is traced.
            let mut new_prov = prov.as_ref().map(|_| vec![Provenance::Original; m]);
            let old_prov = prov.as_ref().map(|p| p.as_slice());
            // Per new vertex, the previous vertex it comes from and how far it is from it (0 for
            // a copy); which claim on an origin wins is decided after all are known.
            let mut from: Option<Vec<(u32, f32)>> = origin.as_ref().map(|_| vec![(NO_ORIGIN, 0.0); m]);
            for &[dst, src, len] in runs {
                let (d, s, l) = (dst as usize, src as usize, len as usize);
                if d + l > m || s + l > n {
                    return Err(corrupt(format!("a remesh run {dst}+{len} from {src} is out of range")));
                }
                pos[d..d + l].copy_from_slice(&prev[s..s + l]);
                filled[d..d + l].iter_mut().for_each(|f| *f = true);
                if let (Some(np), Some(op)) = (new_prov.as_mut(), old_prov) {
                    np[d..d + l].copy_from_slice(&op[s..s + l]);
                }
                if let Some(from) = from.as_mut() {
                    for k in 0..l {
                        from[d + k] = ((s + k) as u32, 0.0);
                    }
                }
            }
            for &(dst, src, d) in &anc {
                let dst = dst as usize;
                if dst >= m || (src != u32::MAX && src as usize >= n) {
                    return Err(corrupt(format!("a remesh anchor {dst} → {src} is out of range")));
                }
                if src == u32::MAX {
                    pos[dst] = d;
                    if let Some(np) = new_prov.as_mut() {
                        np[dst] = Provenance::Reconstructed;
                    }
                    if let Some(from) = from.as_mut() {
                        from[dst] = (NO_ORIGIN, 0.0);
                    }
                } else {
                    if let Some(from) = from.as_mut() {
                        from[dst] = (src, d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
                    }
                    let p = prev[src as usize];
                    pos[dst] = [p[0] + d[0], p[1] + d[1], p[2] + d[2]];
                    if let Some(np) = new_prov.as_mut() {
                        np[dst] = if moved_beyond_tolerance(p, pos[dst]) {
                            Provenance::Reconstructed
                        } else {
                            old_prov.map_or(Provenance::Original, |op| op[src as usize])
                        };
                    }
                }
                filled[dst] = true;
            }
            drop(prev);
            if let Some(v) = filled.iter().position(|f| !f) {
                return Err(corrupt(format!("a remesh leaves vertex {v} without a source")));
            }
            drop(filled);
            if let (Some(p), Some(np)) = (prov, new_prov) {
                *p = np;
            }
            if let (Some(o), Some(from)) = (origin, from) {
                *o = remesh_origins(&from, o, n);
            }
            Mesh::new(pos, tris).map_err(|e| corrupt(format!("a remesh gives {e}")))
        }
        ReconData::Reflect { normal, offset } => {
            let out: Vec<Position> =
                mesh.positions().par_iter().map(|&p| reflect_point(p, *normal, *offset)).collect();
            if let Some(prov) = prov {
                for (v, (a, b)) in mesh.positions().iter().zip(&out).enumerate() {
                    if prov[v] == Provenance::Original && moved_beyond_tolerance(*a, *b) {
                        prov[v] = Provenance::Moved;
                    }
                }
            }
            let (_, tris) = mesh.into_parts();
            let tris = tris.into_iter().map(|[a, b, c]| [a, c, b]).collect();
            Mesh::new(out, tris).map_err(|e| corrupt(format!("a reflection gives {e}")))
        }
    }
}

/// The origins after a remesh: each previous vertex's origin goes to the one new vertex that
/// comes from it most closely (a copy, else the smallest offset, then the lowest index).
fn remesh_origins(from: &[(u32, f32)], old_origin: &[u32], n: usize) -> Vec<u32> {
    let mut winner: Vec<u32> = vec![NO_ORIGIN; n];
    for (v, &(src, d2)) in from.iter().enumerate() {
        if src == NO_ORIGIN {
            continue;
        }
        let w = &mut winner[src as usize];
        if *w == NO_ORIGIN || d2 < from[*w as usize].1 {
            *w = v as u32;
        }
    }
    let mut out = vec![NO_ORIGIN; from.len()];
    for (src, &w) in winner.iter().enumerate() {
        if w != NO_ORIGIN {
            out[w as usize] = old_origin.get(src).copied().unwrap_or(NO_ORIGIN);
        }
    }
    out
}

/// `p − 2 (n·p − offset) n`, in `f64`, rounded to `f32`.
pub fn reflect_point(p: Position, n: [f64; 3], offset: f64) -> Position {
    let q = p.map(f64::from);
    let s = 2.0 * ((n[0] * q[0] + n[1] * q[1] + n[2] * q[2]) - offset);
    [(q[0] - s * n[0]) as f32, (q[1] - s * n[1]) as f32, (q[2] - s * n[2]) as f32]
}

/// Applies the whole stack.
pub fn apply_stack(
    store: &dyn ObjectStore,
    steps: &[ReconStep],
    mut mesh: Mesh,
    mut lineage: Option<&mut Lineage>,
) -> StoreResult<Mesh> {
    for s in steps {
        mesh = apply(store, s, mesh, lineage.as_deref_mut())?;
    }
    Ok(mesh)
}

/// The next `f32` after `x` in the direction of `to` (for finite `x`).
fn next_toward(x: f32, to: f32) -> f32 {
    if x == 0.0 {
        let tiny = f32::from_bits(1);
        return if to > 0.0 { tiny } else { -tiny };
    }
    let bits = x.to_bits();
    let away = (to > x) == (x > 0.0);
    f32::from_bits(if away { bits + 1 } else { bits - 1 })
}

/// An `f32` offset `d` with `c + d == t` bit for bit, searching a few ulps around `t − c`.
pub fn exact_offset(c: f32, t: f32) -> Option<f32> {
    let d0 = t - c;
    let hit = |d: f32| canonical_zero(c + d).to_bits() == canonical_zero(t).to_bits();
    if hit(d0) {
        return Some(d0);
    }
    let (mut up, mut down) = (d0, d0);
    for _ in 0..8 {
        up = next_toward(up, f32::INFINITY);
        down = next_toward(down, f32::NEG_INFINITY);
        if hit(up) {
            return Some(up);
        }
        if hit(down) {
            return Some(down);
        }
    }
    None
}

/// `(vertex, x, y, z)` entries: offsets or absolute positions.
pub type VertexVectors = Vec<(u32, [f32; 3])>;

/// The sparse displacement that turns `current` into `target` (same vertices): offsets for
/// the vertices that moved, and pins for the rare ones no offset reproduces exactly.
pub fn displacement(current: &Mesh, target: &Mesh) -> (VertexVectors, VertexVectors) {
    let mut offsets = Vec::new();
    let mut pins = Vec::new();
    for (v, (c, t)) in current.positions().iter().zip(target.positions()).enumerate() {
        if c.map(f32::to_bits) == t.map(f32::to_bits) {
            continue;
        }
        match (exact_offset(c[0], t[0]), exact_offset(c[1], t[1]), exact_offset(c[2], t[2])) {
            (Some(x), Some(y), Some(z)) => offsets.push((v as u32, [x, y, z])),
            _ => pins.push((v as u32, *t)),
        }
    }
    (offsets, pins)
}

/// A point of the previous mesh in the spatial index.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Indexed {
    p: [f32; 3],
    v: u32,
}

impl rstar::RTreeObject for Indexed {
    type Envelope = rstar::AABB<[f32; 3]>;
    fn envelope(&self) -> Self::Envelope {
        rstar::AABB::from_point(self.p)
    }
}

impl rstar::PointDistance for Indexed {
    fn distance_2(&self, q: &[f32; 3]) -> f32 {
        (self.p[0] - q[0]).powi(2) + (self.p[1] - q[1]).powi(2) + (self.p[2] - q[2]).powi(2)
    }
}

/// Packs `(new, previous)` copies into runs and the rest into anchors.
/// `(new vertex, previous vertex or u32::MAX, offset or position)`.
pub type Anchor = (u32, u32, [f32; 3]);

fn pack(pairs: impl IntoIterator<Item = Anchor>) -> (Vec<[u32; 3]>, Vec<Anchor>) {
    let mut runs: Vec<[u32; 3]> = Vec::new();
    let mut anchors = Vec::new();
    for (dst, src, d) in pairs {
        if src != u32::MAX && d == [0.0; 3] {
            if let Some(last) = runs.last_mut()
                && last[0] + last[2] == dst
                && last[1] + last[2] == src
            {
                last[2] += 1;
                continue;
            }
            runs.push([dst, src, 1]);
        } else {
            anchors.push((dst, src, d));
        }
    }
    (runs, anchors)
}

/// The first vertex of a mesh at each bit pattern: open addressing over vertex indices (4 bytes
/// a slot, at most 3/4 full), the positions themselves holding the keys.
struct FirstAt<'a> {
    positions: &'a [Position],
    slots: Vec<u32>,
}

impl<'a> FirstAt<'a> {
    fn new(positions: &'a [Position]) -> Self {
        let n = (positions.len().saturating_mul(4) / 3 + 1).max(16).next_power_of_two();
        let mut map = FirstAt { positions, slots: vec![u32::MAX; n] };
        for (v, p) in positions.iter().enumerate() {
            let s = map.slot(p);
            if map.slots[s] == u32::MAX {
                map.slots[s] = v as u32;
            }
        }
        map
    }

    /// The slot holding the first vertex at `p`'s bit pattern, or the empty one it would take.
    fn slot(&self, p: &Position) -> usize {
        let key = p.map(f32::to_bits);
        let h = (u64::from(key[0]).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ u64::from(key[1]).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
            ^ u64::from(key[2]).wrapping_mul(0x1656_67B1_9E37_79F9))
        .wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let mask = self.slots.len() - 1;
        let mut s = (h >> (64 - self.slots.len().trailing_zeros())) as usize;
        loop {
            let v = self.slots[s];
            if v == u32::MAX || self.positions[v as usize].map(f32::to_bits) == key {
                return s;
            }
            s = (s + 1) & mask;
        }
    }

    fn get(&self, p: &Position) -> Option<u32> {
        let v = self.slots[self.slot(p)];
        (v != u32::MAX).then_some(v)
    }
}

/// Up to this many target vertices without a bit-identical previous one are placed by one
/// pass over the previous vertices; more build a spatial index.
const SCAN_AT_MOST: usize = 32;

/// The previous vertex nearest each of `points` (squared distance in `f32`, as the spatial
/// index measures it; ties to the lowest index), by one pass over `positions`.
fn nearest_by_scan(positions: &[Position], points: &[Position]) -> Vec<Option<u32>> {
    let mut best: Vec<Option<(f32, u32)>> = vec![None; points.len()];
    for (v, p) in positions.iter().enumerate() {
        for (q, b) in points.iter().zip(&mut best) {
            let d = rstar::PointDistance::distance_2(&Indexed { p: *p, v: v as u32 }, q);
            if b.is_none_or(|(bd, _)| d < bd) {
                *b = Some((d, v as u32));
            }
        }
    }
    best.into_iter().map(|b| b.map(|(_, v)| v)).collect()
}

/// The new topology `target` relative to `current`: vertices at a bit-identical position copy
/// the first such vertex, the others are anchored to the nearest vertex of `current` with an
/// exact offset. The target's triangles move into the result.
///
/// Memory: the index of bit patterns is 4 to 8 bytes a previous vertex; a spatial index of
/// the previous vertices is built only when more than [`SCAN_AT_MOST`] vertices are new (a
/// sculpt that rebuilds a few lost vertices scans instead).
pub fn remesh_from(current: &Mesh, target: Mesh) -> (Remesh, u64) {
    let exact = FirstAt::new(current.positions());
    let found: Vec<u32> = target.positions().iter().map(|t| exact.get(t).unwrap_or(u32::MAX)).collect();
    drop(exact);
    let new: Vec<Position> =
        found.iter().zip(target.positions()).filter(|(f, _)| **f == u32::MAX).map(|(_, t)| *t).collect();
    let nearest: Vec<Option<u32>> = if new.len() <= SCAN_AT_MOST {
        nearest_by_scan(current.positions(), &new)
    } else {
        let tree = rstar::RTree::bulk_load(
            current.positions().iter().enumerate().map(|(v, &p)| Indexed { p, v: v as u32 }).collect(),
        );
        new.iter()
            .map(|t| {
                // Nearest previous vertex; ties go to the lowest index (rstar's order is by distance).
                tree.nearest_neighbor_iter_with_distance_2(*t)
                    .take_while({
                        let mut best = None;
                        move |(_, d)| {
                            let b = *best.get_or_insert(*d);
                            *d <= b
                        }
                    })
                    .map(|(x, _)| x.v)
                    .min()
            })
            .collect()
    };
    let added = new.len() as u64;
    let mut nearest = nearest.into_iter();
    let pairs = found.iter().zip(target.positions()).enumerate().map(|(i, (&f, t))| {
        let i = i as u32;
        if f != u32::MAX {
            return (i, f, [0.0; 3]);
        }
        match nearest.next().flatten() {
            Some(v) => {
                let c = current.positions()[v as usize];
                match (exact_offset(c[0], t[0]), exact_offset(c[1], t[1]), exact_offset(c[2], t[2])) {
                    (Some(x), Some(y), Some(z)) => (i, v, [x, y, z]),
                    _ => (i, u32::MAX, *t),
                }
            }
            None => (i, u32::MAX, *t),
        }
    });
    let (runs, anchors) = pack(pairs);
    let vertex_count = target.vertex_count() as u32;
    let (_, triangles) = target.into_parts();
    (Remesh { vertex_count, runs, anchors, triangles }, added)
}

/// What [`remove_islands`] removed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IslandReport {
    /// Components removed.
    pub components: u64,
    /// Triangles removed.
    pub triangles: u64,
    /// Vertices removed (those only removed triangles used).
    pub vertices: u64,
    /// Components kept.
    pub kept_components: u64,
}

/// Drops connected components of fewer than `min_triangles` triangles and the vertices only
/// they use; vertices no triangle used before stay.
pub fn remove_islands(mesh: &Mesh, min_triangles: u64) -> (Remesh, IslandReport) {
    let comp = crate::mesh::topology::triangle_components(mesh);
    let mut size: std::collections::BTreeMap<u32, u64> = Default::default();
    for c in &comp {
        *size.entry(*c).or_default() += 1;
    }
    let drop_tri: Vec<bool> = comp.iter().map(|c| size[c] < min_triangles).collect();
    let mut used_kept = vec![false; mesh.vertex_count()];
    let mut used_any = vec![false; mesh.vertex_count()];
    for (t, tri) in mesh.triangles().iter().enumerate() {
        for &v in tri {
            used_any[v as usize] = true;
            if !drop_tri[t] {
                used_kept[v as usize] = true;
            }
        }
    }
    let keep: Vec<bool> = (0..mesh.vertex_count()).map(|v| used_kept[v] || !used_any[v]).collect();
    let mut new_index = vec![u32::MAX; mesh.vertex_count()];
    let mut pairs = Vec::new();
    for v in 0..mesh.vertex_count() {
        if keep[v] {
            new_index[v] = pairs.len() as u32;
            pairs.push((pairs.len() as u32, v as u32, [0.0; 3]));
        }
    }
    let triangles: Vec<[u32; 3]> = mesh
        .triangles()
        .iter()
        .zip(&drop_tri)
        .filter(|(_, d)| !**d)
        .map(|(t, _)| t.map(|v| new_index[v as usize]))
        .collect();
    let report = IslandReport {
        components: size.values().filter(|&&n| n < min_triangles).count() as u64,
        triangles: drop_tri.iter().filter(|d| **d).count() as u64,
        vertices: keep.iter().filter(|k| !**k).count() as u64,
        kept_components: size.values().filter(|&&n| n >= min_triangles).count() as u64,
    };
    let vertex_count = pairs.len() as u32;
    let (runs, anchors) = pack(pairs);
    (Remesh { vertex_count, runs, anchors, triangles }, report)
}

/// Parameters and outcome of `relic commit --mesh`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CommitMesh {
    /// The file name.
    #[serde(rename = "source")]
    pub source: String,
    /// blake3 of the file.
    #[serde(rename = "source_blake3")]
    pub source_blake3: String,
    /// `infill`, `sculpt`, `smooth` or `other`.
    #[serde(rename = "edit")]
    pub edit: String,
    /// `displacement` (same vertices and triangles) or `remesh` (new topology).
    #[serde(rename = "representation")]
    pub representation: String,
    /// Vertices of the result.
    #[serde(rename = "vertices")]
    pub vertices: u64,
    /// Triangles of the result.
    #[serde(rename = "triangles")]
    pub triangles: u64,
    /// Vertices displaced.
    #[serde(rename = "moved_vertices")]
    pub moved_vertices: u64,
    /// Vertices at no previous vertex's position (anchored to the nearest one).
    #[serde(rename = "added_vertices")]
    pub added_vertices: u64,
}

/// Parameters and outcome of `relic fill-holes`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FillHoles {
    /// Longest loop filled (edges).
    #[serde(rename = "max_edges")]
    pub max_edges: u32,
    /// Sizes of the loops filled.
    #[serde(rename = "filled")]
    pub filled: Vec<u32>,
    /// Sizes of the loops left.
    #[serde(rename = "left")]
    pub left: Vec<u32>,
    /// Triangles added.
    #[serde(rename = "triangles_added")]
    pub triangles_added: u64,
}

/// Parameters and outcome of `relic smooth`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Smooth {
    /// `laplacian` or `taubin`.
    #[serde(rename = "method")]
    pub method: String,
    /// Iterations.
    #[serde(rename = "iterations")]
    pub iterations: u32,
    /// λ.
    #[serde(rename = "factor")]
    pub factor: f64,
    /// μ (Taubin only).
    #[serde(rename = "mu", default, skip_serializing_if = "Option::is_none")]
    pub mu: Option<f64>,
    /// The region as given, if any.
    #[serde(rename = "region", default, skip_serializing_if = "Option::is_none")]
    pub region: Option<String>,
    /// Whether boundary vertices were kept in place.
    #[serde(rename = "boundary_kept")]
    pub boundary_kept: bool,
    /// Vertices allowed to move.
    #[serde(rename = "movable_vertices")]
    pub movable_vertices: u64,
    /// Vertices that moved.
    #[serde(rename = "moved_vertices")]
    pub moved_vertices: u64,
}

/// Parameters and outcome of `relic remove-islands`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RemoveIslands {
    /// Components with fewer triangles are removed.
    #[serde(rename = "min_triangles")]
    pub min_triangles: u64,
    /// Components removed.
    #[serde(rename = "removed_components")]
    pub removed_components: u64,
    /// Triangles removed.
    #[serde(rename = "removed_triangles")]
    pub removed_triangles: u64,
    /// Vertices removed.
    #[serde(rename = "removed_vertices")]
    pub removed_vertices: u64,
    /// Components kept.
    #[serde(rename = "kept_components")]
    pub kept_components: u64,
}

/// Parameters of `relic reflect`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reflect {
    /// The plane as given (`X=0`, `1,0,0,-5`).
    #[serde(rename = "plane")]
    pub plane: String,
    /// Unit normal.
    #[serde(rename = "normal")]
    pub normal: [f64; 3],
    /// Offset along the normal (mm).
    #[serde(rename = "offset")]
    pub offset: f64,
    /// Whether it mirrored back the reflection right below it in the stack, which it then
    /// removed: two equal reflections give the original bits back.
    #[serde(rename = "cancels_previous")]
    pub cancels_previous: bool,
}

/// Parses `X=0`, `Y=-2.5`, `Z=1` or `A,B,C,D` (the plane `Ax + By + Cz + D = 0`).
pub fn parse_plane(s: &str) -> Result<([f64; 3], f64), String> {
    let bad = || format!("--plane {s:?}: use X=0, Y=c, Z=c or A,B,C,D");
    if let Some((axis, c)) = s.split_once('=') {
        let k = match axis.trim().to_ascii_uppercase().as_str() {
            "X" => 0,
            "Y" => 1,
            "Z" => 2,
            _ => return Err(bad()),
        };
        let c: f64 = c.trim().parse().map_err(|_| bad())?;
        if !c.is_finite() {
            return Err(bad());
        }
        let mut n = [0.0; 3];
        n[k] = 1.0;
        return Ok((n, c));
    }
    let v: Vec<f64> =
        s.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad())?;
    if v.len() != 4 || v.iter().any(|x| !x.is_finite()) {
        return Err(bad());
    }
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if l == 0.0 {
        return Err(format!("--plane {s:?}: the normal (A, B, C) must not be zero"));
    }
    Ok(([v[0] / l, v[1] / l, v[2] / l], -v[3] / l))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A grid of `n × n` vertices (some positions twice: the first copy is the one copied),
    /// two triangles a cell.
    fn grid(n: u32, shift: f32) -> Mesh {
        let mut pos: Vec<Position> =
            (0..n * n).map(|v| [(v % n) as f32 + shift, (v / n) as f32, 1.5]).collect();
        pos.push(pos[3]);
        let mut tris = Vec::new();
        for j in 0..n - 1 {
            for i in 0..n - 1 {
                let v = j * n + i;
                tris.push([v, v + 1, v + n + 1]);
                tris.push([v, v + n + 1, v + n]);
            }
        }
        tris.push([n * n, 0, 1]);
        Mesh::new(pos, tris).expect("grid")
    }

    /// The nearest previous vertex is the same whether found by a scan (few new vertices) or
    /// by the spatial index (many), ties going to the lowest index; copies name the first
    /// vertex at a bit pattern.
    #[test]
    fn remesh_anchors_the_same_by_scan_and_by_the_spatial_index() {
        let current = grid(40, 0.0);
        // Half-integer x: two previous vertices equally near (but at the grid's edge), told apart
        // by index.
        let moved = grid(40, 0.5);
        let mut pos = current.positions().to_vec();
        let few = SCAN_AT_MOST - 1;
        pos.extend(&moved.positions()[..few]);
        let tris = current.triangles().to_vec();
        let (by_scan, added) = remesh_from(&current, Mesh::new(pos, tris.clone()).expect("few"));
        assert_eq!(added, few as u64);
        let mut pos = current.positions().to_vec();
        pos.extend(&moved.positions()[..4 * SCAN_AT_MOST]);
        let (by_tree, added) = remesh_from(&current, Mesh::new(pos, tris).expect("many"));
        assert_eq!(added, 4 * SCAN_AT_MOST as u64);
        assert_eq!(by_scan.anchors[..], by_tree.anchors[..few]);
        assert_eq!(by_scan.runs, by_tree.runs);
        // Every previous vertex copied, the duplicate of vertex 3 as vertex 3.
        let n = current.vertex_count() as u32;
        assert_eq!(by_scan.runs, vec![[0, 0, n - 1], [n - 1, 3, 1]]);
        // New vertex k sits halfway between grid vertices k and k + 1: the lower index, offset
        // +0.5 in x (the last of a row has only its left neighbour).
        for (k, &(new, near, d)) in by_tree.anchors.iter().enumerate() {
            assert_eq!((new, near, d), (n + k as u32, k as u32, [0.5, 0.0, 0.0]));
        }
    }

    #[test]
    fn exact_offsets_reproduce_the_target_bits() {
        assert_eq!(next_toward(1.0, 2.0), 1.0f32 + f32::EPSILON);
        assert!(next_toward(-1.0, 0.0) > -1.0);
        assert_eq!(next_toward(0.0, -1.0), -f32::from_bits(1));
        let mut misses = 0;
        for k in 0..20_000u32 {
            let c = (k as f32 * 0.731).sin() * 80.0;
            let t = c + ((k as f32 * 1.37).cos() * 3.0);
            match exact_offset(c, t) {
                Some(d) => assert_eq!((c + d).to_bits(), canonical_zero(t).to_bits()),
                None => misses += 1,
            }
        }
        assert!(misses < 20, "{misses} targets no offset reaches");
        // A target finer than the current coordinate's spacing cannot be reached by an offset.
        assert_eq!(exact_offset(1.0e6, 1.0e-6), None);
    }

    #[test]
    fn planes_parse() {
        assert_eq!(parse_plane("X=0"), Ok(([1.0, 0.0, 0.0], 0.0)));
        assert_eq!(parse_plane("y=-2.5"), Ok(([0.0, 1.0, 0.0], -2.5)));
        let (n, d) = parse_plane("0,0,2,-4").expect("plane");
        assert_eq!((n, d), ([0.0, 0.0, 1.0], 2.0));
        assert!(parse_plane("0,0,0,1").is_err() && parse_plane("Q=1").is_err());
    }
}
