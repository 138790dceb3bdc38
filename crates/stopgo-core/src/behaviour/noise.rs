//! Driver noise: what makes a human ring form waves on its own.
//!
//! All noises are scaled with the step so that their statistics do not depend
//! on `dt`. The default is an Ornstein-Uhlenbeck acceleration noise: white
//! noise drawn anew at every step makes the output acceleration a noise signal
//! and inflates braking counts many times over (models.md).

use serde::{Deserialize, Serialize};

/// A noise model for human drivers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum NoiseSpec {
    /// No noise: deterministic drivers.
    None,
    /// Ornstein-Uhlenbeck acceleration noise: stationary std `sigma_mps2`,
    /// correlation time `tau_s`; added to the acceleration.
    OuAccel {
        /// Stationary standard deviation in m/s^2.
        sigma_mps2: f64,
        /// Correlation time in s.
        tau_s: f64,
    },
    /// White acceleration noise: `a += sigma N(0,1) / sqrt(dt)` each step.
    WhiteAccel {
        /// Intensity in m/s^1.5.
        sigma: f64,
    },
    /// Velocity kicks: `v += sigma sqrt(dt) N(0,1)` each step.
    VelocityKick {
        /// Intensity in m/s^0.5.
        sigma: f64,
    },
}

impl Default for NoiseSpec {
    fn default() -> Self {
        NoiseSpec::OuAccel {
            sigma_mps2: 0.3,
            tau_s: 5.0,
        }
    }
}

impl NoiseSpec {
    /// Validates the parameters; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let nonneg = |name: &'static str, x: f64| {
            if x.is_finite() && x >= 0.0 {
                Ok(())
            } else {
                Err((name, format!("must be >= 0, got {x}")))
            }
        };
        match *self {
            NoiseSpec::None => Ok(()),
            NoiseSpec::OuAccel { sigma_mps2, tau_s } => {
                nonneg("sigma_mps2", sigma_mps2)?;
                if !(tau_s.is_finite() && tau_s > 0.0) {
                    return Err(("tau_s", format!("must be positive, got {tau_s}")));
                }
                Ok(())
            }
            NoiseSpec::WhiteAccel { sigma } | NoiseSpec::VelocityKick { sigma } => {
                nonneg("sigma", sigma)
            }
        }
    }
}

/// Per-step noise coefficients for one step size (precomputed: no work in the hot loop).
#[derive(Debug, Clone, Copy)]
pub struct NoiseStepper {
    spec: NoiseSpec,
    /// OU: exp(-dt/tau); others unused.
    rho: f64,
    /// Multiplier of N(0,1).
    scale: f64,
}

impl NoiseStepper {
    /// Coefficients of `spec` at step `dt_s`.
    pub fn new(spec: NoiseSpec, dt_s: f64) -> Self {
        match spec {
            NoiseSpec::None => Self {
                spec,
                rho: 0.0,
                scale: 0.0,
            },
            NoiseSpec::OuAccel { sigma_mps2, tau_s } => {
                let rho = (-dt_s / tau_s).exp();
                Self {
                    spec,
                    rho,
                    scale: sigma_mps2 * (1.0 - rho * rho).sqrt(),
                }
            }
            NoiseSpec::WhiteAccel { sigma } => Self {
                spec,
                rho: 0.0,
                scale: sigma / dt_s.sqrt(),
            },
            NoiseSpec::VelocityKick { sigma } => Self {
                spec,
                rho: 0.0,
                scale: sigma * dt_s.sqrt(),
            },
        }
    }

    /// True when the noise acts on the acceleration.
    pub fn is_accel_noise(&self) -> bool {
        matches!(
            self.spec,
            NoiseSpec::OuAccel { .. } | NoiseSpec::WhiteAccel { .. }
        )
    }

    /// True when the noise acts on the velocity after the update.
    pub fn is_velocity_kick(&self) -> bool {
        matches!(self.spec, NoiseSpec::VelocityKick { .. })
    }

    /// Advances one vehicle's noise state with the standard normal draw `z` and returns
    /// the acceleration term (m/s^2): `x = rho x + scale z` with the stepper's
    /// [`NoiseStepper::coefficients`] (white noise: `rho = 0`).
    #[inline(always)]
    pub fn accel_term(&self, state: &mut f64, z: f64) -> f64 {
        let (rho, scale) = self.coefficients();
        *state = rho * *state + scale * z;
        *state
    }

    /// `(rho, scale)` of the acceleration noise's update `x = rho x + scale z` (white
    /// noise: `rho = 0`; no acceleration noise: both 0).
    #[inline(always)]
    pub fn coefficients(&self) -> (f64, f64) {
        if self.is_accel_noise() {
            (self.rho, self.scale)
        } else {
            (0.0, 0.0)
        }
    }

    /// The velocity kick in m/s of the standard normal draw `z` (zero unless velocity-kick noise).
    #[inline]
    pub fn velocity_kick(&self, z: f64) -> f64 {
        if self.is_velocity_kick() {
            self.scale * z
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::random::counter_rng::{key_of, normal};

    fn ou_std(dt: f64) -> (f64, f64) {
        let s = NoiseStepper::new(
            NoiseSpec::OuAccel {
                sigma_mps2: 0.3,
                tau_s: 5.0,
            },
            dt,
        );
        let mut x = 0.0;
        let n = (4000.0 / dt) as usize;
        let (mut sum, mut sum2, mut lag) = (0.0, 0.0, 0.0);
        let lag_steps = (5.0 / dt) as usize;
        let mut hist = vec![0.0; n];
        for (k, h) in hist.iter_mut().enumerate() {
            *h = s.accel_term(&mut x, normal(key_of(7), 0, 0, k as u64));
            sum += *h;
            sum2 += *h * *h;
        }
        for k in lag_steps..n {
            lag += hist[k] * hist[k - lag_steps];
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        (var.sqrt(), lag / (n - lag_steps) as f64 / var)
    }

    #[test]
    fn ou_statistics_do_not_depend_on_step() {
        for dt in [0.01, 0.05, 0.1] {
            let (sd, corr) = ou_std(dt);
            assert!((sd - 0.3).abs() < 0.03, "dt {dt}: std {sd}");
            // Autocorrelation at one correlation time is exp(-1).
            assert!((corr - (-1.0f64).exp()).abs() < 0.1, "dt {dt}: corr {corr}");
        }
    }
}
