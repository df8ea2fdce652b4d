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
