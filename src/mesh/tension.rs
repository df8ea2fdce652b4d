//! Tension: how much each edge of a result is stretched or shrunk against the delineated mesh,
//! and the paper's two-colour tension map (stretched yellow, shrunk blue, unchanged black).

use super::Mesh;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// An edge whose length ratio is within this of 1 counts as unchanged.
pub const UNCHANGED: f64 = 1e-3;
/// The ratio deviation at which the colour map saturates (5 %).
pub const SATURATION: f64 = 0.05;

/// Edge-length statistics of a result against its base.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TensionStats {
    /// Smallest edge-length ratio (result / base).
    pub min_ratio: f64,
    /// Largest ratio: the maximum edge stretch.
    pub max_ratio: f64,
    /// Mean ratio over edges.
    pub mean_ratio: f64,
    /// Edges stretched by more than 0.1 %.
    pub stretched_edges: u64,
    /// Edges shrunk by more than 0.1 %.
    pub shrunk_edges: u64,
    /// Edges compared in all.
    pub edges: u64,
    /// Vertices of the result the map covers: those descended from the delineated mesh with
    /// at least one edge that is also an edge of the delineated mesh.
    #[serde(default)]
    pub covered_vertices: u64,
    /// Vertices of the result.
    #[serde(default)]
    pub vertices: u64,
}

/// Per-vertex tension of a result that shares the base's vertices: the mean length ratio of
/// the vertex's edges (1 for an isolated vertex), and the statistics over edges.
pub fn tension(base: &Mesh, result: &Mesh) -> (Vec<f64>, TensionStats) {
    let origin: Vec<u32> = (0..result.vertex_count() as u32).collect();
    let (per_vertex, st) = tension_by_origin(base, result, &origin);
    (per_vertex.into_iter().map(|r| r.unwrap_or(1.0)).collect(), st)
}

/// Per-vertex tension of any result: `origin[v]` is the base vertex that result vertex `v`
/// descends from (`u32::MAX` for an added vertex). An edge of the result whose two ends
/// descend from the two ends of an edge of the base is compared with that edge; a vertex's
/// value is the mean ratio of its compared edges, `None` when it has none (an added vertex, or
/// one whose every edge is new).
pub fn tension_by_origin(base: &Mesh, result: &Mesh, origin: &[u32]) -> (Vec<Option<f64>>, TensionStats) {
    let base_edges = super::edge_use_counts(base);
    let nb = base.vertex_count();
    let of = |v: u32| origin.get(v as usize).copied().filter(|&o| (o as usize) < nb);
    // Result edges paired with the base edge their ends descend from (sorted, deduplicated).
    let mut pairs: Vec<((u32, u32), (u32, u32))> = super::edge_use_counts(result)
        .into_iter()
        .filter_map(|((a, b), _)| {
            let (oa, ob) = (of(a)?, of(b)?);
            let key = (oa.min(ob), oa.max(ob));
            (oa != ob && base_edges.binary_search_by(|(e, _)| e.cmp(&key)).is_ok()).then_some(((a, b), key))
        })
        .collect();
    pairs.sort_unstable();
    let (bp, rp) = (base.positions(), result.positions());
    let len = |p: &[[f32; 3]], a: u32, b: u32| {
        let (x, y) = (p[a as usize], p[b as usize]);
        (0..3).map(|k| (f64::from(x[k]) - f64::from(y[k])).powi(2)).sum::<f64>().sqrt()
    };
    let mut sum = vec![0f64; result.vertex_count()];
    let mut count = vec![0u32; result.vertex_count()];
    let mut st = TensionStats {
        min_ratio: f64::INFINITY,
        max_ratio: 0.0,
        mean_ratio: 0.0,
        stretched_edges: 0,
        shrunk_edges: 0,
        edges: 0,
        covered_vertices: 0,
        vertices: result.vertex_count() as u64,
    };
    let mut total = 0f64;
    for &((a, b), (oa, ob)) in &pairs {
        let l0 = len(bp, oa, ob);
        if l0 <= 0.0 {
            continue;
        }
        let r = len(rp, a, b) / l0;
        st.min_ratio = st.min_ratio.min(r);
        st.max_ratio = st.max_ratio.max(r);
        total += r;
        st.edges += 1;
        if r > 1.0 + UNCHANGED {
            st.stretched_edges += 1;
        } else if r < 1.0 - UNCHANGED {
            st.shrunk_edges += 1;
        }
        for v in [a, b] {
            sum[v as usize] += r;
            count[v as usize] += 1;
        }
    }
    if st.edges == 0 {
        st.min_ratio = 1.0;
        st.max_ratio = 1.0;
    }
    st.mean_ratio = if st.edges > 0 { total / st.edges as f64 } else { 1.0 };
    let per_vertex: Vec<Option<f64>> =
        sum.iter().zip(&count).map(|(s, &c)| (c > 0).then(|| s / f64::from(c))).collect();
    st.covered_vertices = per_vertex.iter().filter(|r| r.is_some()).count() as u64;
    (per_vertex, st)
}

/// The colour of a vertex the tension map does not cover (no original edge): gray.
pub const NO_ORIGINAL: [u8; 3] = [128, 128, 128];

/// The tension colour of a vertex, gray when it has no original edge to compare with.
pub fn tension_color_or_gray(ratio: Option<f64>) -> [u8; 3] {
    ratio.map_or(NO_ORIGINAL, tension_color)
}

/// The paper's tension colours: a ratio above 1 is yellow, below 1 blue, 1 black; the colour
/// grows linearly with |ratio − 1| and saturates at ±5 %; within ±0.1 % it is black.
pub fn tension_color(ratio: f64) -> [u8; 3] {
    let d = ratio - 1.0;
    if d.abs() <= UNCHANGED {
        return [0, 0, 0];
    }
    let t = ((d.abs() / SATURATION).min(1.0) * 255.0).round() as u8;
    if d > 0.0 { [t, t, 0] } else { [0, 0, t] }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stretching_one_edge() {
        let base =
            Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]]).expect("mesh");
        let moved = base.with_positions(vec![[0.0; 3], [1.1, 0.0, 0.0], [0.0, 1.0, 0.0]]).expect("mesh");
        let (v, st) = tension(&base, &moved);
        assert_eq!(st.edges, 3);
        assert!((st.max_ratio - 1.1).abs() < 1e-6);
        assert_eq!((st.stretched_edges, st.shrunk_edges), (2, 0));
        assert!(v[2] > 1.0 && v[0] > 1.0);
        assert_eq!(tension_color(1.0), [0, 0, 0]);
        assert_eq!(tension_color(1.2), [255, 255, 0]);
        assert_eq!(tension_color(0.975), [0, 0, 128]);
    }

    #[test]
    fn new_topology_compares_descended_edges_and_grays_added_vertices() {
        let base =
            Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]]).expect("mesh");
        // The result reorders the vertices, stretches the edge 0-1 by 10 % and adds a vertex 3.
        let result = Mesh::new(
            vec![[1.1, 0.0, 0.0], [0.0; 3], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]],
            vec![[1, 0, 2], [0, 3, 2]],
        )
        .expect("mesh");
        let (v, st) = tension_by_origin(&base, &result, &[1, 0, 2, u32::MAX]);
        assert_eq!(st.edges, 3, "only the three descended edges are compared");
        assert!((st.max_ratio - 1.1).abs() < 1e-6);
        assert_eq!((st.covered_vertices, st.vertices), (3, 4));
        assert_eq!(v[3], None);
        assert_eq!(tension_color_or_gray(v[3]), NO_ORIGINAL);
        assert!(v[0].is_some_and(|r| r > 1.0));
    }
}
