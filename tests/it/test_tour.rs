//! The README's tour, run command by command against the demo: every command must succeed,
//! and what the text says about it must be true.

use crate::common::TestEnv;

/// The commands of the README's "A short tour" block, without their comments.
fn tour_commands() -> Vec<String> {
    block_commands("## A short tour")
}

/// The commands of the first `sh` block after the README's `heading`, without their comments.
fn block_commands(heading: &str) -> Vec<String> {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).expect("README");
    let tour = readme.split(heading).nth(1).expect("the README has the section");
    let block = tour.split("```sh").nth(1).and_then(|b| b.split("```").next()).expect("a sh block");
    block
        .lines()
        .map(|l| l.split(" #").next().unwrap_or("").trim())
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(str::to_string)
        .collect()
}

#[test]
fn the_readme_tour_runs_on_the_demo() {
    let env = TestEnv::new();
    let commands = tour_commands();
    assert!(commands.len() >= 8, "{commands:?}");
    let mut cwd = env.path().to_path_buf();
    let mut exported_result = None;
    for cmd in &commands {
        let words: Vec<&str> = cmd.split_whitespace().collect();
        if words[0] == "cd" {
            cwd = cwd.join(words[1]);
            continue;
        }
        assert_eq!(words[0], "relic", "the tour runs only relic: {cmd}");
        let mut args: Vec<&str> = words[1..].to_vec();
        if args == ["demo"] {
            // A smaller rib than the default keeps the test quick; the steps are the same.
            args.extend(["--vertices", "6000"]);
        }
        let out = env.run_in(&cwd, &args);
        assert_eq!(out.code, 0, "`{cmd}` failed:\nstdout: {}\nstderr: {}", out.stdout, out.stderr);
        match args[0] {
            "show" if args.get(1).is_some_and(|r| r.starts_with("HEAD~")) => {
                for what in ["rotation", "distance", "tension", "result"] {
                    assert!(out.stdout.contains(what), "`{cmd}` shows no {what}:\n{}", out.stdout);
                }
            }
            "export" => exported_result = Some(out.stdout.trim().to_string()),
            "hash" => {
                let want = exported_result.as_deref().expect("export runs before hash");
                assert!(out.stdout.starts_with(want), "`{cmd}`: {} is not {want}", out.stdout);
            }
            _ => {}
        }
    }
    assert!(exported_result.is_some(), "the tour exports the result");
}

/// The retroanimation examples run on the demo as written.
#[test]
fn the_readme_retroanimation_examples_run_on_the_demo() {
    let env = TestEnv::new();
    env.run(&["demo", "--vertices", "3000"]).ok();
    let dir = env.path().join("relic-demo");
    let commands = block_commands("### The retroanimation");
    assert!(commands.len() >= 2, "{commands:?}");
    for cmd in &commands {
        let words: Vec<&str> = cmd.split_whitespace().collect();
        assert_eq!(words[0], "relic", "{cmd}");
        let out = env.run_in(&dir, &words[1..]);
        assert_eq!(out.code, 0, "`{cmd}` failed:\nstdout: {}\nstderr: {}", out.stdout, out.stderr);
    }
}

#[test]
fn tension_covers_the_descended_vertices_of_a_reconstructed_result() {
    let env = TestEnv::new();
    env.run(&["demo", "--vertices", "3000"]).ok();
    let dir = env.path().join("relic-demo");
    let show: serde_json::Value =
        serde_json::from_str(env.run_in(&dir, &["show", "--json"]).ok()).expect("json");
    let t = &show["tension"];
    let (covered, vertices) =
        (t["covered_vertices"].as_u64().expect("n"), t["vertices"].as_u64().expect("n"));
    assert_eq!(vertices, show["mesh"]["vertices"].as_u64().expect("n"));
    assert!(covered > 0 && covered < vertices, "the sculpt added vertices: {covered} of {vertices}");
    // The demo scales the rib by 0.98: every descended edge is shrunk by about 2 %.
    assert!((t["mean_ratio"].as_f64().expect("mean") - 0.98).abs() < 0.005, "{t}");
    let human = env.run_in(&dir, &["show"]).ok().to_string();
    assert!(human.contains(&format!("the map covers {covered} of {vertices} vertices")), "{human}");
    let out = env.run_in(&dir, &["export", "-o", "t.ply", "--color", "tension"]);
    out.ok();
    assert!(out.stderr.contains("are gray"), "{}", out.stderr);
    let ply = std::fs::read(dir.join("t.ply")).expect("ply");
    assert!(ply.windows(14).any(|w| w == b"property uchar"), "the PLY has colours");
}

#[test]
fn stl_export_warns_when_coincident_vertices_would_weld() {
    let env = TestEnv::new();
    env.run(&["demo", "--vertices", "3000"]).ok();
    let dir = env.path().join("relic-demo");
    let out = env.run_in(&dir, &["export", "-o", "r.stl"]);
    out.ok();
    assert!(out.stderr.contains("weld in STL"), "{}", out.stderr);
    let back: serde_json::Value =
        serde_json::from_str(env.run_in(&dir, &["hash", "r.stl", "--json"]).ok()).expect("json");
    let n = back["vertices"].as_u64().expect("n");
    assert!(out.stderr.contains(&format!("reads back as {n} vertices instead of")), "{n}: {}", out.stderr);
    // PLY keeps them apart, so it says nothing.
    let ply = env.run_in(&dir, &["export", "-o", "r.ply"]);
    ply.ok();
    assert!(!ply.stderr.contains("weld"), "{}", ply.stderr);
}
