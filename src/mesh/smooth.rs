//! Laplacian and Taubin (λ|μ, shrink-free) smoothing of a whole mesh or a region, computed in
//! `f64` in a fixed order; the result is recorded as a displacement.

use super::Mesh;
use super::topology::{Neighbors, boundary_vertices};

/// Which smoothing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// `p += λ (mean of neighbours − p)`, repeated: shrinks.
    Laplacian,
    /// A λ step then a μ step per iteration (μ = −λ / (1 − 0.1 λ)): keeps the volume.
    Taubin,
}

/// Parameters of a smoothing.
#[derive(Debug, Clone, PartialEq)]
pub struct SmoothParams {
    /// Which smoothing.
    pub method: Method,
    /// Iterations.
    pub iterations: u32,
    /// λ, the step factor (0 < λ ≤ 1).
    pub factor: f64,
    /// Which vertices may move (none: all).
    pub region: Option<Vec<bool>>,
    /// Whether boundary vertices may move.
    pub move_boundary: bool,
}

/// Taubin's pass-band constant `k_pb`: μ = −λ / (1 − k_pb λ).
pub const TAUBIN_PASS_BAND: f64 = 0.1;

/// Returns μ for a λ.
pub fn taubin_mu(lambda: f64) -> f64 {
    -lambda / (1.0 - TAUBIN_PASS_BAND * lambda)
}

/// Smooths `mesh`; returns the new positions (`f32`) and how many vertices could move.
pub fn smooth(mesh: &Mesh, p: &SmoothParams) -> (Vec<[f32; 3]>, usize) {
    let nb = Neighbors::new(mesh);
    let boundary = if p.move_boundary { vec![false; mesh.vertex_count()] } else { boundary_vertices(mesh) };
    let movable: Vec<usize> = (0..mesh.vertex_count())
        .filter(|&v| !boundary[v] && !nb.of(v).is_empty() && p.region.as_ref().is_none_or(|r| r[v]))
        .collect();
    let mut pos: Vec<[f64; 3]> = mesh.positions().iter().map(|q| q.map(f64::from)).collect();
    let step = |pos: &mut Vec<[f64; 3]>, f: f64| {
        let moved: Vec<[f64; 3]> = movable
            .iter()
            .map(|&v| {
                let ns = nb.of(v);
                let mut m = [0f64; 3];
                for &u in ns {
                    for k in 0..3 {
                        m[k] += pos[u as usize][k];
                    }
                }
                let c = pos[v];
                [0, 1, 2].map(|k| c[k] + f * (m[k] / ns.len() as f64 - c[k]))
            })
            .collect();
        for (&v, q) in movable.iter().zip(moved) {
            pos[v] = q;
        }
    };
    for _ in 0..p.iterations {
        step(&mut pos, p.factor);
        if p.method == Method::Taubin {
            step(&mut pos, taubin_mu(p.factor));
        }
    }
    (pos.iter().map(|q| q.map(|x| x as f32)).collect(), movable.len())
}
