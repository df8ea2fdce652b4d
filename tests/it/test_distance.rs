//! Surface distances are exact: the bounding-volume search gives the brute-force value (every
//! vertex against every triangle) on real specimens — the same mesh moved, a remeshed copy and
//! two unrelated bones — and the same bits with any number of threads.

use crate::common::fixture;
use relic::history::diff::surface_distances;
use relic::io::read_mesh;
use relic::mesh::Mesh;
use relic::mesh::distance::{Surface, brute_force_distance};
use std::collections::HashMap;

fn load(name: &str) -> Mesh {
    read_mesh(&fixture(&format!("real/{name}"))).expect("fixture").0
}

/// Every triangle split into four at its edge midpoints, then every vertex pushed by a smooth
/// field of up to `amp` mm: a different topology of nearly the same surface.
fn remeshed(m: &Mesh, amp: f32) -> Mesh {
    let mut pos = m.positions().to_vec();
    let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
    let mut tris = Vec::new();
    for t in m.triangles() {
        let mut e = [0u32; 3];
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let key = (a.min(b), a.max(b));
            e[k] = *mid.entry(key).or_insert_with(|| {
                let (p, q) = (pos[a as usize], pos[b as usize]);
                pos.push([0, 1, 2].map(|i| (p[i] + q[i]) / 2.0));
                (pos.len() - 1) as u32
            });
        }
        tris.extend([[t[0], e[0], e[2]], [e[0], t[1], e[1]], [e[2], e[1], t[2]], [e[0], e[1], e[2]]]);
    }
    for p in &mut pos {
        let w = (p[0] * 0.21).sin() * (p[1] * 0.17).cos();
        *p = [p[0] + amp * w, p[1] - amp * 0.5 * w, p[2] + amp * (p[2] * 0.3).sin()];
    }
    Mesh::new(pos, tris).expect("remeshed")
}

/// `m` moved so that its bounding-box centre is `to`'s.
fn centred_on(m: &Mesh, to: &Mesh) -> Mesh {
    let centre = |m: &Mesh| {
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for p in m.positions() {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        [0, 1, 2].map(|k| (lo[k] + hi[k]) / 2.0)
    };
    let (c, d) = (centre(m), centre(to));
    m.map_positions(|_, p| [0, 1, 2].map(|k| p[k] - c[k] + d[k])).expect("moved")
}

fn close(x: f64, y: f64) -> bool {
    (x - y).abs() <= 1e-9 * x.abs().max(y.abs()) || x == y
}

/// Checks every third vertex of each mesh against every triangle of the other (brute force), and
/// that the Hausdorff and mean distances are those of the per-vertex distances.
fn check_pair(a: &Mesh, b: &Mesh, what: &str) -> (f64, f64) {
    use rayon::prelude::*;
    let (h, mean, ba) = surface_distances(a, b);
    let ab = Surface::new(b).distances(a.positions());
    for (from, to, d, dir) in [(a, b, &ab, "A to B"), (b, a, &ba, "B to A")] {
        let bad = (0..from.vertex_count())
            .into_par_iter()
            .step_by(3)
            .find_first(|&v| !close(d[v], brute_force_distance(from.positions()[v], to)));
        assert!(bad.is_none(), "{what}, {dir}: vertex {bad:?} differs from brute force");
    }
    let max = |d: &[f64]| d.iter().copied().fold(0.0, f64::max);
    let avg = |d: &[f64]| d.iter().sum::<f64>() / d.len() as f64;
    assert_eq!(h, max(&ab).max(max(&ba)), "{what}: Hausdorff");
    assert!(close(mean, (avg(&ab) + avg(&ba)) / 2.0), "{what}: mean");
    (h, mean)
}

#[test]
fn distances_equal_brute_force_on_moved_remeshed_and_unrelated_meshes() {
    let patella = load("vhf_left_patella.stl");
    let moved = patella.map_positions(|_, p| [p[0] + 0.7, p[1] - 0.2, p[2] + 0.4]).expect("moved");
    let (h, _) = check_pair(&patella, &moved, "moved");
    assert!(h > 0.1 && h < 0.9, "a copy moved by 0.83 mm: {h}");
    // A local edit: the same vertices, two thirds of them bit for bit (at distance 0, found from
    // the vertex of the same index), the rest pushed out by up to 0.5 mm.
    let third = patella.vertex_count() / 3;
    let edited = patella
        .map_positions(
            |i, p| if i < third { [p[0] + 0.5 * (i as f32 * 0.01).sin(), p[1], p[2] + 0.2] } else { p },
        )
        .expect("edited");
    let (h, mean) = check_pair(&patella, &edited, "edited");
    assert!(h > 0.1 && mean > 0.0 && mean < h / 2.0, "edited: {h} {mean}");
    let (h, mean) = check_pair(&patella, &remeshed(&patella, 0.4), "remeshed");
    assert!(h > 0.0 && mean > 0.0 && mean < h, "remeshed: {h} {mean}");
    let molar = centred_on(&load("pongo_molar_enamel_surface.ply"), &patella);
    let (h, mean) = check_pair(&patella, &molar, "unrelated");
    assert!(h > 1.0 && mean > 0.1, "unrelated bones are far apart: {h} {mean}");
    // Points far outside the surface, and a point on it.
    let s = Surface::new(&patella);
    let p = patella.positions()[17];
    assert_eq!(s.distance(p), 0.0);
    for q in [[1e4, -3e3, 7.5], [-250.0, 0.0, 0.0], [p[0], p[1] + 40.0, p[2]]] {
        assert!(close(s.distance(q), brute_force_distance(q, &patella)), "{q:?}");
    }
}

#[test]
fn distances_are_the_same_bits_with_any_number_of_threads() {
    let patella = load("vhf_left_patella.stl");
    let other = remeshed(&patella, 0.6);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
        pool.install(|| surface_distances(&patella, &other))
    };
    let one = run(1);
    for threads in [2, 3, 8] {
        let r = run(threads);
        assert_eq!((one.0.to_bits(), one.1.to_bits()), (r.0.to_bits(), r.1.to_bits()), "{threads} threads");
        assert!(one.2.iter().zip(&r.2).all(|(x, y)| x.to_bits() == y.to_bits()), "{threads} threads");
    }
}
