//! Hostile input: objects that expand without bound, headers that claim more than their data
//! holds, rigs deep or wide enough to break recursive or quadratic code, and remotes that lie.
//! Every refusal is checked for its exit code, its message and that nothing changed.

use crate::common::{TestEnv, fixture, names_in};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

/// Every file under `dir` with its bytes, except the git objects relic fetches into its cache.
pub fn snapshot(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read dir") {
            let p = e.expect("entry").path();
            let rel = p.strip_prefix(dir).expect("under").display().to_string();
            if rel.starts_with(".relic/git/") && !rel.ends_with("relic-map.json") {
                continue;
            }
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(rel, std::fs::read(&p).expect("read"));
            }
        }
    }
    out
}

/// Asserts two snapshots are equal, naming the first file that differs.
#[track_caller]
pub fn assert_unchanged(before: &BTreeMap<String, Vec<u8>>, dir: &Path) {
    let after = snapshot(dir);
    for (k, v) in before {
        assert!(after.get(k) == Some(v), "{k} changed or disappeared");
    }
    for k in after.keys() {
        assert!(before.contains_key(k), "{k} appeared");
    }
}

/// A repository of the small tetrahedron.
fn tet_repo(env: &TestEnv) -> std::path::PathBuf {
    let dir = env.path().join("r");
    std::fs::create_dir(&dir).expect("dir");
    env.run_in(&dir, &["init", fixture("small/tet_le.ply").to_str().expect("p")]).ok();
    dir
}

/// The path of an object file.
fn object_path(repo: &Path, id: &str) -> std::path::PathBuf {
    repo.join(".relic/objects").join(&id[..2]).join(&id[2..])
}

/// A zstd frame that expands to `total` bytes: `head` as a raw block, then RLE blocks of zeros
/// (4 bytes each for 128 KiB), with or without the declared content size.
fn zstd_bomb(head: &[u8], total: u64, declare: bool) -> Vec<u8> {
    let mut f = vec![0x28, 0xb5, 0x2f, 0xfd];
    if declare {
        f.push(0xc0); // 8-byte content size, not single-segment
        f.push(7 << 3); // window 2^17
        f.extend_from_slice(&total.to_le_bytes());
    } else {
        f.push(0x00);
        f.push(7 << 3);
    }
    let block = |last: bool, kind: u32, size: u32| {
        let h = u32::from(last) | (kind << 1) | (size << 3);
        h.to_le_bytes()[..3].to_vec()
    };
    f.extend(block(false, 0, head.len() as u32));
    f.extend_from_slice(head);
    let mut left = total - head.len() as u64;
    while left > 0 {
        let n = left.min(128 << 10);
        left -= n;
        f.extend(block(left == 0, 1, n as u32));
        f.push(0);
    }
    f
}

#[test]
fn a_zstd_bomb_object_is_refused_cheaply() {
    let env = TestEnv::new();
    let dir = tet_repo(&env);
    let head = env.run_in(&dir, &["rev-parse", "HEAD"]).ok().trim().to_string();
    // The bomb names itself a commit, so the limit for commits applies as it streams.
    let mut prefix = vec![0x81, 0xa6];
    prefix.extend_from_slice(b"Commit");
    for declare in [false, true] {
        let bomb = zstd_bomb(&prefix, 4 << 30, declare);
        assert!(bomb.len() < 140_000, "{} bytes", bomb.len());
        std::fs::write(object_path(&dir, &head), &bomb).expect("write");
        let t = Instant::now();
        let out = env.run_in(&dir, &["log"]);
        out.fails(1, &format!("object {head} is corrupt"));
        let expected = if declare { "declares 4294967296 bytes" } else { "expands beyond 16777216 bytes" };
        assert!(out.stderr.contains(expected), "{}", out.stderr);
        assert!(t.elapsed() < Duration::from_secs(10), "took {:?}", t.elapsed());
        let fsck = env.run_in(&dir, &["fsck"]);
        assert_eq!(fsck.code, 1);
        assert!(fsck.stdout.contains(&head) && fsck.stdout.contains(expected), "{}", fsck.stdout);
    }
}

#[test]
fn an_object_claiming_more_elements_than_its_chunks_hold_is_refused() {
    let env = TestEnv::new();
    let dir = tet_repo(&env);
    let mesh =
        relic::mesh::Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]]).expect("m");
    let store = relic::store::MemStore::new();
    let id = relic::store::write_mesh(&store, &mesh).expect("write");
    // Rewrite the mesh object to claim 2^40 vertices over the same chunks.
    let relic::store::Object::Mesh(mut m) = relic::store::ObjectStore::read(&store, &id.0).expect("read")
    else {
        panic!("not a mesh")
    };
    m.vertex_count = 1 << 40;
    let forged = relic::store::ObjectStore::write(&store, &relic::store::Object::Mesh(m)).expect("w");
    let e = relic::store::read_mesh(&store, &relic::store::MeshId(forged)).expect_err("refused");
    assert!(e.to_string().contains("hold 3 elements, it says 1099511627776"), "{e}");
    drop(dir);
}

#[test]
fn a_remesh_header_larger_than_its_data_is_refused_before_allocating() {
    use relic::ops::recon::{ReconData, ReconStep};
    let store = relic::store::MemStore::new();
    let mesh =
        relic::mesh::Mesh::new(vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], vec![[0, 1, 2]]).expect("m");
    let tris = relic::ops::recon::write_add_triangles(&store, &[[0, 1, 2]]).expect("w");
    let ReconData::AddTriangles { triangles, .. } = tris else { panic!() };
    for (vertex_count, runs, needle) in [
        (1u64 << 31, vec![[0u32, 0, 3]], "holds 3 copied and 0 anchored"),
        (3, vec![[0, 0, 3], [1, 0, 2]], "two remesh runs both write vertex 1"),
        (6, vec![[0, 1, 3], [3, 0, 3]], "out of range"),
        (1 << 40, vec![], "out of range"),
    ] {
        let runs = if vertex_count == 1 << 40 { vec![[0, 0, 0]] } else { runs };
        let step = ReconStep {
            kind: relic::ops::recon::ReconKind::Other,
            data: ReconData::Remesh {
                vertex_count,
                runs,
                anchors_count: 0,
                anchors: vec![],
                triangle_count: 1,
                triangles: triangles.clone(),
            },
        };
        let t = Instant::now();
        let e = relic::ops::recon::apply(&store, &step, mesh.clone(), None).expect_err("refused");
        assert!(e.to_string().contains(needle), "{vertex_count}: {e}");
        assert!(t.elapsed() < Duration::from_secs(2));
    }
}

/// A relic rig file of `n` segments along X; `chain`: each the child of the one before.
fn rig_file(n: usize, chain: bool) -> String {
    let mut segs = Vec::with_capacity(n);
    for i in 0..n {
        let x = i as f32;
        let parent = if chain && i > 0 { format!(r#","parent":"s{}""#, i - 1) } else { String::new() };
        segs.push(format!(r#"{{"name":"s{i}","head":[{x},0,0],"tail":[{},0,0]{parent}}}"#, x + 1.0));
    }
    format!(r#"{{"format":"relic-rig","version":1,"segments":[{}]}}"#, segs.join(","))
}

#[test]
fn a_rig_50000_segments_deep_imports_without_overflowing_the_stack() {
    let env = TestEnv::new();
    let dir = tet_repo(&env);
    let file = env.path().join("deep.json");
    std::fs::write(&file, rig_file(50_000, true)).expect("write");
    let t = Instant::now();
    env.run_in(&dir, &["rig", "import", file.to_str().expect("p")]).ok();
    eprintln!("50,000-deep rig import: {:?}", t.elapsed());
    let show = env.run_in(&dir, &["--json", "show"]).ok().to_string();
    assert!(show.contains("rig-import"), "{show}");
    // A cycle anywhere in a deep rig is still found, and named.
    let cyclic = rig_file(50_000, true).replacen(
        r#""name":"s0","head":[0,0,0],"tail":[1,0,0]"#,
        r#""name":"s0","head":[0,0,0],"tail":[1,0,0],"parent":"s49999""#,
        1,
    );
    std::fs::write(&file, cyclic).expect("write");
    let before = snapshot(&dir);
    env.run_in(&dir, &["rig", "import", file.to_str().expect("p")]).fails(2, "form a cycle of parents");
    assert_unchanged(&before, &dir);
}

#[test]
fn a_rig_of_100000_unparented_segments_imports_in_linear_time() {
    let env = TestEnv::new();
    let dir = tet_repo(&env);
    let file = env.path().join("wide.json");
    std::fs::write(&file, rig_file(100_000, false)).expect("write");
    let t = Instant::now();
    env.run_in(&dir, &["rig", "import", file.to_str().expect("p")]).ok();
    let took = t.elapsed();
    eprintln!("100,000-segment rig import: {took:?}");
    // Quadratic ordering took 40 s; linear work is well under a second of CPU (the bound
    // leaves room for a loaded machine and the unoptimised test build).
    assert!(took < Duration::from_secs(20), "took {took:?}");
}

// ---------------------------------------------------------------------------------------------
// Hostile remotes: a history pushed to a bare repository, then rewritten there as an attacker
// would; every fetch and clone of the forgery is refused, naming the git commit and the path,
// and leaves the local repository exactly as it was.

fn git(args: &[&str]) -> String {
    let out = std::process::Command::new("git").args(args).output().expect("git");
    assert!(out.status.success(), "git {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A rigged rib with two pose steps in `a`, pushed to `bare`, cloned to `b`, then one more step
/// pushed: `b` is one commit behind. Returns the good tip's git id.
fn shared_history(env: &TestEnv) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf, git2::Oid) {
    let a = env.path().join("a");
    std::fs::create_dir_all(&a).expect("dir");
    let f = fixture("blender/rib");
    let d = |n: &str| f.join(n).display().to_string();
    env.run_in(&a, &["init", &d("base.obj")]).ok();
    env.run_in(&a, &["rig", "import", "--format", "blender", &d("rig.json")]).ok();
    env.run_in(&a, &["weights", "import", "--format", "blender", &d("weights.json")]).ok();
    env.run_in(&a, &["pose", "seg2", "--translate", "0,1,0", "-m", "translate 2"]).ok();
    let bare = env.path().join("bare.git");
    git(&["init", "-q", "--bare", bare.to_str().expect("p")]);
    env.run_in(&a, &["remote", "add", "origin", bare.to_str().expect("p")]).ok();
    env.run_in(&a, &["push"]).ok();
    env.run(&["clone", bare.to_str().expect("p"), "b"]).ok();
    env.run_in(&a, &["pose", "seg4", "--rotate", "Z:8", "-m", "rotate 4"]).ok();
    env.run_in(&a, &["push"]).ok();
    let repo = git2::Repository::open_bare(&bare).expect("bare");
    let tip = repo.refname_to_id("refs/heads/main").expect("main");
    (a, env.path().join("b"), bare, tip)
}

/// A blob of `tree` at `path` (`a/b/c`).
fn blob_at(repo: &git2::Repository, tree: &git2::Tree, path: &str) -> Vec<u8> {
    let e = tree.get_path(Path::new(path)).expect("path");
    repo.find_blob(e.id()).expect("blob").content().to_vec()
}

/// `tree` with the file at `path` (two folders deep at most) set to `blob` (or removed).
fn with_file(repo: &git2::Repository, tree: &git2::Tree, path: &str, blob: Option<git2::Oid>) -> git2::Oid {
    let parts: Vec<&str> = path.splitn(2, '/').collect();
    let mut tb = repo.treebuilder(Some(tree)).expect("tb");
    if parts.len() == 1 {
        match blob {
            Some(b) => tb.insert(parts[0], b, 0o100644).map(|_| ()).expect("insert"),
            None => tb.remove(parts[0]).expect("remove"),
        }
    } else {
        let sub = match tree.get_name(parts[0]) {
            Some(e) => repo.find_tree(e.id()).expect("tree"),
            None => repo.find_tree(repo.treebuilder(None).expect("tb").write().expect("w")).expect("t"),
        };
        let new = with_file(repo, &sub, parts[1], blob);
        tb.insert(parts[0], new, 0o040000).expect("insert");
    }
    tb.write().expect("write")
}

/// Points the bare repository's main at a rewrite of `tip` (new tree, parents, message).
fn forge(
    bare: &Path,
    tip: git2::Oid,
    change: impl FnOnce(&git2::Repository, &git2::Commit) -> (git2::Oid, Vec<git2::Oid>, String),
) -> git2::Oid {
    let repo = git2::Repository::open_bare(bare).expect("bare");
    let c = repo.find_commit(tip).expect("tip");
    let (tree, parents, message) = change(&repo, &c);
    let tree = repo.find_tree(tree).expect("tree");
    let parents: Vec<git2::Commit> = parents.iter().map(|p| repo.find_commit(*p).expect("p")).collect();
    let refs: Vec<&git2::Commit> = parents.iter().collect();
    let id = repo.commit(None, &c.author(), &c.committer(), &message, &tree, &refs).expect("commit");
    repo.reference("refs/heads/main", id, true, "forge").expect("ref");
    id
}

fn relic_json(repo: &git2::Repository, c: &git2::Commit) -> serde_json::Value {
    serde_json::from_slice(&blob_at(repo, &c.tree().expect("t"), "relic.json")).expect("json")
}

/// Fetch in `b` is refused with `needles` in the message and `b` does not change; a fresh
/// clone is refused too and leaves nothing behind.
#[track_caller]
fn refused(env: &TestEnv, b: &Path, bare: &Path, needles: &[&str]) {
    let before = snapshot(b);
    let out = env.run_in(b, &["fetch"]);
    out.fails(1, "refused");
    for n in needles {
        assert!(out.stderr.contains(n), "fetch: stderr lacks {n:?}:\n{}", out.stderr);
    }
    assert_unchanged(&before, b);
    let target = env.path().join("fresh");
    let out = env.run(&["clone", bare.to_str().expect("p"), "fresh"]);
    assert_eq!(out.code, 1, "clone: {}", out.stderr);
    assert!(out.stderr.contains("refused"), "{}", out.stderr);
    assert!(!target.exists(), "a refused clone leaves nothing behind");
}

#[test]
fn forged_histories_are_refused_before_any_ref_moves() {
    let env = TestEnv::new();
    let (a, b, bare, tip) = shared_history(&env);
    let repo = git2::Repository::open_bare(&bare).expect("bare");
    let good = repo.find_commit(tip).expect("tip");
    let parent = good.parent_id(0).expect("parent");
    let rj = relic_json(&repo, &good);
    let hex = |v: &serde_json::Value| v.as_str().expect("id").to_string();
    let path_of = |h: &str| format!("objects/{}/{}", &h[..2], &h[2..]);

    // 1. A tampered copy of an object every tree holds (the base mesh), where the older trees
    //    and the local store have the good copy.
    let parent_commit = repo.find_commit(parent).expect("p");
    let rig_path = {
        // Any object shared by the parent's and the tip's trees.
        let mut shared = None;
        let pt = parent_commit.tree().expect("t");
        let tt = good.tree().expect("t");
        tt.walk(git2::TreeWalkMode::PreOrder, |root, e| {
            let p = format!("{root}{}", e.name().unwrap_or(""));
            if shared.is_none()
                && p.starts_with("objects/")
                && p.len() == 8 + 3 + 62
                && pt.get_path(Path::new(&p)).is_ok()
            {
                shared = Some(p);
            }
            git2::TreeWalkResult::Ok
        })
        .expect("walk");
        shared.expect("a shared object")
    };
    let mut bytes = blob_at(&repo, &good.tree().expect("t"), &rig_path);
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    let forged_blob = repo.blob(&bytes).expect("blob");
    let f = forge(&bare, tip, |r, c| {
        (
            with_file(r, &c.tree().expect("t"), &rig_path, Some(forged_blob)),
            vec![parent],
            c.message().expect("m").into(),
        )
    });
    refused(&env, &b, &bare, &[&format!("git commit {f}"), &rig_path, "does not hash to its name"]);

    // 2. The tip rewritten without its parent: here the parent is known, so the parents differ;
    //    a fresh clone lacks it altogether.
    let f = forge(&bare, tip, |_, c| (c.tree_id(), vec![], c.message().expect("m").into()));
    refused(&env, &b, &bare, &[&format!("git commit {f}"), "its git parents are []"]);
    let out = env.run(&["clone", bare.to_str().expect("p"), "fresh"]);
    out.fails(1, &format!("parent {} of commit {} is missing", hex(&rj["parents"][0]), hex(&rj["id"])));

    // 3. relic.json edited: op, author, state — each is compared with the commit object.
    for (field, value) in [
        ("op", serde_json::json!({"kind": "pose", "changes": []})),
        ("author", serde_json::json!("Someone Else <x@example.org>")),
        ("state", rj["parents"][0].clone()),
        ("message", serde_json::json!("a different story")),
    ] {
        let mut edited = rj.clone();
        edited[field] = value;
        let blob = repo.blob(&serde_json::to_vec_pretty(&edited).expect("json")).expect("blob");
        let f = forge(&bare, tip, |r, c| {
            (
                with_file(r, &c.tree().expect("t"), "relic.json", Some(blob)),
                vec![parent],
                c.message().expect("m").into(),
            )
        });
        refused(&env, &b, &bare, &[&format!("git commit {f}"), "relic.json disagrees", field]);
    }

    // 4. The git message differs from the relic commit's.
    let f = forge(&bare, tip, |_, c| (c.tree_id(), vec![parent], "rotate 4 (edited)".into()));
    refused(&env, &b, &bare, &[&format!("git commit {f}"), "its message differs"]);

    // 5. An object that hashes to its name but does not decode.
    let junk = b"\x81\xa6Commit\x93\x01\x02".to_vec();
    let junk_id = blake3::hash(&junk).to_hex().to_string();
    let blob = repo.blob(&junk).expect("blob");
    let f = forge(&bare, tip, |r, c| {
        (
            with_file(r, &c.tree().expect("t"), &path_of(&junk_id), Some(blob)),
            vec![parent],
            c.message().expect("m").into(),
        )
    });
    refused(&env, &b, &bare, &[&format!("git commit {f}"), &path_of(&junk_id), "does not decode"]);

    // 6. An object the commit does not reach, and one it needs removed.
    let f = forge(&bare, tip, |r, c| {
        (with_file(r, &c.tree().expect("t"), &rig_path, None), vec![parent], c.message().expect("m").into())
    });
    refused(&env, &b, &bare, &[&format!("git commit {f}"), &rig_path, "is missing"]);

    // 7. A blob larger than any object relic writes is refused before it is read whole.
    let huge = vec![0u8; (128 << 20) + 1];
    let blob = repo.blob(&huge).expect("blob");
    drop(huge);
    let name = "ff".repeat(32);
    forge(&bare, tip, |r, c| {
        (
            with_file(r, &c.tree().expect("t"), &path_of(&name), Some(blob)),
            vec![parent],
            c.message().expect("m").into(),
        )
    });
    // From a folder, its header is read before the transfer packs it (packing reads an object
    // whole): refused there, naming it.
    refused(
        &env,
        &b,
        &bare,
        &[&format!("holds a git blob {blob} of 134217729 bytes, more than relic ever writes")],
    );

    // 8. A nested operation-log ref is refused before anything moves.
    repo.reference("refs/heads/main", tip, true, "restore").expect("ref");
    repo.reference("refs/relic/oplog/a/b", tip, true, "nested").expect("ref");
    refused(&env, &b, &bare, &["refs/relic/oplog/a/b"]);
    repo.find_reference("refs/relic/oplog/a/b").expect("r").delete().expect("delete");

    // The good history still fetches, and b proves it.
    env.run_in(&b, &["fetch"]).ok();
    env.run_in(&b, &["verify", "--all"]).ok();
    env.run_in(&b, &["fsck"]).ok();
    drop(a);
}

#[test]
fn a_server_that_never_answers_times_out() {
    let env = TestEnv::new();
    let dir = tet_repo(&env);
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let port = listener.local_addr().expect("addr").port();
    // Accept every connection and hold it open, never reading or writing.
    std::thread::spawn(move || {
        let mut held = Vec::new();
        for s in listener.incoming() {
            match s {
                Ok(s) => held.push(s),
                Err(_) => break,
            }
        }
    });
    let url = format!("git://127.0.0.1:{port}/rib.git");
    env.run_in(&dir, &["remote", "add", "slow", &url]).ok();
    let before = snapshot(&dir);
    let t = Instant::now();
    let out = env.run_in(&dir, &["fetch", "slow", "--timeout", "2"]);
    let took = t.elapsed();
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(out.stderr.contains("timed out"), "{}", out.stderr);
    assert!(took < Duration::from_secs(30), "took {took:?}");
    assert_unchanged(&before, &dir);
    let out = env.run(&["clone", &url, "c", "--timeout", "2"]);
    assert_eq!(out.code, 1, "{}", out.stderr);
    assert!(out.stderr.contains("timed out"), "{}", out.stderr);
    assert!(!env.path().join("c").exists());
    env.run_in(&dir, &["fetch", "slow", "--timeout", "0"]).fails(2, "--timeout 0");
}

/// A folder remote's ref whose name git refuses (`refs/tags/a..b`, packed or loose) is left
/// out of a clone as of a fetch, with a warning naming it; a ref to an object the remote
/// lacks, or to a blob, is refused naming the ref and the remote (exit 2): a fetch changes
/// nothing, and a clone leaves no repository, no staged folder, and no folder it made.
#[test]
fn bad_refs_of_a_folder_remote_are_left_out_or_refused_naming_them() {
    let env = TestEnv::new();
    let dir = tet_repo(&env);
    let bare = env.path().join("bare.git");
    let url = bare.to_str().expect("p");
    git(&["init", "-q", "--bare", url]);
    env.run_in(&dir, &["remote", "add", "origin", url]).ok();
    env.run_in(&dir, &["tag", "v1"]).ok();
    env.run_in(&dir, &["push", "--tags"]).ok();
    let tip = git(&["-C", url, "rev-parse", "refs/heads/main"]).trim().to_string();

    // 1. An invalid name, packed, then loose: left out with a warning.
    for (name, file, text) in [
        ("refs/tags/a..b", bare.join("packed-refs"), format!("{tip} refs/tags/a..b\n")),
        ("refs/tags/c..d", bare.join("refs/tags/c..d"), format!("{tip}\n")),
    ] {
        let mut all = std::fs::read_to_string(&file).unwrap_or_default();
        all.push_str(&text);
        std::fs::write(&file, all).expect("write");
        let out = env.run(&["clone", url, "c"]);
        out.ok();
        assert!(out.stderr.contains(&format!("warning: {url} offers \"{name}\"")), "{}", out.stderr);
        let tags = env.run_in(&env.path().join("c"), &["tag"]).ok().to_string();
        assert!(tags.contains("v1") && !tags.contains(".."), "{tags}");
        std::fs::remove_dir_all(env.path().join("c")).expect("rm");
        let out = env.run_in(&dir, &["fetch"]);
        out.ok();
        assert!(out.stderr.contains(&format!("\"{name}\"")), "{}", out.stderr);
    }

    // 2. A branch naming an object the remote lacks, a tag naming a blob.
    let blob = {
        let repo = git2::Repository::open_bare(&bare).expect("bare");
        repo.blob(b"not a commit").expect("blob").to_string()
    };
    let missing = "1".repeat(40);
    for (name, target, needle) in [
        (
            "refs/heads/gone",
            missing.clone(),
            format!("points at git object {missing}, which that repository does not hold"),
        ),
        ("refs/tags/blob", blob.clone(), format!("points at a git blob ({blob}), not a commit")),
    ] {
        std::fs::write(bare.join(name), format!("{target}\n")).expect("write");
        let before = snapshot(&dir);
        let out = env.run_in(&dir, &["fetch"]);
        out.fails(2, &format!("{url}: {name} {needle}"));
        assert_unchanged(&before, &dir);
        // A clone into a folder it makes leaves no folder; into an empty one, an empty one.
        let out = env.run(&["clone", url, "fresh"]);
        out.fails(2, &format!("{url}: {name} {needle}"));
        assert!(!env.path().join("fresh").exists(), "a refused clone left its folder");
        let empty = env.path().join("empty");
        std::fs::create_dir_all(&empty).expect("mkdir");
        env.run(&["clone", url, "empty"]).fails(2, name);
        assert!(names_in(&empty).is_empty(), "a refused clone left {:?}", names_in(&empty));
        std::fs::remove_file(bare.join(name)).expect("rm");
    }
    env.run(&["clone", url, "good"]).ok();
    env.run_in(&env.path().join("good"), &["verify", "--all"]).ok();
}
