//! relic's armature evaluation against Blender 3.4's own results (fixtures/blender/, see
//! ARMATURE_MATH.md): rest matrices, pose matrices and every deformed step.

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

/// Per case: (max vertex error, bit-exact steps, steps) — and the assertions.
fn check_case(case: &str) -> (f64, usize, usize) {
    let base = mesh(case, "base.obj");
    let steps = blender::read_steps(&read(case, "steps.json")).expect("steps");
    let posed: serde_json::Value =
        serde_json::from_str(&read(case, "pose_matrices.json")).expect("pose matrices");
    let max_coord = base.positions().iter().flatten().fold(0f32, |m, v| m.max(v.abs())) as f64;
    let mut worst = 0f64;
    let mut exact = 0;
    for step in &steps {
        let rig_file = step.rig_file.clone().unwrap_or_else(|| "rig.json".into());
        let weights_file = step.weights_file.clone().unwrap_or_else(|| "weights.json".into());
        let rig: Rig = blender::read_rig(&read(case, &rig_file)).expect("rig");
        // Rest matrices from head, tail and roll equal Blender's matrix_local.
        let rig_json: serde_json::Value = serde_json::from_str(&read(case, &rig_file)).expect("rig json");
        for b in rig_json["bones"].as_array().expect("bones") {
            let i = rig.index_of(b["name"].as_str().expect("name")).expect("bone");
            let want = math::m4_from_rows(&rows(&b["matrix_local"]));
            let got = rig.rest[i].arm_mat;
            for c in 0..4 {
                for r in 0..4 {
                    assert!(
                        (got[c][r] - want[c][r]).abs() <= 4e-6,
                        "{case} {rig_file} rest of {}: {got:?} vs {want:?}",
                        b["name"]
                    );
                }
            }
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
            let want: M4 = math::m4_from_rows(&rows(&pm[&s.name]["matrix"]));
            let got = resolved.pose[i];
            if got != want {
                eprintln!("{case} step {} {}: pose matrix not bit-exact", step.index, s.name);
            }
            for c in 0..4 {
                for r in 0..4 {
                    assert!(
                        (got[c][r] - want[c][r]).abs() as f64 <= 1e-6 * max_coord.max(1.0),
                        "{case} step {} pose matrix of {}: {got:?} vs {want:?}",
                        step.index,
                        s.name
                    );
                }
            }
        }
        let vw = VertexWeights::build(&rig, &weights, base.vertex_count());
        let out = skin::deform(base.positions(), &vw, &resolved.deform, &rig.premat, &rig.postmat);
        let want = mesh(case, &format!("deformed_{:02}.obj", step.index));
        let mut err = 0f64;
        let mut bits_equal = true;
        for (p, q) in out.iter().zip(want.positions()) {
            for k in 0..3 {
                err = err.max((f64::from(p[k]) - f64::from(q[k])).abs());
                if relic::mesh::canonical_zero(p[k]).to_bits() != q[k].to_bits() {
                    bits_equal = false;
                }
            }
        }
        assert!(
            err <= 1e-6 * max_coord,
            "{case} step {}: max error {err} mm > 1e-6 × {max_coord}",
            step.index
        );
        worst = worst.max(err);
        exact += usize::from(bits_equal);
    }
    (worst, exact, steps.len())
}

#[test]
fn rib_equals_blender() {
    let (err, exact, n) = check_case("rib");
    eprintln!("rib: max vertex error {err:.3e} mm, {exact}/{n} steps bit-exact");
}

#[test]
fn frontal_equals_blender() {
    let (err, exact, n) = check_case("frontal");
    eprintln!("frontal: max vertex error {err:.3e} mm, {exact}/{n} steps bit-exact");
}

#[test]
fn edge_equals_blender() {
    let (err, exact, n) = check_case("edge");
    eprintln!("edge: max vertex error {err:.3e} mm, {exact}/{n} steps bit-exact");
}
