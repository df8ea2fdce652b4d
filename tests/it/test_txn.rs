//! Transactions, names and crash safety: hostile ref names never reach outside their namespace,
//! a refused command changes nothing inside or outside `.relic/`.

use crate::common::{TestEnv, fixture, names_in};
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

/// No output flag writes into a `.relic` folder, named directly or through a symbolic link; an
/// output that is a folder, or in a folder that does not exist, is named (exit 2).
#[test]
fn output_files_never_land_in_the_store() {
    let env = TestEnv::new();
    let repo = setup(&env);
    std::fs::create_dir(repo.join("out")).expect("dir");
    #[cfg(unix)]
    std::os::unix::fs::symlink(".relic", repo.join("store")).expect("symlink");
    let inside = "is inside a .relic folder";
    for args in [
        &["export", "-o", ".relic/HEAD.ply"][..],
        &["export", "-o", ".relic/objects/x.stl"],
        &["blame", "-o", ".relic/oplog.ply"],
        &["render", "-o", ".relic/x.png"],
        &["report", "-o", ".relic/report"],
        &["animate", "-o", ".relic/a.glb"],
        &["rig", "export", "-o", ".relic/HEAD"],
        &["blender", "addon", "-o", ".relic/oplog"],
        &["blender", "export", "-o", ".relic/bx"],
        &["diff", "v1", "HEAD", "--heatmap", ".relic/h.ply"],
        &["demo", ".relic/d"],
    ] {
        refused(&env, &repo, args, inside);
    }
    #[cfg(unix)]
    refused(&env, &repo, &["export", "-o", "store/x.ply"], inside);
    std::fs::create_dir(repo.join("out.ply")).expect("dir");
    refused(&env, &repo, &["export", "-o", "out.ply"], "is a folder");
    refused(&env, &repo, &["blame", "-o", "nodir/x.ply"], "its folder does not exist");
    refused(&env, &repo, &["render", "-o", "out"], "is a folder");
    // An output folder relic makes: one level, in a folder that exists, and never over a file.
    let missing = "the folder it would be made in does not exist";
    refused(&env, &repo, &["report", "-o", "nodir/r"], missing);
    refused(&env, &repo, &["animate", "-o", "a.glb", "--frames", "nodir/f"], missing);
    refused(&env, &repo, &["blender", "export", "-o", "nodir/b"], missing);
    refused(&env, &repo, &["demo", "nodir/d"], missing);
    std::fs::write(repo.join("afile"), b"x").expect("file");
    refused(&env, &repo, &["report", "-o", "afile"], "not a folder");
    refused(&env, &repo, &["report", "-o", "afile/r"], missing);
    assert!(!repo.join("nodir").exists());
    env.run_in(&repo, &["fsck"]).ok();
}

/// `a` and `a/b` cannot both be refs (a ref's file cannot be a folder of refs): the second is
/// refused before anything is written, so no operation is left half done.
#[test]
fn a_ref_and_a_folder_of_refs_of_one_name_are_refused() {
    let env = TestEnv::new();
    let repo = setup(&env);
    env.run_in(&repo, &["branch", "a/b"]).ok();
    refused(&env, &repo, &["branch", "a"], "cannot create refs/heads/a: refs/heads/a/b exists");
    env.run_in(&repo, &["tag", "t"]).ok();
    refused(&env, &repo, &["tag", "t/v1"], "cannot create refs/tags/t/v1: refs/tags/t exists");
    refused(&env, &repo, &["branch", "a/b/c"], "refs/heads/a/b exists");
    env.run_in(&repo, &["status"]).ok();
    env.run_in(&repo, &["fsck"]).ok();
    // Once a/b is gone, a is a name again.
    env.run_in(&repo, &["branch", "-d", "a/b"]).ok();
    env.run_in(&repo, &["branch", "a"]).ok();
    env.run_in(&repo, &["log", "a"]).ok();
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

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("read dir") {
        let e = e.expect("entry");
        let dst = to.join(e.file_name());
        if e.file_type().expect("type").is_dir() {
            copy_dir(&e.path(), &dst);
        } else {
            std::fs::copy(e.path(), &dst).expect("copy");
        }
    }
}

/// The operation-log head and every ref, as files.
fn ref_table(repo: &Path) -> BTreeMap<PathBuf, Option<Vec<u8>>> {
    let dot = repo.join(".relic");
    let mut t = snapshot(&dot.join("refs"));
    t.retain(|_, v| v.is_some());
    for f in ["HEAD", "oplog"] {
        t.insert(dot.join(f), std::fs::read(dot.join(f)).ok());
    }
    t.into_iter().map(|(k, v)| (k.strip_prefix(repo).expect("inside").to_path_buf(), v)).collect()
}

fn git(args: &[&str]) {
    let out = std::process::Command::new("git").args(args).output().expect("git");
    assert!(out.status.success(), "git {args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

/// A clone aborted at any of its write points leaves no `.relic` in its folder, so the clone
/// can simply be run again; the folder it was filling is removed then, its process being gone.
/// Nor does a clone go into a `.relic` folder.
#[test]
fn a_clone_killed_at_any_point_leaves_no_repository_behind() {
    let env = TestEnv::new();
    let base = sweep_base(&env);
    let bare = base.join("remote.git");
    let url = bare.to_str().expect("p");
    let target = env.path().join("reviewer");
    let mut aborted = 0;
    for point in ["lock", "fetch", "object", "map", "entry", "journal", "ref", "state", "oplog", "done"] {
        for k in [1, 3] {
            let spec = format!("{point}:{k}");
            let out = env.run_with(env.path(), &["clone", url, "reviewer"], &[("RELIC_FAILPOINT", &spec)]);
            if out.code == 0 {
                std::fs::remove_dir_all(&target).expect("rm");
                continue;
            }
            assert_eq!(out.code, -1, "clone with {spec}: expected an abort:\n{}", out.stderr);
            aborted += 1;
            assert!(!target.join(".relic").exists(), "clone with {spec} left a .relic");
            env.run(&["clone", url, "reviewer"]).ok();
            let left: Vec<String> = std::fs::read_dir(&target)
                .expect("dir")
                .flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(".relic."))
                .collect();
            assert!(left.is_empty(), "after {spec}: {left:?} left");
            env.run_in(&target, &["verify", "--all"]).ok();
            std::fs::remove_dir_all(&target).expect("rm");
        }
    }
    assert!(aborted >= 8, "only {aborted} clones aborted");
    let repo = base.join("repo");
    refused(&env, &repo, &["clone", url, ".relic/objects/zz"], "is inside a .relic folder");
    let cube = fixture("small/cube_binary.stl").display().to_string();
    refused(&env, &repo, &["-C", ".relic/objects", "init", &cube], "is inside a .relic folder");
}

/// A demo aborted at any of its write points leaves no `.relic` and none of the files it
/// writes beside it (a `rib.stl` or `truth.json` of a demo that never finished): only its
/// staged folder, which the next demo into that folder removes as it runs again, as an init
/// there does.
#[test]
fn a_demo_killed_at_any_point_leaves_no_repository_and_no_files_behind() {
    let env = TestEnv::new();
    let target = env.path().join("demo");
    let demo = ["demo", "demo", "--vertices", "500"];
    for spec in ["object:1", "ref:1", "journal:4", "entry:3", "oplog:6", "done:11", "done:12"] {
        let out = env.run_with(env.path(), &demo, &[("RELIC_FAILPOINT", spec)]);
        assert_eq!(out.code, -1, "demo with {spec}: expected an abort:\n{}", out.stderr);
        let left = names_in(&target);
        assert!(
            left.len() == 1 && left[0].starts_with(".relic.demo-"),
            "demo with {spec} left {left:?}, not only its staged folder"
        );
        env.run(&demo).ok();
        let after = names_in(&target);
        assert!(!after.iter().any(|n| n.starts_with(".relic.")), "after {spec}: {after:?} left");
        for f in [".relic", "rib.stl", "rib_truth.ply", "truth.json", "rig.json", "sculpted.ply"] {
            assert!(after.iter().any(|n| n == f), "after {spec}: {f} missing from {after:?}");
        }
        env.run_in(&target, &["fsck"]).ok();
        std::fs::remove_dir_all(&target).expect("rm");
    }
    // An init into the folder removes what an aborted demo left too.
    let out = env.run_with(env.path(), &demo, &[("RELIC_FAILPOINT", "done:2")]);
    assert_eq!(out.code, -1, "{}", out.stderr);
    let cube = fixture("small/cube_binary.stl").display().to_string();
    env.run_in(&target, &["init", &cube]).ok();
    assert_eq!(names_in(&target), [".relic"]);
    // A file it would write that is a folder there is refused before anything is written.
    let blocked = env.path().join("blocked");
    std::fs::create_dir_all(blocked.join("truth.json/x")).expect("mkdir");
    env.run(&["demo", "blocked", "--vertices", "500"]).fails(2, "truth.json");
    assert_eq!(names_in(&blocked), ["truth.json"]);
}

/// `ROOT/base/repo`: the rib rigged and weighted, a branch `team-b` one pose step ahead, a pose
/// step that was undone and a tag after it (garbage for `gc --keep-ops 1`), and `ROOT/base/remote.git`
/// holding main and a branch `elsewhere` another clone pushed.
fn sweep_base(env: &TestEnv) -> PathBuf {
    let base = env.path().join("base");
    let repo = base.join("repo");
    std::fs::create_dir_all(&repo).expect("mkdir");
    let dir = fixture("blender/rib");
    let d = |f: &str| dir.join(f).display().to_string();
    env.run_in(&repo, &["init", &d("base.obj")]).ok();
    env.run_in(&repo, &["rig", "import", "--format", "blender", &d("rig.json")]).ok();
    env.run_in(&repo, &["weights", "import", "--format", "blender", &d("weights.json")]).ok();
    env.run_in(&repo, &["branch", "team-b"]).ok();
    env.run_in(&repo, &["switch", "team-b"]).ok();
    env.run_in(&repo, &["pose", "seg4", "--rotate", "Z:3", "-m", "b"]).ok();
    env.run_in(&repo, &["switch", "main"]).ok();
    env.run_in(&repo, &["pose", "seg6", "--rotate", "Z:4", "-m", "undone"]).ok();
    env.run_in(&repo, &["undo"]).ok();
    env.run_in(&repo, &["tag", "t"]).ok();
    let bare = base.join("remote.git");
    git(&["init", "-q", "--bare", bare.to_str().expect("p")]);
    env.run_in(&repo, &["remote", "add", "origin", bare.to_str().expect("p")]).ok();
    env.run_in(&repo, &["push"]).ok();
    // A branch another clone pushed, for fetch to bring: the push above moved origin/main
    // itself, so fetching main alone would change nothing.
    let other = env.path().join("other");
    env.run(&["clone", bare.to_str().expect("p"), other.to_str().expect("p")]).ok();
    env.run_in(&other, &["branch", "elsewhere"]).ok();
    env.run_in(&other, &["switch", "elsewhere"]).ok();
    env.run_in(&other, &["pose", "seg5", "--rotate", "Z:2", "-m", "from another clone"]).ok();
    env.run_in(&other, &["push", "origin", "elsewhere"]).ok();
    env.run_in(&repo, &["pose", "seg2", "--translate", "0,0.5,0", "-m", "to push"]).ok();
    env.run_in(&repo, &["fsck"]).ok();
    base
}

/// A copy of the base in `ROOT/NAME`, its remote pointing at its own copy of the bare repository.
fn trial_copy(env: &TestEnv, base: &Path, name: &str) -> PathBuf {
    let t = env.path().join(name);
    let _ = std::fs::remove_dir_all(&t);
    copy_dir(base, &t);
    let remotes = serde_json::json!({ "origin": t.join("remote.git").display().to_string() });
    std::fs::write(t.join("repo/.relic/remotes.json"), remotes.to_string()).expect("remotes");
    t.join("repo")
}

/// After an interrupted command: the next command finishes or forgets it, fsck is clean, the
/// refs and the log are those before or after the command, and undo works.
#[track_caller]
fn check_recovered(
    env: &TestEnv,
    repo: &Path,
    old: &BTreeMap<PathBuf, Option<Vec<u8>>>,
    new: &BTreeMap<PathBuf, Option<Vec<u8>>>,
    what: &str,
) -> bool {
    env.run_in(repo, &["status"]).ok();
    let fsck = env.run_in(repo, &["fsck"]);
    assert_eq!(fsck.code, 0, "{what}: fsck after the crash:\n{}{}", fsck.stdout, fsck.stderr);
    let now = ref_table(repo);
    let at_new = &now == new;
    assert!(at_new || &now == old, "{what}: the refs are neither the old nor the new operation:\n{now:?}");
    if at_new && old != new {
        let undo = env.run_in(repo, &["undo"]);
        if what.starts_with("[\"push\"]") || what.starts_with("[\"fetch\"]") {
            // They only moved remote-tracking branches, which undo does not take back.
            undo.fails(2, "only recorded what a remote holds");
        } else {
            undo.ok();
        }
        env.run_in(repo, &["fsck"]).ok();
    }
    at_new
}

/// Every failpoint of every command: the process aborts at the k-th hit of each write point, for
/// every k the command reaches.
#[test]
fn every_failpoint_of_every_command_leaves_the_old_or_the_new_operation() {
    let env = TestEnv::new();
    let base = sweep_base(&env);
    let dir = fixture("blender/rib");
    let steps = dir.join("steps.json").display().to_string();
    let commands: Vec<Vec<&str>> = vec![
        vec!["pose", "seg3", "--translate", "0.1,0,0", "-m", "commit"],
        vec!["pose", "import", "--format", "blender", &steps],
        vec!["merge", "team-b"],
        vec!["branch", "x"],
        vec!["push"],
        vec!["fetch"],
        vec!["gc", "--keep-ops", "1"],
    ];
    let (mut trials, mut at_new) = (0, 0);
    let mut reached = std::collections::BTreeSet::new();
    for cmd in &commands {
        let reference = trial_copy(&env, &base, "reference");
        let old = ref_table(&reference);
        env.run_in(&reference, cmd).ok();
        let new = ref_table(&reference);
        for point in relic::txn::FAILPOINTS {
            // Every hit up to 4, then every half again as far (1, 2, 3, 4, 6, 9, 13, …).
            let mut k = 1;
            while k < 500 {
                let repo = trial_copy(&env, &base, "trial");
                let spec = format!("{point}:{k}");
                let out = env.run_with(&repo, cmd, &[("RELIC_FAILPOINT", &spec)]);
                if out.code == 0 {
                    assert_eq!(ref_table(&repo), new, "{cmd:?} with {spec} did not abort and differs");
                    break;
                }
                assert_eq!(out.code, -1, "{cmd:?} with {spec}: expected an abort:\n{}", out.stderr);
                trials += 1;
                reached.insert((cmd[0], *point));
                at_new +=
                    usize::from(check_recovered(&env, &repo, &old, &new, &format!("{cmd:?} at {spec}")));
                if cmd[0] == "push" || cmd[0] == "fetch" {
                    // The interrupted exchange is simply run again.
                    env.run_in(&repo, cmd).ok();
                    let fsck = env.run_in(&repo, &["fsck"]);
                    assert_eq!(fsck.code, 0, "{cmd:?} again after {spec}:\n{}", fsck.stdout);
                }
                k = if k < 4 { k + 1 } else { k * 3 / 2 };
            }
        }
    }
    eprintln!("failpoint sweep: {trials} aborted runs, {at_new} recovered at the new operation, 0 failures");
    assert!(trials >= 50, "only {trials} failpoints reached");
    // The exchanges stop at their own write points, in the library, not only at the store's.
    for want in [
        ("push", "map"),
        ("push", "push"),
        ("fetch", "fetch"),
        ("fetch", "object"),
        ("fetch", "map"),
        ("fetch", "journal"),
        ("fetch", "ref"),
        ("pose", "object"),
        ("pose", "journal"),
        ("merge", "journal"),
        ("gc", "gc"),
    ] {
        assert!(reached.contains(&want), "{want:?} never aborted: {reached:?}");
    }
}

fn lcg(seed: &mut u64) -> u64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    *seed >> 33
}

/// Kills a commit with SIGKILL after a pseudo-random delay, `n` times.
fn kill_trials(n: usize) {
    let env = TestEnv::new();
    let base = sweep_base(&env);
    let reference = trial_copy(&env, &base, "reference");
    let old = ref_table(&reference);
    let cmd = ["pose", "seg3", "--translate", "0.1,0,0", "-m", "commit"];
    let start = std::time::Instant::now();
    env.run_in(&reference, &cmd).ok();
    let full = start.elapsed().as_micros() as u64;
    let new = ref_table(&reference);
    let mut seed = 42;
    let (mut killed, mut at_new) = (0, 0);
    for trial in 0..n {
        let repo = trial_copy(&env, &base, "trial");
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_relic"))
            .args(cmd)
            .current_dir(&repo)
            .env_clear()
            .env("PATH", std::env::var("PATH").unwrap_or_default())
            .env("HOME", env.path())
            .env("RELIC_AUTHOR", crate::common::AUTHOR)
            .env("RELIC_TIMESTAMP", crate::common::TIME)
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("spawn");
        std::thread::sleep(std::time::Duration::from_micros(lcg(&mut seed) % (full + 1)));
        let _ = child.kill();
        let status = child.wait().expect("wait");
        killed += usize::from(status.code().is_none());
        at_new += usize::from(check_recovered(&env, &repo, &old, &new, &format!("kill trial {trial}")));
    }
    eprintln!("kill -9: {n} trials, {killed} killed mid-command, {at_new} at the new operation, 0 failures");
}

#[test]
fn kill_9_leaves_the_old_or_the_new_operation() {
    kill_trials(12);
}

/// The long run: `cargo test --test it kill_9_many -- --ignored` (RELIC_KILL_TRIALS, default 200).
#[test]
#[ignore]
fn kill_9_many() {
    kill_trials(std::env::var("RELIC_KILL_TRIALS").ok().and_then(|n| n.parse().ok()).unwrap_or(200));
}

#[test]
fn two_writers_lose_no_commit() {
    let env = TestEnv::new();
    let cube = fixture("small/cube_binary.stl").display().to_string();
    env.run(&["init", &cube]).ok();
    let n = 100;
    let start = std::time::Instant::now();
    let failed: usize = std::thread::scope(|s| {
        let writers: Vec<_> = ["a", "b"]
            .into_iter()
            .map(|w| {
                let env = &env;
                s.spawn(move || {
                    (0..n)
                        .filter(|k| {
                            let out = env.run(&["tag", &format!("{w}{k}")]);
                            let tagged = out.code == 0;
                            let commit = env.run(&["smooth", "--iterations", "1", "-m", &format!("{w} {k}")]);
                            !(tagged && commit.code == 0)
                        })
                        .count()
                })
            })
            .collect();
        writers.into_iter().map(|h| h.join().expect("writer")).sum()
    });
    let secs = start.elapsed().as_secs_f64();
    assert_eq!(failed, 0, "failed commands");
    let log: serde_json::Value = serde_json::from_str(env.run(&["log", "--json"]).ok()).expect("json");
    let messages: Vec<&str> =
        log.as_array().expect("log").iter().filter_map(|c| c["message"].as_str()).collect();
    for w in ["a", "b"] {
        for k in 0..n {
            assert!(messages.contains(&format!("{w} {k}").as_str()), "commit {w} {k} lost");
            env.run(&["rev-parse", &format!("{w}{k}")]).ok();
        }
    }
    assert_eq!(messages.len(), 2 * n + 1);
    env.run(&["fsck"]).ok();
    eprintln!(
        "two writers: {} commits and {} tags in {secs:.1} s ({:.1} commits/s, busy machine)",
        2 * n,
        2 * n,
        2.0 * n as f64 / secs
    );
}

#[test]
fn fsck_reports_every_damage_and_repair_removes_the_garbage() {
    let env = TestEnv::new();
    let repo = setup(&env);
    env.run_in(&repo, &["smooth", "--iterations", "1", "-m", "s"]).ok();
    let dot = repo.join(".relic");
    let first = env.run_in(&repo, &["rev-parse", "HEAD~1"]).ok().trim().to_string();
    let state = {
        let show: serde_json::Value =
            serde_json::from_str(env.run_in(&repo, &["show", "--json"]).ok()).expect("j");
        show["state"].as_str().expect("state id").to_string()
    };
    std::fs::write(dot.join("refs/heads/truncated"), &first[..20]).expect("w");
    std::fs::create_dir_all(dot.join("refs/other")).expect("mkdir");
    std::fs::write(dot.join("refs/other/x"), format!("{first}\n")).expect("w");
    std::fs::write(dot.join("refs/heads/state"), format!("{state}\n")).expect("w");
    std::fs::write(dot.join("refs/tags/moved"), format!("{first}\n")).expect("w");
    std::fs::write(dot.join("lock"), r#"{"pid":4000000000,"host":"x","start":"","since":0}"#).expect("w");
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    std::fs::write(
        dot.join("lock"),
        format!(r#"{{"pid":4000000000,"host":{:?},"start":"","since":0}}"#, host.trim()),
    )
    .expect("w");
    // log and verify go on, naming the bad ref.
    env.run_in(&repo, &["log"]).ok();
    let verify = env.run_in(&repo, &["verify", "--all"]);
    verify.ok();
    assert!(verify.stderr.contains("truncated"), "{}", verify.stderr);
    // fsck lists each problem and exits 1.
    std::fs::write(
        dot.join("lock"),
        format!(r#"{{"pid":4000000000,"host":{:?},"start":"","since":0}}"#, host.trim()),
    )
    .expect("w");
    std::fs::write(dot.join("objects/tmp/abcd-4000000000-1"), b"x").expect("w");
    std::fs::write(dot.join(".HEAD.tmp-4000000000-7"), b"x").expect("w");
    std::fs::create_dir_all(repo.join(".relic.init-4000000000-3/refs")).expect("mkdir");
    std::fs::create_dir_all(repo.join(".relic.demo-4000000000-4/beside")).expect("mkdir");
    let out = env.run_in(&repo, &["fsck"]);
    assert_eq!(out.code, 1, "{}{}", out.stdout, out.stderr);
    for needle in [
        "refs/heads/truncated",
        "refs/other/x is not a valid ref",
        "refs/heads/state points at a state, not a commit",
        "refs/tags/moved is",
        "the operation log says absent",
        "is a stale lock",
        "abcd-4000000000-1 is a leftover temporary file",
        ".HEAD.tmp-4000000000-7 is a leftover temporary file",
        ".relic.init-4000000000-3 is the leftover folder of an interrupted relic init",
        ".relic.demo-4000000000-4 is the leftover folder of an interrupted relic demo",
    ] {
        assert!(out.stdout.contains(needle), "fsck lacks {needle:?}:\n{}", out.stdout);
    }
    // --repair removes the garbage, and only the garbage.
    env.run_in(&repo, &["fsck", "--repair"]).fails(1, "problem(s)");
    assert!(!dot.join("lock").exists() && !dot.join("objects/tmp/abcd-4000000000-1").exists());
    assert!(!repo.join(".relic.init-4000000000-3").exists() && !dot.join(".HEAD.tmp-4000000000-7").exists());
    assert!(!repo.join(".relic.demo-4000000000-4").exists());
    assert!(dot.join("refs/heads/truncated").exists() && dot.join("refs/other/x").exists());
    for f in ["refs/heads/truncated", "refs/other/x", "refs/heads/state", "refs/tags/moved"] {
        std::fs::remove_file(dot.join(f)).expect("rm");
    }
    std::fs::remove_dir(dot.join("refs/other")).expect("rm");
    env.run_in(&repo, &["fsck"]).ok();
}

/// A command killed while it took the lock (its owner record written, not yet linked into
/// place) or while it broke a stale one (the old lock set aside) holds no lock, so no stale lock
/// leads to what it left: the next command, reader or writer, removes it all the same, and
/// keeps the files of a process that is alive.
#[test]
fn what_a_command_killed_while_taking_the_lock_left_is_removed_by_the_next() {
    let env = TestEnv::new();
    let repo = setup(&env);
    let dot = repo.join(".relic");
    let live = dot.join(format!(".lock.tmp-{}-5", std::process::id()));
    for (i, cmd) in [&["status"][..], &["branch", "after-kill"][..]].iter().enumerate() {
        let left =
            [dot.join(format!(".lock.tmp-4000000000-{i}")), dot.join(format!("lock.stale-4000000000-{i}"))];
        for f in left.iter().chain([&live]) {
            std::fs::write(f, br#"{"pid":4000000000}"#).expect("w");
        }
        let out = env.run_in(&repo, &["fsck"]);
        assert_eq!(out.code, 1, "fsck should report what a killed command left:\n{}", out.stdout);
        env.run_in(&repo, cmd).ok();
        for f in &left {
            assert!(!f.exists(), "{cmd:?} left {}", f.display());
        }
        assert!(live.exists(), "{cmd:?} removed the record of a live process");
        env.run_in(&repo, &["fsck"]).ok();
    }
}

#[test]
fn gc_removes_what_nothing_reaches_and_keeps_undo_working() {
    let env = TestEnv::new();
    let repo = setup(&env);
    // An interrupted commit leaves objects nothing names.
    let out = env.run_with(
        &repo,
        &["smooth", "--iterations", "1", "-m", "lost"],
        &[("RELIC_FAILPOINT", "entry:1")],
    );
    assert_eq!(out.code, -1, "{}", out.stderr);
    env.run_in(&repo, &["status"]).ok();
    let fsck = env.run_in(&repo, &["fsck"]).ok().to_string();
    assert!(fsck.contains("unreachable object(s)"), "{fsck}");
    for k in 0..3 {
        env.run_in(&repo, &["smooth", "--iterations", "1", "-m", &format!("s{k}")]).ok();
    }
    let gc = env.run_in(&repo, &["gc"]).ok().to_string();
    assert!(!gc.starts_with("removed 0 "), "{gc}");
    let fsck = env.run_in(&repo, &["fsck"]).ok().to_string();
    assert!(!fsck.contains("unreachable"), "{fsck}");
    assert!(env.run_in(&repo, &["gc"]).ok().starts_with("removed 0 "));
    // Keeping one operation: the log is cut, undo takes back the newest step only.
    env.run_in(&repo, &["undo"]).ok();
    env.run_in(&repo, &["tag", "after"]).ok();
    let gc = env.run_in(&repo, &["gc", "--keep-ops", "1"]).ok().to_string();
    assert!(!gc.starts_with("removed 0 "), "the undone step's objects go: {gc}");
    env.run_in(&repo, &["fsck"]).ok();
    env.run_in(&repo, &["verify", "--all"]).ok();
    env.run_in(&repo, &["undo"]).ok();
    env.run_in(&repo, &["rev-parse", "after"]).fails(2, "unknown revision");
    env.run_in(&repo, &["undo"]).fails(2, "nothing to undo");
    env.run_in(&repo, &["gc", "--keep-ops", "0"]).fails(2, "0");
    env.run_in(&repo, &["fsck"]).ok();
}

/// The rib oracle case, rigged and weighted, in `dir`.
fn rigged_in(env: &TestEnv, dir: &Path) {
    std::fs::create_dir_all(dir).expect("mkdir");
    let rib = fixture("blender/rib");
    let d = |f: &str| rib.join(f).display().to_string();
    env.run_in(dir, &["init", &d("base.obj")]).ok();
    env.run_in(dir, &["rig", "import", "--format", "blender", &d("rig.json")]).ok();
    env.run_in(dir, &["weights", "import", "--format", "blender", &d("weights.json")]).ok();
}

fn write_json(path: &Path, v: &serde_json::Value) {
    std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
    std::fs::write(path, serde_json::to_string_pretty(v).expect("json")).expect("write");
}

/// A relic pose file of three steps; the last one moves the root segment by `last` along each
/// axis (3e38 sends the rib's vertices beyond the finite numbers).
fn pose_file(last: f64) -> serde_json::Value {
    serde_json::json!({
        "format": "relic-pose",
        "version": 1,
        "steps": [
            { "name": "first", "channels": { "seg3": { "location": [0.1, 0.0, 0.0] } } },
            { "name": "second", "channels": { "seg4": { "euler_deg": [0.0, 0.0, 5.0] } } },
            { "name": "lift", "channels": { "seg1": { "location": [last, last, last] } } },
        ]
    })
}

/// `pose import` whose last step cannot be evaluated (location 3e38 sends vertices beyond the
/// finite numbers) is refused naming the step and the value, and writes nothing: every file of
/// the repository (`.relic/` included) and the canary beside it are as they were. The same
/// file with a sane last step records all three steps as one operation.
#[test]
fn a_pose_import_refused_at_its_last_step_writes_nothing() {
    let env = TestEnv::new();
    let repo = env.path().join("repo");
    rigged_in(&env, &repo);
    std::fs::write(env.path().join("canary"), "canary\n").expect("canary");
    let bad = env.path().join("in/pose.json");
    write_json(&bad, &pose_file(3e38));
    let before = snapshot(env.path());
    let out = env.run_in(&repo, &["pose", "import", bad.to_str().expect("p")]);
    out.fails(2, "step 3 (\"lift\"");
    assert!(out.stderr.contains("[3e+38,3e+38,3e+38]") && out.stderr.contains("pose.json"), "{}", out.stderr);
    assert!(out.stderr.contains("nothing was recorded"), "{}", out.stderr);
    assert_same(&before, &snapshot(env.path()));

    // The blender steps format, its last step broken the same way.
    let rib = fixture("blender/rib");
    let mut steps: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(rib.join("steps.json")).expect("steps")).expect("json");
    let last = steps["steps"].as_array_mut().expect("steps").last_mut().expect("a step");
    let index = last["index"].as_u64().expect("index");
    last["pose"]["seg1"]["location"] = serde_json::json!([3e38, 3e38, 3e38]);
    for f in ["rig.json", "weights.json"] {
        std::fs::copy(rib.join(f), env.path().join("in").join(f)).expect("copy");
    }
    let bad_steps = env.path().join("in/steps.json");
    write_json(&bad_steps, &steps);
    let before = snapshot(env.path());
    let out = env.run_in(&repo, &["pose", "import", "--format", "blender", bad_steps.to_str().expect("p")]);
    out.fails(2, &format!("step {index} ("));
    assert!(
        out.stderr.contains("[3e+38,3e+38,3e+38]") && out.stderr.contains("steps.json"),
        "{}",
        out.stderr
    );
    assert_same(&before, &snapshot(env.path()));

    // A sane last step: three commits in one operation, and one undo takes them all back.
    let tip = env.run_in(&repo, &["rev-parse", "HEAD"]).ok().trim().to_string();
    let good = env.path().join("in/good.json");
    write_json(&good, &pose_file(0.2));
    env.run_in(&repo, &["pose", "import", good.to_str().expect("p")]).ok();
    assert_eq!(
        env.run_in(&repo, &["rev-parse", "HEAD~3"]).ok().trim(),
        tip,
        "three commits on top of the previous tip"
    );
    env.run_in(&repo, &["undo"]).ok();
    assert_eq!(env.run_in(&repo, &["rev-parse", "HEAD"]).ok().trim(), tip);
    env.run_in(&repo, &["fsck"]).ok();
}

/// A rig or weights import refused (at parse or when its step is evaluated) writes nothing.
#[test]
fn a_refused_rig_or_weights_import_writes_nothing() {
    let env = TestEnv::new();
    let repo = env.path().join("repo");
    rigged_in(&env, &repo);
    env.run_in(&repo, &["pose", "seg5", "--rotate", "Z:5"]).ok();
    std::fs::write(env.path().join("canary"), "canary\n").expect("canary");
    let rig_out = env.path().join("in/rig.json");
    std::fs::create_dir_all(env.path().join("in")).expect("mkdir");
    env.run_in(&repo, &["rig", "export", "-o", rig_out.to_str().expect("p")]).ok();
    let mut rig: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&rig_out).expect("rig")).expect("json");
    let segs = rig["segments"].as_array_mut().expect("segments");
    let far = segs.len() - 1;
    segs[far]["tail"] = serde_json::json!([3e38, 3e38, 3e38]);
    segs[far]["head"] = serde_json::json!([-3e38, -3e38, -3e38]);
    write_json(&rig_out, &rig);
    let before = snapshot(env.path());
    let out = env.run_in(&repo, &["rig", "import", rig_out.to_str().expect("p")]);
    // Refused when the step is evaluated, after its rig and pose objects were built.
    out.fails(2, "rig import rig.json: the step gives an invalid result");
    assert!(out.stderr.contains("nothing was recorded"), "{}", out.stderr);
    assert_same(&before, &snapshot(env.path()));

    let weights = env.path().join("in/weights.json");
    let mut w: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixture("blender/rib/weights.json")).expect("weights"))
            .expect("json");
    w["vertex_count"] = serde_json::json!(3);
    write_json(&weights, &w);
    let before = snapshot(env.path());
    let out = env.run_in(&repo, &["weights", "import", "--format", "blender", weights.to_str().expect("p")]);
    out.fails(2, "the weights are for 3 vertices");
    assert_same(&before, &snapshot(env.path()));
}

/// A reader running while a writer commits sees one operation each time: `status` and `log`
/// succeed (HEAD names a commit that exists) and `fsck` finds every ref where the operation
/// log it read says, never a ref moved by a half-applied transaction.
#[test]
fn a_reader_never_sees_a_half_applied_transaction() {
    let env = TestEnv::new();
    let cube = fixture("small/cube_binary.stl").display().to_string();
    env.run(&["init", &cube]).ok();
    let writing = std::sync::atomic::AtomicBool::new(true);
    let n = 30;
    let (rounds, bad) = std::thread::scope(|s| {
        let writer = s.spawn(|| {
            for k in 0..n {
                env.run(&["tag", &format!("t{k}")]).ok();
                env.run(&["smooth", "--iterations", "1", "-m", &format!("w {k}")]).ok();
                env.run(&["branch", &format!("b{k}")]).ok();
            }
            writing.store(false, std::sync::atomic::Ordering::SeqCst);
        });
        let (mut rounds, mut bad) = (0usize, Vec::new());
        while writing.load(std::sync::atomic::Ordering::SeqCst) || rounds < 5 {
            rounds += 1;
            let st = env.run(&["status", "--json"]);
            let log = env.run(&["log", "--json"]);
            let fsck = env.run(&["fsck", "--json"]);
            let problems: Vec<String> = serde_json::from_str::<serde_json::Value>(&fsck.stdout)
                .ok()
                .and_then(|v| v["problems"].as_array().cloned())
                .map(|a| a.iter().map(|p| p.to_string()).collect())
                .unwrap_or_else(|| vec![format!("unreadable fsck output: {}", fsck.stdout)]);
            if st.code != 0 || log.code != 0 || fsck.code != 0 || !problems.is_empty() {
                bad.push(format!(
                    "round {rounds}: status {} log {} fsck {} {problems:?} {}{}",
                    st.code, log.code, fsck.code, st.stderr, log.stderr
                ));
            }
        }
        writer.join().expect("writer");
        (rounds, bad)
    });
    eprintln!(
        "reader: {rounds} rounds of status, log and fsck while {} operations committed, {} inconsistent",
        3 * n,
        bad.len()
    );
    assert!(bad.is_empty(), "{bad:#?}");
    assert!(rounds >= 5);
}
