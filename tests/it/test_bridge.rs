//! The Blender bridge against a real Blender: `.blend` files built in Blender from the rib
//! fixture (legacy Pose Library, keyed action), imported step by step bit-exactly against
//! Blender's own evaluated meshes; the export round trip; the error cases; `rig show`,
//! `rig export` and `fragments`.
//!
//! Blender is found through `RELIC_TEST_BLENDER`, `RELIC_BLENDER` or `blender` on `PATH`.
//! Without it these tests print that they are skipped and pass, except under `CI=true`,
//! where a missing Blender fails them (`.ci/run` installs Debian's `blender`).

use crate::common::{TestEnv, fixture};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Finds Blender, or says how to install it (and fails under `CI=true`).
pub fn blender() -> Option<PathBuf> {
    let from_env = ["RELIC_TEST_BLENDER", "RELIC_BLENDER"]
        .iter()
        .filter_map(std::env::var_os)
        .map(PathBuf::from)
        .find(|p| p.is_file());
    let found = from_env.or_else(|| {
        std::env::var_os("PATH")
            .and_then(|p| std::env::split_paths(&p).map(|d| d.join("blender")).find(|p| p.is_file()))
    });
    if found.is_none() {
        let msg = "Blender is not installed: `apt-get install blender` (Debian's Blender 3.4), \
                   or set RELIC_TEST_BLENDER to its path";
        assert!(std::env::var("CI").as_deref() != Ok("true"), "CI=true: {msg}");
        eprintln!("skipped: {msg}");
    }
    found
}

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/blender").join(name)
}

/// Runs a helper script in Blender; panics with its output on failure.
pub fn run_blender_script(exe: &Path, script_name: &str, args: &[&str]) -> String {
    run_blender_with(exe, None, script_name, args)
}

/// Runs a helper script in Blender, on `blend` when given; panics with its output on failure.
fn run_blender_with(exe: &Path, blend: Option<&Path>, script_name: &str, args: &[&str]) -> String {
    let out = Command::new(exe)
        .args(["-b", "--factory-startup"])
        .args(blend)
        .args(["--python-exit-code", "1", "--python"])
        .arg(script(script_name))
        .arg("--")
        .args(args)
        .stdin(std::process::Stdio::null())
        .output()
        .expect("run blender");
    let text = format!(
        "{}
{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let on = blend.map(|b| format!(" on {}", b.display())).unwrap_or_default();
    assert!(out.status.success(), "blender {script_name}{on} failed:\n{text}");
    text
}

/// Builds `<dir>/<mode>.blend` from a case folder; Blender's evaluated steps go to `<dir>/<mode>_eval/`.
pub fn build_scene(exe: &Path, case: &Path, mode: &str, dir: &Path) -> (PathBuf, PathBuf) {
    let blend = dir.join(format!("{mode}.blend"));
    let eval = dir.join(format!("{mode}_eval"));
    run_blender_script(
        exe,
        "build_scene.py",
        &[case.to_str().expect("utf-8"), mode, blend.to_str().expect("utf-8"), eval.to_str().expect("utf-8")],
    );
    (blend, eval)
}

fn hash_file(p: &Path) -> String {
    let (m, _) = relic::io::read_mesh(p).expect("mesh");
    relic::mesh::result_hash(&m).to_string()
}

/// `relic log --json` of a folder, oldest first: (message, result hash, op kind).
pub fn log(env: &TestEnv, dir: &Path) -> Vec<(String, String, String)> {
    let out = env.run_in(dir, &["log", "--json"]);
    let v: serde_json::Value = serde_json::from_str(out.ok()).expect("log json");
    let mut rows: Vec<_> = v
        .as_array()
        .expect("array")
        .iter()
        .map(|e| {
            (
                e["message"].as_str().expect("message").to_string(),
                e["result"].as_str().expect("result").to_string(),
                e["op"]["kind"].as_str().expect("kind").to_string(),
            )
        })
        .collect();
    rows.reverse();
    rows
}

/// Blender's evaluated step hashes, step 1 first.
fn eval_hashes(eval: &Path, n: usize) -> Vec<String> {
    (1..=n).map(|k| hash_file(&eval.join(format!("step_{k:02}.obj")))).collect()
}

fn rib_step_names() -> Vec<String> {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixture("blender/rib/steps.json")).expect("steps"))
            .expect("json");
    v["steps"].as_array().expect("steps")[1..]
        .iter()
        .map(|s| s["name"].as_str().expect("name").into())
        .collect()
}

fn blend_import(
    env: &TestEnv,
    dir: &Path,
    blend: &Path,
    exe: &Path,
    extra: &[&str],
) -> crate::common::Output {
    let mut args =
        vec!["blender", "import", blend.to_str().expect("utf-8"), "--blender", exe.to_str().expect("utf-8")];
    args.extend_from_slice(extra);
    env.run_in(dir, &args)
}

#[test]
fn poselib_and_action_imports_equal_blender_bit_for_bit_and_round_trip() {
    let Some(exe) = blender() else { return };
    let env = TestEnv::new();
    let case = fixture("blender/rib");
    let names = rib_step_names();
    for (mode, source) in [("poselib", "poselib"), ("action", "action")] {
        let (blend, eval) = build_scene(&exe, &case, mode, env.path());
        let want = eval_hashes(&eval, names.len());
        let repo = env.path().join(format!("repo_{mode}"));
        std::fs::create_dir(&repo).expect("mkdir");
        let out = blend_import(&env, &repo, &blend, &exe, &[]);
        out.ok();
        assert!(out.stderr.contains(&format!("steps: 6 from {source}")), "{}", out.stderr);
        assert!(out.stderr.contains("'rib' (mesh), 'rib_rig' (armature)"), "{}", out.stderr);
        let rows = log(&env, &repo);
        let kinds: Vec<&str> = rows.iter().map(|r| r.2.as_str()).collect();
        assert_eq!(&kinds[..3], &["delineation", "rig-import", "weights-import"]);
        let steps = &rows[3..];
        assert_eq!(steps.len(), names.len(), "{rows:?}");
        for (k, (row, want)) in steps.iter().zip(&want).enumerate() {
            assert_eq!(
                &row.1,
                want,
                "{mode} step {} ({}) differs from Blender's evaluated mesh",
                k + 1,
                row.0
            );
            if mode == "poselib" {
                assert_eq!(row.0, names[k], "poselib step names are the pose markers");
            } else {
                assert_eq!(row.0, format!("frame {}", k + 1));
            }
        }
        // The same as init + rig import + weights import of the oracle files: same results.
        let oracle: Vec<String> = (1..=names.len())
            .map(|k| hash_file(&fixture(&format!("blender/rib/deformed_{k:02}.obj"))))
            .collect();
        assert_eq!(want, oracle, "this Blender evaluates the rib as the oracle's Blender did");
        env.run_in(&repo, &["verify", "--all"]).ok();

        // Export → --format blender import: the same result hashes.
        let exp = env.path().join(format!("export_{mode}"));
        env.run_in(&repo, &["blender", "export", "-o", exp.to_str().expect("utf-8")]).ok();
        let rt = env.path().join(format!("roundtrip_{mode}"));
        std::fs::create_dir(&rt).expect("mkdir");
        env.run_in(&rt, &["init", exp.join("base.obj").to_str().expect("utf-8")]).ok();
        env.run_in(
            &rt,
            &["pose", "import", "--format", "blender", exp.join("steps.json").to_str().expect("utf-8")],
        )
        .ok();
        let back = log(&env, &rt);
        let back_steps: Vec<&(String, String, String)> =
            back.iter().filter(|r| r.2 == "pose-import").collect();
        assert_eq!(back_steps.len(), steps.len());
        for (a, b) in back_steps.iter().zip(steps) {
            assert_eq!((&a.0, &a.1), (&b.0, &b.1), "round trip of {mode}");
        }
    }
}

#[test]
fn explicit_steps_source_and_current_pose() {
    let Some(exe) = blender() else { return };
    let env = TestEnv::new();
    let (blend, eval) = build_scene(&exe, &fixture("blender/rib"), "action", env.path());
    let repo = env.path().join("r");
    std::fs::create_dir(&repo).expect("mkdir");
    // The file has no Pose Library: asking for one is exit 2, nothing written.
    blend_import(&env, &repo, &blend, &exe, &["--steps", "poselib"]).fails(2, "no Pose Library steps");
    assert_eq!(std::fs::read_dir(&repo).expect("dir").count(), 0);
    // The current pose (frame 1 of the action): one step.
    blend_import(&env, &repo, &blend, &exe, &["--steps", "current"]).ok();
    let rows = log(&env, &repo);
    assert_eq!(rows.len(), 4);
    assert_eq!(rows[3].0, "current pose");
    assert_eq!(rows[3].1, hash_file(&eval.join("step_01.obj")));
    // A second import into the same repository (same delineated mesh) continues it: its rig
    // and weights are HEAD's and frame 1 is HEAD's pose, so frames 2 to 6 are recorded.
    blend_import(&env, &repo, &blend, &exe, &[]).ok();
    let rows = log(&env, &repo);
    assert_eq!(rows.len(), 4 + 5, "{rows:?}");
    let frames: Vec<&str> = rows[4..].iter().map(|r| r.0.as_str()).collect();
    assert_eq!(frames, ["frame 2", "frame 3", "frame 4", "frame 5", "frame 6"]);
    assert!(rows[4..].iter().all(|r| r.2 == "pose-import"));
}

#[test]
fn bad_scenes_are_exit_2_naming_the_objects_and_write_nothing() {
    let Some(exe) = blender() else { return };
    let env = TestEnv::new();
    let case = fixture("blender/rib");
    for (mode, needle) in [
        ("no-armature", "no armature object (objects: 'specimen' (mesh))"),
        ("two-armatures", "2 armature objects ('rib_rig', 'second_rig'); choose one with --armature"),
        ("no-weights", "mesh 'rib' has no vertex weights for the bones of 'rib_rig' (vertex groups: none"),
    ] {
        let (blend, _) = build_scene(&exe, &case, mode, env.path());
        let dir = env.path().join(format!("d_{mode}"));
        std::fs::create_dir(&dir).expect("mkdir");
        blend_import(&env, &dir, &blend, &exe, &[]).fails(2, needle);
        assert_eq!(std::fs::read_dir(&dir).expect("dir").count(), 0, "{mode}: something was written");
    }
    // Two armatures: naming one works.
    let dir = env.path().join("chosen");
    std::fs::create_dir(&dir).expect("mkdir");
    let blend = env.path().join("two-armatures.blend");
    blend_import(&env, &dir, &blend, &exe, &["--armature", "rib_rig"]).ok();
    blend_import(&env, &dir, &blend, &exe, &["--armature", "nope"])
        .fails(2, "no armature object named 'nope'");
    // A repository holding another mesh refuses, and keeps its commits.
    let other = env.path().join("other");
    std::fs::create_dir(&other).expect("mkdir");
    env.run_in(&other, &["init", fixture("blender/edge/base.obj").to_str().expect("utf-8")]).ok();
    blend_import(&env, &other, &blend, &exe, &["--armature", "rib_rig"])
        .fails(2, "holds another delineated mesh");
    assert_eq!(log(&env, &other).len(), 1);
}

#[test]
fn missing_blender_is_exit_2_with_how_to_install() {
    let env = TestEnv::new();
    let blend = env.path().join("x.blend");
    std::fs::write(&blend, b"BLENDER-v304 not really").expect("write");
    env.run(&["blender", "import", "x.blend", "--blender", "/nonexistent/blender"])
        .fails(2, "apt-get install blender");
    env.run_with(env.path(), &["blender", "import", "x.blend"], &[("RELIC_BLENDER", "/nonexistent/b")])
        .fails(2, "RELIC_BLENDER=/nonexistent/b: no such file");
    env.run_with(env.path(), &["blender", "import", "x.blend"], &[("PATH", "/nonexistent")])
        .fails(2, "Blender was not found");
    // A Blender that runs and fails is an external program failing: exit 1.
    #[cfg(unix)]
    env.run(&["blender", "import", "x.blend", "--blender", "/bin/false"])
        .fails(1, "Blender (/bin/false) failed");
    std::fs::write(&blend, b"not a blend").expect("write");
    env.run(&["blender", "import", "x.blend"]).fails(2, "not a .blend file");
    assert_eq!(std::fs::read_dir(env.path()).expect("dir").count(), 1);
}

fn rib_repo(env: &TestEnv) {
    env.run(&["init", fixture("blender/rib/base.obj").to_str().expect("utf-8")]).ok();
    env.run(&[
        "rig",
        "import",
        "--format",
        "blender",
        fixture("blender/rib/rig.json").to_str().expect("utf-8"),
    ])
    .ok();
    env.run(&[
        "weights",
        "import",
        "--format",
        "blender",
        fixture("blender/rib/weights.json").to_str().expect("utf-8"),
    ])
    .ok();
    env.run(&["pose", "seg2", "--translate", "0.5,0,0"]).ok();
}

#[test]
fn rig_show_export_and_fragments() {
    let env = TestEnv::new();
    env.run(&["rig", "show"]).fails(2, "not a relic repository");
    rib_repo(&env);
    let v: serde_json::Value = serde_json::from_str(env.run(&["rig", "show", "--json"]).ok()).expect("json");
    let segs = v["segments"].as_array().expect("segments");
    assert_eq!(segs.len(), 6);
    assert_eq!(segs[1]["name"], "seg2");
    assert_eq!(segs[1]["parent"], "seg1");
    assert_eq!(segs[1]["channel"]["location"][0].as_f64(), Some(0.5));
    assert!((segs[1]["roll"].as_f64().expect("roll") - 0.35).abs() < 1e-6);
    // HEAD~1 is before the pose step.
    let v1: serde_json::Value =
        serde_json::from_str(env.run(&["rig", "show", "HEAD~1", "--json"]).ok()).expect("json");
    assert_eq!(v1["segments"][1]["channel"]["location"][0].as_f64(), Some(0.0));
    let text = env.run(&["rig", "show"]).ok().to_string();
    assert!(text.contains("seg4") && text.contains("quaternion 1.000000"), "{text}");
    env.run(&["rig", "show", "HEAD~3"]).fails(2, "no armature at this commit");

    // rig export → import in a fresh repository: the same segments and rest matrices.
    env.run(&["rig", "export", "-o", "rig_out.json"]).ok();
    let other = env.path().join("other");
    std::fs::create_dir(&other).expect("mkdir");
    env.run_in(&other, &["init", fixture("blender/rib/base.obj").to_str().expect("utf-8")]).ok();
    env.run_in(&other, &["rig", "import", env.path().join("rig_out.json").to_str().expect("utf-8")]).ok();
    let w: serde_json::Value =
        serde_json::from_str(env.run_in(&other, &["rig", "show", "--json"]).ok()).expect("json");
    for (a, b) in segs.iter().zip(w["segments"].as_array().expect("segments")) {
        for k in ["name", "head", "tail", "parent", "connect", "inherit_scale", "deform"] {
            assert_eq!(a[k], b[k], "{k}");
        }
        assert!((a["roll"].as_f64().expect("roll") - b["roll"].as_f64().expect("roll")).abs() < 1e-6);
    }

    // Fragments: the rib is one closed mesh; the edge case an ellipsoid, seg-weighted.
    let f: serde_json::Value = serde_json::from_str(env.run(&["fragments", "--json"]).ok()).expect("json");
    let list = f["fragments"].as_array().expect("fragments");
    assert_eq!(list.len(), 1);
    assert_eq!(list[0]["vertices"], 8202);
    assert_eq!(list[0]["triangles"], 16400);
    assert!(list[0]["segment"].as_str().is_some_and(|s| s.starts_with("seg")));
    let text = env.run(&["fragments"]).ok().to_string();
    assert!(text.contains("1 fragment(s)") && text.contains("8202 vertices"), "{text}");
}

#[test]
fn fragments_of_a_demo_are_its_pieces() {
    let env = TestEnv::new();
    env.run(&["demo", "d", "--vertices", "3000"]).ok();
    let d = env.path().join("d");
    let f: serde_json::Value =
        serde_json::from_str(env.run_in(&d, &["fragments", "--json"]).ok()).expect("json");
    let list = f["fragments"].as_array().expect("fragments");
    assert!(list.len() >= 2, "{f}");
    let total: u64 = list.iter().map(|x| x["vertices"].as_u64().expect("n")).sum();
    // Every fragment is weighed by one segment, and the segments differ between fragments.
    let segs: std::collections::BTreeSet<&str> = list.iter().filter_map(|x| x["segment"].as_str()).collect();
    assert!(segs.len() >= 2, "{f}");
    assert!(total > 0);
}

/// Runs a helper script in Blender on a .blend; panics with its output on failure.
pub fn run_blender_on(exe: &Path, blend: &Path, script_name: &str, args: &[&str]) -> String {
    run_blender_with(exe, Some(blend), script_name, args)
}

/// Blender's evaluation of `mesh` in `blend` (tests/blender/evaluate.py): its info.json.
fn evaluate(exe: &Path, blend: &Path, mesh: &str, out: &Path) -> serde_json::Value {
    run_blender_on(exe, blend, "evaluate.py", &[out.to_str().expect("utf-8"), mesh]);
    serde_json::from_str(&std::fs::read_to_string(out.join("info.json")).expect("info")).expect("json")
}

fn rib_history(env: &TestEnv) {
    let f = |n: &str| fixture(&format!("blender/rib/{n}")).to_str().expect("utf-8").to_string();
    env.run(&["init", &f("base.obj")]).ok();
    env.run(&["rig", "import", "--format", "blender", &f("rig.json")]).ok();
    env.run(&["weights", "import", "--format", "blender", &f("weights.json")]).ok();
    env.run(&["pose", "import", "--format", "blender", &f("steps.json")]).ok();
    env.run(&["pose", "seg3", "--rotate", "Z:4", "-m", "seg3 by 4 degrees"]).ok();
}

#[test]
fn blender_open_evaluates_to_relic_export_bit_for_bit() {
    let Some(exe) = blender() else { return };
    let env = TestEnv::new();
    rib_history(&env);
    let rows = log(&env, env.path());
    let exe_s = exe.to_str().expect("utf-8");
    env.run(&["blender", "open", "-o", "scene.blend", "--blender", exe_s]).ok();
    let blend = env.path().join("scene.blend");
    assert!(blend.is_file());
    let leftovers: Vec<_> = std::fs::read_dir(env.path())
        .expect("dir")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("relic-"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    let ev = env.path().join("eval");
    let info = evaluate(&exe, &blend, "delineation", &ev);
    // As the file opens: the armature posed as at HEAD, Blender's evaluated mesh = relic export.
    env.run(&["export", "-o", "head.obj"]).ok();
    let head = hash_file(&env.path().join("head.obj"));
    assert_eq!(head, rows.last().expect("rows").1);
    assert_eq!(
        hash_file(&ev.join("current.obj")),
        head,
        "Blender's evaluated mesh differs from relic export"
    );
    // Every pose step (from the weights import on) is a keyframe evaluating to its commit.
    let steps = &rows[2..];
    assert_eq!(info["frames"], serde_json::json!([1, steps.len()]), "{info}");
    for (k, row) in steps.iter().enumerate() {
        let got = hash_file(&ev.join(format!("frame_{:02}.obj", k + 1)));
        assert_eq!(got, row.1, "frame {} ({}) differs from the commit's result", k + 1, row.0);
    }
    let names: Vec<&str> = steps.iter().map(|r| r.0.as_str()).collect();
    assert_eq!(info["timeline_markers"], serde_json::json!(names));
    assert_eq!(info["pose_markers"], serde_json::json!(names));
    if info["blender"][0].as_u64() < Some(4) {
        assert_eq!(info["pose_library"], "relic steps", "Blender 3.x gets a legacy Pose Library");
    }
    assert_eq!(info["objects"], serde_json::json!(["Armature", "delineation"]));
    assert_eq!(info["vertex_groups"].as_array().expect("groups").len(), 6);
    assert_eq!(
        info["color_attributes"]["delineation"],
        serde_json::json!(["relic_provenance", "relic_tension"])
    );
    // The .blend comes back in through `relic blender import` (its Pose Library) with the same
    // results, in a folder outside this repository. Its first keyframe is the weights import's
    // rest pose: it moves no bone, so it is said and not recorded as a pose step.
    let other = TestEnv::new();
    let out = blend_import(&other, other.path(), &blend, &exe, &[]);
    out.ok();
    assert!(
        out.stderr.contains(&format!("step 1 {:?} of scene.blend moves no bone", steps[0].0)),
        "{}",
        out.stderr
    );
    let back_rows = log(&other, other.path());
    let kinds: Vec<&str> = back_rows.iter().map(|r| r.2.as_str()).collect();
    assert_eq!(&kinds[..3], &["delineation", "rig-import", "weights-import"]);
    assert!(kinds[3..].iter().all(|k| *k == "pose-import"), "{back_rows:?}");
    let back_steps: Vec<(&str, &str)> = back_rows[3..].iter().map(|r| (r.0.as_str(), r.1.as_str())).collect();
    let want: Vec<(&str, &str)> = steps[1..].iter().map(|r| (r.0.as_str(), r.1.as_str())).collect();
    assert_eq!(back_steps, want, "open → import round trip");
}

#[test]
fn blender_open_adds_the_reconstruction_result_and_refuses_bad_input() {
    let Some(exe) = blender() else { return };
    let env = TestEnv::new();
    rib_history(&env);
    let exe_s = exe.to_str().expect("utf-8");
    // Bad input: exit 2, nothing written.
    let before = std::fs::read_dir(env.path()).expect("dir").count();
    env.run(&["blender", "open", "nope", "-o", "x.blend", "--blender", exe_s]).fails(2, "nope");
    env.run(&["blender", "open", "-o", "x.txt", "--blender", exe_s]).fails(2, "must end in .blend");
    env.run(&["blender", "open", "-o", "no/such/x.blend", "--blender", exe_s]).fails(2, "does not exist");
    env.run(&["blender", "open", "HEAD~9", "-o", "x.blend", "--blender", exe_s]).fails(2, "no armature");
    env.run(&["blender", "open", "-o", "x.blend", "--blender", "/nonexistent/blender"])
        .fails(2, "install Blender");
    assert_eq!(std::fs::read_dir(env.path()).expect("dir").count(), before);
    // A reconstruction step: its result is a separate object, equal to relic export.
    env.run(&["smooth", "--iterations", "1", "-m", "smooth once"]).ok();
    env.run(&["blender", "open", "-o", "recon.blend", "--blender", exe_s]).ok();
    let ev = env.path().join("eval");
    let info = evaluate(&exe, &env.path().join("recon.blend"), "delineation_result", &ev);
    assert_eq!(info["objects"], serde_json::json!(["Armature", "delineation", "delineation_result"]));
    env.run(&["export", "-o", "head.obj"]).ok();
    assert_eq!(hash_file(&ev.join("current.obj")), hash_file(&env.path().join("head.obj")));
    assert_eq!(
        info["color_attributes"]["delineation_result"],
        serde_json::json!(["relic_provenance", "relic_tension"])
    );
    // The delineation object is still the pose before reconstruction.
    let ev2 = env.path().join("eval2");
    evaluate(&exe, &env.path().join("recon.blend"), "delineation", &ev2);
    env.run(&["export", "HEAD~1", "-o", "posed.obj"]).ok();
    assert_eq!(hash_file(&ev2.join("current.obj")), hash_file(&env.path().join("posed.obj")));
}

/// The Python of a `pip install bpy==4.2.0` venv: `RELIC_TEST_BPY_PYTHON`, else
/// /opt/relic-bpy/bin/python; without it the test is skipped (and fails under `CI=true`).
fn bpy_python() -> Option<PathBuf> {
    let p = std::env::var_os("RELIC_TEST_BPY_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/opt/relic-bpy/bin/python"));
    let works = p.is_file()
        && Command::new(&p)
            .args(["-c", "import bpy"])
            .stdin(std::process::Stdio::null())
            .output()
            .is_ok_and(|o| o.status.success());
    if !works {
        let msg = format!(
            "bpy 4.2 is not importable with {}: `python3.11 -m venv /opt/relic-bpy && \
             /opt/relic-bpy/bin/pip install bpy==4.2.0`, or set RELIC_TEST_BPY_PYTHON",
            p.display()
        );
        assert!(std::env::var("CI").as_deref() != Ok("true"), "CI=true: {msg}");
        eprintln!("skipped: {msg}");
        return None;
    }
    Some(p)
}

/// Runs tests/blender/addon_workflow.py through `cmd` (Blender or bpy's Python) and checks that
/// every mesh it wrote has the result hash relic recorded for it; returns the repository's log.
fn addon_workflow(env: &TestEnv, mut cmd: Command, mode: &str) -> Vec<(String, String, String)> {
    let zip = env.path().join("relic_addon.zip");
    env.run(&["blender", "addon", "-o", zip.to_str().expect("utf-8")]).ok();
    let (repo, out, home) = (env.path().join("repo"), env.path().join("out"), env.path().join("home"));
    std::fs::create_dir_all(&home).expect("mkdir");
    let output = cmd
        .arg("--")
        .args([zip.as_os_str(), env!("CARGO_BIN_EXE_relic").as_ref(), repo.as_os_str(), out.as_os_str()])
        .arg(fixture("blender/rib"))
        .arg(mode)
        .env("HOME", &home)
        .env("BLENDER_USER_SCRIPTS", home.join("scripts"))
        .env("BLENDER_USER_CONFIG", home.join("config"))
        .env("RELIC_AUTHOR", crate::common::AUTHOR)
        .env("RELIC_TIMESTAMP", crate::common::TIME)
        .stdin(std::process::Stdio::null())
        .output()
        .expect("run the add-on workflow");
    let text =
        format!("{}\n{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
    assert!(output.status.success(), "the add-on workflow failed:\n{text}");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).expect("manifest"))
            .expect("json");
    let rows = log(env, &repo);
    let head = rows.last().expect("commits").1.clone();
    let meshes = m["meshes"].as_array().expect("meshes");
    assert!(!meshes.is_empty());
    for e in meshes {
        let want = match e["message"].as_str() {
            Some(msg) => rows
                .iter()
                .find(|r| r.0 == msg)
                .unwrap_or_else(|| panic!("no commit {msg:?}: {rows:?}"))
                .1
                .clone(),
            None => head.clone(),
        };
        let got = hash_file(Path::new(e["file"].as_str().expect("file")));
        assert_eq!(got, want, "{}: Blender's evaluated mesh differs from the recorded result", e["label"]);
    }
    env.run_in(&repo, &["verify", "--all"]).ok();
    rows
}

#[test]
fn addon_drives_the_rib_workflow_in_blender_3_4() {
    let Some(exe) = blender() else { return };
    let env = TestEnv::new();
    let mut cmd = Command::new(&exe);
    cmd.args(["-b", "--factory-startup", "--python-exit-code", "1", "--python"])
        .arg(script("addon_workflow.py"));
    let rows = addon_workflow(&env, cmd, "full");
    let kinds: Vec<&str> = rows.iter().map(|r| r.2.as_str()).collect();
    assert_eq!(
        kinds,
        [
            "delineation",
            "rig-import",
            "weights-import",
            "pose-import",
            "pose-import",
            "pose-import",
            "commit-mesh"
        ],
        "{rows:?}"
    );
    let names = rib_step_names();
    let msgs: Vec<&str> = rows[3..6].iter().map(|r| r.0.as_str()).collect();
    assert_eq!(msgs, names[..3].iter().map(String::as_str).collect::<Vec<_>>());
    // The same poses imported from the oracle files give the same results.
    let oracle: Vec<String> =
        (1..=3).map(|k| hash_file(&fixture(&format!("blender/rib/deformed_{k:02}.obj")))).collect();
    assert_eq!(rows[3..6].iter().map(|r| r.1.clone()).collect::<Vec<_>>(), oracle);
}

#[test]
fn addon_installs_and_records_in_bpy_4_2() {
    let Some(python) = bpy_python() else { return };
    let env = TestEnv::new();
    let mut cmd = Command::new(python);
    cmd.arg(script("addon_workflow.py"));
    let rows = addon_workflow(&env, cmd, "basic");
    let kinds: Vec<&str> = rows.iter().map(|r| r.2.as_str()).collect();
    assert_eq!(kinds, ["delineation", "rig-import", "weights-import", "pose-import"]);
    assert_eq!(rows[3].1, hash_file(&fixture("blender/rib/deformed_01.obj")));
}

#[test]
fn addon_zip_is_written_atomically_and_refuses_a_folder() {
    let env = TestEnv::new();
    env.run(&["blender", "addon", "-o", "a.zip"]).ok();
    let bytes = std::fs::read(env.path().join("a.zip")).expect("zip");
    assert!(bytes.starts_with(b"PK\x03\x04"));
    std::fs::create_dir(env.path().join("d")).expect("mkdir");
    env.run(&["blender", "addon", "-o", "d"]).fails(2, "is a folder");
    env.run(&["blender", "addon", "-o", "no/such/a.zip"]).fails(2, "does not exist");
}

#[test]
fn blender_open_keeps_object_matrices_and_edge_poses_exactly() {
    // The edge case: rotated, scaled armature and mesh objects, Euler, axis-angle and zero
    // quaternion channels, negative scales. The .blend must evaluate, keyframe by keyframe,
    // to the oracle's meshes (Blender 3.4's own evaluation of the original scene).
    let Some(exe) = blender() else { return };
    let env = TestEnv::new();
    let f = |n: &str| fixture(&format!("blender/edge/{n}")).to_str().expect("utf-8").to_string();
    env.run(&["init", &f("base.obj")]).ok();
    env.run(&["rig", "import", "--format", "blender", &f("rig.json")]).ok();
    env.run(&["weights", "import", "--format", "blender", &f("weights.json")]).ok();
    env.run(&["pose", "import", "--format", "blender", &f("steps.json")]).ok();
    let out = env.run(&["blender", "open", "-o", "edge.blend", "--blender", exe.to_str().expect("utf-8")]);
    out.ok();
    assert!(!out.stderr.contains("warning"), "{}", out.stderr);
    let ev = env.path().join("eval");
    let info = evaluate(&exe, &env.path().join("edge.blend"), "delineation", &ev);
    assert_eq!(info["frames"], serde_json::json!([1, 6]));
    for k in 0..6 {
        assert_eq!(
            hash_file(&ev.join(format!("frame_{:02}.obj", k + 1))),
            hash_file(&fixture(&format!("blender/edge/deformed_{k:02}.obj"))),
            "edge step {k}"
        );
    }
    // relic's own result of every step (the weights import is step 0) is Blender's mesh too.
    let rows = log(&env, env.path());
    for k in 0..6 {
        assert_eq!(hash_file(&ev.join(format!("frame_{:02}.obj", k + 1))), rows[2 + k].1, "edge step {k}");
    }
    // A rotation composed onto an Euler channel makes it a quaternion: one rotation mode per bone
    // cannot hold the earlier keyframes, and open says so.
    env.run(&["pose", "stretch", "--rotate", "Z:5"]).ok();
    let out = env.run(&["blender", "open", "-o", "edge2.blend", "--blender", exe.to_str().expect("utf-8")]);
    out.ok();
    assert!(
        out.stderr.contains("warning: step \"stretch_nonuniform\": ") && out.stderr.contains("stretch (Zxy"),
        "{}",
        out.stderr
    );
}

#[test]
fn importing_an_unchanged_blend_records_nothing() {
    let Some(exe) = blender() else { return };
    let env = TestEnv::new();
    rib_history(&env);
    let before = log(&env, env.path());
    let exe_s = exe.to_str().expect("utf-8");
    env.run(&["blender", "open", "-o", "scene.blend", "--blender", exe_s]).ok();
    let blend = env.path().join("scene.blend");
    // Back in unchanged: the rig, the weights and the pose are HEAD's.
    let out = blend_import(&env, env.path(), &blend, &exe, &[]);
    out.ok();
    assert!(
        out.stderr.contains(
            "nothing to import: the armature, weights and 8 steps of scene.blend are already recorded \
             (the last as commit"
        ) && out.stderr.contains("\"seg3 by 4 degrees\")"),
        "{}",
        out.stderr
    );
    assert!(out.stdout.trim().is_empty(), "{}", out.stdout);
    assert_eq!(log(&env, env.path()), before, "nothing recorded");
    let out = blend_import(&env, env.path(), &blend, &exe, &["--json"]);
    assert_eq!(out.ok().trim(), "[]");
    assert_eq!(log(&env, env.path()), before);
    // A .blend of an older revision, unchanged: its steps are all in the history already.
    env.run(&["blender", "open", "HEAD~1", "-o", "older.blend", "--blender", exe_s]).ok();
    let older = env.path().join("older.blend");
    let out = blend_import(&env, env.path(), &older, &exe, &[]);
    out.ok();
    assert!(
        out.stderr.contains("nothing to import") && out.stderr.contains("\"scale_root_0.98\""),
        "{}",
        out.stderr
    );
    assert_eq!(log(&env, env.path()), before);
    let edit = |from: &Path, to: &str, mode: &str| {
        let to = env.path().join(to);
        run_blender_on(&exe, from, "edit_scene.py", &[to.to_str().expect("utf-8"), mode, "seg2"]);
        to
    };
    // A step changed in the middle of the recorded ones cannot be appended: exit 2, nothing written.
    let mid = edit(&blend, "mid.blend", "change-3");
    blend_import(&env, env.path(), &mid, &exe, &[])
        .fails(2, "step 3 \"translate_seg3\" differs from the history, but the later step 4");
    // New steps after an older revision would undo HEAD's later steps: exit 2, nothing written.
    let appended = edit(&older, "appended.blend", "append");
    blend_import(&env, env.path(), &appended, &exe, &[]).fails(2, "an older pose than HEAD's");
    assert_eq!(log(&env, env.path()), before);
    // The last step changed in Blender: one commit, named as changed, Blender's result.
    let changed = edit(&blend, "changed.blend", "change-last");
    let out = blend_import(&env, env.path(), &changed, &exe, &[]);
    out.ok();
    assert!(out.stderr.contains("7 steps of changed.blend already recorded"), "{}", out.stderr);
    let after = log(&env, env.path());
    assert_eq!(after.len(), before.len() + 1, "{after:?}");
    let last = after.last().expect("commit");
    assert_eq!(last.0, "seg3 by 4 degrees (changed in Blender, changed.blend)");
    assert_eq!(last.2, "pose-import");
    assert_ne!(last.1, before.last().expect("head").1);
    let ev = env.path().join("eval_changed");
    evaluate(&exe, &changed, "delineation", &ev);
    assert_eq!(hash_file(&ev.join("current.obj")), last.1, "the recorded step is Blender's mesh");
    env.run(&["fsck"]).ok();
}

#[test]
fn a_bone_without_weights_is_named_at_import() {
    let Some(exe) = blender() else { return };
    let env = TestEnv::new();
    rib_history(&env);
    let exe_s = exe.to_str().expect("utf-8");
    env.run(&["blender", "open", "-o", "scene.blend", "--blender", exe_s]).ok();
    let blend = env.path().join("scene.blend");
    let bone = env.path().join("bone.blend");
    run_blender_on(&exe, &blend, "edit_scene.py", &[bone.to_str().expect("utf-8"), "add-bone", "jaw"]);
    let other = TestEnv::new();
    let out = blend_import(&other, other.path(), &bone, &exe, &[]);
    out.ok();
    let warned = out.stderr.lines().filter(|l| l.contains("\"jaw\"")).collect::<Vec<_>>();
    assert_eq!(warned.len(), 1, "one warning names the bone: {}", out.stderr);
    assert!(warned[0].starts_with("warning: bone.blend: armature \"Armature\""), "{}", warned[0]);
    assert!(
        warned[0].contains("1 deforming segment has no weights and moves no vertex: \"jaw\"")
            && warned[0].contains("Weight Paint"),
        "{}",
        warned[0]
    );
    // The bones with weights are not named.
    let unchanged = TestEnv::new();
    let out = blend_import(&unchanged, unchanged.path(), &blend, &exe, &[]);
    out.ok();
    assert!(!out.stderr.contains("disagree"), "{}", out.stderr);
}

#[test]
fn demo_round_trip_through_blender_keeps_the_reconstruction() {
    let Some(exe) = blender() else { return };
    let env = TestEnv::new();
    let exe_s = exe.to_str().expect("utf-8");
    env.run(&["demo", "d", "--vertices", "3000"]).ok();
    let d = env.path().join("d");
    let rows = log(&env, &d);
    let head = rows.last().expect("commits").1.clone();
    let show: serde_json::Value =
        serde_json::from_str(env.run_in(&d, &["show", "--json"]).ok()).expect("json");
    let (nv, nt) = (show["mesh"]["vertices"].clone(), show["mesh"]["triangles"].clone());
    env.run_in(&d, &["blender", "open", "-o", "../s.blend", "--blender", exe_s]).ok();
    let blend = env.path().join("s.blend");
    // Into a new folder: the pose steps, then the result object on the last one, with the
    // original's result hash.
    let n = env.path().join("n");
    std::fs::create_dir(&n).expect("mkdir");
    blend_import(&env, &n, &blend, &exe, &[]).ok();
    let back = log(&env, &n);
    let last = back.last().expect("commits");
    assert_eq!(last.2, "commit-mesh", "{back:?}");
    assert_eq!(last.1, head, "the imported result is the original's");
    assert!(last.0.contains("object \"delineation_result\" of s.blend, the result of commit"), "{}", last.0);
    let posed: Vec<&String> =
        rows.iter().filter(|r| r.2 == "pose" || r.2 == "pose-import").map(|r| &r.1).collect();
    let back_posed: Vec<&String> = back.iter().filter(|r| r.2 == "pose-import").map(|r| &r.1).collect();
    assert_eq!(back_posed, posed, "the pose steps' results");
    env.run_in(&n, &["verify", "--all"]).ok();
    // Back into the repository it came from: nothing new.
    let out = blend_import(&env, &d, &blend, &exe, &[]);
    out.ok();
    assert!(out.stderr.contains("nothing to import"), "{}", out.stderr);
    assert_eq!(log(&env, &d), rows);
    // --no-result: said, naming the object, its counts and the command that records it.
    let m = env.path().join("m");
    std::fs::create_dir(&m).expect("mkdir");
    let out = blend_import(&env, &m, &blend, &exe, &["--no-result"]);
    out.ok();
    let said = format!(
        "mesh object \"delineation_result\" ({nv} vertices, {nt} triangles) is not imported (--no-result)"
    );
    assert!(out.stderr.contains(&said) && out.stderr.contains("relic commit --mesh FILE"), "{}", out.stderr);
    assert!(log(&env, &m).iter().all(|r| r.2 != "commit-mesh"));
    // That command records it: the object as Blender holds it gives the original's result.
    let ev = env.path().join("eval");
    evaluate(&exe, &blend, "delineation_result", &ev);
    env.run_in(&m, &["commit", "--mesh", ev.join("current.obj").to_str().expect("utf-8"), "-m", "result"])
        .ok();
    assert_eq!(log(&env, &m).last().expect("commits").1, head);
}
