//! What a first-time user runs into: quiet output, warnings that protect work, pipes, wording.

use crate::common::{AUTHOR, TIME, TestEnv};

fn init_cube(env: &TestEnv) {
    env.copy_fixture("small/cube_binary.stl");
    env.run(&["init", "cube_binary.stl"]).ok();
}

#[test]
fn quiet_init_prints_nothing() {
    let env = TestEnv::new();
    env.copy_fixture("small/cube_binary.stl");
    let out = env.run(&["-q", "init", "cube_binary.stl"]);
    out.ok();
    assert_eq!((out.stdout.as_str(), out.stderr.as_str()), ("", ""), "-q init printed");
}

#[test]
fn one_component_is_singular() {
    let env = TestEnv::new();
    init_cube(&env);
    let show = env.run(&["show"]).ok().to_string();
    assert!(show.contains("8 vertices (8 used), 12 triangles, 1 component\n"), "{show}");
}

#[test]
fn switching_away_from_commits_on_a_detached_head_warns() {
    let env = TestEnv::new();
    init_cube(&env);
    env.run(&["checkout", "HEAD"]).ok();
    env.run(&["reflect", "--plane", "X=0.5"]).ok();
    env.run(&["reflect", "--plane", "Y=0.5"]).ok();
    let out = env.run(&["switch", "main"]);
    out.ok();
    assert!(out.stderr.contains("you are leaving 2 commits behind"), "{}", out.stderr);
    assert!(out.stderr.contains("reflect about Y=0.5"), "{}", out.stderr);
    // Nothing is left behind when the detached commit is on a branch.
    env.run(&["checkout", "HEAD"]).ok();
    let out = env.run(&["switch", "main"]);
    out.ok();
    assert!(!out.stderr.contains("leaving"), "{}", out.stderr);
}

#[test]
fn a_closed_pipe_ends_quietly() {
    let env = TestEnv::new();
    init_cube(&env);
    for args in [vec!["show", "--json"], vec!["log", "--json"], vec!["show"]] {
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_relic"))
            .args(&args)
            .current_dir(env.path())
            .env_clear()
            .env("RELIC_AUTHOR", AUTHOR)
            .env("RELIC_TIMESTAMP", TIME)
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("spawn relic");
        // Close the reading end before relic writes: every write fails with a broken pipe.
        drop(child.stdout.take());
        let out = child.wait_with_output().expect("wait");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {stderr}");
        assert!(!stderr.contains("Broken pipe"), "{args:?}: {stderr}");
    }
}

fn json(out: &str) -> serde_json::Value {
    serde_json::from_str(out).expect("valid JSON")
}

/// The rib oracle case, rigged and weighted, at rest.
fn rigged(env: &TestEnv) {
    let dir = crate::common::fixture("blender/rib");
    let d = |f: &str| dir.join(f).display().to_string();
    env.run(&["init", &d("base.obj")]).ok();
    env.run(&["rig", "import", "--format", "blender", &d("rig.json")]).ok();
    env.run(&["weights", "import", "--format", "blender", &d("weights.json")]).ok();
}

fn head(env: &TestEnv) -> String {
    env.run(&["rev-parse", "HEAD"]).ok().trim().to_string()
}

/// A history whose fourth step pushes tension over 1.2, with steps that leave the result as it
/// was (the anatomical frame changes only the wording) before and after it. Returns the good
/// commit and the commit ids of the six steps.
fn tension_history(env: &TestEnv) -> (String, Vec<String>) {
    rigged(env);
    let good = head(env);
    let steps: [&[&str]; 6] = [
        &["pose", "seg5", "--rotate", "Z:0.5", "-m", "s1"],
        &["axes", "--anterior", "+X", "--dorsal", "+Z", "-m", "s2"],
        &["axes", "--anterior", "-X", "--dorsal", "+Z", "-m", "s3"],
        &["pose", "seg3", "--scale", "1,1.5,1", "-m", "s4"],
        &["axes", "--anterior", "+X", "--dorsal", "+Z", "-m", "s5"],
        &["pose", "seg5", "--rotate", "Z:0.5", "-m", "s6"],
    ];
    let mut ids = Vec::new();
    for s in steps {
        env.run(s).ok();
        ids.push(head(env));
    }
    (good, ids)
}

#[test]
fn bisect_run_passes_over_commits_that_did_not_change_the_result() {
    let env = TestEnv::new();
    let (good, ids) = tension_history(&env);
    env.run(&["bisect", "start", "HEAD", &good]).ok();
    let run = env.run(&["bisect", "run", "--check", "tension>1.2"]);
    run.ok();
    assert!(run.stdout.contains("skipping 3 commits whose result equals its parent's"), "{}", run.stdout);
    assert_eq!(run.stdout.lines().last().expect("line"), format!("{} is the first bad commit", ids[3]));
    // The unchanged commits (s2, s3, s5) are never judged: each verdict line starts with the id.
    for unchanged in [&ids[1], &ids[2], &ids[4]] {
        let short = &unchanged[..12];
        assert!(
            !run.stdout
                .lines()
                .any(|l| l.starts_with(short) && (l.contains(" good ") || l.contains(" bad "))),
            "{short} was judged:\n{}",
            run.stdout
        );
    }
    assert!(run.stdout.contains(&format!("the good end {} passes the check", &good[..12])), "{}", run.stdout);
    env.run(&["bisect", "reset"]).ok();

    // A command judging by the file: the same first bad commit.
    let script = env.path().join("check.sh");
    std::fs::write(
        &script,
        format!(
            "#!/bin/sh\nh=$(\"{}\" hash \"$1\" | cut -c1-64)\nif grep -q \"$h\" bad.txt; then exit 1; fi\nexit 0\n",
            env!("CARGO_BIN_EXE_relic")
        ),
    )
    .expect("script");
    let bad: Vec<String> = ids[3..]
        .iter()
        .map(|id| json(env.run(&["show", id, "--json"]).ok())["result"].as_str().expect("r").to_string())
        .collect();
    std::fs::write(env.path().join("bad.txt"), bad.join("\n") + "\n").expect("bad list");
    env.run(&["bisect", "start", "HEAD", &good]).ok();
    let run = env.run(&["bisect", "run", "--", "sh", script.to_str().expect("p"), "{mesh}"]);
    run.ok();
    assert_eq!(run.stdout.lines().last().expect("line"), format!("{} is the first bad commit", ids[3]));
}

#[test]
fn bisect_run_checks_both_ends_first() {
    let env = TestEnv::new();
    let (_, ids) = tension_history(&env);
    // The good end already fails the check: no culprit after it can be named.
    env.run(&["bisect", "start", "HEAD", &ids[3]]).ok();
    let before = head(&env);
    let run = env.run(&["bisect", "run", "--check", "tension>1.2"]);
    run.fails(2, "already fails the check");
    assert!(!run.stdout.contains("is the first bad commit"), "{}", run.stdout);
    assert_eq!(head(&env), before, "HEAD moved");
    env.run(&["bisect", "reset"]).ok();
    // Ends with the same result cannot be told apart.
    env.run(&["bisect", "start", &ids[2], &ids[0]]).fails(2, "has the same result as the good one");
    // The bad end passes the check: nothing fails in between.
    env.run(&["bisect", "start", &ids[1], "HEAD~6"]).ok();
    let run = env.run(&["bisect", "run", "--check", "tension>1.2"]);
    run.fails(2, "passes the check");
    assert!(!run.stdout.contains("is the first bad commit"), "{}", run.stdout);
    env.run(&["bisect", "reset"]).ok();
}

#[test]
fn diff_pairs_steps_by_kind_and_segment_not_by_position() {
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["branch", "b"]).ok();
    env.run(&["pose", "seg2", "--rotate", "X:3", "-m", "twist prox"]).ok();
    env.run(&["pose", "seg3", "--translate", "0.1,0,0", "-m", "nudge"]).ok();
    env.run(&["switch", "b"]).ok();
    env.run(&["pose", "seg3", "--translate", "0.2,0,0", "-m", "move seg3"]).ok();
    env.run(&["pose", "seg4", "--rotate", "Y:2", "-m", "correct valgus"]).ok();
    let d = json(env.run(&["diff", "main", "b", "--json"]).ok());
    let messages = |v: &serde_json::Value| -> Vec<String> {
        v.as_array().expect("list").iter().map(|s| s["message"].as_str().expect("m").to_string()).collect()
    };
    assert_eq!(messages(&d["ops"]["only_a"]), ["twist prox"], "{d:#}");
    assert_eq!(messages(&d["ops"]["only_b"]), ["correct valgus"], "{d:#}");
    let changed = d["ops"]["changed"].as_array().expect("changed");
    assert_eq!(changed.len(), 1, "{d:#}");
    assert_eq!(
        (changed[0]["a"]["message"].as_str(), changed[0]["b"]["message"].as_str()),
        (Some("nudge"), Some("move seg3"))
    );
    assert_eq!(changed[0]["a"]["segments"], serde_json::json!(["seg3"]));
    let text = env.run(&["diff", "main", "b"]).ok().to_string();
    assert!(text.contains("only in A: ") && text.contains("twist prox"), "{text}");
    assert!(text.contains("only in B: ") && text.contains("correct valgus"), "{text}");
    assert_eq!(text.matches("changed:").count(), 1, "{text}");
}

/// Whether two JSON values have the same shape and contents: the same keys, array lengths,
/// strings and booleans, and numbers equal to parsing precision (a printed `f64` reads back
/// within an ulp or so; an `f32` widens to `f64`).
fn same_json(a: &serde_json::Value, b: &serde_json::Value, at: &str) -> Result<(), String> {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let (kx, ky): (Vec<_>, Vec<_>) = (x.keys().collect(), y.keys().collect());
            if kx != ky {
                return Err(format!("{at}: fields {kx:?} against {ky:?}"));
            }
            x.iter().try_for_each(|(k, v)| same_json(v, &y[k], &format!("{at}.{k}")))
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            x.iter().zip(y).enumerate().try_for_each(|(i, (p, q))| same_json(p, q, &format!("{at}[{i}]")))
        }
        (Value::Number(x), Value::Number(y)) => {
            let (p, q) = (x.as_f64().unwrap_or(f64::NAN), y.as_f64().unwrap_or(f64::NAN));
            if p == q || (p - q).abs() <= 1e-6 * p.abs().max(q.abs()) {
                Ok(())
            } else {
                Err(format!("{at}: {p} against {q}"))
            }
        }
        _ if a == b => Ok(()),
        _ => Err(format!("{at}: {a} against {b}")),
    }
}

/// Checks that `out` is what relic writes for a `T`: it parses into the type and prints back
/// to the same JSON (so no field is unknown, missing or of another type), and `T`'s schema is
/// published as `schema/NAME`.
#[track_caller]
fn conforms<T: serde::Serialize + serde::de::DeserializeOwned>(what: &str, out: &str, schema: &str) {
    let value: T =
        serde_json::from_str(out).unwrap_or_else(|e| panic!("{what}: not a {schema} value: {e}\n{out}"));
    let again = serde_json::to_value(&value).expect("serialise");
    if let Err(e) = same_json(&json(out), &again, what) {
        panic!("{what}: the output is not exactly a {schema} value: {e}");
    }
    assert!(
        relic::json::schemas().iter().any(|(name, _)| *name == schema),
        "{what}: {schema} is not among relic::json::schemas()"
    );
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("schema").join(schema);
    assert!(path.is_file(), "{what}: {} is missing", path.display());
}

#[test]
fn every_data_printing_command_writes_json_of_its_schema() {
    use relic::json::*;
    let env = TestEnv::new();
    let demo = env.run(&["--json", "demo", "rib", "--vertices", "3000"]);
    conforms::<DemoOutput>("demo", demo.ok(), "demo.schema.json");
    let dir = env.path().join("rib");
    let run = |args: &[&str]| -> String {
        let mut all = vec!["--json"];
        all.extend_from_slice(args);
        env.run_in(&dir, &all).ok().to_string()
    };
    env.run_in(&dir, &["tag", "submitted"]).ok();
    env.run_in(&dir, &["branch", "team-b"]).ok();
    env.run_in(&dir, &["remote", "add", "origin", "/nowhere/rib.git"]).ok();
    conforms::<StatusOutput>("status", &run(&["status"]), "status.schema.json");
    conforms::<Vec<LogEntry>>("log", &run(&["log"]), "log.schema.json");
    conforms::<ShowOutput>("show", &run(&["show"]), "show.schema.json");
    conforms::<ShowOutput>("show HEAD~2", &run(&["show", "HEAD~2"]), "show.schema.json");
    let rp = run(&["rev-parse", "HEAD~1"]);
    conforms::<RevParseOutput>("rev-parse", &rp, "rev-parse.schema.json");
    assert_eq!(json(&rp)["id"].as_str().map(str::len), Some(64), "{rp}");
    let ex = run(&["export", "-o", "r.ply", "--color", "tension"]);
    conforms::<ExportOutput>("export", &ex, "export.schema.json");
    assert_eq!(json(&ex)["color"], "tension", "{ex}");
    conforms::<HashOutput>("hash", &run(&["hash", "r.ply"]), "hash.schema.json");
    conforms::<Vec<VerifyEntry>>("verify", &run(&["verify", "--all"]), "verify.schema.json");
    conforms::<FsckOutput>("fsck", &run(&["fsck"]), "fsck.schema.json");
    let branches = run(&["branch"]);
    conforms::<BranchList>("branch", &branches, "branch.schema.json");
    assert_eq!(json(&branches)["branches"].as_array().map(Vec::len), Some(2), "{branches}");
    let tags = run(&["tag"]);
    conforms::<Vec<TagEntry>>("tag", &tags, "tag.schema.json");
    assert_eq!(json(&tags)[0]["name"], "submitted", "{tags}");
    let oplog = run(&["oplog"]);
    conforms::<Vec<OplogEntry>>("oplog", &oplog, "oplog.schema.json");
    assert_eq!(json(&oplog)[0]["command"], "relic branch team-b", "{oplog}");
    conforms::<Vec<RemoteEntry>>("remote", &run(&["remote"]), "remote.schema.json");
    conforms::<BlameOutput>("blame", &run(&["blame", "-o", "b.ply"]), "blame.schema.json");
    conforms::<relic::history::diff::Diff>("diff", &run(&["diff", "HEAD~3", "HEAD"]), "diff.schema.json");
    conforms::<RigShowOutput>("rig show", &run(&["rig", "show"]), "rig-show.schema.json");
    conforms::<FragmentsOutput>("fragments", &run(&["fragments"]), "fragments.schema.json");
    conforms::<RenderOutput>(
        "render",
        &run(&["render", "-o", "r.png", "--size", "64,48"]),
        "render.schema.json",
    );
    conforms::<GcOutput>("gc", &run(&["gc"]), "gc.schema.json");
    // Steps: one entry (reconstruction, init) or a list (retrodeformation, revert).
    conforms::<LogEntry>("reflect", &run(&["reflect", "--plane", "X=0"]), "commit.schema.json");
    conforms::<Vec<LogEntry>>("revert", &run(&["revert", "HEAD"]), "log.schema.json");
    conforms::<Vec<LogEntry>>(
        "axes",
        &run(&["axes", "--anterior", "+Y", "--dorsal", "+Z"]),
        "log.schema.json",
    );
    env.copy_fixture("small/cube_binary.stl");
    conforms::<LogEntry>("init", env.run(&["--json", "init", "cube_binary.stl"]).ok(), "commit.schema.json");
}

#[test]
fn commands_without_json_refuse_the_flag() {
    let env = TestEnv::new();
    init_cube(&env);
    let before = env.run(&["oplog"]).ok().to_string();
    for args in [
        &["tag", "v1"][..],
        &["branch", "b"],
        &["switch", "main"],
        &["checkout", "HEAD"],
        &["undo"],
        &["bisect", "log"],
        &["merge", "main"],
        &["reset", "--hard", "HEAD"],
        &["remote", "add", "origin", "/nowhere"],
        &["rig", "export", "-o", "rig.json"],
    ] {
        let mut all = vec!["--json"];
        all.extend_from_slice(args);
        env.run(&all).fails(2, "writes no JSON");
    }
    assert_eq!(env.run(&["oplog"]).ok(), before, "a refused command changed the repository");
    assert!(!env.path().join("rig.json").exists());
}

#[test]
fn merge_conflicts_show_the_values_in_words() {
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["axes", "--anterior", "+X", "--dorsal", "+Z"]).ok();
    env.run(&["branch", "team-b"]).ok();
    env.run(&["pose", "seg4", "--rotate", "dorsal:12"]).ok();
    // An axis 11.3° off lateral (the anatomical frame's axes are anterior, dorsal, lateral): both the conflict and `show` say how far off.
    env.run(&["pose", "seg2", "--rotate", "0,0.2,1:10", "--space", "anatomical"]).ok();
    let show = env.run(&["show"]).ok().to_string();
    assert!(
        show.contains(
            "10.0° counterclockwise about the medial-lateral axis (seen from lateral, axis 11° off it)"
        ),
        "{show}"
    );
    env.run(&["pose", "seg1", "--translate", "1,0,0", "--space", "anatomical"]).ok();
    env.run(&["switch", "team-b"]).ok();
    env.run(&["pose", "seg2", "--rotate", "dorsal:5"]).ok();
    env.run(&["pose", "seg4", "--rotate", "lateral:8.5"]).ok();
    env.run(&["pose", "seg1", "--translate", "0,0,-0.5", "--space", "anatomical"]).ok();
    env.run(&["switch", "main"]).ok();
    let merge = env.run(&["merge", "team-b"]);
    merge.fails(1, "conflict");
    let status = env.run(&["status"]).ok().to_string();
    for text in [&merge.stdout, &status] {
        assert!(
            text.contains(
                "segment seg4: rotation base 0°, ours 12.0° about dorsal, theirs 8.5° about lateral"
            ),
            "{text}"
        );
        assert!(
            text.contains("segment seg1: location base 0 mm, ours 1.000 mm towards anterior, theirs 0.500 mm towards medial"),
            "{text}"
        );
        assert!(
            text.contains(
                "segment seg2: rotation base 0°, ours 10.0° about lateral (11° off), theirs 5.0° about dorsal"
            ),
            "{text}"
        );
    }
    let st = json(env.run(&["status", "--json"]).ok());
    assert!(st["conflicts"][0]["description"].as_str().is_some_and(|d| d.contains(" base ")), "{st:#}");
    // A zero quaternion is no rotation: refused, as `pose --quat` refuses it, the conflict kept.
    env.run(&["resolve", "seg2.rotation", "--value", "0,0,0,0"])
        .fails(2, "a rotation needs a non-zero quaternion");
    assert_eq!(json(env.run(&["status", "--json"]).ok())["conflicts"], st["conflicts"]);
}

/// The subcommands and long flags a `--help` text lists: (commands, flags).
fn help_entries(help: &str) -> (Vec<String>, Vec<String>) {
    let (mut commands, mut flags) = (Vec::new(), Vec::new());
    let mut section = "";
    for line in help.lines() {
        if !line.starts_with(' ') {
            section = line.trim_end_matches(':');
            continue;
        }
        let indent = line.len() - line.trim_start().len();
        let body = line.trim_start();
        match section {
            "Commands" if indent == 2 => {
                if let Some(name) = body.split_whitespace().next() {
                    commands.push(name.to_string());
                }
            }
            // Option lines start within the first columns; wrapped descriptions are indented further.
            "Options" | "Arguments" if indent <= 6 && body.starts_with('-') => {
                for token in body.split([' ', ',']).take_while(|t| t.starts_with('-') || t.starts_with('<')) {
                    if let Some(flag) = token.strip_prefix("--").filter(|f| !f.is_empty()) {
                        flags.push(format!("--{flag}"));
                    }
                }
            }
            _ => {}
        }
    }
    (commands, flags)
}

#[test]
fn docs_cli_lists_every_command_and_flag() {
    let env = TestEnv::new();
    let doc = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/cli.md"))
        .expect("docs/cli.md");
    let section = |path: &str| -> Option<&str> {
        let heading = format!("### `relic {path}`\n");
        let start = doc.find(&heading)? + heading.len();
        let end = doc[start..].find("\n### ").map_or(doc.len(), |e| start + e);
        Some(&doc[start..end])
    };
    let global = ["--json", "--quiet", "--help", "--version"];
    let (top, top_flags) = help_entries(env.run(&["--help"]).ok());
    assert!(top.len() > 30, "too few commands parsed from relic --help: {top:?}");
    for f in &top_flags {
        assert!(doc.contains(f.as_str()), "docs/cli.md lacks the global option {f}");
    }
    let mut missing = Vec::new();
    let mut todo: Vec<Vec<String>> = top.into_iter().map(|c| vec![c]).collect();
    let mut seen = 0;
    while let Some(path) = todo.pop() {
        let name = path.join(" ");
        seen += 1;
        let Some(text) = section(&name) else {
            missing.push(format!("relic {name}: no section"));
            continue;
        };
        if path.last().map(String::as_str) == Some("help") {
            continue;
        }
        let mut args: Vec<&str> = path.iter().map(String::as_str).collect();
        args.push("--help");
        let (subs, flags) = help_entries(env.run(&args).ok());
        for f in flags.iter().filter(|f| !global.contains(&f.as_str())) {
            if !text.contains(f.as_str()) {
                missing.push(format!("relic {name}: {f}"));
            }
        }
        for s in subs.into_iter().filter(|s| s != "help") {
            let mut p = path.clone();
            p.push(s);
            todo.push(p);
        }
    }
    assert!(seen > 45, "only {seen} commands walked");
    assert!(missing.is_empty(), "docs/cli.md is missing:\n{}", missing.join("\n"));
}

/// A straight tube along +X from x = 0 to `length`, radius `r`, a ring of 24 vertices every
/// 0.25 mm: one connected component.
fn tube(length: f32, r: f32) -> relic::mesh::Mesh {
    let (rings, around) = ((length / 0.25) as u32 + 1, 24u32);
    let mut positions = Vec::new();
    for i in 0..rings {
        for j in 0..around {
            let a = j as f32 / around as f32 * std::f32::consts::TAU;
            positions.push([i as f32 * 0.25, r * a.cos(), r * a.sin()]);
        }
    }
    let mut triangles = Vec::new();
    for i in 0..rings - 1 {
        for j in 0..around {
            let (a, b) = (i * around + j, i * around + (j + 1) % around);
            let (c, d) = (a + around, b + around);
            triangles.push([a, b, d]);
            triangles.push([a, d, c]);
        }
    }
    relic::mesh::Mesh::new(positions, triangles).expect("tube")
}

#[test]
fn weights_auto_blends_over_the_width_in_millimetres() {
    // Two segments end to end along a straight tube of radius 8 mm, the joint at x = 20.
    let mesh = tube(40.0, 8.0);
    let seg =
        |name: &str, head: [f32; 3], tail: [f32; 3], parent: Option<&str>| -> relic::rig::armature::Segment {
            serde_json::from_value(serde_json::json!({
                "name": name, "head": head, "tail": tail, "roll": 0.0,
                "parent": parent, "connect": parent.is_some(),
            }))
            .expect("segment")
        };
    let rig = relic::rig::Rig::new(
        vec![
            seg("prox", [0.0, 0.0, 0.0], [20.0, 0.0, 0.0], None),
            seg("dist", [20.0, 0.0, 0.0], [40.0, 0.0, 0.0], Some("prox")),
        ],
        relic::rig::math::I4,
        relic::rig::math::I4,
    )
    .expect("rig");
    for blend in [2.0f64, 5.0] {
        let (w, summary) = relic::rig::auto::auto_weights(&mesh, &rig, blend).expect("weights");
        let dist = w.groups.iter().find(|g| g.name == "dist").expect("dist group");
        let mut of_dist = vec![0f32; mesh.vertex_count()];
        for &(v, x) in &dist.weights {
            of_dist[v as usize] = x;
        }
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for (v, p) in mesh.positions().iter().enumerate() {
            let x = p[0];
            let expect = (0.5 + (f64::from(x) - 20.0) / blend).clamp(0.0, 1.0) as f32;
            assert!(
                (of_dist[v] - expect).abs() < 1e-5,
                "blend {blend}: x = {x}: weight {} not {expect}",
                of_dist[v]
            );
            if of_dist[v] > 0.0 && of_dist[v] < 1.0 {
                lo = lo.min(x);
                hi = hi.max(x);
            }
        }
        // The blended band is as wide as asked (the rings are 0.25 mm apart), not wider.
        let width = f64::from(hi - lo);
        assert!(width <= blend && width >= blend - 0.5, "blend {blend}: band {lo}..{hi}");
        assert!(summary.blended_vertices > 0);
    }
}

/// Runs `relic ARGS` on a terminal (a pseudo-terminal made by `script`, from util-linux);
/// returns what the terminal showed. `None` when `script` is missing (a failure under CI=true).
fn on_a_terminal(env: &TestEnv, args: &[&str]) -> Option<String> {
    let script = ["/usr/bin/script", "/bin/script"].into_iter().find(|p| std::path::Path::new(p).exists());
    let Some(script) = script else {
        assert!(std::env::var("CI").as_deref() != Ok("true"), "CI=true: `script` (util-linux) is missing");
        eprintln!("skipped: `script` is missing; install it with `apt-get install bsdutils`");
        return None;
    };
    let line = std::iter::once(env!("CARGO_BIN_EXE_relic"))
        .chain(args.iter().copied())
        .map(|a| format!("'{}'", a.replace('\'', "'\\''")))
        .collect::<Vec<_>>()
        .join(" ");
    let out = std::process::Command::new(script)
        .args(["-qec", &line, "/dev/null"])
        .current_dir(env.path())
        .env_clear()
        .env("PATH", std::env::var("PATH").unwrap_or_default())
        .env("TERM", "xterm")
        .env("RELIC_AUTHOR", AUTHOR)
        .env("RELIC_TIMESTAMP", TIME)
        .stdin(std::process::Stdio::null())
        .output()
        .expect("run script");
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stdout));
    Some(String::from_utf8_lossy(&out.stdout).into_owned())
}

#[test]
fn long_work_shows_progress_on_a_terminal_unless_quiet_or_json() {
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["pose", "seg2", "--translate", "0,1,0", "-m", "lift"]).ok();
    let Some(shown) = on_a_terminal(&env, &["diff", "HEAD~1", "HEAD"]) else { return };
    assert!(shown.contains("evaluating") && shown.contains("distances"), "{shown}");
    let shown = on_a_terminal(&env, &["export", "HEAD", "-o", "out.ply"]).expect("script");
    assert!(shown.contains("evaluating") && shown.contains("writing"), "{shown}");
    let shown = on_a_terminal(&env, &["hash", "out.ply"]).expect("script");
    assert!(shown.contains("reading") && shown.contains("hashing"), "{shown}");
    let shown = on_a_terminal(&env, &["report", "-o", "report"]).expect("script");
    assert!(shown.contains("building the report"), "{shown}");
    let shown = on_a_terminal(&env, &["animate", "-o", "rib.glb"]).expect("script");
    assert!(shown.contains("animating"), "{shown}");
    for quiet in [vec!["-q", "diff", "HEAD~1", "HEAD"], vec!["diff", "HEAD~1", "HEAD", "--json"]] {
        let shown = on_a_terminal(&env, &quiet).expect("script");
        assert!(!shown.contains("evaluating"), "{quiet:?}: {shown}");
    }
    // Not a terminal (a pipe): no bar either.
    let piped = env.run(&["diff", "HEAD~1", "HEAD"]);
    assert!(!piped.stderr.contains("evaluating"), "{}", piped.stderr);
}

/// A corrupt object met while merging or reverting is a damaged repository (exit 1, "run relic
/// fsck"), not bad input (exit 2).
#[test]
fn a_corrupt_store_under_revert_and_merge_is_exit_1() {
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["branch", "other"]).ok();
    env.run(&["pose", "seg2", "--translate", "0,1,0", "-m", "lift"]).ok();
    env.run(&["switch", "other"]).ok();
    env.run(&["pose", "seg4", "--rotate", "Z:5", "-m", "turn"]).ok();
    env.run(&["switch", "main"]).ok();
    let repo = relic::repo::Repo::discover(env.path()).expect("repo");
    let head = repo.resolve("HEAD").expect("head");
    let state =
        relic::store::read_state(repo.store(), &repo.commit(&head).expect("commit").state).expect("state");
    let path = repo.store().path_of(&state.pose.expect("a pose").0);
    drop(repo);
    std::fs::write(&path, b"not a relic object").expect("corrupt the pose");
    let revert = env.run(&["revert", "HEAD"]);
    assert_eq!(revert.code, 1, "revert: {}", revert.stderr);
    let merge = env.run(&["merge", "other"]);
    assert_eq!(merge.code, 1, "merge: {}", merge.stderr);
}

/// A conflict on a segment whose name has dots (`rig subdivide` makes `seg2.001`) resolves by its
/// full name, and the segment `seg2` does not take `seg2.001`'s conflicts with it.
#[test]
fn conflicts_on_segments_with_dots_in_their_names_resolve() {
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["rig", "subdivide", "seg2", "--parts", "2"]).ok();
    env.run(&["branch", "b"]).ok();
    env.run(&["pose", "seg2.001", "--rotate", "Z:4"]).ok();
    env.run(&["switch", "b"]).ok();
    env.run(&["pose", "seg2.001", "--rotate", "Z:7"]).ok();
    env.run(&["switch", "main"]).ok();
    env.run(&["merge", "b"]).fails(1, "conflict");
    env.run(&["resolve", "seg2", "--theirs"]).fails(2, "no open conflict");
    env.run(&["resolve", "seg2.001.rotation", "--theirs"]).ok();
    let st = json(env.run(&["status", "--json"]).ok());
    assert_eq!(st["conflicts"].as_array().map(Vec::len), Some(0), "{st:#}");
}

/// The rotation a step reports is the orthogonal factor of its motion: scaling a rotated segment
/// along its own axis rotates nothing.
#[test]
fn a_scale_step_reports_no_rotation() {
    let env = TestEnv::new();
    init_cube(&env);
    env.run(&["rig", "add", "a", "--head", "0,0,0", "--tail", "0,10,0"]).ok();
    env.run(&["weights", "auto"]).ok();
    env.run(&["pose", "a", "--rotate", "Z:30"]).ok();
    let show = env.run(&["show"]).ok().to_string();
    assert!(show.contains("rotation     30.000°"), "{show}");
    env.run(&["pose", "a", "--scale", "0.5,1,1"]).ok();
    let show = env.run(&["show"]).ok().to_string();
    assert!(!show.contains("rotation     "), "{show}");
    assert!(show.contains("scale        0.50000, 1.00000, 1.00000"), "{show}");
}

/// A negative or zero scale is refused on the command line and in a Blender pose file alike:
/// exit 2, nothing recorded.
#[test]
fn negative_and_zero_scales_are_refused() {
    let env = TestEnv::new();
    rigged(&env);
    let before = head(&env);
    for s in ["-1", "0", "1,-1,1", "0,1,1"] {
        env.run(&["pose", "seg1", "--scale", s]).fails(2, "must be positive");
    }
    let steps = crate::common::fixture("blender/rib/steps.json");
    let mut doc = json(&std::fs::read_to_string(steps).expect("steps.json"));
    let pose = doc["steps"][1]["pose"].as_object_mut().expect("a pose");
    let seg = pose.keys().next().expect("a segment").clone();
    pose[&seg]["scale"] = serde_json::json!([0.0, 1.0, 1.0]);
    std::fs::write(env.path().join("flat.json"), doc.to_string()).expect("write");
    env.run(&["pose", "import", "--format", "blender", "flat.json"]).fails(2, "zero scale");
    assert_eq!(head(&env), before, "something was recorded");
}

/// ASCII STL keywords are read in any case; a file that starts like ASCII STL but is not text
/// is refused with a word about it.
#[test]
fn upper_case_ascii_stl_reads_and_a_broken_one_says_what_it_looks_like() {
    let env = TestEnv::new();
    let text = std::fs::read_to_string(crate::common::fixture("small/cube_ascii.stl")).expect("fixture");
    std::fs::write(env.path().join("upper.stl"), text.to_ascii_uppercase()).expect("write");
    env.run(&["init", "upper.stl"]).ok();
    let show = env.run(&["show"]).ok().to_string();
    assert!(show.contains("8 vertices (8 used), 12 triangles"), "{show}");
    let mut bytes = text.to_ascii_uppercase().into_bytes();
    bytes[20] = 0;
    let other = TestEnv::new();
    std::fs::write(other.path().join("broken.stl"), bytes).expect("write");
    other.run(&["init", "broken.stl"]).fails(2, "starts like ASCII STL");
}

/// An OBJ that starts with a byte order mark keeps its first vertex; lines of an unknown kind are
/// skipped with a warning naming the first.
#[test]
fn obj_byte_order_mark_and_unknown_lines() {
    let env = TestEnv::new();
    let obj = "\u{feff}v 0 0 0\nv 1 0 0\nv 0 1 0\nvx 1 2 3\nvn 0 0 1\n# a comment\nf 1 2 3\nvx 4 5 6\n";
    std::fs::write(env.path().join("bom.obj"), obj).expect("write");
    let out = env.run(&["init", "bom.obj"]);
    out.ok();
    assert!(
        out.stderr.contains("bom.obj: 2 lines of unknown kind skipped (first: line 4 `vx`)"),
        "{}",
        out.stderr
    );
    let show = env.run(&["show"]).ok().to_string();
    assert!(show.contains("3 vertices (3 used)"), "{show}");
}

/// `bisect run --check tension>X` says what X is, in --help and in docs/cli.md.
#[test]
fn bisect_tension_check_says_what_x_is() {
    let env = TestEnv::new();
    let help = env.run(&["bisect", "run", "--help"]).ok().to_string();
    assert!(help.contains("largest edge-length ratio"), "{help}");
    let doc = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/cli.md"))
        .expect("docs/cli.md");
    assert!(doc.contains("X is the largest edge-length ratio"), "docs/cli.md");
}

/// Singular forms: one segment set, one vertex moved, one commit left behind.
#[test]
fn one_of_a_thing_is_singular() {
    let env = TestEnv::new();
    init_cube(&env);
    env.run(&["checkout", "HEAD"]).ok();
    env.run(&["reflect", "--plane", "X=0.5"]).ok();
    let out = env.run(&["switch", "main"]);
    out.ok();
    assert!(out.stderr.contains("you are leaving 1 commit behind"), "{}", out.stderr);
    assert!(out.stderr.contains("to keep it: relic branch NAME"), "{}", out.stderr);
    let faces = "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    let tet = TestEnv::new();
    let base = format!("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n{faces}");
    std::fs::write(tet.path().join("tet.obj"), base).expect("write");
    tet.run(&["init", "tet.obj"]).ok();
    let moved = format!("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1.5\n{faces}");
    std::fs::write(tet.path().join("moved.obj"), moved).expect("write");
    let out = tet.run(&["commit", "--mesh", "moved.obj", "-m", "lift the tip"]).ok().to_string();
    let show = tet.run(&["show"]).ok().to_string();
    assert!(show.contains("; 1 vertex moved, 0 added"), "{out}{show}");
}

/// Imported weights whose group names no segment are kept but move nothing: a warning names
/// the group and how many vertices it holds.
#[test]
fn weights_of_a_group_naming_no_segment_warn() {
    let env = TestEnv::new();
    let dir = crate::common::fixture("blender/rib");
    let d = |f: &str| dir.join(f).display().to_string();
    env.run(&["init", &d("base.obj")]).ok();
    env.run(&["rig", "import", "--format", "blender", &d("rig.json")]).ok();
    let out = env.run(&["weights", "import", "--format", "blender", &d("weights.json")]);
    out.ok();
    assert!(!out.stderr.contains("warning"), "{}", out.stderr);
    let mut doc = json(&std::fs::read_to_string(dir.join("weights.json")).expect("weights.json"));
    doc["groups"][0]["name"] = serde_json::json!("tail");
    let n = doc["groups"][0]["weights"].as_array().expect("weights").len();
    std::fs::write(env.path().join("renamed.json"), doc.to_string()).expect("write");
    let out = env.run(&["weights", "import", "--format", "blender", "renamed.json"]);
    out.ok();
    let want = format!("1 group names no deforming segment and moves nothing: \"tail\" ({n} vertices)");
    assert!(out.stderr.contains("warning: ") && out.stderr.contains(&want), "{}", out.stderr);
}
