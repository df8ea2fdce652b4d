//! Reconstruction through the command line: edits made elsewhere, infill, smoothing, island
//! removal, reflection, the stack under pose changes, provenance, and bad input.

use crate::common::{TestEnv, fixture};
use relic::io::Format;
use relic::mesh::Mesh;
use serde_json::Value;
use std::path::Path;

fn json(out: &str) -> Value {
    serde_json::from_str(out).expect("valid JSON")
}

fn read(p: &Path) -> Mesh {
    relic::io::read_mesh(p).expect("mesh").0
}

fn write(p: &Path, m: &Mesh) {
    relic::io::atomic_write(p, |w| relic::io::write_mesh(w, m, Format::from_path(p).expect("format"), None))
        .expect("write");
}

fn objects_bytes(dir: &Path) -> u64 {
    fn walk(p: &Path) -> u64 {
        std::fs::read_dir(p).map_or(0, |es| {
            es.flatten()
                .map(
                    |e| if e.path().is_dir() { walk(&e.path()) } else { e.metadata().map_or(0, |m| m.len()) },
                )
                .sum()
        })
    }
    walk(&dir.join(".relic/objects"))
}

fn init(env: &TestEnv, rel: &str) {
    env.run(&["init", fixture(rel).to_str().expect("path")]).ok();
}

#[test]
fn a_sculpted_copy_is_a_sparse_delta_with_the_files_hash() {
    let env = TestEnv::new();
    init(&env, "real/vhf_left_tibia.stl");
    env.run(&["export", "-o", "cur.ply"]).ok();
    let cur = read(&env.path().join("cur.ply"));
    // Sculpt: push 1% of the vertices (every 100th) outwards by up to half a millimetre.
    let sculpted = cur
        .map_positions(|i, p| {
            if i % 100 == 0 { [p[0] + 0.37, p[1] - 0.21 * (i % 7) as f32 / 7.0, p[2] + 0.5] } else { p }
        })
        .expect("sculpt");
    write(&env.path().join("sculpted.ply"), &sculpted);
    let before = objects_bytes(env.path());
    env.run(&["commit", "--mesh", "sculpted.ply", "-m", "sculpt the condyle", "--kind", "sculpt"]).ok();
    let grown = objects_bytes(env.path()) - before;
    let moved = cur.vertex_count().div_ceil(100) as u64;
    let show = json(env.run(&["show", "--json"]).ok());
    assert_eq!(show["op"]["representation"], "displacement");
    assert_eq!(show["op"]["moved_vertices"], moved);
    assert_eq!(show["provenance"]["reconstructed"], moved);
    let file_hash =
        env.run(&["hash", "sculpted.ply"]).ok().split_whitespace().next().expect("hash").to_string();
    assert_eq!(show["result"], file_hash.as_str());
    // 16 bytes per moved vertex plus a commit, a state and a log entry — not a copy of the mesh.
    assert!(grown < moved * 16 + 4096, "the store grew by {grown} bytes for {moved} moved vertices");
    env.run(&["verify", "--all"]).ok();
    env.run(&["export", "-o", "prov.ply", "--color", "provenance"]).ok();
}

#[test]
fn a_remeshed_copy_is_new_topology_anchored_to_the_old() {
    let env = TestEnv::new();
    init(&env, "real/vhf_left_patella.stl");
    env.run(&["export", "-o", "cur.ply"]).ok();
    let cur = read(&env.path().join("cur.ply"));
    // Split the first 50 triangles at their centroids, nudged outwards: new vertices.
    let (mut pos, tris) = cur.clone().into_parts();
    let mut out = Vec::new();
    for (k, t) in tris.iter().enumerate() {
        if k < 50 {
            let c = [0, 1, 2].map(|a| {
                (pos[t[0] as usize][a] + pos[t[1] as usize][a] + pos[t[2] as usize][a]) / 3.0 + 0.05
            });
            let n = pos.len() as u32;
            pos.push(c);
            out.extend([[t[0], t[1], n], [t[1], t[2], n], [t[2], t[0], n]]);
        } else {
            out.push(*t);
        }
    }
    let remeshed = Mesh::new(pos, out).expect("remeshed");
    write(&env.path().join("remeshed.obj"), &remeshed);
    env.run(&["commit", "--mesh", "remeshed.obj", "-m", "dyntopo sculpt", "--kind", "sculpt"]).ok();
    let show = json(env.run(&["show", "--json"]).ok());
    assert_eq!(show["op"]["representation"], "remesh");
    assert_eq!(show["op"]["added_vertices"], 50);
    assert_eq!(show["provenance"]["reconstructed"], 50);
    assert_eq!(show["mesh"]["vertices"], cur.vertex_count() + 50);
    let file_hash =
        env.run(&["hash", "remeshed.obj"]).ok().split_whitespace().next().expect("hash").to_string();
    assert_eq!(show["result"], file_hash.as_str());
    env.run(&["verify", "--all"]).ok();
    env.run(&["fsck"]).ok();
}

#[test]
fn a_pose_change_after_a_sculpt_keeps_the_sculpt_on_its_vertices() {
    let env = TestEnv::new();
    let dir = fixture("blender/rib");
    let d = |f: &str| dir.join(f).display().to_string();
    env.run(&["init", &d("base.obj")]).ok();
    env.run(&["rig", "import", "--format", "blender", &d("rig.json")]).ok();
    env.run(&["weights", "import", "--format", "blender", &d("weights.json")]).ok();
    env.run(&["pose", "seg3", "--translate", "0,1,0"]).ok();
    env.run(&["export", "-o", "posed.ply"]).ok();
    let posed = read(&env.path().join("posed.ply"));
    let sculpt = |i: usize| if i % 50 == 0 { [0.25f32, -0.125, 0.5] } else { [0.0; 3] };
    let sculpted = posed
        .map_positions(|i, p| [p[0] + sculpt(i)[0], p[1] + sculpt(i)[1], p[2] + sculpt(i)[2]])
        .expect("s");
    write(&env.path().join("sculpted.ply"), &sculpted);
    env.run(&["commit", "--mesh", "sculpted.ply", "-m", "sculpt", "--kind", "sculpt"]).ok();
    // A later pose change re-evaluates the stack on the new deformed mesh.
    env.run(&["pose", "seg5", "--rotate", "Z:4"]).ok();
    env.run(&["export", "-o", "after.ply"]).ok();
    env.run(&["checkout", "HEAD~2"]).ok(); // the pose before the sculpt …
    env.run(&["pose", "seg5", "--rotate", "Z:4"]).ok(); // … with the same change, no sculpt
    env.run(&["export", "-o", "unsculpted.ply"]).ok();
    let after = read(&env.path().join("after.ply"));
    let plain = read(&env.path().join("unsculpted.ply"));
    for (i, (a, b)) in after.positions().iter().zip(plain.positions()).enumerate() {
        for k in 0..3 {
            let d = a[k] - b[k];
            assert!((d - sculpt(i)[k]).abs() < 1e-4, "vertex {i}: offset {d}, sculpted {}", sculpt(i)[k]);
        }
    }
    env.run(&["switch", "main"]).ok();
    env.run(&["verify", "--all"]).ok();
}

#[test]
fn fill_holes_closes_the_craniums_small_loops_and_leaves_the_molars_big_one() {
    let env = TestEnv::new();
    init(&env, "real/neanderthal_saccopastore1_cranium.ply");
    let out = env.run(&["fill-holes", "--max-edges", "3"]);
    out.ok();
    let show = json(env.run(&["show", "--json"]).ok());
    let filled: Vec<u64> =
        show["op"]["filled"].as_array().expect("filled").iter().map(|v| v.as_u64().expect("n")).collect();
    let left: Vec<u64> =
        show["op"]["left"].as_array().expect("left").iter().map(|v| v.as_u64().expect("n")).collect();
    assert_eq!(filled.len() + left.len(), 32, "the cranium has 32 small loops");
    // Loops of ≤ 3 edges are left only when a patch would make an edge non-manifold, and said so.
    let pockets = left.iter().filter(|&&n| n <= 3).count();
    assert!(filled.iter().all(|&n| n <= 3) && pockets > 0, "{left:?}");
    assert!(out.stderr.contains(&format!("{pockets} loops of ")), "{}", out.stderr);
    assert!(out.stderr.contains("would give an edge of the surface a third triangle"), "{}", out.stderr);
    assert_eq!(show["mesh"]["non_manifold_edges"], 75, "no new non-manifold edge");
    let partial = show["mesh"]["boundary_edges"].as_u64().expect("b");
    assert!(partial > 0 && partial < 57);
    env.run(&["fill-holes", "--max-edges", "7"]).ok();
    let show = json(env.run(&["show", "--json"]).ok());
    // The cranium's holes are pockets beside its 75 non-manifold edges: a patch closing one
    // through an ordinary two-triangle edge would make that edge non-manifold, so such pockets
    // are left; every other loop of ≤ 7 edges is closed.
    assert_eq!(show["mesh"]["non_manifold_edges"], 75, "no new non-manifold edge");
    let rest = show["mesh"]["boundary_edges"].as_u64().expect("b");
    assert!(rest < partial, "{rest} boundary edges left");
    let left = show["op"]["left"].as_array().expect("left").len();
    assert!(left > 0 && left < 32, "{left} loops left");
    env.run(&["verify", "--all"]).ok();

    let env = TestEnv::new();
    init(&env, "real/pongo_molar_enamel_surface.ply");
    // Nothing to do is success: a message, exit 0, and no commit.
    let nothing = env.run(&["fill-holes", "--max-edges", "727"]);
    nothing.ok();
    assert!(nothing.stderr.contains("no boundary loop of at most 727 edges"), "{}", nothing.stderr);
    assert!(nothing.stderr.contains("left: 1 loop of 728 edges"), "{}", nothing.stderr);
    assert_eq!(json(env.run(&["log", "--json"]).ok()).as_array().expect("log").len(), 1, "nothing committed");
    env.run(&["fill-holes", "--max-edges", "728"]).ok();
    let show = json(env.run(&["show", "--json"]).ok());
    assert_eq!(show["op"]["filled"], serde_json::json!([728]));
    assert_eq!(show["mesh"]["boundary_edges"], 0);
    assert!(show["mesh"]["volume"].as_f64().expect("closed") > 0.0, "the patch faces outwards");
    // The patch is new surface between original vertices: the report counts its area as
    // reconstructed (all of it, and nothing else, since no vertex moved).
    let area =
        |rev: &str| json(env.run(&["show", rev, "--json"]).ok())["mesh"]["area"].as_f64().expect("area");
    let (before, after) = (area("HEAD~1"), area("HEAD"));
    assert!(after > before);
    env.run(&["report", "-o", "md", "--format", "md"]).ok();
    let md = std::fs::read_to_string(env.path().join("md/README.md")).expect("report");
    let want = format!("reconstructed share of the surface **{:.2} %**", (after - before) / after * 100.0);
    assert!(md.contains(&want), "lacks {want:?}");
    let none = format!("area {before:.3} mm²; reconstructed share of the surface 0.00 %");
    assert!(md.contains(&none), "the delineation has none: lacks {none:?}");
}

#[test]
fn remove_islands_removes_exactly_the_three_specks_of_the_fractured_tibia() {
    let env = TestEnv::new();
    init(&env, "real/tibia_pcl_avulsion_fracture_fragments.stl");
    env.run(&["remove-islands", "--min-triangles", "10"]).ok();
    let show = json(env.run(&["show", "--json"]).ok());
    assert_eq!(show["op"]["removed_components"], 3);
    assert_eq!(show["op"]["removed_triangles"], 24);
    assert_eq!(show["mesh"]["components"], 5);
    assert_eq!(show["mesh"]["triangles"], 69_862 - 24);
    env.run(&["verify", "--all"]).ok();
}

#[test]
fn taubin_keeps_the_volume_laplacian_shrinks_and_regions_stay_regions() {
    let volume_after = |method: &str| {
        let env = TestEnv::new();
        init(&env, "real/vhf_left_tibia.stl");
        env.run(&["smooth", "--method", method, "--iterations", "10"]).ok();
        let show = json(env.run(&["show", "--json"]).ok());
        show["mesh"]["volume"].as_f64().expect("volume") / 258_674.326_854_240_64
    };
    let taubin = volume_after("taubin");
    let laplacian = volume_after("laplacian");
    assert!((taubin - 1.0).abs() < 0.01, "Taubin changed the volume by {:.3}%", (taubin - 1.0) * 100.0);
    assert!(laplacian < 0.99, "Laplacian kept {:.3}% of the volume", laplacian * 100.0);

    let env = TestEnv::new();
    init(&env, "real/vhf_left_tibia.stl");
    env.run(&["export", "-o", "before.ply"]).ok();
    let before = read(&env.path().join("before.ply"));
    let c = before.positions()[1000];
    let sphere = format!("{},{},{},8", c[0], c[1], c[2]);
    env.run(&["smooth", "--region", &sphere, "--iterations", "5"]).ok();
    env.run(&["export", "-o", "after.ply"]).ok();
    let after = read(&env.path().join("after.ply"));
    let mut moved = 0;
    for (p, q) in before.positions().iter().zip(after.positions()) {
        let inside = (0..3).map(|k| (f64::from(p[k]) - f64::from(c[k])).powi(2)).sum::<f64>() <= 64.0;
        if p != q {
            assert!(inside, "a vertex outside the region moved");
            moved += 1;
        }
    }
    assert!(moved > 10);
    // A region given as a file of vertex indices.
    std::fs::write(env.path().join("region.txt"), "# a few vertices\n1 2 3\n4,5\n").expect("region");
    env.run(&["smooth", "--region", "region.txt"]).ok();
    let show = json(env.run(&["show", "--json"]).ok());
    assert!(show["op"]["moved_vertices"].as_u64().expect("moved") <= 5);
    env.run(&["verify", "--all"]).ok();
}

#[test]
fn reflecting_twice_gives_the_original_bits_back() {
    let env = TestEnv::new();
    init(&env, "real/vhf_left_patella.stl");
    let original = json(env.run(&["show", "--json"]).ok())["result"].clone();
    for plane in ["X=0", "0.3,1,-0.2,4.5"] {
        env.run(&["reflect", "--plane", plane]).ok();
        let once = json(env.run(&["show", "--json"]).ok());
        assert_ne!(once["result"], original);
        assert!(once["mesh"]["volume"].as_f64().expect("v") > 0.0, "winding kept outward");
        env.run(&["reflect", "--plane", plane]).ok();
        assert_eq!(json(env.run(&["show", "--json"]).ok())["result"], original, "{plane}");
    }
    // Through the origin and perpendicular to an axis, a reflection is exact on its own too.
    env.run(&["reflect", "--plane", "Y=0"]).ok();
    env.run(&["reflect", "--plane", "X=0"]).ok();
    env.run(&["reflect", "--plane", "X=0"]).ok();
    env.run(&["reflect", "--plane", "Y=0"]).ok();
    assert_eq!(json(env.run(&["show", "--json"]).ok())["result"], original);
    env.run(&["verify", "--all"]).ok();
}

#[test]
fn bad_reconstruction_input_is_refused() {
    let env = TestEnv::new();
    init(&env, "real/vhf_left_patella.stl");
    let commits = || json(env.run(&["log", "--json"]).ok()).as_array().expect("log").len();
    std::fs::write(env.path().join("nan.obj"), "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n").expect("nan");
    env.run(&["export", "-o", "same.ply"]).ok();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["commit", "--mesh", "nan.obj", "-m", "x"], "not finite"),
        (vec!["commit", "--mesh", "missing.ply", "-m", "x"], "cannot read"),
        (vec!["smooth", "--region", "1000,1000,1000,1"], "holds no vertex"),
        (vec!["smooth", "--region", "0,0,0,-1"], "radius must be positive"),
        (vec!["smooth", "--iterations", "0"], "--iterations 0"),
        (vec!["smooth", "--factor", "0"], "--factor 0"),
        (vec!["smooth", "--factor", "-0.5"], "--factor -0.5"),
        (vec!["fill-holes", "--max-edges", "0"], "--max-edges 0"),
        (vec!["remove-islands", "--min-triangles", "0"], "--min-triangles 0"),
        (vec!["remove-islands", "--min-triangles", "100000"], "remove the whole mesh"),
        (vec!["reflect", "--plane", "W=0"], "--plane"),
        (vec!["reflect", "--plane", "0,0,0,1"], "must not be zero"),
    ];
    let before = commits();
    for (args, needle) in cases {
        env.run(&args).fails(2, needle);
        assert_eq!(commits(), before, "{args:?} recorded a commit");
    }
    // Nothing to do is not bad input: exit 0 with a message, and no commit.
    for (args, needle) in [
        (vec!["fill-holes"], "nothing to fill"),
        (vec!["remove-islands", "--min-triangles", "10"], "nothing to remove"),
        (vec!["commit", "--mesh", "same.ply", "-m", "x"], "nothing committed"),
    ] {
        let out = env.run(&args);
        out.ok();
        assert!(out.stderr.contains(needle), "{args:?}: {}", out.stderr);
        assert_eq!(commits(), before, "{args:?} recorded a commit");
        // With --json the output is still JSON: null, the commit it did not make.
        let mut json = args.clone();
        json.push("--json");
        let out = env.run(&json);
        assert_eq!(out.ok().trim(), "null", "{json:?}");
        assert_eq!(commits(), before, "{json:?} recorded a commit");
    }
}
