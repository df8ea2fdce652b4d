//! Hostile input: objects that expand without bound, headers that claim more than their data
//! holds, rigs deep or wide enough to break recursive or quadratic code, and remotes that lie.
//! Every refusal is checked for its exit code, its message and that nothing changed.

use crate::common::{TestEnv, fixture};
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
