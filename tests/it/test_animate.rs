//! `relic animate`: the retroanimation as glTF 2.0.
//!
//! The structure tests read the GLB's JSON with serde_json. The external checks — the Khronos
//! validator (node + npm `gltf-validator`), an independent NumPy skinning of the accessors
//! (`tests/python/gltf_skin.py`) and Blender's glTF importer — are skipped with a note when the
//! component is missing, and fail then when `CI=true`.

use crate::common::TestEnv;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Skips (returns `None`) with a note on how to install, or panics under `CI=true`.
fn missing<T>(what: &str, install: &str) -> Option<T> {
    if std::env::var("CI").as_deref() == Ok("true") {
        panic!("{what} is missing and CI=true: {install}");
    }
    eprintln!("skipped: {what} is missing; {install}");
    None
}

/// A Python 3 that has NumPy: `$RELIC_PYTHON`, `python3` or `/usr/bin/python3`.
fn python_with_numpy() -> Option<PathBuf> {
    let mut candidates: Vec<PathBuf> = Vec::new();
    if let Ok(p) = std::env::var("RELIC_PYTHON") {
        candidates.push(p.into());
    }
    candidates.push("python3".into());
    candidates.push("/usr/bin/python3".into());
    for c in candidates {
        let ok = Command::new(&c)
            .args(["-c", "import numpy"])
            .stdin(std::process::Stdio::null())
            .output()
            .is_ok_and(|o| o.status.success());
        if ok {
            return Some(c);
        }
    }
    missing("python3 with numpy", "install it with `apt-get install python3-numpy` (or pip install numpy)")
}

/// The gltf-validator module: `$RELIC_GLTF_VALIDATOR` or /opt/relic-node/node_modules/gltf-validator.
fn validator() -> Option<PathBuf> {
    let dir = std::env::var("RELIC_GLTF_VALIDATOR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from("/opt/relic-node/node_modules/gltf-validator"));
    let node = Command::new("node").arg("--version").output().is_ok_and(|o| o.status.success());
    if node && dir.join("package.json").is_file() {
        return Some(dir);
    }
    missing(
        "node with the npm package gltf-validator",
        "run `npm install --prefix /opt/relic-node gltf-validator` (or set RELIC_GLTF_VALIDATOR)",
    )
}

fn blender() -> Option<PathBuf> {
    let ok = Command::new("blender").arg("--version").output().is_ok_and(|o| o.status.success());
    if ok { Some("blender".into()) } else { missing("blender", "install it with `apt-get install blender`") }
}

/// A small demo restoration (armature, weights, brittle steps, scale, infill, a sculpt with new
/// topology, smoothing) in `env/demo`.
fn demo(env: &TestEnv) -> PathBuf {
    env.run(&["demo", "demo", "--vertices", "3000"]).ok();
    env.path().join("demo")
}

fn glb_json(path: &Path) -> serde_json::Value {
    let b = std::fs::read(path).expect("glb");
    assert_eq!(&b[0..4], b"glTF");
    assert_eq!(u32::from_le_bytes([b[4], b[5], b[6], b[7]]), 2);
    assert_eq!(u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize, b.len());
    let n = u32::from_le_bytes([b[12], b[13], b[14], b[15]]) as usize;
    assert_eq!(&b[16..20], b"JSON");
    serde_json::from_slice(&b[20..20 + n]).expect("glTF JSON")
}

/// The first-parent commits, oldest first.
fn chain(env: &TestEnv, dir: &Path) -> Vec<String> {
    let log = env.run_in(dir, &["log", "--oneline"]).ok().to_string();
    let mut ids: Vec<String> =
        log.lines().map(|l| l.split_whitespace().next().expect("id").to_string()).collect();
    ids.reverse();
    ids
}

#[test]
fn animate_writes_one_keyframe_per_commit_with_joints_targets_and_colours() {
    let env = TestEnv::new();
    let dir = demo(&env);
    let ids = chain(&env, &dir);
    let out = env.run_in(&dir, &["animate", "-o", "a.glb", "--seconds-per-step", "0.5"]);
    out.ok();
    assert!(out.stderr.contains(&format!("{} keyframes", ids.len())), "{}", out.stderr);
    let j = glb_json(&dir.join("a.glb"));
    // One joint per segment, named as the segments, under the root that converts mm, Z-up.
    let skin = &j["skins"][0];
    let joints = skin["joints"].as_array().expect("joints");
    assert_eq!(joints.len(), 6);
    let names: Vec<&str> = joints
        .iter()
        .map(|i| {
            j["nodes"][i.as_u64().expect("as written by relic") as usize]["name"]
                .as_str()
                .expect("as written by relic")
        })
        .collect();
    assert_eq!(names, ["seg1", "seg2", "seg3", "seg4", "seg5", "seg6"]);
    let root = &j["nodes"][0];
    assert_eq!(root["scale"], serde_json::json!([0.001, 0.001, 0.001]));
    let r = root["rotation"].as_array().expect("as written by relic");
    assert!((r[0].as_f64().expect("as written by relic") + std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-6);
    assert!((r[3].as_f64().expect("as written by relic") - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-6);
    // Keyframes at k·S, oldest first, the steps named in extras.
    let anim = &j["animations"][0];
    let steps = anim["extras"]["steps"].as_array().expect("steps");
    assert_eq!(steps.len(), ids.len());
    for (k, s) in steps.iter().enumerate() {
        assert_eq!(s["time"].as_f64().expect("as written by relic"), k as f64 * 0.5);
        assert!(s["commit"].as_str().expect("as written by relic").starts_with(&ids[k]), "{s} vs {}", ids[k]);
    }
    assert_eq!(steps[0]["kind"], "delineation");
    let input = anim["samplers"][0]["input"].as_u64().expect("as written by relic") as usize;
    assert_eq!(j["accessors"][input]["count"].as_u64().expect("as written by relic") as usize, ids.len());
    assert_eq!(
        j["accessors"][input]["max"][0].as_f64().expect("as written by relic"),
        (ids.len() - 1) as f64 * 0.5
    );
    assert!(
        anim["samplers"]
            .as_array()
            .expect("as written by relic")
            .iter()
            .all(|s| s["interpolation"] == "LINEAR")
    );
    // Reconstruction steps are morph targets named in mesh.extras.targetNames.
    let mesh = &j["meshes"][0];
    let targets: Vec<&str> = mesh["extras"]["targetNames"]
        .as_array()
        .expect("as written by relic")
        .iter()
        .map(|v| v.as_str().expect("as written by relic"))
        .collect();
    assert_eq!(
        targets,
        ["infill the missing edge pieces", "sculpt the missing edges", "smooth the rebuilt patches"]
    );
    let prim = &mesh["primitives"][0];
    for a in ["POSITION", "COLOR_0", "JOINTS_0", "WEIGHTS_0"] {
        assert!(prim["attributes"].get(a).is_some(), "{a} missing");
    }
    assert_eq!(prim["targets"].as_array().expect("as written by relic").len(), 3);
    assert!(
        j["extensionsUsed"]
            .as_array()
            .expect("as written by relic")
            .iter()
            .any(|e| e == "KHR_materials_unlit")
    );
    assert!(j["materials"][0]["extensions"].get("KHR_materials_unlit").is_some());
    // Later triangles (infill, the sculpt's new topology) are a second primitive.
    assert_eq!(mesh["primitives"].as_array().expect("as written by relic").len(), 2);
}

#[test]
fn animate_is_deterministic_and_writes_gltf_too() {
    let env = TestEnv::new();
    let dir = demo(&env);
    env.run_in(&dir, &["animate", "-o", "a.glb"]).ok();
    env.run_in(&dir, &["animate", "-o", "b.glb"]).ok();
    let (a, b) = (
        std::fs::read(dir.join("a.glb")).expect("as written by relic"),
        std::fs::read(dir.join("b.glb")).expect("as written by relic"),
    );
    assert_eq!(a, b, "two runs give different bytes");
    env.run_in(&dir, &["animate", "-o", "a.gltf"]).ok();
    env.run_in(&dir, &["animate", "-o", "t.glb", "--color", "tension"]).ok();
    assert!(
        glb_json(&dir.join("t.glb"))["meshes"][0]["primitives"][0]["attributes"].get("COLOR_0").is_some()
    );
    let g: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("a.gltf")).expect("as written by relic"))
            .expect("as written by relic");
    let uri = g["buffers"][0]["uri"].as_str().expect("as written by relic");
    assert!(uri.starts_with("data:application/octet-stream;base64,"));
    // The JSON of both containers describes the same buffer length.
    assert_eq!(g["buffers"][0]["byteLength"], glb_json(&dir.join("a.glb"))["buffers"][0]["byteLength"]);
}

#[test]
fn animate_from_a_later_commit_starts_there() {
    let env = TestEnv::new();
    let dir = demo(&env);
    let ids = chain(&env, &dir);
    env.run_in(&dir, &["animate", "HEAD~1", "--from", &ids[3], "-o", "part.glb"]).ok();
    let j = glb_json(&dir.join("part.glb"));
    let steps = j["animations"][0]["extras"]["steps"].as_array().expect("as written by relic");
    assert_eq!(steps.len(), ids.len() - 1 - 3);
    assert!(steps[0]["commit"].as_str().expect("as written by relic").starts_with(&ids[3]));
}

#[test]
fn animate_refuses_bad_input_and_writes_nothing() {
    let env = TestEnv::new();
    let dir = demo(&env);
    env.run_in(&dir, &["animate", "-o", "a.glb", "--seconds-per-step", "0"]).fails(2, "--seconds-per-step");
    env.run_in(&dir, &["animate", "-o", "a.obj"]).fails(2, "use .glb, .gltf, .mp4 or .gif");
    env.run_in(&dir, &["animate", "HEAD~3", "--from", "HEAD", "-o", "a.glb"])
        .fails(2, "not on the first-parent history");
    env.run_in(&dir, &["animate", "-o", "a.glb", "--color", "weights:nope"]).fails(2, "no segment named");
    assert!(!dir.join("a.glb").exists() && !dir.join("a.obj").exists());
}

#[test]
fn animate_gives_a_vertex_of_many_segments_several_influence_sets() {
    let env = TestEnv::new();
    let p = env.path();
    std::fs::write(p.join("tri.obj"), "v 0 0 0\nv 10 0 0\nv 0 10 0\nv 10 10 1\nf 1 2 3\nf 2 4 3\n")
        .expect("as written by relic");
    env.run(&["init", "tri.obj"]).ok();
    let mut groups = Vec::new();
    for s in 0..6 {
        let name = format!("s{s}");
        let mut args = vec![
            "rig".to_string(),
            "add".into(),
            name.clone(),
            "--head".into(),
            format!("{},0,0", 2 * s),
            "--tail".into(),
            format!("{},0,0", 2 * s + 1),
        ];
        if s > 0 {
            args.push("--parent".into());
            args.push(format!("s{}", s - 1));
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        env.run(&args).ok();
        groups.push(serde_json::json!({"name": name, "weights": [[0, 0.5], [1, 1.0], [2, 0.25 + 0.1 * s as f64], [3, 1.0]]}));
    }
    std::fs::write(
        p.join("w.json"),
        serde_json::to_vec(&serde_json::json!({"format": "relic-weights", "version": 1, "groups": groups}))
            .expect("as written by relic"),
    )
    .expect("as written by relic");
    env.run(&["weights", "import", "w.json"]).ok();
    env.run(&["pose", "s3", "--rotate", "z:20"]).ok();
    env.run(&["pose", "s5", "--translate", "0,1,0"]).ok();
    env.run(&["animate", "-o", "a.glb", "--color", "weights:s3"]).ok();
    let j = glb_json(&p.join("a.glb"));
    let attrs = &j["meshes"][0]["primitives"][0]["attributes"];
    assert!(attrs.get("JOINTS_1").is_some() && attrs.get("WEIGHTS_1").is_some(), "{attrs}");
    assert!(attrs.get("JOINTS_2").is_none());
    check_externally(&env, p, "a.glb");
}

/// Runs the validator and the independent skinning on `dir/file` against `relic export` of every
/// keyframe's commit.
/// The Khronos validator finds no error in `glb` (skipped without node and gltf-validator).
fn validate(glb: &Path) {
    if let Some(v) = validator() {
        let script = format!(
            "const v=require({:?});const fs=require('fs');const f=process.argv[1];\
             v.validateBytes(new Uint8Array(fs.readFileSync(f)),{{uri:f}}).then(r=>{{\
             console.log(JSON.stringify(r.issues));process.exit(r.issues.numErrors===0?0:1)}})\
             .catch(e=>{{console.error(e);process.exit(3)}})",
            v.display().to_string()
        );
        let o = Command::new("node")
            .args(["-e", &script, glb.to_str().expect("as written by relic")])
            .output()
            .expect("node");
        assert!(
            o.status.success(),
            "validator: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
    }
}

fn check_externally(env: &TestEnv, dir: &Path, file: &str) {
    let glb = dir.join(file);
    validate(&glb);
    if let Some(py) = python_with_numpy() {
        let j = glb_json(&glb);
        let steps = j["animations"][0]["extras"]["steps"].as_array().expect("as written by relic").clone();
        let mut pairs = Vec::new();
        for (k, s) in steps.iter().enumerate() {
            let ply = dir.join(format!("key{k}.ply"));
            env.run_in(
                dir,
                &[
                    "export",
                    s["commit"].as_str().expect("as written by relic"),
                    "-o",
                    ply.to_str().expect("as written by relic"),
                ],
            )
            .ok();
            pairs.push(format!("{}={}", s["time"], ply.display()));
        }
        let helper = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/gltf_skin.py");
        let o = Command::new(py).arg(helper).arg(&glb).args(&pairs).output().expect("python");
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "independent evaluation differs:\n{text}{}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert_eq!(text.lines().count(), steps.len(), "{text}");
    }
}

#[test]
fn animate_passes_the_validator_and_an_independent_skinning_equals_export() {
    let env = TestEnv::new();
    let dir = demo(&env);
    env.run_in(&dir, &["animate", "-o", "a.glb", "--seconds-per-step", "0.75"]).ok();
    check_externally(&env, &dir, "a.glb");
}

#[test]
fn animate_follows_a_reflection_and_removed_islands() {
    let env = TestEnv::new();
    let p = env.path();
    // An octahedron on two segments and a speck (a tetrahedron) that remove-islands drops.
    std::fs::write(
        p.join("m.obj"),
        "v 20 0 0\nv 0 0 0\nv 10 10 0\nv 10 -10 0\nv 10 0 10\nv 10 0 -10\n\
         v 30 30 30\nv 30.5 30 30\nv 30 30.5 30\nv 30 30 30.5\n\
         f 1 3 5\nf 3 2 5\nf 2 4 5\nf 4 1 5\nf 3 1 6\nf 2 3 6\nf 4 2 6\nf 1 4 6\n\
         f 7 9 8\nf 7 8 10\nf 8 9 10\nf 7 10 9\n",
    )
    .expect("as written by relic");
    env.run(&["init", "m.obj"]).ok();
    env.run(&["rig", "add", "a", "--head", "0,0,0", "--tail", "10,0,0"]).ok();
    env.run(&["rig", "add", "b", "--head", "10,0,0", "--tail", "20,0,0", "--parent", "a", "--connect"]).ok();
    env.run(&["weights", "auto", "--blend", "20"]).ok();
    env.run(&["pose", "b", "--rotate", "z:15"]).ok();
    env.run(&["pose", "a", "--scale", "1.1,1,0.9"]).ok();
    env.run(&["remove-islands", "--min-triangles", "5"]).ok();
    env.run(&["reflect", "--plane", "X=5"]).ok();
    env.run(&["pose", "a", "--translate", "1,2,3", "--space", "armature"]).ok();
    env.run(&["animate", "-o", "a.glb"]).ok();
    check_externally(&env, p, "a.glb");
}

#[test]
fn blender_imports_the_armature_and_the_animation() {
    let Some(blender) = blender() else { return };
    let env = TestEnv::new();
    let dir = demo(&env);
    env.run_in(&dir, &["animate", "-o", "a.glb"]).ok();
    let script = env.path().join("import.py");
    std::fs::write(
        &script,
        r#"import bpy, sys, json
f = sys.argv[sys.argv.index("--") + 1]
for o in list(bpy.data.objects):
    bpy.data.objects.remove(o)
bpy.ops.import_scene.gltf(filepath=f, import_shading='SMOOTH')
arms = [o for o in bpy.data.objects if o.type == 'ARMATURE']
meshes = [o for o in bpy.data.objects if o.type == 'MESH']
out = {"bones": [[b.name for b in a.data.bones] for a in arms],
       "actions": [[a.name, list(a.frame_range), len(a.fcurves)] for a in bpy.data.actions],
       "shape_keys": [[k.name for k in m.data.shape_keys.key_blocks] if m.data.shape_keys else [] for m in meshes],
       "fps": bpy.context.scene.render.fps}
print("RELIC_BLENDER " + json.dumps(out))
"#,
    )
    .expect("as written by relic");
    let o = Command::new(blender)
        .args(["-b", "--factory-startup", "--python-exit-code", "1", "--python"])
        .arg(&script)
        .arg("--")
        .arg(dir.join("a.glb"))
        .output()
        .expect("blender");
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "blender failed:\n{text}\n{}", String::from_utf8_lossy(&o.stderr));
    let line = text.lines().find_map(|l| l.strip_prefix("RELIC_BLENDER ")).expect("the script's line");
    let r: serde_json::Value = serde_json::from_str(line).expect("as written by relic");
    assert_eq!(r["bones"], serde_json::json!([["seg1", "seg2", "seg3", "seg4", "seg5", "seg6"]]), "{r}");
    let actions = r["actions"].as_array().expect("as written by relic");
    assert!(!actions.is_empty(), "{r}");
    let steps = chain(&env, &dir).len() as f64;
    let fps = r["fps"].as_f64().expect("as written by relic");
    let end = actions.iter().map(|a| a[1][1].as_f64().expect("as written by relic")).fold(0.0, f64::max);
    assert!((end - (steps - 1.0) * fps).abs() < 1.0, "the animation ends at frame {end}: {r}");
    let keys = &r["shape_keys"][0];
    assert!(
        keys.as_array().expect("as written by relic").iter().any(|k| k == "smooth the rebuilt patches"),
        "{r}"
    );
}

/// The rib oracle case: rig, weights, anatomical axes (anterior +X, dorsal +Z), a rotation, a
/// translation and a smoothing — no step changes the topology, so every frame shows every
/// triangle of every commit.
fn rib(env: &TestEnv) -> Vec<String> {
    let dir = crate::common::fixture("blender/rib");
    let d = |f: &str| dir.join(f).display().to_string();
    env.run(&["init", &d("base.obj")]).ok();
    env.run(&["rig", "import", "--format", "blender", &d("rig.json")]).ok();
    env.run(&["weights", "import", "--format", "blender", &d("weights.json")]).ok();
    env.run(&["axes", "--anterior", "+X", "--dorsal", "+Z"]).ok();
    env.run(&["pose", "seg4", "--rotate", "dorsal:8", "-m", "rotate fragment 4"]).ok();
    env.run(&["pose", "seg2", "--translate", "0.5,0,0", "--space", "anatomical", "-m", "move fragment 2"])
        .ok();
    env.run(&["smooth", "--region", "60,0,0,8", "--iterations", "2", "-m", "smooth the broken end"]).ok();
    chain(env, env.path())
}

fn decode_png(bytes: &[u8]) -> relic::render::Image {
    let dec = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = dec.read_info().expect("png header");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("png frame");
    let pixels = buf[..info.buffer_size()].chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    relic::render::Image { width: info.width, height: info.height, pixels }
}

/// The share of pixels that differ by more than 8 in some channel.
fn differing(a: &relic::render::Image, b: &relic::render::Image) -> f64 {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let n = a
        .pixels
        .iter()
        .zip(&b.pixels)
        .filter(|(p, q)| (0..3).any(|c| (i32::from(p[c]) - i32::from(q[c])).abs() > 8))
        .count();
    n as f64 / a.pixels.len() as f64
}

#[test]
fn animate_frames_go_from_a_render_of_the_first_commit_to_a_render_of_rev() {
    let env = TestEnv::new();
    let ids = rib(&env);
    let fps = 3;
    let args = [
        "animate", "-o", "a.glb", "--frames", "frames", "--fps", "3", "--color", "none", "--size", "240,180",
    ];
    env.run(&args).ok();
    // One frame at t = 0 and one every 1/fps s up to the last commit (1 s per step).
    let duration = ids.len() - 1;
    let mut names: Vec<String> = std::fs::read_dir(env.path().join("frames"))
        .expect("frames")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let want: Vec<String> = (0..duration * fps + 1).map(|i| format!("frame-{i:05}.png")).collect();
    assert_eq!(names, want);
    let frame =
        |i: usize| decode_png(&std::fs::read(env.path().join("frames").join(&want[i])).expect("frame"));
    // References: `relic export` of every commit, drawn in one framing of all of them, with
    // the options of the frames (iso view in the final anatomical frame, bone colour).
    let meshes: Vec<relic::mesh::Mesh> = ids
        .iter()
        .enumerate()
        .map(|(k, id)| {
            let f = format!("k{k}.ply");
            env.run(&["export", id, "-o", &f]).ok();
            relic::io::read_mesh(&env.path().join(&f)).expect("mesh").0
        })
        .collect();
    let axes =
        relic::store::Axes { anterior: [1.0, 0.0, 0.0], dorsal: [0.0, 0.0, 1.0], lateral: [0.0, -1.0, 0.0] };
    let opts = relic::render::RenderOptions {
        width: 240,
        height: 180,
        axes: Some(axes),
        ..relic::animate::play::frame_options()
    };
    let refs: Vec<&relic::mesh::Mesh> = meshes.iter().collect();
    let framing = relic::render::fit_all(&refs, &opts, &[]);
    let o = relic::render::RenderOptions { framing: Some(framing), ..opts };
    let first = relic::render::render(&meshes[0], None, &o);
    let last = relic::render::render(&meshes[duration], None, &o);
    // The restoration visibly moves the bone, and the frames match the commits up to the
    // float32 rounding of the glTF values (a few edge pixels).
    let moved = differing(&first, &last);
    assert!(moved > 0.01, "the first and last commits look alike ({moved})");
    let d0 = differing(&frame(0), &first);
    let d1 = differing(&frame(want.len() - 1), &last);
    assert!(d0 < 0.002, "frame 0 differs from the first commit in {d0} of its pixels");
    assert!(d1 < 0.002, "the last frame differs from REV in {d1} of its pixels");
    // A frame between two keyframes is neither.
    let mid = frame(fps * 4 + 1);
    assert!(differing(&mid, &frame(0)) > 0.0 && differing(&mid, &last) > 0.0);
    // The same history gives the same frames.
    env.run(&[
        "animate", "-o", "b.glb", "--frames", "again", "--fps", "3", "--color", "none", "--size", "240,180",
    ])
    .ok();
    for n in &want {
        assert_eq!(
            std::fs::read(env.path().join("frames").join(n)).expect("frame"),
            std::fs::read(env.path().join("again").join(n)).expect("frame"),
            "{n}"
        );
    }
    // Bad input writes nothing: a folder that is not empty, a bad rate.
    env.run(&["animate", "-o", "c.glb", "--frames", "frames", "--fps", "3"])
        .fails(2, "not a new or empty folder");
    env.run(&["animate", "-o", "c.glb", "--frames", "new", "--fps", "0"]).fails(2, "--fps");
    assert!(!env.path().join("c.glb").exists() && !env.path().join("new").exists());
}

#[test]
fn animate_encodes_mp4_and_gif_with_ffmpeg() {
    let env = TestEnv::new();
    let ids = rib(&env);
    // Without ffmpeg on PATH: a clear error, exit 2, nothing written.
    let empty = env.path().join("no-bin");
    std::fs::create_dir(&empty).expect("dir");
    let out =
        env.run_with(env.path(), &["animate", "-o", "a.mp4"], &[("PATH", empty.to_str().expect("path"))]);
    out.fails(2, "needs ffmpeg on PATH");
    assert!(!env.path().join("a.mp4").exists());
    // An ffmpeg that runs and fails is an external program failing: exit 1, nothing written.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let bad = env.path().join("bad-bin");
        std::fs::create_dir(&bad).expect("dir");
        let exe = bad.join("ffmpeg");
        std::fs::write(&exe, "#!/bin/sh\ncat > /dev/null\necho broken >&2\nexit 3\n").expect("script");
        std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755)).expect("chmod");
        let path = format!("{}:{}", bad.display(), std::env::var("PATH").unwrap_or_default());
        let out = env.run_with(
            env.path(),
            &["animate", "-o", "a.mp4", "--fps", "2", "--size", "64,48"],
            &[("PATH", path.as_str())],
        );
        out.fails(1, "ffmpeg failed");
        assert!(!env.path().join("a.mp4").exists());
    }
    if relic::animate::video::ffmpeg().is_none() {
        missing::<()>("ffmpeg", "install it with `apt-get install ffmpeg`");
        return;
    }
    env.run(&["animate", "-o", "a.mp4", "--fps", "4", "--size", "240,180"]).ok();
    env.run(&["animate", "-o", "a.gif", "--fps", "2", "--size", "120,90"]).ok();
    let mp4 = std::fs::read(env.path().join("a.mp4")).expect("mp4");
    assert_eq!(&mp4[4..8], b"ftyp");
    let gif = std::fs::read(env.path().join("a.gif")).expect("gif");
    assert_eq!(&gif[..6], b"GIF89a");
    // ffprobe counts the frames when it is there (it comes with ffmpeg).
    let probe = Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-count_frames",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=nb_read_frames",
        ])
        .args(["-of", "csv=p=0"])
        .arg(env.path().join("a.mp4"))
        .output();
    if let Some(p) = probe.ok().filter(|p| p.status.success()) {
        let n: usize = String::from_utf8_lossy(&p.stdout).trim().parse().expect("count");
        assert_eq!(n, (ids.len() - 1) * 4 + 1);
    }
    assert!(
        !std::fs::read_dir(env.path())
            .expect("dir")
            .any(|e| { e.expect("entry").file_name().to_string_lossy().contains("relic-tmp") })
    );
}

#[test]
fn a_preview_keeps_some_vertices_moving_as_in_the_full_animation_and_is_valid() {
    let env = TestEnv::new();
    let dir = demo(&env);
    let repo = relic::repo::Repo::discover(&dir).expect("repo");
    let head = repo.resolve("HEAD").expect("head");
    let full = relic::animate::build(repo.store(), head, &Default::default()).expect("full");
    let opts = relic::animate::AnimateOptions { preview_vertices: Some(800), ..Default::default() };
    let a = relic::animate::build(repo.store(), head, &opts).expect("preview");
    assert_eq!(full.summary.preview_vertices, None);
    let kept = a.summary.preview_vertices.expect("a preview");
    assert!(kept <= 800 && kept > 500, "{kept} vertices kept");
    assert_eq!(a.summary.vertices, full.summary.vertices);
    assert_eq!(a.summary.keyframes, full.summary.keyframes);
    let glb = a.to_glb().expect("glb");
    assert!(glb.len() * 2 < full.to_glb().expect("glb").len());
    // Every vertex the preview keeps is where the full animation puts one, at every keyframe.
    for k in &full.summary.keyframes {
        let t = f64::from(k.time);
        let (p, f) = (a.playback.mesh_at(t).expect("preview"), full.playback.mesh_at(t).expect("full"));
        let mut all: Vec<[f32; 3]> = f.positions().to_vec();
        all.sort_by(|x, y| x.partial_cmp(y).expect("finite"));
        for v in &p.positions()[..kept] {
            let i = all.partition_point(|x| x[0] < v[0] - 1e-4);
            let near = all[i..]
                .iter()
                .take_while(|x| x[0] <= v[0] + 1e-4)
                .any(|x| (0..3).all(|c| (x[c] - v[c]).abs() <= 1e-4));
            assert!(near, "preview vertex {v:?} at {t} s is not a vertex of the full animation");
        }
    }
    let path = dir.join("preview.glb");
    std::fs::write(&path, &glb).expect("write");
    validate(&path);
}

/// The COLOR_0 values (RGB, linear) of each primitive of a GLB's first mesh.
fn primitive_colours(path: &Path) -> Vec<Vec<[u8; 3]>> {
    let b = std::fs::read(path).expect("glb");
    let json = glb_json(path);
    let n = u32::from_le_bytes([b[12], b[13], b[14], b[15]]) as usize;
    let bin = &b[20 + n + 8..];
    let prims = json["meshes"][0]["primitives"].as_array().expect("primitives");
    prims
        .iter()
        .map(|p| {
            let a = &json["accessors"][p["attributes"]["COLOR_0"].as_u64().expect("COLOR_0") as usize];
            assert_eq!((a["type"].as_str(), a["componentType"].as_u64()), (Some("VEC4"), Some(5121)));
            let v = &json["bufferViews"][a["bufferView"].as_u64().expect("view") as usize];
            let at = v["byteOffset"].as_u64().unwrap_or(0) + a["byteOffset"].as_u64().unwrap_or(0);
            let stride = v["byteStride"].as_u64().unwrap_or(4) as usize;
            (0..a["count"].as_u64().expect("count") as usize)
                .map(|i| {
                    let o = at as usize + i * stride;
                    [bin[o], bin[o + 1], bin[o + 2]]
                })
                .collect()
        })
        .collect()
}

#[test]
fn an_infill_between_original_vertices_is_gray_in_the_retroanimation() {
    let env = TestEnv::new();
    env.run(&["init", &crate::common::fixture("real/pongo_molar_enamel_surface.ply").display().to_string()])
        .ok();
    env.run(&["fill-holes", "--max-edges", "728"]).ok();
    // sRGB 128 (the provenance map's reconstructed gray) is 55 in the linear COLOR_0.
    let gray = [55, 55, 55];
    for from in [None, Some("HEAD")] {
        let mut args = vec!["animate", "-o", "a.glb", "--color", "provenance"];
        args.extend(from.map(|f| ["--from", f]).into_iter().flatten());
        env.run(&args).ok();
        let prims = primitive_colours(&env.path().join("a.glb"));
        assert_eq!(prims.len(), 2, "{from:?}: the new triangles have corners of their own");
        assert!(prims[0].iter().all(|c| *c != gray), "{from:?}: no original vertex is gray");
        assert_eq!(prims[1].len(), 3 * 726, "{from:?}");
        assert!(prims[1].iter().all(|c| *c == gray), "{from:?}: every corner of the infill is gray");
    }
    let out = env.run(&["animate", "-o", "b.glb", "--from", "HEAD"]);
    out.ok();
    let said = format!("{}{}", out.stdout, out.stderr);
    assert!(said.contains("(0 appearing later)"), "{said}");
}
