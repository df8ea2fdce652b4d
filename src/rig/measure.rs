//! What a pose step did to a segment, as the paper's Measure tool would report it: rotation
//! angle and axis, translation and distance, scale — in armature axes and in anatomical words.
//! These are reports, computed on display in `f64`; nothing here feeds a hash.

use super::math::M4;
use super::{Channel, Rig};
use crate::store::{Axes, PoseObject};

/// One segment's motion over one step.
#[derive(Debug, Clone, PartialEq)]
pub struct SegmentMotion {
    /// The segment.
    pub segment: String,
    /// Rotation angle (degrees, right-handed about `axis`).
    pub angle_deg: f64,
    /// Unit rotation axis in armature space (zero when there is no rotation).
    pub axis: [f64; 3],
    /// Displacement of the segment's head (armature space, mm).
    pub translation: [f64; 3],
    /// Length of `translation` (mm).
    pub distance_mm: f64,
    /// Channel scale after / before, per axis.
    pub scale: [f64; 3],
}

/// A column-major `f32` matrix as `f64` rows.
pub fn rows(m: &M4) -> [[f64; 4]; 4] {
    let mut r = [[0f64; 4]; 4];
    for c in 0..4 {
        for k in 0..4 {
            r[k][c] = f64::from(m[c][k]);
        }
    }
    r
}

/// The product of two row-major `f64` matrices.
pub fn mul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut m = [[0f64; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            m[i][j] = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

/// Inverse of an affine 4×4 (f64, by the 3×3 adjugate).
pub fn inv_affine(m: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let a = |r: usize, c: usize| m[r][c];
    let det = a(0, 0) * (a(1, 1) * a(2, 2) - a(1, 2) * a(2, 1))
        - a(0, 1) * (a(1, 0) * a(2, 2) - a(1, 2) * a(2, 0))
        + a(0, 2) * (a(1, 0) * a(2, 1) - a(1, 1) * a(2, 0));
    let mut r = [[0f64; 4]; 4];
    if det == 0.0 {
        return r;
    }
    for i in 0..3 {
        for j in 0..3 {
            let (i1, i2) = ((j + 1) % 3, (j + 2) % 3);
            let (j1, j2) = ((i + 1) % 3, (i + 2) % 3);
            r[i][j] = (a(i1, j1) * a(i2, j2) - a(i1, j2) * a(i2, j1)) / det;
        }
    }
    for i in 0..3 {
        r[i][3] = -(0..3).map(|k| r[i][k] * m[k][3]).sum::<f64>();
    }
    r[3][3] = 1.0;
    r
}

/// The orthogonal factor `R` of the polar decomposition `M = R·S` (`S` symmetric positive
/// semi-definite) of the upper-left 3×3 of `m`, by Higham's iteration `R ← (R + R⁻ᵀ)/2`; a
/// reflection (negative determinant) is turned into the nearest rotation by negating it. `None`
/// for a singular matrix, whose rotation is not defined.
pub fn polar_rotation(m: &[[f64; 4]; 4]) -> Option<[[f64; 3]; 3]> {
    let mut r = [[0f64; 3]; 3];
    for i in 0..3 {
        r[i].copy_from_slice(&m[i][..3]);
    }
    let det3 = |a: &[[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let scale = r.iter().flatten().fold(0f64, |a, x| a.max(x.abs()));
    let det = det3(&r);
    if !det.is_finite() || scale == 0.0 || det.abs() <= 1e-12 * scale * scale * scale {
        return None;
    }
    if det < 0.0 {
        r = r.map(|row| row.map(|x| -x));
    }
    for _ in 0..100 {
        let d = det3(&r);
        // R⁻ᵀ = cofactor(R) / det(R).
        let mut next = [[0f64; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                let (i1, i2) = ((i + 1) % 3, (i + 2) % 3);
                let (j1, j2) = ((j + 1) % 3, (j + 2) % 3);
                let cof = r[i1][j1] * r[i2][j2] - r[i1][j2] * r[i2][j1];
                next[i][j] = (r[i][j] + cof / d) / 2.0;
            }
        }
        let change = (0..9).map(|k| (next[k / 3][k % 3] - r[k / 3][k % 3]).abs()).fold(0f64, f64::max);
        r = next;
        if change <= 1e-15 {
            break;
        }
    }
    Some(r)
}

/// Angle (degrees) and unit axis of the rotation part of `m`: the orthogonal factor of its polar
/// decomposition, so a scale along any axis (also after a rotation) reports no rotation.
pub fn rotation_of(m: &[[f64; 4]; 4]) -> (f64, [f64; 3]) {
    let Some(r) = polar_rotation(m) else {
        return (0.0, [0.0; 3]);
    };
    let cos = ((r[0][0] + r[1][1] + r[2][2] - 1.0) / 2.0).clamp(-1.0, 1.0);
    let angle = libm::acos(cos);
    let v = [r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]];
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if angle < 1e-9 {
        return (0.0, [0.0; 3]);
    }
    let axis = if n > 1e-9 {
        v.map(|x| x / n)
    } else {
        // 180°: the axis is the column of (R + I) with the largest norm.
        let k = (0..3).max_by(|&a, &b| r[a][a].total_cmp(&r[b][b])).unwrap_or(0);
        let col = [0, 1, 2].map(|i| r[i][k] + if i == k { 1.0 } else { 0.0 });
        let l = (col[0] * col[0] + col[1] * col[1] + col[2] * col[2]).sqrt();
        col.map(|x| x / l)
    };
    (angle.to_degrees(), axis)
}

fn channel_of<'a>(pose: &'a PoseObject, name: &str) -> Option<(usize, &'a Channel)> {
    pose.channels.iter().enumerate().find(|(_, c)| c.segment == name)
}

/// The motion of `segment` from `before` (none: the rest pose) to `after`.
pub fn segment_motion(
    before: Option<(&Rig, &PoseObject)>,
    after: (&Rig, &PoseObject),
    segment: &str,
) -> Option<SegmentMotion> {
    let (rig, pose) = after;
    let (i, ch) = channel_of(pose, segment)?;
    let (d_old, head_old, scale_old) =
        match before.and_then(|(r, p)| channel_of(p, segment).map(|(j, c)| (r, p, j, c))) {
            Some((_, p, j, c)) => (rows(&p.deform[j]), rows(&p.pose[j]), c.scale),
            None => (rows(&super::math::I4), rows(&rig.rest[i].arm_mat), [1.0; 3]),
        };
    let d_new = rows(&pose.deform[i]);
    let p_new = rows(&pose.pose[i]);
    let motion = mul(&d_new, &inv_affine(&d_old));
    let (angle_deg, axis) = rotation_of(&motion);
    let translation = [0, 1, 2].map(|k| p_new[k][3] - head_old[k][3]);
    let distance_mm = translation.iter().map(|x| x * x).sum::<f64>().sqrt();
    let scale = [0, 1, 2].map(|k| f64::from(ch.scale[k]) / f64::from(scale_old[k]));
    Some(SegmentMotion { segment: segment.to_string(), angle_deg, axis, translation, distance_mm, scale })
}

fn dot(a: [f64; 3], b: [f32; 3]) -> f64 {
    a[0] * f64::from(b[0]) + a[1] * f64::from(b[1]) + a[2] * f64::from(b[2])
}

/// How far (degrees) a direction is from the named direction it is worded by, given the cosine
/// between the two, when that is 1° or more; `None` when the name alone is right to within 1°.
/// `show`'s and a merge conflict's wording both use it.
pub fn obliquity_deg(cos: f64) -> Option<f64> {
    let off = libm::acos(cos.clamp(-1.0, 1.0)).to_degrees();
    (off >= 1.0).then_some(off)
}

/// The motion in the paper's words: "8.2° counterclockwise about the dorsal-ventral axis (seen
/// from dorsal), then 0.6 mm medially".
pub fn anatomical_words(m: &SegmentMotion, axes: &Axes) -> String {
    let frame = [
        ("anterior-posterior", "anterior", "anteriorly", "posteriorly", axes.anterior),
        ("dorsal-ventral", "dorsal", "dorsally", "ventrally", axes.dorsal),
        ("medial-lateral", "lateral", "laterally", "medially", axes.lateral),
    ];
    let mut parts = Vec::new();
    if m.angle_deg >= 0.05 {
        let (k, d) = (0..3)
            .map(|k| (k, dot(m.axis, frame[k].4)))
            .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            .unwrap_or((0, 0.0));
        let (name, tip, ..) = frame[k];
        let sense = if d >= 0.0 { "counterclockwise" } else { "clockwise" };
        let oblique = obliquity_deg(d.abs()).map_or(String::new(), |off| format!(", axis {off:.0}° off it"));
        parts.push(format!("{:.1}° {sense} about the {name} axis (seen from {tip}{oblique})", m.angle_deg));
    }
    let comps: Vec<(f64, &str)> = frame
        .iter()
        .map(|f| {
            let c = dot(m.translation, f.4);
            (c.abs(), if c >= 0.0 { f.2 } else { f.3 })
        })
        .collect();
    let mut moves: Vec<String> =
        comps.iter().filter(|(c, _)| *c >= 0.05).map(|(c, w)| format!("{c:.1} mm {w}")).collect();
    if moves.is_empty() && m.distance_mm > 0.0005 {
        moves.push(format!("{:.3} mm", m.distance_mm));
    }
    if !moves.is_empty() {
        parts.push(moves.join(", "));
    }
    if m.scale.iter().any(|s| (s - 1.0).abs() > 1e-6) {
        if m.scale.iter().all(|s| (s - m.scale[0]).abs() < 1e-9) {
            parts.push(format!("scaled by {:.4}", m.scale[0]));
        } else {
            parts.push(format!("scaled by {:.4}, {:.4}, {:.4}", m.scale[0], m.scale[1], m.scale[2]));
        }
    }
    if parts.is_empty() { "no motion".into() } else { parts.join(", then ") }
}
