//! Operations: the recorded steps, as plain data, and the evaluation of a state.
//!
//! **Invariant:** evaluation is a pure function of the stored objects and uses only
//! addition, subtraction, multiplication, division and square root in a fixed order (DESIGN.md section 3); any transcendental value an operation
//! needs is computed when it is recorded and stored in it.

use crate::mesh::Mesh;
use crate::store::{self, ObjectStore, State, StoreResult};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// One recorded step. Encoded with its `kind` beside its parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Operation {
    /// The import of the delineated mesh: the root of every history.
    Delineation(Delineation),
}

/// Parameters of the delineation: where the base mesh came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Delineation {
    /// The file name the mesh was imported from (without its folder).
    pub source: String,
    /// blake3 of the source file's bytes, 64 hex digits.
    pub source_blake3: String,
    /// Size of the source file in bytes.
    pub source_bytes: u64,
    /// `stl`, `ply` or `obj`.
    pub format: String,
    /// The file's encoding (`binary`, `ascii`, `binary_little_endian`, `binary_big_endian`).
    pub encoding: String,
    /// The specimen's name, when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub specimen: Option<String>,
    /// Units of the coordinates (`mm` by default).
    pub units: String,
    /// Number of vertices imported.
    pub vertices: u64,
    /// Number of triangles imported.
    pub triangles: u64,
    /// For STL: triangle corners before welding bit-identical positions.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub welded_corners: Option<u64>,
}

impl Operation {
    /// Returns the op's kind as it appears in `relic log`.
    pub fn kind(&self) -> &'static str {
        match self {
            Operation::Delineation(_) => "delineation",
        }
    }

    /// Returns a one-line description in the user's words.
    pub fn summary(&self) -> String {
        match self {
            Operation::Delineation(d) => format!(
                "delineation: {} ({} vertices, {} triangles{})",
                d.source,
                d.vertices,
                d.triangles,
                d.specimen.as_ref().map(|s| format!(", specimen {s}")).unwrap_or_default()
            ),
        }
    }
}

/// Evaluates `state`: the reconstruction stack applied to the armature-deformed base mesh.
pub fn evaluate(store: &dyn ObjectStore, state: &State) -> StoreResult<Mesh> {
    store::read_mesh(store, &state.base)
}
