//! Exact surface distances (symmetric Hausdorff and mean, point-to-triangle) between two
//! 1,000,000-vertex meshes of every kind of topology: the same vertices moved (a rib turned 2°
//! at a fracture, as two teams' restorations), a remeshed copy (the same bone tessellated at
//! another resolution, nudged by 0.3 mm), and two unrelated surfaces (two ribs of different
//! fracture seeds, one shifted by 2 mm). Each row: building both indexes and querying both ways,
//! with the thread count rayon picks (`RAYON_NUM_THREADS` sets it), and the same two parts timed
//! apart.
//!
//! Run: `cargo bench --bench distance` (add `-- --vertices N` for another size, or
//! `-- --a A.ply --b B.ply` to time two mesh files instead).

#[path = "common.rs"]
mod common;
use common::*;

use relic::demo::{RibParams, rib};
use relic::history::diff::surface_distances;
use relic::mesh::Mesh;
use relic::mesh::distance::Surface;

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned()
}

fn row(what: &str, a: &Mesh, b: &Mesh) {
    let (t, (h, mean, _)) = time(3, || surface_distances(a, b));
    // The same work in its two parts: indexing both surfaces, then the queries both ways.
    let (build, (sa, sb)) = time(3, || (Surface::new(a), Surface::new(b)));
    let (query, n) = time(3, || sb.distances(a.positions()).len() + sa.distances(b.positions()).len());
    println!(
        "| {what} | {} + {} | {:.3} s | {:.3} s + {:.3} s | {:.9} mm | {:.9} mm |",
        a.vertex_count(),
        b.vertex_count(),
        t,
        build,
        query,
        h,
        mean
    );
    assert_eq!(n, a.vertex_count() + b.vertex_count());
}

fn main() {
    println!("threads: {}", rayon::current_num_threads());
    println!("| pair | vertices | time (median of 3) | index both + query both | Hausdorff | mean |");
    println!("| --- | --- | --- | --- | --- | --- |");
    if let (Some(a), Some(b)) = (arg("--a"), arg("--b")) {
        let read = |p: &str| relic::io::read_mesh(std::path::Path::new(p)).expect("mesh").0;
        row("files", &read(&a), &read(&b));
        return;
    }
    let vertices = vertices_arg();
    let r = rib(RibParams { seed: 1, vertices }).expect("rib");
    let a = &r.truth;
    // The same vertices, fragments 4 to 6 turned 2° about the fracture between 3 and 4.
    let turned = turned_rib(&r, 2.0);
    row("same vertices, turned 2°", a, &turned);
    drop(turned);
    let other_res = rib(RibParams { seed: 1, vertices: vertices * 9 / 10 }).expect("rib").truth;
    let remeshed = other_res.map_positions(|_, p| [p[0] + 0.3, p[1], p[2]]).expect("moved");
    drop(other_res);
    row("remeshed (0.9× the vertices), moved 0.3 mm", a, &remeshed);
    drop(remeshed);
    let other = rib(RibParams { seed: 2, vertices }).expect("rib").fragmented;
    let unrelated = other.map_positions(|_, p| [p[0], p[1] + 2.0, p[2] - 1.0]).expect("moved");
    drop(other);
    row("unrelated (another fractured rib, moved 2.2 mm)", a, &unrelated);
    println!("peak memory: {:.0} MB", peak_rss_mb());
}
