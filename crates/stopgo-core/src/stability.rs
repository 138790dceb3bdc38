//! Linear stability of uniform flow for any car-following law (models.md).
//!
//! For `a = f(s, dv, v)` with `dv = vl - v`, the partial derivatives at the
//! uniform flow decide string stability (`fv^2/2 - fdv fv - fs >= 0`), and the
//! eigenvalues of the linearised N-car ring decide the ring's stability.

use num_complex::Complex64;

/// Partial derivatives of the acceleration at uniform flow.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Partials {
    /// d a / d s.
    pub fs: f64,
    /// d a / d (dv), dv = vl - v.
    pub fdv: f64,
    /// d a / d v at constant dv.
    pub fv: f64,
}

/// Central-difference partials of `accel(gap, v, v_lead)` at gap `s`, speed `v`.
pub fn partials(accel: &dyn Fn(f64, f64, f64) -> f64, s: f64, v: f64) -> Partials {
    let h = 1e-5;
    let fs = (accel(s + h, v, v) - accel(s - h, v, v)) / (2.0 * h);
    let fdv = (accel(s, v, v + h) - accel(s, v, v - h)) / (2.0 * h);
    // d/dv with vl = v + dv held: both v and vl move.
    let fv = (accel(s, v + h, v + h) - accel(s, v - h, v - h)) / (2.0 * h);
    Partials { fs, fdv, fv }
}

/// The long-wave (string) stability margin `fv^2/2 - fdv fv - fs`; >= 0 is stable.
pub fn string_stability_margin(p: Partials) -> f64 {
    p.fv * p.fv / 2.0 - p.fdv * p.fv - p.fs
}

/// Largest real part of the eigenvalues of the linearised ring of `n` identical cars (1/s).
///
/// Positive: a small perturbation grows (unstable); negative: it decays.
/// The neutral translation mode (k = 0) is left out.
pub fn ring_growth_rate(p: Partials, n: usize) -> f64 {
    let mut worst = f64::NEG_INFINITY;
    for k in 1..n {
        let theta = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
        let z1 = Complex64::from_polar(1.0, theta) - 1.0;
        // lambda^2 - (fdv z1 + fv) lambda - fs z1 = 0
        let b = -(p.fdv * z1 + p.fv);
        let c = -p.fs * z1;
        let disc = (b * b - 4.0 * c).sqrt();
        for lam in [(-b + disc) / 2.0, (-b - disc) / 2.0] {
            worst = worst.max(lam.re);
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::{CarFollowing, OptimalVelocity, Ovm, OvmParams};

    #[test]
    fn ovm_ring_threshold_matches_closed_form() {
        // OVM on a ring of N cars is unstable when V'(s) > alpha / (2 cos^2(pi/N)).
        let n = 22;
        let ov = OptimalVelocity {
            vm_mps: 8.9368,
            d0_m: 2.2146,
            d_star: 2.815,
        };
        let s = 7.33;
        let vp = ov.slope(s);
        let threshold = 1.0 / (2.0 * (std::f64::consts::PI / n as f64).cos().powi(2));
        for (alpha, unstable) in [
            (vp / threshold * 0.95, true),
            (vp / threshold * 1.05, false),
        ] {
            let p = OvmParams {
                alpha_per_s: alpha,
                vm_mps: ov.vm_mps,
                d0_m: ov.d0_m,
                d_star: ov.d_star,
            };
            let f = |g: f64, v: f64, vl: f64| Ovm::accel(&p, g, v, vl);
            let pa = partials(&f, s, ov.speed(s));
            let rate = ring_growth_rate(pa, n);
            assert_eq!(rate > 0.0, unstable, "alpha {alpha} rate {rate}");
            // Infinite-road criterion: V' > alpha/2.
            assert_eq!(string_stability_margin(pa) < 0.0, vp > alpha / 2.0);
        }
    }
}
