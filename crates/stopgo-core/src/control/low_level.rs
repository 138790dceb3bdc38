//! Low-level vehicle control (paper section 3.3): a two-mode PID turning the
//! commanded velocity into pedal units in [-100, 100] at 20 Hz, driving a
//! first-order vehicle plant.

use serde::{Deserialize, Serialize};

/// Gains of one PID mode (pedal units per m/s, per m, per m/s^2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGains {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain.
    pub ki: f64,
    /// Derivative gain (on the measured speed).
    pub kd: f64,
}

/// The two-mode controller's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LowLevelSpec {
    /// Accelerate mode h1.
    pub h1: PidGains,
    /// Brake mode h2.
    pub h2: PidGains,
    /// h2 is used when `v_cmd - v <= switch_mps` (paper: -0.25 m/s).
    pub switch_mps: f64,
    /// Update rate in Hz (paper: 20 Hz).
    pub rate_hz: f64,
}

impl Default for LowLevelSpec {
    /// Gains tuned so that 1 m/s steps match the paper's figures (docs/controllers.md).
    fn default() -> Self {
        Self {
            h1: PidGains {
                kp: 30.0,
                ki: 1.5,
                kd: 0.0,
            },
            h2: PidGains {
                kp: 68.0,
                ki: 0.0,
                kd: 12.5,
            },
            switch_mps: -0.25,
            rate_hz: 20.0,
        }
    }
}

/// A first-order vehicle plant: pedal to acceleration, with drag.
///
/// `dv/dt = k p / 100 - c0 - c1 v` under constant pedal p (first order in v),
/// with `k` = full-throttle acceleration for p > 0 and full-brake deceleration
/// for p < 0; optional first-order lag of the acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlantSpec {
    /// Acceleration at full throttle (p = 100) in m/s^2, before drag.
    pub full_throttle_mps2: f64,
    /// Deceleration at full brake (p = -100) in m/s^2, before drag.
    pub full_brake_mps2: f64,
    /// Constant drag (rolling resistance) in m/s^2 while moving.
    pub drag_c0_mps2: f64,
    /// Speed-proportional drag in 1/s.
    pub drag_c1_per_s: f64,
    /// Lag of the acceleration behind the throttle in s (0: none).
    pub lag_s: f64,
    /// Lag of the acceleration behind the brake pedal in s (0: none).
    pub brake_lag_s: f64,
}

impl Default for PlantSpec {
    fn default() -> Self {
        Self {
            full_throttle_mps2: 3.0,
            full_brake_mps2: 8.0,
            drag_c0_mps2: 0.15,
            drag_c1_per_s: 0.03,
            lag_s: 0.45,
            brake_lag_s: 0.6,
        }
    }
}

impl LowLevelSpec {
    /// Validates the settings; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        for (name, g) in [("h1", self.h1), ("h2", self.h2)] {
            if ![g.kp, g.ki, g.kd]
                .iter()
                .all(|x| x.is_finite() && *x >= 0.0)
            {
                return Err((name, format!("gains must be >= 0, got {g:?}")));
            }
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Err(("rate_hz", format!("must be positive, got {}", self.rate_hz)));
        }
        if !self.switch_mps.is_finite() {
            return Err(("switch_mps", "must be finite".into()));
        }
        Ok(())
    }
}

impl PlantSpec {
    /// Validates the settings; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let pos = |n: &'static str, x: f64| {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                Err((n, format!("must be positive, got {x}")))
            }
        };
        pos("full_throttle_mps2", self.full_throttle_mps2)?;
        pos("full_brake_mps2", self.full_brake_mps2)?;
        for (n, x) in [
            ("drag_c0_mps2", self.drag_c0_mps2),
            ("drag_c1_per_s", self.drag_c1_per_s),
            ("lag_s", self.lag_s),
            ("brake_lag_s", self.brake_lag_s),
        ] {
            if !(x.is_finite() && x >= 0.0) {
                return Err((n, format!("must be >= 0, got {x}")));
            }
        }
        Ok(())
    }

    /// Acceleration the pedal asks for at speed `v_mps` (before lag).
    pub fn accel_target(&self, pedal: f64, v_mps: f64) -> f64 {
        let drive = if pedal >= 0.0 {
            pedal / 100.0 * self.full_throttle_mps2
        } else {
            pedal / 100.0 * self.full_brake_mps2
        };
        let drag = if v_mps > 0.0 {
            self.drag_c0_mps2 + self.drag_c1_per_s * v_mps
        } else {
            0.0
        };
        drive - drag
    }

    /// Pedal that holds speed `v_mps` steady.
    pub fn steady_pedal(&self, v_mps: f64) -> f64 {
        let drag = if v_mps > 0.0 {
            self.drag_c0_mps2 + self.drag_c1_per_s * v_mps
        } else {
            0.0
        };
        100.0 * drag / self.full_throttle_mps2
    }
}

/// Which PID mode acts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// h1, accelerate/hold.
    Accelerate,
    /// h2, brake.
    Brake,
}

/// The two-mode PID with its state.
#[derive(Debug, Clone)]
pub struct TwoModePid {
    /// Settings.
    pub spec: LowLevelSpec,
    /// Integral term in pedal units.
    integral: f64,
    prev_v: Option<f64>,
    /// Forces a mode (step-response measurements of one mode).
    pub force_mode: Option<Mode>,
    /// Last output.
    pub pedal: f64,
}

impl TwoModePid {
    /// A controller at rest.
    pub fn new(spec: LowLevelSpec) -> Self {
        Self {
            spec,
            integral: 0.0,
            prev_v: None,
            force_mode: None,
            pedal: 0.0,
        }
    }

    /// Presets the integral so that the output holds `pedal` with zero error.
    pub fn preset(&mut self, pedal: f64, v_mps: f64) {
        self.integral = pedal;
        self.pedal = pedal;
        self.prev_v = Some(v_mps);
    }

    /// One update, `dt_s` after the previous: the new pedal in [-100, 100].
    pub fn update(&mut self, v_mps: f64, v_cmd_mps: f64, dt_s: f64) -> f64 {
        let e = v_cmd_mps - v_mps;
        let mode = self.force_mode.unwrap_or(if e <= self.spec.switch_mps {
            Mode::Brake
        } else {
            Mode::Accelerate
        });
        let g = match mode {
            Mode::Accelerate => self.spec.h1,
            Mode::Brake => self.spec.h2,
        };
        // Reset at zero speed.
        if v_mps <= 1e-3 && v_cmd_mps <= 1e-3 {
            self.integral = 0.0;
            self.prev_v = Some(v_mps);
            // Hold the car with light brake while stopped.
            self.pedal = -20.0;
            return self.pedal;
        }
        let dvdt = match self.prev_v {
            Some(p) if dt_s > 0.0 => (v_mps - p) / dt_s,
            _ => 0.0,
        };
        self.prev_v = Some(v_mps);
        let trial_integral = self.integral + g.ki * e * dt_s;
        let raw = g.kp * e + trial_integral - g.kd * dvdt;
        let out = raw.clamp(-100.0, 100.0);
        // Anti-windup: integrate only when not saturated in the error's direction.
        if raw == out || (raw > 100.0 && e < 0.0) || (raw < -100.0 && e > 0.0) {
            self.integral = trial_integral.clamp(-100.0, 100.0);
        }
        self.pedal = out;
        out
    }
}

/// The vehicle plant with its state (the current acceleration).
#[derive(Debug, Clone)]
pub struct Plant {
    /// Settings.
    pub spec: PlantSpec,
    /// Current acceleration in m/s^2.
    pub accel_mps2: f64,
}

impl Plant {
    /// A plant at rest.
    pub fn new(spec: PlantSpec) -> Self {
        Self {
            spec,
            accel_mps2: 0.0,
        }
    }

    /// Advances the acceleration over `dt_s` under `pedal` and returns it.
    pub fn step(&mut self, pedal: f64, v_mps: f64, dt_s: f64) -> f64 {
        let target = self.spec.accel_target(pedal, v_mps);
        let lag = if pedal < 0.0 {
            self.spec.brake_lag_s
        } else {
            self.spec.lag_s
        };
        self.accel_mps2 = if lag > 0.0 {
            self.accel_mps2 + (target - self.accel_mps2) * (1.0 - (-dt_s / lag).exp())
        } else {
            target
        };
        self.accel_mps2
    }
}

/// Figures of a step response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepFigures {
    /// 10-90 % rise time in s.
    pub rise_s: f64,
    /// Overshoot in percent of the step.
    pub overshoot_pct: f64,
    /// Time after the step until the speed stays within 2 % of the step around the target, in s.
    pub settling_s: f64,
}

/// Step response of one mode: steady at `v0_mps`, then `v_cmd` jumps by `step_mps`.
pub fn step_response(
    spec: LowLevelSpec,
    plant: PlantSpec,
    mode: Mode,
    v0_mps: f64,
    step_mps: f64,
) -> StepFigures {
    let dt = 0.002;
    let ctrl_dt = 1.0 / spec.rate_hz;
    let mut pid = TwoModePid::new(spec);
    pid.force_mode = Some(mode);
    pid.preset(plant.steady_pedal(v0_mps), v0_mps);
    let mut pl = Plant::new(plant);
    pl.accel_mps2 = 0.0;
    let target = v0_mps + step_mps;
    let mut v = v0_mps;
    let mut t = 0.0;
    let mut next_ctrl = 0.0;
    let mut pedal = pid.pedal;
    let (mut t10, mut t90) = (None, None);
    let mut peak: f64 = 0.0;
    let mut last_out = 0.0;
    let horizon = 12.0;
    while t < horizon {
        if t + 1e-12 >= next_ctrl {
            pedal = pid.update(v, target, ctrl_dt);
            next_ctrl += ctrl_dt;
        }
        let a = pl.step(pedal, v, dt);
        v = (v + a * dt).max(0.0);
        t += dt;
        let frac = (v - v0_mps) / step_mps;
        if t10.is_none() && frac >= 0.1 {
            t10 = Some(t);
        }
        if t90.is_none() && frac >= 0.9 {
            t90 = Some(t);
        }
        peak = peak.max(frac - 1.0);
        if (frac - 1.0).abs() > 0.02 {
            last_out = t;
        }
    }
    StepFigures {
        rise_s: match (t10, t90) {
            (Some(a), Some(b)) => b - a,
            _ => f64::INFINITY,
        },
        overshoot_pct: 100.0 * peak,
        settling_s: last_out,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn within(x: f64, want: f64, tol: f64) -> bool {
        ((x - want) / want).abs() <= tol
    }

    #[test]
    fn step_responses_match_the_paper_within_20_percent() {
        let (spec, plant) = (LowLevelSpec::default(), PlantSpec::default());
        let h1 = step_response(spec, plant, Mode::Accelerate, 7.0, 1.0);
        assert!(within(h1.rise_s, 1.6, 0.2), "{h1:?}");
        assert!(within(h1.overshoot_pct, 5.0, 0.2), "{h1:?}");
        assert!(within(h1.settling_s, 5.52, 0.2), "{h1:?}");
        let h2 = step_response(spec, plant, Mode::Brake, 7.0, -1.0);
        assert!(within(h2.rise_s, 0.8, 0.2), "{h2:?}");
        assert!(within(h2.overshoot_pct, 11.0, 0.2), "{h2:?}");
        assert!(within(h2.settling_s, 1.94, 0.2), "{h2:?}");
    }

    #[test]
    fn pedal_stays_in_range_and_windup_is_bounded() {
        let mut pid = TwoModePid::new(LowLevelSpec::default());
        for _ in 0..2000 {
            let p = pid.update(0.5, 30.0, 0.05);
            assert!((-100.0..=100.0).contains(&p));
        }
        // After long saturation the integral did not wind up past the range:
        // a command below the speed brakes at once.
        assert!(pid.update(10.0, 5.0, 0.05) < 0.0);
    }
}
