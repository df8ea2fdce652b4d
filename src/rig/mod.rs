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

pub mod agreement;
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
    /// A segment that does not exist: the message names it and the segments there are.
    #[error("{0}")]
    UnknownSegment(String),
}

/// An armature with its rest data and object matrices resolved.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rig {
    /// Segments in rig order (depth-first, parents first).
    #[serde(rename = "segments")]
    pub segments: Vec<Segment>,
    /// The armature object's world matrix, column-major.
    #[serde(rename = "armature_world")]
    pub armature_world: M4,
    /// The mesh object's world matrix, column-major.
    #[serde(rename = "mesh_world")]
    pub mesh_world: M4,
    /// Each segment's rest data, in rig order.
    #[serde(rename = "rest")]
    pub rest: Vec<Rest>,
    /// Mesh local → armature space.
    #[serde(rename = "premat")]
    pub premat: M4,
    /// Armature space → mesh local.
    #[serde(rename = "postmat")]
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

    /// The index of the segment `name`, or the error naming it and the segments there are.
    pub fn find(&self, name: &str) -> Result<usize, RigError> {
        self.index_of(name).ok_or_else(|| {
            const SHOWN: usize = 40;
            let mut names: Vec<&str> = self.segments.iter().take(SHOWN).map(|s| s.name.as_str()).collect();
            if self.segments.len() > SHOWN {
                names.push("…");
            }
            RigError::UnknownSegment(format!("no segment named {name:?} (segments: {})", names.join(", ")))
        })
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

#[cfg(test)]
mod frozen {
    /// The rig types relic stores (inside rig and pose objects, hashed into their ids) name every
    /// field and variant explicitly, as the other stored types do, so renaming a Rust field or
    /// variant cannot change an encoding.
    #[test]
    fn stored_rig_types_name_every_field_and_variant() {
        let sources = [
            ("mod.rs", include_str!("mod.rs"), "struct Rig"),
            ("armature.rs", include_str!("armature.rs"), "struct Segment"),
            ("armature.rs", include_str!("armature.rs"), "struct Rest"),
            ("armature.rs", include_str!("armature.rs"), "enum InheritScale"),
            ("pose.rs", include_str!("pose.rs"), "struct Channel"),
            ("pose.rs", include_str!("pose.rs"), "enum RotationMode"),
            ("weights.rs", include_str!("weights.rs"), "struct Group"),
        ];
        let mut missing = Vec::new();
        for (file, text, item) in sources {
            let start = text.find(&format!("pub {item} {{")).unwrap_or_else(|| panic!("{item} in {file}"));
            let body = &text[start..];
            let body = &body[..body.find("\n}").unwrap_or(body.len())];
            let lines: Vec<&str> = body.lines().skip(1).map(str::trim).collect();
            for (i, l) in lines.iter().enumerate() {
                let name = if item.starts_with("struct") {
                    l.strip_prefix("pub ").and_then(|r| r.split(':').next())
                } else {
                    l.strip_suffix(',').filter(|v| v.chars().all(|c| c.is_ascii_alphanumeric()))
                };
                let Some(name) = name else { continue };
                let attrs =
                    lines[..i].iter().rev().take_while(|a| a.starts_with("#[") || a.starts_with("///"));
                if !attrs.clone().any(|a| a.starts_with("#[serde(rename = ")) {
                    missing.push(format!("{file}: {item}::{name}"));
                }
            }
        }
        assert!(missing.is_empty(), "stored without an explicit #[serde(rename = ...)]: {missing:?}");
    }
}
