//! The C library's float functions that Blender's pose and rest math calls, reproduced bit for
//! bit: glibc 2.36 on x86-64, the library the oracle's Blender 3.4.1 runs on
//! (docs/armature-math.md B.7). None of them is correctly rounded, so a correctly rounded or
//! merely accurate function (the `libm` crate's) gives other last bits in 1–10 % of arguments,
//! and a rest or pose matrix one ulp away from Blender's.
//!
//! `sinf` and `cosf` are glibc's double-precision polynomial on `[−π/4, π/4]` after a reduction
//! by π/2 (one fused multiply-subtract below 120, a 4/π table above), with the fused
//! multiply-adds of the variant glibc runs on every x86-64 processor with FMA; `acosf` and
//! `atan2f` are the classic fdlibm float32 algorithms. Each equals glibc's on every argument
//! checked: all 2³² floats for `sinf`, `cosf` and `atan2f(y, 1)`, every float in `[−1, 1]` for
//! `acosf`, 40 million argument pairs for `atan2f`. They run when a step is recorded, never
//! during evaluation; the fused multiply-add is the `libm` crate's `fma`, exact on every machine.

/// The double cosine polynomial `c0 + c1 r² + … + c4 r⁸` on `[−π/4, π/4]`.
const COS: [u64; 5] = [
    0x3ff0_0000_0000_0000,
    0xbfdf_ffff_fd0c_621c,
    0x3fa5_5553_e106_8f19,
    0xbf56_c087_e89a_359d,
    0x3ef9_9343_027b_f8c3,
];
/// The double sine polynomial `r + s1 r³ + s2 r⁵ + s3 r⁷`.
const SIN: [u64; 3] = [0xbfc5_5554_5995_a603, 0x3f81_1076_0523_0bc4, 0xbf29_94eb_3774_cf24];
/// 4/π to 192 bits, entry `i` holding bits `8i − 24 … 8i + 7` (so any 32-bit window is one load).
const FOUR_OVER_PI: [u32; 24] = [
    0x0000_00a2,
    0x0000_a2f9,
    0x00a2_f983,
    0xa2f9_836e,
    0xf983_6e4e,
    0x836e_4e44,
    0x6e4e_4415,
    0x4e44_1529,
    0x4415_29fc,
    0x1529_fc27,
    0x29fc_2757,
    0xfc27_57d1,
    0x2757_d1f5,
    0x57d1_f534,
    0xd1f5_34dd,
    0xf534_ddc0,
    0x34dd_c0db,
    0xddc0_db62,
    0xc0db_6295,
    0xdb62_9599,
    0x6295_993c,
    0x9599_3c43,
    0x993c_4390,
    0x3c43_9041,
];

fn fma(a: f64, b: f64, c: f64) -> f64 {
    libm::fma(a, b, c)
}

/// Bits 20–30 of a float: its exponent and the top three bits of its mantissa.
fn abs_top12(x: f32) -> u32 {
    (x.to_bits() >> 20) & 0x7ff
}

/// The sine (`cosine` false) or cosine polynomial at `r` with `r2 = r²`; `negate` flips the
/// cosine's sign (glibc's second coefficient table).
fn sin_cos_poly(r: f64, r2: f64, cosine: bool, negate: bool) -> f32 {
    let d = f64::from_bits;
    if cosine {
        let c = |i: usize| if negate { -d(COS[i]) } else { d(COS[i]) };
        let r4 = r2 * r2;
        let low = fma(r2, c(1), c(0));
        let high = fma(r2, c(4), c(3));
        let r6 = r2 * r4;
        let mid = fma(r4, c(2), low);
        fma(high, r6, mid) as f32
    } else {
        let r3 = r2 * r;
        let high = fma(r2, d(SIN[2]), d(SIN[1]));
        let r5 = r3 * r2;
        let low = fma(r3, d(SIN[0]), r);
        fma(high, r5, low) as f32
    }
}

/// `x` minus the nearest multiple `n` of π/2, and `n`, for `|x| < 120`: `n` from `x · 2^24 · 2/π`
/// truncated, rounded at bit 24; then one fused `x − n · π/2`.
fn reduce_fast(x: f64) -> (f64, u32) {
    const TWO_OVER_PI_2_24: f64 = f64::from_bits(0x4164_5f30_6dc9_c883);
    const PI_2: f64 = f64::from_bits(0x3ff9_21fb_5444_2d18);
    let n = ((x * TWO_OVER_PI_2_24) as i32).wrapping_add(0x80_0000) >> 24;
    (fma(-f64::from(n), PI_2, x), n as u32)
}

/// The same for a finite `|x| ≥ 120` given by its bits: the mantissa times a 96-bit window of
/// 4/π in integers, whose top two bits are the quadrant and the rest the fraction (scaled by
/// `2π · 2^−64`). The sign of `x` is ignored.
fn reduce_large(bits: u32) -> (f64, u32) {
    const PI_2_64: f64 = f64::from_bits(0x3c19_21fb_5444_2d18);
    let k = ((bits >> 26) & 15) as usize;
    let m = ((bits & 0xff_ffff) | 0x80_0000) << ((bits >> 23) & 7);
    let top = u64::from(m.wrapping_mul(FOUR_OVER_PI[k]));
    let mid = u64::from(m) * u64::from(FOUR_OVER_PI[k + 4]);
    let low = u64::from(m) * u64::from(FOUR_OVER_PI[k + 8]);
    let mut frac = ((low >> 32) | (top << 32)).wrapping_add(mid);
    let n = frac.wrapping_add(1 << 61) >> 62;
    frac = frac.wrapping_sub(n << 62);
    ((frac as i64) as f64 * PI_2_64, n as u32)
}

fn sin_or_cos(y: f32, cosine: bool) -> f32 {
    let x = f64::from(y);
    let top = abs_top12(y);
    if top < abs_top12(std::f32::consts::FRAC_PI_4) {
        if top < abs_top12(1.0 / 4096.0) {
            return if cosine { 1.0 } else { y };
        }
        return sin_cos_poly(x, x * x, cosine, false);
    }
    let (r, n, quadrant) = if top < abs_top12(120.0) {
        let (r, n) = reduce_fast(x);
        (r, n, n)
    } else if top < abs_top12(f32::INFINITY) {
        let (r, n) = reduce_large(y.to_bits());
        (r, n, n.wrapping_add(y.to_bits() >> 31))
    } else {
        return f32::NAN;
    };
    // The sine's sign in quadrants 0..3 is + − − +; quadrants 2 and 3 negate the cosine.
    let sign = if matches!(quadrant & 3, 1 | 2) { -1.0 } else { 1.0 };
    let odd = n & 1 == 1;
    sin_cos_poly(r * sign, r * r, odd != cosine, quadrant & 2 != 0)
}

/// `sinf`.
pub fn sinf(x: f32) -> f32 {
    sin_or_cos(x, false)
}

/// `cosf`.
pub fn cosf(x: f32) -> f32 {
    sin_or_cos(x, true)
}

/// `acosf`: the fdlibm float32 arc cosine, `π/2 − (x + x·p(x²)/q(x²))` for `|x| < 1/2` and the
/// half angle `2 asin √((1 − |x|)/2)` (taken from π for negative `x`) above, with the square
/// root split in a high and a low part for positive `x`.
pub fn acosf(x: f32) -> f32 {
    const PI: f32 = f32::from_bits(0x4049_0fda);
    const PIO2_HI: f32 = f32::from_bits(0x3fc9_0fda);
    const PIO2_LO: f32 = f32::from_bits(0x33a2_2168);
    const P: [u32; 6] = [0x3e2a_aaab, 0xbea6_b090, 0x3e4e_0aa8, 0xbd24_1146, 0x3a4f_7f04, 0x3811_ef08];
    const Q: [u32; 4] = [0xc019_d139, 0x4001_572d, 0xbf30_3361, 0x3d9d_c62e];
    let p = P.map(f32::from_bits);
    let q = Q.map(f32::from_bits);
    let ratio = |z: f32| {
        let num = z * (p[0] + z * (p[1] + z * (p[2] + z * (p[3] + z * (p[4] + z * p[5])))));
        let den = 1.0 + z * (q[0] + z * (q[1] + z * (q[2] + z * q[3])));
        num / den
    };
    let bits = x.to_bits();
    let ix = bits & 0x7fff_ffff;
    let negative = bits >> 31 != 0;
    if ix == 0x3f80_0000 {
        return if negative { PI + 2.0 * PIO2_LO } else { 0.0 };
    }
    if ix > 0x3f80_0000 {
        return f32::NAN;
    }
    if ix < 0x3f00_0000 {
        if ix <= 0x3280_0000 {
            return PIO2_HI + PIO2_LO;
        }
        return PIO2_HI - (x - (PIO2_LO - x * ratio(x * x)));
    }
    if negative {
        let z = (1.0 + x) * 0.5;
        let s = z.sqrt();
        let w = ratio(z) * s - PIO2_LO;
        return PI - 2.0 * (s + w);
    }
    let z = (1.0 - x) * 0.5;
    let s = z.sqrt();
    let high = f32::from_bits(s.to_bits() & 0xffff_f000);
    let c = (z - high * high) / (s + high);
    2.0 * (high + (ratio(z) * s + c))
}

/// `atan2f`: the fdlibm float32 arc tangent, quadrants and special values as C99's `atan2`.
/// It gives a segment's local roll (docs/armature-math.md B.2). The `libm` crate's `atan2f`,
/// nearer the true value, differs from it in about one argument pair in ten.
pub fn atan2f(y: f32, x: f32) -> f32 {
    const PI: f32 = f32::from_bits(0x4049_0fdb);
    const PI_2: f32 = f32::from_bits(0x3fc9_0fdb);
    const PI_4: f32 = f32::from_bits(0x3f49_0fdb);
    const PI_LO: f32 = f32::from_bits(0xb3bb_bd2e);
    const TINY: f32 = 1.0e-30;
    if x.is_nan() || y.is_nan() {
        return x + y;
    }
    let (hx, hy) = (x.to_bits(), y.to_bits());
    let (ix, iy) = (hx & 0x7fff_ffff, hy & 0x7fff_ffff);
    if hx == 0x3f80_0000 {
        return atanf(y);
    }
    // Quadrant: bit 0 the sign of y, bit 1 the sign of x.
    let quadrant = ((hy >> 31) & 1) | ((hx >> 30) & 2);
    let toward_y = |a: f32| if hy >> 31 != 0 { -a - TINY } else { a + TINY };
    if iy == 0 {
        return match quadrant {
            0 | 1 => y,
            2 => PI + TINY,
            _ => -PI - TINY,
        };
    }
    if ix == 0 || iy == 0x7f80_0000 && ix != 0x7f80_0000 {
        return toward_y(PI_2);
    }
    if ix == 0x7f80_0000 {
        return match (iy == 0x7f80_0000, quadrant) {
            (true, 0) => PI_4 + TINY,
            (true, 1) => -PI_4 - TINY,
            (true, 2) => 3.0 * PI_4 + TINY,
            (true, _) => -3.0 * PI_4 - TINY,
            (false, 0) => 0.0,
            (false, 1) => -0.0,
            (false, 2) => PI + TINY,
            (false, _) => -PI - TINY,
        };
    }
    // Exponent difference: beyond 2^60 the quotient is not formed.
    let k = (iy as i32 - ix as i32) >> 23;
    let z = if k > 60 {
        PI_2 + 0.5 * PI_LO
    } else if hx >> 31 != 0 && k < -60 {
        0.0
    } else {
        atanf((y / x).abs())
    };
    match quadrant {
        0 => z,
        1 => -z,
        2 => PI - (z - PI_LO),
        _ => (z - PI_LO) - PI,
    }
}

/// The float32 arc tangent behind [`atan2f`]: `|x|` is reduced to `[0, 7/16)` directly or by
/// `atan x = atan c + atan((x − c)/(1 + c x))` about `c` = 1/2, 1, 3/2 or ∞ (each `atan c` held
/// as a high and a low part), then `atan t = t − t·(s1 + s2)` with the degree-23 odd polynomial
/// split into its even and odd halves in `w = t⁴`, every step one float32 operation.
fn atanf(x: f32) -> f32 {
    const ATAN_HI: [u32; 4] = [0x3eed_6338, 0x3f49_0fda, 0x3f7b_985e, 0x3fc9_0fda];
    const ATAN_LO: [u32; 4] = [0x31ac_3769, 0x3322_2168, 0x3314_0fb4, 0x33a2_2168];
    const COEF: [u32; 11] = [
        0x3eaa_aaab,
        0xbe4c_cccd,
        0x3e12_4925,
        0xbde3_8e38,
        0x3dba_2e6e,
        0xbd9d_8795,
        0x3d88_6b35,
        0xbd6e_f16b,
        0x3d4b_da59,
        0xbd15_a221,
        0x3c85_69d7,
    ];
    let hi = |i: usize| f32::from_bits(ATAN_HI[i]);
    let lo = |i: usize| f32::from_bits(ATAN_LO[i]);
    let a = COEF.map(f32::from_bits);
    let ix = x.to_bits() & 0x7fff_ffff;
    let negative = x.to_bits() >> 31 != 0;
    if ix >= 0x4c00_0000 {
        // |x| ≥ 2^25 (or NaN): ±π/2.
        if ix > 0x7f80_0000 {
            return x + x;
        }
        return if negative { -hi(3) - lo(3) } else { hi(3) + lo(3) };
    }
    let (id, t) = if ix < 0x3ee0_0000 {
        if ix < 0x3100_0000 {
            return x;
        }
        (None, x)
    } else {
        let m = x.abs();
        if ix < 0x3f30_0000 {
            (Some(0), (2.0 * m - 1.0) / (2.0 + m))
        } else if ix < 0x3f98_0000 {
            (Some(1), (m - 1.0) / (m + 1.0))
        } else if ix < 0x401c_0000 {
            (Some(2), (m - 1.5) / (1.0 + 1.5 * m))
        } else {
            (Some(3), -1.0 / m)
        }
    };
    let z = t * t;
    let w = z * z;
    let s1 = z * (a[0] + w * (a[2] + w * (a[4] + w * (a[6] + w * (a[8] + w * a[10])))));
    let s2 = w * (a[1] + w * (a[3] + w * (a[5] + w * (a[7] + w * a[9]))));
    match id {
        None => t - t * (s1 + s2),
        Some(i) => {
            let r = hi(i) - ((t * (s1 + s2) - lo(i)) - t);
            if negative { -r } else { r }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Arguments where glibc 2.36's result (Blender's) is not the correctly rounded value, in
    /// the polynomial range, the fast reduction and the table reduction, with that result.
    #[test]
    fn sinf_and_cosf_give_blenders_bits() {
        let sin: [(u32, u32); 6] = [
            (0x3e2b_555c, 0x3e2a_88ff),
            (0x3f1f_3383, 0x3f15_22ea),
            (0x4231_ffd4, 0x3efd_4e7d),
            (0xc246_d640, 0x3f07_2b92),
            (0x4652_0d6c, 0xbeec_a8e9),
            (0x4875_302b, 0x3e89_42c2),
        ];
        let cos: [(u32, u32); 6] = [
            (0x3f25_b887, 0x3f4c_3531),
            (0x3f24_8e1f, 0x3f4c_e89c),
            (0xc226_b6f7, 0xbf2b_41b8),
            (0xc2c5_704f, 0xbe74_380b),
            (0x48f0_a604, 0x3e5d_9300),
            (0xc7ae_128b, 0xbea4_61fa),
        ];
        for (x, want) in sin {
            assert_eq!(sinf(f32::from_bits(x)).to_bits(), want, "sinf({:e})", f32::from_bits(x));
        }
        for (x, want) in cos {
            assert_eq!(cosf(f32::from_bits(x)).to_bits(), want, "cosf({:e})", f32::from_bits(x));
        }
        assert_eq!(sinf(-0.0).to_bits(), (-0.0f32).to_bits());
        assert_eq!(cosf(1e-5), 1.0);
        assert!(sinf(f32::INFINITY).is_nan() && cosf(f32::NAN).is_nan());
    }

    #[test]
    fn acosf_gives_blenders_bits() {
        let cases: [(u32, u32); 6] = [
            (0xbf32_ba7f, 0x4015_fdd6),
            (0xbf09_3cf3, 0x4008_bde6),
            (0xbe8b_a9d7, 0x3fec_6d0c),
            (0xbf41_1ad3, 0x401b_39e0),
            (0xbf34_f083, 0x4016_c4aa),
            (0xbe88_7fda, 0x3feb_9ac2),
        ];
        for (x, want) in cases {
            assert_eq!(acosf(f32::from_bits(x)).to_bits(), want, "acosf({:e})", f32::from_bits(x));
        }
        assert_eq!(acosf(1.0), 0.0);
        assert_eq!(acosf(-1.0), std::f32::consts::PI);
        assert_eq!(acosf(0.0), std::f32::consts::FRAC_PI_2);
        assert!(acosf(1.5).is_nan());
    }

    /// Argument pairs where glibc 2.36's `atan2f` (Blender's) is not the correctly rounded
    /// value, with its result: the first is the local roll of the edge case's `near_minus_y`.
    #[test]
    fn atan2f_gives_blenders_bits() {
        let cases: [(u32, u32, u32); 8] = [
            (0x3ec7_61d8, 0x3f6b_caa7, 0x3ecc_cccd),
            (0x3e82_7ddb, 0x3f65_3a1b, 0x3e8d_fa5b),
            (0xbf23_77d5, 0x3e27_1dfd, 0xbfa9_0882),
            (0x3d4e_68e6, 0x3f40_1206, 0x3d89_598a),
            (0x3ec7_fb82, 0x3e41_44fe, 0x3f8f_71fa),
            (0xbd54_2fb9, 0x3ea8_1784, 0xbe20_4197),
            (0x3e96_a8f2, 0x3f7c_7712, 0x3e94_76aa),
            (0xbe69_e62d, 0x3eac_b34c, 0xbf18_621c),
        ];
        for (y, x, want) in cases {
            let (y, x) = (f32::from_bits(y), f32::from_bits(x));
            assert_eq!(atan2f(y, x).to_bits(), want, "atan2f({y:e}, {x:e})");
        }
        // The quadrants and the special values.
        let pi = std::f32::consts::PI;
        assert_eq!(atan2f(0.0, -1.0), pi);
        assert_eq!(atan2f(-0.0, -1.0), -pi);
        assert_eq!(atan2f(-0.0, 1.0).to_bits(), (-0.0f32).to_bits());
        assert_eq!(atan2f(1.0, 0.0), std::f32::consts::FRAC_PI_2);
        assert_eq!(atan2f(f32::INFINITY, f32::NEG_INFINITY), 3.0 * std::f32::consts::FRAC_PI_4);
        assert_eq!(atan2f(1.0, 1.0), std::f32::consts::FRAC_PI_4);
        assert_eq!(atan2f(-1.0, -1.0), -3.0 * std::f32::consts::FRAC_PI_4);
        assert!(atan2f(f32::NAN, 1.0).is_nan());
    }
}
