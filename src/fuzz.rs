//! Fuzz targets: one function per untrusted input relic reads, each taking raw bytes and
//! returning normally for every input — an error is a fine answer, a panic or an unbounded
//! allocation is a bug. `fuzz/` runs them under cargo-fuzz (libFuzzer, nightly) and
//! `tests/it/test_fuzz.rs` under a stable, deterministic mutation harness in every test run.
//!
//! Where a parse succeeds the target goes on as relic would (hash the mesh, resolve the rig's
//! rest pose, check the channels, re-encode the object), so what a parser lets through is
//! exercised too.

use crate::rig::{self, Channel, pose};
use crate::store::{self, codec};

/// A fuzz target: raw bytes in, no panic out.
pub type Target = fn(&[u8]);

/// The targets by name, for harnesses.
pub const TARGETS: [(&str, Target); 12] = [
    ("stl", stl),
    ("ply", ply),
    ("obj", obj),
    ("rig-relic", rig_relic),
    ("rig-blender", rig_blender),
    ("weights-relic", weights_relic),
    ("weights-blender", weights_blender),
    ("pose-relic", pose_relic),
    ("pose-blender", pose_blender),
    ("object", object),
    ("stored-object", stored_object),
    ("relic-json", relic_json),
];

fn mesh(data: &[u8], format: crate::io::Format) {
    if let Ok((m, _, _)) = crate::io::parse_mesh(data, format) {
        let _ = crate::mesh::result_hash(&m);
        let _ = crate::mesh::stats(&m);
    }
}

/// An STL file (binary or ASCII).
pub fn stl(data: &[u8]) {
    mesh(data, crate::io::Format::Stl);
}

/// A PLY file (ASCII or binary, either byte order).
pub fn ply(data: &[u8]) {
    mesh(data, crate::io::Format::Ply);
}

/// An OBJ file.
pub fn obj(data: &[u8]) {
    mesh(data, crate::io::Format::Obj);
}

fn text(data: &[u8]) -> Option<&str> {
    std::str::from_utf8(data).ok()
}

fn rest_pose(r: &rig::Rig) {
    let channels: Vec<Channel> = r.segments.iter().map(|s| Channel::rest(&s.name)).collect();
    let _ = pose::resolve(r, &channels);
}

/// `rig import --format relic`.
pub fn rig_relic(data: &[u8]) {
    if let Some(Ok(r)) = text(data).map(rig::formats::read_rig) {
        rest_pose(&r);
    }
}

/// `rig import --format blender`.
pub fn rig_blender(data: &[u8]) {
    if let Some(Ok(r)) = text(data).map(rig::blender::read_rig) {
        rest_pose(&r);
    }
}

fn weights_checked(w: &rig::Weights, stated: Option<u64>) {
    // Check against the stated vertex count, bounded as the importer bounds it by the mesh.
    if let Some(n) = stated.filter(|&n| n <= 1 << 20) {
        let _ = w.check(n as usize);
    }
}

/// `weights import --format relic`.
pub fn weights_relic(data: &[u8]) {
    if let Some(Ok((w, n))) = text(data).map(rig::formats::read_weights) {
        weights_checked(&w, n);
    }
}

/// `weights import --format blender`.
pub fn weights_blender(data: &[u8]) {
    if let Some(Ok((w, n))) = text(data).map(rig::blender::read_weights) {
        weights_checked(&w, n);
    }
}

/// `pose import --format relic`: every channel applied onto the rest channel and checked.
pub fn pose_relic(data: &[u8]) {
    if let Some(Ok(f)) = text(data).map(rig::formats::read_pose) {
        for step in &f.steps {
            for (name, c) in &step.channels {
                let mut ch = Channel::rest(name);
                if rig::formats::apply_channel(&mut ch, c).is_ok() {
                    let _ = ch.check();
                }
            }
        }
    }
}

/// `pose import --format blender`: every channel converted and checked.
pub fn pose_blender(data: &[u8]) {
    if let Some(Ok(steps)) = text(data).map(rig::blender::read_steps) {
        for step in &steps {
            for (name, c) in &step.pose {
                let _ = rig::blender::channel(name, c);
            }
        }
    }
}

/// An object's canonical bytes (as a remote sends them): decoded; what decodes re-encodes to
/// bytes that decode to the same encoding.
pub fn object(data: &[u8]) {
    if let Ok(obj) = codec::decode(data) {
        let again = codec::encode(&obj);
        match codec::decode(&again) {
            Ok(o) => assert_eq!(codec::encode(&o), again, "an object's encoding is not stable"),
            Err(e) => panic!("a decoded object does not decode after encoding: {e}"),
        }
        let _ = obj.references();
    }
}

/// An object file of the store (zstd-compressed canonical bytes).
pub fn stored_object(data: &[u8]) {
    if let Ok(bytes) = store::decompress(data) {
        object(&bytes);
    }
}

/// A fetched `relic.json`.
pub fn relic_json(data: &[u8]) {
    if let Ok(rj) = serde_json::from_slice::<crate::remote::git::RelicJson>(data) {
        let _ = serde_json::to_vec(&rj);
    }
}
