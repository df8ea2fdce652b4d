//! History through the command line: diff, merge with conflicts, bisect, revert, reset, undo,
//! the per-segment log and blame.

use crate::common::{TestEnv, fixture};
use serde_json::Value;

fn json(out: &str) -> Value {
    serde_json::from_str(out).expect("valid JSON")
}

/// The rib oracle case, rigged and weighted, at rest.
fn rigged(env: &TestEnv) {
    let dir = fixture("blender/rib");
    let d = |f: &str| dir.join(f).display().to_string();
    env.run(&["init", &d("base.obj")]).ok();
    env.run(&["rig", "import", "--format", "blender", &d("rig.json")]).ok();
    env.run(&["weights", "import", "--format", "blender", &d("weights.json")]).ok();
}

fn pose_of(env: &TestEnv, segment: &str) -> Value {
    let show = json(env.run(&["show", "--json"]).ok());
    let m = show["segments"]
        .as_array()
        .expect("segments")
        .iter()
        .find(|s| s["segment"] == segment)
        .expect("segment")
        .clone();
    m["pose_matrix"].clone()
}

/// Whether two pose matrices have the same orientation (their 3×3 parts agree).
fn same_rotation(a: &Value, b: &Value) -> bool {
    (0..3).all(|r| (0..3).all(|c| (a[r][c].as_f64().expect("f") - b[r][c].as_f64().expect("f")).abs() < 1e-5))
}

#[test]
fn diff_reports_the_difference_of_two_teams_rotations() {
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["branch", "team-b"]).ok();
    env.run(&["pose", "seg4", "--rotate", "Z:10", "-m", "rotate fragment 4"]).ok();
    env.run(&["switch", "team-b"]).ok();
    env.run(&["pose", "seg4", "--rotate", "Z:12", "-m", "rotate fragment 4"]).ok();
    let d = json(env.run(&["diff", "main", "team-b", "--json"]).ok());
    assert_eq!(d["ops"]["changed"].as_array().expect("changed").len(), 1);
    assert!(
        d["ops"]["only_a"].as_array().expect("a").is_empty()
            && d["ops"]["only_b"].as_array().expect("b").is_empty()
    );
    for s in d["segments"].as_array().expect("segments") {
        let angle = s["angle_deg"].as_f64().expect("angle");
        match s["segment"].as_str().expect("name") {
            // seg5 and seg6 are seg4's children: they follow it, so their poses differ too.
            "seg4" | "seg5" | "seg6" => assert!((angle - 2.0).abs() < 0.01, "{s}"),
            _ => assert!(angle.abs() < 1e-9, "{s}"),
        }
    }
    let seg4 =
        d["segments"].as_array().expect("s").iter().find(|s| s["segment"] == "seg4").expect("seg4").clone();
    assert!(seg4["distance_mm"].as_f64().expect("d") < 1e-4, "rotation about its own head");
    assert!(d["vertices"]["max_mm"].as_f64().expect("max") > 0.1);
    assert!(d["hausdorff_mm"].as_f64().expect("h") > 0.1);
    env.run(&["diff", "main", "team-b", "--heatmap", "heat.ply"]).ok();
    assert!(env.path().join("heat.ply").exists());
    // Bad values are refused before anything is compared or written.
    env.run(&["diff", "main", "team-b", "--heatmap", "nodir/heat.ply"]).fails(2, "its folder does not exist");
    env.run(&["diff", "main", "team-b", "--heatmap", "heat.stl"]).fails(2, "is a .ply file");
    for bad in ["nan", "-1", "inf"] {
        env.run(&["diff", "main", "team-b", &format!("--threshold={bad}")]).fails(2, "--threshold");
    }
    assert!(!env.path().join("nodir").exists() && !env.path().join("heat.stl").exists());
    env.run(&["diff", "main", "team-b", "--fail-over", "0.01"]).fails(1, "exceeds 0.01 mm");
    env.run(&["diff", "main", "team-b", "--fail-over", "100"]).ok();
    let same = json(env.run(&["diff", "main", "main", "--json"]).ok());
    assert_eq!(same["hausdorff_mm"], 0.0);
    assert_eq!(same["vertices"]["max_mm"], 0.0);
    env.run(&["diff", "main", "nosuch"]).fails(2, "unknown revision \"nosuch\"");
}

#[test]
fn diff_reports_a_scale_with_what_the_children_inherit() {
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["branch", "team-b"]).ok();
    env.run(&["switch", "team-b"]).ok();
    env.run(&["pose", "seg4", "--scale", "0.9,0.9,0.9", "-m", "shrink fragment 4"]).ok();
    let d = json(env.run(&["diff", "main", "team-b", "--json"]).ok());
    for s in d["segments"].as_array().expect("segments") {
        let ratio = s["scale_ratio"].as_f64().expect("ratio");
        let angle = s["angle_deg"].as_f64().expect("angle");
        match s["segment"].as_str().expect("name") {
            // seg5 and seg6 are seg4's children: they shrink with it.
            "seg4" | "seg5" | "seg6" => assert!((ratio - 0.9).abs() < 1e-6, "{s}"),
            _ => assert!((ratio - 1.0).abs() < 1e-9, "{s}"),
        }
        assert!(angle.abs() < 1e-4, "a uniform scale turns nothing: {s}");
    }
}

#[test]
fn the_hausdorff_distance_to_a_copy_moved_by_one_millimetre_is_one_millimetre() {
    let env = TestEnv::new();
    env.run(&["init", fixture("real/vhf_left_tibia.stl").to_str().expect("path")]).ok();
    env.run(&["export", "-o", "t.ply"]).ok();
    let (mesh, _) = relic::io::read_mesh(&env.path().join("t.ply")).expect("mesh");
    let moved = mesh.map_positions(|_, p| [p[0], p[1], p[2] + 1.0]).expect("moved");
    relic::io::atomic_write(&env.path().join("moved.ply"), |w| {
        relic::io::write_mesh(w, &moved, relic::io::Format::Ply, None)
    })
    .expect("write");
    env.run(&["commit", "--mesh", "moved.ply", "-m", "moved by 1 mm"]).ok();
    let d = json(env.run(&["diff", "HEAD~1", "HEAD", "--json"]).ok());
    let h = d["hausdorff_mm"].as_f64().expect("h");
    assert!((h - 1.0).abs() < 1e-4, "Hausdorff {h}");
    assert!((d["vertices"]["max_mm"].as_f64().expect("v") - 1.0).abs() < 1e-4);
}

#[test]
fn merging_edits_to_different_segments_combines_them() {
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["branch", "team-b"]).ok();
    env.run(&["pose", "seg2", "--translate", "0,0.5,0"]).ok();
    env.run(&["switch", "team-b"]).ok();
    env.run(&["pose", "seg5", "--rotate", "X:3"]).ok();
    env.run(&["switch", "main"]).ok();
    let out = env.run(&["merge", "team-b"]);
    out.ok();
    let show = json(env.run(&["show", "--json"]).ok());
    assert_eq!(show["parents"].as_array().expect("parents").len(), 2);
    assert_eq!(show["op"]["kind"], "merge");
    env.run(&["export", "-o", "merged.ply"]).ok();
    // The same two edits applied one after the other give the same result.
    env.run(&["checkout", "HEAD^1"]).ok();
    env.run(&["pose", "seg5", "--rotate", "X:3"]).ok();
    env.run(&["export", "-o", "both.ply"]).ok();
    let a = relic::io::read_mesh(&env.path().join("merged.ply")).expect("a").0;
    let b = relic::io::read_mesh(&env.path().join("both.ply")).expect("b").0;
    assert_eq!(a, b);
    env.run(&["switch", "main"]).ok();
    env.run(&["verify", "--all"]).ok();
    env.run(&["fsck"]).ok();
}

#[test]
fn the_same_channel_changed_differently_is_a_conflict_resolved_as_asked() {
    for (how, expect) in [("--ours", "ours"), ("--theirs", "theirs"), ("--base", "base")] {
        let env = TestEnv::new();
        rigged(&env);
        let base = pose_of(&env, "seg4");
        env.run(&["branch", "team-b"]).ok();
        env.run(&["pose", "seg4", "--rotate", "Z:10"]).ok();
        let ours = pose_of(&env, "seg4");
        env.run(&["switch", "team-b"]).ok();
        env.run(&["pose", "seg4", "--rotate", "Z:12"]).ok();
        env.run(&["pose", "seg2", "--translate", "0.2,0,0"]).ok();
        let theirs = pose_of(&env, "seg4");
        env.run(&["switch", "main"]).ok();
        let head = env.run(&["rev-parse", "HEAD"]).ok().trim().to_string();
        env.run(&["merge", "team-b"]).fails(1, "conflict(s) to resolve");
        let st = json(env.run(&["status", "--json"]).ok());
        assert_eq!(st["conflicts"][0]["path"], "seg4.rotation");
        assert_eq!(env.run(&["rev-parse", "HEAD"]).ok().trim(), head, "nothing committed yet");
        // While the merge waits, nothing else records.
        env.run(&["pose", "seg1", "--translate", "1,0,0"]).fails(2, "a merge is in progress");
        env.run(&["merge", "team-b"]).fails(2, "a merge is in progress");
        env.run(&["resolve", "seg4.rotation", how]).ok();
        let got = pose_of(&env, "seg4");
        let want = match expect {
            "ours" => &ours,
            "theirs" => &theirs,
            _ => &base,
        };
        // Their seg2 move is merged in too and carries seg4 along: compare orientations.
        assert!(same_rotation(&got, want), "{how}: {got} vs {want}");
        let show = json(env.run(&["show", "--json"]).ok());
        assert_eq!(show["parents"].as_array().expect("parents").len(), 2);
        assert_eq!(json(env.run(&["status", "--json"]).ok())["conflicts"], serde_json::json!([]));
        env.run(&["verify", "--all"]).ok();
    }
    // An explicit value, and --abort.
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["branch", "team-b"]).ok();
    env.run(&["pose", "seg4", "--scale", "1.01"]).ok();
    env.run(&["switch", "team-b"]).ok();
    env.run(&["pose", "seg4", "--scale", "0.99"]).ok();
    env.run(&["switch", "main"]).ok();
    let head = env.run(&["rev-parse", "HEAD"]).ok().trim().to_string();
    env.run(&["merge", "team-b"]).fails(1, "conflict");
    env.run(&["merge", "--abort"]).ok();
    assert_eq!(env.run(&["rev-parse", "HEAD"]).ok().trim(), head);
    assert_eq!(json(env.run(&["status", "--json"]).ok())["conflicts"], serde_json::json!([]));
    env.run(&["merge", "team-b"]).fails(1, "conflict");
    env.run(&["resolve", "seg4.scale", "--value", "0,1,1"]).fails(2, "zero scale");
    let resolved = env.run(&["resolve", "seg4.scale", "--value", "1,1,1.5"]);
    resolved.ok();
    assert!(resolved.stderr.contains("resolved seg4.scale: value [1.0, 1.0, 1.5]"), "{}", resolved.stderr);
    let show = json(env.run(&["show", "--json"]).ok());
    assert_eq!(show["op"]["kind"], "merge");
    env.run(&["resolve", "seg4.scale", "--ours"]).fails(2, "no merge in progress");
}

/// Twenty steps; step 13 stretches a fragment beyond the tension bound.
#[test]
fn bisect_finds_the_step_that_pushed_tension_over_the_bound() {
    let env = TestEnv::new();
    rigged(&env);
    let good = env.run(&["rev-parse", "HEAD"]).ok().trim().to_string();
    let mut ids = Vec::new();
    for k in 1..=20 {
        let args: Vec<String> = if k == 13 {
            vec![
                "pose".into(),
                "seg3".into(),
                "--scale".into(),
                "1,1.5,1".into(),
                "-m".into(),
                format!("step {k}"),
            ]
        } else {
            vec![
                "pose".into(),
                "seg5".into(),
                "--rotate".into(),
                "Z:0.5".into(),
                "-m".into(),
                format!("step {k}"),
            ]
        };
        env.run(&args.iter().map(String::as_str).collect::<Vec<_>>()).ok();
        ids.push(env.run(&["rev-parse", "HEAD"]).ok().trim().to_string());
    }
    let out = env.run(&["bisect", "start", "HEAD", &good]);
    out.ok();
    let run = env.run(&["bisect", "run", "--check", "tension>1.2"]);
    run.ok();
    let last = run.stdout.lines().last().expect("line");
    assert_eq!(last, format!("{} is the first bad commit", ids[12]));
    // Verdict lines between the ends start with the commit's id (the ends are checked first).
    let evaluations = run
        .stdout
        .lines()
        .filter(|l| {
            l.starts_with(|c: char| c.is_ascii_hexdigit()) && (l.contains(" good ") || l.contains(" bad "))
        })
        .count();
    assert!(run.stdout.contains("the bad end"), "{}", run.stdout);
    assert!(evaluations <= (20f64).log2().ceil() as usize + 1, "{evaluations} evaluations:\n{}", run.stdout);
    env.run(&["bisect", "log"]).ok();
    env.run(&["bisect", "reset"]).ok();
    assert_eq!(json(env.run(&["status", "--json"]).ok())["branch"], "main");

    // The same with a shell script judging the exported result file ({mesh}): it is bad when
    // its canonical hash is one of the results from step 13 on.
    let bad: Vec<String> = ids[12..]
        .iter()
        .map(|id| json(env.run(&["show", id, "--json"]).ok())["result"].as_str().expect("r").to_string())
        .collect();
    std::fs::write(env.path().join("bad.txt"), bad.join("\n") + "\n").expect("bad list");
    let script = env.path().join("check.sh");
    std::fs::write(
        &script,
        format!(
            "#!/bin/sh\ntest -s \"$1\" || exit 125\nh=$(\"{}\" hash \"$1\" | cut -c1-64)\nif grep -q \"$h\" bad.txt; then exit 1; fi\nexit 0\n",
            env!("CARGO_BIN_EXE_relic")
        ),
    )
    .expect("script");
    env.run(&["bisect", "start", "HEAD", &good]).ok();
    let run = env.run(&["bisect", "run", "--", "sh", script.to_str().expect("p"), "{mesh}"]);
    run.ok();
    assert_eq!(run.stdout.lines().last().expect("line"), format!("{} is the first bad commit", ids[12]));
    assert!(!env.path().join(".relic/bisect-result.ply").exists(), "the judged result is not left behind");
    env.run(&["bisect", "reset"]).ok();
}

/// `n` poses of seg5 after the rigged rest pose, each changing the result; returns the rest
/// commit and the poses' commits, oldest first.
fn turns(env: &TestEnv, n: usize) -> (String, Vec<String>) {
    rigged(env);
    let rev = |env: &TestEnv| env.run(&["rev-parse", "HEAD"]).ok().trim().to_string();
    let good = rev(env);
    let mut ids = Vec::new();
    for k in 1..=n {
        env.run(&["pose", "seg5", "--rotate", "Z:0.5", "-m", &format!("turn {k}")]).ok();
        ids.push(rev(env));
    }
    (good, ids)
}

fn log_lines(env: &TestEnv) -> Vec<String> {
    env.run(&["bisect", "log"]).ok().lines().map(str::to_string).collect()
}

/// Once the first bad commit is named, verdicts are refused and the answer stays; the
/// progress line counts the candidates down.
#[test]
fn a_finished_bisection_refuses_more_verdicts() {
    let env = TestEnv::new();
    let (good, ids) = turns(&env, 11);
    let start = env.run(&["bisect", "start", "HEAD", &good]);
    assert!(
        start.ok().contains("(11 candidates for the first bad commit, roughly 4 tests left)"),
        "{}",
        start.stdout
    );
    let mut last = String::new();
    for left in [
        "(6 candidates for the first bad commit, roughly 3 tests left)",
        "(3 candidates for the first bad commit, roughly 2 tests left)",
        "(2 candidates for the first bad commit, roughly 1 test left)",
        "is the first bad commit",
    ] {
        last = env.run(&["bisect", "good"]).ok().to_string();
        assert!(last.contains(left), "wanted {left:?}:\n{last}");
    }
    let first_bad = &ids[10];
    assert_eq!(last.lines().last().expect("line"), format!("{first_bad} is the first bad commit"));
    let log = log_lines(&env);
    assert_eq!(log.len(), 6, "{log:?}");
    for verdict in ["bad", "good", "skip"] {
        let out = env.run(&["bisect", verdict]);
        out.fails(2, "the bisection has finished");
        assert!(out.stderr.contains(&format!("{first_bad} is the first bad commit")), "{}", out.stderr);
        assert!(out.stderr.contains("relic bisect reset"), "{}", out.stderr);
        assert!(!out.stdout.contains("is the first bad commit"), "{}", out.stdout);
    }
    assert_eq!(log_lines(&env), log, "refused verdicts are not logged");
    let status = env.run(&["status"]).ok().to_string();
    assert!(
        status.contains(&format!("bisection finished: {} is the first bad commit", &first_bad[..12])),
        "{status}"
    );
    env.run(&["bisect", "reset"]).ok();
    assert!(!env.run(&["status"]).ok().contains("bisect"));
}

/// The same verdict again on a commit changes nothing; another one is refused.
#[test]
fn bisect_verdicts_on_one_commit_do_not_repeat_or_contradict() {
    let env = TestEnv::new();
    let (good, ids) = turns(&env, 4);
    let rev = |env: &TestEnv| env.run(&["rev-parse", "HEAD"]).ok().trim().to_string();
    env.run(&["bisect", "start", "HEAD", &good]).ok();
    assert_eq!(rev(&env), ids[1]);
    env.run(&["bisect", "skip"]).ok();
    assert_eq!(rev(&env), ids[0]);
    env.run(&["bisect", "good"]).ok();
    assert_eq!(rev(&env), ids[2]);
    // Only the skipped turn 2 is left untested besides the bad turn 3; HEAD stays on turn 3.
    let out = env.run(&["bisect", "bad"]);
    assert!(out.ok().contains("only skipped commits are left"), "{}", out.stdout);
    assert_eq!(rev(&env), ids[2]);
    let log = log_lines(&env);
    assert_eq!(log.len(), 5, "{log:?}");
    let again = env.run(&["bisect", "bad"]);
    again.ok();
    assert!(again.stderr.contains("already marked bad; nothing changed"), "{}", again.stderr);
    assert_eq!(log_lines(&env), log, "a repeated verdict adds no line");
    for verdict in ["good", "skip"] {
        let out = env.run(&["bisect", verdict]);
        out.fails(2, &format!("{} is already marked bad", &ids[2][..12]));
        assert!(out.stderr.contains("would contradict"), "{}", out.stderr);
    }
    assert_eq!(log_lines(&env), log, "a refused verdict adds no line");
    env.run(&["bisect", "reset"]).ok();
}

/// A command that exits 126–255 or is killed stops `bisect run` with how it ended.
#[test]
fn bisect_run_says_how_a_failing_command_ended() {
    let env = TestEnv::new();
    let (good, _) = turns(&env, 3);
    for (body, says) in [("exit 126", "exited with 126"), ("kill -9 $$", "was killed by signal 9")] {
        let script = env.path().join("chk.sh");
        std::fs::write(&script, format!("#!/bin/sh\n{body}\n")).expect("script");
        env.run(&["bisect", "start", "HEAD", &good]).ok();
        let out = env.run(&["bisect", "run", "--", "sh", script.to_str().expect("p"), "{mesh}"]);
        out.fails(1, &format!("`sh` {says}"));
        assert!(out.stderr.contains("bisection stopped"), "{}", out.stderr);
        assert!(!out.stderr.contains("Some("), "{}", out.stderr);
        env.run(&["bisect", "reset"]).ok();
    }
}

#[test]
fn revert_reset_and_undo_go_back() {
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["pose", "seg2", "--translate", "0,1,0", "-m", "A"]).ok();
    env.run(&["export", "-o", "a.ply"]).ok();
    env.run(&["pose", "seg4", "--rotate", "Z:5", "-m", "B"]).ok();
    env.run(&["pose", "seg6", "--translate", "0.5,0,0", "-m", "C"]).ok();
    // Revert the middle step: seg4 returns to its pose before B; A and C stay.
    env.run(&["revert", "HEAD~1"]).ok();
    let st = json(env.run(&["status", "--json"]).ok());
    let posed: Vec<&str> =
        st["posed_segments"].as_array().expect("p").iter().map(|s| s.as_str().expect("s")).collect();
    assert_eq!(posed, ["seg2", "seg6"]);
    env.run(&["verify", "--all"]).ok();
    // A reconstruction step leaves the stack.
    env.run(&["smooth", "--iterations", "1", "-m", "S"]).ok();
    env.run(&["pose", "seg3", "--translate", "0.1,0,0", "-m", "D"]).ok();
    env.run(&["revert", "HEAD~1"]).ok();
    let show = json(env.run(&["show", "--json"]).ok());
    assert_eq!(show["provenance"]["reconstructed"], 0);
    // Reset, then undo the reset, then undo the revert.
    let head = env.run(&["rev-parse", "HEAD"]).ok().trim().to_string();
    env.run(&["reset", "--hard", "HEAD~6"]).ok();
    env.run(&["export", "-o", "back.ply"]).ok();
    let same = relic::io::read_mesh(&env.path().join("back.ply")).expect("m").0
        == relic::io::read_mesh(&env.path().join("a.ply")).expect("m").0;
    assert!(same, "reset --hard HEAD~6 is step A again");
    env.run(&["undo"]).ok();
    assert_eq!(env.run(&["rev-parse", "HEAD"]).ok().trim(), head);
    env.run(&["undo"]).ok();
    assert_ne!(env.run(&["rev-parse", "HEAD"]).ok().trim(), head, "the second undo takes back the revert");
    // Undo after branch, tag, switch and checkout.
    env.run(&["branch", "x"]).ok();
    env.run(&["undo"]).ok();
    env.run(&["rev-parse", "x"]).fails(2, "unknown revision");
    env.run(&["tag", "v1"]).ok();
    env.run(&["undo"]).ok();
    env.run(&["rev-parse", "v1"]).fails(2, "unknown revision");
    env.run(&["checkout", "HEAD~1"]).ok();
    env.run(&["undo"]).ok();
    assert_eq!(json(env.run(&["status", "--json"]).ok())["branch"], "main");
    assert!(env.run(&["oplog"]).ok().contains("undo of: relic checkout HEAD~1"));
    env.run(&["verify", "--all"]).ok();
    env.run(&["fsck"]).ok();
    // Every step undone, down to the init: that is refused, and nothing moves.
    let fresh = env.path().join("fresh");
    std::fs::create_dir(&fresh).expect("dir");
    env.run_in(&fresh, &["init", fixture("blender/rib/base.obj").to_str().expect("p")]).ok();
    env.run_in(&fresh, &["undo"]).fails(2, "made this repository and cannot be undone");
    env.run_in(&fresh, &["status"]).ok();
}

/// A revert that could not take a step's effect out alone is refused, not recorded as a step
/// that keeps it (or that drops a later step's effect with it).
#[test]
fn a_revert_that_would_lose_or_keep_an_effect_is_refused() {
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["pose", "seg2", "--rotate", "Z:10", "-m", "A"]).ok();
    env.run(&["pose", "seg2", "--rotate", "Z:5", "-m", "B"]).ok();
    let head = env.run(&["rev-parse", "HEAD"]).ok().to_string();
    // Giving seg2 its channel before A back would drop B's 5° too.
    env.run(&["revert", "HEAD~1"])
        .fails(2, "a later step moved segment \"seg2\" again; revert that one first");
    assert_eq!(env.run(&["rev-parse", "HEAD"]).ok(), head, "nothing recorded");
    env.run(&["revert", "HEAD"]).ok();
    // The revert is measured like the step it takes back: seg2 turns back by B's 5°.
    let m = json(env.run(&["show", "--json"]).ok())["measurements"].clone();
    assert_eq!(m.as_array().map(Vec::len), Some(1), "{m:#}");
    assert_eq!(m[0]["segment"], "seg2");
    assert!((m[0]["angle_deg"].as_f64().expect("angle") - 5.0).abs() < 1e-3, "{m:#}");
    env.run(&["revert", "HEAD~2"]).ok();
    assert_eq!(json(env.run(&["status", "--json"]).ok())["posed_segments"], serde_json::json!([]));

    // The demo infills, then records a sculpt as a remesh that holds the infilled surface.
    let env = TestEnv::new();
    env.run(&["demo", "d", "--vertices", "3000"]).ok();
    let d = env.path().join("d");
    let log = json(env.run_in(&d, &["log", "--json"]).ok());
    let infill = log
        .as_array()
        .expect("log")
        .iter()
        .find(|c| c["op"]["kind"] == "fill-holes")
        .and_then(|c| c["id"].as_str())
        .expect("the demo's infill")
        .to_string();
    let head = env.run_in(&d, &["rev-parse", "HEAD"]).ok().to_string();
    env.run_in(&d, &["revert", &infill])
        .fails(2, "a later reconstruction step remeshed the surface this step made");
    assert_eq!(env.run_in(&d, &["rev-parse", "HEAD"]).ok(), head, "nothing recorded");
}

#[test]
fn log_per_segment_and_blame() {
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["pose", "seg2", "--translate", "0,1,0", "-m", "move 2"]).ok();
    env.run(&["pose", "seg4", "--rotate", "Z:5", "-m", "turn 4"]).ok();
    env.run(&["pose", "seg2", "--translate", "0,0.5,0", "-m", "move 2 again"]).ok();
    let log = env.run(&["log", "--segment", "seg2", "--oneline"]).ok().to_string();
    assert_eq!(log.lines().count(), 3, "{log}");
    assert!(log.contains("move 2 again") && log.contains("move 2") && !log.contains("turn 4"));
    // The rig import that created the segment is one of the steps that touched it.
    let oldest = log.lines().last().unwrap_or_default();
    assert!(oldest.contains("rig import"), "{log}");
    let full = env.run(&["log", "--segment", "seg2"]).ok().to_string();
    assert!(full.contains("Step:   rig import: rig.json"), "{full}");
    let blame = env.run(&["blame", "-o", "blame.ply"]).ok().to_string();
    // seg2's second move carries seg3 … seg6 with it; seg1's vertices last changed when the
    // rest pose was first evaluated (float32 rounding of the weights import).
    assert!(
        blame.contains("legend") && blame.contains("move 2 again") && blame.contains("weights import"),
        "{blame}"
    );
    assert!(!blame.contains("turn 4"), "{blame}");
    assert!(env.path().join("blame.ply").exists());
}

#[test]
fn bad_history_input_is_refused() {
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["bisect", "good"]).fails(2, "no bisection in progress");
    env.run(&["bisect", "run", "--check", "tension>2"]).fails(2, "no bisection in progress");
    env.run(&["bisect", "start", "HEAD~1", "HEAD"]).fails(2, "not a first-parent ancestor");
    env.run(&["merge", "nosuch"]).fails(2, "unknown revision");
    env.run(&["merge", "--abort"]).fails(2, "no merge in progress");
    env.run(&["revert", "HEAD~2"]).fails(2, "delineation cannot be reverted");
    env.run(&["reset", "--hard", "nosuch"]).fails(2, "unknown revision");
    env.run(&["bisect", "start", "HEAD", "HEAD~1"]).ok();
    env.run(&["bisect", "run", "--check", "wobble>1"]).fails(2, "--check");
}

#[test]
fn reconstruction_steps_merge_when_they_touch_different_vertices() {
    let env = TestEnv::new();
    env.run(&["init", fixture("real/vhf_left_tibia.stl").to_str().expect("path")]).ok();
    env.run(&["export", "-o", "t.ply"]).ok();
    let (mesh, _) = relic::io::read_mesh(&env.path().join("t.ply")).expect("mesh");
    let sphere = |v: usize, r: f32| {
        let p = mesh.positions()[v];
        format!("{},{},{},{r}", p[0], p[1], p[2])
    };
    // Two far-apart regions (the two ends of the tibia), then one region both touch.
    let (lo, hi) = (0..mesh.vertex_count()).fold((0, 0), |(lo, hi), v| {
        let z = |i: usize| mesh.positions()[i][2];
        (if z(v) < z(lo) { v } else { lo }, if z(v) > z(hi) { v } else { hi })
    });
    env.run(&["branch", "team-b"]).ok();
    env.run(&["smooth", "--region", &sphere(lo, 10.0), "-m", "smooth the malleolus"]).ok();
    env.run(&["switch", "team-b"]).ok();
    env.run(&["smooth", "--region", &sphere(hi, 10.0), "-m", "smooth the plateau"]).ok();
    env.run(&["switch", "main"]).ok();
    env.run(&["merge", "team-b"]).ok();
    let show = json(env.run(&["show", "--json"]).ok());
    assert_eq!(show["op"]["kind"], "merge");
    let both = show["provenance"]["reconstructed"].as_u64().expect("r");
    let one =
        json(env.run(&["show", "HEAD^1", "--json"]).ok())["provenance"]["reconstructed"].as_u64().expect("r");
    let other =
        json(env.run(&["show", "HEAD^2", "--json"]).ok())["provenance"]["reconstructed"].as_u64().expect("r");
    assert_eq!(both, one + other, "both smoothings are in the merged stack");
    env.run(&["verify", "--all"]).ok();
    // The same vertices smoothed on both sides: a conflict on the stack.
    env.run(&["branch", "team-c"]).ok();
    env.run(&["smooth", "--region", &sphere(lo, 10.0), "-m", "again"]).ok();
    env.run(&["switch", "team-c"]).ok();
    env.run(&["smooth", "--region", &sphere(lo, 12.0), "--method", "laplacian", "-m", "other"]).ok();
    env.run(&["switch", "main"]).ok();
    env.run(&["merge", "team-c"]).fails(1, "conflict");
    let st = json(env.run(&["status", "--json"]).ok());
    assert_eq!(st["conflicts"][0]["path"], "recon");
    env.run(&["resolve", "recon", "--theirs"]).ok();
    env.run(&["verify", "--all"]).ok();
}

/// A corrupt object met by a history command is a damaged repository (exit 1, the object
/// named), never bad input (exit 2): a commit in the middle of the history, then the base mesh.
#[test]
fn a_corrupt_store_under_bisect_blame_and_diff_is_exit_1() {
    // Object files may be read-only: replace them.
    let overwrite = |p: &std::path::Path, bytes: &[u8]| {
        std::fs::remove_file(p).expect("remove the object file");
        std::fs::write(p, bytes).expect("write the object file");
    };
    let env = TestEnv::new();
    rigged(&env);
    for (k, seg) in ["seg2", "seg4", "seg6", "seg3"].iter().enumerate() {
        env.run(&["pose", seg, "--translate", &format!("0,{},0", k + 1), "-m", &format!("step {k}")]).ok();
    }
    let repo = relic::repo::Repo::discover(env.path()).expect("repo");
    let middle = repo.resolve("HEAD~2").expect("HEAD~2");
    let base = relic::store::read_state(repo.store(), &repo.commit(&middle).expect("commit").state)
        .expect("state")
        .base;
    let (commit_path, mesh_path) = (repo.store().path_of(&middle.0), repo.store().path_of(&base.0));
    drop(repo);
    let original = std::fs::read(&commit_path).expect("commit file");
    overwrite(&commit_path, b"not a relic object");
    let corrupt = format!("object {middle} is corrupt");
    for args in [
        &["bisect", "start", "HEAD", "HEAD~4"][..],
        &["blame", "-o", "b.ply"],
        &["diff", "HEAD~4", "HEAD"],
        &["log"],
        &["rev-parse", "HEAD~3"],
    ] {
        let out = env.run(args);
        assert_eq!(out.code, 1, "{args:?}: {}", out.stderr);
        assert!(out.stderr.contains(&corrupt), "{args:?}: {}", out.stderr);
    }
    overwrite(&commit_path, &original);
    env.run(&["bisect", "start", "HEAD", "HEAD~4"]).ok();
    overwrite(&mesh_path, b"not a relic object");
    let corrupt = format!("object {base} is corrupt");
    for args in [&["bisect", "run", "--", "true"][..], &["blame", "-o", "b.ply"], &["diff", "main~4", "main"]]
    {
        let out = env.run(args);
        assert_eq!(out.code, 1, "{args:?}: {}", out.stderr);
        assert!(out.stderr.contains(&corrupt), "{args:?}: {}", out.stderr);
    }
    env.run(&["bisect", "reset"]).ok();
}

#[test]
fn log_of_a_segment_no_rig_has_is_refused_naming_the_known_ones() {
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["pose", "seg2", "--translate", "0,1,0", "-m", "move 2"]).ok();
    let out = env.run(&["log", "--segment", "nosuch"]);
    out.fails(2, "--segment \"nosuch\": no rig in this history has a segment of that name");
    assert!(out.stderr.contains("seg1, seg2, seg3"), "{}", out.stderr);
    assert!(out.stdout.is_empty(), "{}", out.stdout);
    env.run(&["--json", "log", "--segment", "nosuch"]).fails(2, "nosuch");
    // Before the rig was imported, the history has none.
    let root = env.run(&["log", "--oneline"]).ok().lines().last().expect("root").to_string();
    let root = root.split(' ').next().expect("id").to_string();
    env.run(&["log", &root, "--segment", "seg2"]).fails(2, "this history has no rig");
    // A segment a rig has, untouched since the rig import, lists that import.
    let log = env.run(&["log", "--segment", "seg6", "--oneline"]).ok().to_string();
    assert_eq!(log.lines().count(), 1, "{log}");
    assert!(log.contains("rig import"), "{log}");
}

/// Each team subdivides a different segment and poses its new part: the rig and the weights
/// conflict. Taking the rig from one side keeps that side's pose of its new part, and weights
/// from the other side, which name a different new part, are not accepted silently.
#[test]
fn a_rig_taken_from_one_side_keeps_its_pose_and_must_agree_with_the_weights() {
    let setup = || {
        let env = TestEnv::new();
        rigged(&env);
        env.run(&["branch", "team-b"]).ok();
        env.run(&["rig", "subdivide", "seg2"]).ok();
        env.run(&["pose", "seg2.001", "--rotate", "Z:5"]).ok();
        env.run(&["switch", "team-b"]).ok();
        env.run(&["rig", "subdivide", "seg4"]).ok();
        env.run(&["pose", "seg4.001", "--rotate", "Z:5"]).ok();
        env.run(&["switch", "main"]).ok();
        env.run(&["merge", "team-b"]).fails(1, "conflict(s) to resolve");
        let open: Vec<Value> = json(env.run(&["status", "--json"]).ok())["conflicts"]
            .as_array()
            .expect("conflicts")
            .iter()
            .map(|c| c["path"].clone())
            .collect();
        assert_eq!(open, [serde_json::json!("rig"), serde_json::json!("weights")]);
        env
    };
    let result = |env: &TestEnv, rev: &str| json(env.run(&["show", rev, "--json"]).ok())["result"].clone();

    // Theirs for both: the merge holds exactly team b's restoration, their seg4.001 turn included.
    let env = setup();
    env.run(&["resolve", "rig", "--theirs"]).ok();
    env.run(&["resolve", "weights", "--theirs"]).ok();
    assert_eq!(result(&env, "HEAD"), result(&env, "team-b"));
    env.run(&["verify", "--all"]).ok();

    // Ours for both: exactly ours.
    let env = setup();
    let ours = result(&env, "HEAD");
    env.run(&["resolve", "rig", "--ours"]).ok();
    env.run(&["resolve", "weights", "--ours"]).ok();
    assert_eq!(result(&env, "HEAD"), ours);

    // Their rig with our weights: seg2.001's group would weigh a segment that rig lacks, and
    // seg4.001 would move nothing. The rig is reopened, and nothing is committed until it agrees.
    let env = setup();
    let head = env.run(&["rev-parse", "HEAD"]).ok().trim().to_string();
    env.run(&["resolve", "rig", "--theirs"]).ok();
    let out = env.run(&["resolve", "weights", "--ours"]);
    out.ok();
    for needle in ["disagree", "\"seg2.001\"", "\"seg4.001\""] {
        assert!(out.stdout.contains(needle), "{needle}: {}", out.stdout);
    }
    let st = json(env.run(&["status", "--json"]).ok());
    assert_eq!(st["conflicts"][0]["path"], "rig");
    assert_eq!(env.run(&["rev-parse", "HEAD"]).ok().trim(), head, "nothing committed");
    env.run(&["resolve", "rig", "--ours"]).ok();
    assert_eq!(result(&env, "HEAD"), ours);
    env.run(&["verify", "--all"]).ok();
    env.run(&["revert", "HEAD"]).fails(2, "is a merge; revert the steps it brought in one by one");
}
