//! Sharing through real git repositories (no mocks): a bare repository on disk and a `git
//! daemon` on 127.0.0.1.

use crate::common::{TestEnv, fixture};
use serde_json::Value;
use std::path::Path;
use std::process::Command;

fn json(out: &str) -> Value {
    serde_json::from_str(out).expect("valid JSON")
}

fn git(args: &[&str]) -> String {
    let out = Command::new("git").args(args).output().expect("git");
    assert!(out.status.success(), "git {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A rigged rib with two pose steps, in `dir`.
fn history(env: &TestEnv, dir: &Path) {
    std::fs::create_dir_all(dir).expect("dir");
    let f = fixture("blender/rib");
    let d = |n: &str| f.join(n).display().to_string();
    env.run_in(dir, &["init", &d("base.obj")]).ok();
    env.run_in(dir, &["rig", "import", "--format", "blender", &d("rig.json")]).ok();
    env.run_in(dir, &["weights", "import", "--format", "blender", &d("weights.json")]).ok();
    env.run_in(dir, &["pose", "seg2", "--translate", "0,1,0", "-m", "translate 2"]).ok();
    env.run_in(dir, &["pose", "seg4", "--rotate", "Z:8", "-m", "rotate 4"]).ok();
}

fn log(env: &TestEnv, dir: &Path) -> Vec<Value> {
    json(env.run_in(dir, &["log", "--json"]).ok()).as_array().expect("log").clone()
}

#[test]
fn push_to_a_bare_repository_and_clone_it_back() {
    let env = TestEnv::new();
    let a = env.path().join("a");
    history(&env, &a);
    let bare = env.path().join("specimen.git");
    git(&["init", "-q", "--bare", bare.to_str().expect("p")]);
    env.run_in(&a, &["remote", "add", "origin", bare.to_str().expect("p")]).ok();
    assert!(env.run_in(&a, &["remote", "-v"]).ok().contains("specimen.git"));
    env.run_in(&a, &["push"]).ok();
    // Plain git sees one commit per relic commit, with the messages and a readable relic.json.
    let messages = git(&["--git-dir", bare.to_str().expect("p"), "log", "--format=%s", "main"]);
    let ours: Vec<String> =
        log(&env, &a).iter().map(|c| c["message"].as_str().expect("m").to_string()).collect();
    assert_eq!(messages.lines().collect::<Vec<_>>(), ours);
    let relic_json = git(&["--git-dir", bare.to_str().expect("p"), "show", "main:relic.json"]);
    let rj = json(&relic_json);
    assert_eq!(rj["message"], "rotate 4");
    assert_eq!(rj["op"]["kind"], "pose");
    assert_eq!(rj["id"], log(&env, &a)[0]["id"]);
    // The operation log travels under a ref of relic's own, readable on the host.
    let oplog =
        git(&["--git-dir", bare.to_str().expect("p"), "show", "refs/relic/oplog/test-preparator:oplog.json"]);
    let entries = json(&oplog);
    assert!(
        entries
            .as_array()
            .expect("entries")
            .iter()
            .any(|e| e["command"].as_str().expect("c").starts_with("relic init"))
    );
    // The remote is a normal git repository: git checks every object and link of it, and a
    // plain clone checks out relic.json and the objects of the tip.
    git(&["--git-dir", bare.to_str().expect("p"), "fsck", "--strict", "--full", "--no-dangling"]);
    let plain = env.path().join("plain");
    git(&["clone", "-q", "-b", "main", bare.to_str().expect("p"), plain.to_str().expect("p")]);
    assert_eq!(json(&std::fs::read_to_string(plain.join("relic.json")).expect("relic.json")), rj);
    assert!(plain.join("objects").join(&rj["id"].as_str().expect("id")[..2]).is_dir());
    // Pushing again changes nothing.
    let tip = git(&["--git-dir", bare.to_str().expect("p"), "rev-parse", "main"]);
    env.run_in(&a, &["push"]).ok();
    assert_eq!(git(&["--git-dir", bare.to_str().expect("p"), "rev-parse", "main"]), tip);
    // The operation log is replaced on every push: it now holds the first push, which moved
    // origin/main.
    let entries = json(&git(&[
        "--git-dir",
        bare.to_str().expect("p"),
        "show",
        "refs/relic/oplog/test-preparator:oplog.json",
    ]));
    assert_eq!(entries[0]["command"], "relic push", "{entries:#}");
    // A clone has the same commits and results, and proves them.
    env.run(&["clone", bare.to_str().expect("p"), "b"]).ok();
    let b = env.path().join("b");
    let (la, lb) = (log(&env, &a), log(&env, &b));
    assert_eq!(
        la.iter().map(|c| &c["id"]).collect::<Vec<_>>(),
        lb.iter().map(|c| &c["id"]).collect::<Vec<_>>()
    );
    assert_eq!(
        la.iter().map(|c| &c["result"]).collect::<Vec<_>>(),
        lb.iter().map(|c| &c["result"]).collect::<Vec<_>>()
    );
    env.run_in(&b, &["verify", "--all"]).ok();
    env.run_in(&b, &["fsck"]).ok();
    let travelled = json(
        &std::fs::read_to_string(b.join(".relic/remote-oplogs/origin/test-preparator.json")).expect("oplog"),
    );
    assert_eq!(travelled, entries, "the clone keeps the remote's operation log, checked");
    // The same history recorded in another repository maps to the same git commits.
    let c = env.path().join("c");
    history(&env, &c);
    let bare2 = env.path().join("other.git");
    git(&["init", "-q", "--bare", bare2.to_str().expect("p")]);
    env.run_in(&c, &["remote", "add", "origin", bare2.to_str().expect("p")]).ok();
    env.run_in(&c, &["push"]).ok();
    assert_eq!(git(&["--git-dir", bare2.to_str().expect("p"), "rev-parse", "main"]), tip);
}

/// A `git daemon` on a free port of 127.0.0.1, stopped when dropped.
struct Daemon {
    child: std::process::Child,
    port: u16,
}

impl Drop for Daemon {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn daemon(base: &Path) -> Daemon {
    let port = std::net::TcpListener::bind("127.0.0.1:0").expect("port").local_addr().expect("addr").port();
    // git-daemon itself (not `git daemon`, whose wrapper would outlive a kill).
    let exec_path = git(&["--exec-path"]).trim().to_string();
    let mut child = Command::new(Path::new(&exec_path).join("git-daemon"))
        .args(["--reuseaddr", "--export-all", "--enable=receive-pack", "--listen=127.0.0.1"])
        .arg(format!("--port={port}"))
        .arg(format!("--base-path={}", base.display()))
        .arg(base)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("git daemon");
    for _ in 0..100 {
        if std::net::TcpStream::connect(("127.0.0.1", port)).is_ok() {
            return Daemon { child, port };
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let _ = child.kill();
    let _ = child.wait();
    panic!("git daemon did not start");
}

#[test]
fn push_and_clone_through_git_daemon() {
    let env = TestEnv::new();
    let a = env.path().join("a");
    history(&env, &a);
    let served = env.path().join("served");
    std::fs::create_dir(&served).expect("dir");
    git(&["init", "-q", "--bare", served.join("rib.git").to_str().expect("p")]);
    let d = daemon(&served);
    let url = format!("git://127.0.0.1:{}/rib.git", d.port);
    env.run_in(&a, &["remote", "add", "origin", &url]).ok();
    env.run_in(&a, &["push"]).ok();
    env.run(&["clone", &url, "b"]).ok();
    let b = env.path().join("b");
    assert_eq!(log(&env, &a)[0]["id"], log(&env, &b)[0]["id"]);
    env.run_in(&b, &["verify", "--all"]).ok();
}

#[test]
fn two_clones_diverge_pull_merges_and_both_converge() {
    let env = TestEnv::new();
    let a = env.path().join("a");
    history(&env, &a);
    let bare = env.path().join("shared.git");
    git(&["init", "-q", "--bare", bare.to_str().expect("p")]);
    env.run_in(&a, &["remote", "add", "origin", bare.to_str().expect("p")]).ok();
    env.run_in(&a, &["push"]).ok();
    env.run(&["clone", bare.to_str().expect("p"), "b"]).ok();
    let b = env.path().join("b");
    env.run_in(&a, &["pose", "seg3", "--translate", "0.3,0,0", "-m", "team A moves 3"]).ok();
    env.run_in(&b, &["pose", "seg6", "--rotate", "X:2", "-m", "team B turns 6"]).ok();
    env.run_in(&a, &["push"]).ok();
    // B is behind: its push is refused, nothing changes on the remote.
    let tip = git(&["--git-dir", bare.to_str().expect("p"), "rev-parse", "main"]);
    env.run_in(&b, &["push"]).fails(1, "pull first");
    assert_eq!(git(&["--git-dir", bare.to_str().expect("p"), "rev-parse", "main"]), tip);
    env.run_in(&b, &["pull"]).ok();
    let merged = log(&env, &b);
    assert_eq!(merged[0]["op"]["kind"], "merge");
    env.run_in(&b, &["push"]).ok();
    env.run_in(&a, &["pull"]).ok();
    assert_eq!(log(&env, &a)[0]["id"], merged[0]["id"], "A fast-forwards to the merge");
    env.run_in(&a, &["verify", "--all"]).ok();
    env.run_in(&b, &["fsck"]).ok();
    // A push only recorded what the remote holds: undo cannot take that back from the remote,
    // so it says so rather than misreport the remote's branch.
    let tracking = env.run_in(&b, &["rev-parse", "origin/main"]).ok().to_string();
    env.run_in(&b, &["undo"]).fails(2, "only recorded what a remote holds");
    assert_eq!(env.run_in(&b, &["rev-parse", "origin/main"]).ok(), tracking);
}

/// Two teams push diverged histories to one folder at the same moment, round after round:
/// never do both pushes succeed (the remote would hold only one, the other's commit lost
/// while its push said it landed). The one refused pulls, merges and pushes; nothing is lost.
#[test]
fn two_pushes_at_once_never_both_land() {
    let env = TestEnv::new();
    let a = env.path().join("a");
    history(&env, &a);
    let bare = env.path().join("shared.git");
    let bare_s = bare.to_str().expect("p");
    git(&["init", "-q", "--bare", bare_s]);
    env.run_in(&a, &["remote", "add", "origin", bare_s]).ok();
    env.run_in(&a, &["push"]).ok();
    env.run(&["clone", bare_s, "b"]).ok();
    let b = env.path().join("b");
    let mut landed = Vec::new();
    for round in 0..10 {
        let (ma, mb) = (format!("A {round}"), format!("B {round}"));
        env.run_in(&a, &["pose", "seg3", "--translate", "0.1,0,0", "-m", &ma]).ok();
        env.run_in(&b, &["pose", "seg6", "--rotate", "X:1", "-m", &mb]).ok();
        let (ra, rb) = std::thread::scope(|s| {
            let ha = s.spawn(|| env.run_in(&a, &["push"]));
            let hb = s.spawn(|| env.run_in(&b, &["push"]));
            (ha.join().expect("a"), hb.join().expect("b"))
        });
        assert!(ra.code != 0 || rb.code != 0, "round {round}: both pushes said they landed");
        let tip = git(&["--git-dir", bare_s, "log", "-1", "--format=%s", "main"]);
        let (winner, loser, out) = match (ra.code, rb.code) {
            (0, _) => (&ma, &b, rb),
            (_, 0) => (&mb, &a, ra),
            _ => panic!("round {round}: neither push landed: {} / {}", ra.stderr, rb.stderr),
        };
        assert_eq!(tip.trim(), winner, "round {round}: the remote lacks the push that landed");
        assert_eq!(out.code, 1, "round {round}: {}", out.stderr);
        assert!(out.stderr.contains("pull first"), "round {round}: {}", out.stderr);
        env.run_in(loser, &["pull"]).ok();
        env.run_in(loser, &["push"]).ok();
        env.run_in(if loser == &a { &b } else { &a }, &["pull"]).ok();
        landed.extend([ma, mb]);
    }
    // Every commit of both teams is in the remote's history.
    let messages = git(&["--git-dir", bare_s, "log", "--format=%s", "main"]);
    for m in &landed {
        assert!(messages.lines().any(|l| l == m), "{m} is lost");
    }
    assert_eq!(log(&env, &a)[0]["id"], log(&env, &b)[0]["id"], "both converge");
    env.run_in(&a, &["verify", "--all"]).ok();
}

/// Every file under `dir/.relic` and the blake3 hash of its bytes.
fn dot_files(dir: &Path) -> std::collections::BTreeMap<String, String> {
    fn walk(d: &Path, base: &Path, out: &mut std::collections::BTreeMap<String, String>) {
        for e in std::fs::read_dir(d).expect("read_dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                walk(&p, base, out);
            } else {
                let rel = p.strip_prefix(base).expect("rel").display().to_string();
                out.insert(rel, blake3::hash(&std::fs::read(&p).expect("read")).to_hex().to_string());
            }
        }
    }
    let mut out = std::collections::BTreeMap::new();
    walk(&dir.join(".relic"), dir, &mut out);
    out
}

#[test]
fn a_tampered_object_is_refused_by_fetch_and_clone() {
    let env = TestEnv::new();
    let a = env.path().join("a");
    history(&env, &a);
    let bare = env.path().join("bare.git");
    git(&["init", "-q", "--bare", bare.to_str().expect("p")]);
    env.run_in(&a, &["remote", "add", "origin", bare.to_str().expect("p")]).ok();
    env.run_in(&a, &["push"]).ok();
    env.run(&["clone", bare.to_str().expect("p"), "b"]).ok();
    let b = env.path().join("b");
    env.run_in(&a, &["pose", "seg5", "--translate", "0,0,0.5", "-m", "later step"]).ok();
    env.run_in(&a, &["push"]).ok();
    // Rewrite the tip: the pose object of the new step gets other bytes under the same name.
    let repo = git2::Repository::open_bare(&bare).expect("bare");
    let tip = repo.find_reference("refs/heads/main").expect("main").peel_to_commit().expect("commit");
    let tree = tip.tree().expect("tree");
    let objects =
        tree.get_name("objects").expect("objects").to_object(&repo).expect("o").peel_to_tree().expect("t");
    let rj: Value = serde_json::from_slice(
        repo.find_blob(tree.get_name("relic.json").expect("json").id()).expect("b").content(),
    )
    .expect("json");
    let state_hex = rj["state"].as_str().expect("state").to_string();
    let fan = objects
        .get_name(&state_hex[..2])
        .expect("fan")
        .to_object(&repo)
        .expect("o")
        .peel_to_tree()
        .expect("t");
    let mut bytes =
        repo.find_blob(fan.get_name(&state_hex[2..]).expect("state").id()).expect("blob").content().to_vec();
    let last = bytes.len() - 1;
    bytes[last] ^= 0x01;
    let forged = repo.blob(&bytes).expect("blob");
    let mut fb = repo.treebuilder(Some(&fan)).expect("tb");
    fb.insert(&state_hex[2..], forged, 0o100644).expect("insert");
    let mut ob = repo.treebuilder(Some(&objects)).expect("tb");
    ob.insert(&state_hex[..2], fb.write().expect("w"), 0o040000).expect("insert");
    let mut rb = repo.treebuilder(Some(&tree)).expect("tb");
    rb.insert("objects", ob.write().expect("w"), 0o040000).expect("insert");
    let new_tree = repo.find_tree(rb.write().expect("w")).expect("tree");
    let parents: Vec<git2::Commit> = tip.parents().collect();
    let parent_refs: Vec<&git2::Commit> = parents.iter().collect();
    let forged_commit = repo
        .commit(None, &tip.author(), &tip.committer(), tip.message().unwrap_or(""), &new_tree, &parent_refs)
        .expect("c");
    repo.reference("refs/heads/main", forged_commit, true, "tamper").expect("ref");
    // Fetch refuses it, naming the object; B is exactly as it was.
    let before = (
        env.run_in(&b, &["rev-parse", "HEAD"]).ok().to_string(),
        json(env.run_in(&b, &["fsck", "--json"]).ok())["objects"].clone(),
    );
    let files_before = dot_files(&b);
    let out = env.run_in(&b, &["fetch"]);
    out.fails(1, "refused");
    assert!(out.stderr.contains(&state_hex), "{}", out.stderr);
    // Every file under .relic is as it was: no pack of the refused objects, FETCH_HEAD as before.
    assert_eq!(dot_files(&b), files_before, "a refused fetch wrote into .relic");
    env.run_in(&b, &["rev-parse", "origin/main"]).ok();
    let after = (
        env.run_in(&b, &["rev-parse", "HEAD"]).ok().to_string(),
        json(env.run_in(&b, &["fsck", "--json"]).ok())["objects"].clone(),
    );
    assert_eq!(before, after);
    assert_eq!(
        env.run_in(&b, &["rev-parse", "origin/main"]).ok().trim(),
        log(&env, &a)[1]["id"].as_str().expect("id"),
        "origin/main did not move"
    );
    // A fresh clone refuses it too, and leaves nothing behind.
    env.run(&["clone", bare.to_str().expect("p"), "c"]).fails(1, "refused");
    assert!(!env.path().join("c").exists());
}

/// "fetched origin: C commit(s), M object(s), B bytes received" → (C, M, B).
fn fetched_counts(stderr: &str) -> (u64, u64, u64) {
    let line = stderr.lines().find(|l| l.contains("fetched origin:")).unwrap_or_else(|| panic!("{stderr}"));
    let nums: Vec<u64> = line
        .split(|c: char| !c.is_ascii_digit())
        .filter(|t| !t.is_empty())
        .filter_map(|t| t.parse().ok())
        .collect();
    (nums[0], nums[1], nums[2])
}

#[test]
fn a_reviewers_partial_clone_of_a_tag_verifies_and_deepens() {
    let env = TestEnv::new();
    let a = env.path().join("a");
    history(&env, &a);
    env.run_in(&a, &["pose", "seg3", "--rotate", "X:4", "-m", "rotate 3"]).ok();
    env.run_in(&a, &["tag", "v1"]).ok();
    // A second team's branch, which a reviewer of v1 does not need.
    env.run_in(&a, &["branch", "team-b", "HEAD~2"]).ok();
    env.run_in(&a, &["switch", "team-b"]).ok();
    env.run_in(&a, &["pose", "seg1", "--rotate", "Y:6", "-m", "team b: rotate 1"]).ok();
    env.run_in(&a, &["pose", "seg5", "--translate", "1,0,0", "-m", "team b: translate 5"]).ok();
    env.run_in(&a, &["switch", "main"]).ok();
    let served = env.path().join("served");
    std::fs::create_dir(&served).expect("dir");
    git(&["init", "-q", "--bare", served.join("rib.git").to_str().expect("p")]);
    let d = daemon(&served);
    let url = format!("git://127.0.0.1:{}/rib.git", d.port);
    env.run_in(&a, &["remote", "add", "origin", &url]).ok();
    env.run_in(&a, &["push", "--tags"]).ok();
    env.run_in(&a, &["push", "origin", "team-b"]).ok();

    let full = env.run(&["clone", &url, "full"]);
    full.ok();
    let (full_commits, full_objects, full_bytes) = fetched_counts(&full.stderr);

    let partial = env.run(&["clone", &url, "review", "--revision", "v1", "--depth", "1"]);
    partial.ok();
    assert!(
        partial.stdout.contains("tags/v1") && partial.stdout.contains("HEAD detached"),
        "{}",
        partial.stdout
    );
    assert!(
        partial.stderr.contains("partial history: it ends at 1 parent commit(s) not fetched"),
        "{}",
        partial.stderr
    );
    let (commits, objects, bytes) = fetched_counts(&partial.stderr);
    assert_eq!(commits, 1);
    assert!(objects < full_objects && commits < full_commits, "{objects} vs {full_objects} objects");
    assert!(bytes < full_bytes, "{bytes} vs {full_bytes} bytes");
    let r = env.path().join("review");
    // The tagged result verifies and exports exactly.
    env.run_in(&r, &["verify", "--all"]).ok();
    env.run_in(&r, &["fsck"]).ok();
    assert_eq!(log(&env, &r).len(), 1);
    // The rig the fetched commit holds names its segments, though the import was not fetched;
    // a listing or count of the history says where it stops.
    let segment_log = env.run_in(&r, &["log", "--segment", "seg1"]);
    segment_log.ok();
    let stop = format!(
        "this partial clone's history stops at commit {}",
        &log(&env, &a)[1]["id"].as_str().expect("id")[..12]
    );
    assert!(segment_log.stderr.contains(&stop), "{}", segment_log.stderr);
    let status = env.run_in(&r, &["status"]);
    assert!(status.ok().contains("step     1 of this line of history as fetched"), "{}", status.stdout);
    assert!(status.stderr.contains(&stop), "{}", status.stderr);
    assert_eq!(json(env.run_in(&r, &["status", "--json"]).ok())["partial"], true);
    let full_status = env.run_in(&env.path().join("full"), &["status"]);
    assert!(!full_status.ok().contains("as fetched") && !full_status.stderr.contains("partial clone"));
    assert_eq!(json(env.run_in(&env.path().join("full"), &["status", "--json"]).ok())["partial"], false);
    env.run_in(&r, &["log", "--segment", "nosuch"]).fails(2, "its segments are seg1, seg2");
    let tip = log(&env, &a)[0]["result"].clone();
    assert_eq!(log(&env, &r)[0]["id"], log(&env, &a)[0]["id"], "{:#?}", log(&env, &r));
    assert_eq!(log(&env, &r)[0]["result"], tip);
    let out = r.join("v1.ply");
    env.run_in(&r, &["export", "v1", "-o", out.to_str().expect("p")]).ok();
    let hashed = env.run_in(&r, &["hash", out.to_str().expect("p"), "--json"]);
    assert_eq!(json(hashed.ok())["hash"], tip);
    // The tagged step is shown and reported; its motion is measured from a parent the clone
    // did not fetch, which is said rather than measured from the rest pose.
    let shown = env.run_in(&r, &["show", "v1"]);
    assert!(shown.ok().contains("measurements  not taken") && !shown.stdout.contains("segment seg3"));
    let parent = log(&env, &a)[1]["id"].clone();
    let shown = json(env.run_in(&r, &["show", "--json", "v1"]).ok());
    assert_eq!(shown["parent_not_fetched"], parent);
    assert_eq!(shown["measurements"], serde_json::json!([]));
    let report = r.join("report");
    env.run_in(&r, &["report", "-o", report.to_str().expect("p")]).ok();
    let html = std::fs::read_to_string(report.join("index.html")).expect("report");
    assert!(html.contains("not taken: they are measured from the parent commit"));
    // The report says what the clone holds: the newest step, not the delineation, and the
    // delineated mesh's size from the base mesh the state holds (not the step's result).
    let parent_short = &parent.as_str().expect("id")[..12];
    let root = log(&env, &a).last().expect("root")["id"].as_str().expect("id").to_string();
    let delineated = json(env.run_in(&a, &["show", "--json", &root]).ok())["mesh"].clone();
    for (dir, format, file) in [("md", "md", "README.md"), ("html2", "html", "index.html")] {
        let out = r.join(dir);
        env.run_in(&r, &["report", "-o", out.to_str().expect("p"), "--format", format]).ok();
        let text = std::fs::read_to_string(out.join(file)).expect("report");
        assert!(text.contains("The newest 1 of its steps along first parents"), "{format}");
        assert!(text.contains(&format!("did not fetch commit {parent_short}")), "{format}");
        let size = format!(
            "Delineated mesh: {} vertices, {} triangles",
            delineated["vertices"], delineated["triangles"]
        );
        assert!(text.contains(&size), "{format}: lacks {size:?}");
    }
    let crate_dir = r.join("crate");
    env.run_in(&r, &["report", "-o", crate_dir.to_str().expect("p"), "--format", "ro-crate"]).ok();
    let meta = json(&std::fs::read_to_string(crate_dir.join("ro-crate-metadata.json")).expect("crate"));
    let graph = meta["@graph"].as_array().expect("graph");
    let step0 = graph.iter().find(|e| e["@id"] == "#step-0").expect("step 0");
    let missing = format!("#commit-{}", parent.as_str().expect("id"));
    assert_eq!(step0["object"], serde_json::json!([{"@id": missing}]));
    assert!(graph.iter().any(|e| e["@id"] == serde_json::json!(missing)));
    assert!(graph.iter().all(|e| e.get("mediaParentID").is_none()), "no delineated mesh to derive from");
    // A revision beyond what was fetched is named as such, not as a corrupt store.
    env.run_in(&r, &["show", "v1~1"]).fails(2, "this partial clone did not fetch");
    env.run_in(&r, &["revert", "v1"]).fails(2, "beyond this partial clone's history");
    // The clone made the repository: there is no state before it for undo to go back to.
    env.run_in(&r, &["undo"]).fails(2, "made this repository and cannot be undone");
    env.run_in(&env.path().join("full"), &["undo"]).fails(2, "made this repository and cannot be undone");
    env.run_in(&r, &["status"]).ok();
    env.run_in(&r, &["diff", "v1~2", "v1"]).fails(2, "relic fetch --deepen");

    // More history later, two commits at a time, then all of it.
    let deeper = env.run_in(&r, &["fetch", "--deepen", "2"]);
    deeper.ok();
    assert_eq!(fetched_counts(&deeper.stderr).0, 2, "{}", deeper.stderr);
    // What the clone brought (the delineated mesh above all) is not sent again.
    let again = fetched_counts(&deeper.stderr).2;
    assert!(again > 0, "deepen brought commits through the daemon: {}", deeper.stderr);
    assert!(again * 4 < bytes, "deepen received {again} bytes, the clone {bytes}");
    // The tag's history (the ref fetched) is now 3 deep.
    let messages: Vec<String> =
        log(&env, &r).iter().map(|c| c["message"].as_str().expect("m").to_string()).collect();
    assert!(messages.len() >= 3, "{messages:?}");
    env.run_in(&r, &["verify", "--all"]).ok();
    env.run_in(&r, &["fsck"]).ok();
    let shown = json(env.run_in(&r, &["show", "--json", "v1"]).ok());
    assert!(shown.get("parent_not_fetched").is_none(), "{shown:#}");
    assert_eq!(shown["measurements"][0]["segment"], "seg3", "{shown:#}");
    env.run_in(&r, &["fetch", "--deepen", "1000"]).ok();
    assert!(!r.join(".relic/shallow").exists(), "the whole history is here");
    let all: Vec<Value> = log(&env, &r);
    let ours: Vec<Value> =
        json(env.run_in(&a, &["log", "--json", "v1"]).ok()).as_array().expect("log").clone();
    assert_eq!(
        all.iter().map(|c| c["id"].clone()).collect::<Vec<_>>(),
        ours.iter().map(|c| c["id"].clone()).collect::<Vec<_>>()
    );
    env.run_in(&r, &["fsck"]).ok();

    // A revision the remote does not have, and depths that fetch nothing: bad values (exit 2),
    // nothing written.
    env.run(&["clone", &url, "nothing", "--revision", "v9"]).fails(2, "has no tag or branch named \"v9\"");
    assert!(!env.path().join("nothing").exists());
    env.run(&["clone", &url, "zero", "--depth", "0"]).fails(2, "--depth 0");
    assert!(!env.path().join("zero").exists());
    env.run_in(&r, &["fetch", "--deepen", "0"]).fails(2, "--deepen 0");
}

#[test]
fn a_clone_of_a_tag_fetches_only_its_first_parent_path() {
    let env = TestEnv::new();
    let a = env.path().join("a");
    history(&env, &a);
    // A side line merged into main: the tag's second parent line, with a smoothing tried and
    // taken back (objects the merged state does not reach).
    env.run_in(&a, &["branch", "side"]).ok();
    env.run_in(&a, &["switch", "side"]).ok();
    env.run_in(&a, &["smooth", "--iterations", "2", "-m", "side: smooth"]).ok();
    env.run_in(&a, &["revert", "HEAD"]).ok();
    env.run_in(&a, &["pose", "seg1", "--rotate", "Y:6", "-m", "side: rotate 1"]).ok();
    let side: Vec<String> =
        log(&env, &a)[..3].iter().map(|c| c["id"].as_str().expect("id").to_string()).collect();
    env.run_in(&a, &["switch", "main"]).ok();
    env.run_in(&a, &["pose", "seg3", "--rotate", "X:4", "-m", "main: rotate 3"]).ok();
    env.run_in(&a, &["merge", "side"]).ok();
    env.run_in(&a, &["tag", "v2"]).ok();
    let merged = json(env.run_in(&a, &["show", "--json", "v2"]).ok());
    assert_eq!(merged["op"]["kind"], "merge", "{merged:#}");
    // The first-parent path to v2: its history without the side line.
    let path: Vec<Value> = json(env.run_in(&a, &["log", "--json", "v2"]).ok())
        .as_array()
        .expect("log")
        .iter()
        .filter(|c| !side.iter().any(|s| c["id"] == *s.as_str()))
        .cloned()
        .collect();
    let served = env.path().join("served");
    std::fs::create_dir(&served).expect("dir");
    for (name, by_id) in [("rib.git", true), ("plain.git", false)] {
        let bare = served.join(name);
        git(&["init", "-q", "--bare", bare.to_str().expect("p")]);
        if by_id {
            // A server that hands out reachable commits by id, as the common hosts do.
            git(&[
                "--git-dir",
                bare.to_str().expect("p"),
                "config",
                "uploadpack.allowReachableSHA1InWant",
                "true",
            ]);
        }
    }
    let d = daemon(&served);
    // Through git's daemon (by id, and as deep as asked), and as a folder (git's local
    // transport, which fetches no shallow history).
    let folder = served.join("rib.git").to_str().expect("p").to_string();
    for (name, url, by_id) in [
        ("rib.git", format!("git://127.0.0.1:{}/rib.git", d.port), true),
        ("plain.git", format!("git://127.0.0.1:{}/plain.git", d.port), false),
        ("folder", folder.clone(), false),
    ] {
        env.run_in(&a, &["remote", "add", name, &url]).ok();
        env.run_in(&a, &["push", name, "--tags"]).ok();
        env.run_in(&a, &["push", name, "main"]).ok();
        env.run_in(&a, &["push", name, "side"]).ok();
        let full = env.run(&["clone", &url, &format!("full-{name}")]);
        full.ok();
        let (full_commits, full_objects, full_bytes) = fetched_counts(&full.stderr);
        assert_eq!(full_commits as usize, path.len() + 3);

        let dir = format!("review-{name}");
        let out = env.run(&["clone", &url, &dir, "--revision", "v2"]);
        out.ok();
        let (commits, objects, bytes) = fetched_counts(&out.stderr);
        assert_eq!(commits as usize, path.len(), "{}", out.stderr);
        assert!(objects < full_objects, "{objects} vs {full_objects} objects");
        if by_id {
            // The side line never travelled.
            assert!(bytes < full_bytes, "{bytes} vs {full_bytes} bytes");
        }
        assert!(
            out.stderr.contains("partial history: it ends at 1 parent commit(s) not fetched"),
            "{}",
            out.stderr
        );
        let r = env.path().join(&dir);
        // The side line is not here: neither its commits nor their objects.
        for id in &side {
            env.run_in(&r, &["show", id]).fails(2, "");
        }
        assert_eq!(
            log(&env, &r).iter().map(|c| c["id"].clone()).collect::<Vec<_>>(),
            path.iter().map(|c| c["id"].clone()).collect::<Vec<_>>()
        );
        // The tagged result verifies and exports exactly.
        env.run_in(&r, &["verify", "--all"]).ok();
        env.run_in(&r, &["fsck"]).ok();
        let file = r.join("v2.ply");
        env.run_in(&r, &["export", "v2", "-o", file.to_str().expect("p")]).ok();
        let hashed = env.run_in(&r, &["hash", file.to_str().expect("p"), "--json"]);
        assert_eq!(json(hashed.ok())["hash"], merged["result"]);
    }
}

#[test]
fn branch_r_and_a_list_the_remote_tracking_branches() {
    let env = TestEnv::new();
    let a = env.path().join("a");
    history(&env, &a);
    let bare = env.path().join("specimen.git");
    git(&["init", "-q", "--bare", bare.to_str().expect("p")]);
    env.run_in(&a, &["remote", "add", "origin", bare.to_str().expect("p")]).ok();
    env.run_in(&a, &["branch", "team-b", "HEAD~1"]).ok();
    env.run_in(&a, &["push"]).ok();
    env.run_in(&a, &["push", "origin", "team-b"]).ok();
    env.run(&["clone", bare.to_str().expect("p"), "b"]).ok();
    let b = env.path().join("b");
    let ids = |dir: &Path| -> Vec<Value> { log(&env, dir).iter().map(|c| c["id"].clone()).collect() };
    let (tip, before) = (ids(&a)[0].clone(), ids(&a)[1].clone());
    // Plain `branch` lists the local branches only.
    let local = env.run_in(&b, &["branch"]).ok().to_string();
    assert!(local.contains("* main") && !local.contains("origin/"), "{local}");
    let remotes = env.run_in(&b, &["branch", "-r"]).ok().to_string();
    let lines: Vec<&str> = remotes.lines().collect();
    assert_eq!(lines.len(), 2, "{remotes}");
    assert!(lines[0].trim_start().starts_with("origin/main") && lines[0].contains("rotate 4"), "{remotes}");
    assert!(
        lines[1].trim_start().starts_with("origin/team-b") && lines[1].contains("translate 2"),
        "{remotes}"
    );
    let all = env.run_in(&b, &["branch", "-a"]).ok().to_string();
    assert!(
        all.contains("* main")
            && all.contains("remotes/origin/main")
            && all.contains("remotes/origin/team-b")
    );
    let j = json(env.run_in(&b, &["branch", "-r", "--json"]).ok());
    let entries = j["branches"].as_array().expect("branches");
    assert_eq!(entries.len(), 2, "{j}");
    assert_eq!(entries[0]["name"], "origin/main");
    assert_eq!(entries[0]["remote"], "origin");
    assert_eq!(entries[0]["commit"], tip);
    assert_eq!(entries[0]["current"], false);
    assert_eq!(entries[1]["name"], "origin/team-b");
    assert_eq!(entries[1]["commit"], before);
    let j = json(env.run_in(&b, &["branch", "--all", "--json"]).ok());
    let names: Vec<&str> =
        j["branches"].as_array().expect("branches").iter().map(|e| e["name"].as_str().expect("n")).collect();
    assert_eq!(names, ["main", "origin/main", "origin/team-b"]);
    assert!(j["branches"][0].get("remote").is_none(), "a local branch names no remote: {j}");
    // A repository with no remote lists none, and -r takes no name.
    let c = env.path().join("c");
    std::fs::create_dir_all(&c).expect("dir");
    env.run_in(&c, &["init", &fixture("blender/rib").join("base.obj").display().to_string()]).ok();
    assert_eq!(env.run_in(&c, &["branch", "-r"]).ok().trim(), "");
    env.run_in(&b, &["branch", "-r", "x"]).fails(2, "cannot be used");
}

#[test]
fn a_push_moves_the_remote_tracking_branches_it_pushed() {
    let env = TestEnv::new();
    let a = env.path().join("a");
    history(&env, &a);
    let bare = env.path().join("specimen.git");
    git(&["init", "-q", "--bare", bare.to_str().expect("p")]);
    env.run_in(&a, &["remote", "add", "origin", bare.to_str().expect("p")]).ok();
    env.run_in(&a, &["branch", "team-b", "HEAD~1"]).ok();
    assert_eq!(env.run_in(&a, &["branch", "-r"]).ok().trim(), "");
    env.run_in(&a, &["push", "origin", "main"]).ok();
    let tracking = |dir: &Path| -> Vec<(String, Value)> {
        json(env.run_in(dir, &["branch", "-r", "--json"]).ok())["branches"]
            .as_array()
            .expect("branches")
            .iter()
            .map(|e| (e["name"].as_str().expect("n").to_string(), e["commit"].clone()))
            .collect()
    };
    let ids: Vec<Value> = log(&env, &a).iter().map(|c| c["id"].clone()).collect();
    assert_eq!(tracking(&a), [("origin/main".to_string(), ids[0].clone())]);
    env.run_in(&a, &["push", "origin", "team-b"]).ok();
    assert_eq!(
        tracking(&a),
        [("origin/main".to_string(), ids[0].clone()), ("origin/team-b".to_string(), ids[1].clone())]
    );
    // A later commit pushed moves origin/main with it.
    env.run_in(&a, &["pose", "seg5", "--translate", "0,0,0.5", "-m", "later step"]).ok();
    env.run_in(&a, &["push"]).ok();
    let tip = log(&env, &a)[0]["id"].clone();
    assert_eq!(tracking(&a)[0], ("origin/main".to_string(), tip.clone()));
    // The text listing agrees with the JSON.
    let text = env.run_in(&a, &["branch", "-r"]).ok().to_string();
    assert!(text.contains("origin/main") && text.contains("origin/team-b"), "{text}");
}

#[test]
fn remote_urls_relic_cannot_reach_are_refused_naming_them() {
    let env = TestEnv::new();
    let a = env.path().join("a");
    history(&env, &a);
    // A transport relic has not is refused when it is added, naming the URL.
    for bad in ["ftp://host/x", "", "file://relative/x", ":path", "host:"] {
        env.run_in(&a, &["remote", "add", "bad", bad]).fails(2, bad);
    }
    env.run_in(&a, &["remote", "add", "bad", "ftp://host/x"]).fails(2, "ftp://host/x: relic cannot");
    assert_eq!(env.run_in(&a, &["remote"]).ok().trim(), "", "a refused remote was kept");
    for good in ["git@example.org:lab/rib.git", "HTTPS://example.org/rib.git", "ssh://example.org/rib"] {
        env.run_in(&a, &["remote", "add", "good", good]).ok();
        env.run_in(&a, &["remote", "remove", "good"]).ok();
    }
    // A path that is not there is named, exit 2, before anything is written.
    let missing = env.path().join("no").join("such.git");
    let m = missing.to_str().expect("p");
    env.run_in(&a, &["remote", "add", "origin", m]).ok();
    let before = std::fs::read_dir(a.join(".relic")).expect("dir").count();
    env.run_in(&a, &["push"]).fails(2, &format!("{m} does not exist"));
    env.run_in(&a, &["fetch"]).fails(2, &format!("{m} does not exist"));
    env.run_in(&a, &["pull"]).fails(2, &format!("{m} does not exist"));
    assert!(!a.join(".relic").join("git").exists(), "a refused push made the mapping repository");
    assert_eq!(std::fs::read_dir(a.join(".relic")).expect("dir").count(), before);
    env.run(&["clone", m, "c1"]).fails(2, &format!("{m} does not exist"));
    assert!(!env.path().join("c1").exists());
    env.run(&["clone", &format!("file://{m}"), "c2"]).fails(2, "does not exist");
    // A folder or a file that holds no git repository is named too.
    let plain = env.path().join("plain");
    std::fs::create_dir(&plain).expect("dir");
    env.run_in(&a, &["remote", "add", "plain", plain.to_str().expect("p")]).ok();
    env.run_in(&a, &["push", "plain"]).fails(2, "plain is not a git repository");
    env.run(&["clone", "ftp://host/x", "c3"]).fails(2, "ftp://host/x");
    assert!(!env.path().join("c3").exists());

    // A remote whose pack is damaged: git's message once, not once per link of the chain.
    let bare = env.path().join("specimen.git");
    git(&["init", "-q", "--bare", bare.to_str().expect("p")]);
    env.run_in(&a, &["remote", "add", "bare", bare.to_str().expect("p")]).ok();
    env.run_in(&a, &["push", "bare"]).ok();
    let pack = std::fs::read_dir(bare.join("objects").join("pack"))
        .expect("packs")
        .map(|e| e.expect("entry").path())
        .find(|p| p.extension().is_some_and(|e| e == "pack"))
        .expect("a pack");
    let mut bytes = std::fs::read(&pack).expect("pack");
    let mid = bytes.len() / 2;
    for b in &mut bytes[mid..mid + 64] {
        *b ^= 0xff;
    }
    let mut perms = std::fs::metadata(&pack).expect("meta").permissions();
    #[allow(clippy::permissions_set_readonly_false)]
    perms.set_readonly(false);
    std::fs::set_permissions(&pack, perms).expect("writable");
    std::fs::write(&pack, &bytes).expect("damage the pack");
    let out = env.run(&["clone", bare.to_str().expect("p"), "damaged"]);
    out.fails(1, "git: ");
    let message = out.stderr.lines().find(|l| l.starts_with("error:")).expect("an error line");
    let parts: Vec<&str> = message.trim_start_matches("error: ").split(": ").collect();
    for (i, p) in parts.iter().enumerate() {
        assert!(!parts[i + 1..].contains(p), "{p:?} is printed twice: {message}");
    }
    assert_eq!(message.matches("class=").count(), 1, "{message}");
    assert!(!env.path().join("damaged").exists());
}

#[test]
fn a_deepen_from_a_path_does_not_claim_0_bytes_for_what_it_brought() {
    let env = TestEnv::new();
    let a = env.path().join("a");
    history(&env, &a);
    let bare = env.path().join("specimen.git");
    git(&["init", "-q", "--bare", bare.to_str().expect("p")]);
    env.run_in(&a, &["remote", "add", "origin", bare.to_str().expect("p")]).ok();
    env.run_in(&a, &["push"]).ok();
    let clone = env.run(&["clone", bare.to_str().expect("p"), "r", "--depth", "1"]);
    clone.ok();
    assert!(fetched_counts(&clone.stderr).2 > 0, "{}", clone.stderr);
    // git's local transport copied the whole history; the deepen reads two commits from that
    // copy without a transfer, and says so instead of "0 bytes received".
    let r = env.path().join("r");
    let deeper = env.run_in(&r, &["fetch", "--deepen", "2"]);
    deeper.ok();
    assert!(deeper.stderr.contains("fetched origin: 2 commit(s)"), "{}", deeper.stderr);
    assert!(!deeper.stderr.contains(" 0 bytes received"), "{}", deeper.stderr);
    assert!(deeper.stderr.contains("already transferred by an earlier fetch"), "{}", deeper.stderr);
    // A fetch that brings nothing new says 0 bytes, which is true.
    env.run_in(&r, &["fetch", "--deepen", "1000"]).ok();
    let again = env.run_in(&r, &["fetch"]);
    again.ok();
    assert!(again.stderr.contains("0 commit(s), 0 object(s), 0 bytes received"), "{}", again.stderr);
    env.run_in(&r, &["verify", "--all"]).ok();
}

#[test]
fn a_push_to_a_bare_repository_whose_head_names_a_missing_branch_points_head_at_it() {
    let env = TestEnv::new();
    let a = env.path().join("a");
    history(&env, &a);
    let bare = env.path().join("specimen.git");
    let b = bare.to_str().expect("p");
    git(&["init", "-q", "--bare", "--initial-branch=master", b]);
    env.run_in(&a, &["remote", "add", "origin", b]).ok();
    let out = env.run_in(&a, &["push"]);
    out.ok();
    assert!(
        out.stderr.contains("origin: HEAD named master, a branch it lacks; it names main now"),
        "{}",
        out.stderr
    );
    assert_eq!(git(&["--git-dir", b, "symbolic-ref", "HEAD"]).trim(), "refs/heads/main");
    // A plain clone, no -b, checks out the tip's relic.json.
    let plain = env.path().join("plain");
    git(&["clone", "-q", b, plain.to_str().expect("p")]);
    let rj = json(&std::fs::read_to_string(plain.join("relic.json")).expect("relic.json checked out"));
    assert_eq!(rj["id"], log(&env, &a)[0]["id"]);
    // Once HEAD names a branch that is there, pushes leave it alone.
    let again = env.run_in(&a, &["push"]);
    again.ok();
    assert!(!again.stderr.contains("HEAD named"), "{}", again.stderr);
    let other = env.path().join("other.git");
    let o = other.to_str().expect("p");
    git(&["init", "-q", "--bare", "--initial-branch=team-b", o]);
    env.run_in(&a, &["branch", "team-b", "HEAD~1"]).ok();
    env.run_in(&a, &["remote", "add", "other", o]).ok();
    env.run_in(&a, &["push", "other", "team-b"]).ok();
    env.run_in(&a, &["push", "other", "main"]).ok();
    assert_eq!(git(&["--git-dir", o, "symbolic-ref", "HEAD"]).trim(), "refs/heads/team-b");
}
