//! The PI with saturation controller (paper section 3.2, equation (3)).

use super::{check, AvInput, ControlLaw, Controller};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// How the safety distance `dx_s = max(T dv, dx_min)` reads `dv`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SafetyDistance {
    /// As printed: `dv = v_lead - v_AV`, so dx_s grows only when the leader pulls away.
    Literal,
    /// `T` times the closing speed `v_AV - v_lead`: grows when the AV closes in.
    /// The default: the literal reading rear-ends hard-braking leaders (docs/controllers.md).
    #[default]
    ClosingSpeed,
}

/// PI with saturation parameters; the defaults are the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PiSaturationParams {
    /// Averaging window of the AV's own speed for U, in s (paper: 38 s, about one lap).
    pub window_s: f64,
    /// Lower gap limit g_l in m.
    pub g_lower_m: f64,
    /// Upper gap limit g_u in m.
    pub g_upper_m: f64,
    /// Catch-up speed v_catch in m/s.
    pub v_catch_mps: f64,
    /// Transition width gamma of alpha in m.
    pub gamma_m: f64,
    /// Time factor of the safety distance in s (the 2-second rule).
    pub safety_time_s: f64,
    /// Lower bound of the safety distance in m.
    pub safety_min_m: f64,
    /// Reading of dv in the safety distance.
    pub safety_distance: SafetyDistance,
}

impl Default for PiSaturationParams {
    fn default() -> Self {
        Self {
            window_s: 38.0,
            g_lower_m: 7.0,
            g_upper_m: 30.0,
            v_catch_mps: 1.0,
            gamma_m: 2.0,
            safety_time_s: 2.0,
            safety_min_m: 4.0,
            safety_distance: SafetyDistance::ClosingSpeed,
        }
    }
}

impl PiSaturationParams {
    /// Validates the parameters; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let pos = |x: f64| x.is_finite() && x > 0.0;
        check(
            "window_s",
            pos(self.window_s),
            format!("must be positive, got {}", self.window_s),
        )?;
        check(
            "g_lower_m",
            self.g_lower_m.is_finite() && self.g_lower_m >= 0.0,
            format!("must be >= 0, got {}", self.g_lower_m),
        )?;
        check(
            "g_upper_m",
            self.g_upper_m.is_finite() && self.g_upper_m > self.g_lower_m,
            format!(
                "must exceed g_lower_m ({}), got {}",
                self.g_lower_m, self.g_upper_m
            ),
        )?;
        check(
            "v_catch_mps",
            self.v_catch_mps.is_finite() && self.v_catch_mps >= 0.0,
            format!("must be >= 0, got {}", self.v_catch_mps),
        )?;
        check(
            "gamma_m",
            pos(self.gamma_m),
            format!("must be positive, got {}", self.gamma_m),
        )?;
        check(
            "safety_time_s",
            self.safety_time_s.is_finite() && self.safety_time_s >= 0.0,
            format!("must be >= 0, got {}", self.safety_time_s),
        )?;
        check(
            "safety_min_m",
            self.safety_min_m.is_finite() && self.safety_min_m >= 0.0,
            format!("must be >= 0, got {}", self.safety_min_m),
        )
    }

    /// Target velocity `U + v_catch min(max((dx - gl)/(gu - gl), 0), 1)`.
    pub fn target_velocity(&self, u_mps: f64, gap_m: f64) -> f64 {
        u_mps
            + self.v_catch_mps
                * ((gap_m - self.g_lower_m) / (self.g_upper_m - self.g_lower_m)).clamp(0.0, 1.0)
    }

    /// Safety distance dx_s for velocity difference `dv = v_lead - v_AV`.
    pub fn safety_distance_m(&self, dv_mps: f64) -> f64 {
        let reading = match self.safety_distance {
            SafetyDistance::Literal => dv_mps,
            SafetyDistance::ClosingSpeed => -dv_mps,
        };
        (self.safety_time_s * reading).max(self.safety_min_m)
    }

    /// Weight alpha of equation (4): 0 at gaps below dx_s, 1 above dx_s + gamma.
    pub fn alpha(&self, gap_m: f64, dv_mps: f64) -> f64 {
        ((gap_m - self.safety_distance_m(dv_mps)) / self.gamma_m).clamp(0.0, 1.0)
    }

    /// One update of rule (3) given U, the inputs and the previous command.
    pub fn update(
        &self,
        u_mps: f64,
        gap_m: f64,
        dv_mps: f64,
        v_lead_mps: f64,
        v_cmd_prev: f64,
    ) -> f64 {
        let alpha = self.alpha(gap_m, dv_mps);
        let beta = 1.0 - 0.5 * alpha;
        let target = self.target_velocity(u_mps, gap_m);
        beta * (alpha * target + (1.0 - alpha) * v_lead_mps) + (1.0 - beta) * v_cmd_prev
    }
}

/// The PI with saturation law: U is the mean of the AV's own speed over the window.
#[derive(Debug, Clone)]
pub struct PiSaturation {
    /// Parameters.
    pub params: PiSaturationParams,
    history: VecDeque<f64>,
    capacity: usize,
    sum: f64,
    v_cmd: f64,
}

impl PiSaturation {
    /// A controller ticking every `control_dt_s`.
    pub fn new(params: PiSaturationParams, control_dt_s: f64) -> Self {
        let capacity = ((params.window_s / control_dt_s).round() as usize).max(1);
        Self {
            params,
            history: VecDeque::with_capacity(capacity + 1),
            capacity,
            sum: 0.0,
            v_cmd: 0.0,
        }
    }

    fn push(&mut self, v: f64) {
        self.history.push_back(v);
        self.sum += v;
        if self.history.len() > self.capacity {
            self.sum -= self.history.pop_front().unwrap_or(0.0);
        }
    }

    /// The current estimate of U: the mean of the speeds in the window.
    pub fn desired_speed(&self) -> f64 {
        if self.history.is_empty() {
            0.0
        } else {
            self.sum / self.history.len() as f64
        }
    }
}

impl ControlLaw for PiSaturation {
    type Params = PiSaturationParams;
    const NAME: &'static str = "pi-saturation";
    fn validate(p: &PiSaturationParams) -> Result<(), (&'static str, String)> {
        p.validate()
    }
    fn build(p: &PiSaturationParams, control_dt_s: f64) -> Self {
        Self::new(*p, control_dt_s)
    }
    fn history_s(p: &PiSaturationParams) -> f64 {
        p.window_s
    }
}

impl Controller for PiSaturation {
    fn name(&self) -> &'static str {
        Self::NAME
    }
    fn activate(&mut self, input: &AvInput, speed_history_mps: &[f64]) {
        self.history.clear();
        self.sum = 0.0;
        let start = speed_history_mps.len().saturating_sub(self.capacity);
        for &v in &speed_history_mps[start..] {
            self.push(v);
        }
        self.v_cmd = input.v_av_mps;
    }
    fn command(&mut self, i: &AvInput) -> f64 {
        self.push(i.v_av_mps);
        let u = self.desired_speed();
        self.v_cmd = self
            .params
            .update(u, i.gap_m, i.dv_mps, i.v_lead_mps, self.v_cmd)
            .max(0.0);
        self.v_cmd
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn input(v: f64, gap: f64, dv: f64) -> AvInput {
        AvInput {
            t_s: 0.0,
            dt_s: 0.5,
            v_av_mps: v,
            gap_m: gap,
            dv_mps: dv,
            v_lead_mps: v + dv,
            u_mps: None,
        }
    }

    #[test]
    fn update_matches_hand_computation() {
        // Window of 2 s at 0.5 s ticks: U is the mean of the last 4 own speeds.
        let p = PiSaturationParams {
            window_s: 2.0,
            ..Default::default()
        };
        let mut c = PiSaturation::new(p, 0.5);
        c.activate(&input(6.0, 10.0, 0.0), &[4.0, 5.0, 6.0]);
        assert_abs_diff_eq!(c.desired_speed(), 5.0, epsilon = 1e-12);
        // Tick 1: v=6, gap=10, dv=0 -> U=(4+5+6+6)/4=5.25; target=5.25+1*(3/23);
        // dx_s=max(0,4)=4; alpha=min((10-4)/2,1)=1; beta=0.5;
        // vcmd = 0.5*target + 0.5*6.
        let t1 = 5.25 + 3.0 / 23.0;
        let v1 = 0.5 * t1 + 0.5 * 6.0;
        assert_abs_diff_eq!(c.command(&input(6.0, 10.0, 0.0)), v1, epsilon = 1e-12);
        // Tick 2: v=5, gap=7, dv=-1.5 (closing) -> U=(5+6+6+5)/4=5.5; target=5.5 (gap=gl);
        // dx_s=max(2*1.5,4)=4; alpha=(7-4)/2 -> 1; beta=0.5; vlead=3.5.
        let v2 = 0.5 * 5.5 + 0.5 * v1;
        assert_abs_diff_eq!(c.command(&input(5.0, 7.0, -1.5)), v2, epsilon = 1e-12);
        // Tick 3: v=4, gap=5, dv=-3 -> U=(6+6+5+4)/4=5.25; dx_s=max(6,4)=6;
        // alpha=0, beta=1: vcmd = vlead = 1.0.
        assert_abs_diff_eq!(c.command(&input(4.0, 5.0, -3.0)), 1.0, epsilon = 1e-12);
        // Tick 4: v=3, gap=6.5, dv=-1 -> U=(6+5+4+3)/4=4.5; dx_s=4; alpha=1; beta=0.5;
        // target=4.5; vcmd = 0.5*4.5 + 0.5*1.0.
        assert_abs_diff_eq!(c.command(&input(3.0, 6.5, -1.0)), 2.75, epsilon = 1e-12);
    }

    #[test]
    fn literal_and_closing_readings_differ() {
        let lit = PiSaturationParams {
            safety_distance: SafetyDistance::Literal,
            ..Default::default()
        };
        let clo = PiSaturationParams::default();
        // Closing in at 3 m/s: closing reading asks for 6 m, literal stays at 4 m.
        assert_eq!(clo.safety_distance_m(-3.0), 6.0);
        assert_eq!(lit.safety_distance_m(-3.0), 4.0);
        assert_eq!(lit.safety_distance_m(3.0), 6.0);
        assert_eq!(clo.alpha(5.0, -3.0), 0.0);
        assert_eq!(lit.alpha(5.0, -3.0), 0.5);
    }
}
