//! Mesh topology: vertex neighbours, boundary loops and triangle components.

use super::Mesh;

/// Each vertex's neighbours (sorted, unique) as a compressed table: the neighbours of `v` are
/// `list[start[v]..start[v + 1]]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Neighbors {
    /// Offsets, one per vertex plus one.
    pub start: Vec<u32>,
    /// Neighbour indices.
    pub list: Vec<u32>,
}

impl Neighbors {
    /// Builds the table from the mesh's edges.
    pub fn new(mesh: &Mesh) -> Neighbors {
        Neighbors::from_sorted_edges(super::metrics::sorted_edges(mesh), mesh.vertex_count())
    }

    /// The table and [`boundary_vertices`] of `mesh`, from one sorted edge list.
    pub fn with_boundary(mesh: &Mesh) -> (Neighbors, Vec<bool>) {
        let all = super::metrics::sorted_edges(mesh);
        let on = boundary_of_sorted(&all, mesh.vertex_count());
        (Neighbors::from_sorted_edges(all, mesh.vertex_count()), on)
    }

    /// The table and the boundary flags of the vertices of `region` (per vertex) only: any
    /// other vertex has no neighbours and is not on the boundary here. For a region vertex both
    /// are those of [`Neighbors::with_boundary`], from the edges that touch the region (every
    /// triangle using such an edge touches it), not the whole mesh's.
    pub fn of_region(mesh: &Mesh, region: &[bool]) -> (Neighbors, Vec<bool>) {
        let n = mesh.vertex_count();
        let inside = |v: u32| region.get(v as usize).copied().unwrap_or(false);
        let mut edges: Vec<u64> = Vec::new();
        for t in mesh.triangles() {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                if inside(a) || inside(b) {
                    edges.push(super::metrics::edge_key(a, b));
                }
            }
        }
        edges.sort_unstable();
        let mut on = boundary_of_sorted(&edges, n);
        for (v, o) in on.iter_mut().enumerate() {
            *o &= region.get(v).copied().unwrap_or(false);
        }
        edges.dedup();
        let halves = || {
            edges.iter().flat_map(|&e| {
                let (a, b) = ((e >> 32) as u32, e as u32);
                [(a, b), (b, a)].into_iter().filter(|&(v, _)| inside(v))
            })
        };
        (Neighbors::from_halves(n, halves), on)
    }

    /// The table of `n` vertices from its half-edges `(vertex, neighbour)`, each pair listed
    /// once by every call of `halves` (called twice: to count, then to fill).
    fn from_halves<I: Iterator<Item = (u32, u32)>>(n: usize, halves: impl Fn() -> I) -> Neighbors {
        let mut count = vec![0u32; n + 1];
        for (v, _) in halves() {
            count[v as usize + 1] += 1;
        }
        for i in 1..=n {
            count[i] += count[i - 1];
        }
        let mut fill = count.clone();
        let mut list = vec![0u32; count[n] as usize];
        for (v, u) in halves() {
            list[fill[v as usize] as usize] = u;
            fill[v as usize] += 1;
        }
        drop(fill);
        for v in 0..n {
            list[count[v] as usize..count[v + 1] as usize].sort_unstable();
        }
        Neighbors { start: count, list }
    }

    /// The table of `n` vertices from the sorted edge list ([`super::metrics::sorted_edges`]).
    fn from_sorted_edges(mut all: Vec<u64>, n: usize) -> Neighbors {
        // Each distinct edge once, in place, and the list shrunk to them before the table is
        // built beside it.
        all.dedup();
        all.shrink_to_fit();
        let halves = || {
            all.iter().flat_map(|&e| {
                let (a, b) = ((e >> 32) as u32, e as u32);
                [(a, b), (b, a)]
            })
        };
        Neighbors::from_halves(n, halves)
    }

    /// The neighbours of `v`.
    pub fn of(&self, v: usize) -> &[u32] {
        &self.list[self.start[v] as usize..self.start[v + 1] as usize]
    }
}

/// Returns, per vertex, whether it lies on a boundary edge (an edge of one triangle).
pub fn boundary_vertices(mesh: &Mesh) -> Vec<bool> {
    boundary_of_sorted(&super::metrics::sorted_edges(mesh), mesh.vertex_count())
}

/// [`boundary_vertices`] of `n` vertices from the sorted edge list.
fn boundary_of_sorted(edges: &[u64], n: usize) -> Vec<bool> {
    let mut on = vec![false; n];
    for (i, &e) in edges.iter().enumerate() {
        if (i == 0 || edges[i - 1] != e) && edges.get(i + 1) != Some(&e) {
            on[(e >> 32) as usize] = true;
            on[e as u32 as usize] = true;
        }
    }
    on
}

/// A hole in the surface: a connected chain of boundary edges (edges of one triangle).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BoundaryLoop {
    /// Vertices in order, oriented so that a patch over them, in this order, faces like the
    /// surrounding surface.
    pub vertices: Vec<u32>,
    /// Boundary edges in the loop: as many as vertices for a closed loop; one fewer for a chain
    /// whose two ends are joined by an edge of the surface (a pocket next to a non-manifold edge).
    pub boundary_edges: u32,
    /// Whether the chain is a plain cycle or path; a branching one no fill handles.
    pub simple: bool,
}

/// Finds the holes, in order of their smallest vertex (deterministic).
pub fn boundary_loops(mesh: &Mesh) -> Vec<BoundaryLoop> {
    // The sorted edge list itself (an edge once per triangle using it), not a table of counts
    // beside it: the largest thing filling holes holds.
    let all_edges = super::metrics::sorted_edges(mesh);
    let alone = |i: usize| {
        (i == 0 || all_edges[i - 1] != all_edges[i]) && all_edges.get(i + 1) != Some(&all_edges[i])
    };
    let boundary_set: std::collections::BTreeSet<(u32, u32)> = (0..all_edges.len())
        .filter(|&i| alone(i))
        .map(|i| ((all_edges[i] >> 32) as u32, all_edges[i] as u32))
        .collect();
    if boundary_set.is_empty() {
        return Vec::new();
    }
    let count = |a: u32, b: u32| -> Option<u32> {
        let n = super::metrics::edge_uses(&all_edges, super::metrics::edge_key(a, b));
        (n > 0).then_some(n as u32)
    };
    let nb = std::cell::OnceCell::new();
    // Undirected boundary graph, and the direction each boundary edge runs in its triangle.
    let mut adj: std::collections::BTreeMap<u32, Vec<u32>> = Default::default();
    let mut runs: std::collections::BTreeSet<(u32, u32)> = Default::default();
    for t in mesh.triangles() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if !boundary_set.is_empty() && boundary_set.contains(&if a < b { (a, b) } else { (b, a) }) {
                adj.entry(a).or_default().push(b);
                adj.entry(b).or_default().push(a);
                runs.insert((a, b));
            }
        }
    }
    for v in adj.values_mut() {
        v.sort_unstable();
        v.dedup();
    }
    let mut done: std::collections::BTreeSet<u32> = Default::default();
    let mut loops = Vec::new();
    for &start in adj.keys() {
        if done.contains(&start) {
            continue;
        }
        // The component.
        let mut comp = vec![start];
        done.insert(start);
        let mut i = 0;
        while i < comp.len() {
            for &u in &adj[&comp[i]] {
                if done.insert(u) {
                    comp.push(u);
                }
            }
            i += 1;
        }
        comp.sort_unstable();
        let degree = |v: u32| adj[&v].len();
        let edges = comp.iter().map(|&v| degree(v)).sum::<usize>() / 2;
        let ends: Vec<u32> = comp.iter().copied().filter(|&v| degree(v) == 1).collect();
        let branching = comp.iter().any(|&v| degree(v) > 2);
        let closed = ends.is_empty();
        let simple = !branching && (closed || ends.len() == 2);
        if !simple {
            loops.push(BoundaryLoop { vertices: comp, boundary_edges: edges as u32, simple: false });
            continue;
        }
        // Walk it from its smallest vertex (a cycle) or its smaller end (a chain).
        let first = if closed { comp[0] } else { ends[0] };
        let mut order = vec![first];
        let mut prev = u32::MAX;
        let mut cur = first;
        loop {
            let next = adj[&cur]
                .iter()
                .copied()
                .find(|&u| u != prev && !(order.len() > 1 && u == order[order.len() - 2]) && u != first);
            match next {
                Some(u) if !order.contains(&u) => {
                    order.push(u);
                    prev = cur;
                    cur = u;
                }
                _ => break,
            }
        }
        // A chain closes through the surface: directly, by an edge joining its ends, or through
        // a vertex joined to both (a fin next to non-manifold edges: one boundary edge and the
        // apex of its triangle). Without either it is no hole relic can close.
        if !closed {
            let (e0, e1) = (order[0], order[order.len() - 1]);
            if order.len() < 3 || count(e0, e1).is_none() {
                let apex = nb
                    .get_or_init(|| Neighbors::new(mesh))
                    .of(e0 as usize)
                    .iter()
                    .copied()
                    .filter(|&c| !order.contains(&c) && count(c, e1).is_some())
                    .min();
                match apex {
                    Some(c) => order.push(c),
                    None => {
                        loops.push(BoundaryLoop {
                            vertices: order,
                            boundary_edges: edges as u32,
                            simple: false,
                        });
                        continue;
                    }
                }
            }
        }
        // Orient against the surrounding triangles: they run each boundary edge one way, the
        // patch must run it the other way. Majority vote; ties keep the walk's order.
        let n = order.len();
        let pairs = if closed { n } else { n - 1 };
        let mut same = 0i64;
        for k in 0..pairs {
            let (a, b) = (order[k], order[(k + 1) % n]);
            if runs.contains(&(a, b)) {
                same += 1;
            } else if runs.contains(&(b, a)) {
                same -= 1;
            }
        }
        if same > 0 {
            order.reverse();
        }
        loops.push(BoundaryLoop { vertices: order, boundary_edges: edges as u32, simple: true });
    }
    loops
}

/// Returns, per triangle, its component (the smallest vertex index of the component).
pub fn triangle_components(mesh: &Mesh) -> Vec<u32> {
    let roots = super::vertex_components(mesh);
    mesh.triangles().iter().map(|t| roots[t[0] as usize]).collect()
}
