//! Retrodeformation benchmarks on the 1,000,000-vertex synthetic rib (DESIGN.md section 7):
//! one evaluation of the armature deformation (LBS) with 6 segments and blended fracture
//! zones, `weights auto`, and the whole demo history's verification.
//!
//! Run: `cargo bench --bench retro` (add `-- --vertices N` for another size).
//! Compare with NumPy: `python3 benches/numpy_lbs.py` (same sizes and weights layout).

#[path = "common.rs"]
mod common;
use common::*;

use relic::demo::{RibParams, rib, rib_segments, rib_steps};
use relic::ops::retro::{self, PoseRequest, Space};
use relic::rig::formats::{RigFile, read_rig};
use relic::rig::weights::VertexWeights;
use relic::rig::{Group, Weights, auto, skin};
use relic::store::{MemStore, State};

fn main() {
    let vertices = common::vertices_arg();
    let r = rib(RibParams { seed: 1, vertices }).expect("rib");
    let mesh = &r.fragmented;
    let rig_file = RigFile {
        format: "relic-rig".into(),
        version: 1,
        segments: rib_segments(&r.ground_truth),
        armature_matrix: None,
        mesh_matrix: None,
    };
    let rig = read_rig(&serde_json::to_string(&rig_file).expect("json")).expect("rig");
    println!(
        "synthetic rib: {} vertices, {} triangles, {} segments",
        mesh.vertex_count(),
        mesh.triangle_count(),
        rig.segments.len()
    );

    let (t_auto, (auto_w, summary)) = time(3, || auto::auto_weights(mesh, &rig, 2.0).expect("auto"));
    // Blended fracture zones: as if each fracture were still joined, weigh every vertex to its
    // nearest segment and blend the two nearest within 2 mm of each other (the oracle rib's
    // zones), so a share of the vertices has two entries.
    let one_piece = {
        let mut groups: Vec<Group> =
            rig.segments.iter().map(|s| Group { name: s.name.clone(), weights: vec![] }).collect();
        for (v, p) in mesh.positions().iter().enumerate() {
            let p = p.map(f64::from);
            let mut d: Vec<(f64, usize)> = rig
                .segments
                .iter()
                .enumerate()
                .map(|(k, s)| {
                    let (a, b) = (s.head.map(f64::from), s.tail.map(f64::from));
                    let ab = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
                    let ap = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
                    let t = ((ap[0] * ab[0] + ap[1] * ab[1] + ap[2] * ab[2])
                        / (ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2]))
                        .clamp(0.0, 1.0);
                    let q = [ap[0] - ab[0] * t, ap[1] - ab[1] * t, ap[2] - ab[2] * t];
                    ((q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt(), k)
                })
                .collect();
            d.sort_by(|x, y| x.0.total_cmp(&y.0));
            let gap = d[1].0 - d[0].0;
            if gap < 2.0 {
                let w1 = (0.5 + gap / 4.0) as f32;
                groups[d[0].1].weights.push((v as u32, w1));
                groups[d[1].1].weights.push((v as u32, 1.0 - w1));
            } else {
                groups[d[0].1].weights.push((v as u32, 1.0));
            }
        }
        Weights { groups }
    };
    let entries: usize = one_piece.groups.iter().map(|g| g.weights.len()).sum();
    println!(
        "weights: auto gave {} components, {} blended; the blended layout has {} entries ({:.1}% of vertices in a fracture zone)",
        summary.components,
        summary.blended_vertices,
        entries,
        100.0 * (entries - mesh.vertex_count()) as f64 / mesh.vertex_count() as f64
    );
    drop(auto_w);

    // A pose: the demo's restoration.
    let store = MemStore::new();
    let base = relic::store::write_mesh(&store, mesh).expect("mesh");
    let (mut state, _) = retro::import_rig(&store, &State::of_base(base), rig.clone(), None).expect("rig");
    state = retro::set_weights(&store, &state, &one_piece, None).expect("weights");
    for step in rib_steps(&r.ground_truth) {
        let req = PoseRequest {
            segment: step.segment.clone(),
            space: Space::Armature,
            translate: step.translate,
            rotate: step.rotate.map(|(a, d)| (String::new(), a, d)),
            quaternion: None,
            scale: step.scale.map(|s| [s; 3]),
        };
        let change = retro::pose_change(&store, &state, &req).expect("change");
        state = retro::set_channels(&store, &state, std::slice::from_ref(&change.channel)).expect("pose").0;
    }
    let pose = relic::store::read_pose(&store, &state.pose.expect("pose")).expect("pose");
    let rss0 = peak_rss_mb();
    let (t_build, vw) = time(5, || VertexWeights::build(&rig, &one_piece, mesh.vertex_count()));
    let (t_lbs, out) =
        time(21, || skin::deform(mesh.positions(), &vw, &pose.deform, &rig.premat, &rig.postmat));
    let (t_eval, _) = time(5, || relic::ops::evaluate(&store, &state).expect("evaluate"));
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let (t_lbs1, out1) = one.install(|| {
        time(11, || skin::deform(mesh.positions(), &vw, &pose.deform, &rig.premat, &rig.postmat))
    });
    assert_eq!(out, out1, "the same bits on one thread and on all");
    let mem_mesh = (mesh.vertex_count() * 12 + mesh.triangle_count() * 12) as f64 / 1e6;

    println!();
    println!("| what | median |");
    println!("| --- | --- |");
    println!(
        "| LBS kernel, {} threads (target <= 15 ms) | {:.1} ms |",
        rayon::current_num_threads(),
        t_lbs * 1e3
    );
    println!("| LBS kernel, 1 thread | {:.1} ms |", t_lbs1 * 1e3);
    println!("| per-vertex weight table from the groups | {:.1} ms |", t_build * 1e3);
    println!(
        "| whole evaluation from the store (read mesh, weights, pose; table; LBS) | {:.1} ms |",
        t_eval * 1e3
    );
    println!("| weights auto --blend 2 | {:.3} s |", t_auto);
    println!();
    println!(
        "in-memory mesh {:.1} MB; peak resident memory {:.0} MB (before the LBS runs: {:.0} MB)",
        mem_mesh,
        peak_rss_mb(),
        rss0
    );
}
