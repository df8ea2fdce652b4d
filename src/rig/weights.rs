//! Vertex weights: named groups of sparse `(vertex, weight)` lists, as Blender's vertex groups.
//!
//! Groups keep their order (Blender's group index order), which is the order weights are summed
//! in; a group whose name matches no deforming segment is kept but contributes nothing.

use super::{Rig, RigError};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// One vertex group.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Group {
    /// The group's name: the segment it belongs to (matched exactly, case-sensitive).
    #[serde(rename = "name")]
    pub name: String,
    /// `(vertex, weight)` in ascending vertex order; weights in [0, 1].
    #[serde(rename = "weights")]
    pub weights: Vec<(u32, f32)>,
}

/// Every vertex group of a mesh.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Weights {
    /// Groups in index order.
    pub groups: Vec<Group>,
}

impl Weights {
    /// Checks names, vertex indices (against `vertex_count`), order and values.
    pub fn check(&self, vertex_count: usize) -> Result<(), RigError> {
        let mut names = std::collections::BTreeSet::new();
        for g in &self.groups {
            if g.name.is_empty() {
                return Err(RigError::Invalid("a weight group has an empty name".into()));
            }
            if !names.insert(&g.name) {
                return Err(RigError::Invalid(format!("two weight groups are named {:?}", g.name)));
            }
            let mut last: Option<u32> = None;
            for &(v, w) in &g.weights {
                if v as usize >= vertex_count {
                    return Err(RigError::Invalid(format!(
                        "group {:?} weighs vertex {v}, but the mesh has {vertex_count} vertices",
                        g.name
                    )));
                }
                if !w.is_finite() || !(0.0..=1.0).contains(&w) {
                    return Err(RigError::Invalid(format!(
                        "group {:?} gives vertex {v} the weight {w}; weights are between 0 and 1",
                        g.name
                    )));
                }
                if last.is_some_and(|l| l >= v) {
                    return Err(RigError::Invalid(format!(
                        "group {:?} lists vertex {v} twice or out of ascending order",
                        g.name
                    )));
                }
                last = Some(v);
            }
        }
        Ok(())
    }

    /// Returns the group named `name`.
    pub fn group(&self, name: &str) -> Option<&Group> {
        self.groups.iter().find(|g| g.name == name)
    }
}

/// Per-vertex weight entries that deform: for vertex `v`, `segment[start[v]..start[v + 1]]`
/// and `weight[…]`, in group order (the order Blender sums in).
#[derive(Debug, Clone, PartialEq)]
pub struct VertexWeights {
    /// Offsets, one per vertex plus one.
    pub start: Vec<u32>,
    /// Segment index of each entry.
    pub segment: Vec<u32>,
    /// Weight of each entry (never 0).
    pub weight: Vec<f32>,
}

impl VertexWeights {
    /// Gathers the entries of groups that name a deforming segment of `rig`, skipping zeros.
    pub fn build(rig: &Rig, weights: &Weights, vertex_count: usize) -> VertexWeights {
        let index = rig.name_index();
        let seg_of: Vec<Option<u32>> = weights
            .groups
            .iter()
            .map(|g| {
                index.get(g.name.as_str()).copied().filter(|&i| rig.segments[i].deform).map(|i| i as u32)
            })
            .collect();
        let mut count = vec![0u32; vertex_count + 1];
        for (g, s) in weights.groups.iter().zip(&seg_of) {
            if s.is_some() {
                for &(v, w) in &g.weights {
                    if w != 0.0 {
                        count[v as usize + 1] += 1;
                    }
                }
            }
        }
        for i in 1..count.len() {
            count[i] += count[i - 1];
        }
        let total = count[vertex_count] as usize;
        let mut segment = vec![0u32; total];
        let mut weight = vec![0f32; total];
        // `count[v]` is the next free entry of vertex `v` while filling (no second offset
        // table); once filled it is the start of `v + 1`, so the offsets move up by one.
        for (g, s) in weights.groups.iter().zip(&seg_of) {
            if let Some(s) = *s {
                for &(v, w) in &g.weights {
                    if w != 0.0 {
                        let k = count[v as usize] as usize;
                        segment[k] = s;
                        weight[k] = w;
                        count[v as usize] += 1;
                    }
                }
            }
        }
        count.copy_within(0..vertex_count, 1);
        count[0] = 0;
        VertexWeights { start: count, segment, weight }
    }

    /// The normalised weight of segment `s` at every vertex (0 where it does not deform).
    pub fn normalized_for(&self, s: u32) -> Vec<f32> {
        (0..self.start.len() - 1)
            .map(|v| {
                let r = self.start[v] as usize..self.start[v + 1] as usize;
                let sum: f32 = self.weight[r.clone()].iter().sum();
                let mine: f32 = r.filter(|&k| self.segment[k] == s).map(|k| self.weight[k]).sum();
                if sum > 1e-4 { mine / sum } else { 0.0 }
            })
            .collect()
    }
}
