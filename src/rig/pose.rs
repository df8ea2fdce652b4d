//! Pose channels and pose matrices, as Blender computes them (`BKE_pchan_to_mat4`,
//! `BKE_bone_parent_transform_calc_from_matrices`; docs/armature-math.md A.3, A.4 and Part B).

use super::math::{self, M3, M4, V3};
use super::{InheritScale, Rig, RigError};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Which rotation value of a channel is used (Blender's `rotation_mode`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema, Default)]
pub enum RotationMode {
    /// `quaternion` (w, x, y, z).
    #[default]
    #[serde(rename = "QUATERNION")]
    Quaternion,
    /// Euler angles, X applied first.
    #[serde(rename = "XYZ")]
    Xyz,
    /// Euler angles, X first, then Z, then Y.
    #[serde(rename = "XZY")]
    Xzy,
    /// Euler angles, Y first.
    #[serde(rename = "YXZ")]
    Yxz,
    /// Euler angles, Y first, then Z.
    #[serde(rename = "YZX")]
    Yzx,
    /// Euler angles, Z first, then X.
    #[serde(rename = "ZXY")]
    Zxy,
    /// Euler angles, Z first, then Y.
    #[serde(rename = "ZYX")]
    Zyx,
    /// `axis_angle` (angle, x, y, z).
    #[serde(rename = "AXIS_ANGLE")]
    AxisAngle,
}

impl RotationMode {
    /// Parses Blender's name (`QUATERNION`, `XYZ`, …, `AXIS_ANGLE`).
    pub fn parse(s: &str) -> Option<Self> {
        serde_json::from_value(serde_json::Value::String(s.to_string())).ok()
    }

    /// Euler axis order and parity (`eulO_to_mat3`), for Euler modes.
    fn euler(self) -> Option<([usize; 3], bool)> {
        Some(match self {
            RotationMode::Xyz => ([0, 1, 2], false),
            RotationMode::Xzy => ([0, 2, 1], true),
            RotationMode::Yxz => ([1, 0, 2], true),
            RotationMode::Yzx => ([1, 2, 0], false),
            RotationMode::Zxy => ([2, 0, 1], false),
            RotationMode::Zyx => ([2, 1, 0], true),
            _ => return None,
        })
    }
}

/// One segment's pose channel: location, rotation and scale in Blender's channel space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Channel {
    /// The segment.
    #[serde(rename = "segment")]
    pub segment: String,
    /// Location (mm, the segment's rest axes carried by its posed parent); ignored when connected.
    #[serde(rename = "location")]
    pub location: V3,
    /// Which rotation value applies.
    #[serde(rename = "rotation_mode")]
    pub rotation_mode: RotationMode,
    /// Quaternion (w, x, y, z); normalised when used.
    #[serde(rename = "quaternion")]
    pub quaternion: [f32; 4],
    /// Euler angles (radians).
    #[serde(rename = "euler")]
    pub euler: V3,
    /// Axis-angle (angle in radians, x, y, z).
    #[serde(rename = "axis_angle")]
    pub axis_angle: [f32; 4],
    /// Scale per axis.
    #[serde(rename = "scale")]
    pub scale: V3,
}

impl Channel {
    /// The rest channel of `segment`: no motion.
    pub fn rest(segment: &str) -> Channel {
        Channel {
            segment: segment.to_string(),
            location: [0.0; 3],
            rotation_mode: RotationMode::Quaternion,
            quaternion: [1.0, 0.0, 0.0, 0.0],
            euler: [0.0; 3],
            axis_angle: [0.0, 0.0, 1.0, 0.0],
            scale: [1.0; 3],
        }
    }

    /// Checks every value is finite.
    pub fn check(&self) -> Result<(), RigError> {
        let all = self
            .location
            .iter()
            .chain(&self.quaternion)
            .chain(&self.euler)
            .chain(&self.axis_angle)
            .chain(&self.scale);
        for v in all {
            if !v.is_finite() {
                return Err(RigError::Invalid(format!(
                    "the pose of segment {:?} has a non-finite value ({v})",
                    self.segment
                )));
            }
        }
        Ok(())
    }

    /// Checks no scale is zero: a zero scale flattens the segment's mesh and no later step can
    /// undo it. Input (the command line, pose files, merge values) is checked with this;
    /// evaluation of a recorded history is not.
    pub fn check_scale(&self) -> Result<(), RigError> {
        if self.scale.contains(&0.0) {
            return Err(RigError::Invalid(format!(
                "the pose of segment {:?} has a zero scale ({}); a zero scale flattens the segment and cannot be undone",
                self.segment,
                self.scale.map(|x| x.to_string()).join(",")
            )));
        }
        Ok(())
    }

    /// Returns whether the two channels give the same motion inputs (ignoring unused values).
    pub fn same_motion(&self, other: &Channel) -> bool {
        self.location == other.location
            && self.scale == other.scale
            && self.rotation_mode == other.rotation_mode
            && match self.rotation_mode {
                RotationMode::Quaternion => self.quaternion == other.quaternion,
                RotationMode::AxisAngle => self.axis_angle == other.axis_angle,
                _ => self.euler == other.euler,
            }
    }
}

/// The largest angle (degrees, either sign) relic takes from a user as an `f64` (`--rotate`):
/// far beyond any turn a restoration needs, small enough that the angle keeps well under a
/// millionth of a degree of precision and prints in a few digits.
pub const MAX_DEGREES: f64 = 1e9;

/// The largest angle (degrees, either sign) relic takes as an `f32` (a roll, a pose file's
/// Euler or axis-angle degrees): an `f32` of this size still resolves 1/16 of a degree.
pub const MAX_DEGREES_F32: f64 = 1e6;

/// The largest translation (mm, per axis, either sign) relic takes from a user: a kilometre,
/// beyond any specimen; a mesh coordinate (`f32`) of this size still resolves 1/16 mm.
pub const MAX_MILLIMETRES: f64 = 1e6;

/// Checks an angle in degrees a user gave as an `f64` (`what` names it as given, e.g.
/// `--rotate Z:1e300`): finite and within ±[`MAX_DEGREES`]. The message names `what` and the
/// angle in exponent form, never printed in full.
pub fn check_degrees(what: &str, deg: f64) -> Result<(), RigError> {
    angle_within(what, deg, format!("{deg:e}"), MAX_DEGREES)
}

/// [`check_degrees`] for an angle given as an `f32`, within ±[`MAX_DEGREES_F32`].
pub fn check_degrees_f32(what: &str, deg: f32) -> Result<(), RigError> {
    angle_within(what, f64::from(deg), format!("{deg:e}"), MAX_DEGREES_F32)
}

fn angle_within(what: &str, deg: f64, shown: String, max: f64) -> Result<(), RigError> {
    if !deg.is_finite() {
        return Err(RigError::Invalid(format!("{what}: the angle is not a finite number of degrees")));
    }
    if deg.abs() > max {
        return Err(RigError::Invalid(format!(
            "{what}: the angle {shown}° is beyond ±{max:e}° (give the turn modulo 360°)"
        )));
    }
    Ok(())
}

/// Whether [`quat_to_mat3`] turns `q` by the rotation it names: its length (in `f32`, as
/// evaluation computes it) is neither 0 nor so small that its reciprocal overflows (either
/// would turn by 180° about X, or give NaN).
pub fn quat_is_rotation(q: [f32; 4]) -> bool {
    let ln = ((((q[0] * q[0]) + (q[1] * q[1])) + (q[2] * q[2])) + (q[3] * q[3])).sqrt();
    ln != 0.0 && (1.0 / ln).is_finite()
}

/// `quat_to_mat3` after Blender's normalisation (zero → 180° about X), in double as B.3 says.
pub fn quat_to_mat3(q: [f32; 4]) -> M3 {
    let ln = ((((q[0] * q[0]) + (q[1] * q[1])) + (q[2] * q[2])) + (q[3] * q[3])).sqrt();
    let q = if ln != 0.0 {
        let s = 1.0 / ln;
        [q[0] * s, q[1] * s, q[2] * s, q[3] * s]
    } else {
        [0.0, 1.0, 0.0, 0.0]
    };
    const R2: f64 = std::f64::consts::SQRT_2;
    let [q0, q1, q2, q3] = q.map(|x| R2 * f64::from(x));
    let (qda, qdb, qdc) = (q0 * q1, q0 * q2, q0 * q3);
    let (qaa, qab, qac) = (q1 * q1, q1 * q2, q1 * q3);
    let (qbb, qbc, qcc) = (q2 * q2, q2 * q3, q3 * q3);
    let m = [
        [1.0 - qbb - qcc, qdc + qab, -qdb + qac],
        [-qdc + qab, 1.0 - qaa - qcc, qda + qbc],
        [qdb + qac, -qda + qbc, 1.0 - qaa - qbb],
    ];
    m.map(|c| c.map(|v| v as f32))
}

fn euler_to_mat3(e: V3, order: [usize; 3], parity: bool) -> M3 {
    let [i, j, k] = order;
    let e = e.map(f64::from);
    let (ti, tj, th) = if parity { (-e[i], -e[j], -e[k]) } else { (e[i], e[j], e[k]) };
    let (ci, cj, ch) = (libm::cos(ti), libm::cos(tj), libm::cos(th));
    let (si, sj, sh) = (libm::sin(ti), libm::sin(tj), libm::sin(th));
    let (cc, cs, sc, ss) = (ci * ch, ci * sh, si * ch, si * sh);
    let mut m = [[0.0f64; 3]; 3];
    m[i][i] = cj * ch;
    m[j][i] = sj * sc - cs;
    m[k][i] = sj * cc + ss;
    m[i][j] = cj * sh;
    m[j][j] = sj * ss + cc;
    m[k][j] = sj * cs - sc;
    m[i][k] = -sj;
    m[j][k] = cj * si;
    m[k][k] = cj * ci;
    m.map(|c| c.map(|v| v as f32))
}

/// The channel's rotation matrix (column-major), by its mode.
pub fn rotation_matrix(ch: &Channel) -> M3 {
    match ch.rotation_mode {
        RotationMode::Quaternion => quat_to_mat3(ch.quaternion),
        RotationMode::AxisAngle => {
            let (nor, ln) = math::normalize([ch.axis_angle[1], ch.axis_angle[2], ch.axis_angle[3]]);
            if ln == 0.0 { math::I3 } else { math::axis_angle_normalized(nor, ch.axis_angle[0]) }
        }
        mode => {
            let (order, parity) = mode.euler().expect("an Euler mode");
            euler_to_mat3(ch.euler, order, parity)
        }
    }
}

/// The channel matrix `[Rot · diag(scale) | location]` (location dropped when connected).
pub fn channel_matrix(ch: &Channel, connected: bool) -> M4 {
    let r = rotation_matrix(ch);
    let mut m = math::I4;
    for c in 0..3 {
        math::set_col(&mut m, c, math::scale(r[c], ch.scale[c]));
    }
    if !connected {
        m[3][0] = ch.location[0];
        m[3][1] = ch.location[1];
        m[3][2] = ch.location[2];
    }
    m
}

/// The parent transform of segment `i`: its rotation/scale matrix, location matrix and column
/// scale (`BKE_bone_parent_transform_calc_from_matrices`).
fn parent_transform(rig: &Rig, i: usize, offs: &M4, parent: Option<(usize, &M4)>) -> (M4, M4, V3) {
    let s = &rig.segments[i];
    let hinge = !s.inherit_rotation;
    let no_local_loc = !s.local_location;
    let mode = s.inherit_scale;
    let mut post = [1.0f32; 3];
    let Some((pi, parent_pose)) = parent else {
        let rotscale = *offs;
        let loc = if no_local_loc {
            let mut l = math::I4;
            l[3][..3].copy_from_slice(&offs[3][..3]);
            l
        } else {
            rotscale
        };
        return (rotscale, loc, post);
    };
    let use_rotation = !hinge;
    let full = use_rotation && mode == InheritScale::Full;
    let rotscale = if full {
        math::mul4(parent_pose, offs)
    } else {
        let mut tmat;
        if use_rotation {
            tmat = *parent_pose;
            match mode {
                InheritScale::None | InheritScale::Average => {
                    tmat = math::orthogonalize_m4_stable(&tmat, true)
                }
                InheritScale::Aligned => {
                    tmat = math::orthogonalize_m4_stable(&tmat, false);
                    (tmat, post) = math::normalize_m4_ex(&tmat);
                }
                InheritScale::NoneLegacy => tmat = math::normalize_m4_ex(&tmat).0,
                InheritScale::Full | InheritScale::FixShear => {}
            }
        } else {
            tmat = rig.rest[pi].arm_mat;
            match mode {
                InheritScale::Full => tmat = math::rescale(&tmat, math::size(parent_pose)),
                InheritScale::FixShear => tmat = math::rescale(&tmat, math::size_fix_shear(parent_pose)),
                InheritScale::Aligned => post = math::size_fix_shear(parent_pose),
                _ => {}
            }
        }
        if mode == InheritScale::Average {
            let fac = math::cbrtf(math::det3(&math::m3_of(parent_pose)).abs());
            for c in 0..3 {
                let v = math::scale(math::col(&tmat, c), fac);
                math::set_col(&mut tmat, c, v);
            }
        }
        let mut rs = math::mul4(&tmat, offs);
        if mode == InheritScale::FixShear {
            rs = math::orthogonalize_m4_stable(&rs, false);
        }
        rs
    };
    let loc = if no_local_loc {
        let mut bone_loc = math::I4;
        let t = math::xform(parent_pose, [offs[3][0], offs[3][1], offs[3][2]]);
        bone_loc[3][..3].copy_from_slice(&t);
        let mut t4 = math::I4;
        for c in 0..3 {
            math::set_col(&mut t4, c, math::col(parent_pose, c));
        }
        math::mul4(&bone_loc, &t4)
    } else if !full {
        math::mul4(parent_pose, offs)
    } else {
        rotscale
    };
    (rotscale, loc, post)
}

/// Pose and deform matrices of every segment (rig order), column-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Resolved {
    /// `PoseBone.matrix`: each segment's posed frame in armature space.
    pub pose: Vec<M4>,
    /// `P · Rest⁻¹`: what the modifier applies to the vertices a segment weighs.
    pub deform: Vec<M4>,
}

/// Computes every segment's pose and deform matrix from `channels` (one per segment, rig order).
pub fn resolve(rig: &Rig, channels: &[Channel]) -> Result<Resolved, RigError> {
    if channels.len() != rig.segments.len() {
        return Err(RigError::Invalid(format!(
            "{} pose channels for {} segments",
            channels.len(),
            rig.segments.len()
        )));
    }
    let mut pose: Vec<M4> = Vec::with_capacity(channels.len());
    let parents = rig.parents();
    for (i, (s, ch)) in rig.segments.iter().zip(channels).enumerate() {
        if ch.segment != s.name {
            return Err(RigError::Invalid(format!(
                "pose channel {i} is for {:?}, not {:?}",
                ch.segment, s.name
            )));
        }
        ch.check()?;
        let chan = channel_matrix(ch, s.connect);
        let parent = parents[i];
        let (rotscale, loc, post) = match parent {
            None => parent_transform(rig, i, &rig.rest[i].arm_mat, None),
            Some(p) => {
                let mut t = rig.rest[i].head_l;
                t[1] += rig.rest[p].length;
                let offs = math::m4_from(&rig.rest[i].bone_mat, t);
                parent_transform(rig, i, &offs, Some((p, &pose[p])))
            }
        };
        let mut m = math::mul4(&rotscale, &chan);
        let t = math::xform(&loc, [chan[3][0], chan[3][1], chan[3][2]]);
        m[3][..3].copy_from_slice(&t);
        m = math::rescale(&m, post);
        if parent.is_none() {
            for v in &mut m[3][..3] {
                *v += 0.0;
            }
        }
        pose.push(m);
    }
    let deform = pose.iter().zip(&rig.rest).map(|(p, r)| math::mul4(p, &math::inv4(&r.arm_mat))).collect();
    Ok(Resolved { pose, deform })
}

/// Rest channels for every segment of `rig`, keeping those of `keep` whose segment names stay.
pub fn carry_over(rig: &Rig, keep: &[Channel]) -> Vec<Channel> {
    let kept: std::collections::BTreeMap<&str, &Channel> =
        keep.iter().map(|c| (c.segment.as_str(), c)).collect();
    rig.segments
        .iter()
        .map(|s| kept.get(s.name.as_str()).map_or_else(|| Channel::rest(&s.name), |c| (*c).clone()))
        .collect()
}
