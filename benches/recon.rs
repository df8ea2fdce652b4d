//! Reconstruction benchmarks on the 1,000,000-vertex synthetic rib (DESIGN.md section 7): the
//! commit of a sculpt moving 1% of the vertices (time and bytes added to the store), 10 Taubin
//! iterations, and fill-holes.
//!
//! Run: `cargo bench --bench recon` (add `-- --vertices N` for another size).

#[path = "common.rs"]
mod common;
use common::*;

use relic::demo::{RibParams, rib};
use relic::mesh::smooth::{Method, SmoothParams};
use relic::ops::recon::{self, ReconKind, ReconStep};
use relic::store::{FsStore, State};

fn main() {
    let vertices = common::vertices_arg();
    let r = rib(RibParams { seed: 1, vertices }).expect("rib");
    let mesh = r.fragmented;
    println!("synthetic rib: {} vertices, {} triangles", mesh.vertex_count(), mesh.triangle_count());
    let tmp = std::env::temp_dir().join(format!("relic-bench-recon-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let store = FsStore::new(&tmp).expect("store");
    let base = relic::store::write_mesh(&store, &mesh).expect("base");
    let state = State::of_base(base);
    let base_bytes = dir_size(&tmp);

    // A sculpt moving every 100th vertex, as `relic commit --mesh` records it.
    let sculpted = mesh
        .map_positions(|i, p| {
            if i % 100 != 0 {
                return p;
            }
            // A brush stroke: offsets that vary from vertex to vertex, up to 0.5 mm.
            let t = i as f32 * 1e-4;
            [p[0] + 0.5 * t.sin(), p[1] - 0.3 * (1.7 * t).cos(), p[2] + 0.2 * (0.3 * t).sin()]
        })
        .expect("sculpt");
    let t = Instant::now();
    let current = relic::ops::evaluate(&store, &state).expect("evaluate");
    let (offsets, pins) = recon::displacement(&current, &sculpted);
    let data = recon::write_displace(&store, &offsets, &pins).expect("write");
    let mut next = state.clone();
    next.recon.push(ReconStep { kind: ReconKind::Sculpt, data });
    relic::store::write_state(&store, &next).expect("state");
    let check = relic::mesh::result_hash(&relic::ops::evaluate(&store, &next).expect("evaluate"));
    let t_sculpt = t.elapsed().as_secs_f64();
    assert_eq!(check, relic::mesh::result_hash(&sculpted));
    let added = dir_size(&tmp) - base_bytes;

    let t = Instant::now();
    let params = SmoothParams {
        method: Method::Taubin,
        iterations: 10,
        factor: 0.5,
        region: None,
        move_boundary: false,
    };
    let (smoothed, movable) = relic::mesh::smooth::smooth(&mesh, &params);
    let t_taubin = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let target = mesh.with_positions(smoothed).expect("smoothed");
    let (offs, pins2) = recon::displacement(&mesh, &target);
    let t_taubin_delta = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let (tris, report) = relic::mesh::fill::fill_holes(&mesh, 64);
    let t_fill = t.elapsed().as_secs_f64();

    println!();
    println!("| what | result |");
    println!("| --- | --- |");
    println!(
        "| commit of a sculpt moving {} vertices (1%): evaluate, diff, store, re-evaluate, hash | {:.3} s |",
        offsets.len() + pins.len(),
        t_sculpt
    );
    println!(
        "| bytes added to the store by that sculpt | {} ({:.1} per moved vertex; base mesh {} bytes) |",
        added,
        added as f64 / (offsets.len() + pins.len()) as f64,
        base_bytes
    );
    println!(
        "| 10 Taubin iterations, whole mesh ({} movable vertices) | {:.3} s (+ {:.3} s to record the delta of {} vertices) |",
        movable,
        t_taubin,
        t_taubin_delta,
        offs.len() + pins2.len()
    );
    println!(
        "| fill-holes --max-edges 64 ({} loops, {} triangles) | {:.3} s |",
        report.filled.len(),
        tris.len(),
        t_fill
    );
    let _ = std::fs::remove_dir_all(&tmp);
}
