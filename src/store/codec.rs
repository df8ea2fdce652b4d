//! The canonical object encoding: MessagePack with structs as maps (rmp-serde `to_vec_named`).
//!
//! The bytes this module writes are the bytes that are hashed; `decode(encode(x))` re-encodes to
//! the same bytes (tested), and nothing hashed contains a `HashMap`.
//!
//! **Bounded decoding.** Every object starts with its kind (a one-entry map whose key is the type
//! name), and every kind has a largest size ([`limit_of_kind`]): a chunk holds at most
//! [`CHUNK_ELEMENTS`](super::CHUNK_ELEMENTS) elements, the other kinds are lists of ids or small
//! records. [`limit_of_prefix`] reads the kind from an object's first bytes, so a reader can stop
//! decompressing (or refuse a download) as soon as the bytes exceed what that kind can hold, and
//! [`decode`] refuses oversized bytes before parsing them. Sequences inside an object are never
//! pre-allocated from a count they claim (serde caps its size hints), so decoding allocates at most
//! a small multiple of the bytes it is given.

use super::{Object, ObjectId};

/// The first bytes of an object that name its kind: the map header and the kind's name.
pub const PREFIX_BYTES: usize = 9;

/// The largest encoded chunk: [`CHUNK_ELEMENTS`](super::CHUNK_ELEMENTS) elements of the widest
/// kind (anchors, 20 bytes) plus its header.
pub const MAX_CHUNK_BYTES: usize = super::CHUNK_ELEMENTS * 20 + 1024;

/// The largest encoded object of any kind (a rig or pose of 10^5 segments encodes to 34 MB): nothing larger
/// is ever decompressed, read from a remote or decoded.
pub const MAX_OBJECT_BYTES: usize = 128 << 20;

/// The kinds, by their encoded names, with their largest encoded size.
const KINDS: [(&str, usize); 8] = [
    ("Chunk", MAX_CHUNK_BYTES),
    // A list of chunk ids: 65,536 chunks of each array hold 2^32 vertices.
    ("Mesh", 8 << 20),
    // Ids, axes and the reconstruction stack (runs of a remesh: 15 bytes each).
    ("State", 64 << 20),
    ("Commit", 16 << 20),
    ("OpEntry", 16 << 20),
    ("Rig", MAX_OBJECT_BYTES),
    ("Weights", 64 << 20),
    ("Pose", MAX_OBJECT_BYTES),
];

/// Returns the largest encoded size of the kind named `name` (`Chunk`, `Commit`, …).
pub fn limit_of_kind(name: &str) -> Option<usize> {
    KINDS.iter().find(|(n, _)| *n == name).map(|&(_, l)| l)
}

/// Reads the kind from the first bytes of an encoded object (at least [`PREFIX_BYTES`] of them,
/// or all of a shorter object) and returns its name and largest encoded size.
pub fn limit_of_prefix(prefix: &[u8]) -> Result<(&'static str, usize), String> {
    // A one-entry map (0x81) whose key is a short string (0xa0 | length).
    match prefix {
        [0x81, s, rest @ ..] if s & 0xe0 == 0xa0 => {
            let n = usize::from(s & 0x1f);
            let name = rest.get(..n).ok_or("it ends inside its kind")?;
            KINDS
                .iter()
                .find(|(k, _)| k.as_bytes() == name)
                .map(|&(k, l)| (k, l))
                .ok_or_else(|| format!("unknown object kind {:?}", String::from_utf8_lossy(name)))
        }
        [] => Err("it is empty".into()),
        _ => Err("it does not start with an object kind".into()),
    }
}

/// Returns the canonical encoding of `obj`.
pub fn encode(obj: &Object) -> Vec<u8> {
    // Encoding plain structs into a Vec cannot fail: every field type is supported.
    rmp_serde::to_vec_named(obj).expect("objects always encode")
}

/// Decodes an object, with a reason when the bytes are not a valid object or are larger than
/// their kind allows.
pub fn decode(bytes: &[u8]) -> Result<Object, String> {
    let (kind, limit) = limit_of_prefix(&bytes[..bytes.len().min(PREFIX_BYTES)])?;
    if bytes.len() > limit {
        return Err(format!("{} bytes, more than a {kind} object can hold ({limit})", bytes.len()));
    }
    rmp_serde::from_slice(bytes).map_err(|e| e.to_string())
}

/// A chunk decoded without copying its elements: `data` borrows the encoded bytes.
#[derive(Debug, serde::Deserialize)]
pub struct ChunkView<'a> {
    /// Format version.
    pub version: u32,
    /// What the elements are.
    pub kind: super::ChunkKind,
    /// Number of elements.
    pub count: u32,
    /// The elements' bytes, inside the encoding.
    #[serde(borrow)]
    pub data: &'a [u8],
}

/// The encoding of a chunk: a one-entry map from `Chunk` to its fields, as [`Object::Chunk`].
#[derive(serde::Deserialize)]
enum ChunkOnly<'a> {
    Chunk(#[serde(borrow)] ChunkView<'a>),
}

/// Decodes a chunk without copying its elements, or `None` when the bytes hold another kind,
/// are too large for a chunk, or do not decode this way ([`decode`] then says what they are).
pub fn decode_chunk_view(bytes: &[u8]) -> Option<ChunkView<'_>> {
    let (kind, limit) = limit_of_prefix(&bytes[..bytes.len().min(PREFIX_BYTES)]).ok()?;
    if kind != "Chunk" || bytes.len() > limit {
        return None;
    }
    match rmp_serde::from_slice::<ChunkOnly<'_>>(bytes) {
        Ok(ChunkOnly::Chunk(v)) => Some(v),
        Err(_) => None,
    }
}

/// Returns the id of encoded bytes: their blake3 hash.
pub fn id_of(bytes: &[u8]) -> ObjectId {
    ObjectId(*blake3::hash(bytes).as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_is_read_from_its_prefix() {
        let chunk = super::super::Chunk {
            version: 1,
            kind: super::super::ChunkKind::Positions,
            count: 0,
            data: vec![],
        };
        let bytes = encode(&Object::Chunk(chunk));
        assert_eq!(limit_of_prefix(&bytes[..PREFIX_BYTES]).expect("kind"), ("Chunk", MAX_CHUNK_BYTES));
        for (name, limit) in KINDS {
            let mut p = vec![0x81, 0xa0 | name.len() as u8];
            p.extend_from_slice(name.as_bytes());
            assert_eq!(limit_of_prefix(&p).expect("kind"), (name, limit));
        }
        assert!(limit_of_prefix(b"\x81\xa5Chun").is_err());
        assert!(limit_of_prefix(b"\x81\xa5Bogus").is_err());
        assert!(limit_of_prefix(b"").is_err());
        assert!(decode(b"\x92\x01\x02").is_err());
    }

    #[test]
    fn a_chunk_view_borrows_what_decode_copies() {
        let chunk = super::super::Chunk {
            version: 1,
            kind: super::super::ChunkKind::Triangles,
            count: 2,
            data: (0..24).collect(),
        };
        let bytes = encode(&Object::Chunk(chunk.clone()));
        let v = decode_chunk_view(&bytes).expect("a chunk");
        assert_eq!((v.version, v.kind, v.count, v.data), (1, chunk.kind, 2, &chunk.data[..]));
        let state = encode(&Object::State(super::super::State::of_base(super::super::MeshId(
            super::super::ObjectId([7; 32]),
        ))));
        assert!(decode_chunk_view(&state).is_none(), "another kind");
        assert!(decode_chunk_view(&bytes[..bytes.len() - 1]).is_none(), "cut short");
    }

    #[test]
    fn an_oversized_object_is_refused_before_parsing() {
        let mut bytes = vec![0x81, 0xa5];
        bytes.extend_from_slice(b"Chunk");
        bytes.resize(MAX_CHUNK_BYTES + 1, 0);
        let e = decode(&bytes).expect_err("too large");
        assert!(e.contains("more than a Chunk object can hold"), "{e}");
    }
}
