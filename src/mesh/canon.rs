//! The canonical result hash: blake3 over a documented byte encoding of a mesh.
//!
//! The encoding (see `schema/objects.md`) is a 20-byte header — the ASCII bytes `RELICMSH`,
//! then the format version, the vertex count and the triangle count as `u32` little-endian —
//! followed by every position as three `f32` little-endian (with `-0.0` written as `+0.0`) and
//! every triangle as three `u32` little-endian. Anyone can recompute it from an exported file.

use super::{Mesh, canonical_zero};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::fmt;

/// The magic bytes that open the canonical mesh encoding.
pub const MAGIC: &[u8; 8] = b"RELICMSH";
/// The version of the canonical mesh encoding.
pub const CANON_VERSION: u32 = 1;

/// The blake3 hash of a mesh's canonical encoding.
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ResultHash(pub [u8; 32]);

impl ResultHash {
    /// Returns the 64 lower-case hex digits.
    pub fn to_hex(&self) -> String {
        crate::store::hex(&self.0)
    }

    /// Parses 64 hex digits.
    pub fn from_hex(s: &str) -> Option<Self> {
        crate::store::parse_hex32(s).map(ResultHash)
    }
}

impl fmt::Display for ResultHash {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.to_hex())
    }
}

impl fmt::Debug for ResultHash {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ResultHash({})", self.to_hex())
    }
}

impl Serialize for ResultHash {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        if s.is_human_readable() { s.serialize_str(&self.to_hex()) } else { s.serialize_bytes(&self.0) }
    }
}

impl<'de> Deserialize<'de> for ResultHash {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        crate::store::deserialize_hash32(d).map(ResultHash)
    }
}

impl schemars::JsonSchema for ResultHash {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "ResultHash".into()
    }
    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "type": "string",
            "pattern": "^[0-9a-f]{64}$",
            "description": "blake3 of the canonical mesh encoding (schema/objects.md), 64 hex digits"
        })
    }
}

/// Writes the canonical encoding of `mesh` to `out`, in pieces of at most 64 KiB.
pub fn write_canonical(mesh: &Mesh, out: &mut dyn FnMut(&[u8])) {
    let mut header = [0u8; 20];
    header[..8].copy_from_slice(MAGIC);
    header[8..12].copy_from_slice(&CANON_VERSION.to_le_bytes());
    header[12..16].copy_from_slice(&(mesh.vertex_count() as u32).to_le_bytes());
    header[16..20].copy_from_slice(&(mesh.triangle_count() as u32).to_le_bytes());
    out(&header);
    let mut buf = Vec::with_capacity(1 << 16);
    for p in mesh.positions() {
        for &c in p {
            buf.extend_from_slice(&canonical_zero(c).to_le_bytes());
        }
        if buf.len() >= (1 << 16) - 12 {
            out(&buf);
            buf.clear();
        }
    }
    for t in mesh.triangles() {
        for &i in t {
            buf.extend_from_slice(&i.to_le_bytes());
        }
        if buf.len() >= (1 << 16) - 12 {
            out(&buf);
            buf.clear();
        }
    }
    out(&buf);
}

/// Returns the canonical result hash of `mesh`.
pub fn result_hash(mesh: &Mesh) -> ResultHash {
    let mut hasher = blake3::Hasher::new();
    write_canonical(mesh, &mut |bytes| {
        hasher.update(bytes);
    });
    ResultHash(*hasher.finalize().as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The worked example of `schema/objects.md`: one triangle.
    #[test]
    fn worked_example() {
        let mesh = Mesh::new(vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, -0.0]], vec![[0, 1, 2]])
            .expect("valid mesh");
        let mut bytes = Vec::new();
        write_canonical(&mesh, &mut |b| bytes.extend_from_slice(b));
        assert_eq!(bytes.len(), 20 + 36 + 12);
        assert_eq!(&bytes[..8], b"RELICMSH");
        assert_eq!(bytes[8..20], [1, 0, 0, 0, 3, 0, 0, 0, 1, 0, 0, 0]);
        // 1.0f32 is 0x3f800000, little-endian 00 00 80 3f.
        assert_eq!(bytes[32..36], [0, 0, 0x80, 0x3f]);
        assert_eq!(bytes[56..68], [0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0]);
        assert_eq!(result_hash(&mesh).to_hex(), blake3::hash(&bytes).to_hex().as_str());
    }
}
