//! The stored encoding is frozen: a history that records every kind of step and every kind of
//! object has the same ids on every relic, and objects written by earlier relics still decode.
//!
//! The ids below were computed once and must never change: an id is the blake3 of an object's
//! encoding, so a changed id means that a field, tag or order of a stored type changed and that
//! every existing repository would be read differently. Two things change the recorded history's
//! ids without changing the encoding: a version bump (commits record `relic_version`, so their ids
//! and the operation-log entries' change, and only those), and a change of what relic computes
//! when it records (result hashes, resolved pose matrices). [`every_stored_type_keeps_its_encoding`]
//! tells the two apart: its objects are literal values, so only an encoding change moves them.
//! After a deliberate version bump or computation change, `RELIC_BLESS=1 cargo test --release
//! --test it test_encoding -- --nocapture` prints the new tables.

use crate::common::{TestEnv, fixture};
use relic::store::{FsStore, Object, ObjectId, ObjectStore};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

fn json(out: &str) -> Value {
    serde_json::from_str(out).expect("valid JSON")
}

fn read(p: &Path) -> relic::mesh::Mesh {
    relic::io::read_mesh(p).expect("mesh").0
}

fn write(p: &Path, m: &relic::mesh::Mesh) {
    let format = relic::io::Format::from_path(p).expect("format");
    relic::io::atomic_write(p, |w| relic::io::write_mesh(w, m, format, None)).expect("write");
}

/// Records, on the rib oracle case, one commit of every kind of step. Every path is relative
/// (commands are recorded as typed), so the ids do not depend on where the test runs.
fn record_every_kind(env: &TestEnv) {
    for f in ["base.obj", "rig.json", "weights.json", "steps.json"] {
        std::fs::copy(fixture(&format!("blender/rib/{f}")), env.path().join(f)).expect("copy fixture");
    }
    let run = |args: &[&str]| {
        env.run(args).ok();
    };
    run(&["init", "base.obj", "--name", "rib 1"]);
    run(&["rig", "import", "--format", "blender", "rig.json"]);
    run(&["weights", "import", "--format", "blender", "weights.json"]);
    run(&["pose", "import", "--format", "blender", "steps.json"]);
    run(&["axes", "--anterior", "+X", "--dorsal", "+Z"]);
    run(&["pose", "seg4", "--rotate", "0.2,0.3,1:12.5", "--translate", "1.5,-2,0.25", "--scale", "1.02"]);
    run(&["pose", "seg2", "--rotate", "dorsal:8.2", "--translate", "0,0,-0.6", "--space", "anatomical"]);
    run(&["rig", "add", "extra", "--head", "0,0,30", "--tail", "0,0,40", "--parent", "seg6", "--roll", "15"]);
    run(&["rig", "subdivide", "seg3", "--parts", "3", "--blend", "2"]);
    run(&["weights", "auto", "--blend", "2"]);
    // An edit made elsewhere: one vertex moved, the first triangle taken out (a hole to fill)
    // and a lone triangle added (an island to remove).
    run(&["export", "-o", "cur.ply"]);
    let (mut pos, mut tris) = read(&env.path().join("cur.ply")).into_parts();
    pos[7][0] += 0.25;
    tris.remove(0);
    let n = pos.len() as u32;
    pos.extend([[500.0, 500.0, 500.0], [501.0, 500.0, 500.0], [500.0, 501.0, 500.0]]);
    tris.push([n, n + 1, n + 2]);
    write(&env.path().join("edited.ply"), &relic::mesh::Mesh::new(pos, tris).expect("edited mesh"));
    run(&["commit", "--mesh", "edited.ply", "-m", "sculpt and patch", "--kind", "sculpt"]);
    run(&["fill-holes", "--max-edges", "3"]);
    run(&["remove-islands", "--min-triangles", "3"]);
    run(&["smooth", "--method", "taubin", "--iterations", "2"]);
    run(&["reflect", "--plane", "X=0"]);
    run(&["pose", "seg5", "--translate", "0.5,0,0", "-m", "to revert"]);
    run(&["revert", "HEAD"]);
    run(&["branch", "side"]);
    run(&["pose", "seg1", "--rotate", "Z:3", "-m", "ours"]);
    run(&["switch", "side"]);
    run(&["pose", "seg6", "--rotate", "X:-4", "-m", "theirs"]);
    run(&["switch", "main"]);
    run(&["merge", "side", "-m", "join the lines"]);
}

/// `kind commit state` per commit, oldest first (first parents, then the merged line).
fn commits(env: &TestEnv) -> Vec<String> {
    let log = json(env.run(&["log", "--json"]).ok());
    let mut lines: Vec<String> = log
        .as_array()
        .expect("log")
        .iter()
        .map(|c| {
            let id = c["id"].as_str().expect("id");
            let show = json(env.run(&["show", id, "--json"]).ok());
            format!(
                "{} {} {}",
                c["op"]["kind"].as_str().expect("kind"),
                id,
                show["state"].as_str().expect("state")
            )
        })
        .collect();
    lines.reverse();
    lines
}

/// Every object of the repository by kind: their number and the blake3 of their sorted ids.
fn objects(env: &TestEnv) -> BTreeMap<&'static str, (usize, String)> {
    let store = FsStore::new(env.path().join(".relic/objects")).expect("store");
    let mut by_kind: BTreeMap<&'static str, Vec<ObjectId>> = BTreeMap::new();
    for id in store.list().expect("list") {
        let kind = match store.read(&id).expect("object") {
            Object::Chunk(_) => "chunk",
            Object::Mesh(_) => "mesh",
            Object::State(_) => "state",
            Object::Commit(_) => "commit",
            Object::OpEntry(_) => "op-entry",
            Object::Rig(_) => "rig",
            Object::Weights(_) => "weights",
            Object::Pose(_) => "pose",
        };
        by_kind.entry(kind).or_default().push(id);
    }
    by_kind
        .into_iter()
        .map(|(k, mut ids)| {
            ids.sort();
            let mut h = blake3::Hasher::new();
            for id in &ids {
                h.update(&id.0);
            }
            (k, (ids.len(), h.finalize().to_hex().to_string()))
        })
        .collect()
}

const GOLDEN_COMMITS: &[&str] = &[
    "delineation 7ac131f9b9c3613617583325ceac758b3d6fd361fcba744f4f7222994cc3e7cf 900b33681ed58ec1b8ea9c3eee01ee8d281c489817dce2c7313a823f1fa9d741",
    "rig-import 26dd92720ba8a7b212f35987f03cb516ec8642a9237ebce03977f85d8665943c 354b85bd88f0d3ef4fef77652a5032fbbdcb2276cffc53926e8b005649166481",
    "weights-import 3133e199d602ef0aa18f154b8c93498a81d4060c3805af9ab7c5647ea9ce955c 3fadcffa77612b9b0d7b1da6af80b458edb28893d4fe89893dcacf0e86b32ab4",
    "pose-import bfa7159318325fc73428372b6b93088a9bfc27bbddec89d51559644673436fce a896d008f0b20d788f6b4b20e1a0651337c9efde7e13c9489865734a26999924",
    "pose-import a905dee30b4c05ed252f9e14e37fa3f8a1da07d17b43a009a4c4cfea93f06575 4bc2547d5996e48aca38b73f09c94363f93c4db214f264b01e5dd50f360c835b",
    "pose-import 48718bbfbe1a971b8a42ef86e2b219c3aaef4cc7e655a7b95b9dfb8d1a35c8e3 e1b0cacc652ff5d8b09abf4a1d603d3b1975f6de742cb3bfb12fd6151d09f8ef",
    "pose-import f37eb18d080d4e78810fd1aee08165914368e9e536c32a94e4c0d76c08a6c109 25d0197ca6bf1bf541ddacc2edb4150c62ff5cab5edc8eeb98b6aa01d6a7579b",
    "pose-import 6d8cb6bac899b33b95ae22fccba293ffcad02fed81a6d14802ea6a3884e75241 ebf19b5fdb1909a67c0b72528cb3355ced7d6363930bbfceae859761770629c4",
    "pose-import 477157517642a8f3bab7d425253e782582167312ba27876c6a265dce6a9b892a f6ed85dd5d245e1caa22a9aab04d59ec62f81fcfcaaba346f2257cd28920b1fb",
    "axes 12115ff77c469fb7cd09482c3b7f030924b0221895b064c8d5c1164ea7131639 49c42203b91c7dd547bc593f52d3d609050e8de14cf19f3e7d12f90d05858e95",
    "pose a503d4df0034b24b82b15e1eae17687aa72e704f43dd487deeb0dd2f107d86e6 785e693fa3e193d9aac55ec457dab1416446998fe7f9bc53d77dc07bd848d39e",
    "pose e91a60c602a257429109d5e6da7c641c81b2fced790cbebc2fc3a75f11560eeb 91af473f5c2f591cdcbf95884682576a456e7a21bb3fef49302e8155969662b6",
    "rig-add e89523e8fc07b6a82dfa40bfa64c3975d0d072fc5e83934c7d9b87f2596565ca 83ab829f21a6b165126cfa6c78d782f3e8e5967b2800ccbb87dbbd7f72de3d7a",
    "rig-subdivide c79b7e4cc600697547d3dfc7a3b6c6d677c7d581cf92b6336c7f6134086287b1 ee51a449b4b3a8a439e676a6ebb7bf37e48155a439a1b7af02907fc385a229d8",
    "weights-auto 67df4af0c35f4ea1a8d79fc4cdd78e91f0dd5be80cb008df98b74d25d201cd67 dabad6fa460861562a7478e80f2a1c7c4ee4c032ed35c3de8bf9b6558a01c8c9",
    "commit-mesh d4001e60109eb76e7c32acd2dcdac9b3d089e794cb412afa691cada48a8e7385 f7f78689358091d1651091f6b06a9c5e9f6665e6b447ccdd5c135d2ebe5fb44a",
    "fill-holes 2cbff5dd29a49a623f8bf2a9273492430049fcc872ff1e80b738ab98f350a57d 71f03954a6d72b3b6f89387d3d612fc261c79770d4328c0d26ea7be08bd8a3fa",
    "remove-islands 8d5fcc6c9c56ccdbf01b836e05f1f52f29f67bbbddc40a09ac39e0805649c186 8fd9014db7598a691b8a0453b63125e84122b4b46394655162cec10a5844421b",
    "smooth 992ec97e9b9f00d5b4bd05af8bcbc6dbe3d4f0814d79dc185cc03b2f65c7d8a0 8f2e747cf64ba1d66dd7f1ff7e7e76a8de3277d924a4e66b12751387a83698e8",
    "reflect f96f151ea6eacbb28d8bec7a9c7eb6d4d1e32f5d926df4f6ea3f92684318597d 004168100e31c1ec6c3845ed046d2b92d8191b651d1d82c7aab5ab250cd45964",
    "pose 6b5449ba26721de4f277273669c5945b6bb6f31afdce14fb62c2919a2f324bd5 016339d54576ec1de06a23b93e2e06b968e49a961434d0fbdb0a830de4e8ca43",
    "revert 8a3e091725026278a7d37115a567e13ace757a18b3e6833ac98448526252e058 004168100e31c1ec6c3845ed046d2b92d8191b651d1d82c7aab5ab250cd45964",
    "pose 68381d266941d3b6d5da3bce22ddda9bae44dab9d870412de5854ca2fc9f13a1 50cfc3d403711d171d7cecfa7bc14806ec02c5c352b52a12299c0587e17b94e3",
    "pose 10cf561dbbc8c352de513ba9688e31572689fc5c809b25a3bcf56916f12be283 50fa960c4b056d7ec1a0c41c73b9f5ee5dc6cb4ae3f18c385069dd04318743a0",
    "merge 9bad73bca7e1600d65a960f8dc25aa7b09eab5c1e9c6c2b8faa9bde7f2072584 c3e73685da536cdac1c1d3ab996db14430076e818a826654fc7397b4fa3c2a2e",
];

const GOLDEN_OBJECTS: &[(&str, usize, &str)] = &[
    ("chunk", 25, "d7270eb2d67803284f08e3e93f1c158e701b67b63bd62c37fa062e64bdb97aa0"),
    ("commit", 25, "a3866233e4300250cb1caebdc94d343d46f4ed03f8558fca08059bf7006091e7"),
    ("mesh", 1, "b5da81c087255242dc25b21e15a3fe60ebf6d8694567c2524770224e9031d375"),
    ("op-entry", 23, "abad799b2f3928ed3d00e7c23f46cb5c0a59793b2e4613b497947887313ef926"),
    ("pose", 15, "c0e6bee4027d2980dab4b79c0fc2537d8a7af2825ffadadf77b5fd750a3cfc09"),
    ("rig", 3, "6866768211919c804720c5527bcd0b04bc0078c20be9f255a096442d441e7aeb"),
    ("state", 24, "baf3ac5520e8b4455cfb77ad8d0282983f1dde5d51ca3e40e2b701e23bd0a0f1"),
    ("weights", 3, "a5325a7f619aa9bccc52c8ba18ed9bd1e7844856931f005161de99df6ed2b45f"),
];

/// blake3 of `relic log --json` of the history: the JSON of every kind of step, byte for byte.
const GOLDEN_LOG_JSON: &str = "6682253e94b7460dfdcf1490531f2edbfde6f4fdd3da061ff6718b9b074976e0";

#[test]
fn a_history_of_every_kind_keeps_its_ids() {
    let env = TestEnv::new();
    record_every_kind(&env);
    let commits = commits(&env);
    let objects = objects(&env);
    let log_json = blake3::hash(env.run(&["log", "--json"]).ok().as_bytes()).to_hex().to_string();
    if std::env::var_os("RELIC_BLESS").is_some() {
        println!("const GOLDEN_COMMITS: &[&str] = &[");
        for c in &commits {
            println!("    {c:?},");
        }
        println!("];\n\nconst GOLDEN_OBJECTS: &[(&str, usize, &str)] = &[");
        for (k, (n, h)) in &objects {
            println!("    ({k:?}, {n}, {h:?}),");
        }
        println!("];\n\nconst GOLDEN_LOG_JSON: &str = {log_json:?};");
        return;
    }
    // Every kind of step and object is in the history.
    let kinds: std::collections::BTreeSet<&str> =
        commits.iter().map(|c| c.split(' ').next().expect("kind")).collect();
    for kind in [
        "delineation",
        "rig-import",
        "rig-add",
        "rig-subdivide",
        "weights-import",
        "weights-auto",
        "pose",
        "pose-import",
        "axes",
        "commit-mesh",
        "fill-holes",
        "smooth",
        "remove-islands",
        "reflect",
        "revert",
        "merge",
    ] {
        assert!(kinds.contains(kind), "no {kind} step in the history");
    }
    assert_eq!(objects.len(), 8, "every kind of object: {:?}", objects.keys());
    let golden_commits: Vec<String> = GOLDEN_COMMITS.iter().map(|s| s.to_string()).collect();
    assert_eq!(
        commits, golden_commits,
        "commit or state ids changed: a stored type's encoding changed (or, for commits only, \
         relic's version: see the top of this file)"
    );
    let golden_objects: BTreeMap<&str, (usize, String)> =
        GOLDEN_OBJECTS.iter().map(|&(k, n, h)| (k, (n, h.to_string()))).collect();
    assert_eq!(objects, golden_objects, "object ids changed: a stored type's encoding changed");
    assert_eq!(log_json, GOLDEN_LOG_JSON, "`relic log --json` of every kind of step changed");
}

// ---------------------------------------------------------------------------------------------
// The encoding of every stored type, from literal values (no computation involved: a change to
// how relic computes a result or a matrix cannot change these ids, only a change of encoding).

use relic::history::merge::MergeOp;
use relic::ops::{Delineation, Operation, recon, retro};
use relic::store::*;

fn id(n: u8) -> ObjectId {
    ObjectId([n; 32])
}

fn channel(segment: &str) -> relic::rig::Channel {
    relic::rig::Channel {
        segment: segment.into(),
        location: [0.5, -1.25, 2.0],
        rotation_mode: relic::rig::RotationMode::Xzy,
        quaternion: [0.9, 0.1, -0.2, 0.3],
        euler: [0.1, 0.2, 0.3],
        axis_angle: [0.4, 0.0, 0.6, 0.8],
        scale: [1.0, 1.5, 0.75],
    }
}

/// One value of every kind of step, every optional field given. (`rig add` records the segment
/// as given in the rig file's terms; `.into()` keeps this table independent of whether the step
/// stores that type itself or a copy of it.)
#[allow(clippy::useless_conversion)]
fn every_operation() -> Vec<Operation> {
    let s = |x: &str| x.to_string();
    vec![
        Operation::Delineation(Delineation {
            source: s("tibia.stl"),
            source_blake3: s("ab".repeat(32).as_str()),
            source_bytes: 684,
            format: s("stl"),
            encoding: s("binary"),
            specimen: Some(s("MNHN 1")),
            units: s("mm"),
            vertices: 8,
            triangles: 12,
            welded_corners: Some(36),
        }),
        Operation::RigImport(retro::RigImport {
            source: s("rig.json"),
            format: s("blender"),
            source_blake3: s("cd".repeat(32).as_str()),
            segments: vec![s("seg1"), s("seg2")],
            kept_pose: vec![s("seg1")],
        }),
        Operation::RigAdd(retro::RigAdd {
            segment: relic::rig::formats::SegmentFile {
                name: s("extra"),
                head: [0.0, 0.0, 30.0],
                tail: [0.0, 0.0, 40.0],
                roll_deg: 15.0,
                parent: Some(s("seg2")),
                connect: true,
                inherit_rotation: false,
                inherit_scale: relic::rig::InheritScale::FixShear,
                local_location: false,
                deform: false,
            }
            .into(),
        }),
        Operation::RigSubdivide(retro::RigSubdivide {
            segment: s("seg3"),
            parts: 3,
            blend_mm: 2.5,
            new_segments: vec![s("seg3.001"), s("seg3.002"), s("seg3.003")],
        }),
        Operation::WeightsImport(retro::WeightsImport {
            source: s("weights.json"),
            format: s("relic"),
            source_blake3: s("ef".repeat(32).as_str()),
            groups: 2,
            entries: 16,
            unused_groups: vec![s("Group")],
        }),
        Operation::WeightsAuto(retro::WeightsAuto {
            blend_mm: 2.0,
            components: 2,
            vertices_per_segment: vec![
                retro::SegmentVertices { segment: s("seg1"), vertices: 5 },
                retro::SegmentVertices { segment: s("seg2"), vertices: 3 },
            ],
            blended_vertices: 1,
        }),
        Operation::Pose(retro::PoseStep {
            changes: vec![retro::PoseChange {
                segment: s("seg2"),
                space: s("anatomical"),
                translate: Some([1.5, -2.0, 0.25]),
                translate_channel: Some([1.5, 0.25, 2.0]),
                rotate: Some(retro::Rotate {
                    axis_given: s("dorsal"),
                    degrees: 8.2,
                    axis_channel: [0.0, 0.0, 1.0],
                    quaternion: [0.997, 0.0, 0.0, 0.0715],
                }),
                scale: Some([1.02, 1.02, 1.02]),
                channel: channel("seg2"),
            }],
        }),
        Operation::PoseImport(retro::PoseImport {
            source: s("steps.json"),
            format: s("blender"),
            source_blake3: s("01".repeat(32).as_str()),
            step: 3,
            description: Some(s("bend the rib")),
            segments: vec![s("seg4")],
        }),
        Operation::Axes(retro::AxesOp {
            anterior: s("+X"),
            dorsal: s("+Z"),
            lateral: s("-Y"),
            axes: Axes { anterior: [1.0, 0.0, 0.0], dorsal: [0.0, 0.0, 1.0], lateral: [0.0, -1.0, 0.0] },
        }),
        Operation::CommitMesh(recon::CommitMesh {
            source: s("sculpted.ply"),
            source_blake3: s("23".repeat(32).as_str()),
            edit: s("sculpt"),
            representation: s("remesh"),
            vertices: 9,
            triangles: 13,
            moved_vertices: 1,
            added_vertices: 1,
        }),
        Operation::FillHoles(recon::FillHoles {
            max_edges: 8,
            filled: vec![3, 4],
            left: vec![12],
            triangles_added: 3,
        }),
        Operation::Smooth(recon::Smooth {
            method: s("taubin"),
            iterations: 10,
            factor: 0.5,
            mu: Some(-0.53),
            region: Some(s("sphere:0,0,0:5")),
            boundary_kept: true,
            movable_vertices: 7,
            moved_vertices: 6,
        }),
        Operation::RemoveIslands(recon::RemoveIslands {
            min_triangles: 10,
            removed_components: 1,
            removed_triangles: 2,
            removed_vertices: 4,
            kept_components: 1,
        }),
        Operation::Reflect(recon::Reflect {
            plane: s("X=0"),
            normal: [1.0, 0.0, 0.0],
            offset: -0.5,
            cancels_previous: true,
        }),
        Operation::Revert(retro::RevertOp { reverted: CommitId(id(7)), message: s("pose seg4") }),
        Operation::Merge(MergeOp {
            ours: CommitId(id(8)),
            theirs: CommitId(id(9)),
            base: CommitId(id(10)),
            resolved: vec![s("seg4.rotation: theirs")],
        }),
    ]
}

fn commit_of(op: Operation, parents: Vec<CommitId>) -> Commit {
    Commit {
        version: FORMAT_VERSION,
        parents,
        op,
        state: StateId(id(3)),
        result: relic::mesh::ResultHash([4; 32]),
        author: Signature { name: "Test Preparator".into(), email: Some("preparator@example.org".into()) },
        time: Timestamp { seconds: 1_700_000_000, offset_minutes: 60 },
        message: "a step\n\nwith a body".into(),
        relic_version: "0.1.0".into(),
    }
}

/// One object of every kind and shape: `(name, object)`.
fn every_object() -> Vec<(String, Object)> {
    let mut out: Vec<(String, Object)> = Vec::new();
    for (k, op) in every_operation().into_iter().enumerate() {
        let parents = if k == 0 { vec![] } else { vec![CommitId(id(1)), CommitId(id(2))] };
        out.push((format!("commit {}", op.kind()), Object::Commit(commit_of(op, parents))));
    }
    let mut minimal = commit_of(
        Operation::Delineation(Delineation {
            source: "a.ply".into(),
            source_blake3: "00".repeat(32),
            source_bytes: 1,
            format: "ply".into(),
            encoding: "ascii".into(),
            specimen: None,
            units: "mm".into(),
            vertices: 3,
            triangles: 1,
            welded_corners: None,
        }),
        vec![],
    );
    minimal.author.email = None;
    out.push(("commit minimal".into(), Object::Commit(minimal)));
    out.push((
        "chunk".into(),
        Object::Chunk(Chunk {
            version: FORMAT_VERSION,
            kind: ChunkKind::Anchors,
            count: 1,
            data: vec![7; 20],
        }),
    ));
    for kind in
        [ChunkKind::Positions, ChunkKind::Triangles, ChunkKind::Weights, ChunkKind::Offsets, ChunkKind::Pins]
    {
        out.push((
            format!("chunk {kind:?}"),
            Object::Chunk(Chunk { version: FORMAT_VERSION, kind, count: 0, data: vec![] }),
        ));
    }
    out.push((
        "mesh".into(),
        Object::Mesh(MeshObject {
            version: FORMAT_VERSION,
            vertex_count: 70_000,
            triangle_count: 1,
            positions: vec![ChunkId(id(11)), ChunkId(id(12))],
            triangles: vec![ChunkId(id(13))],
        }),
    ));
    let c = |n: u8| vec![ChunkId(id(n))];
    let step = |kind, data| recon::ReconStep { kind, data };
    out.push((
        "state".into(),
        Object::State(State {
            version: FORMAT_VERSION,
            base: MeshId(id(20)),
            rig: Some(RigId(id(21))),
            weights: Some(WeightsId(id(22))),
            pose: Some(PoseId(id(23))),
            axes: Some(Axes {
                anterior: [1.0, 0.0, 0.0],
                dorsal: [0.0, 0.0, 1.0],
                lateral: [0.0, -1.0, 0.0],
            }),
            recon: vec![
                step(
                    recon::ReconKind::Sculpt,
                    recon::ReconData::Displace { count: 2, offsets: c(24), pinned_count: 1, pinned: c(25) },
                ),
                step(recon::ReconKind::Infill, recon::ReconData::AddTriangles { count: 3, triangles: c(26) }),
                step(
                    recon::ReconKind::RemoveIslands,
                    recon::ReconData::Remesh {
                        vertex_count: 9,
                        runs: vec![[0, 0, 8]],
                        anchors_count: 1,
                        anchors: c(27),
                        triangle_count: 13,
                        triangles: c(28),
                    },
                ),
                step(
                    recon::ReconKind::Reflect,
                    recon::ReconData::Reflect { normal: [0.0, 1.0, 0.0], offset: 2.5 },
                ),
                step(
                    recon::ReconKind::Smooth,
                    recon::ReconData::AddTriangles { count: 0, triangles: vec![] },
                ),
                step(recon::ReconKind::Other, recon::ReconData::AddTriangles { count: 0, triangles: vec![] }),
            ],
        }),
    ));
    out.push(("state of a base".into(), Object::State(State::of_base(MeshId(id(20))))));
    out.push((
        "op-entry".into(),
        Object::OpEntry(OpEntry {
            version: FORMAT_VERSION,
            parent: Some(OpEntryId(id(30))),
            time: Timestamp { seconds: 1_700_000_000, offset_minutes: -120 },
            author: Signature { name: "Test Preparator".into(), email: None },
            command: "relic bisect good".into(),
            updates: vec![
                RefUpdate {
                    name: "HEAD".into(),
                    old: Some(RefTarget::Symbolic("refs/heads/main".into())),
                    new: Some(RefTarget::Commit(CommitId(id(31)))),
                },
                RefUpdate {
                    name: "refs/tags/v1".into(),
                    old: None,
                    new: Some(RefTarget::Commit(CommitId(id(32)))),
                },
                RefUpdate {
                    name: "refs/heads/old".into(),
                    old: Some(RefTarget::Commit(CommitId(id(33)))),
                    new: None,
                },
            ],
            undoes: Some(OpEntryId(id(34))),
            transient: true,
        }),
    ));
    out.push((
        "op-entry minimal".into(),
        Object::OpEntry(OpEntry {
            version: FORMAT_VERSION,
            parent: None,
            time: Timestamp { seconds: 0, offset_minutes: 0 },
            author: Signature { name: "a".into(), email: None },
            command: "relic init a.ply".into(),
            updates: vec![],
            undoes: None,
            transient: false,
        }),
    ));
    let m4 = |d: f32| [[d, 0.0, 0.0, 0.0], [0.0, d, 0.0, 0.0], [0.0, 0.0, d, 0.0], [0.5, -0.5, 1.0, 1.0]];
    let segment = |name: &str, parent: Option<&str>| relic::rig::Segment {
        name: name.into(),
        head: [0.0, 0.0, 0.0],
        tail: [0.0, 10.0, 0.0],
        roll: 0.25,
        parent: parent.map(str::to_string),
        connect: parent.is_some(),
        inherit_rotation: parent.is_none(),
        inherit_scale: if parent.is_some() {
            relic::rig::InheritScale::NoneLegacy
        } else {
            Default::default()
        },
        local_location: true,
        deform: parent.is_none(),
    };
    let rest = relic::rig::armature::Rest {
        arm_mat: m4(1.0),
        bone_mat: [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]],
        head_l: [0.0, 1.0, 0.0],
        length: 10.0,
    };
    let rig = relic::rig::Rig {
        segments: vec![segment("seg1", None), segment("seg2", Some("seg1"))],
        armature_world: m4(1.0),
        mesh_world: m4(2.0),
        rest: vec![rest, rest],
        premat: m4(0.5),
        postmat: m4(2.0),
    };
    out.push((
        "rig".into(),
        Object::Rig(RigObject {
            version: FORMAT_VERSION,
            rig: rig.clone(),
            source: Some(Source { file: "rig.json".into(), blake3: "45".repeat(32) }),
        }),
    ));
    out.push((
        "rig without source".into(),
        Object::Rig(RigObject { version: FORMAT_VERSION, rig, source: None }),
    ));
    out.push((
        "weights".into(),
        Object::Weights(WeightsObject {
            version: FORMAT_VERSION,
            vertex_count: 8,
            groups: vec![
                GroupObject { name: "seg1".into(), count: 5, chunks: c(40) },
                GroupObject { name: "seg2".into(), count: 0, chunks: vec![] },
            ],
            source: Some(Source { file: "weights.json".into(), blake3: "67".repeat(32) }),
        }),
    ));
    out.push((
        "pose".into(),
        Object::Pose(PoseObject {
            version: FORMAT_VERSION,
            channels: vec![channel("seg1"), relic::rig::Channel::rest("seg2")],
            pose: vec![m4(1.0), m4(1.5)],
            deform: vec![m4(1.0), m4(0.75)],
        }),
    ));
    out
}

const GOLDEN_OBJECT_IDS: &[(&str, &str)] = &[
    ("commit delineation", "ab54efe1641f5d6d6d3c90f0eb5683d1d1e00ce4611dd0fcfe062e647cbcebb9"),
    ("commit rig-import", "120446cde80f8ba6a8235199fc503ce532b7cf33543b864b5355aaa6e8e45470"),
    ("commit rig-add", "3d9b146f09d84a4e01e4673db1d5d862092b14e905afb7576236109292861c23"),
    ("commit rig-subdivide", "84a00ba091db02c54beaaf28f5259d21237e434747bfcce4da271d7e960425f2"),
    ("commit weights-import", "d29aea159fa76f60d95c377a7f062d08fbbe2e5e6227f9ae3036770fdcf56f20"),
    ("commit weights-auto", "97a660351c5016ee6741968b2b2f33bbdeabf736e5cf26196d15054e7bfe6648"),
    ("commit pose", "851c4d0bf0739cb3cad21281178cc0b0656fbc8785bf98ac572c8f3d81a57532"),
    ("commit pose-import", "aa2b6279d7943c00feae37b1a4daf782a3f7258e5d8d97754e5cd31b9b9c97a7"),
    ("commit axes", "7c134cb1bd0f3bfa9e4a0ebc1b912e12aa91184949e9d28aef20321237106841"),
    ("commit commit-mesh", "bcfd14bb096695e7d99b8cc0f4dd6da96062bd4c76566056a72ae7db2a7e57fe"),
    ("commit fill-holes", "1f9bf9dd8b8a7d1de2d9deb3fd99ad86d4d0a8f634e24641605bf2e21837ae00"),
    ("commit smooth", "c1cdb3ce7004c5ea467d0b198cf9ed2f308d33193ca796747b8d6b87b8a3927e"),
    ("commit remove-islands", "286990e8abf2d27879d0f2adc25431a68adf741b1d9de35239b8686de8cea516"),
    ("commit reflect", "382011dd1dfdfdef60bd1f39d3da01cb42c2f2873e90a795c7ba03893f4bd335"),
    ("commit revert", "ccb2b7a26ef18166bdf6ba620d5eebba25fb7e6099f6f8ce775eeca680d92a56"),
    ("commit merge", "b984601e284787aa592496fb929604fed257d94126dbe6e9ac01cc1d424266f5"),
    ("commit minimal", "4eaba0d207b1c53abc316704ed7ee1dca4d9327fe6188280cdf531ebe73faf9a"),
    ("chunk", "43c0af52b9dcc35c951bfdd9bd3bf1153ca0ed1744516021b3b911febe17781c"),
    ("chunk Positions", "5480933be1adb55c04e8b56fa246d8c86f3bcea31c0ccca50da1e7f00b3b3c07"),
    ("chunk Triangles", "82bd7aea5949eda62fe093fbd17b0ceb09a74c5ac935804560894a686ba8c6d9"),
    ("chunk Weights", "3fe8815438979f1df963262d76f5a6ecca51775b6a76b99f62b4c901babdf8e1"),
    ("chunk Offsets", "52f1c39f46de30d6fba7ba8871471a6896fcdc78c33355c014b5d76e77b3e27f"),
    ("chunk Pins", "abb8deb53c4275b39ca1a3703405958ce7518e1b86978e971bd129391f4dd4e3"),
    ("mesh", "0b8869860c96165645e6b13f7398bfaa76f17c624c63be810aa1cbcc9de4b883"),
    ("state", "51053dc912d2c04a69db4033f28f433bdf57c736b30553f6c9ee64d78517880b"),
    ("state of a base", "aaaf3a69e3f71b462fdbb0bc92c11e4bd26377f423c3988e4537da9321c11561"),
    ("op-entry", "f77411c644bf0455c3084749e059d4209fd8631f8b2943e52347c1c864b32a2e"),
    ("op-entry minimal", "11461c004d757db99a6cc0721f9d62bee0cbba0db698447ce2c767697745b828"),
    ("rig", "06dca66a9734d239d2e61acf6d4c0c1c6f06d0875ccf650c9a5479b0eb3b7161"),
    ("rig without source", "0c0a65281930521a3f4a9ae4a36cc4f533cac99b58d1c2091a22cb6c8ef3712c"),
    ("weights", "b9fce1bbc8b1d88f37a3ef57efeeadca4aa701cef06f94ff92650e451600ced5"),
    ("pose", "da5e7cf7ed1d1525d9cbc19aa455ca593195fb1e046a4af3b4c1815db5ed9369"),
];

#[test]
fn every_stored_type_keeps_its_encoding() {
    let objects = every_object();
    let ids: Vec<(String, String)> = objects
        .iter()
        .map(|(name, obj)| {
            let bytes = codec::encode(obj);
            assert_eq!(&codec::decode(&bytes).expect("decodes"), obj, "{name} round-trips");
            (name.clone(), codec::id_of(&bytes).to_hex())
        })
        .collect();
    if std::env::var_os("RELIC_BLESS").is_some() {
        println!("const GOLDEN_OBJECT_IDS: &[(&str, &str)] = &[");
        for (n, h) in &ids {
            println!("    ({n:?}, {h:?}),");
        }
        println!("];");
        return;
    }
    let golden: Vec<(String, String)> =
        GOLDEN_OBJECT_IDS.iter().map(|&(n, h)| (n.to_string(), h.to_string())).collect();
    assert_eq!(ids, golden, "a stored type's encoding changed: every repository's ids would change");
}

// ---------------------------------------------------------------------------------------------
// Objects written by relic 0.1.0 (fixtures/objects/ID.msgpack: the canonical bytes, before
// compression) still decode, to the same values, and re-encode to the same bytes.

fn fixture_object(hex: &str) -> Object {
    let path = fixture(&format!("objects/{hex}.msgpack"));
    let bytes = std::fs::read(&path).expect("object fixture");
    assert_eq!(codec::id_of(&bytes).to_hex(), hex, "{} hashes to its name", path.display());
    let obj = codec::decode(&bytes).unwrap_or_else(|e| panic!("{} does not decode: {e}", path.display()));
    assert_eq!(codec::encode(&obj), bytes, "{} re-encodes to its bytes", path.display());
    obj
}

#[test]
fn objects_written_by_relic_0_1_0_still_decode() {
    let files: Vec<String> = std::fs::read_dir(fixture("objects"))
        .expect("fixtures/objects")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(files.len(), 8, "{files:?}");
    for f in &files {
        fixture_object(f.strip_suffix(".msgpack").expect("named ID.msgpack"));
    }
    let hex = |x: &ObjectId| x.to_hex();
    let Object::Commit(add) =
        fixture_object("e89523e8fc07b6a82dfa40bfa64c3975d0d072fc5e83934c7d9b87f2596565ca")
    else {
        panic!("not a commit")
    };
    assert_eq!(add.message, "rig add extra");
    assert_eq!(add.author.to_string(), "Test Preparator <preparator@example.org>");
    assert_eq!((add.time.seconds, add.time.offset_minutes), (1_700_000_000, 0));
    assert_eq!(add.relic_version, "0.1.0");
    assert_eq!(add.parents.len(), 1);
    let Operation::RigAdd(op) = &add.op else { panic!("{:?}", add.op) };
    assert_eq!((op.segment.name.as_str(), op.segment.parent.as_deref()), ("extra", Some("seg6")));
    assert_eq!(
        (op.segment.head, op.segment.tail, op.segment.roll_deg),
        ([0.0, 0.0, 30.0], [0.0, 0.0, 40.0], 15.0)
    );
    assert_eq!(hex(&add.state.0), "83ab829f21a6b165126cfa6c78d782f3e8e5967b2800ccbb87dbbd7f72de3d7a");
    let Object::State(state) = fixture_object(&hex(&add.state.0)) else { panic!("not a state") };
    assert_eq!(hex(&state.base.0), "8881bf16aeb139a9de7110e688b00e110f11d88415afeed53f3efaa687cc8ee4");
    assert!(state.recon.is_empty());
    let axes = state.axes.expect("axes");
    assert_eq!(
        (axes.anterior, axes.dorsal, axes.lateral),
        ([1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0])
    );
    let Object::Mesh(mesh) = fixture_object(&hex(&state.base.0)) else { panic!("not a mesh") };
    assert_eq!((mesh.vertex_count, mesh.triangle_count), (8202, 16400));
    let Object::Rig(rig) = fixture_object(&hex(&state.rig.expect("rig").0)) else { panic!("not a rig") };
    let names: Vec<&str> = rig.rig.segments.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names.len(), 7, "{names:?}");
    assert_eq!(names.last(), Some(&"extra"), "{names:?}");
    assert_eq!(rig.rig.rest.len(), 7);
    let Object::Pose(pose) = fixture_object(&hex(&state.pose.expect("pose").0)) else { panic!("not a pose") };
    assert_eq!((pose.channels.len(), pose.pose.len(), pose.deform.len()), (7, 7, 7));
    let Object::Weights(w) = fixture_object(&hex(&state.weights.expect("weights").0)) else {
        panic!("not weights")
    };
    assert_eq!((w.vertex_count, w.groups.len()), (8202, 6));
    let Object::Commit(posed) =
        fixture_object("a503d4df0034b24b82b15e1eae17687aa72e704f43dd487deeb0dd2f107d86e6")
    else {
        panic!("not a commit")
    };
    let Operation::Pose(step) = &posed.op else { panic!("{:?}", posed.op) };
    let change = &step.changes[0];
    assert_eq!((change.segment.as_str(), change.space.as_str()), ("seg4", "local"));
    assert_eq!(change.translate, Some([1.5, -2.0, 0.25]));
    assert_eq!(change.rotate.as_ref().map(|r| (r.axis_given.as_str(), r.degrees)), Some(("0.2,0.3,1", 12.5)));
    assert_eq!(change.channel.segment, "seg4");
    let Object::OpEntry(entry) =
        fixture_object("7920d34aebba6c3a0494c9e4ef8f4f172fda540e5a804b38c44f4965e0f14edd")
    else {
        panic!("not an operation-log entry")
    };
    assert_eq!(entry.command, "relic weights auto --blend 2");
    assert!(entry.parent.is_some() && entry.undoes.is_none() && !entry.transient);
    assert_eq!(entry.updates.len(), 1, "{:?}", entry.updates);
}

// ---------------------------------------------------------------------------------------------
// The JSON views of every kind of step validate against the published schemas, and print the
// same bytes as relic 0.1.0 did (a git mirror's relic.json is hashed into its git commit ids).

/// Checks `v` against `schema` (the JSON Schema subset schemars writes; any other keyword is
/// refused, so a schema this cannot check fails instead of passing unchecked).
fn validate(v: &Value, schema: &Value, root: &Value, at: &str) -> Result<(), String> {
    let Some(s) = schema.as_object() else {
        return if schema == &Value::Bool(true) { Ok(()) } else { Err(format!("{at}: schema {schema}")) };
    };
    for (key, rule) in s {
        match key.as_str() {
            "$schema" | "$defs" | "title" | "description" | "default" | "format" => {}
            "$ref" => {
                let name = rule
                    .as_str()
                    .and_then(|r| r.strip_prefix("#/$defs/"))
                    .ok_or(format!("{at}: $ref {rule}"))?;
                validate(v, &root["$defs"][name], root, at)?;
            }
            "type" => {
                let types: Vec<&str> = match rule {
                    Value::String(t) => vec![t.as_str()],
                    Value::Array(ts) => ts.iter().filter_map(Value::as_str).collect(),
                    _ => return Err(format!("{at}: type {rule}")),
                };
                let ok = types.iter().any(|t| match *t {
                    "object" => v.is_object(),
                    "array" => v.is_array(),
                    "string" => v.is_string(),
                    "boolean" => v.is_boolean(),
                    "null" => v.is_null(),
                    "number" => v.is_number(),
                    "integer" => v.is_i64() || v.is_u64(),
                    _ => false,
                });
                if !ok {
                    return Err(format!("{at}: {v} is not of type {rule}"));
                }
                if s.get("format").and_then(Value::as_str).is_some_and(|f| f.starts_with("uint"))
                    && !v.is_u64()
                {
                    return Err(format!("{at}: {v} is not an unsigned integer"));
                }
            }
            "properties" => {
                if let Some(o) = v.as_object() {
                    for (name, sub) in rule.as_object().ok_or(format!("{at}: properties"))? {
                        if let Some(x) = o.get(name) {
                            validate(x, sub, root, &format!("{at}.{name}"))?;
                        }
                    }
                }
            }
            "required" => {
                if let Some(o) = v.as_object() {
                    for name in rule.as_array().ok_or(format!("{at}: required"))? {
                        let name = name.as_str().ok_or(format!("{at}: required"))?;
                        if !o.contains_key(name) {
                            return Err(format!("{at}: {name} is missing"));
                        }
                    }
                }
            }
            "additionalProperties" => {
                if let Some(o) = v.as_object() {
                    let known = s.get("properties").and_then(Value::as_object);
                    for (name, x) in o {
                        if !known.is_some_and(|k| k.contains_key(name)) {
                            validate(x, rule, root, &format!("{at}.{name}"))
                                .map_err(|e| format!("{at}: {name} is not allowed ({e})"))?;
                        }
                    }
                }
            }
            "items" => {
                if let Some(a) = v.as_array() {
                    for (i, x) in a.iter().enumerate() {
                        validate(x, rule, root, &format!("{at}[{i}]"))?;
                    }
                }
            }
            "minItems" | "maxItems" => {
                if let (Some(a), Some(n)) = (v.as_array(), rule.as_u64()) {
                    let n = n as usize;
                    if (key == "minItems" && a.len() < n) || (key == "maxItems" && a.len() > n) {
                        return Err(format!("{at}: {} items, {key} {n}", a.len()));
                    }
                }
            }
            "minimum" => {
                if let (Some(x), Some(m)) = (v.as_f64(), rule.as_f64()) {
                    if x < m {
                        return Err(format!("{at}: {x} < {m}"));
                    }
                }
            }
            "const" => {
                if v != rule {
                    return Err(format!("{at}: {v} is not {rule}"));
                }
            }
            "enum" => {
                if !rule.as_array().is_some_and(|a| a.contains(v)) {
                    return Err(format!("{at}: {v} is not one of {rule}"));
                }
            }
            "pattern" => {
                if rule != "^[0-9a-f]{64}$" {
                    return Err(format!("{at}: pattern {rule} is not one this check knows"));
                }
                if let Some(t) = v.as_str() {
                    if t.len() != 64 || !t.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b)) {
                        return Err(format!("{at}: {t:?} is not 64 hex digits"));
                    }
                }
            }
            "oneOf" | "anyOf" => {
                let subs = rule.as_array().ok_or(format!("{at}: {key}"))?;
                let errors: Vec<String> =
                    subs.iter().filter_map(|sub| validate(v, sub, root, at).err()).collect();
                let matched = subs.len() - errors.len();
                if matched == 0 || (key == "oneOf" && matched > 1) {
                    return Err(format!("{at}: {matched} of the {key} alternatives match: {errors:?}"));
                }
            }
            other => return Err(format!("{at}: the keyword {other:?} is not one this check knows")),
        }
    }
    Ok(())
}

fn schema(name: &str) -> Value {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("schema").join(name);
    json(&std::fs::read_to_string(&path).expect("schema file"))
}

#[track_caller]
fn valid(v: &Value, name: &str) {
    let s = schema(name);
    if let Err(e) = validate(v, &s, &s, "$") {
        panic!("not a valid {name} value: {e}\n{v:#}");
    }
}

/// `relic log --json` and relic.json of every literal step, as relic 0.1.0 printed them.
const GOLDEN_STEP_JSON: &str = "49aeefeee4fe0522b20c3dec352d579bcb2d291c792c686356db59adc1fbafcc";

#[test]
fn the_json_of_every_kind_of_step_validates_against_its_schema() {
    let mut printed = Vec::new();
    let mut kinds = std::collections::BTreeSet::new();
    for (k, op) in every_operation().into_iter().enumerate() {
        let kind = op.kind();
        let c = commit_of(op, if k == 0 { vec![] } else { vec![CommitId(id(1))] });
        let cid = CommitId(id(100 + k as u8));
        let text = serde_json::to_string(&relic::json::LogEntry::new(cid, &c)).expect("json");
        let entry = json(&text);
        assert_eq!(entry["op"]["kind"], kind);
        kinds.insert(entry["op"]["kind"].as_str().expect("kind").to_string());
        valid(&entry, "commit.schema.json");
        valid(&Value::Array(vec![entry.clone()]), "log.schema.json");
        let rj = relic::remote::git::relic_json(cid, &c).expect("relic.json");
        let rj_value: Value = serde_json::from_slice(&rj).expect("relic.json is JSON");
        valid(&rj_value, "relic-commit.schema.json");
        assert_eq!(rj_value["op"], entry["op"], "relic.json and log --json print the same step");
        printed.extend(text.into_bytes());
        printed.extend(rj);
    }
    assert_eq!(kinds.len(), 16, "{kinds:?}");
    let hash = blake3::hash(&printed).to_hex().to_string();
    if std::env::var_os("RELIC_BLESS").is_some() {
        println!("const GOLDEN_STEP_JSON: &str = {hash:?};");
    } else {
        assert_eq!(hash, GOLDEN_STEP_JSON, "the JSON of a step changed: update schema/ and docs/cli.md");
    }
    // The check refuses what the schema does not allow.
    let c = commit_of(every_operation().remove(6), vec![]);
    let good = serde_json::to_value(relic::json::LogEntry::new(CommitId(id(1)), &c)).expect("json");
    let s = schema("commit.schema.json");
    assert!(validate(&good, &s, &s, "$").is_ok());
    let mut bad = good.clone();
    bad["op"]["kind"] = "bogus".into();
    assert!(validate(&bad, &s, &s, "$").is_err(), "an unknown kind");
    let mut bad = good.clone();
    bad["op"]["changes"][0].as_object_mut().expect("change").remove("channel");
    assert!(validate(&bad, &s, &s, "$").is_err(), "a missing channel");
    let mut bad = good.clone();
    bad["op"]["changes"][0]["channel"]["rotation_mode"] = "XYZW".into();
    assert!(validate(&bad, &s, &s, "$").is_err(), "an unknown rotation mode");
    let mut bad = good;
    bad["parents"] = serde_json::json!(["abc"]);
    assert!(validate(&bad, &s, &s, "$").is_err(), "a short id");
}

#[test]
fn rig_show_json_of_every_rotation_mode_and_scale_inheritance_validates() {
    use relic::rig::{InheritScale, RotationMode};
    let modes = [
        RotationMode::Quaternion,
        RotationMode::Xyz,
        RotationMode::Xzy,
        RotationMode::Yxz,
        RotationMode::Yzx,
        RotationMode::Zxy,
        RotationMode::Zyx,
        RotationMode::AxisAngle,
    ];
    let inherits = [
        InheritScale::Full,
        InheritScale::FixShear,
        InheritScale::Aligned,
        InheritScale::Average,
        InheritScale::None,
        InheritScale::NoneLegacy,
    ];
    let segments: Vec<relic::json::RigSegmentOutput> = modes
        .iter()
        .enumerate()
        .map(|(k, &mode)| {
            let mut c = channel(&format!("seg{k}"));
            c.rotation_mode = mode;
            let inherit = inherits[k % inherits.len()];
            let out = relic::json::RigSegmentOutput {
                name: c.segment.clone(),
                head: [0.0, 0.0, k as f32],
                tail: [0.0, 1.0, k as f32],
                roll_deg: 10.0,
                roll: 0.17453292,
                parent: (k > 0).then(|| format!("seg{}", k - 1)),
                connect: k % 2 == 1,
                inherit_rotation: true,
                inherit_scale: inherit.into(),
                local_location: true,
                deform: true,
                channel: (&c).into(),
            };
            // The view prints what the stored value holds, in the stored names.
            let stored = serde_json::to_value(&c).expect("json");
            assert_eq!(serde_json::to_value(&out.channel).expect("json"), stored);
            assert_eq!(
                serde_json::to_value(out.inherit_scale).expect("json"),
                serde_json::to_value(inherit).expect("json")
            );
            out
        })
        .collect();
    let out = relic::json::RigShowOutput {
        commit: CommitId(id(1)),
        segments,
        armature_matrix: [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ],
        mesh_matrix: [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]],
        source: Some("rig.json".into()),
    };
    valid(&serde_json::to_value(&out).expect("json"), "rig-show.schema.json");
}
