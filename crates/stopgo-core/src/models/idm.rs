//! Intelligent Driver Model (Treiber, Hennecke, Helbing 2000).
//!
//! `a = amax [1 - (v/v0)^delta - (s*/s)^2]`,
//! `s* = s0 + max(0, v T + v (v - vl) / (2 sqrt(amax b)))`.

use super::{positive, CarFollowing};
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

impl CarFollowing for Idm {
    type Params = IdmParams;
    type State = ();
    const NAME: &'static str = "idm";

    #[inline]
    fn accel(p: &IdmParams, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64 {
        let s = gap_m.max(0.01);
        let s_star = p.s0_m
            + (v_mps * p.t_headway_s
                + v_mps * (v_mps - v_lead_mps) / (2.0 * (p.a_max_mps2 * p.b_comf_mps2).sqrt()))
            .max(0.0);
        let r = s_star / s;
        p.a_max_mps2 * (1.0 - (v_mps / p.v0_mps).powf(p.delta) - r * r)
    }

    /// Solves `accel(s, v, v) = 0` for v by bisection (monotone in v).
    fn equilibrium_speed(p: &IdmParams, gap_m: f64) -> f64 {
        if gap_m <= p.s0_m {
            return 0.0;
        }
        let f = |v: f64| {
            let r = (p.s0_m + v * p.t_headway_s) / gap_m;
            1.0 - (v / p.v0_mps).powf(p.delta) - r * r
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
