//! The FollowerStopper controller (paper section 3.1, equations (1)-(2)).

use super::{check, AvInput, ControlLaw, Controller};
use serde::{Deserialize, Serialize};

/// FollowerStopper parameters; the defaults are the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FollowerStopperParams {
    /// Intercepts dx_k^0 of the region boundaries, k = 1, 2, 3, in m (eq. 1).
    pub dx0_m: [f64; 3],
    /// Curvatures d_k of the boundaries (deceleration rates), in m/s^2 (eq. 1).
    pub d_mps2: [f64; 3],
}

impl Default for FollowerStopperParams {
    fn default() -> Self {
        Self {
            dx0_m: [4.5, 5.25, 6.0],
            d_mps2: [1.5, 1.0, 0.5],
        }
    }
}

impl FollowerStopperParams {
    /// Validates: positive, intercepts increasing, rates non-increasing, so that
    /// dx1 < dx2 < dx3 at every dv.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let x = self.dx0_m;
        let d = self.d_mps2;
        check(
            "dx0_m",
            x.iter().all(|v| v.is_finite() && *v >= 0.0) && x[0] < x[1] && x[1] < x[2],
            format!("must be non-negative and strictly increasing, got {x:?}"),
        )?;
        check(
            "d_mps2",
            d.iter().all(|v| v.is_finite() && *v > 0.0) && d[0] >= d[1] && d[1] >= d[2],
            format!("must be positive and non-increasing, got {d:?}"),
        )
    }

    /// These parameters with the intercepts and rates replaced where given,
    /// validated; the error names the field (`dx0_m` or `d_mps2`).
    pub fn with_overrides(
        self,
        dx0_m: Option<[f64; 3]>,
        d_mps2: Option<[f64; 3]>,
    ) -> Result<Self, (&'static str, String)> {
        let p = FollowerStopperParams {
            dx0_m: dx0_m.unwrap_or(self.dx0_m),
            d_mps2: d_mps2.unwrap_or(self.d_mps2),
        };
        p.validate()?;
        Ok(p)
    }

    /// The region boundaries dx_1, dx_2, dx_3 at velocity difference `dv_mps` (eq. 1).
    pub fn boundaries(&self, dv_mps: f64) -> [f64; 3] {
        let dvm = dv_mps.min(0.0);
        std::array::from_fn(|k| self.dx0_m[k] + dvm * dvm / (2.0 * self.d_mps2[k]))
    }

    /// The commanded velocity of equation (2).
    pub fn command(&self, u_mps: f64, gap_m: f64, dv_mps: f64, v_lead_mps: f64) -> f64 {
        let [dx1, dx2, dx3] = self.boundaries(dv_mps);
        let v = v_lead_mps.max(0.0).min(u_mps);
        if gap_m <= dx1 {
            0.0
        } else if gap_m <= dx2 {
            v * (gap_m - dx1) / (dx2 - dx1)
        } else if gap_m <= dx3 {
            v + (u_mps - v) * (gap_m - dx2) / (dx3 - dx2)
        } else {
            u_mps
        }
    }

    /// Which region of figure 3 a point lies in: 0 stop, 1 and 2 adaptation, 3 safe.
    pub fn region(&self, gap_m: f64, dv_mps: f64) -> usize {
        let [dx1, dx2, dx3] = self.boundaries(dv_mps);
        if gap_m <= dx1 {
            0
        } else if gap_m <= dx2 {
            1
        } else if gap_m <= dx3 {
            2
        } else {
            3
        }
    }
}

/// The FollowerStopper law: needs an external desired speed U.
#[derive(Debug, Clone)]
pub struct FollowerStopper {
    /// Parameters.
    pub params: FollowerStopperParams,
}

impl FollowerStopper {
    /// A FollowerStopper with `params`.
    pub fn new(params: FollowerStopperParams) -> Self {
        Self { params }
    }
}

impl ControlLaw for FollowerStopper {
    type Params = FollowerStopperParams;
    const NAME: &'static str = "follower-stopper";
    fn validate(p: &FollowerStopperParams) -> Result<(), (&'static str, String)> {
        p.validate()
    }
    fn build(p: &FollowerStopperParams, _control_dt_s: f64) -> Self {
        Self::new(*p)
    }
}

impl Controller for FollowerStopper {
    fn name(&self) -> &'static str {
        Self::NAME
    }
    fn needs_desired_speed(&self) -> bool {
        true
    }
    fn command(&mut self, i: &AvInput) -> f64 {
        let u = i.u_mps.unwrap_or(i.v_av_mps);
        self.params.command(u, i.gap_m, i.dv_mps, i.v_lead_mps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn paper_worked_example() {
        // Section 3.1: at dv = -3 m/s the boundaries are 7.5, 9.75 and 15 m.
        let b = FollowerStopperParams::default().boundaries(-3.0);
        assert_abs_diff_eq!(b[0], 7.5, epsilon = 1e-12);
        assert_abs_diff_eq!(b[1], 9.75, epsilon = 1e-12);
        assert_abs_diff_eq!(b[2], 15.0, epsilon = 1e-12);
        // Falling behind (dv > 0) is treated like dv = 0.
        assert_eq!(
            FollowerStopperParams::default().boundaries(2.0),
            [4.5, 5.25, 6.0]
        );
    }

    #[test]
    fn regions_and_values() {
        let p = FollowerStopperParams::default();
        let u = 7.0;
        assert_eq!(p.command(u, 5.0, -3.0, 4.0), 0.0);
        assert_abs_diff_eq!(p.command(u, 8.625, -3.0, 4.0), 2.0, epsilon = 1e-12);
        assert_abs_diff_eq!(p.command(u, 12.375, -3.0, 4.0), 5.5, epsilon = 1e-12);
        assert_eq!(p.command(u, 20.0, -3.0, 4.0), u);
        // The lead speed used is min(max(vl, 0), U).
        assert_abs_diff_eq!(p.command(u, 12.375, -3.0, 9.0), 7.0, epsilon = 1e-12);
        assert_abs_diff_eq!(p.command(u, 8.625, -3.0, -1.0), 0.0, epsilon = 1e-12);
    }

    #[test]
    fn continuous_across_every_boundary() {
        let p = FollowerStopperParams::default();
        let eps = 1e-9;
        for &u in &[0.0, 3.0, 6.5, 8.0, 15.0] {
            for k in 0..=60 {
                let dv = -6.0 + 0.2 * k as f64;
                for &vl in &[-1.0, 0.0, 2.0, 6.5, 12.0] {
                    for b in p.boundaries(dv) {
                        let lo = p.command(u, b - eps, dv, vl);
                        let hi = p.command(u, b + eps, dv, vl);
                        assert!(
                            (lo - hi).abs() < 1e-6,
                            "jump at {b} m, dv {dv}, vl {vl}, U {u}: {lo} vs {hi}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn invalid_parameters_are_named() {
        let p = FollowerStopperParams {
            dx0_m: [5.0, 4.0, 6.0],
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().0, "dx0_m");
        let p = FollowerStopperParams {
            d_mps2: [0.5, 1.0, 1.5],
            ..Default::default()
        };
        assert_eq!(p.validate().unwrap_err().0, "d_mps2");
    }

    #[test]
    fn overrides_replace_what_is_given_and_are_validated() {
        let base = FollowerStopperParams::default();
        assert_eq!(base.with_overrides(None, None), Ok(base));
        let p = base.with_overrides(Some([1.0, 2.0, 3.0]), None).unwrap();
        assert_eq!((p.dx0_m, p.d_mps2), ([1.0, 2.0, 3.0], base.d_mps2));
        let e = base
            .with_overrides(None, Some([1.0, 2.0, 3.0]))
            .unwrap_err();
        assert_eq!(e.0, "d_mps2");
        assert!(
            e.1.starts_with("must be positive and non-increasing"),
            "{}",
            e.1
        );
        assert_eq!(
            base.with_overrides(Some([3.0, 2.0, 1.0]), Some([0.0; 3]))
                .unwrap_err()
                .0,
            "dx0_m"
        );
    }
}
