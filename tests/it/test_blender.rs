//! relic's armature evaluation against Blender 3.4's own results (fixtures/blender/, see
//! docs/armature-math.md), to the bit: rest matrices, pose and deform matrices and every deformed
//! step.

use crate::common::fixture;
use relic::mesh::Mesh;
use relic::rig::math::{self, M4};
use relic::rig::weights::VertexWeights;
use relic::rig::{Rig, blender, pose, skin};

fn read(case: &str, file: &str) -> String {
    std::fs::read_to_string(fixture(&format!("blender/{case}/{file}"))).expect(file)
}

fn mesh(case: &str, file: &str) -> Mesh {
    relic::io::read_mesh(&fixture(&format!("blender/{case}/{file}"))).expect(file).0
}

fn rows(v: &serde_json::Value) -> [[f32; 4]; 4] {
    let mut m = [[0f32; 4]; 4];
    for r in 0..4 {
        for c in 0..4 {
            m[r][c] = v[r][c].as_f64().expect("number") as f32;
        }
    }
    m
}

/// The first entry where `got` and `want` differ in their bits, as `(row, column, got, want)`.
fn first_difference(got: &M4, want: &M4) -> Option<(usize, usize, f32, f32)> {
    (0..4)
        .flat_map(|r| (0..4).map(move |c| (r, c)))
        .find(|&(r, c)| got[c][r].to_bits() != want[c][r].to_bits())
        .map(|(r, c)| (r, c, got[c][r], want[c][r]))
}

/// Checks one case to the bit: every rest matrix (`matrix_local`), and per step every pose
/// matrix (`matrix`), deform matrix (`matrix_channel`) and deformed vertex. Returns the number
/// of steps.
fn check_case(case: &str) -> usize {
    let base = mesh(case, "base.obj");
    let steps = blender::read_steps(&read(case, "steps.json")).expect("steps");
    let posed: serde_json::Value =
        serde_json::from_str(&read(case, "pose_matrices.json")).expect("pose matrices");
    for step in &steps {
        let rig_file = step.rig_file.clone().unwrap_or_else(|| "rig.json".into());
        let weights_file = step.weights_file.clone().unwrap_or_else(|| "weights.json".into());
        let rig: Rig = blender::read_rig(&read(case, &rig_file)).expect("rig");
        // Rest matrices from head, tail and roll equal Blender's matrix_local.
        let rig_json: serde_json::Value = serde_json::from_str(&read(case, &rig_file)).expect("rig json");
        for b in rig_json["bones"].as_array().expect("bones") {
            let i = rig.index_of(b["name"].as_str().expect("name")).expect("bone");
            let want = math::m4_from_rows(&rows(&b["matrix_local"]));
            let diff = first_difference(&rig.rest[i].arm_mat, &want);
            assert!(
                diff.is_none(),
                "{case} {rig_file}: rest matrix of {} differs at (row, column, relic, Blender) {diff:?}",
                b["name"]
            );
        }
        let (weights, _) = blender::read_weights(&read(case, &weights_file)).expect("weights");
        let channels: Vec<_> = rig
            .segments
            .iter()
            .map(|s| blender::channel(&s.name, &step.pose[&s.name]).expect("channel"))
            .collect();
        let resolved = pose::resolve(&rig, &channels).expect("resolve");
        let pm = &posed["steps"][step.index as usize]["bones"];
        for (i, s) in rig.segments.iter().enumerate() {
            for (what, got, key) in
                [("pose", &resolved.pose[i], "matrix"), ("deform", &resolved.deform[i], "matrix_channel")]
            {
                let want = math::m4_from_rows(&rows(&pm[&s.name][key]));
                let diff = first_difference(got, &want);
                assert!(
                    diff.is_none(),
                    "{case} step {}: {what} matrix of {} differs at (row, column, relic, Blender) {diff:?}",
                    step.index,
                    s.name
                );
            }
        }
        let vw = VertexWeights::build(&rig, &weights, base.vertex_count());
        let out = skin::deform(base.positions(), &vw, &resolved.deform, &rig.premat, &rig.postmat);
        let want = mesh(case, &format!("deformed_{:02}.obj", step.index));
        assert_eq!(out.len(), want.vertex_count(), "{case} step {}: vertex count", step.index);
        for (v, (p, q)) in out.iter().zip(want.positions()).enumerate() {
            let p = p.map(relic::mesh::canonical_zero);
            assert!(
                (0..3).all(|k| p[k].to_bits() == q[k].to_bits()),
                "{case} step {}: vertex {v} is {p:?}, Blender's {q:?}",
                step.index
            );
        }
    }
    steps.len()
}

#[test]
fn rib_equals_blender() {
    assert_eq!(check_case("rib"), 7);
}

#[test]
fn frontal_equals_blender() {
    assert_eq!(check_case("frontal"), 10);
}

#[test]
fn edge_equals_blender() {
    assert_eq!(check_case("edge"), 6);
}
