//! Branch-free `exp`, `tanh`, `ln` and `cos(2 pi u)` that the compiler can vectorise.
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
//! | [`ln`] | `(0, inf)`, normal numbers | within 2 ulp |
//! | [`sincos_2pi`] | `[0, 1)` | within 1e-15 absolute (the reference `(2 pi u).cos()` itself rounds `2 pi u`) |
//!
//! No fused multiply-add is used (Rust never contracts `a * b + c`), so the
//! results are the same bits whatever instruction set the loop is compiled for.

// The coefficients are fdlibm's and musl's published digits, which round to the doubles meant.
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

/// Natural logarithm of a positive normal `x`, within 2 ulp (musl's `log` without its
/// branches: `x = 2^k m` with `m` in `[sqrt(1/2), sqrt(2))`, then a rational in `m - 1`).
#[inline(always)]
pub fn ln(x: f64) -> f64 {
    const LG1: f64 = 6.666_666_666_666_735_13e-1;
    const LG2: f64 = 3.999_999_999_940_941_908e-1;
    const LG3: f64 = 2.857_142_874_366_239_149e-1;
    const LG4: f64 = 2.222_219_843_214_978_396e-1;
    const LG5: f64 = 1.818_357_216_161_805_012e-1;
    const LG6: f64 = 1.531_383_769_920_937_332e-1;
    const LG7: f64 = 1.479_819_860_511_658_591e-1;
    /// The bits of sqrt(1/2): subtracting them puts the mantissa's cut at sqrt(1/2).
    const SQRT_HALF_BITS: u64 = 0x3fe6_a09e_667f_3bcd;
    let bits = x.to_bits();
    let k = (bits.wrapping_sub(SQRT_HALF_BITS) as i64) >> 52;
    let m = f64::from_bits(bits.wrapping_sub((k as u64) << 52));
    // k as a double without an integer conversion (none vectorises on plain AVX2).
    let kf = f64::from_bits((k as u64).wrapping_add(SHIFT.to_bits())) - SHIFT;
    let f = m - 1.0;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG2 + w * (LG4 + w * LG6));
    let t2 = z * (LG1 + w * (LG3 + w * (LG5 + w * LG7)));
    let r = t2 + t1;
    let hfsq = 0.5 * f * f;
    s * (hfsq + r) + kf * LN2_LO - hfsq + f + kf * LN2_HI
}

/// `(cos(2 pi u), sin(2 pi u))` for `u` in `[0, 1)`, each within 1e-15: the angle is
/// reduced exactly in quarter turns of `u`, then fdlibm's sine and cosine kernels on
/// `[-pi/4, pi/4]`.
#[inline(always)]
pub fn sincos_2pi(u: f64) -> (f64, f64) {
    let y = 4.0 * u;
    let t = y + SHIFT;
    let q = t.to_bits().wrapping_sub(SHIFT.to_bits());
    let r = y - (t - SHIFT);
    let th = r * std::f64::consts::FRAC_PI_2;
    let z = th * th;
    let z2 = z * z;
    let z4 = z2 * z2;
    // fdlibm's kernels, their polynomials in z by Estrin's scheme (shallow trees).
    let sin_poly = (-1.666_666_666_666_663_243_48e-1 + 8.333_333_333_322_489_461_24e-3 * z)
        + (-1.984_126_982_985_794_931_34e-4 + 2.755_731_370_707_006_767_89e-6 * z) * z2
        + (-2.505_076_025_340_686_341_95e-8 + 1.589_690_995_211_550_102_21e-10 * z) * z4;
    let sin = th + th * z * sin_poly;
    let rc = z
        * ((4.166_666_666_666_660_190_37e-2 + -1.388_888_888_887_410_957_49e-3 * z)
            + (2.480_158_728_947_672_941_78e-5 + -2.755_731_435_139_066_330_35e-7 * z) * z2
            + (2.087_572_321_298_174_827_90e-9 + -1.135_964_755_778_819_482_65e-11 * z) * z4);
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let cos = w + (((1.0 - w) - hz) + z * rc);
    // Quarter turn q mod 4 = 0, 1, 2, 3: cos(q pi/2 + th) is cos, -sin, -cos, sin and
    // sin(q pi/2 + th) is sin, cos, -sin, -cos.
    let odd = q & 1 != 0;
    let (c, s) = if odd { (sin, cos) } else { (cos, sin) };
    let c = if (q + 1) & 2 == 0 { c } else { -c };
    let s = if q & 2 == 0 { s } else { -s };
    (c, s)
}

/// `cos(2 pi u)` for `u` in `[0, 1)` ([`sincos_2pi`]'s first half).
#[inline(always)]
pub fn cos_2pi(u: f64) -> f64 {
    sincos_2pi(u).0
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

    #[test]
    fn ln_is_within_2_ulp() {
        let mut worst = 0;
        for x in grid(1e-16, 1.0, 400_000)
            .chain(grid(0.5, 2.0, 200_000))
            .chain(grid(1.0, 1e300, 100_000))
        {
            worst = worst.max(ulps(ln(x), x.ln()));
        }
        assert!(worst <= 2, "worst {worst} ulp");
        assert_eq!(ln(1.0), 0.0);
        assert!((ln(2f64.powi(-53)) - (-53.0 * std::f64::consts::LN_2)).abs() < 1e-13);
    }

    #[test]
    fn sincos_2pi_is_within_1e15() {
        let mut worst = 0.0f64;
        for u in grid(0.0, 1.0 - 1e-17, 1_000_000) {
            let want = (2.0 * std::f64::consts::PI * u).cos();
            worst = worst.max((cos_2pi(u) - want).abs());
        }
        assert!(worst <= 1e-15, "worst {worst:e}");
        assert_eq!(cos_2pi(0.0), 1.0);
        assert_eq!(cos_2pi(0.5), -1.0);
        let mut worst = 0.0f64;
        for u in grid(0.0, 1.0 - 1e-17, 1_000_000) {
            let want = (2.0 * std::f64::consts::PI * u).sin();
            worst = worst.max((sincos_2pi(u).1 - want).abs());
        }
        assert!(worst <= 1e-15, "sine: worst {worst:e}");
        assert_eq!(sincos_2pi(0.25), (0.0, 1.0));
    }
}
