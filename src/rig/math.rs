//! float32 matrix primitives in Blender's operation order (docs/armature-math.md Part B).
//!
//! Matrices are held as Blender holds them, column-major: `m[c][r]` is row `r` of column `c`.
//! Every written operation is one IEEE float32 operation, left to right as parenthesised; Rust
//! never fuses a multiply and an add unless asked, so the bits are the same on every machine.
//! The transcendental functions ([`sinf`], [`cosf`], …) are the C library's as Blender calls
//! them ([`super::clib`], the `libm` crate for [`cbrtf`]) and are used only when a step is
//! recorded, never during evaluation.

use super::clib;

/// A 3-vector.
pub type V3 = [f32; 3];
/// A 3×3 matrix, column-major (`m[c][r]`).
pub type M3 = [[f32; 3]; 3];
/// A 4×4 matrix, column-major (`m[c][r]`).
pub type M4 = [[f32; 4]; 4];

/// The 4×4 identity.
pub const I4: M4 = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
/// The 3×3 identity.
pub const I3: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// `sin` of an `f32` as Blender's C library gives it ([`clib::sinf`]; record time only).
pub fn sinf(x: f32) -> f32 {
    clib::sinf(x)
}
/// `cos` of an `f32` as Blender's C library gives it ([`clib::cosf`]; record time only).
pub fn cosf(x: f32) -> f32 {
    clib::cosf(x)
}
/// `acos` of an `f32` as Blender's C library gives it ([`clib::acosf`]; record time only).
pub fn acosf(x: f32) -> f32 {
    clib::acosf(x)
}
/// `atan2` of `f32`s as Blender's C library gives it ([`clib::atan2f`]; record time only).
pub fn atan2f(y: f32, x: f32) -> f32 {
    clib::atan2f(y, x)
}
/// Cube root of an `f32`, from the `libm` crate, which gives glibc's bits for every
/// non-negative float (the only arguments relic passes; record time only).
pub fn cbrtf(x: f32) -> f32 {
    libm::cbrtf(x)
}

/// Converts row lists (`rows[r][c]`, the files' convention) to column-major.
pub fn m4_from_rows(rows: &[[f32; 4]; 4]) -> M4 {
    let mut m = [[0.0; 4]; 4];
    for (r, row) in rows.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            m[c][r] = *v;
        }
    }
    m
}

/// Converts column-major to row lists.
pub fn m4_to_rows(m: &M4) -> [[f32; 4]; 4] {
    let mut rows = [[0.0; 4]; 4];
    for (c, col) in m.iter().enumerate() {
        for (r, v) in col.iter().enumerate() {
            rows[r][c] = *v;
        }
    }
    rows
}

/// `(a0*b0 + a1*b1) + a2*b2`.
pub fn dot(a: V3, b: V3) -> f32 {
    (a[0] * b[0] + a[1] * b[1]) + a[2] * b[2]
}

/// `sqrt(dot(a, a))`.
pub fn len(a: V3) -> f32 {
    dot(a, a).sqrt()
}

/// `a - b` lane-wise.
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `a + b` lane-wise.
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// `a * s` lane-wise.
pub fn scale(a: V3, s: f32) -> V3 {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// Blender's `normalize_v3_v3`: the unit vector (times the reciprocal length) and the length;
/// zero for a vector of squared length ≤ 1e-35.
pub fn normalize(a: V3) -> (V3, f32) {
    let d = dot(a, a);
    if d > 1.0e-35 {
        let d = d.sqrt();
        (scale(a, 1.0 / d), d)
    } else {
        ([0.0; 3], 0.0)
    }
}

/// The cross product.
pub fn cross(a: V3, b: V3) -> V3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// Blender's `mul_m4_m4m4` (SSE2 path): column `i` of `A·B` is
/// `(B[i][0]*A[0] + B[i][1]*A[1]) + (B[i][2]*A[2] + B[i][3]*A[3])`.
pub fn mul4(a: &M4, b: &M4) -> M4 {
    let mut r = [[0.0; 4]; 4];
    for i in 0..4 {
        for k in 0..4 {
            r[i][k] = (b[i][0] * a[0][k] + b[i][1] * a[1][k]) + (b[i][2] * a[2][k] + b[i][3] * a[3][k]);
        }
    }
    r
}

/// Blender's `mul_m3_m3m3`: column `i` is `(B[i][0]*A[0] + B[i][1]*A[1]) + B[i][2]*A[2]`.
pub fn mul3(a: &M3, b: &M3) -> M3 {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for k in 0..3 {
            r[i][k] = (b[i][0] * a[0][k] + b[i][1] * a[1][k]) + b[i][2] * a[2][k];
        }
    }
    r
}

/// Blender's `mul_v3_m4v3`: `((v0*M[0] + v1*M[1]) + M[2]*v2) + M[3]` lane-wise.
#[inline]
pub fn xform(m: &M4, v: V3) -> V3 {
    let mut r = [0.0; 3];
    for k in 0..3 {
        r[k] = ((v[0] * m[0][k] + v[1] * m[1][k]) + m[2][k] * v[2]) + m[3][k];
    }
    r
}

/// Blender's `mul_mat3_m4_v3`: the 3×3 part of `M` applied to `v`.
pub fn xform3(m: &M4, v: V3) -> V3 {
    let mut r = [0.0; 3];
    for k in 0..3 {
        r[k] = (v[0] * m[0][k] + v[1] * m[1][k]) + m[2][k] * v[2];
    }
    r
}

/// The 3×3 part of a 4×4 matrix.
pub fn m3_of(m: &M4) -> M3 {
    [[m[0][0], m[0][1], m[0][2]], [m[1][0], m[1][1], m[1][2]], [m[2][0], m[2][1], m[2][2]]]
}

/// A 4×4 matrix `[m | t]`.
pub fn m4_from(m: &M3, t: V3) -> M4 {
    [
        [m[0][0], m[0][1], m[0][2], 0.0],
        [m[1][0], m[1][1], m[1][2], 0.0],
        [m[2][0], m[2][1], m[2][2], 0.0],
        [t[0], t[1], t[2], 1.0],
    ]
}

/// Returns column `c` of the 3×3 part.
pub fn col(m: &M4, c: usize) -> V3 {
    [m[c][0], m[c][1], m[c][2]]
}

/// Sets column `c` of the 3×3 part.
pub fn set_col(m: &mut M4, c: usize, v: V3) {
    m[c][0] = v[0];
    m[c][1] = v[1];
    m[c][2] = v[2];
}

/// Blender's `determinant_m3_array` on the 3×3 columns of `m`.
pub fn det3(m: &[[f32; 3]; 3]) -> f32 {
    let t0 = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]);
    let t1 = m[1][0] * (m[0][1] * m[2][2] - m[0][2] * m[2][1]);
    let t2 = m[2][0] * (m[0][1] * m[1][2] - m[0][2] * m[1][1]);
    (t0 - t1) + t2
}

/// Blender's `invert_m3_m3`: the adjugate times `1/det` (left unscaled when det is 0).
pub fn inv3(m: &M3) -> M3 {
    let mut r = [[0.0; 3]; 3];
    r[0][0] = m[1][1] * m[2][2] - m[1][2] * m[2][1];
    r[0][1] = -m[0][1] * m[2][2] + m[0][2] * m[2][1];
    r[0][2] = m[0][1] * m[1][2] - m[0][2] * m[1][1];
    r[1][0] = -m[1][0] * m[2][2] + m[1][2] * m[2][0];
    r[1][1] = m[0][0] * m[2][2] - m[0][2] * m[2][0];
    r[1][2] = -m[0][0] * m[1][2] + m[0][2] * m[1][0];
    r[2][0] = m[1][0] * m[2][1] - m[1][1] * m[2][0];
    r[2][1] = -m[0][0] * m[2][1] + m[0][1] * m[2][0];
    r[2][2] = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    let det = det3(m);
    if det != 0.0 {
        let s = 1.0 / det;
        for c in &mut r {
            for v in c.iter_mut() {
                *v *= s;
            }
        }
    }
    r
}

type L4 = [f32; 4];

fn lh(a: L4, b: L4) -> L4 {
    [a[0], a[1], b[0], b[1]]
}
fn hl(a: L4, b: L4) -> L4 {
    [b[2], b[3], a[2], a[3]]
}
fn shuf(a: L4, b: L4, i: usize) -> L4 {
    [a[i & 3], a[(i >> 2) & 3], b[(i >> 4) & 3], b[(i >> 6) & 3]]
}
fn vm(a: L4, b: L4) -> L4 {
    [a[0] * b[0], a[1] * b[1], a[2] * b[2], a[3] * b[3]]
}
fn va(a: L4, b: L4) -> L4 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]]
}
fn vs(a: L4, b: L4) -> L4 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2], a[3] - b[3]]
}
fn splat(x: f32) -> L4 {
    [x; 4]
}

/// Blender's `invert_m4_m4`: Eigen's float32 2×2-block inverse, emulated lane by lane
/// (docs/armature-math.md Part B). Returns the zero matrix when the determinant is exactly 0.
pub fn inv4(m: &M4) -> M4 {
    let (l1, l2, l3, l4) = (m[0], m[1], m[2], m[3]);
    let (a, b, c, d) = (lh(l1, l2), hl(l2, l1), lh(l3, l4), hl(l4, l3));
    let ab = vs(vm(shuf(a, a, 0x0F), b), vm(shuf(a, a, 0xA5), shuf(b, b, 0x4E)));
    let dc = vs(vm(shuf(d, d, 0x0F), c), vm(shuf(d, d, 0xA5), shuf(c, c, 0x4E)));
    let det2 = |x: L4| {
        let t = vm(shuf(x, x, 0x5F), x);
        t[0] - hl(t, t)[0]
    };
    let (da, db, dcc, dd) = (det2(a), det2(b), det2(c), det2(d));
    let mut t = vm(shuf(dc, dc, 0xD8), ab);
    let mut i_d = va(vm(shuf(c, c, 0xA0), lh(ab, ab)), vm(shuf(c, c, 0xF5), hl(ab, ab)));
    let mut i_a = va(vm(shuf(b, b, 0xA0), lh(dc, dc)), vm(shuf(b, b, 0xF5), hl(dc, dc)));
    t = va(t, hl(t, t));
    let tr = t[0] + shuf(t, t, 1)[0];
    let d1 = da * dd;
    let d2 = db * dcc;
    i_d = vs(vm(d, splat(da)), i_d);
    i_a = vs(vm(a, splat(dd)), i_a);
    let det = (d1 + d2) - tr;
    if det == 0.0 {
        return [[0.0; 4]; 4];
    }
    let rd0 = 1.0 / det;
    let mut i_b = vs(vm(d, shuf(ab, ab, 0x33)), vm(shuf(d, d, 0xB1), shuf(ab, ab, 0x66)));
    let mut i_c = vs(vm(a, shuf(dc, dc, 0x33)), vm(shuf(a, a, 0xB1), shuf(dc, dc, 0x66)));
    let rd = [rd0, -rd0, -rd0, rd0];
    i_b = vs(vm(c, splat(db)), i_b);
    i_c = vs(vm(b, splat(dcc)), i_c);
    i_a = vm(rd, i_a);
    i_b = vm(rd, i_b);
    i_c = vm(rd, i_c);
    i_d = vm(rd, i_d);
    [shuf(i_a, i_b, 0x77), shuf(i_a, i_b, 0x22), shuf(i_c, i_d, 0x77), shuf(i_c, i_d, 0x22)]
}

/// Blender's `axis_angle_normalized_to_mat3` for a unit axis (B.2).
pub fn axis_angle_normalized(axis: V3, angle: f32) -> M3 {
    let (s, c) = (sinf(angle), cosf(angle));
    let ico = 1.0 - c;
    let nsi = scale(axis, s);
    let n00 = (axis[0] * axis[0]) * ico;
    let n01 = (axis[0] * axis[1]) * ico;
    let n11 = (axis[1] * axis[1]) * ico;
    let n02 = (axis[0] * axis[2]) * ico;
    let n12 = (axis[1] * axis[2]) * ico;
    let n22 = (axis[2] * axis[2]) * ico;
    [
        [n00 + c, n01 + nsi[2], n02 - nsi[1]],
        [n01 - nsi[2], n11 + c, n12 + nsi[0]],
        [n02 + nsi[1], n12 - nsi[0], n22 + c],
    ]
}

/// Blender's `vec_roll_to_mat3`: the rest orientation of a segment pointing along `vec` with
/// `roll` (radians), including the near-−Y series and singular branches (docs/armature-math.md A.2).
pub fn vec_roll_to_mat3(vec: V3, roll: f32) -> M3 {
    let (nor, _) = normalize(vec);
    let [x, y, z] = nor;
    let mut theta = 1.0 + y;
    let theta_alt = x * x + z * z;
    let mut b = [[0.0f32; 3]; 3];
    if theta > 6.1e-3 || theta_alt > 2.5e-4f32 * 2.5e-4f32 {
        b[0][1] = -x;
        b[1][0] = x;
        b[1][1] = y;
        b[1][2] = z;
        b[2][1] = -z;
        if theta <= 6.1e-3 {
            theta = (theta_alt * 0.5) + ((theta_alt * theta_alt) * 0.125);
        }
        b[0][0] = 1.0 - (x * x) / theta;
        b[2][2] = 1.0 - (z * z) / theta;
        let xz = ((-x) * z) / theta;
        b[2][0] = xz;
        b[0][2] = xz;
    } else {
        b = I3;
        b[0][0] = -1.0;
        b[1][1] = -1.0;
    }
    mul3(&axis_angle_normalized(nor, roll), &b)
}

/// Lengths of the three columns of the 3×3 part (`mat4_to_size`).
pub fn size(m: &M4) -> V3 {
    [len(col(m, 0)), len(col(m, 1)), len(col(m, 2))]
}

/// `mat4_to_size_fix_shear`: the column lengths scaled so their product is `|det|`.
pub fn size_fix_shear(m: &M4) -> V3 {
    let s = size(m);
    let volume = (s[0] * s[1]) * s[2];
    if volume != 0.0 {
        let f = cbrtf((det3(&m3_of(m)) / volume).abs());
        return scale(s, f);
    }
    s
}

/// Scales column `c` of the 3×3 part by `s[c]` (`rescale_m4`).
pub fn rescale(m: &M4, s: V3) -> M4 {
    let mut r = *m;
    for c in 0..3 {
        set_col(&mut r, c, scale(col(m, c), s[c]));
    }
    r
}

/// `normalize_m4_ex`: normalises the three columns, dividing the row-3 entries by the lengths;
/// returns the matrix and the lengths.
pub fn normalize_m4_ex(m: &M4) -> (M4, V3) {
    let mut r = *m;
    let mut s = [0.0; 3];
    for c in 0..3 {
        let (n, l) = normalize(col(m, c));
        set_col(&mut r, c, n);
        s[c] = l;
        if l != 0.0 {
            r[c][3] /= l;
        }
    }
    (r, s)
}

/// `orthogonalize_stable` about the primary vector `v1` (Blender's `orthogonalize_m4_stable`
/// with axis Y): removes shear between the columns while keeping `v1`'s direction.
fn orthogonalize_stable(v1: V3, v2: V3, v3: V3, normalize_: bool) -> (V3, V3, V3) {
    let (mut v1, mut v2, mut v3) = (v1, v2, v3);
    let len_sq_v1 = dot(v1, v1);
    if len_sq_v1 > 0.0 {
        v2 = add(v2, scale(v1, -dot(v2, v1) / len_sq_v1));
        v3 = add(v3, scale(v1, -dot(v3, v1) / len_sq_v1));
        if normalize_ {
            v1 = scale(v1, 1.0 / len_sq_v1.sqrt());
        }
    }
    let (mut n2, l2) = normalize(v2);
    let (mut n3, l3) = normalize(v3);
    let cos_angle = dot(n2, n3);
    let abs_cos = cos_angle.abs();
    if abs_cos > 1e-4 && abs_cos < 1.0 - f32::EPSILON {
        let angle = acosf(cos_angle);
        let target = angle + ((std::f32::consts::FRAC_PI_2 - angle) / 2.0);
        n2 = add(n2, scale(n3, -cos_angle));
        n2 = scale(n2, sinf(target) / len(n2));
        n2 = add(n2, scale(n3, cosf(target)));
        let tmp = cross(n2, n3);
        n3 = normalize(cross(tmp, n2)).0;
        if !normalize_ {
            let f = sinf(angle).sqrt();
            v2 = scale(n2, l2 * f);
            v3 = scale(n3, l3 * f);
        }
    }
    if normalize_ {
        v2 = n2;
        v3 = n3;
    }
    (v1, v2, v3)
}

/// `orthogonalize_m4_stable(m, 1, normalize)`.
pub fn orthogonalize_m4_stable(m: &M4, normalize_: bool) -> M4 {
    let mut r = *m;
    let (y, x, z) = orthogonalize_stable(col(m, 1), col(m, 0), col(m, 2), normalize_);
    set_col(&mut r, 1, y);
    set_col(&mut r, 0, x);
    set_col(&mut r, 2, z);
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_of_a_rigid_motion() {
        let r = vec_roll_to_mat3([1.0, 2.0, 0.5], 0.3);
        let m = m4_from(&r, [3.0, -1.0, 2.0]);
        let p = mul4(&m, &inv4(&m));
        for c in 0..4 {
            for k in 0..4 {
                let e = if c == k { 1.0 } else { 0.0 };
                assert!((p[c][k] - e).abs() < 1e-6, "{p:?}");
            }
        }
        assert_eq!(inv4(&[[0.0; 4]; 4]), [[0.0; 4]; 4]);
    }

    #[test]
    fn minus_y_takes_the_singular_branch() {
        let m = vec_roll_to_mat3([0.0, -1.0, 0.0], 0.0);
        assert_eq!(m, [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]);
    }
}
