//! Laplacian and Taubin (λ|μ, shrink-free) smoothing of a whole mesh or a region, computed in
//! `f64` in a fixed order; the result is recorded as a displacement.

use super::Mesh;
use super::topology::Neighbors;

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
    // The neighbours and the boundary from one sorted edge list; with a region, only its
    // vertices' (the others never move, so theirs are never asked for).
    let (nb, boundary) = match &p.region {
        Some(r) => Neighbors::of_region(mesh, r),
        None => Neighbors::with_boundary(mesh),
    };
    let movable: Vec<usize> = (0..mesh.vertex_count())
        .filter(|&v| {
            (p.move_boundary || !boundary[v])
                && !nb.of(v).is_empty()
                && p.region.as_ref().is_none_or(|r| r[v])
        })
        .collect();
    // Positions in f64 for the movable vertices only (slot[v] indexes them); every other
    // vertex stays where the mesh has it, its f32 position read exactly as f64.
    let mut slot = vec![u32::MAX; mesh.vertex_count()];
    for (i, &v) in movable.iter().enumerate() {
        slot[v] = i as u32;
    }
    let mut pos: Vec<[f64; 3]> = movable.iter().map(|&v| mesh.positions()[v].map(f64::from)).collect();
    let at = |pos: &[[f64; 3]], v: usize| match slot[v] {
        u32::MAX => mesh.positions()[v].map(f64::from),
        i => pos[i as usize],
    };
    let step = |pos: &mut Vec<[f64; 3]>, f: f64| {
        let moved: Vec<[f64; 3]> = movable
            .iter()
            .map(|&v| {
                let ns = nb.of(v);
                let mut m = [0f64; 3];
                for &u in ns {
                    let q = at(pos, u as usize);
                    for k in 0..3 {
                        m[k] += q[k];
                    }
                }
                let c = at(pos, v);
                [0, 1, 2].map(|k| c[k] + f * (m[k] / ns.len() as f64 - c[k]))
            })
            .collect();
        for (q, moved) in pos.iter_mut().zip(moved) {
            *q = moved;
        }
    };
    for _ in 0..p.iterations {
        step(&mut pos, p.factor);
        if p.method == Method::Taubin {
            step(&mut pos, taubin_mu(p.factor));
        }
    }
    drop((nb, boundary, slot));
    let mut out = mesh.positions().to_vec();
    for (&v, q) in movable.iter().zip(&pos) {
        out[v] = q.map(|x| x as f32);
    }
    (out, movable.len())
}
