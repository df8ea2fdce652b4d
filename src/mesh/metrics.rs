//! Measurements of a mesh: counts, bounding box, area, volume, boundary edges, components.
//!
//! Sums run in triangle order in `f64`, so the numbers are the same on every machine.

use super::Mesh;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// What `relic show` reports of a mesh.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MeshStats {
    /// Number of vertices (used or not).
    pub vertices: u64,
    /// Number of vertices that a triangle uses.
    pub used_vertices: u64,
    /// Number of triangles.
    pub triangles: u64,
    /// Axis-aligned bounding box of the used vertices: `[[min x, min y, min z], [max x, max y, max z]]`.
    pub bbox: [[f32; 3]; 2],
    /// Surface area (units²).
    pub area: f64,
    /// Enclosed volume (units³) when the mesh is closed (no boundary and no non-manifold edge).
    pub volume: Option<f64>,
    /// Edges used by exactly one triangle.
    pub boundary_edges: u64,
    /// Edges used by three or more triangles.
    pub non_manifold_edges: u64,
    /// Groups of triangles connected through shared vertices.
    pub components: u64,
}

/// Returns, for every distinct undirected edge in ascending `(low, high)` order, how many
/// triangles use it.
pub fn edge_use_counts(mesh: &Mesh) -> Vec<((u32, u32), u32)> {
    let edges = sorted_edges(mesh);
    // Exactly as long as the number of distinct edges: an open mesh has more than 3/2 a
    // triangle, and a doubled list would outweigh the mesh.
    let distinct = edges.iter().enumerate().filter(|&(i, e)| i == 0 || edges[i - 1] != *e).count();
    let mut out = Vec::with_capacity(distinct);
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && edges[j] == edges[i] {
            j += 1;
        }
        let e = edges[i];
        out.push((((e >> 32) as u32, e as u32), (j - i) as u32));
        i = j;
    }
    out
}

/// The edge `a`–`b` as `low << 32 | high`, the key of [`sorted_edges`].
pub(crate) fn edge_key(a: u32, b: u32) -> u64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    (u64::from(lo) << 32) | u64::from(hi)
}

/// How many triangles use the edge of key `k` ([`edge_key`]): its entries in the list
/// [`sorted_edges`] gives.
pub(crate) fn edge_uses(sorted: &[u64], k: u64) -> usize {
    let first = sorted.partition_point(|&e| e < k);
    sorted[first..].partition_point(|&e| e == k)
}

/// Every triangle's three edges as `low << 32 | high`, sorted: an edge appears once per
/// triangle using it (8 bytes a corner).
pub(crate) fn sorted_edges(mesh: &Mesh) -> Vec<u64> {
    use rayon::slice::ParallelSliceMut;
    let mut edges: Vec<u64> = Vec::with_capacity(mesh.triangle_count() * 3);
    for t in mesh.triangles() {
        for k in 0..3 {
            edges.push(edge_key(t[k], t[(k + 1) % 3]));
        }
    }
    edges.par_sort_unstable();
    edges
}

/// Returns, per vertex, the smallest vertex index of its connected component (union-find).
pub fn vertex_components(mesh: &Mesh) -> Vec<u32> {
    let n = mesh.vertex_count();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            let p = parent[x as usize];
            parent[x as usize] = parent[p as usize];
            x = p;
        }
        x
    }
    for t in mesh.triangles() {
        let a = find(&mut parent, t[0]);
        for &v in &t[1..] {
            let b = find(&mut parent, v);
            let a2 = find(&mut parent, a);
            if a2 != b {
                let (lo, hi) = if a2 < b { (a2, b) } else { (b, a2) };
                parent[hi as usize] = lo;
            }
        }
    }
    for v in 0..n as u32 {
        let r = find(&mut parent, v);
        parent[v as usize] = r;
    }
    parent
}

/// What a binary STL export of a mesh reads back as: STL stores triangle corners only, so
/// unused vertices vanish and vertices at bit-identical positions weld into one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StlWeld {
    /// Vertices that a triangle uses.
    pub used_vertices: u64,
    /// Vertices the STL reads back as: distinct positions among the used vertices.
    pub welded_vertices: u64,
    /// When welding joins vertices: the components of the mesh, and of what the STL reads
    /// back as.
    pub components: Option<(u64, u64)>,
}

/// Says what an STL export of `mesh` reads back as ([`StlWeld`]) without building that mesh:
/// the used positions are sorted by their bits, and only when some coincide are components
/// counted (a union-find over the triangles, then over the coinciding vertices). The numbers
/// are those of [`Mesh::stl_round_trip`] and [`stats`] of it, for 21 bytes per vertex.
pub fn stl_weld(mesh: &Mesh) -> StlWeld {
    use rayon::slice::ParallelSliceMut;
    let used = mesh.vertices_used();
    let mut keys: Vec<([u32; 3], u32)> = mesh
        .positions()
        .iter()
        .zip(&used)
        .enumerate()
        .filter(|(_, (_, u))| **u)
        .map(|(v, (p, _))| (p.map(f32::to_bits), v as u32))
        .collect();
    let used_vertices = keys.len() as u64;
    keys.par_sort_unstable();
    let coinciding = keys.windows(2).filter(|w| w[0].0 == w[1].0).count() as u64;
    let welded_vertices = used_vertices - coinciding;
    if coinciding == 0 {
        return StlWeld { used_vertices, welded_vertices, components: None };
    }
    let mut parent = vertex_components(mesh);
    let count = |parent: &[u32]| {
        parent.iter().enumerate().filter(|&(v, &r)| used[v] && r as usize == v).count() as u64
    };
    let before = count(&parent);
    fn find(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            let p = parent[x as usize];
            parent[x as usize] = parent[p as usize];
            x = p;
        }
        x
    }
    for w in keys.windows(2) {
        if w[0].0 == w[1].0 {
            let (a, b) = (find(&mut parent, w[0].1), find(&mut parent, w[1].1));
            if a != b {
                let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                parent[hi as usize] = lo;
            }
        }
    }
    StlWeld { used_vertices, welded_vertices, components: Some((before, count(&parent))) }
}

/// The area of the triangle `a b c` (half its corners' cross product's length), in `f64`.
pub fn triangle_area(corners: [super::Position; 3]) -> f64 {
    let [a, b, c] = corners.map(|p| p.map(f64::from));
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    let n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
    0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt()
}

/// The surface area of `mesh` (the sum of its triangles' [`triangle_area`], in order).
pub fn surface_area(mesh: &Mesh) -> f64 {
    let pos = mesh.positions();
    mesh.triangles().iter().fold(0.0, |a, t| a + triangle_area(t.map(|i| pos[i as usize])))
}

/// Measures `mesh`.
pub fn stats(mesh: &Mesh) -> MeshStats {
    let used = mesh.vertices_used();
    let pos = mesh.positions();
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    let mut used_vertices = 0u64;
    for (p, &u) in pos.iter().zip(&used) {
        if u {
            used_vertices += 1;
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    }
    let mut area = 0.0f64;
    let mut volume6 = 0.0f64;
    for t in mesh.triangles() {
        area += triangle_area(t.map(|i| pos[i as usize]));
        let [a, b, c] = t.map(|i| pos[i as usize].map(f64::from));
        volume6 += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
            + a[2] * (b[0] * c[1] - b[1] * c[0]);
    }
    let mut boundary_edges = 0;
    let mut non_manifold_edges = 0;
    for (_, n) in edge_use_counts(mesh) {
        match n {
            1 => boundary_edges += 1,
            2 => {}
            _ => non_manifold_edges += 1,
        }
    }
    let roots = vertex_components(mesh);
    let components = roots.iter().enumerate().filter(|&(v, &r)| used[v] && r as usize == v).count() as u64;
    let closed = boundary_edges == 0 && non_manifold_edges == 0;
    MeshStats {
        vertices: mesh.vertex_count() as u64,
        used_vertices,
        triangles: mesh.triangle_count() as u64,
        bbox: [lo, hi],
        area,
        volume: closed.then_some(volume6 / 6.0),
        boundary_edges,
        non_manifold_edges,
        components,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    #[test]
    fn stl_weld_agrees_with_the_round_trip() {
        // Two triangles touching at a coinciding corner (vertices 2 and 3), an unused vertex,
        // and a third triangle apart.
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
            [9.0, 9.0, 9.0],
            [5.0, 5.0, 5.0],
            [6.0, 5.0, 5.0],
            [5.0, 6.0, 5.0],
            [0.0, 2.0, 0.0],
        ];
        let m = Mesh::new(p, vec![[0, 1, 2], [3, 4, 9], [6, 7, 8]]).expect("mesh");
        let w = stl_weld(&m);
        let trip = m.stl_round_trip();
        assert_eq!(w.used_vertices, 9);
        assert_eq!(w.welded_vertices, trip.vertex_count() as u64);
        assert_eq!(w.components, Some((stats(&m).components, stats(&trip).components)));
        assert_eq!(w.components, Some((3, 2)));
        let apart = Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]]).expect("m");
        assert_eq!(stl_weld(&apart), StlWeld { used_vertices: 3, welded_vertices: 3, components: None });
    }

    /// A unit cube, 8 corners and 12 outward triangles, for tests of the mesh module.
    pub(crate) fn unit_cube() -> Mesh {
        let p = (0..8).map(|i| [(i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32]).collect();
        let t = vec![
            [0, 2, 1],
            [1, 2, 3],
            [4, 5, 6],
            [5, 7, 6],
            [0, 1, 4],
            [1, 5, 4],
            [2, 6, 3],
            [3, 6, 7],
            [0, 4, 2],
            [2, 4, 6],
            [1, 3, 5],
            [3, 7, 5],
        ];
        Mesh::new(p, t).expect("cube")
    }

    #[test]
    fn cube_stats() {
        let s = stats(&unit_cube());
        assert_eq!((s.vertices, s.triangles, s.boundary_edges, s.components), (8, 12, 0, 1));
        assert_eq!(s.area, 6.0);
        assert_eq!(s.volume, Some(1.0));
        assert_eq!(s.bbox, [[0.0; 3], [1.0; 3]]);
    }

    #[test]
    fn open_mesh_has_no_volume() {
        let m =
            Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]]).expect("triangle");
        let s = stats(&m);
        assert_eq!((s.boundary_edges, s.volume), (3, None));
    }
}
