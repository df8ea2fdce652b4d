//! The repository through the library: revisions, compare-and-swap ref moves, the operation
//! log, verify and fsck.

use crate::common::fixture;
use relic::mesh::Mesh;
use relic::ops::{Delineation, Operation};
use relic::repo::{CommandContext, RefChange, Repo, RepoError};
use relic::store::{self, CommitId, ObjectStore, RefTarget, Signature, State, Timestamp};

fn ctx(n: i64) -> CommandContext {
    CommandContext {
        author: Signature { name: "Lab".into(), email: None },
        time: Timestamp { seconds: 1_700_000_000 + n, offset_minutes: 0 },
        command: format!("test step {n}"),
    }
}

fn relic_host() -> String {
    ["/proc/sys/kernel/hostname", "/etc/hostname"]
        .iter()
        .find_map(|p| std::fs::read_to_string(p).ok())
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

fn delineation(mesh: &Mesh) -> Delineation {
    Delineation {
        source: "cube.stl".into(),
        source_blake3: "00".repeat(32),
        source_bytes: 0,
        format: "stl".into(),
        encoding: "binary".into(),
        specimen: None,
        units: "mm".into(),
        vertices: mesh.vertex_count() as u64,
        triangles: mesh.triangle_count() as u64,
        welded_corners: None,
    }
}

fn cube(lift: f32) -> Mesh {
    let (m, _) = relic::io::read_mesh(&fixture("small/cube_binary.stl")).expect("cube");
    m.map_positions(|i, p| if i == 0 { [p[0], p[1], p[2] - lift] } else { p }).expect("moved")
}

/// A repository with a chain of four commits (each re-delineates a slightly changed cube).
fn chain() -> (tempfile::TempDir, Repo, Vec<CommitId>) {
    let dir = tempfile::tempdir().expect("dir");
    let m0 = cube(0.0);
    let (repo, c0) = Repo::init(dir.path(), &m0, delineation(&m0), &ctx(0), "delineation").expect("init");
    let mut ids = vec![c0];
    for k in 1..4 {
        let m = cube(k as f32 * 0.25);
        let base = store::write_mesh(repo.store(), &m).expect("mesh");
        let state = State::of_base(base);
        ids.push(
            repo.record(Operation::Delineation(delineation(&m)), &state, &format!("step {k}"), &ctx(k))
                .expect("record"),
        );
    }
    (dir, repo, ids)
}

#[test]
fn revisions_resolve_like_git() {
    let (_dir, repo, ids) = chain();
    assert_eq!(repo.resolve("HEAD").expect("HEAD"), ids[3]);
    assert_eq!(repo.resolve("main").expect("main"), ids[3]);
    assert_eq!(repo.resolve("HEAD~").expect("~"), ids[2]);
    assert_eq!(repo.resolve("HEAD~3").expect("~3"), ids[0]);
    assert_eq!(repo.resolve("main^").expect("^"), ids[2]);
    assert_eq!(repo.resolve("HEAD^^~1").expect("^^~1"), ids[0]);
    assert_eq!(repo.resolve("HEAD^0").expect("^0"), ids[3]);
    let hex = ids[1].0.to_hex();
    assert_eq!(repo.resolve(&hex).expect("full id"), ids[1]);
    assert_eq!(repo.resolve(&hex[..10]).expect("prefix"), ids[1]);
    assert_eq!(repo.resolve(&hex[..10].to_uppercase()).expect("upper-case prefix"), ids[1]);
    for bad in ["HEAD~4", "HEAD^2", "nope", "zzzz", "~1"] {
        assert!(matches!(repo.resolve(bad), Err(RepoError::UnknownRevision { .. })), "{bad}");
    }
    // A merge commit: ^2 is its second parent.
    let head = repo.commit(&ids[3]).expect("commit");
    let mut merge = head.clone();
    merge.parents = vec![ids[3], ids[1]];
    merge.message = "merge".into();
    let m = store::write_commit(repo.store(), &merge).expect("merge");
    repo.transact(
        &[RefChange {
            name: "refs/heads/main".into(),
            expected: Some(RefTarget::Commit(ids[3])),
            new: Some(RefTarget::Commit(m)),
        }],
        &ctx(9),
    )
    .expect("move");
    assert_eq!(repo.resolve("HEAD^2").expect("^2"), ids[1]);
    assert_eq!(repo.resolve("HEAD^2~1").expect("^2~1"), ids[0]);
    let log = relic::history::walk::ancestors(repo.store(), &[m]).expect("log");
    assert_eq!(log.iter().map(|(id, _)| *id).collect::<Vec<_>>(), vec![m, ids[3], ids[2], ids[1], ids[0]]);
}

#[test]
fn ref_moves_are_compare_and_swap_under_a_lock() {
    let (_dir, repo, ids) = chain();
    // A writer that read an old value loses and is told to retry; nothing changes.
    let stale = RefChange {
        name: "refs/heads/main".into(),
        expected: Some(RefTarget::Commit(ids[2])),
        new: Some(RefTarget::Commit(ids[0])),
    };
    let log_before = repo.oplog().expect("oplog").len();
    assert!(matches!(repo.transact(std::slice::from_ref(&stale), &ctx(5)), Err(RepoError::Conflict { .. })));
    assert_eq!(repo.resolve("main").expect("main"), ids[3]);
    assert_eq!(repo.oplog().expect("oplog").len(), log_before);
    // While another live command holds the lock, nobody moves refs: a writer waits, and gives
    // up after its timeout naming the owner.
    let lock = repo.dot_dir().join("lock");
    let owner =
        format!(r#"{{"pid":1,"host":{:?},"start":"","since":0,"command":"relic other"}}"#, relic_host());
    std::fs::write(&lock, owner).expect("lock");
    let hooks =
        relic::txn::Hooks { lock_timeout: std::time::Duration::from_millis(300), ..Default::default() };
    let waiting = repo.clone().with_hooks(hooks);
    let fresh = RefChange { expected: Some(RefTarget::Commit(ids[3])), ..stale };
    let r = waiting.transact(std::slice::from_ref(&fresh), &ctx(6));
    assert!(matches!(&r, Err(RepoError::Locked { owner, .. }) if owner.contains("pid 1 ")), "{r:?}");
    // A lock whose process is gone is broken.
    std::fs::write(&lock, format!(r#"{{"pid":4000000000,"host":{:?},"start":"x","since":0}}"#, relic_host()))
        .expect("lock");
    repo.transact(&[fresh], &ctx(7)).expect("the stale lock is broken");
    assert!(!lock.exists());
    assert_eq!(repo.resolve("main").expect("main"), ids[0]);
}

#[test]
fn every_ref_move_is_in_the_operation_log() {
    let (_dir, repo, ids) = chain();
    let log = repo.oplog().expect("oplog");
    assert_eq!(log.len(), 4, "init and three recorded steps");
    let (_, newest) = &log[0];
    assert_eq!(newest.command, "test step 3");
    assert_eq!(newest.updates[0].name, "refs/heads/main");
    assert_eq!(newest.updates[0].old, Some(RefTarget::Commit(ids[2])));
    assert_eq!(newest.updates[0].new, Some(RefTarget::Commit(ids[3])));
    let (_, first) = &log[3];
    assert!(first.updates.iter().any(|u| u.name == "HEAD" && u.old.is_none()));
}

#[test]
fn verify_and_fsck_pass_on_a_sound_repository() {
    let (_dir, repo, ids) = chain();
    for id in &ids {
        assert!(repo.verify(id).expect("verify").ok());
    }
    let report = repo.fsck().expect("fsck");
    assert!(report.problems.is_empty(), "{:?}", report.problems);
    assert_eq!(report.unreachable, 0);
    assert_eq!(report.by_type.get("commit"), Some(&4));
}

#[test]
fn a_wrong_recorded_result_fails_verification() {
    let (_dir, repo, ids) = chain();
    let mut c = repo.commit(&ids[3]).expect("commit");
    c.result.0[0] ^= 1;
    let forged = store::write_commit(repo.store(), &c).expect("write");
    let v = repo.verify(&forged).expect("verify");
    assert!(!v.ok());
    assert_eq!(v.evaluated, repo.commit(&ids[3]).expect("commit").result);
}

#[test]
fn interrupted_commands_leave_fsck_passing() {
    let (_dir, repo, _ids) = chain();
    // What a kill -9 can leave: a half-written temporary object and an object no ref reaches.
    std::fs::write(repo.store().dir().join("tmp").join("deadbeef-1-2"), b"partial").expect("tmp");
    let orphan = store::write_mesh(repo.store(), &cube(9.0)).expect("orphan");
    let report = repo.fsck().expect("fsck");
    assert!(report.problems.is_empty(), "{:?}", report.problems);
    assert!(report.unreachable >= 1);
    assert!(repo.store().contains(&orphan.0));
}
