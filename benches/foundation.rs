//! Foundation benchmarks on the 1,000,000-vertex synthetic rib (DESIGN.md section 7):
//! STL import with welding, the result hash, `relic init` (import + store), reading the base
//! mesh back, verify, and the store's size beside the STL's.
//!
//! Run: `cargo bench --bench foundation` (add `-- --vertices N` for another size).
//! Compare with trimesh: `python3 benches/trimesh_import.py target/bench/rib.stl`.

#[path = "common.rs"]
mod common;
use common::*;

use relic::demo::{RibParams, rib};
use relic::io::{Format, atomic_write, read_mesh, write_mesh};
use relic::mesh::result_hash;
use relic::repo::{CommandContext, Repo};
use relic::store::{Signature, Timestamp};

fn main() {
    let vertices = common::vertices_arg();
    let out = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench");
    std::fs::create_dir_all(&out).expect("bench dir");
    let stl = out.join("rib.stl");

    let (t_gen, r) = time(1, || rib(RibParams { seed: 1, vertices }).expect("rib"));
    atomic_write(&stl, |w| write_mesh(w, &r.fragmented, Format::Stl, None)).expect("write STL");
    let stl_bytes = std::fs::metadata(&stl).expect("stl").len();
    println!(
        "synthetic rib: {} vertices, {} triangles, STL {:.1} MB (generated in {:.3} s)",
        r.fragmented.vertex_count(),
        r.fragmented.triangle_count(),
        stl_bytes as f64 / 1e6,
        t_gen
    );
    drop(r);
    let rss_before = peak_rss_mb();

    let (t_import, (mesh, _)) = time(5, || read_mesh(&stl).expect("import"));
    let (t_hash, hash) = time(5, || result_hash(&mesh));
    // The streamed readers of the other formats, on the same mesh.
    let mut other = Vec::new();
    for (name, format) in [("rib.ply", Format::Ply), ("rib.obj", Format::Obj)] {
        let path = out.join(name);
        atomic_write(&path, |w| write_mesh(w, &mesh, format, None)).expect("write");
        let bytes = std::fs::metadata(&path).expect("size").len();
        let (t, (m, _)) = time(5, || read_mesh(&path).expect("import"));
        assert_eq!(result_hash(&m), hash);
        other.push((name, bytes, t));
    }
    let mem_mesh = (mesh.vertex_count() * 12 + mesh.triangle_count() * 12) as f64 / 1e6;
    let ctx = CommandContext {
        author: Signature { name: "bench".into(), email: None },
        time: Timestamp { seconds: 0, offset_minutes: 0 },
        command: "bench".into(),
    };
    let repo_dir = out.join("repo");
    let (t_init, _) = time(3, || {
        let _ = std::fs::remove_dir_all(&repo_dir);
        std::fs::create_dir_all(&repo_dir).expect("repo dir");
        let (mesh, info) = read_mesh(&stl).expect("import");
        let op = relic::ops::Delineation {
            source: "rib.stl".into(),
            source_blake3: info.file_blake3,
            source_bytes: info.file_bytes,
            format: "stl".into(),
            encoding: info.encoding.into(),
            specimen: None,
            units: "mm".into(),
            vertices: mesh.vertex_count() as u64,
            triangles: mesh.triangle_count() as u64,
            welded_corners: info.corners_welded,
        };
        Repo::init(&repo_dir, &mesh, op, &ctx, "delineation").expect("init")
    });
    let repo = Repo::discover(&repo_dir).expect("repo");
    let head = repo.head().expect("head").commit();
    let state = repo.commit(&head).expect("commit").state;
    let (t_read, back) = time(5, || repo.evaluate(&state).expect("evaluate"));
    assert_eq!(result_hash(&back), hash);
    let (t_verify, v) = time(5, || repo.verify(&head).expect("verify"));
    assert!(v.ok());
    let store = dir_size(&repo.dot_dir().join("objects"));

    println!();
    println!("| what | median | target |");
    println!("| --- | --- | --- |");
    println!(
        "| import binary STL with welding (read + parse + weld) | {:.3} s | <= 1 s, >= 5x trimesh.load |",
        t_import
    );
    for (name, bytes, t) in &other {
        println!("| import {name} ({:.1} MB, streamed) | {t:.3} s | |", *bytes as f64 / 1e6);
    }
    println!("| result hash (blake3 of the canonical encoding) | {:.1} ms | |", t_hash * 1e3);
    println!("| relic init (import + chunk + compress + store + commit) | {:.3} s | |", t_init);
    println!("| read the base mesh back from the store (verified) | {:.3} s | |", t_read);
    println!("| verify HEAD (re-evaluate + hash) | {:.3} s | |", t_verify);
    println!();
    println!(
        "store after init: {:.1} MB ({:.1}% of the {:.1} MB STL; in-memory mesh {:.1} MB)",
        store as f64 / 1e6,
        100.0 * store as f64 / stl_bytes as f64,
        stl_bytes as f64 / 1e6,
        mem_mesh
    );
    println!(
        "peak resident memory: {:.0} MB (after generating the rib: {:.0} MB)",
        peak_rss_mb(),
        rss_before
    );
}
