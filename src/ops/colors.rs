//! Per-vertex colour maps of a result: the tension map, provenance and a segment's weight.
//! `relic export --color`, `relic animate --color` and the pictures all colour through here.

use crate::store::{self, ObjectStore, State, StoreError};
use thiserror::Error;

/// An 8-bit sRGB colour.
pub type Rgb = [u8; 3];

/// How to colour the vertices of a result.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ColorMode {
    /// No colours.
    None,
    /// The tension map: stretched yellow, shrunk blue, unchanged black.
    Tension,
    /// A segment's normalised weight: blue (0) to red (1).
    Weights(String),
    /// Reconstructed vertices gray, retrodeformed ones tan, original ones ivory.
    Provenance,
}

impl ColorMode {
    /// Parses `none`, `tension`, `provenance` or `weights:SEGMENT`.
    pub fn parse(s: &str) -> Result<ColorMode, String> {
        match s {
            "none" => Ok(ColorMode::None),
            "tension" => Ok(ColorMode::Tension),
            "provenance" => Ok(ColorMode::Provenance),
            _ => match s.strip_prefix("weights:") {
                Some(seg) if !seg.is_empty() => Ok(ColorMode::Weights(seg.to_string())),
                _ => Err(format!("{s:?}: use none, tension, provenance or weights:SEGMENT")),
            },
        }
    }
}

/// Why a colour map cannot be made.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum ColorError {
    /// The state lacks what the map needs (an armature, weights, the delineated topology).
    #[error("{0}")]
    Unavailable(String),
    /// The store failed.
    #[error(transparent)]
    Store(#[from] StoreError),
}

pub use crate::render::colors::{provenance_color, weight_color};

/// Colours of a result, and the tension statistics when they are the tension map.
#[derive(Debug, Clone)]
pub struct VertexColors {
    /// One colour per vertex of the result.
    pub colors: Vec<Rgb>,
    /// For the tension map: how many vertices it covers (added ones are gray).
    pub tension: Option<crate::mesh::tension::TensionStats>,
}

/// The colours of `traced`, the result of `state`; `None` for [`ColorMode::None`].
pub fn vertex_colors(
    store: &dyn ObjectStore,
    state: &State,
    mode: &ColorMode,
    traced: &super::Traced,
) -> Result<Option<VertexColors>, ColorError> {
    let (mesh, prov, base) = (&traced.result, &traced.lineage.provenance, &traced.base);
    Ok(match mode {
        ColorMode::None => None,
        ColorMode::Provenance => {
            Some(VertexColors { colors: prov.iter().map(|&p| provenance_color(p)).collect(), tension: None })
        }
        ColorMode::Tension => {
            let (per_vertex, st) = traced.tension();
            Some(VertexColors {
                colors: per_vertex.iter().map(|&r| crate::mesh::tension::tension_color_or_gray(r)).collect(),
                tension: Some(st),
            })
        }
        ColorMode::Weights(seg) => {
            let arm = super::retro::armature(store, state)
                .map_err(|e| match e {
                    super::retro::StepError::Store(s) => ColorError::Store(s),
                    other => ColorError::Unavailable(other.to_string()),
                })?
                .ok_or_else(|| ColorError::Unavailable("--color weights:SEGMENT needs an armature".into()))?;
            let s = arm
                .rig
                .index_of(seg)
                .ok_or_else(|| ColorError::Unavailable(format!("no segment named {seg:?}")))?;
            let w = match state.weights {
                Some(w) => store::read_weights(store, &w)?.0,
                None => return Err(ColorError::Unavailable("--color weights:SEGMENT needs weights".into())),
            };
            if mesh.vertex_count() != base.vertex_count() {
                return Err(ColorError::Unavailable(
                    "--color weights: this result has a new topology; weights belong to the delineated mesh's vertices"
                        .into(),
                ));
            }
            let vw = crate::rig::weights::VertexWeights::build(&arm.rig, &w, mesh.vertex_count());
            Some(VertexColors {
                colors: vw.normalized_for(s as u32).iter().map(|&x| weight_color(x)).collect(),
                tension: None,
            })
        }
    })
}
