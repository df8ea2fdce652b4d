//! Every type relic stores, with its typed id. `schema/objects.md` describes their encoding.
//!
//! Each object carries a format `version`. New optional fields are added with
//! `skip_serializing_if`, so objects written before them keep their bytes and their ids.
//!
//! **Frozen encoding.** Every field and variant here names its key (`#[serde(rename)]`), so
//! renaming a Rust field changes no id (the rig's types inside [`RigObject`] and [`PoseObject`]
//! keep their derived names); these types are never printed as JSON (`--json` prints
//! the separate types of [`crate::json`]) and do not derive `JsonSchema` (ids excepted: one is
//! bytes in an object and hex in JSON, nothing else). Golden ids in
//! `tests/it/test_encoding.rs` fail on any change.

use super::{ObjectId, ObjectStore, StoreError, StoreResult};
use crate::mesh::{Mesh, ResultHash};
pub use crate::ops::Operation;
use rayon::prelude::*;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The object format version written by this relic.
pub const FORMAT_VERSION: u32 = 1;

/// The most elements (vertices, triangles) one chunk holds: 768 KiB of positions.
pub const CHUNK_ELEMENTS: usize = 1 << 16;

macro_rules! typed_id {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, JsonSchema)]
        #[serde(transparent)]
        pub struct $name(pub ObjectId);

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                self.0.fmt(f)
            }
        }

        impl std::fmt::Debug for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "{}({})", stringify!($name), self.0.to_hex())
            }
        }
    };
}

typed_id!(
    /// The id of a [`MeshObject`].
    MeshId
);
typed_id!(
    /// The id of a [`State`].
    StateId
);
typed_id!(
    /// The id of a [`Commit`].
    CommitId
);
typed_id!(
    /// The id of an [`OpEntry`] of the operation log.
    OpEntryId
);
typed_id!(
    /// The id of a [`Chunk`].
    ChunkId
);
typed_id!(
    /// The id of a [`RigObject`].
    RigId
);
typed_id!(
    /// The id of a [`WeightsObject`].
    WeightsId
);
typed_id!(
    /// The id of a [`PoseObject`].
    PoseId
);

/// Any stored object. Encoded as a one-entry map from the type name to the object.
#[allow(clippy::large_enum_variant)] // objects are decoded one at a time
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Object {
    /// A piece of a large array.
    #[serde(rename = "Chunk")]
    Chunk(Chunk),
    /// A mesh, as chunks of positions and triangles.
    #[serde(rename = "Mesh")]
    Mesh(MeshObject),
    /// What a result is computed from.
    #[serde(rename = "State")]
    State(State),
    /// One recorded step.
    #[serde(rename = "Commit")]
    Commit(Commit),
    /// One entry of the operation log.
    #[serde(rename = "OpEntry")]
    OpEntry(OpEntry),
    /// An armature with its resolved rest data.
    #[serde(rename = "Rig")]
    Rig(RigObject),
    /// Vertex weights, as chunked groups.
    #[serde(rename = "Weights")]
    Weights(WeightsObject),
    /// Pose channels with their resolved pose and deform matrices.
    #[serde(rename = "Pose")]
    Pose(PoseObject),
}

impl Object {
    /// Returns the type name used in messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            Object::Chunk(_) => "chunk",
            Object::Mesh(_) => "mesh",
            Object::State(_) => "state",
            Object::Commit(_) => "commit",
            Object::OpEntry(_) => "operation-log entry",
            Object::Rig(_) => "rig",
            Object::Weights(_) => "weights",
            Object::Pose(_) => "pose",
        }
    }

    /// Returns the ids this object refers to, in a fixed order.
    pub fn references(&self) -> Vec<ObjectId> {
        match self {
            Object::Chunk(_) => vec![],
            Object::Mesh(m) => m.positions.iter().chain(&m.triangles).map(|c| c.0).collect(),
            Object::State(s) => {
                let mut v = vec![s.base.0];
                v.extend(s.rig.iter().map(|r| r.0));
                v.extend(s.weights.iter().map(|w| w.0));
                v.extend(s.pose.iter().map(|p| p.0));
                for r in &s.recon {
                    v.extend(r.data.chunks().iter().map(|c| c.0));
                }
                v
            }
            Object::Rig(_) | Object::Pose(_) => vec![],
            Object::Weights(w) => w.groups.iter().flat_map(|g| g.chunks.iter().map(|c| c.0)).collect(),
            Object::Commit(c) => {
                let mut v: Vec<ObjectId> = c.parents.iter().map(|p| p.0).collect();
                v.push(c.state.0);
                v
            }
            Object::OpEntry(e) => {
                let mut v: Vec<ObjectId> = e.parent.iter().map(|p| p.0).collect();
                v.extend(e.undoes.iter().map(|u| u.0));
                for u in &e.updates {
                    for t in [&u.old, &u.new].into_iter().flatten() {
                        if let RefTarget::Commit(c) = t {
                            v.push(c.0);
                        }
                    }
                }
                v
            }
        }
    }
}

/// What a chunk holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ChunkKind {
    /// `f32` x, y, z little-endian per element.
    #[serde(rename = "positions")]
    Positions,
    /// `u32` a, b, c little-endian per element.
    #[serde(rename = "triangles")]
    Triangles,
    /// `u32` vertex then `f32` weight, little-endian, per element.
    #[serde(rename = "weights")]
    Weights,
    /// `u32` vertex then `f32` dx, dy, dz: a displacement.
    #[serde(rename = "offsets")]
    Offsets,
    /// `u32` vertex then `f32` x, y, z: an absolute position.
    #[serde(rename = "pins")]
    Pins,
    /// `u32` new vertex, `u32` source vertex (`u32::MAX`: none), `f32` dx, dy, dz.
    #[serde(rename = "anchors")]
    Anchors,
}

impl ChunkKind {
    /// Bytes per element.
    pub fn element_size(self) -> usize {
        match self {
            ChunkKind::Positions | ChunkKind::Triangles => 12,
            ChunkKind::Weights => 8,
            ChunkKind::Offsets | ChunkKind::Pins => 16,
            ChunkKind::Anchors => 20,
        }
    }
}

/// A piece of a large array: `count` elements as little-endian bytes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Chunk {
    /// Format version.
    #[serde(rename = "version")]
    pub version: u32,
    /// What the elements are.
    #[serde(rename = "kind")]
    pub kind: ChunkKind,
    /// Number of elements.
    #[serde(rename = "count")]
    pub count: u32,
    /// The elements' bytes.
    #[serde(rename = "data", with = "serde_bytes")]
    pub data: Vec<u8>,
}

/// A mesh: its positions and triangles as chunk lists.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MeshObject {
    /// Format version.
    #[serde(rename = "version")]
    pub version: u32,
    /// Number of vertices.
    #[serde(rename = "vertex_count")]
    pub vertex_count: u64,
    /// Number of triangles.
    #[serde(rename = "triangle_count")]
    pub triangle_count: u64,
    /// Chunks of positions, in order.
    #[serde(rename = "positions")]
    pub positions: Vec<ChunkId>,
    /// Chunks of triangles, in order.
    #[serde(rename = "triangles")]
    pub triangles: Vec<ChunkId>,
}

/// What a commit's result is computed from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Format version.
    #[serde(rename = "version")]
    pub version: u32,
    /// The delineated mesh.
    #[serde(rename = "base")]
    pub base: MeshId,
    /// The armature.
    #[serde(rename = "rig", default, skip_serializing_if = "Option::is_none")]
    pub rig: Option<RigId>,
    /// The vertex weights.
    #[serde(rename = "weights", default, skip_serializing_if = "Option::is_none")]
    pub weights: Option<WeightsId>,
    /// The pose (one channel per segment of `rig`).
    #[serde(rename = "pose", default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<PoseId>,
    /// The anatomical frame used to word measurements.
    #[serde(rename = "axes", default, skip_serializing_if = "Option::is_none")]
    pub axes: Option<Axes>,
    /// The reconstruction stack, applied in order to the armature-deformed mesh.
    #[serde(rename = "recon", default, skip_serializing_if = "Vec::is_empty")]
    pub recon: Vec<crate::ops::recon::ReconStep>,
}

impl State {
    /// A state of only a base mesh.
    pub fn of_base(base: MeshId) -> State {
        State {
            version: FORMAT_VERSION,
            base,
            rig: None,
            weights: None,
            pose: None,
            axes: None,
            recon: Vec::new(),
        }
    }
}

/// The anatomical frame: which armature axis points anteriorly, dorsally and laterally.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Axes {
    /// Unit vector pointing anteriorly (armature space).
    #[serde(rename = "anterior")]
    pub anterior: [f32; 3],
    /// Unit vector pointing dorsally.
    #[serde(rename = "dorsal")]
    pub dorsal: [f32; 3],
    /// Unit vector pointing laterally (away from the midline).
    #[serde(rename = "lateral")]
    pub lateral: [f32; 3],
}

/// Where an imported file came from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Source {
    /// File name, without its folder.
    #[serde(rename = "file")]
    pub file: String,
    /// blake3 of the file's bytes.
    #[serde(rename = "blake3")]
    pub blake3: String,
}

/// An armature: segments, object matrices and the rest data Blender derives from them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RigObject {
    /// Format version.
    #[serde(rename = "version")]
    pub version: u32,
    /// The rig; matrices are column-major (Blender's memory order).
    #[serde(rename = "rig")]
    pub rig: crate::rig::Rig,
    /// The file it was imported from, if any.
    #[serde(rename = "source", default, skip_serializing_if = "Option::is_none")]
    pub source: Option<Source>,
}

/// One vertex group, chunked.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupObject {
    /// Its name.
    #[serde(rename = "name")]
    pub name: String,
    /// Number of entries.
    #[serde(rename = "count")]
    pub count: u64,
    /// Chunks of `(u32 vertex, f32 weight)`.
    #[serde(rename = "chunks")]
    pub chunks: Vec<ChunkId>,
}

/// Vertex weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WeightsObject {
    /// Format version.
    #[serde(rename = "version")]
    pub version: u32,
    /// Vertices of the mesh they weigh.
    #[serde(rename = "vertex_count")]
    pub vertex_count: u64,
    /// Groups in summation order.
    #[serde(rename = "groups")]
    pub groups: Vec<GroupObject>,
    /// The file they were imported from, if any.
    #[serde(rename = "source", default, skip_serializing_if = "Option::is_none")]
    pub source: Option<Source>,
}

/// Pose channels and the matrices resolved from them when they were recorded.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PoseObject {
    /// Format version.
    #[serde(rename = "version")]
    pub version: u32,
    /// One channel per segment, rig order.
    #[serde(rename = "channels")]
    pub channels: Vec<crate::rig::Channel>,
    /// Pose matrices (column-major), rig order.
    #[serde(rename = "pose")]
    pub pose: Vec<crate::rig::math::M4>,
    /// Deform matrices (column-major), rig order: what evaluation applies.
    #[serde(rename = "deform")]
    pub deform: Vec<crate::rig::math::M4>,
}

/// Who made a commit.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Signature {
    /// Name.
    #[serde(rename = "name")]
    pub name: String,
    /// E-mail address, when known.
    #[serde(rename = "email", default, skip_serializing_if = "Option::is_none")]
    pub email: Option<String>,
}

impl std::fmt::Display for Signature {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.email {
            Some(e) => write!(f, "{} <{}>", self.name, e),
            None => f.write_str(&self.name),
        }
    }
}

/// A point in time: seconds since 1970-01-01 UTC and the author's UTC offset.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Timestamp {
    /// Seconds since the Unix epoch.
    #[serde(rename = "seconds")]
    pub seconds: i64,
    /// The local time's offset from UTC in minutes.
    #[serde(rename = "offset_minutes")]
    pub offset_minutes: i32,
}

/// One recorded step: parents, op, state, result hash, author, time, message, relic version.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Commit {
    /// Format version.
    #[serde(rename = "version")]
    pub version: u32,
    /// Parent commits (none for the delineation, two for a merge).
    #[serde(rename = "parents")]
    pub parents: Vec<CommitId>,
    /// The step.
    #[serde(rename = "op")]
    pub op: Operation,
    /// The state after the step.
    #[serde(rename = "state")]
    pub state: StateId,
    /// The canonical hash of the evaluated state.
    #[serde(rename = "result")]
    pub result: ResultHash,
    /// Who recorded it.
    #[serde(rename = "author")]
    pub author: Signature,
    /// When.
    #[serde(rename = "time")]
    pub time: Timestamp,
    /// Why.
    #[serde(rename = "message")]
    pub message: String,
    /// The relic version that recorded it.
    #[serde(rename = "relic_version")]
    pub relic_version: String,
}

/// What a ref points at.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum RefTarget {
    /// A commit.
    #[serde(rename = "commit")]
    Commit(CommitId),
    /// Another ref (`HEAD` → `refs/heads/main`).
    #[serde(rename = "symbolic")]
    Symbolic(String),
}

/// One ref's move in an operation-log entry.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RefUpdate {
    /// The ref (`HEAD`, `refs/heads/main`, `refs/tags/v1`).
    #[serde(rename = "name")]
    pub name: String,
    /// Its value before (none: it did not exist).
    #[serde(rename = "old")]
    pub old: Option<RefTarget>,
    /// Its value after (none: deleted).
    #[serde(rename = "new")]
    pub new: Option<RefTarget>,
}

/// One command that moved refs: what `relic undo` takes back.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OpEntry {
    /// Format version.
    #[serde(rename = "version")]
    pub version: u32,
    /// The previous entry.
    #[serde(rename = "parent")]
    pub parent: Option<OpEntryId>,
    /// When.
    #[serde(rename = "time")]
    pub time: Timestamp,
    /// Who.
    #[serde(rename = "author")]
    pub author: Signature,
    /// The command, as typed (`relic pose seg2 --translate 1,0,0`).
    #[serde(rename = "command")]
    pub command: String,
    /// Every ref it moved.
    #[serde(rename = "updates")]
    pub updates: Vec<RefUpdate>,
    /// The entry this one takes back (`relic undo`).
    #[serde(rename = "undoes", default, skip_serializing_if = "Option::is_none")]
    pub undoes: Option<OpEntryId>,
    /// A bisection's move of HEAD, which `relic undo` passes over.
    #[serde(rename = "transient", default, skip_serializing_if = "std::ops::Not::not")]
    pub transient: bool,
}

macro_rules! typed_read {
    ($fn_name:ident, $variant:ident, $ty:ty, $id:ty, $what:literal) => {
        /// Reads and verifies the object of that id, checking its type.
        pub fn $fn_name(store: &dyn ObjectStore, id: &$id) -> StoreResult<$ty> {
            match store.read(&id.0)? {
                Object::$variant(x) => Ok(x),
                other => Err(StoreError::WrongType { id: id.0, expected: $what, found: other.type_name() }),
            }
        }
    };
}

typed_read!(read_commit, Commit, Commit, CommitId, "commit");
typed_read!(read_state, State, State, StateId, "state");
typed_read!(read_mesh_object, Mesh, MeshObject, MeshId, "mesh");
typed_read!(read_chunk, Chunk, Chunk, ChunkId, "chunk");
typed_read!(read_op_entry, OpEntry, OpEntry, OpEntryId, "operation-log entry");
typed_read!(read_rig, Rig, RigObject, RigId, "rig");
typed_read!(read_weights_object, Weights, WeightsObject, WeightsId, "weights");
typed_read!(read_pose, Pose, PoseObject, PoseId, "pose");

/// Writes a state; returns its id.
pub fn write_state(store: &dyn ObjectStore, state: &State) -> StoreResult<StateId> {
    store.write(&Object::State(state.clone())).map(StateId)
}

/// Writes a commit; returns its id.
pub fn write_commit(store: &dyn ObjectStore, commit: &Commit) -> StoreResult<CommitId> {
    store.write(&Object::Commit(commit.clone())).map(CommitId)
}

/// Stores elements as chunks of `kind`; returns their count and chunk ids.
pub fn write_elements<T: Sync>(
    store: &dyn ObjectStore,
    items: &[T],
    kind: ChunkKind,
    bytes_of: impl Fn(&T, &mut Vec<u8>) + Sync,
) -> StoreResult<(u64, Vec<ChunkId>)> {
    let objs = chunk_objects(items, kind, bytes_of);
    let ids = objs.par_iter().map(|o| store.write(o).map(ChunkId)).collect::<StoreResult<Vec<_>>>()?;
    Ok((items.len() as u64, ids))
}

/// Reads elements of `kind` back from chunks, checking kinds and the total `count`.
pub fn read_elements<T: Send + Copy + Default>(
    store: &dyn ObjectStore,
    ids: &[ChunkId],
    kind: ChunkKind,
    count: u64,
    decode: impl Fn(&[u8]) -> T + Sync,
) -> StoreResult<Vec<T>> {
    let owner = ids.first().map(|c| c.0).unwrap_or(ObjectId([0; 32]));
    read_into(store, ids, kind, count, owner, decode)
}

/// How many chunks are read at once: one per thread, so that their bytes (at most 768 KiB of
/// elements each) stay a small part of the array they fill.
fn window() -> usize {
    rayon::current_num_threads().clamp(2, 16)
}

/// A chunk's elements: borrowed from its encoding, or (for an encoding that does not borrow)
/// decoded on their own.
enum Elements<'a> {
    Borrowed(&'a [u8]),
    Owned(Vec<u8>),
}

impl Elements<'_> {
    fn bytes(&self) -> &[u8] {
        match self {
            Elements::Borrowed(b) => b,
            Elements::Owned(v) => v,
        }
    }
}

/// Decodes the encoded chunk `bytes` of `id`, checking its kind and size.
fn elements_of<'a>(bytes: &'a [u8], id: &ChunkId, kind: ChunkKind) -> StoreResult<(u32, Elements<'a>)> {
    let (k, count, data) = match super::codec::decode_chunk_view(bytes) {
        Some(v) => (v.kind, v.count, Elements::Borrowed(v.data)),
        None => match super::codec::decode(bytes)
            .map_err(|reason| StoreError::Corrupt { id: id.0, reason })?
        {
            Object::Chunk(c) => (c.kind, c.count, Elements::Owned(c.data)),
            other => {
                return Err(StoreError::WrongType { id: id.0, expected: "chunk", found: other.type_name() });
            }
        },
    };
    if k != kind
        || count as usize > CHUNK_ELEMENTS
        || data.bytes().len() != count as usize * kind.element_size()
    {
        return Err(StoreError::Corrupt {
            id: id.0,
            reason: format!("not a {kind:?} chunk of {count} elements"),
        });
    }
    Ok((count, data))
}

/// Reads the `count` elements of `kind` that the chunks `ids` hold straight into one vector: a
/// window of chunks at a time is read, verified and decompressed in parallel, then decoded in
/// parallel into its place, so besides the result only that window's bytes are held.
///
/// The result is reserved from `count` only when the chunks can hold that many, and as address
/// space: its pages are touched only as verified chunks fill them, so a forged count costs no
/// memory. When the chunks do not hold `count` elements, [`read_checked_chunks`] says how many
/// they hold.
fn read_into<T: Send + Copy + Default>(
    store: &dyn ObjectStore,
    ids: &[ChunkId],
    kind: ChunkKind,
    count: u64,
    owner: ObjectId,
    decode: impl Fn(&[u8]) -> T + Sync,
) -> StoreResult<Vec<T>> {
    let size = kind.element_size();
    let mut out: Vec<T> = Vec::new();
    let wrong_count = || -> StoreResult<Vec<T>> {
        read_checked_chunks(store, ids, kind, count, owner)?;
        Err(StoreError::Corrupt {
            id: owner,
            reason: format!("its {count} {kind:?} elements do not fit in this machine's memory"),
        })
    };
    let plausible = count <= ids.len() as u64 * CHUNK_ELEMENTS as u64
        && usize::try_from(count).is_ok_and(|n| out.try_reserve_exact(n).is_ok());
    if !plausible {
        return wrong_count();
    }
    for window in ids.chunks(window()) {
        let encoded: Vec<Vec<u8>> =
            window.par_iter().map(|c| store.read_chunk_bytes(&c.0)).collect::<StoreResult<_>>()?;
        let parts = encoded
            .iter()
            .zip(window)
            .map(|(b, c)| elements_of(b, c, kind))
            .collect::<StoreResult<Vec<_>>>()?;
        let n: usize = parts.iter().map(|(c, _)| *c as usize).sum();
        if (out.len() + n) as u64 > count {
            return wrong_count();
        }
        let start = out.len();
        out.resize(start + n, T::default());
        let mut rest = &mut out[start..];
        let mut places = Vec::with_capacity(parts.len());
        for (c, data) in &parts {
            let (here, after) = rest.split_at_mut(*c as usize);
            places.push((here, data.bytes()));
            rest = after;
        }
        places.into_par_iter().for_each(|(dst, data)| {
            for (d, e) in dst.iter_mut().zip(data.chunks_exact(size)) {
                *d = decode(e);
            }
        });
    }
    if out.len() as u64 != count {
        return wrong_count();
    }
    Ok(out)
}

/// Reads chunks of `kind`, checking each one's kind and size and that together they hold
/// `count` elements — before anything is allocated from `count`.
fn read_checked_chunks(
    store: &dyn ObjectStore,
    ids: &[ChunkId],
    kind: ChunkKind,
    count: u64,
    owner: ObjectId,
) -> StoreResult<Vec<Chunk>> {
    let chunks: Vec<Chunk> = ids.par_iter().map(|c| read_chunk(store, c)).collect::<StoreResult<_>>()?;
    let mut sum = 0u64;
    for (c, cid) in chunks.iter().zip(ids) {
        if c.kind != kind
            || c.count as usize > CHUNK_ELEMENTS
            || c.data.len() != c.count as usize * kind.element_size()
        {
            return Err(StoreError::Corrupt {
                id: cid.0,
                reason: format!("not a {kind:?} chunk of {} elements", c.count),
            });
        }
        sum += u64::from(c.count);
    }
    if sum != count {
        return Err(StoreError::Corrupt {
            id: owner,
            reason: format!("its {kind:?} chunks hold {sum} elements, it says {count}"),
        });
    }
    Ok(chunks)
}

fn chunk_objects<T: Sync>(
    items: &[T],
    kind: ChunkKind,
    bytes_of: impl Fn(&T, &mut Vec<u8>) + Sync,
) -> Vec<Object> {
    items
        .par_chunks(CHUNK_ELEMENTS)
        .map(|part| {
            let mut data = Vec::with_capacity(part.len() * kind.element_size());
            for x in part {
                bytes_of(x, &mut data);
            }
            Object::Chunk(Chunk { version: FORMAT_VERSION, kind, count: part.len() as u32, data })
        })
        .collect()
}

/// Stores `mesh` as chunks plus a [`MeshObject`]; returns its id. Chunks are written in parallel.
pub fn write_mesh(store: &dyn ObjectStore, mesh: &Mesh) -> StoreResult<MeshId> {
    let pos = chunk_objects(mesh.positions(), ChunkKind::Positions, |p, out| {
        for c in p {
            out.extend_from_slice(&c.to_le_bytes());
        }
    });
    let tri = chunk_objects(mesh.triangles(), ChunkKind::Triangles, |t, out| {
        for i in t {
            out.extend_from_slice(&i.to_le_bytes());
        }
    });
    let write_all = |objs: Vec<Object>| -> StoreResult<Vec<ChunkId>> {
        objs.par_iter().map(|o| store.write(o).map(ChunkId)).collect()
    };
    let obj = MeshObject {
        version: FORMAT_VERSION,
        vertex_count: mesh.vertex_count() as u64,
        triangle_count: mesh.triangle_count() as u64,
        positions: write_all(pos)?,
        triangles: write_all(tri)?,
    };
    store.write(&Object::Mesh(obj)).map(MeshId)
}

/// Reads a mesh back, checking chunk kinds, sizes, counts and the mesh invariant. Positions and
/// triangles are decoded chunk by chunk straight into the mesh ([`read_into`]).
pub fn read_mesh(store: &dyn ObjectStore, id: &MeshId) -> StoreResult<Mesh> {
    let obj = read_mesh_object(store, id)?;
    let corrupt = |reason: String| StoreError::Corrupt { id: id.0, reason };
    let positions = read_into(store, &obj.positions, ChunkKind::Positions, obj.vertex_count, id.0, |e| {
        let f = |k: usize| f32::from_le_bytes([e[k], e[k + 1], e[k + 2], e[k + 3]]);
        [f(0), f(4), f(8)]
    })?;
    let triangles = read_into(store, &obj.triangles, ChunkKind::Triangles, obj.triangle_count, id.0, |e| {
        let u = |k: usize| u32::from_le_bytes([e[k], e[k + 1], e[k + 2], e[k + 3]]);
        [u(0), u(4), u(8)]
    })?;
    Mesh::new(positions, triangles).map_err(|e| corrupt(e.to_string()))
}

/// Writes a rig; returns its id.
pub fn write_rig(store: &dyn ObjectStore, rig: &RigObject) -> StoreResult<RigId> {
    store.write(&Object::Rig(rig.clone())).map(RigId)
}

/// Writes a pose; returns its id.
pub fn write_pose(store: &dyn ObjectStore, pose: &PoseObject) -> StoreResult<PoseId> {
    store.write(&Object::Pose(pose.clone())).map(PoseId)
}

/// Stores weights as chunked groups; returns the id.
pub fn write_weights(
    store: &dyn ObjectStore,
    weights: &crate::rig::Weights,
    vertex_count: usize,
    source: Option<Source>,
) -> StoreResult<WeightsId> {
    let mut groups = Vec::with_capacity(weights.groups.len());
    for g in &weights.groups {
        let objs = chunk_objects(&g.weights, ChunkKind::Weights, |&(v, w), out| {
            out.extend_from_slice(&v.to_le_bytes());
            out.extend_from_slice(&w.to_le_bytes());
        });
        let chunks = objs.par_iter().map(|o| store.write(o).map(ChunkId)).collect::<StoreResult<Vec<_>>>()?;
        groups.push(GroupObject { name: g.name.clone(), count: g.weights.len() as u64, chunks });
    }
    let obj = WeightsObject { version: FORMAT_VERSION, vertex_count: vertex_count as u64, groups, source };
    store.write(&Object::Weights(obj)).map(WeightsId)
}

/// Reads weights back, checking chunk kinds and counts.
pub fn read_weights(
    store: &dyn ObjectStore,
    id: &WeightsId,
) -> StoreResult<(crate::rig::Weights, WeightsObject)> {
    let obj = read_weights_object(store, id)?;
    let mut groups = Vec::with_capacity(obj.groups.len());
    for g in &obj.groups {
        let weights = read_elements(store, &g.chunks, ChunkKind::Weights, g.count, |e| {
            (u32::from_le_bytes([e[0], e[1], e[2], e[3]]), f32::from_le_bytes([e[4], e[5], e[6], e[7]]))
        })?;
        groups.push(crate::rig::Group { name: g.name.clone(), weights });
    }
    Ok((crate::rig::Weights { groups }, obj))
}
