//! The triangle mesh relic works on, its canonical result hash and its measurements.
//!
//! **Invariant:** a [`Mesh`] has only finite positions, no `-0.0` coordinate and only triangle
//! indices below its vertex count. Every constructor checks it; nothing else in relic rechecks.

mod canon;
pub mod distance;
pub mod fill;
pub mod intersect;
mod metrics;
pub mod smooth;
pub mod tension;
pub mod topology;

pub use canon::{ResultHash, result_hash, write_canonical};
pub use metrics::{
    MeshStats, StlWeld, edge_use_counts, stats, stl_weld, surface_area, triangle_area, vertex_components,
};

use thiserror::Error;

/// A vertex position: `x`, `y`, `z` in the specimen's units (millimetres by default).
pub type Position = [f32; 3];
/// A triangle: three vertex indices, counter-clockwise seen from outside.
pub type Triangle = [u32; 3];

/// An error in mesh data, naming the offending vertex or triangle.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum MeshError {
    /// A coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate ({value})")]
    NonFinite {
        /// Index of the vertex.
        vertex: usize,
        /// The offending value.
        value: f32,
    },
    /// A triangle refers to a vertex that does not exist.
    #[error("triangle {triangle} refers to vertex {index}, but the mesh has {vertex_count} vertices")]
    IndexOutOfRange {
        /// Index of the triangle.
        triangle: usize,
        /// The offending vertex index.
        index: u64,
        /// Number of vertices in the mesh.
        vertex_count: usize,
    },
    /// The mesh has no triangle.
    #[error("the mesh has no triangles")]
    NoTriangles,
    /// More vertices than a `u32` index can address.
    #[error("the mesh has {0} vertices, more than relic's 32-bit indices address")]
    TooManyVertices(usize),
}

/// A triangle mesh with `f32` positions and `u32` triangles.
///
/// The triangles are shared: a mesh made from another by moving its vertices
/// ([`Mesh::with_positions`], [`Mesh::update_positions`], a clone) holds the same triangle list,
/// not a copy.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    positions: Vec<Position>,
    triangles: std::sync::Arc<Vec<Triangle>>,
}

/// Returns `v` with `-0.0` replaced by `+0.0`; every other value unchanged.
#[inline]
pub fn canonical_zero(v: f32) -> f32 {
    if v == 0.0 { 0.0 } else { v }
}

impl Mesh {
    /// Builds a mesh, checking the [module invariant](self) and turning `-0.0` into `+0.0`.
    pub fn new(mut positions: Vec<Position>, triangles: Vec<Triangle>) -> Result<Self, MeshError> {
        if positions.len() > u32::MAX as usize {
            return Err(MeshError::TooManyVertices(positions.len()));
        }
        canonical_positions(&mut positions)?;
        if triangles.is_empty() {
            return Err(MeshError::NoTriangles);
        }
        let n = positions.len();
        // The first triangle (and its first corner) out of range, found in parallel, a block of
        // triangles per task.
        use rayon::prelude::*;
        const BLOCK: usize = 1 << 14;
        let bad = triangles.par_chunks(BLOCK).enumerate().find_map_first(|(b, block)| {
            block.iter().position(|tri| tri.iter().any(|&i| i as usize >= n)).map(|k| b * BLOCK + k)
        });
        if let Some(t) = bad {
            let index = triangles[t].into_iter().find(|&i| i as usize >= n).unwrap_or_default();
            return Err(MeshError::IndexOutOfRange { triangle: t, index: u64::from(index), vertex_count: n });
        }
        Ok(Mesh { positions, triangles: std::sync::Arc::new(triangles) })
    }

    /// Returns the vertex positions in vertex order.
    pub fn positions(&self) -> &[Position] {
        &self.positions
    }

    /// Returns the triangles in file order.
    pub fn triangles(&self) -> &[Triangle] {
        &self.triangles
    }

    /// Returns the number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Returns the number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// Replaces the positions with ones computed from the current ones, keeping the triangles.
    ///
    /// Fails when `f` produces a non-finite coordinate; `-0.0` becomes `+0.0`.
    pub fn map_positions(&self, f: impl Fn(usize, Position) -> Position + Sync) -> Result<Mesh, MeshError> {
        use rayon::prelude::*;
        let positions: Vec<Position> = self.positions.par_iter().enumerate().map(|(i, &p)| f(i, p)).collect();
        self.with_positions(positions)
    }

    /// Returns a mesh with new positions (one per vertex) and the same triangles.
    ///
    /// Fails when a coordinate is non-finite; `-0.0` becomes `+0.0`.
    pub fn with_positions(&self, mut positions: Vec<Position>) -> Result<Mesh, MeshError> {
        assert_eq!(positions.len(), self.positions.len(), "one position per vertex");
        canonical_positions(&mut positions)?;
        Ok(Mesh { positions, triangles: self.triangles.clone() })
    }

    /// Moves the vertices in place with `f`, keeping the triangles: no second position buffer.
    ///
    /// Fails when a coordinate becomes non-finite; `-0.0` becomes `+0.0`.
    pub fn update_positions(mut self, f: impl FnOnce(&mut [Position])) -> Result<Mesh, MeshError> {
        f(&mut self.positions);
        canonical_positions(&mut self.positions)?;
        Ok(self)
    }

    /// Splits the mesh into its positions and triangles (copying the triangles only when
    /// another mesh shares them).
    pub fn into_parts(self) -> (Vec<Position>, Vec<Triangle>) {
        (self.positions, std::sync::Arc::unwrap_or_clone(self.triangles))
    }

    /// [`Mesh::into_parts`] with room for `extra` more triangles: the list is grown once, to
    /// exactly that size (a shared list is copied straight into it).
    pub fn into_parts_with_room(self, extra: usize) -> (Vec<Position>, Vec<Triangle>) {
        let triangles = match std::sync::Arc::try_unwrap(self.triangles) {
            Ok(mut t) => {
                t.reserve_exact(extra);
                t
            }
            Err(shared) => {
                let mut t = Vec::with_capacity(shared.len() + extra);
                t.extend_from_slice(&shared);
                t
            }
        };
        (self.positions, triangles)
    }

    /// Returns the positions, dropping this mesh's hold on the triangles.
    pub fn into_positions(self) -> Vec<Position> {
        self.positions
    }

    /// Returns, per vertex, whether some triangle uses it.
    pub fn vertices_used(&self) -> Vec<bool> {
        let mut used = vec![false; self.positions.len()];
        for t in self.triangles.iter() {
            for &i in t {
                used[i as usize] = true;
            }
        }
        used
    }

    /// Returns whether the vertex order is the one a binary STL export reproduces on import:
    /// every vertex used, and first used in vertex order.
    pub fn is_stl_order(&self) -> bool {
        let mut next = 0u32;
        for t in self.triangles.iter() {
            for &i in t {
                if i == next {
                    next += 1;
                } else if i > next {
                    return false;
                }
            }
        }
        next as usize == self.positions.len()
    }

    /// The mesh an STL export of this one reads back as: STL stores only triangle corners, so
    /// unused vertices vanish and vertices at bit-identical positions weld into one (in
    /// first-use order, as relic's STL reader does).
    pub fn stl_round_trip(&self) -> Mesh {
        let mut index: std::collections::HashMap<[u32; 3], u32> = std::collections::HashMap::new();
        let mut positions: Vec<Position> = Vec::new();
        let triangles = self
            .triangles
            .iter()
            .map(|t| {
                t.map(|i| {
                    let p = self.positions[i as usize];
                    *index.entry(p.map(f32::to_bits)).or_insert_with(|| {
                        positions.push(p);
                        (positions.len() - 1) as u32
                    })
                })
            })
            .collect();
        // Positions and indices come from a valid mesh, so the invariants hold.
        Mesh { positions, triangles: std::sync::Arc::new(triangles) }
    }
}

/// Checks that every coordinate is finite (naming the first vertex that is not) and turns
/// `-0.0` into `+0.0`; in parallel, blocks of vertices at a time.
fn canonical_positions(positions: &mut [Position]) -> Result<(), MeshError> {
    use rayon::prelude::*;
    const BLOCK: usize = 1 << 14;
    let first_bad = positions
        .par_chunks_mut(BLOCK)
        .enumerate()
        .filter_map(|(b, block)| {
            let mut bad = None;
            for (k, p) in block.iter_mut().enumerate() {
                for c in p.iter_mut() {
                    if !c.is_finite() {
                        bad.get_or_insert(MeshError::NonFinite { vertex: b * BLOCK + k, value: *c });
                    }
                    *c = canonical_zero(*c);
                }
                if bad.is_some() {
                    break;
                }
            }
            bad
        })
        .min_by_key(|e| match e {
            MeshError::NonFinite { vertex, .. } => *vertex,
            _ => usize::MAX,
        });
    first_bad.map_or(Ok(()), Err)
}

/// A vertex farther than this from its delineated position counts as moved (mm): above the
/// float32 rounding a rest pose leaves (a few 1e-6 mm), far below any real step.
pub const MOVED_TOLERANCE_MM: f64 = 1e-4;

/// Counts the vertices of `result` farther than [`MOVED_TOLERANCE_MM`] from their position in
/// `base` (the two share their vertices).
pub fn moved_vertices(base: &Mesh, result: &Mesh) -> usize {
    base.positions()
        .iter()
        .zip(result.positions())
        .filter(|(a, b)| {
            (0..3).map(|k| (f64::from(a[k]) - f64::from(b[k])).powi(2)).sum::<f64>()
                > MOVED_TOLERANCE_MM * MOVED_TOLERANCE_MM
        })
        .count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_meshes() {
        let p = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
        assert_eq!(Mesh::new(p.clone(), vec![]), Err(MeshError::NoTriangles));
        assert!(matches!(
            Mesh::new(p.clone(), vec![[0, 1, 3]]),
            Err(MeshError::IndexOutOfRange { triangle: 0, index: 3, .. })
        ));
        let mut q = p.clone();
        q[1][2] = f32::NAN;
        assert!(matches!(Mesh::new(q, vec![[0, 1, 2]]), Err(MeshError::NonFinite { vertex: 1, .. })));
        let mut z = p;
        z[0][0] = -0.0;
        let m = Mesh::new(z, vec![[0, 1, 2]]).expect("valid mesh");
        assert_eq!(m.positions()[0][0].to_bits(), 0);
    }

    #[test]
    fn stl_order() {
        let p = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]];
        assert!(Mesh::new(p.clone(), vec![[0, 1, 2], [2, 1, 3]]).expect("mesh").is_stl_order());
        assert!(!Mesh::new(p.clone(), vec![[0, 2, 1], [2, 1, 3]]).expect("mesh").is_stl_order());
        assert!(!Mesh::new(p, vec![[0, 1, 2]]).expect("mesh").is_stl_order());
    }
}
