//! Branch-free `exp`, `tanh`, and (in `f32`) `ln` and `sincos(2 pi u)` that the compiler
//! can vectorise.
//!
//! The engine's kernels call these inside loops over vehicles; the standard
//! library's versions are calls into libm, which stop a loop from vectorising.
//! Every function here is a polynomial or rational approximation with a
//! range reduction done with bit operations and a "magic number" rounding, with
//! no branches and no table, so a loop over slices that uses them compiles to
//! SIMD instructions. Accuracy (tested against the standard library over dense
//! grids, see the tests):
//!
//! | function | domain | error |
//! |---|---|---|
//! | [`exp`] | `[-700, 700]` | within 2 ulp |
//! | [`tanh`] | all finite `x` | within 3e-16 absolute; within 4 ulp for `|x| >= 0.55` |
//! | [`ln_f32`] | `(0, inf)`, normal numbers | within 1 `f32` ulp |
//! | [`sincos_2pi_f32`] | `[0, 1]` | within 2e-7 absolute |
//!
//! No fused multiply-add is used (Rust never contracts `a * b + c`), so the
//! results are the same bits whatever instruction set the loop is compiled for.

// The coefficients are fdlibm's, musl's and Cephes' published digits, which round to the
// doubles and floats meant.
#![allow(clippy::excessive_precision)]

/// 1.5 * 2^52: adding and subtracting it rounds a double of magnitude below 2^51 to
/// the nearest integer (ties to even), and the sum's low bits hold that integer.
const SHIFT: f64 = 6_755_399_441_055_744.0;
const LOG2E: f64 = std::f64::consts::LOG2_E;
/// ln 2 split so that `k * LN2_HI` is exact for |k| < 2^20 (fdlibm).
const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-1;
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10;

/// The integer `k` held in the low bits of `t = k + SHIFT`, as an `f64` scale `2^k`.
#[inline(always)]
fn pow2_from_shifted(t: f64) -> f64 {
    let k = t.to_bits().wrapping_sub(SHIFT.to_bits());
    f64::from_bits(k.wrapping_add(1023) << 52)
}

/// `e^x` for `x` in `[-700, 700]`, within 2 ulp (outside that range the result is wrong:
/// callers clamp).
#[inline(always)]
pub fn exp(x: f64) -> f64 {
    let t = x * LOG2E + SHIFT;
    let kf = t - SHIFT;
    // |r| <= ln(2) / 2.
    let r = (x - kf * LN2_HI) - kf * LN2_LO;
    // Taylor series to degree 13 (the remainder is below 5e-18 on |r| <= 0.347):
    // `e^r = 1 + r + r^2 P(r)`, P's 12 terms by Estrin's scheme (a shallow tree instead
    // of Horner's chain of 12 dependent steps, so vectorised lanes do not wait).
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let a0 = 0.5 + 1.666_666_666_666_666_6e-1 * r;
    let a1 = 4.166_666_666_666_666_4e-2 + 8.333_333_333_333_333e-3 * r;
    let a2 = 1.388_888_888_888_889e-3 + 1.984_126_984_126_984e-4 * r;
    let a3 = 2.480_158_730_158_73e-5 + 2.755_731_922_398_589_3e-6 * r;
    let a4 = 2.755_731_922_398_589e-7 + 2.505_210_838_544_172e-8 * r;
    let a5 = 2.087_675_698_786_81e-9 + 1.605_904_383_682_161_3e-10 * r;
    let b0 = a0 + a1 * r2;
    let b1 = a2 + a3 * r2;
    let b2 = a4 + a5 * r2;
    let poly = (b0 + b1 * r4) + b2 * r8;
    let p = r + r2 * poly;
    (1.0 + p) * pow2_from_shifted(t)
}

/// `tanh(x)` as `1 - 2 / (e^(2|x|) + 1)` with the sign of `x`: within 3e-16 of the
/// true value everywhere (absolute; the relative error grows near 0, where the
/// subtraction cancels), within 4 ulp for `|x| >= 0.55`; exactly `±1` beyond 19.1.
#[inline(always)]
pub fn tanh(x: f64) -> f64 {
    let ax = x.abs().min(20.0);
    let e = exp(2.0 * ax);
    let t = 1.0 - 2.0 / (e + 1.0);
    t.copysign(x)
}

/// 1.5 * 2^23: adding and subtracting it rounds an `f32` of magnitude below 2^22 to the
/// nearest integer (ties to even), and the sum's low bits hold that integer.
const SHIFT_F32: f32 = 12_582_912.0;

/// Natural logarithm of a positive normal `f32`, within 1 ulp (musl's `logf` without its
/// branches: `x = 2^k m` with `m` in `[sqrt(1/2), sqrt(2))`, then a rational in `m - 1`).
#[inline(always)]
pub fn ln_f32(x: f32) -> f32 {
    const LG1: f32 = 0.666_666_626_93;
    const LG2: f32 = 0.400_009_721_52;
    const LG3: f32 = 0.284_987_866_88;
    const LG4: f32 = 0.242_790_788_41;
    const LN2_HI: f32 = 6.931_381_225_6e-1;
    const LN2_LO: f32 = 9.058_000_614_5e-6;
    /// The bits of sqrt(1/2) in `f32`.
    const SQRT_HALF_BITS: u32 = 0x3f35_04f3;
    let ix = x.to_bits().wrapping_add(0x3f80_0000 - SQRT_HALF_BITS);
    let k = (ix >> 23) as i32 - 0x7f;
    let m = f32::from_bits((ix & 0x007f_ffff) + SQRT_HALF_BITS);
    let f = m - 1.0;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * LG4);
    let t2 = z * (LG1 + w * LG3);
    let r = t2 + t1;
    let hfsq = 0.5 * f * f;
    let kf = k as f32;
    s * (hfsq + r) + kf * LN2_LO - hfsq + f + kf * LN2_HI
}

/// `(cos(2 pi u), sin(2 pi u))` in `f32` for `u` in `[0, 1]`, each within 2e-7: the angle
/// is reduced exactly in quarter turns of `u`, then Cephes' `sinf` and `cosf` polynomials
/// on `[-pi/4, pi/4]`.
#[inline(always)]
pub fn sincos_2pi_f32(u: f32) -> (f32, f32) {
    let y = 4.0 * u;
    let t = y + SHIFT_F32;
    let q = t.to_bits().wrapping_sub(SHIFT_F32.to_bits());
    let r = y - (t - SHIFT_F32);
    let th = r * std::f32::consts::FRAC_PI_2;
    let z = th * th;
    let sin =
        th + th * z * (-1.666_665_461_1e-1 + z * (8.332_160_873_6e-3 + z * -1.951_529_589_1e-4));
    let cos = (1.0 - 0.5 * z)
        + z * z
            * (4.166_664_568_298_827e-2
                + z * (-1.388_731_625_493_765e-3 + z * 2.443_315_711_809_948e-5));
    // Quarter turn q mod 4 = 0, 1, 2, 3: cos(q pi/2 + th) is cos, -sin, -cos, sin and
    // sin(q pi/2 + th) is sin, cos, -sin, -cos.
    let odd = q & 1 != 0;
    let (c, s) = if odd { (sin, cos) } else { (cos, sin) };
    let c = if (q + 1) & 2 == 0 { c } else { -c };
    let s = if q & 2 == 0 { s } else { -s };
    (c, s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        let d = (a - b).abs();
        let ulp = f64::EPSILON * b.abs().max(f64::MIN_POSITIVE);
        (d / ulp).ceil() as u64
    }

    /// A dense grid over [lo, hi] with irregular steps.
    fn grid(lo: f64, hi: f64, n: usize) -> impl Iterator<Item = f64> {
        (0..=n).map(move |i| {
            let f = i as f64 / n as f64;
            lo + (hi - lo) * (f + 0.37 * (f * 977.0).sin() / n as f64).clamp(0.0, 1.0)
        })
    }

    #[test]
    fn exp_is_within_2_ulp() {
        let mut worst = 0;
        for x in grid(-700.0, 700.0, 400_000).chain(grid(-1.0, 1.0, 200_000)) {
            worst = worst.max(ulps(exp(x), x.exp()));
        }
        assert!(worst <= 2, "worst {worst} ulp");
        assert_eq!(exp(0.0), 1.0);
    }

    #[test]
    fn tanh_is_within_3e16_and_4_ulp_away_from_zero() {
        let (mut abs, mut rel) = (0.0f64, 0);
        for x in grid(-25.0, 25.0, 800_000).chain(grid(-0.01, 0.01, 10_000)) {
            let (f, s) = (tanh(x), x.tanh());
            abs = abs.max((f - s).abs());
            if x.abs() >= 0.55 {
                rel = rel.max(ulps(f, s));
            }
        }
        assert!(abs <= 3e-16, "worst absolute error {abs:e}");
        assert!(rel <= 4, "worst {rel} ulp");
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(30.0), 1.0);
        assert_eq!(tanh(-1e300), -1.0);
    }

    /// `a`'s distance from the `f64` reference `b` in units of the `f32` spacing at `b`
    /// (the gap from `b` rounded to `f32` to the next float away from zero).
    fn ulps_f32(a: f32, b: f64) -> f64 {
        let r = (b as f32).abs();
        let ulp = f64::from(f32::from_bits(r.to_bits() + 1)) - f64::from(r);
        (f64::from(a) - b).abs() / ulp
    }

    #[test]
    fn ln_f32_is_within_1_ulp() {
        let mut worst = 0.0f64;
        for x in grid(2f64.powi(-33), 1.0, 1_000_000)
            .chain(grid(0.5, 2.0, 200_000))
            .chain(grid(1.0, 3e38, 200_000))
            .chain((0..2_000).map(|k| 2f64.powf(-126.0 + 0.127 * k as f64)))
        {
            let x = x as f32;
            worst = worst.max(ulps_f32(ln_f32(x), f64::from(x).ln()));
        }
        // Every uniform Box-Muller's radius takes, (k + 1/2) 2^-31 for small k.
        for k in 0..100_000u32 {
            let x = crate::random::counter_rng::unit_f32(2 * k);
            worst = worst.max(ulps_f32(ln_f32(x), f64::from(x).ln()));
        }
        assert!(worst <= 1.0, "worst {worst} ulp");
        assert_eq!(ln_f32(1.0), 0.0);
    }

    #[test]
    fn sincos_2pi_f32_is_within_2e7() {
        let (mut wc, mut ws) = (0.0f64, 0.0f64);
        for u in grid(0.0, 1.0, 2_000_000) {
            let u = u as f32;
            let th = 2.0 * std::f64::consts::PI * f64::from(u);
            let (c, s) = sincos_2pi_f32(u);
            wc = wc.max((f64::from(c) - th.cos()).abs());
            ws = ws.max((f64::from(s) - th.sin()).abs());
        }
        assert!(wc <= 2e-7 && ws <= 2e-7, "worst cosine {wc:e}, sine {ws:e}");
        assert_eq!(sincos_2pi_f32(0.0), (1.0, 0.0));
        assert_eq!(sincos_2pi_f32(0.25), (0.0, 1.0));
        assert_eq!(sincos_2pi_f32(0.5), (-1.0, -0.0));
        assert_eq!(sincos_2pi_f32(1.0), (1.0, 0.0));
    }
}
