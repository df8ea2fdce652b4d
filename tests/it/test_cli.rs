//! The command line end to end: the contract of DESIGN.md section 4.

use crate::common::{AUTHOR, TestEnv, fixture};
use serde_json::Value;

fn json(out: &str) -> Value {
    serde_json::from_str(out).expect("valid JSON")
}

#[test]
fn init_log_show_export_hash_verify() {
    let env = TestEnv::new();
    env.copy_fixture("small/cube_binary.stl");
    let init = env.run(&["init", "cube_binary.stl", "--name", "cube 1"]);
    init.ok();
    assert!(env.path().join(".relic/objects").is_dir());
    let result = "1813c7f6057b08260d19dd2e934c88df8f12e30a3c68acdc33ae975c6a61f020";
    assert!(init.stdout.contains(result), "{}", init.stdout);

    let log = json(env.run(&["log", "--json"]).ok());
    let entries = log.as_array().expect("array");
    assert_eq!(entries.len(), 1);
    let e = &entries[0];
    for field in ["id", "parents", "message", "author", "time", "op", "result"] {
        assert!(e.get(field).is_some(), "log --json lacks {field}");
    }
    assert_eq!(e["message"], "delineation");
    assert_eq!(e["author"], AUTHOR);
    assert_eq!(e["time"], "2023-11-14T22:13:20+00:00");
    assert_eq!(e["op"]["kind"], "delineation");
    assert_eq!(e["op"]["specimen"], "cube 1");
    assert_eq!(e["op"]["welded_corners"], 36);
    assert_eq!(e["result"], result);
    let id = e["id"].as_str().expect("id").to_string();
    // Fixed author and time give a fixed commit id: the commit encoding is pinned.
    assert_eq!(id, GOLDEN_INIT_COMMIT);

    assert_eq!(env.run(&["rev-parse", "HEAD"]).ok().trim(), id);
    assert_eq!(env.run(&["rev-parse", &id[..8]]).ok().trim(), id);

    let show = json(env.run(&["show", "--json"]).ok());
    assert_eq!(show["id"], id.as_str());
    assert_eq!(show["mesh"]["vertices"], 8);
    assert_eq!(show["mesh"]["triangles"], 12);
    assert_eq!(show["mesh"]["boundary_edges"], 0);
    assert_eq!(show["mesh"]["components"], 1);
    assert_eq!(show["mesh"]["volume"], 1.0);
    assert_eq!(show["mesh"]["area"], 6.0);
    assert_eq!(show["mesh"]["bbox"], serde_json::json!([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]));
    assert_eq!(show["provenance"]["original"], 8);
    assert!(show["measurements"].as_array().expect("measurements").is_empty());
    let human = env.run(&["show"]).ok().to_string();
    assert!(human.contains("volume  1.000 (closed)"), "{human}");

    for out in ["out.ply", "out.obj", "out.stl"] {
        let printed = env.run(&["export", "-o", out]).ok().trim().to_string();
        assert_eq!(printed, result);
        let hash = env.run(&["hash", out]).ok().to_string();
        assert!(hash.starts_with(result), "{out}: {hash}");
    }
    let v = env.run(&["verify", "--all"]);
    v.ok();
    assert!(v.stdout.contains(&id[..12]));
    env.run(&["verify", "HEAD"]).ok();
    env.run(&["fsck"]).ok();
    env.run(&["export", "-o", "out.xyz"]).fails(2, "unknown mesh format");
    env.run(&["show", "nosuchrev"]).fails(2, "unknown revision \"nosuchrev\"");
    env.run(&["show", "6d"]).fails(2, "a commit id prefix needs at least 4 hex digits");
    env.run(&["init", "cube_binary.stl"]).fails(2, "already holds a relic repository");
}

const GOLDEN_INIT_COMMIT: &str = "7a8f7e0045268b7bfef3b6df7470ce67660656f2e2523ef2b3705f431f5a4f62";

#[test]
fn branches_tags_switch_and_checkout() {
    let env = TestEnv::new();
    env.copy_fixture("small/tet_le.ply");
    env.run(&["init", "tet_le.ply"]).ok();
    let head = env.run(&["rev-parse", "HEAD"]).ok().trim().to_string();
    env.run(&["branch", "team-b"]).ok();
    env.run(&["branch", "team-b"]).fails(2, "already exists");
    env.run(&["branch", "bad name"]).fails(2, "is not a valid branch name");
    env.run(&["tag", "v1"]).ok();
    assert_eq!(env.run(&["rev-parse", "v1"]).ok().trim(), head);
    assert_eq!(env.run(&["rev-parse", "team-b"]).ok().trim(), head);
    let list = env.run(&["branch"]).ok().to_string();
    assert!(list.contains("* main") && list.contains("  team-b"), "{list}");
    assert!(env.run(&["tag"]).ok().contains("v1"));

    env.run(&["switch", "team-b"]).ok();
    let st = json(env.run(&["status", "--json"]).ok());
    assert_eq!(st["branch"], "team-b");
    assert_eq!(st["head"], head.as_str());
    assert_eq!(st["conflicts"], serde_json::json!([]));
    env.run(&["branch", "-d", "team-b"]).fails(2, "current branch");
    env.run(&["switch", "nope"]).fails(2, "no branch named");

    env.run(&["checkout", "v1"]).ok();
    let st = json(env.run(&["status", "--json"]).ok());
    assert_eq!(st["branch"], Value::Null);
    assert_eq!(st["detached"], true);
    env.run(&["checkout", "main"]).ok();
    assert_eq!(json(env.run(&["status", "--json"]).ok())["branch"], "main");
    env.run(&["branch", "-d", "team-b"]).ok();
    env.run(&["rev-parse", "team-b"]).fails(2, "unknown revision");

    // A PLY base's vertex order survives PLY and OBJ, but not STL: the export says so.
    let stl = env.run(&["export", "-o", "tet.stl"]);
    stl.ok();
    let oplog = env.run(&["oplog"]).ok().to_string();
    assert!(oplog.contains("relic branch -d team-b") && oplog.contains("relic init tet_le.ply"), "{oplog}");
    env.run(&["fsck"]).ok();
}

#[test]
fn fsck_catches_a_flipped_byte_and_a_dangling_ref() {
    let env = TestEnv::new();
    env.copy_fixture("small/cube_ascii.stl");
    env.run(&["init", "cube_ascii.stl"]).ok();
    env.run(&["fsck"]).ok();

    // A ref that points at a commit that does not exist.
    let missing = "ab".repeat(32);
    std::fs::write(env.path().join(".relic/refs/tags/ghost"), format!("{missing}\n")).expect("tag");
    let out = env.run(&["fsck"]);
    assert_eq!(out.code, 1);
    assert!(
        out.stdout.contains(&format!("refs/tags/ghost points at missing commit {missing}")),
        "{}",
        out.stdout
    );
    std::fs::remove_file(env.path().join(".relic/refs/tags/ghost")).expect("rm");
    env.run(&["fsck"]).ok();

    // One flipped byte in one object file.
    let commit = env.run(&["rev-parse", "HEAD"]).ok().trim().to_string();
    let path = env.path().join(".relic/objects").join(&commit[..2]).join(&commit[2..]);
    let mut bytes = std::fs::read(&path).expect("object");
    let last = bytes.len() - 2;
    bytes[last] ^= 0x01;
    std::fs::write(&path, &bytes).expect("write");
    let out = env.run(&["fsck"]);
    assert_eq!(out.code, 1);
    assert!(out.stdout.contains(&commit), "fsck names the object: {}", out.stdout);
}

#[test]
fn verify_fails_after_an_object_is_altered() {
    let env = TestEnv::new();
    env.copy_fixture("small/cube_binary.stl");
    env.run(&["init", "cube_binary.stl"]).ok();
    env.run(&["verify", "--all"]).ok();
    // Alter the content of every position chunk, recompressed so the file still decodes.
    let objects = env.path().join(".relic/objects");
    let mut altered = 0;
    for fan in std::fs::read_dir(&objects).expect("objects") {
        let fan = fan.expect("entry").path();
        if !fan.is_dir() || fan.ends_with("tmp") {
            continue;
        }
        for f in std::fs::read_dir(&fan).expect("fan") {
            let f = f.expect("entry").path();
            let raw = zstd::decode_all(std::fs::read(&f).expect("read").as_slice()).expect("zstd");
            if let Ok(relic::store::Object::Chunk(mut c)) = relic::store::codec::decode(&raw) {
                if c.kind == relic::store::ChunkKind::Positions {
                    c.data[0] ^= 0x80;
                    let bytes = relic::store::codec::encode(&relic::store::Object::Chunk(c));
                    std::fs::write(&f, zstd::encode_all(bytes.as_slice(), 3).expect("zstd")).expect("write");
                    altered += 1;
                }
            }
        }
    }
    assert_eq!(altered, 1);
    env.run(&["verify", "--all"]).fails(1, "is corrupt");
    assert_eq!(env.run(&["fsck"]).code, 1);
}

/// Control characters in a message or an author (as a pushed history may carry them) are
/// printed as escapes, never raw to the terminal; JSON keeps them exactly.
#[test]
fn control_characters_in_a_history_are_printed_as_escapes() {
    let env = TestEnv::new();
    env.copy_fixture("small/cube_binary.stl");
    env.run(&["init", "cube_binary.stl"]).ok();
    let message = "evil\x1b]0;pwned\x07\x1b[2J msg\nsecond line\rCR";
    let author = [("RELIC_AUTHOR", "Eve\x1b[31m <e@x>")];
    env.run_with(env.path(), &["smooth", "--iterations", "1", "-m", message], &author).ok();
    for args in [&["log"][..], &["show"], &["log", "--oneline"], &["oplog"]] {
        let out = env.run(args);
        let text = out.ok();
        assert!(!text.contains(['\x1b', '\x07', '\r']), "{args:?} printed a control character raw");
    }
    let shown = env.run(&["show"]).stdout;
    assert!(shown.contains("evil\\u{1b}]0;pwned") && shown.contains("Eve\\u{1b}[31m"), "{shown}");
    let log = json(env.run(&["log", "--json"]).ok());
    assert_eq!(log[0]["message"], message);
}

/// A branch whose tip commit is corrupt or gone fails `verify --all`: its history cannot be
/// walked, so it is not passed over.
#[test]
fn verify_all_fails_on_a_branch_whose_tip_cannot_be_read() {
    let env = TestEnv::new();
    std::fs::copy(fixture("small/cube_binary.stl"), env.path().join("cube_binary.stl")).expect("copy");
    env.run(&["init", "cube_binary.stl"]).ok();
    env.run(&["branch", "side"]).ok();
    env.run(&["switch", "side"]).ok();
    env.run(&["smooth", "--iterations", "1", "-m", "smooth"]).ok();
    env.run(&["switch", "main"]).ok();
    let tip = env.run(&["rev-parse", "side"]).ok().trim().to_string();
    let file = env.path().join(".relic/objects").join(&tip[..2]).join(&tip[2..]);
    let mut bytes = std::fs::read(&file).expect("commit");
    let k = bytes.len() / 2;
    bytes[k] ^= 0x01;
    std::fs::write(&file, &bytes).expect("write");
    env.run(&["verify", "--all"]).fails(1, "refs/heads/side points at commit");
    std::fs::remove_file(&file).expect("rm");
    env.run(&["verify", "--all"]).fails(1, "is missing");
    env.run(&["verify"]).ok();
}

#[test]
fn outside_a_repository_and_with_dash_c() {
    let env = TestEnv::new();
    env.run(&["log"]).fails(2, "not a relic repository");
    let sub = env.path().join("specimen");
    std::fs::create_dir(&sub).expect("dir");
    std::fs::copy(fixture("small/quad_groups.obj"), sub.join("q.obj")).expect("copy");
    env.run(&["-C", "specimen", "init", "q.obj"]).ok();
    env.run(&["-C", "specimen", "verify"]).ok();
    // Commands find the repository from a folder below it.
    let deeper = sub.join("renders");
    std::fs::create_dir(&deeper).expect("dir");
    env.run_in(&deeper, &["verify"]).ok();
    env.run(&["-C", "nowhere", "log"]).fails(2, "no such folder");
    std::fs::write(env.path().join("a-file"), "x").expect("write");
    env.run(&["-C", "a-file", "log"]).fails(2, "-C a-file: is not a folder");
    env.run(&["frobnicate"]).fails(2, "unrecognized subcommand");
}

#[test]
fn demo_builds_a_rib_and_scores_it() {
    let env = TestEnv::new();
    let out = env.run(&["demo", "rib", "--vertices", "6000", "--seed", "3"]);
    out.ok();
    assert!(out.stdout.contains("delineation"), "{}", out.stdout);
    for f in ["rib.stl", "rib_truth.ply", "truth.json", ".relic/HEAD"] {
        assert!(env.path().join("rib").join(f).exists(), "{f}");
    }
    let truth = json(&std::fs::read_to_string(env.path().join("rib/truth.json")).expect("truth"));
    assert_eq!(truth["fragments"].as_array().expect("fragments").len(), 6);
    assert_eq!(truth["fragments"][0]["relative"], Value::Null);
    assert!(truth["fragments"][3]["relative"]["angle_deg"].as_f64().expect("angle") > 6.0);
    env.run(&["-C", "rib", "verify", "--all"]).ok();
    let delineation = json(env.run(&["-C", "rib", "show", "HEAD~11", "--json"]).ok());
    assert_eq!(delineation["op"]["kind"], "delineation");
    assert_eq!(delineation["mesh"]["components"], 6);
    assert_eq!(delineation["mesh"]["boundary_edges"], 24, "two missing pieces, 12 edges each");
    let show = json(env.run(&["-C", "rib", "show", "--json"]).ok());
    assert_eq!(show["mesh"]["boundary_edges"], 0, "reconstructed");
    assert_eq!(show["provenance"]["reconstructed"], 6, "the six rebuilt vertices");
    // The paper's rib workflow: armature, weights, five brittle steps and the global scale.
    let log = json(env.run(&["-C", "rib", "log", "--json"]).ok());
    let messages: Vec<&str> =
        log.as_array().expect("log").iter().rev().map(|c| c["message"].as_str().expect("m")).collect();
    assert_eq!(
        messages[3..8],
        ["translate 2", "translate 3", "rotate 4 then translate", "translate 5", "translate 6"]
    );
    assert!(messages[8].starts_with("scale the rib by 0.98"), "{messages:?}");
    assert_eq!(
        messages[9..],
        ["infill the missing edge pieces", "sculpt the missing edges", "smooth the rebuilt patches"]
    );
    // Each brittle step moved the fragment it names; the rotation is the taphonomic one, undone.
    let rot = json(env.run(&["-C", "rib", "show", "HEAD~6", "--json"]).ok());
    let angle = rot["measurements"][0]["angle_deg"].as_f64().expect("angle");
    let truth_angle = truth["fragments"][3]["relative"]["angle_deg"].as_f64().expect("angle");
    assert!((angle - truth_angle).abs() < 1e-3, "{angle} vs {truth_angle}");
    assert_eq!(rot["measurements"][0]["segment"], "seg4");
    // Restored: every vertex back where it was in life, to float32 rounding.
    let report = json(env.run(&["--json", "demo", "rib3", "--vertices", "6000", "--seed", "3"]).ok());
    let commits = report["commits"].as_array().expect("commits");
    assert!(commits[0]["rms_mm"].as_f64().expect("rms") > 1.0);
    let restored = &commits[8];
    assert!(restored["max_mm"].as_f64().expect("max") < 1e-3, "{restored}");
    // Reconstruction closes the missing pieces: the bone in life lies on the result's surface.
    let holes = restored["surface_max_mm"].as_f64().expect("surface");
    let sculpted = commits[10]["surface_max_mm"].as_f64().expect("surface");
    assert!(holes > 0.05 && sculpted < 1e-3, "{holes} then {sculpted}");
    // The same seed gives the same result on a second run, anywhere.
    let again = env.run(&["demo", "rib2", "--vertices", "6000", "--seed", "3"]);
    again.ok();
    let a = json(env.run(&["-C", "rib", "log", "--json"]).ok());
    let b = json(env.run(&["-C", "rib2", "log", "--json"]).ok());
    assert_eq!(a[0]["result"], b[0]["result"]);
    env.run(&["demo", "rib"]).fails(2, "already holds a relic repository");
}

#[test]
fn init_units_are_checked_recorded_and_turned_into_millimetres() {
    let bbox = |env: &TestEnv| -> Vec<f64> {
        let show = json(env.run(&["show", "--json"]).ok());
        show["mesh"]["bbox"]
            .as_array()
            .expect("bbox")
            .iter()
            .flat_map(|c| c.as_array().expect("corner").clone())
            .map(|v| v.as_f64().expect("n"))
            .collect()
    };
    let mm = TestEnv::new();
    mm.copy_fixture("small/tet_le.ply");
    mm.run(&["init", "tet_le.ply"]).ok();
    let show = json(mm.run(&["show", "--json"]).ok());
    assert_eq!(show["op"]["units"], "mm");
    // The text says millimetres as it says other units.
    let text = mm.run(&["show"]).ok().to_string();
    assert!(text.contains("read in mm and kept in mm"), "{text}");
    // In millimetres the result is the file itself.
    let hash = mm.run(&["hash", "tet_le.ply"]).ok().to_string();
    assert!(hash.contains(show["result"].as_str().expect("result")), "{hash}");
    let want = bbox(&mm);
    assert!(want.iter().any(|&v| v != 0.0));

    // An unknown unit is refused naming it, and nothing is written.
    for bad in ["furlong", "", "mm2", "inch"] {
        let env = TestEnv::new();
        env.copy_fixture("small/tet_le.ply");
        env.run(&["init", "tet_le.ply", "--units", bad]).fails(2, &format!("--units {bad:?}"));
        assert!(!env.path().join(".relic").exists(), "--units {bad:?} wrote a repository");
    }

    // A coordinate that leaves the float32 range once in millimetres is bad input (exit 2),
    // named with its file and value, and nothing is written.
    let env = TestEnv::new();
    std::fs::write(env.path().join("huge.obj"), "v 0 0 0\nv 1 0 0\nv 0 -5e35 0\nf 1 2 3\n").expect("obj");
    let out = env.run(&["init", "huge.obj", "--units", "m"]);
    out.fails(2, "huge.obj: the y coordinate of vertex 2 (counting from 0), -5e35 m, is beyond");
    assert!(!env.path().join(".relic").exists(), "an out-of-range mesh wrote a repository");
    assert_eq!(std::fs::read_dir(env.path()).expect("dir").count(), 1, "only huge.obj is there");
    env.run(&["init", "huge.obj", "--units", "cm"]).ok();

    for (given, stored, factor) in
        [("cm", "cm", 10.0), ("M", "m", 1000.0), ("µm", "um", 0.001), ("um", "um", 0.001)]
    {
        let env = TestEnv::new();
        env.copy_fixture("small/tet_le.ply");
        env.run(&["init", "tet_le.ply", "--units", given]).ok();
        let show = json(env.run(&["show", "--json"]).ok());
        assert_eq!(show["op"]["units"], stored, "--units {given}");
        let text = env.run(&["show"]).ok().to_string();
        assert!(text.contains(&format!("read in {stored} and kept in mm")), "{text}");
        // The repository keeps millimetres: every length relic prints or exports is in mm.
        for (got, w) in bbox(&env).iter().zip(&want) {
            assert!(
                (got - w * factor).abs() <= 1e-6 * (w * factor).abs().max(1e-3),
                "--units {given}: {got} vs {w} × {factor}"
            );
        }
        env.run(&["verify", "--all"]).ok();
    }
}
