//! The canonical object encoding: MessagePack with structs as maps (rmp-serde `to_vec_named`).
//!
//! The bytes this module writes are the bytes that are hashed; `decode(encode(x))` re-encodes to
//! the same bytes (tested), and nothing hashed contains a `HashMap`.

use super::{Object, ObjectId};

/// Returns the canonical encoding of `obj`.
pub fn encode(obj: &Object) -> Vec<u8> {
    // Encoding plain structs into a Vec cannot fail: every field type is supported.
    rmp_serde::to_vec_named(obj).expect("objects always encode")
}

/// Decodes an object, with a reason when the bytes are not a valid object.
pub fn decode(bytes: &[u8]) -> Result<Object, String> {
    rmp_serde::from_slice(bytes).map_err(|e| e.to_string())
}

/// Returns the id of encoded bytes: their blake3 hash.
pub fn id_of(bytes: &[u8]) -> ObjectId {
    ObjectId(*blake3::hash(bytes).as_bytes())
}
