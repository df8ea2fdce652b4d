//! The object store: canonical encodings, verification on read, chunking and sharing.

use relic::mesh::{Mesh, result_hash};
use relic::ops::{Delineation, Operation};
use relic::store::*;

fn grid(n: usize, lift: f32) -> Mesh {
    let mut positions = Vec::new();
    for i in 0..n {
        for j in 0..n {
            positions.push([i as f32, j as f32, if i == 0 && j == 0 { lift } else { 0.0 }]);
        }
    }
    let mut triangles = Vec::new();
    for i in 0..n - 1 {
        for j in 0..n - 1 {
            let a = (i * n + j) as u32;
            triangles.push([a, a + n as u32, a + 1]);
            triangles.push([a + 1, a + n as u32, a + n as u32 + 1]);
        }
    }
    Mesh::new(positions, triangles).expect("grid")
}

fn sample_commit() -> Commit {
    Commit {
        version: FORMAT_VERSION,
        parents: vec![CommitId(ObjectId([7; 32]))],
        op: Operation::Delineation(Delineation {
            source: "rib.stl".into(),
            source_blake3: "00".repeat(32),
            source_bytes: 84,
            format: "stl".into(),
            encoding: "binary".into(),
            specimen: None,
            units: "mm".into(),
            vertices: 8,
            triangles: 12,
            welded_corners: Some(36),
        }),
        state: StateId(ObjectId([1; 32])),
        result: relic::mesh::ResultHash([2; 32]),
        author: Signature { name: "A".into(), email: Some("a@example.org".into()) },
        time: Timestamp { seconds: -5, offset_minutes: 60 },
        message: "msg".into(),
        relic_version: "0.1.0".into(),
    }
}

#[test]
fn decode_then_encode_gives_the_same_bytes() {
    let objects = vec![
        Object::Commit(sample_commit()),
        Object::State(State::of_base(MeshId(ObjectId([3; 32])))),
        Object::Chunk(Chunk {
            version: FORMAT_VERSION,
            kind: ChunkKind::Positions,
            count: 1,
            data: vec![0; 12],
        }),
        Object::OpEntry(OpEntry {
            version: FORMAT_VERSION,
            parent: None,
            time: Timestamp { seconds: 1, offset_minutes: 0 },
            author: Signature { name: "A".into(), email: None },
            command: "relic init x.stl".into(),
            updates: vec![RefUpdate {
                name: "HEAD".into(),
                old: None,
                new: Some(RefTarget::Symbolic("refs/heads/main".into())),
            }],
            undoes: None,
            transient: false,
        }),
    ];
    for o in objects {
        let bytes = codec::encode(&o);
        let back = codec::decode(&bytes).expect("decode");
        assert_eq!(back, o);
        assert_eq!(codec::encode(&back), bytes, "{} re-encodes identically", o.type_name());
    }
}

#[test]
fn golden_object_id() {
    // A change of the object encoding changes every commit id: make it a conscious decision.
    let id = codec::id_of(&codec::encode(&Object::Commit(sample_commit())));
    assert_eq!(id.to_hex(), GOLDEN_COMMIT_ID);
}

const GOLDEN_COMMIT_ID: &str = "f03447cd068b5539711239230752e2f7b894fcc37b1973d6135effd63a4f87ff";

#[test]
fn large_meshes_are_chunked_and_unchanged_chunks_shared() {
    let store = MemStore::new();
    let a = grid(400, 0.0); // 160,000 vertices: three position chunks
    let b = grid(400, 1.5); // one vertex moved: only the first position chunk differs
    let ia = write_mesh(&store, &a).expect("write a");
    let count_a = store.list().expect("list").len();
    let ib = write_mesh(&store, &b).expect("write b");
    let count_b = store.list().expect("list").len();
    let oa = read_mesh_object(&store, &ia).expect("a");
    let ob = read_mesh_object(&store, &ib).expect("b");
    assert_eq!(oa.positions.len(), 3);
    assert_eq!(count_b - count_a, 2, "one new position chunk and one mesh object");
    assert_eq!(oa.positions[1..], ob.positions[1..]);
    assert_eq!(oa.triangles, ob.triangles);
    for id in store.list().expect("list") {
        assert!(store.read_bytes(&id).expect("read").len() < 1 << 20, "objects stay under 1 MiB");
    }
    assert_eq!(read_mesh(&store, &ib).expect("read b"), b);
    assert_eq!(result_hash(&read_mesh(&store, &ia).expect("read a")), result_hash(&a));
}

#[test]
fn reads_verify_the_hash() {
    let store = MemStore::new();
    let id = store.write(&Object::Commit(sample_commit())).expect("write");
    let mut bytes = store.read_bytes(&id).expect("read");
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    store.tamper(&id, bytes);
    assert!(matches!(store.read(&id), Err(StoreError::Corrupt { .. })));
    assert!(matches!(store.read(&ObjectId([9; 32])), Err(StoreError::NotFound { .. })));
}

#[test]
fn fs_store_detects_flipped_bytes_on_disk() {
    let dir = tempfile::tempdir().expect("dir");
    let store = FsStore::new(dir.path()).expect("store");
    let id = store.write(&Object::Commit(sample_commit())).expect("write");
    assert!(store.read(&id).is_ok());
    let path = store.path_of(&id);
    let mut bytes = std::fs::read(&path).expect("file");
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(&path, bytes).expect("write");
    let err = store.read(&id).expect_err("flipped byte");
    assert!(err.to_string().contains(&id.to_hex()), "{err}");
    assert_eq!(store.list().expect("list"), vec![id]);
}

#[test]
fn typed_reads_check_the_type() {
    let store = MemStore::new();
    let id = store.write(&Object::Commit(sample_commit())).expect("write");
    let err = read_state(&store, &StateId(id)).expect_err("not a state");
    assert!(matches!(err, StoreError::WrongType { expected: "state", found: "commit", .. }));
}

/// The byte layout documented in schema/objects.md ("A worked object").
#[test]
fn documented_state_encoding() {
    let state = Object::State(State::of_base(MeshId(ObjectId([0xab; 32]))));
    let bytes = codec::encode(&state);
    let mut expected = vec![0x81, 0xa5];
    expected.extend_from_slice(b"State");
    expected.extend_from_slice(&[0x82, 0xa7]);
    expected.extend_from_slice(b"version");
    expected.extend_from_slice(&[0x01, 0xa4]);
    expected.extend_from_slice(b"base");
    expected.extend_from_slice(&[0xc4, 0x20]);
    expected.extend_from_slice(&[0xab; 32]);
    assert_eq!(bytes, expected);
    assert_eq!(bytes.len(), 56);
}
