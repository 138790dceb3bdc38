//! Linear stability of uniform flow for any car-following law (docs/models.md).
//!
//! For `a(t) = f(s, dv, v)` evaluated at `t - tau` (a reaction time `tau`, 0 for
//! most models) with `dv = vl - v`, the partial derivatives at the uniform flow
//! decide string stability (`fv^2/2 - fdv fv - fs >= 0`, the same with or without
//! a reaction time), and the roots of the characteristic equation of the
//! linearised N-car ring, per mode `k` with `z = exp(2 pi i k / N)`,
//! `lambda^2 exp(lambda tau) = (fdv lambda + fs)(z - 1) + fv lambda`,
//! decide the ring's stability, the period and the speed of its waves.

use crate::behaviour::car_following::HumanModelSpec;
use crate::error::{Result, StopgoError};
use num_complex::Complex64;
use std::f64::consts::PI;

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
///
/// A reaction time that delays every stimulus (gap, own and leader speed) alike
/// leaves it unchanged: the delay enters the long-wave expansion only at fourth
/// order in the wave number (docs/models.md).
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
        for lam in undelayed_roots(p, mode_z1(k, n)) {
            worst = worst.max(lam.re);
        }
    }
    worst
}

/// `z - 1` of mode `k` of `n`, `z = exp(2 pi i k / n)`.
fn mode_z1(k: usize, n: usize) -> Complex64 {
    Complex64::from_polar(1.0, 2.0 * PI * k as f64 / n as f64) - 1.0
}

/// The two roots of `lambda^2 - (fdv z1 + fv) lambda - fs z1 = 0` (no reaction time).
fn undelayed_roots(p: Partials, z1: Complex64) -> [Complex64; 2] {
    let b = p.fdv * z1 + p.fv;
    let c = p.fs * z1;
    let disc = (b * b + 4.0 * c).sqrt();
    [(b + disc) / 2.0, (b - disc) / 2.0]
}

/// The characteristic function of a mode and its derivative in `lambda`.
fn characteristic(p: Partials, z1: Complex64, tau: f64, lam: Complex64) -> (Complex64, Complex64) {
    let e = (lam * tau).exp();
    let b = p.fdv * z1 + p.fv;
    let g = lam * lam * e - b * lam - p.fs * z1;
    let dg = (2.0 * lam + tau * lam * lam) * e - b;
    (g, dg)
}

/// How Newton's iteration ended.
enum NewtonEnd {
    /// The step fell below 1e-13 relative.
    Converged(Complex64),
    /// A zero or non-finite derivative, or a non-finite iterate.
    Failed,
    /// 60 steps without converging: the last iterate.
    Exhausted(Complex64),
}

/// Newton's method from `lam` on a function giving `(g, dg/dlambda)`.
fn newton_on(mut lam: Complex64, f: impl Fn(Complex64) -> (Complex64, Complex64)) -> NewtonEnd {
    for _ in 0..60 {
        let (g, dg) = f(lam);
        if dg.norm() == 0.0 || !dg.is_finite() {
            return NewtonEnd::Failed;
        }
        let step = g / dg;
        lam -= step;
        if !lam.is_finite() {
            return NewtonEnd::Failed;
        }
        if step.norm() <= 1e-13 * (1.0 + lam.norm()) {
            return NewtonEnd::Converged(lam);
        }
    }
    NewtonEnd::Exhausted(lam)
}

/// Newton's method on the characteristic function from `lam` (an unconverged last
/// iterate is taken if the function is below 1e-9 there).
fn newton(p: Partials, z1: Complex64, tau: f64, lam: Complex64) -> Option<Complex64> {
    match newton_on(lam, |l| characteristic(p, z1, tau, l)) {
        NewtonEnd::Converged(l) => Some(l),
        NewtonEnd::Failed => None,
        NewtonEnd::Exhausted(l) => (characteristic(p, z1, tau, l).0.norm() < 1e-9).then_some(l),
    }
}

/// Newton from `r`, and where that fails (two real roots meeting and leaving the
/// real axis as a complex pair), from just above and just below `r`.
fn follow(solve: impl Fn(Complex64) -> Option<Complex64>, r: Complex64) -> Option<Complex64> {
    let d = Complex64::new(0.0, 1e-3 * (1.0 + r.norm()));
    solve(r).or_else(|| solve(r + d)).or_else(|| solve(r - d))
}

/// The roots of mode `z1` with reaction time `tau`, followed from the two roots
/// without reaction time as `tau` grows from 0 (the rightmost roots of a retarded
/// equation for the reaction times of drivers; the others come in from the far left).
fn delayed_roots(p: Partials, z1: Complex64, tau: f64) -> Option<[Complex64; 2]> {
    let mut roots = undelayed_roots(p, z1);
    if tau == 0.0 {
        return Some(roots);
    }
    let steps = ((tau / 0.005).ceil() as usize).clamp(20, 4000);
    for j in 1..=steps {
        let t = tau * j as f64 / steps as f64;
        for r in roots.iter_mut() {
            *r = follow(|start| newton(p, z1, t, start), *r)?;
        }
    }
    Some(roots)
}

/// One root of the ring's characteristic equation: mode `k` and the root `lambda`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModeRoot {
    /// Mode number k (0..N): the perturbation of car n+1 lags car n's by 2 pi k / N.
    pub mode: usize,
    /// The root lambda = growth rate (re, 1/s) + i angular frequency (im, rad/s).
    pub lambda: Complex64,
}

/// The ring: circumference, number of vehicles and their length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RingGeometry {
    /// Circumference, m.
    pub ring_length_m: f64,
    /// Number of vehicles.
    pub vehicles: usize,
    /// Vehicle length, m.
    pub vehicle_length_m: f64,
}

impl RingGeometry {
    /// The uniform-flow bumper-to-bumper gap, m.
    pub fn gap_m(&self) -> f64 {
        self.ring_length_m / self.vehicles as f64 - self.vehicle_length_m
    }

    /// The density, vehicles per km.
    pub fn density_veh_per_km(&self) -> f64 {
        self.vehicles as f64 / self.ring_length_m * 1000.0
    }

    /// Checks the numbers: finite, positive, at least 2 vehicles, a positive gap.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(StopgoError::Invalid(m));
        if !(self.ring_length_m.is_finite() && self.ring_length_m > 0.0) {
            return bad(format!(
                "ring length must be a positive number of m, got {}",
                self.ring_length_m
            ));
        }
        if self.vehicles < 2 {
            return bad(format!("needs at least 2 vehicles, got {}", self.vehicles));
        }
        if !(self.vehicle_length_m.is_finite() && self.vehicle_length_m > 0.0) {
            return bad(format!(
                "vehicle length must be a positive number of m, got {}",
                self.vehicle_length_m
            ));
        }
        if self.gap_m() <= 0.0 {
            return bad(format!(
                "{} vehicles of {} m do not fit on {} m",
                self.vehicles,
                crate::error::show_number(self.vehicle_length_m),
                crate::error::show_number(self.ring_length_m)
            ));
        }
        Ok(())
    }
}

/// The linear stability of a ring of identical drivers in uniform flow.
#[derive(Debug, Clone, PartialEq)]
pub struct RingStability {
    /// The model's name.
    pub model: &'static str,
    /// Reaction time, s (0 for a model without one).
    pub reaction_s: f64,
    /// The ring.
    pub ring: RingGeometry,
    /// Uniform-flow speed, m/s.
    pub equilibrium_speed_mps: f64,
    /// Uniform-flow gap, m.
    pub equilibrium_gap_m: f64,
    /// Partial derivatives of the law there.
    pub partials: Partials,
    /// String (long-wave) stability margin `fv^2/2 - fdv fv - fs`; >= 0 is stable.
    pub string_stability: f64,
    /// The rightmost roots of every mode (two per mode; mode 0 without its neutral root).
    pub eigenvalues: Vec<ModeRoot>,
    /// The root with the largest real part.
    pub most_unstable: ModeRoot,
    /// Whether a small perturbation grows (the largest growth rate is positive).
    pub unstable: bool,
    /// Ground-frame speed of the most unstable mode's wave, m/s (negative: upstream);
    /// `None` for a mode 0 or non-oscillating root.
    pub wave_speed_mps: Option<f64>,
    /// Period of the most unstable mode as one car sees it, s (`None` if it does not oscillate).
    pub period_s: Option<f64>,
    /// Densities (veh/km) between which this ring's vehicle count is unstable, if any.
    pub unstable_density_range_veh_per_km: Option<(f64, f64)>,
    /// Whether each edge of that range (low, high density) is only the edge of the scan
    /// (gaps of 500 m and 0.2 m): the ring is unstable beyond it too.
    pub unstable_density_range_at_scan_limit: (bool, bool),
}

impl RingStability {
    /// The largest growth rate over all modes, 1/s.
    pub fn max_growth_rate_per_s(&self) -> f64 {
        self.most_unstable.lambda.re
    }
}

/// A law acting on the present: `accel(gap, v, v_lead)` and its equilibrium speed.
pub struct Law<'a> {
    /// The model's name.
    pub model: &'static str,
    /// Acceleration, m/s^2.
    pub accel: &'a dyn Fn(f64, f64, f64) -> f64,
    /// Equilibrium speed at a gap, m/s.
    pub equilibrium_speed: &'a dyn Fn(f64) -> f64,
    /// Reaction time, s.
    pub reaction_s: f64,
}

/// All roots of the ring at gap `s` (mode 0 without its neutral root), `None` if
/// a root could not be followed.
fn ring_roots(p: Partials, n: usize, tau: f64) -> Option<Vec<ModeRoot>> {
    let mut out = Vec::with_capacity(2 * n);
    for k in 0..n {
        let z1 = mode_z1(k, n);
        if k == 0 {
            // lambda (lambda exp(lambda tau) - fv) = 0: the translation and the relaxation.
            let mut lam = Complex64::new(p.fv, 0.0);
            if tau > 0.0 {
                let steps = ((tau / 0.005).ceil() as usize).clamp(20, 4000);
                for j in 1..=steps {
                    let t = tau * j as f64 / steps as f64;
                    lam = follow(|start| newton_relaxation(p.fv, t, start), lam)?;
                }
            }
            out.push(ModeRoot {
                mode: 0,
                lambda: lam,
            });
            continue;
        }
        for lambda in delayed_roots(p, z1, tau)? {
            out.push(ModeRoot { mode: k, lambda });
        }
    }
    Some(out)
}

/// Newton on `lambda exp(lambda tau) - fv` (mode 0's non-neutral root).
fn newton_relaxation(fv: f64, tau: f64, lam: Complex64) -> Option<Complex64> {
    let f = |l: Complex64| {
        let e = (l * tau).exp();
        (l * e - fv, (1.0 + tau * l) * e)
    };
    match newton_on(lam, f) {
        NewtonEnd::Converged(l) => Some(l),
        NewtonEnd::Failed | NewtonEnd::Exhausted(_) => None,
    }
}

fn rightmost(roots: &[ModeRoot]) -> ModeRoot {
    *roots
        .iter()
        .max_by(|a, b| a.lambda.re.total_cmp(&b.lambda.re))
        .expect("a ring of 2 or more has roots")
}

/// Largest growth rate of the ring of `n` cars of `len_m` at gap `s`, or `None` where
/// the roots cannot be followed or the flow does not exist.
fn growth_at_gap(law: &Law, n: usize, s: f64) -> Option<f64> {
    let v = (law.equilibrium_speed)(s);
    if !moving_flow(law, s, v) {
        return None;
    }
    let p = partials(law.accel, s, v);
    ring_roots(p, n, law.reaction_s).map(|r| rightmost(&r).lambda.re)
}

/// Whether `v` at gap `s` is a moving uniform flow of `law`: a positive, finite speed at
/// which the law does not accelerate. A ring standing still (IDM below `s0_m`, where the
/// law would brake a stopped car) has no flow to linearise about.
fn moving_flow(law: &Law, s: f64, v: f64) -> bool {
    v.is_finite() && v > 1e-9 && (law.accel)(s, v, v).abs() < 1e-6
}

/// Growth rates below this (1/s) count as neutral in the density scan: far apart,
/// where V(s) is flat, the rate is zero to within the finite differences' error.
const GROWTH_EPS_PER_S: f64 = 1e-7;

/// The densities between which a ring of `n` cars of `len_m` is unstable, scanning
/// gaps from 0.2 m to 500 m and refining both edges by bisection.
fn unstable_density_range(law: &Law, n: usize, len_m: f64) -> Option<((f64, f64), (bool, bool))> {
    let gaps: Vec<f64> = (0..=600)
        .map(|i| 0.2 * (500.0f64 / 0.2).powf(i as f64 / 600.0))
        .collect();
    let unstable: Vec<bool> = gaps
        .iter()
        .map(|&s| growth_at_gap(law, n, s).is_some_and(|g| g > GROWTH_EPS_PER_S))
        .collect();
    let first = unstable.iter().position(|&u| u)?;
    let last = unstable.iter().rposition(|&u| u)?;
    let edge = |mut stable: f64, mut unst: f64| {
        for _ in 0..40 {
            let mid = 0.5 * (stable + unst);
            if growth_at_gap(law, n, mid).is_some_and(|g| g > GROWTH_EPS_PER_S) {
                unst = mid;
            } else {
                stable = mid;
            }
        }
        0.5 * (stable + unst)
    };
    let small_gap = if first == 0 {
        gaps[0]
    } else {
        edge(gaps[first - 1], gaps[first])
    };
    let large_gap = if last + 1 == gaps.len() {
        gaps[last]
    } else {
        edge(gaps[last + 1], gaps[last])
    };
    let density = |s: f64| 1000.0 / (s + len_m);
    Some((
        (density(large_gap), density(small_gap)),
        (last + 1 == gaps.len(), first == 0),
    ))
}

/// The linear stability of `law` on `ring`.
pub fn ring_stability(law: &Law, ring: RingGeometry) -> Result<RingStability> {
    ring.validate()?;
    let n = ring.vehicles;
    if n > 100_000 {
        return Err(StopgoError::Invalid(format!(
            "at most 100000 vehicles, got {n}"
        )));
    }
    let s = ring.gap_m();
    let v = (law.equilibrium_speed)(s);
    if !moving_flow(law, s, v) {
        return Err(StopgoError::Invalid(format!(
            "{} has no moving uniform flow at a gap of {s:.4} m (the ring stands still: a jam, not a flow to linearise)",
            law.model
        )));
    }
    let p = partials(law.accel, s, v);
    let roots = ring_roots(p, n, law.reaction_s).ok_or_else(|| {
        StopgoError::Invalid(format!(
            "the roots of {} with a reaction time of {} s could not be followed",
            law.model, law.reaction_s
        ))
    })?;
    let top = rightmost(&roots);
    let range = unstable_density_range(law, n, ring.vehicle_length_m);
    let omega = top.lambda.im;
    let oscillates = omega.abs() > 1e-9;
    let wave_speed_mps = (top.mode != 0 && oscillates).then(|| {
        let theta = 2.0 * PI * top.mode as f64 / n as f64;
        let theta = if theta > PI { theta - 2.0 * PI } else { theta };
        v - ring.ring_length_m / n as f64 * omega / theta
    });
    Ok(RingStability {
        model: law.model,
        reaction_s: law.reaction_s,
        ring,
        equilibrium_speed_mps: v,
        equilibrium_gap_m: s,
        partials: p,
        string_stability: string_stability_margin(p),
        eigenvalues: roots,
        most_unstable: top,
        unstable: top.lambda.re > 0.0,
        wave_speed_mps,
        period_s: oscillates.then(|| 2.0 * PI / omega.abs()),
        unstable_density_range_veh_per_km: range.map(|r| r.0),
        unstable_density_range_at_scan_limit: range.map_or((false, false), |r| r.1),
    })
}

/// The largest growth rate (1/s) of a scenario's human model on `ring`: the sign of
/// [`model_stability`] without its scan over densities.
pub fn model_growth_rate(spec: &HumanModelSpec, ring: RingGeometry) -> Result<f64> {
    ring.validate()?;
    let accel = |g: f64, v: f64, vl: f64| spec.accel(g, v, vl);
    let eq = |g: f64| spec.equilibrium_speed(g);
    let law = Law {
        model: spec.name(),
        accel: &accel,
        equilibrium_speed: &eq,
        reaction_s: spec.reaction_s(),
    };
    growth_at_gap(&law, ring.vehicles, ring.gap_m()).ok_or_else(|| {
        StopgoError::Invalid(format!(
            "{}: no uniform flow or roots at a gap of {} m",
            spec.name(),
            ring.gap_m()
        ))
    })
}

/// The linear stability of a scenario's human model on `ring` (nominal parameters,
/// its reaction time included).
pub fn model_stability(spec: &HumanModelSpec, ring: RingGeometry) -> Result<RingStability> {
    let accel = |g: f64, v: f64, vl: f64| spec.accel(g, v, vl);
    let eq = |g: f64| spec.equilibrium_speed(g);
    let law = Law {
        model: spec.name(),
        accel: &accel,
        equilibrium_speed: &eq,
        reaction_s: spec.reaction_s(),
    };
    ring_stability(&law, ring)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::behaviour::car_following::{
        CarFollowing, OptimalVelocity, OvFtlDelayedParams, OvFtlParams, Ovm, OvmParams,
    };

    fn ring(l: f64) -> RingGeometry {
        RingGeometry {
            ring_length_m: l,
            vehicles: 22,
            vehicle_length_m: 4.5,
        }
    }

    #[test]
    fn no_reaction_time_gives_the_quadratic_roots_and_delayed_roots_solve_their_equation() {
        let undelayed = HumanModelSpec::OvFtl(OvFtlParams::default());
        let zero = HumanModelSpec::OvFtlDelayed(OvFtlDelayedParams {
            reaction_s: 0.0,
            ..Default::default()
        });
        let (a, b) = (
            model_stability(&undelayed, ring(260.0)).unwrap(),
            model_stability(&zero, ring(260.0)).unwrap(),
        );
        assert_eq!(a.eigenvalues, b.eigenvalues);
        assert_eq!(a.eigenvalues.len(), 2 * 22 - 1);
        let p = a.partials;
        assert!((ring_growth_rate(p, 22) - a.max_growth_rate_per_s()).abs() < 1e-12);
        for tau in [0.2, 0.5, 1.0] {
            let d = HumanModelSpec::OvFtlDelayed(OvFtlDelayedParams {
                reaction_s: tau,
                ..Default::default()
            });
            let r = model_stability(&d, ring(260.0)).unwrap();
            assert_eq!(r.reaction_s, tau);
            for m in &r.eigenvalues {
                let (g, _) = characteristic(r.partials, mode_z1(m.mode, 22), tau, m.lambda);
                let scale = 1.0 + m.lambda.norm_sqr();
                assert!(g.norm() < 1e-9 * scale, "tau {tau} mode {}: {g}", m.mode);
            }
            // Mode 0: lambda exp(lambda tau) = fv (a Hopf point at |fv| tau = pi / 2).
            let m0 = r.eigenvalues.iter().find(|m| m.mode == 0).unwrap();
            let res = m0.lambda * (m0.lambda * tau).exp() - r.partials.fv;
            assert!(res.norm() < 1e-9, "{res}");
            // A reaction time delays every stimulus alike: the long-wave margin is unchanged.
            assert_eq!(r.string_stability, a.string_stability);
        }
        // Past the Hopf point of mode 0 (|fv| tau > pi / 2) the ring is unstable at any density.
        let fv = a.partials.fv.abs();
        let late = HumanModelSpec::OvFtlDelayed(OvFtlDelayedParams {
            reaction_s: 1.05 * PI / 2.0 / fv,
            ..Default::default()
        });
        let r = model_stability(&late, ring(400.0)).unwrap();
        let m0 = r.eigenvalues.iter().find(|m| m.mode == 0).unwrap();
        assert!(m0.lambda.re > 0.0, "{m0:?}");
    }

    #[test]
    fn the_unstable_density_range_is_bounded_by_neutral_rings() {
        let spec = HumanModelSpec::OvFtl(OvFtlParams::default());
        let r = model_stability(&spec, ring(260.0)).unwrap();
        assert!(r.unstable);
        let (lo, hi) = r.unstable_density_range_veh_per_km.unwrap();
        assert!(lo < r.ring.density_veh_per_km() && r.ring.density_veh_per_km() < hi);
        for (rho, inside) in [
            (lo * 1.01, true),
            (lo * 0.99, false),
            (hi * 0.99, true),
            (hi * 1.01, false),
        ] {
            let l = 22.0 * 1000.0 / rho;
            let g = model_growth_rate(&spec, ring(l)).unwrap();
            assert_eq!(g > 0.0, inside, "density {rho}: rate {g}");
        }
        // Seibold and Pohlmann's tuning is stable on 260 m and unstable on 230 m (models.md).
        let sp = HumanModelSpec::OvFtl(OvFtlParams {
            alpha_per_s: 0.5,
            beta_m2_per_s: 20.0,
            vm_mps: 9.722,
            d0_m: 2.23,
            d_star: 2.0,
        });
        assert!(!model_stability(&sp, ring(260.0)).unwrap().unstable);
        let r = model_stability(&sp, ring(230.0)).unwrap();
        assert!(r.unstable);
        assert!(r.wave_speed_mps.unwrap() < 0.0);
        assert!(r.period_s.unwrap() > 0.0);
    }

    #[test]
    fn bad_rings_are_refused() {
        let spec = HumanModelSpec::default();
        for (l, n, len) in [
            (260.0, 1, 4.5),
            (-260.0, 22, 4.5),
            (f64::NAN, 22, 4.5),
            (90.0, 22, 4.5),
            (260.0, 22, 0.0),
        ] {
            let r = RingGeometry {
                ring_length_m: l,
                vehicles: n,
                vehicle_length_m: len,
            };
            assert!(model_stability(&spec, r).is_err(), "{r:?}");
        }
    }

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
