//! Transactions, names and crash safety: hostile ref names never reach outside their namespace,
//! a refused command changes nothing inside or outside `.relic/`.

use crate::common::{TestEnv, fixture};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Every file below `root` (path → bytes) and every folder (path → None).
fn snapshot(root: &Path) -> BTreeMap<PathBuf, Option<Vec<u8>>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                out.insert(p.clone(), None);
                stack.push(p);
            } else {
                out.insert(p.clone(), Some(std::fs::read(&p).expect("read")));
            }
        }
    }
    out
}

#[track_caller]
fn assert_same(before: &BTreeMap<PathBuf, Option<Vec<u8>>>, after: &BTreeMap<PathBuf, Option<Vec<u8>>>) {
    let gone: Vec<_> = before.keys().filter(|k| !after.contains_key(*k)).collect();
    let new: Vec<_> = after.keys().filter(|k| !before.contains_key(*k)).collect();
    let changed: Vec<_> =
        before.iter().filter(|(k, v)| after.get(*k).is_some_and(|a| a != *v)).map(|(k, _)| k).collect();
    assert!(
        gone.is_empty() && new.is_empty() && changed.is_empty(),
        "gone {gone:?}, new {new:?}, changed {changed:?}"
    );
}

/// A repository in `ROOT/repo` with a commit, a tag `v1` and a canary at `ROOT/a/b/c/victim`.
fn setup(env: &TestEnv) -> PathBuf {
    let repo = env.path().join("repo");
    std::fs::create_dir_all(&repo).expect("mkdir");
    std::fs::create_dir_all(env.path().join("a/b/c")).expect("mkdir");
    std::fs::write(env.path().join("a/b/c/victim"), "canary\n").expect("canary");
    let cube = fixture("small/cube_binary.stl").display().to_string();
    env.run_in(&repo, &["init", &cube]).ok();
    env.run_in(&repo, &["tag", "v1"]).ok();
    repo
}

/// Runs a command that must be refused with exit 2 and `needle`, changing no file anywhere.
#[track_caller]
fn refused(env: &TestEnv, repo: &Path, args: &[&str], needle: &str) {
    let before = snapshot(env.path());
    env.run_in(repo, args).fails(2, needle);
    assert_same(&before, &snapshot(env.path()));
}

#[test]
fn ref_names_never_leave_their_namespace() {
    let env = TestEnv::new();
    let repo = setup(&env);
    refused(
        &env,
        &repo,
        &["branch", "-d", "../../../../a/b/c/victim"],
        "\"../../../../a/b/c/victim\" is not a valid branch name: it contains '..'",
    );
    assert!(env.path().join("a/b/c/victim").is_file());
    refused(&env, &repo, &["switch", "../../../../x"], "\"../../../../x\" is not a valid branch name");
    // The commit after the refused switch lands on main, and nothing appears outside.
    env.run_in(&repo, &["smooth", "--iterations", "1", "-m", "s"]).ok();
    assert!(!env.path().join("x").exists());
    assert_eq!(
        env.run_in(&repo, &["rev-parse", "main"]).ok(),
        env.run_in(&repo, &["rev-parse", "HEAD"]).ok()
    );
    refused(&env, &repo, &["branch", "-d", "../../HEAD"], "\"../../HEAD\" is not a valid branch name");
    refused(&env, &repo, &["switch", "../tags/v1"], "\"../tags/v1\" is not a valid branch name");
    refused(&env, &repo, &["switch", "../../oplog"], "\"../../oplog\" is not a valid branch name");
    refused(&env, &repo, &["tag", "-d", "../heads/main"], "\"../heads/main\" is not a valid tag name");
    refused(&env, &repo, &["branch", "x.lock"], "ends with '.lock'");
    refused(&env, &repo, &["branch", "-x"], "");
    refused(&env, &repo, &["tag", "a b"], "is not a valid tag name");
    refused(&env, &repo, &["remote", "add", "a/b", "url"], "\"a/b\" is not a valid remote name");
    refused(&env, &repo, &["push", "../x"], "\"../x\" is not a valid remote name");
    env.run_in(&repo, &["fsck"]).ok();
}

#[test]
fn clone_into_a_repository_refuses_and_keeps_it() {
    let env = TestEnv::new();
    let repo = setup(&env);
    refused(&env, env.path(), &["clone", "/nonexistent/x.git", "repo"], "already holds a relic repository");
    refused(&env, &repo, &["clone", "/nonexistent/x.git", "."], "already holds a relic repository");
    env.run_in(&repo, &["fsck"]).ok();
}

#[test]
fn a_malformed_remotes_file_is_an_error_not_no_remotes() {
    let env = TestEnv::new();
    let repo = setup(&env);
    std::fs::write(repo.join(".relic/remotes.json"), "{ \"origin\": ").expect("write");
    let before = snapshot(env.path());
    env.run_in(&repo, &["remote"]).fails(1, "remotes.json is not a JSON map of remote names to URLs");
    env.run_in(&repo, &["remote", "add", "x", "/y"]).fails(1, "remotes.json is not a JSON map");
    env.run_in(&repo, &["fetch"]).fails(1, "remotes.json is not a JSON map");
    assert_same(&before, &snapshot(env.path()));
}

/// The rib oracle case, rigged and weighted, in `env`'s folder.
fn rigged(env: &TestEnv) {
    let dir = fixture("blender/rib");
    let d = |f: &str| dir.join(f).display().to_string();
    env.run(&["init", &d("base.obj")]).ok();
    env.run(&["rig", "import", "--format", "blender", &d("rig.json")]).ok();
    env.run(&["weights", "import", "--format", "blender", &d("weights.json")]).ok();
}

#[test]
fn a_waiting_merge_cannot_be_carried_to_another_branch() {
    let env = TestEnv::new();
    rigged(&env);
    env.run(&["branch", "team-b"]).ok();
    env.run(&["pose", "seg4", "--rotate", "Z:10"]).ok();
    env.run(&["switch", "team-b"]).ok();
    env.run(&["pose", "seg4", "--rotate", "Z:12"]).ok();
    env.run(&["switch", "main"]).ok();
    env.run(&["merge", "team-b"]).fails(1, "conflict(s) to resolve");
    let before = snapshot(env.path());
    for args in [
        &["switch", "team-b"][..],
        &["checkout", "HEAD~1"],
        &["checkout", "team-b"],
        &["undo"],
        &["reset", "--hard", "HEAD~1"],
        &["bisect", "start", "HEAD", "HEAD~1"],
    ] {
        env.run(args).fails(2, "a merge is in progress");
    }
    assert_same(&before, &snapshot(env.path()));
    // The merge finishes where it began, in one operation that also ends the merge state.
    env.run(&["resolve", "seg4.rotation", "--theirs"]).ok();
    assert!(!env.path().join(".relic/MERGE").exists());
    let log = env.run(&["oplog"]).ok().to_string();
    assert!(log.contains("relic resolve seg4.rotation --theirs"), "{log}");
    env.run(&["undo"]).ok();
    env.run(&["fsck"]).ok();
}

#[test]
fn undo_passes_over_a_bisection() {
    let env = TestEnv::new();
    rigged(&env);
    for k in 0..4 {
        env.run(&["pose", "seg5", "--rotate", "Z:0.5", "-m", &format!("step {k}")]).ok();
    }
    let tip = env.run(&["rev-parse", "HEAD"]).ok().trim().to_string();
    env.run(&["bisect", "start", "HEAD", "HEAD~4"]).ok();
    env.run(&["undo"]).fails(2, "a bisection is in progress");
    env.run(&["switch", "main"]).fails(2, "a bisection is in progress");
    env.run(&["bisect", "good"]).ok();
    env.run(&["bisect", "reset"]).ok();
    assert_eq!(env.run(&["rev-parse", "HEAD"]).ok().trim(), tip);
    // The undo takes back the last step, not a bisection move: HEAD stays on main.
    env.run(&["undo"]).ok();
    let st: serde_json::Value = serde_json::from_str(env.run(&["status", "--json"]).ok()).expect("json");
    assert_eq!(st["branch"], "main");
    assert_eq!(env.run(&["rev-parse", "HEAD"]).ok().trim(), env.run(&["rev-parse", "main"]).ok().trim());
    assert_ne!(env.run(&["rev-parse", "HEAD"]).ok().trim(), tip);
    env.run(&["fsck"]).ok();
}
