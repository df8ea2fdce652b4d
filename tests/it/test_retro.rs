//! Retrodeformation through the command line: every Blender oracle case replayed as a user
//! would, plastic steps, inverse poses, automatic weights, measurements and bad input.

use crate::common::{TestEnv, fixture};
use relic::mesh::Mesh;
use serde_json::Value;
use std::path::Path;

fn json(out: &str) -> Value {
    serde_json::from_str(out).expect("valid JSON")
}

fn read_mesh(p: &Path) -> Mesh {
    relic::io::read_mesh(p).expect("mesh").0
}

fn max_diff(a: &Mesh, b: &Mesh) -> f64 {
    assert_eq!(a.vertex_count(), b.vertex_count());
    a.positions()
        .iter()
        .zip(b.positions())
        .flat_map(|(p, q)| (0..3).map(move |k| (f64::from(p[k]) - f64::from(q[k])).abs()))
        .fold(0.0, f64::max)
}

/// `init base.obj`, `rig import`, `weights import` (Blender's step 0), `pose import steps.json`.
fn replay(env: &TestEnv, case: &str) -> Vec<Value> {
    let dir = fixture(&format!("blender/{case}"));
    let d = |f: &str| dir.join(f).display().to_string();
    env.run(&["init", &d("base.obj")]).ok();
    env.run(&["rig", "import", "--format", "blender", &d("rig.json")]).ok();
    env.run(&["weights", "import", "--format", "blender", &d("weights.json")]).ok();
    env.run(&["pose", "import", "--format", "blender", &d("steps.json")]).ok();
    let log = json(env.run(&["log", "--json"]).ok());
    log.as_array().expect("log").clone()
}

/// Replays an oracle case and compares every step's export and pose matrices with Blender's.
/// Returns (max vertex error, bit-exact steps, steps).
fn check_case(case: &str) -> (f64, usize, usize) {
    let env = TestEnv::new();
    let log = replay(&env, case);
    let dir = fixture(&format!("blender/{case}"));
    let steps = json(&std::fs::read_to_string(dir.join("steps.json")).expect("steps"));
    let posed = json(&std::fs::read_to_string(dir.join("pose_matrices.json")).expect("pose matrices"));
    let base = read_mesh(&dir.join("base.obj"));
    let max_coord = base.positions().iter().flatten().fold(0f32, |m, v| m.max(v.abs())) as f64;
    let tol = 1e-6 * max_coord;
    let mut worst = 0f64;
    let mut exact = 0;
    let steps = steps["steps"].as_array().expect("steps");
    for step in steps {
        let index = step["index"].as_u64().expect("index");
        let name = step["name"].as_str().expect("name");
        // Step 0 (rest) is the weights import; each later step is the commit named after it.
        let commit = if index == 0 {
            log.iter().rev().find(|c| c["op"]["kind"] == "weights-import").expect("weights import")
        } else {
            log.iter().find(|c| c["message"] == name).unwrap_or_else(|| panic!("no commit for step {name}"))
        };
        let id = commit["id"].as_str().expect("id");
        let out = env.path().join(format!("step_{index:02}.obj"));
        env.run(&["export", id, "-o", out.to_str().expect("path")]).ok();
        let ours = read_mesh(&out);
        let theirs = read_mesh(&dir.join(format!("deformed_{index:02}.obj")));
        let err = max_diff(&ours, &theirs);
        assert!(err <= tol, "{case} step {index} ({name}): max vertex error {err:e} mm > {tol:e}");
        worst = worst.max(err);
        exact += usize::from(ours == theirs);
        let show = json(env.run(&["show", id, "--json"]).ok());
        for seg in show["segments"].as_array().expect("segments") {
            let bone =
                &posed["steps"][index as usize]["bones"][seg["segment"].as_str().expect("name")]["matrix"];
            for r in 0..4 {
                for c in 0..4 {
                    let (a, b) =
                        (seg["pose_matrix"][r][c].as_f64().expect("f"), bone[r][c].as_f64().expect("f"));
                    assert!(
                        (a - b).abs() <= tol.max(1e-6),
                        "{case} step {index} {} pose matrix [{r}][{c}]: {a} vs {b}",
                        seg["segment"]
                    );
                }
            }
        }
    }
    env.run(&["verify", "--all"]).ok();
    env.run(&["fsck"]).ok();
    (worst, exact, steps.len())
}

#[test]
fn oracle_rib_replays_through_the_cli() {
    let (err, exact, n) = check_case("rib");
    eprintln!("rib: max vertex error {err:e} mm; {exact}/{n} steps bit-exact");
    assert_eq!(exact, n, "the rib case is bit-exact");
}

#[test]
fn oracle_frontal_with_its_stage_b_rig_replays_through_the_cli() {
    let (err, exact, n) = check_case("frontal");
    eprintln!("frontal: max vertex error {err:e} mm; {exact}/{n} steps bit-exact");
    assert_eq!(exact, n, "the frontal case is bit-exact");
}

#[test]
fn oracle_edge_replays_through_the_cli() {
    let (err, exact, n) = check_case("edge");
    eprintln!("edge: max vertex error {err:e} mm; {exact}/{n} steps bit-exact");
    assert_eq!(exact, n, "the edge case is bit-exact");
}

#[test]
fn the_frontal_stage_b_rig_and_weights_are_imported_from_the_steps_folder() {
    let env = TestEnv::new();
    let log = replay(&env, "frontal");
    let kinds: Vec<&str> = log.iter().rev().map(|c| c["op"]["kind"].as_str().expect("kind")).collect();
    let b = kinds.iter().position(|k| *k == "rig-import").expect("first rig import");
    assert_eq!(kinds.iter().filter(|k| **k == "rig-import").count(), 2, "{kinds:?}");
    assert_eq!(kinds.iter().filter(|k| **k == "weights-import").count(), 2, "{kinds:?}");
    assert_eq!(kinds.iter().filter(|k| **k == "pose-import").count(), 9);
    assert_eq!(b, 1);
    let st = json(env.run(&["status", "--json"]).ok());
    assert_eq!(st["segments"].as_array().expect("segments").len(), 9);
}

#[test]
fn a_rig_import_onto_a_posed_state_keeps_the_channels_of_segments_that_stay() {
    let env = TestEnv::new();
    replay(&env, "rib");
    env.run(&["export", "-o", "posed.ply"]).ok();
    let posed = json(env.run(&["status", "--json"]).ok())["posed_segments"].clone();
    assert!(posed.as_array().expect("posed").len() >= 5);
    // The same rig plus one new segment, in relic's format: the pose stays, the new one rests.
    env.run(&["rig", "import", "--format", "blender", fixture("blender/rib/rig.json").to_str().expect("p")])
        .ok();
    env.run(&["rig", "add", "extra", "--head", "0,0,30", "--tail", "0,0,40", "--parent", "seg6"]).ok();
    env.run(&["export", "-o", "again.ply"]).ok();
    assert_eq!(read_mesh(&env.path().join("posed.ply")), read_mesh(&env.path().join("again.ply")));
    let st = json(env.run(&["status", "--json"]).ok());
    assert_eq!(st["posed_segments"], posed);
    let show = json(env.run(&["show", "HEAD~1", "--json"]).ok());
    assert_eq!(show["op"]["kept_pose"].as_array().expect("kept").len(), 6);
}

/// A rib restored in Blender, replayed, then one segment subdivided: the mesh must not move.
#[test]
fn subdivide_never_moves_the_mesh() {
    let env = TestEnv::new();
    replay(&env, "rib");
    env.run(&["export", "-o", "before.ply"]).ok();
    env.run(&["rig", "subdivide", "seg3", "--parts", "3", "--blend", "2"]).ok();
    env.run(&["export", "-o", "after.ply"]).ok();
    let st = json(env.run(&["status", "--json"]).ok());
    let segs: Vec<&str> =
        st["segments"].as_array().expect("segs").iter().map(|s| s.as_str().expect("s")).collect();
    assert_eq!(segs, ["seg1", "seg2", "seg3", "seg3.001", "seg3.002", "seg4", "seg5", "seg6"]);
    let before = read_mesh(&env.path().join("before.ply"));
    let after = read_mesh(&env.path().join("after.ply"));
    let d = max_diff(&before, &after);
    // Float32 rounding of the new chain only: within 1e-6 of the largest coordinate (6e-5 mm).
    let max_coord = before.positions().iter().flatten().fold(0f32, |m, v| m.max(v.abs())) as f64;
    assert!(d <= 1e-6 * max_coord, "subdividing moved the mesh by {d} mm");
    // The new subsegment bends the rib plastically, and its weights carry the bend.
    env.run(&["pose", "seg3.001", "--rotate", "X:5"]).ok();
    env.run(&["export", "-o", "bent.ply"]).ok();
    assert!(max_diff(&after, &read_mesh(&env.path().join("bent.ply"))) > 0.1);
    let show = json(env.run(&["show", "HEAD~1", "--json"]).ok());
    assert_eq!(show["op"]["kind"], "rig-subdivide");
    assert_eq!(show["op"]["new_segments"], serde_json::json!(["seg3.001", "seg3.002"]));
    env.run(&["verify", "--all"]).ok();
}

#[test]
fn a_pose_and_its_inverse_return_to_the_start() {
    let env = TestEnv::new();
    replay(&env, "rib");
    env.run(&["export", "-o", "start.ply"]).ok();
    env.run(&["pose", "seg4", "--rotate", "0.2,0.3,1:12.5", "--translate", "1.5,-2,0.25", "--scale", "1.02"])
        .ok();
    env.run(&["export", "-o", "moved.ply"]).ok();
    env.run(&["pose", "seg4", "--translate", "-1.5,2,-0.25"]).ok();
    env.run(&["pose", "seg4", "--rotate", "0.2,0.3,1:-12.5"]).ok();
    env.run(&["pose", "seg4", "--scale", &format!("{}", 1.0 / 1.02f64)]).ok();
    env.run(&["export", "-o", "back.ply"]).ok();
    let start = read_mesh(&env.path().join("start.ply"));
    assert!(max_diff(&start, &read_mesh(&env.path().join("moved.ply"))) > 1.0);
    let d = max_diff(&start, &read_mesh(&env.path().join("back.ply")));
    assert!(d <= 1e-5, "the inverse left {d} mm");
}

#[test]
fn show_measures_what_a_step_did() {
    let env = TestEnv::new();
    replay(&env, "rib");
    env.run(&["pose", "seg4", "--rotate", "Z:10", "-m", "rotate 4"]).ok();
    let show = json(env.run(&["show", "--json"]).ok());
    let m = &show["measurements"][0];
    assert_eq!(m["segment"], "seg4");
    let angle = m["angle_deg"].as_f64().expect("angle");
    assert!((angle - 10.0).abs() < 1e-3, "{angle}");
    assert!(m["distance_mm"].as_f64().expect("distance") < 1e-3, "rotation about its own head");
    assert!(show["tension"]["max_ratio"].as_f64().expect("tension") > 1.0);
    // In armature space, a translation is exactly what the head moves.
    env.run(&["pose", "seg5", "--translate", "0.6,0,0", "--space", "armature"]).ok();
    let show = json(env.run(&["show", "--json"]).ok());
    let t = &show["measurements"][0]["translation"];
    assert!((t[0].as_f64().expect("x") - 0.6).abs() < 1e-5 && t[1].as_f64().expect("y").abs() < 1e-5, "{t}");
    // With an anatomical frame, in the paper's words.
    env.run(&["axes", "--anterior", "+X", "--dorsal", "+Z"]).ok();
    // A named axis never switches --translate to the anatomical frame behind the user's back.
    env.run(&["pose", "seg2", "--rotate", "dorsal:8.2", "--translate", "0,0,-0.6"])
        .fails(2, "give --space anatomical");
    env.run(&["pose", "seg2", "--rotate", "dorsal:8.2", "--translate", "0,0,-0.6", "--space", "anatomical"])
        .ok();
    let log = env.run(&["log", "--oneline"]).ok().to_string();
    assert!(log.contains("(anatomical frame)"), "the step names its frame: {log}");
    let show = json(env.run(&["show", "--json"]).ok());
    let words = show["measurements"][0]["anatomical"].as_str().expect("words");
    assert!(words.starts_with("8.2° counterclockwise about the dorsal-ventral axis"), "{words}");
    assert!(words.contains("0.6 mm medially"), "{words}");
    let human = env.run(&["show"]).ok().to_string();
    assert!(human.contains("in words     8.2° counterclockwise"), "{human}");
    // Colours for the tension map and for weights.
    env.run(&["export", "-o", "tension.ply", "--color", "tension"]).ok();
    env.run(&["export", "-o", "w.ply", "--color", "weights:seg2"]).ok();
    let head = std::fs::read(env.path().join("tension.ply")).expect("ply");
    assert!(String::from_utf8_lossy(&head[..300]).contains("property uchar red"));
    env.run(&["export", "-o", "t.stl", "--color", "tension"]).fails(2, "need a .ply");
    env.run(&["export", "-o", "w.ply", "--color", "weights:nope"]).fails(2, "no segment named");
}

#[test]
fn evaluation_is_the_same_with_one_thread_or_two_and_in_two_repositories() {
    let env = TestEnv::new();
    let dir = fixture("blender/rib");
    let d = |f: &str| dir.join(f).display().to_string();
    let mut results = Vec::new();
    for (k, threads) in ["1", "2"].iter().enumerate() {
        let repo = env.path().join(format!("r{k}"));
        std::fs::create_dir(&repo).expect("dir");
        let vars = [("RAYON_NUM_THREADS", *threads)];
        for args in [
            vec!["init", &d("base.obj")],
            vec!["rig", "import", "--format", "blender", &d("rig.json")],
            vec!["weights", "import", "--format", "blender", &d("weights.json")],
            vec!["pose", "import", "--format", "blender", &d("steps.json")],
        ] {
            env.run_with(&repo, &args, &vars).ok();
        }
        let log = json(env.run_with(&repo, &["log", "--json"], &vars).ok());
        results.push(log.as_array().expect("log").iter().map(|c| c["result"].clone()).collect::<Vec<_>>());
        env.run_with(
            &repo,
            &["verify", "--all"],
            &[("RAYON_NUM_THREADS", if *threads == "1" { "2" } else { "1" })],
        )
        .ok();
    }
    assert_eq!(results[0], results[1]);
}

#[test]
fn automatic_weights_give_one_segment_per_fragment_of_the_fractured_tibia() {
    let env = TestEnv::new();
    let path = fixture("real/tibia_pcl_avulsion_fracture_fragments.stl");
    let (mesh, _) = relic::io::read_mesh(&path).expect("tibia");
    let roots = relic::mesh::vertex_components(&mesh);
    // One segment per piece, through the piece's vertex nearest its centroid.
    let mut pieces: std::collections::BTreeMap<u32, Vec<usize>> = Default::default();
    for (v, r) in roots.iter().enumerate() {
        pieces.entry(*r).or_default().push(v);
    }
    assert_eq!(pieces.len(), 8);
    let mut segments = Vec::new();
    let mut owner = vec![String::new(); mesh.vertex_count()];
    for (k, vs) in pieces.values().enumerate() {
        let n = vs.len() as f64;
        let c: Vec<f64> =
            (0..3).map(|a| vs.iter().map(|&v| f64::from(mesh.positions()[v][a])).sum::<f64>() / n).collect();
        let &anchor = vs
            .iter()
            .min_by(|&&a, &&b| {
                let d = |v: usize| {
                    (0..3).map(|i| (f64::from(mesh.positions()[v][i]) - c[i]).powi(2)).sum::<f64>()
                };
                d(a).total_cmp(&d(b))
            })
            .expect("vertex");
        let p = mesh.positions()[anchor];
        let name = format!("piece{k}");
        for &v in vs {
            owner[v] = name.clone();
        }
        segments.push(serde_json::json!({
            "name": name, "head": [p[0], p[1], p[2] - 0.5], "tail": [p[0], p[1], p[2] + 0.5],
        }));
    }
    let rig = serde_json::json!({"format": "relic-rig", "version": 1, "segments": segments});
    std::fs::write(env.path().join("rig.json"), rig.to_string()).expect("rig");
    env.run(&["init", path.to_str().expect("path")]).ok();
    env.run(&["rig", "import", "rig.json"]).ok();
    env.run(&["weights", "auto", "--blend", "2"]).ok();
    let show = json(env.run(&["show", "--json"]).ok());
    assert_eq!(show["op"]["components"], 8);
    assert_eq!(show["op"]["blended_vertices"], 0);
    // Every vertex weighs 1.0 to its own piece's segment: export each segment's weights.
    for k in 0..8 {
        let name = format!("piece{k}");
        env.run(&["export", "-o", "w.ply", "--color", &format!("weights:{name}")]).ok();
        let bytes = std::fs::read(env.path().join("w.ply")).expect("ply");
        let body = bytes.windows(11).position(|w| w == b"end_header\n").expect("header") + 11;
        for v in 0..mesh.vertex_count() {
            let red = bytes[body + v * 15 + 12];
            assert_eq!(red == 255, owner[v] == name, "vertex {v} and {name}");
        }
    }
}

/// Bad input: exit 2, a message, and no commit.
#[test]
fn bad_rigs_poses_and_weights_are_refused() {
    let env = TestEnv::new();
    replay(&env, "rib");
    let commits = || json(env.run(&["log", "--json"]).ok()).as_array().expect("log").len();
    let before = commits();
    let write = |name: &str, v: Value| {
        std::fs::write(env.path().join(name), v.to_string()).expect("write");
    };
    let seg = |name: &str, parent: Option<&str>, tail: [f32; 3]| serde_json::json!({"name": name, "head": [0.0, 0.0, 0.0], "tail": tail, "parent": parent});
    write(
        "cycle.json",
        serde_json::json!({"format": "relic-rig", "version": 1,
        "segments": [seg("a", Some("b"), [1.0, 0.0, 0.0]), seg("b", Some("a"), [0.0, 1.0, 0.0])]}),
    );
    write(
        "zero.json",
        serde_json::json!({"format": "relic-rig", "version": 1, "segments": [seg("a", None, [0.0, 0.0, 0.0])]}),
    );
    write(
        "orphan.json",
        serde_json::json!({"format": "relic-rig", "version": 1, "segments": [seg("a", Some("ghost"), [1.0, 0.0, 0.0])]}),
    );
    let weights = |w: f64, v: u64| serde_json::json!({"format": "relic-weights", "version": 1, "groups": [{"name": "seg1", "weights": [[v, w]]}]});
    write("negative.json", weights(-0.5, 0));
    write("heavy.json", weights(1.5, 0));
    write("vertex.json", weights(0.5, 999_999));
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["pose", "nosuch", "--translate", "1,0,0"],
            "no segment named \"nosuch\" (segments: seg1, seg2,",
        ),
        (vec!["pose", "seg2", "--rotate", "upward:5"], "\"upward\" is not an axis; give X, Y, Z"),
        (vec!["pose", "seg2", "--translate", "nan,0,0"], "is not a finite number"),
        (
            vec!["pose", "seg2", "--translate", "1e39,0,0"],
            "--translate \"1e39,0,0\": 1e39 is beyond the 32-bit float range",
        ),
        (vec!["pose", "seg2", "--rotate", "Z:inf"], "is not an angle"),
        (vec!["pose", "seg2", "--rotate", "0,0,0:5"], "non-zero vector"),
        (vec!["pose", "seg2", "--scale", "0"], "must be positive"),
        (vec!["pose", "seg2"], "needs --translate"),
        (vec!["rig", "import", "cycle.json"], "form a cycle"),
        (vec!["rig", "import", "zero.json"], "zero length"),
        (vec!["rig", "import", "orphan.json"], "names parent \"ghost\""),
        (vec!["rig", "add", "x", "--head", "1,1,1", "--tail", "1,1,1"], "zero length"),
        (vec!["rig", "add", "seg2", "--head", "1,1,1", "--tail", "2,1,1"], "already exists"),
        (vec!["rig", "subdivide", "nosuch"], "no segment named"),
        (vec!["rig", "subdivide", "seg2", "--parts", "1"], "--parts 1"),
        (vec!["weights", "import", "negative.json"], "weight -0.5"),
        (vec!["weights", "import", "heavy.json"], "weight 1.5"),
        (vec!["weights", "import", "vertex.json"], "vertex 999999"),
        (vec!["weights", "import", "missing.json"], "cannot read"),
        (vec!["weights", "auto", "--blend", "-1"], "--blend -1"),
        (vec!["axes", "--anterior", "+X", "--dorsal", "-X"], "different axes"),
        (vec!["axes", "--anterior", "+Q", "--dorsal", "+Z"], "not an axis"),
    ];
    for (args, needle) in cases {
        let out = env.run(&args);
        out.fails(2, needle);
        assert_eq!(commits(), before, "{args:?} recorded a commit");
    }
    env.run(&["fsck"]).ok();
}

/// A connected segment starts at its parent's tail, where Blender puts it; a head elsewhere would
/// deform differently from Blender's result, so it is refused, by `rig add` and by `rig import`.
#[test]
fn a_connected_segment_away_from_its_parents_tail_is_refused() {
    let env = TestEnv::new();
    env.run(&["init", &crate::common::fixture("small/cube_ascii.stl").display().to_string()]).ok();
    env.run(&["rig", "add", "a", "--head", "0,0,0", "--tail", "10,0,0"]).ok();
    let head = env.run(&["rev-parse", "HEAD"]).ok().trim().to_string();
    env.run(&["rig", "add", "b", "--head", "5,17,21", "--tail", "5,25,21", "--parent", "a", "--connect"])
        .fails(2, "so its head must be \"a\"'s tail [10.0, 0.0, 0.0]");
    let rig = serde_json::json!({
        "format": "relic-rig",
        "version": 1,
        "segments": [
            {"name": "a", "head": [0, 0, 0], "tail": [10, 0, 0]},
            {"name": "b", "head": [10, 0, 1], "tail": [20, 0, 0], "parent": "a", "connect": true}
        ]
    });
    std::fs::write(env.path().join("rig.json"), rig.to_string()).expect("write");
    env.run(&["rig", "import", "rig.json"]).fails(2, "is connected to \"a\"");
    assert_eq!(env.run(&["rev-parse", "HEAD"]).ok().trim(), head, "nothing recorded");
    // At the parent's tail, it is taken.
    env.run(&["rig", "add", "b", "--head", "10,0,0", "--tail", "20,0,0", "--parent", "a", "--connect"]).ok();
}

/// How many objects the repository's store holds on disk.
fn object_count(env: &crate::common::TestEnv) -> usize {
    let objects = env.path().join(".relic/objects");
    std::fs::read_dir(&objects)
        .expect("objects")
        .flatten()
        .filter(|e| e.path().is_dir())
        .map(|e| std::fs::read_dir(e.path()).expect("fan").count())
        .sum()
}

/// HEAD and the object count, to check a command wrote nothing.
fn written(env: &crate::common::TestEnv) -> (String, usize) {
    (env.run(&["rev-parse", "HEAD"]).ok().trim().to_string(), object_count(env))
}

/// The rib case's rig and weights imported (they agree), and the rig with its segments renamed
/// `seg1` → `bone1`… written to `renamed.json`.
fn rib_with_renamed_rig(env: &crate::common::TestEnv) -> std::path::PathBuf {
    let dir = fixture("blender/rib");
    let d = |f: &str| dir.join(f).display().to_string();
    env.run(&["init", &d("base.obj")]).ok();
    env.run(&["rig", "import", "--format", "blender", &d("rig.json")]).ok();
    let out = env.run(&["weights", "import", "--format", "blender", &d("weights.json")]);
    out.ok();
    assert!(!out.stderr.contains("warning"), "the rib's rig and weights agree: {}", out.stderr);
    let text = std::fs::read_to_string(dir.join("rig.json")).expect("rig.json");
    let renamed = env.path().join("renamed.json");
    std::fs::write(&renamed, text.replace("\"seg", "\"bone")).expect("write");
    renamed
}

/// A rig none of whose segments the weights name would leave every vertex unweighted (the mesh
/// back at rest, no pose moving it): refused, exit 2, naming the groups and segments, nothing
/// written; `--allow-unweighted` records it, with a warning counting the unweighted vertices.
#[test]
fn a_rig_the_weights_do_not_name_is_refused_unless_allowed() {
    let env = TestEnv::new();
    let renamed = rib_with_renamed_rig(&env);
    let before = written(&env);
    let r = renamed.display().to_string();
    let out = env.run(&["rig", "import", "--format", "blender", &r]);
    out.fails(2, "no vertex of the 8202 vertices would be weighted to a segment");
    for needle in ["\"seg1\"", "\"bone6\"", "--allow-unweighted", "nothing was recorded"] {
        assert!(out.stderr.contains(needle), "{needle}: {}", out.stderr);
    }
    assert_eq!(written(&env), before, "a refused rig import wrote nothing");
    let out = env.run(&["rig", "import", "--format", "blender", &r, "--allow-unweighted"]);
    out.ok();
    assert!(
        out.stderr.contains("warning: ")
            && out.stderr.contains("6 deforming segments have no weights and move no vertex: \"bone1\"")
            && out.stderr.contains("8202 of 8202 vertices have no weight"),
        "{}",
        out.stderr
    );
    assert_ne!(written(&env).0, before.0, "recorded when allowed");
}

/// Weights whose groups name none of the rig's segments are refused the same way; weights that
/// name only some are recorded with a warning naming the segment without weights, the group
/// naming no segment and how many vertices stay at rest.
#[test]
fn weights_that_disagree_with_the_rig_warn_and_weights_naming_no_segment_are_refused() {
    let env = TestEnv::new();
    let dir = fixture("blender/rib");
    rib_with_renamed_rig(&env);
    let mut doc = json(&std::fs::read_to_string(dir.join("weights.json")).expect("weights.json"));
    let groups = doc["groups"].as_array_mut().expect("groups");
    for g in groups.iter_mut() {
        let name = g["name"].as_str().expect("name").replace("seg", "part");
        g["name"] = Value::String(name);
    }
    std::fs::write(env.path().join("none.json"), doc.to_string()).expect("write");
    let before = written(&env);
    env.run(&["weights", "import", "--format", "blender", "none.json"])
        .fails(2, "the weights' groups (\"part1\", \"part2\"");
    assert_eq!(written(&env), before, "a refused weights import wrote nothing");
    let mut doc = json(&std::fs::read_to_string(dir.join("weights.json")).expect("weights.json"));
    doc["groups"][1]["name"] = serde_json::json!("tail");
    let n = doc["groups"][1]["weights"].as_array().expect("weights").len();
    std::fs::write(env.path().join("one.json"), doc.to_string()).expect("write");
    let out = env.run(&["weights", "import", "--format", "blender", "one.json"]);
    out.ok();
    for needle in [
        "1 deforming segment has no weights and moves no vertex: \"seg2\"".to_string(),
        format!("1 group names no deforming segment and moves nothing: \"tail\" ({n} vertices)"),
        "of 8202 vertices have no weight and stay at rest".to_string(),
    ] {
        assert!(out.stderr.contains(&needle), "{needle}: {}", out.stderr);
    }
}

/// `rig add` of a segment no group weighs warns; onto weights that name no segment of the rig
/// it would leave, it is refused (a misspelt segment name), unless `--allow-unweighted`.
#[test]
fn rig_add_warns_of_a_segment_without_weights_and_refuses_one_no_group_names() {
    let env = TestEnv::new();
    let dir = fixture("blender/rib");
    let d = |f: &str| dir.join(f).display().to_string();
    env.run(&["init", &d("base.obj")]).ok();
    env.run(&["weights", "import", "--format", "blender", &d("weights.json")]).ok();
    let before = written(&env);
    env.run(&["rig", "add", "sge1", "--head", "0,0,0", "--tail", "0,10,0"])
        .fails(2, "name none of the rig's deforming segments (\"sge1\")");
    assert_eq!(written(&env), before, "a refused rig add wrote nothing");
    let out = env.run(&["rig", "add", "seg1", "--head", "0,0,0", "--tail", "0,10,0"]);
    out.ok();
    assert!(
        out.stderr.contains("5 groups name no deforming segment and move nothing: \"seg2\""),
        "{}",
        out.stderr
    );
    let out = env.run(&["rig", "add", "jaw", "--head", "0,0,0", "--tail", "0,10,0"]);
    out.ok();
    assert!(
        out.stderr.contains("1 deforming segment has no weights and moves no vertex: \"jaw\""),
        "{}",
        out.stderr
    );
}

/// A pose step that leaves the pose as it is — a quaternion that normalises to the identity, a
/// zero translation — records nothing, says so and exits 0; a zero quaternion is exit 2.
#[test]
fn a_pose_step_that_changes_nothing_records_nothing() {
    let env = TestEnv::new();
    replay(&env, "rib");
    let before = written(&env);
    for args in [["--quat", "2,0,0,0"], ["--translate", "0,0,0"], ["--rotate", "Z:0"]] {
        let out = env.run(&["pose", "seg2", args[0], args[1]]);
        out.ok();
        assert!(out.stderr.contains("nothing to record: seg2"), "{args:?}: {}", out.stderr);
        assert_eq!(written(&env), before, "{args:?} recorded or wrote something");
    }
    let out = env.run(&["pose", "seg2", "--quat", "2,0,0,0", "--json"]);
    assert_eq!(json(out.ok()), serde_json::json!([]));
    env.run(&["pose", "seg2", "--quat", "0,0,0,0"]).fails(2, "must be a non-zero quaternion");
    assert_eq!(written(&env), before);
    // A real turn is recorded, and its quaternion is stored normalised.
    env.run(&["pose", "seg2", "--quat", "2,0,0,2"]).ok();
    assert_ne!(written(&env).0, before.0);
    let show = json(env.run(&["rig", "show", "--json"]).ok());
    let seg2 =
        show["segments"].as_array().expect("segments").iter().find(|s| s["name"] == "seg2").expect("seg2");
    let q: Vec<f64> =
        seg2["channel"]["quaternion"].as_array().expect("q").iter().map(|x| x.as_f64().expect("f")).collect();
    let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!((n - 1.0).abs() < 1e-5, "{q:?}");
}

/// A pose that moves only a segment no vertex is weighted to is recorded, with a warning that it
/// moves no vertex naming the segment.
#[test]
fn a_pose_of_a_segment_no_vertex_follows_warns() {
    let env = TestEnv::new();
    replay(&env, "rib");
    env.run(&["rig", "add", "marker", "--head", "0,0,0", "--tail", "0,10,0"]).ok();
    let before = written(&env).0;
    let out = env.run(&["pose", "marker", "--rotate", "X:10"]);
    out.ok();
    assert!(
        out.stderr
            .contains("this pose moves no vertex: no vertex is weighted to the segment it moves, \"marker\""),
        "{}",
        out.stderr
    );
    assert_ne!(written(&env).0, before, "recorded");
    let out = env.run(&["pose", "seg2", "--rotate", "X:10"]);
    out.ok();
    assert!(!out.stderr.contains("moves no vertex"), "{}", out.stderr);
}

/// Angles are finite and within ±1e9° (`--rotate`) or ±1e6° (a 32-bit roll), translations
/// within ±1e6 mm: beyond, exit 2 naming the value in a few characters, nothing written.
#[test]
fn huge_angles_and_translations_are_refused_in_a_few_characters() {
    let env = TestEnv::new();
    replay(&env, "rib");
    let before = written(&env);
    let cases: [(&[&str], &str); 5] = [
        (&["pose", "seg2", "--translate", "1e30,0,0"], "--translate: 1e30 mm is beyond ±1e6 mm"),
        (&["pose", "seg2", "--translate", "0,0,-2000000"], "--translate: -2e6 mm"),
        (&["pose", "seg2", "--rotate", "X:1e300"], "--rotate X:1e300: the angle 1e300° is beyond ±1e9°"),
        (&["pose", "seg2", "--rotate", "Z:-2e9"], "the angle -2e9° is beyond ±1e9°"),
        (
            &["rig", "add", "x", "--head", "0,0,0", "--tail", "0,1,0", "--roll", "1e30"],
            "--roll: the angle 1e30°",
        ),
    ];
    for (args, needle) in cases {
        let out = env.run(args);
        out.fails(2, needle);
        assert!(out.stderr.len() < 200, "{args:?}: {}", out.stderr);
        assert_eq!(written(&env), before, "{args:?} wrote something");
    }
    env.run(&["pose", "seg2", "--rotate", "X:720.5"]).ok();
    env.run(&["pose", "seg2", "--translate", "1000,0,0"]).ok();
}
