//! History benchmarks on the 1,000,000-vertex synthetic rib (DESIGN.md section 7): the diff of
//! two results with the same base — per-vertex statistics and the symmetric Hausdorff and mean
//! surface distances.
//!
//! Run: `cargo bench --bench history` (add `-- --vertices N` for another size).

#[path = "common.rs"]
mod common;
use common::*;

use relic::demo::{RibParams, rib};
use relic::history::diff;

fn main() {
    let vertices = common::vertices_arg();
    let r = rib(RibParams { seed: 1, vertices }).expect("rib");
    // Two teams' restorations: the same but for fragments 4 to 6, turned 2° further about the
    // fracture between fragments 3 and 4 (the diff test's 10° against 12°).
    let a = &r.truth;
    let turned = turned_rib(&r, 2.0);
    let b = &turned;
    println!("two results of {} vertices, {} triangles each", a.vertex_count(), a.triangle_count());
    let t = Instant::now();
    let v = diff::vertex_diff(a, b, 0.1).expect("same vertices");
    let t_vertices = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let (h, mean, _) = diff::surface_distances(a, b);
    let t_surface = t.elapsed().as_secs_f64();
    println!();
    println!("| what | time | result |");
    println!("| --- | --- | --- |");
    println!(
        "| per-vertex max/mean/RMS (target <= 100 ms) | {:.1} ms | max {:.3} mm, RMS {:.3} mm |",
        t_vertices * 1e3,
        v.max_mm,
        v.rms_mm
    );
    println!(
        "| symmetric Hausdorff + mean surface distance (target <= 2 s) | {:.3} s | {:.3} mm, {:.3} mm |",
        t_surface, h, mean
    );
}
