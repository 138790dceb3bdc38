//! A trained person executing the FollowerStopper strategy (Experiment B, section 3.4).
//!
//! The driver is told a set point in mph, acts on what was seen a reaction
//! time ago, reads the speedometer at whole mph and drives with the pedals,
//! with the same noise as the other humans.

use super::{check, Actuation, AvInput, ControlLaw, Controller, FollowerStopperParams};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Metres per second in one mile per hour.
pub const MPS_PER_MPH: f64 = 0.44704;

/// Trained human parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainedHumanParams {
    /// Reaction delay in s.
    pub reaction_s: f64,
    /// Speedometer resolution in mph (the driver reads whole mph).
    pub speedometer_resolution_mph: f64,
    /// Speed-tracking gain of the driver's foot in 1/s.
    pub gain_per_s: f64,
    /// Largest acceleration the driver uses, m/s^2.
    pub max_accel_mps2: f64,
    /// Largest deceleration the driver uses (positive), m/s^2.
    pub max_decel_mps2: f64,
    /// The FollowerStopper regions the driver was trained on.
    pub regions: FollowerStopperParams,
}

impl Default for TrainedHumanParams {
    fn default() -> Self {
        Self {
            reaction_s: 0.5,
            speedometer_resolution_mph: 1.0,
            gain_per_s: 1.5,
            max_accel_mps2: 2.0,
            max_decel_mps2: 7.0,
            regions: FollowerStopperParams::default(),
        }
    }
}

impl TrainedHumanParams {
    /// Validates the parameters; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        check(
            "reaction_s",
            self.reaction_s.is_finite() && self.reaction_s >= 0.0,
            format!("must be >= 0, got {}", self.reaction_s),
        )?;
        check(
            "speedometer_resolution_mph",
            self.speedometer_resolution_mph.is_finite() && self.speedometer_resolution_mph >= 0.0,
            format!("must be >= 0, got {}", self.speedometer_resolution_mph),
        )?;
        check(
            "gain_per_s",
            self.gain_per_s.is_finite() && self.gain_per_s > 0.0,
            format!("must be positive, got {}", self.gain_per_s),
        )?;
        check(
            "max_accel_mps2",
            self.max_accel_mps2.is_finite() && self.max_accel_mps2 > 0.0,
            format!("must be positive, got {}", self.max_accel_mps2),
        )?;
        check(
            "max_decel_mps2",
            self.max_decel_mps2.is_finite() && self.max_decel_mps2 > 0.0,
            format!("must be positive, got {}", self.max_decel_mps2),
        )?;
        self.regions.validate().map_err(|(_, m)| ("regions", m))
    }
}

/// The trained driver.
#[derive(Debug, Clone)]
pub struct TrainedHuman {
    /// Parameters.
    pub params: TrainedHumanParams,
    seen: VecDeque<AvInput>,
    delay_ticks: usize,
}

impl TrainedHuman {
    /// A driver acting every `control_dt_s`.
    pub fn new(params: TrainedHumanParams, control_dt_s: f64) -> Self {
        let delay_ticks = (params.reaction_s / control_dt_s).round() as usize;
        Self {
            params,
            seen: VecDeque::with_capacity(delay_ticks + 1),
            delay_ticks,
        }
    }
}

impl ControlLaw for TrainedHuman {
    type Params = TrainedHumanParams;
    const NAME: &'static str = "trained-human";
    fn validate(p: &TrainedHumanParams) -> Result<(), (&'static str, String)> {
        p.validate()
    }
    fn build(p: &TrainedHumanParams, control_dt_s: f64) -> Self {
        Self::new(*p, control_dt_s)
    }
}

impl Controller for TrainedHuman {
    fn name(&self) -> &'static str {
        Self::NAME
    }
    fn needs_desired_speed(&self) -> bool {
        true
    }
    fn activate(&mut self, input: &AvInput, _h: &[f64]) {
        self.seen.clear();
        self.seen.push_back(*input);
    }
    fn command(&mut self, i: &AvInput) -> f64 {
        self.seen.push_back(*i);
        while self.seen.len() > self.delay_ticks + 1 {
            self.seen.pop_front();
        }
        let old = self.seen.front().copied().unwrap_or(*i);
        let u = i.u_mps.unwrap_or(i.v_av_mps);
        self.params
            .regions
            .command(u, old.gap_m, old.dv_mps, old.v_lead_mps)
    }
    fn actuation(&self) -> Actuation {
        Actuation::Human {
            gain_per_s: self.params.gain_per_s,
            max_accel_mps2: self.params.max_accel_mps2,
            max_decel_mps2: self.params.max_decel_mps2,
            speedometer_resolution_mph: self.params.speedometer_resolution_mph,
        }
    }
}

/// The speed a driver reads off a speedometer of `resolution_mph`.
pub fn speedometer_reading_mps(v_mps: f64, resolution_mph: f64) -> f64 {
    if resolution_mph <= 0.0 {
        return v_mps;
    }
    (v_mps / MPS_PER_MPH / resolution_mph).round() * resolution_mph * MPS_PER_MPH
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_whole_mph_and_acts_late() {
        assert!((speedometer_reading_mps(6.5, 1.0) - 15.0 * MPS_PER_MPH).abs() < 1e-12);
        assert!((14.0 * MPS_PER_MPH - 6.26).abs() < 0.01);
        let mut h = TrainedHuman::new(
            TrainedHumanParams {
                reaction_s: 1.0,
                ..Default::default()
            },
            0.5,
        );
        let mk = |gap: f64| AvInput {
            t_s: 0.0,
            dt_s: 0.5,
            v_av_mps: 6.0,
            gap_m: gap,
            dv_mps: 0.0,
            v_lead_mps: 6.0,
            u_mps: Some(7.0),
        };
        h.activate(&mk(30.0), &[]);
        assert_eq!(h.command(&mk(30.0)), 7.0);
        // The gap closes to 3 m at tick 2; the driver acts on it at tick 4.
        assert_eq!(h.command(&mk(3.0)), 7.0);
        assert_eq!(h.command(&mk(3.0)), 7.0);
        assert_eq!(h.command(&mk(3.0)), 0.0);
    }
}
