//! The fragments of a delineated mesh (its connected components) and the segment that weighs
//! each most: what a user needs to place "one segment per fragment".

use super::weights::VertexWeights;
use super::{Rig, Weights};
use crate::mesh::{Mesh, vertex_components};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// One connected component.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Fragment {
    /// 0-based, in the order of each component's lowest vertex index.
    pub index: u64,
    /// Vertices.
    pub vertices: u64,
    /// Triangles.
    pub triangles: u64,
    /// The mean of its vertex positions (mm).
    pub centroid: [f64; 3],
    /// Bounding box: minimum and maximum corner (mm).
    pub bbox: [[f32; 3]; 2],
    /// The segment with the largest summed normalised weight over its vertices, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segment: Option<String>,
    /// That segment's share of the fragment's total weight (0–1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub segment_share: Option<f64>,
}

/// Lists the connected components of `mesh` (vertices joined by triangles; a vertex in no
/// triangle is a component of its own), with the segment of `rig` that `weights` give each most.
pub fn fragments(mesh: &Mesh, rig: Option<&Rig>, weights: Option<&Weights>) -> Vec<Fragment> {
    let roots = vertex_components(mesh);
    let n = mesh.vertex_count();
    let mut slot = vec![u32::MAX; n];
    let mut of_vertex = vec![0u32; n];
    let mut out: Vec<Fragment> = Vec::new();
    let mut sums: Vec<[f64; 3]> = Vec::new();
    for v in 0..n {
        let r = roots[v] as usize;
        if slot[r] == u32::MAX {
            slot[r] = out.len() as u32;
            let p = mesh.positions()[v];
            out.push(Fragment {
                index: out.len() as u64,
                vertices: 0,
                triangles: 0,
                centroid: [0.0; 3],
                bbox: [p, p],
                segment: None,
                segment_share: None,
            });
            sums.push([0.0; 3]);
        }
        let k = slot[r] as usize;
        of_vertex[v] = k as u32;
        let p = mesh.positions()[v];
        let f = &mut out[k];
        f.vertices += 1;
        for c in 0..3 {
            sums[k][c] += f64::from(p[c]);
            f.bbox[0][c] = f.bbox[0][c].min(p[c]);
            f.bbox[1][c] = f.bbox[1][c].max(p[c]);
        }
    }
    for t in mesh.triangles() {
        out[of_vertex[t[0] as usize] as usize].triangles += 1;
    }
    for (f, s) in out.iter_mut().zip(&sums) {
        f.centroid = s.map(|x| x / f.vertices as f64);
    }
    if let (Some(rig), Some(w)) = (rig, weights) {
        let vw = VertexWeights::build(rig, w, n);
        let mut per = vec![vec![0f64; rig.segments.len()]; out.len()];
        for s in 0..rig.segments.len() {
            for (v, x) in vw.normalized_for(s as u32).iter().enumerate() {
                per[of_vertex[v] as usize][s] += f64::from(*x);
            }
        }
        for (f, sums) in out.iter_mut().zip(&per) {
            let total: f64 = sums.iter().sum();
            let best = sums.iter().enumerate().fold(None, |b: Option<(usize, f64)>, (i, &x)| match b {
                Some((_, bx)) if bx >= x => b,
                _ => Some((i, x)),
            });
            if let Some((i, x)) = best.filter(|&(_, x)| x > 0.0) {
                f.segment = Some(rig.segments[i].name.clone());
                f.segment_share = Some(x / total);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_triangles_apart_are_two_fragments() {
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [5.0, 0.0, 0.0],
            [6.0, 0.0, 0.0],
            [5.0, 2.0, 0.0],
        ];
        let m = Mesh::new(p, vec![[0, 1, 2], [3, 4, 5]]).expect("mesh");
        let f = fragments(&m, None, None);
        assert_eq!(f.len(), 2);
        assert_eq!((f[1].vertices, f[1].triangles), (3, 1));
        assert_eq!(f[1].bbox, [[5.0, 0.0, 0.0], [6.0, 2.0, 0.0]]);
        assert!((f[0].centroid[0] - 1.0 / 3.0).abs() < 1e-12);
    }
}
