//! Intelligent Driver Model (Treiber, Hennecke, Helbing 2000).
//!
//! `a = amax [1 - (v/v0)^delta - (s*/s)^2]`,
//! `s* = s0 + max(0, v T + v (v - vl) / (2 sqrt(amax b)))`.

use super::{each_driver, positive, CarFollowing, Coefs};
use serde::{Deserialize, Serialize};

/// The IDM.
#[derive(Debug, Clone, Copy)]
pub struct Idm;

/// IDM parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IdmParams {
    /// Desired speed v0 in m/s.
    pub v0_mps: f64,
    /// Time headway T in s.
    pub t_headway_s: f64,
    /// Maximum acceleration amax in m/s^2.
    pub a_max_mps2: f64,
    /// Comfortable deceleration b in m/s^2.
    pub b_comf_mps2: f64,
    /// Acceleration exponent delta.
    pub delta: f64,
    /// Jam distance s0 in m.
    pub s0_m: f64,
}

impl Default for IdmParams {
    /// The common ring defaults of models.md.
    fn default() -> Self {
        IdmParams {
            v0_mps: 30.0,
            t_headway_s: 1.0,
            a_max_mps2: 1.0,
            b_comf_mps2: 1.5,
            delta: 4.0,
            s0_m: 2.0,
        }
    }
}

/// `x^delta`, by multiplications for a whole `delta` from 1 to 8 (the usual 4 is
/// `(x^2)^2`), else by `powf`: within 3 ulp of `powf` (tested), at a fraction of its cost.
#[inline]
pub fn pow_delta(x: f64, delta: f64) -> f64 {
    if delta == 4.0 {
        let x2 = x * x;
        x2 * x2
    } else if delta.fract() == 0.0 && (1.0..=8.0).contains(&delta) {
        x.powi(delta as i32)
    } else {
        x.powf(delta)
    }
}

/// The IDM's kernel coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IdmCoef {
    /// amax in m/s^2.
    pub a_max_mps2: f64,
    /// 1 / v0 in s/m.
    pub inv_v0_s_per_m: f64,
    /// T in s.
    pub t_headway_s: f64,
    /// 1 / (2 sqrt(amax b)) in s^2/m.
    pub inv_2_sqrt_ab: f64,
    /// s0 in m.
    pub s0_m: f64,
    /// delta.
    pub delta: f64,
}

impl Idm {
    /// The kernel with `(v / v0)^delta` computed by `pow`.
    #[inline(always)]
    fn kernel_with(
        c: &IdmCoef,
        gap_m: f64,
        v_mps: f64,
        v_lead_mps: f64,
        pow: impl Fn(f64, f64) -> f64,
    ) -> f64 {
        let s = gap_m.max(0.01);
        let s_star = c.s0_m
            + (v_mps * c.t_headway_s + v_mps * (v_mps - v_lead_mps) * c.inv_2_sqrt_ab).max(0.0);
        let r = s_star / s;
        c.a_max_mps2 * (1.0 - pow(v_mps * c.inv_v0_s_per_m, c.delta) - r * r)
    }
}

impl CarFollowing for Idm {
    type Params = IdmParams;
    type State = ();
    type Coef = IdmCoef;
    const NAME: &'static str = "idm";
    const STATELESS: bool = true;

    fn coef(p: &IdmParams) -> IdmCoef {
        IdmCoef {
            a_max_mps2: p.a_max_mps2,
            inv_v0_s_per_m: 1.0 / p.v0_mps,
            t_headway_s: p.t_headway_s,
            inv_2_sqrt_ab: 1.0 / (2.0 * (p.a_max_mps2 * p.b_comf_mps2).sqrt()),
            s0_m: p.s0_m,
            delta: p.delta,
        }
    }

    /// `accel` with reciprocals multiplied instead of divisions: within a few ulp of
    /// `amax` times each term.
    #[inline(always)]
    fn accel_kernel(c: &IdmCoef, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64 {
        Self::kernel_with(c, gap_m, v_mps, v_lead_mps, pow_delta)
    }

    /// The usual delta = 4 for every driver runs a loop with `(x^2)^2` and no branch.
    #[inline(always)]
    fn accel_block(
        coefs: &Coefs<IdmCoef>,
        k0: usize,
        gap_m: &[f64],
        v_mps: &[f64],
        v_lead_mps: &[f64],
        out: &mut [f64],
    ) {
        if coefs.all(|c| c.delta == 4.0) {
            let pow4 = |x: f64, _d: f64| {
                let x2 = x * x;
                x2 * x2
            };
            each_driver(coefs, k0, gap_m, v_mps, v_lead_mps, out, |c, g, v, vl| {
                Self::kernel_with(c, g, v, vl, pow4)
            });
        } else {
            each_driver(coefs, k0, gap_m, v_mps, v_lead_mps, out, Self::accel_kernel);
        }
    }

    #[inline]
    fn accel(p: &IdmParams, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64 {
        let s = gap_m.max(0.01);
        let s_star = p.s0_m
            + (v_mps * p.t_headway_s
                + v_mps * (v_mps - v_lead_mps) / (2.0 * (p.a_max_mps2 * p.b_comf_mps2).sqrt()))
            .max(0.0);
        let r = s_star / s;
        p.a_max_mps2 * (1.0 - pow_delta(v_mps / p.v0_mps, p.delta) - r * r)
    }

    /// Solves `accel(s, v, v) = 0` for v by bisection (monotone in v).
    fn equilibrium_speed(p: &IdmParams, gap_m: f64) -> f64 {
        if gap_m <= p.s0_m {
            return 0.0;
        }
        let f = |v: f64| {
            let r = (p.s0_m + v * p.t_headway_s) / gap_m;
            1.0 - pow_delta(v / p.v0_mps, p.delta) - r * r
        };
        let (mut lo, mut hi) = (0.0_f64, p.v0_mps);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo < 1e-15 {
                break;
            }
        }
        0.5 * (lo + hi)
    }

    fn validate(p: &IdmParams) -> Result<(), (&'static str, String)> {
        positive("v0_mps", p.v0_mps)?;
        positive("t_headway_s", p.t_headway_s)?;
        positive("a_max_mps2", p.a_max_mps2)?;
        positive("b_comf_mps2", p.b_comf_mps2)?;
        positive("delta", p.delta)?;
        positive("s0_m", p.s0_m)?;
        Ok(())
    }

    /// The desired speed v0 at most the limit (as SUMO and traffic-simulation.de do).
    fn limited(p: &IdmParams, v_limit_mps: f64) -> IdmParams {
        IdmParams {
            v0_mps: p.v0_mps.min(v_limit_mps),
            ..*p
        }
    }
    fn perturbed(p: &IdmParams, f: &mut dyn FnMut() -> f64) -> IdmParams {
        IdmParams {
            v0_mps: p.v0_mps * f(),
            t_headway_s: p.t_headway_s * f(),
            a_max_mps2: p.a_max_mps2 * f(),
            b_comf_mps2: p.b_comf_mps2 * f(),
            delta: p.delta,
            s0_m: p.s0_m * f(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Relative difference in units of f64's epsilon.
    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            0.0
        } else {
            ((a - b) / b.abs().max(f64::MIN_POSITIVE)).abs() / f64::EPSILON
        }
    }

    #[test]
    fn whole_exponents_by_multiplication_are_within_3_ulp_of_powf() {
        let mut worst: f64 = 0.0;
        for delta in [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0] {
            for k in 0..=10_000 {
                let x = k as f64 / 5_000.0; // v / v0 from 0 to 2
                let e = ulps(pow_delta(x, delta), x.powf(delta));
                worst = worst.max(e);
                assert!(e <= 3.0, "delta {delta}, x {x}: {e} ulp");
            }
        }
        assert!(
            worst > 0.0,
            "the fast path differs from powf somewhere, or it is not used"
        );
        // Other exponents are powf itself.
        assert_eq!(pow_delta(0.7, 4.5), 0.7f64.powf(4.5));
        assert_eq!(pow_delta(0.7, 0.5), 0.7f64.powf(0.5));
    }

    #[test]
    fn the_fast_acceleration_is_the_formula_to_a_few_ulp_of_amax() {
        let p = IdmParams::default();
        for gap in [0.5, 3.0, 7.33, 20.0, 100.0] {
            for v in [0.0, 1.0, 5.0, 12.0, 29.0, 35.0] {
                for vl in [0.0, 4.0, 10.0] {
                    let s = f64::max(gap, 0.01);
                    let s_star = p.s0_m
                        + (v * p.t_headway_s
                            + v * (v - vl) / (2.0 * (p.a_max_mps2 * p.b_comf_mps2).sqrt()))
                        .max(0.0);
                    let formula =
                        p.a_max_mps2 * (1.0 - (v / p.v0_mps).powf(p.delta) - (s_star / s).powi(2));
                    let fast = Idm::accel(&p, gap, v, vl);
                    assert!(
                        (fast - formula).abs()
                            <= 4.0 * f64::EPSILON * p.a_max_mps2 * (1.0 + formula.abs()),
                        "gap {gap} v {v} vl {vl}: {fast} vs {formula}"
                    );
                }
            }
        }
    }

    #[test]
    fn equilibrium_is_a_root() {
        let p = IdmParams::default();
        for s in [3.0, 7.33, 20.0, 100.0] {
            let v = Idm::equilibrium_speed(&p, s);
            assert!(Idm::accel(&p, s, v, v).abs() < 1e-12, "s={s} v={v}");
        }
        assert_eq!(Idm::equilibrium_speed(&p, 1.0), 0.0);
    }
}
