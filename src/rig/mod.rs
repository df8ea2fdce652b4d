//! Retrodeformation: the armature (segments), weights, pose channels, and the linear blend
//! skinning that Blender's Armature modifier computes (docs/armature-math.md, verified against
//! Blender 3.4).
//!
//! **Invariant:** everything that needs a transcendental function — rest matrices from rolls,
//! channel rotations from Euler angles or axis-angles, the parent transforms of non-FULL inherit
//! modes — is computed by [`Rig::new`] and [`pose::resolve`] when a step is recorded and stored
//! in the objects. [`skin::deform`] uses only + − × ÷ on stored matrices.

// Matrix code reads best with explicit row and column indices.
#![allow(clippy::needless_range_loop)]

pub mod armature;
pub mod auto;
pub mod blender;
pub mod clib;
pub mod formats;
pub mod fragments;
pub mod math;
pub mod measure;
pub mod pose;
pub mod skin;
pub mod weights;

pub use armature::{InheritScale, Rest, Segment};
pub use pose::{Channel, RotationMode};
pub use weights::{Group, Weights};

use math::M4;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// An invalid rig, weights or pose.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum RigError {
    /// The data breaks a rule; the message names the segment, vertex or value.
    #[error("{0}")]
    Invalid(String),
    /// A segment that does not exist.
    #[error("no segment named {0:?}")]
    UnknownSegment(String),
}

/// An armature with its rest data and object matrices resolved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rig {
    /// Segments in rig order (depth-first, parents first).
    pub segments: Vec<Segment>,
    /// The armature object's world matrix, column-major.
    pub armature_world: M4,
    /// The mesh object's world matrix, column-major.
    pub mesh_world: M4,
    /// Each segment's rest data, in rig order.
    pub rest: Vec<Rest>,
    /// Mesh local → armature space.
    pub premat: M4,
    /// Armature space → mesh local.
    pub postmat: M4,
}

impl Rig {
    /// Orders and checks the segments, and computes rest matrices and object matrices.
    pub fn new(segments: Vec<Segment>, armature_world: M4, mesh_world: M4) -> Result<Rig, RigError> {
        let segments = armature::order_segments(segments)?;
        let rest = armature::rest_matrices(&segments);
        let postmat = math::mul4(&math::inv4(&mesh_world), &armature_world);
        let premat = math::inv4(&postmat);
        if premat == [[0.0; 4]; 4] {
            return Err(RigError::Invalid("the armature or mesh object matrix is singular".into()));
        }
        Ok(Rig { segments, armature_world, mesh_world, rest, premat, postmat })
    }

    /// Returns the index of a segment by name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.segments.iter().position(|s| s.name == name)
    }

    /// Returns the parent index of segment `i` (a search: use [`Rig::parents`] in loops).
    pub fn parent_of(&self, i: usize) -> Option<usize> {
        self.segments[i].parent.as_ref().and_then(|p| self.index_of(p))
    }

    /// Returns every segment's parent index, in rig order (linear in the rig).
    pub fn parents(&self) -> Vec<Option<usize>> {
        armature::parent_indices(&self.segments)
    }

    /// Returns a lookup from segment name to index (built once, for loops over many names).
    pub fn name_index(&self) -> std::collections::BTreeMap<&str, usize> {
        self.segments.iter().enumerate().map(|(i, s)| (s.name.as_str(), i)).collect()
    }
}
