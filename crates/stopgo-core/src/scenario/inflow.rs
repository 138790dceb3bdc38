//! The `[inflow]` section: vehicles that arrive at an open road's start.
//!
//! Arrivals follow a demand in veh/h (a constant, or a piecewise-constant profile over
//! time), regular or seeded Poisson. Arrival k comes when the cumulative demand
//! `Λ(t) = ∫ q(s) ds / 3600` reaches `T_k`: `T_k = k` for regular arrivals (the first at
//! the start, as SUMO's `vehsPerHour`), `T_k = T_(k-1) + E_k` with `E_k ~ Exp(1)` for
//! Poisson ones (the time-changed Poisson process, exact for any profile). An arrived
//! vehicle enters when there is room, at the largest safe speed (SUMO's
//! `departSpeed="max"`); until then it waits in a queue outside the road, counted, never
//! dropped.

use crate::control::laws::ControllerSpec;
use crate::error::show_number;
use serde::{Deserialize, Serialize};

/// How arrivals are spaced in time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Arrivals {
    /// One vehicle each `3600 / q` s of demand.
    #[default]
    Regular,
    /// A Poisson process of rate `q` (seeded from the scenario's seed).
    Poisson,
}

/// One step of a demand profile: `veh_per_h` from `t_s` on (until the next step).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemandStep {
    /// When this demand starts, s.
    pub t_s: f64,
    /// Demand, veh/h.
    pub veh_per_h: f64,
}

/// The `[inflow]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InflowSpec {
    /// A constant demand, veh/h (or give `profile`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub demand_veh_per_h: Option<f64>,
    /// A piecewise-constant demand: `[[inflow.profile]]` steps in time order, the first
    /// at 0 s (or give `demand_veh_per_h`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub profile: Vec<DemandStep>,
    /// Regular or Poisson arrivals.
    #[serde(default)]
    pub arrivals: Arrivals,
    /// Length of the vehicles that arrive, m.
    #[serde(default = "default_length")]
    pub length_m: f64,
    /// The share of arriving vehicles that are AVs, in [0, 1], each drawn at random (from
    /// the seed and the vehicle's id).
    #[serde(default)]
    pub av_share: f64,
    /// The arriving AVs' controller (required when `av_share > 0`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub av_controller: Option<ControllerSpec>,
    /// The arriving AVs' set point U, m/s (for the laws that take one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub av_u_mps: Option<f64>,
    /// The deceleration the insertion speed is safe for, m/s^2: the vehicle could stop
    /// `min_gap_m` behind its leader braking this hard after one step (Gipps), as SUMO's
    /// `departSpeed="max"` (SUMO's default passenger-car deceleration, 4.5 m/s^2).
    #[serde(default = "default_insertion_decel")]
    pub insertion_decel_mps2: f64,
    /// The gap a vehicle needs to its leader to enter, m (SUMO's default `minGap`).
    #[serde(default = "default_min_gap")]
    pub min_gap_m: f64,
    /// The most speed a vehicle enters with, m/s (SUMO's numeric `departSpeed`, below the
    /// safe speed where that is lower); None: the largest safe speed up to the drivers'
    /// free speed (`departSpeed="max"`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depart_speed_mps: Option<f64>,
    /// Which lane an arrival at the road's start takes on a road of several lanes.
    #[serde(default, skip_serializing_if = "DepartLane::is_best")]
    pub depart_lane: DepartLane,
}

/// How an arrival at the road's start picks its lane (SUMO's `departLane`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DepartLane {
    /// Of the lanes that go on to the road's end, the one with the most room (SUMO's "best").
    #[default]
    Best,
    /// Of every lane there at the start, the one with the most room (SUMO's "free").
    Free,
    /// Every lane there at the start alike, drawn per vehicle from the seed (SUMO's
    /// "random"); the vehicle waits for room on its lane.
    Random,
}

impl DepartLane {
    /// The default, SUMO's "best".
    pub fn is_best(&self) -> bool {
        *self == DepartLane::Best
    }
}

fn default_length() -> f64 {
    crate::scenario::DEFAULT_LENGTH_M
}
fn default_insertion_decel() -> f64 {
    4.5
}
fn default_min_gap() -> f64 {
    2.5
}

/// A field of `[inflow]` and what is wrong with it.
pub type FieldError = (String, String);

impl InflowSpec {
    /// The demand steps in time order: the profile, or the constant from 0 s.
    pub fn steps(&self) -> Vec<DemandStep> {
        match self.demand_veh_per_h {
            Some(q) if self.profile.is_empty() => vec![DemandStep {
                t_s: 0.0,
                veh_per_h: q,
            }],
            _ => self.profile.clone(),
        }
    }

    /// Checks every field (the names are relative to `inflow.`).
    pub fn validate(&self) -> Result<(), FieldError> {
        let bad = |f: &str, m: String| Err((format!("inflow.{f}"), m));
        let demand_ok = |q: f64| q.is_finite() && q >= 0.0;
        match (self.demand_veh_per_h, self.profile.is_empty()) {
            (Some(_), false) => {
                return bad(
                    "demand_veh_per_h",
                    "give demand_veh_per_h or profile, not both".into(),
                )
            }
            (None, true) => {
                return bad(
                    "demand_veh_per_h",
                    "required (or a profile of [[inflow.profile]] steps)".into(),
                )
            }
            (Some(q), true) if !demand_ok(q) => {
                return bad(
                    "demand_veh_per_h",
                    format!("must be finite and >= 0 veh/h, got {}", show_number(q)),
                )
            }
            _ => {}
        }
        for (k, s) in self.profile.iter().enumerate() {
            if !s.t_s.is_finite() || s.t_s < 0.0 {
                return bad(
                    &format!("profile[{k}].t_s"),
                    format!("must be finite and >= 0 s, got {}", show_number(s.t_s)),
                );
            }
            if k == 0 && s.t_s != 0.0 {
                return bad(
                    "profile[0].t_s",
                    format!("the first step starts at 0 s, got {}", show_number(s.t_s)),
                );
            }
            if k > 0 && s.t_s <= self.profile[k - 1].t_s {
                return bad(
                    &format!("profile[{k}].t_s"),
                    format!(
                        "steps must be in time order: {} s is not after {} s",
                        show_number(s.t_s),
                        show_number(self.profile[k - 1].t_s)
                    ),
                );
            }
            if !demand_ok(s.veh_per_h) {
                return bad(
                    &format!("profile[{k}].veh_per_h"),
                    format!(
                        "must be finite and >= 0 veh/h, got {}",
                        show_number(s.veh_per_h)
                    ),
                );
            }
        }
        // One vehicle a step at most enters; more than 1e6 veh/h is no traffic.
        if let Some(q) = self.steps().iter().map(|s| s.veh_per_h).reduce(f64::max) {
            if q > 1e6 {
                return bad(
                    "demand_veh_per_h",
                    format!("{} veh/h is more than 1e6 veh/h", show_number(q)),
                );
            }
        }
        if !(self.length_m.is_finite() && self.length_m > 0.0) {
            return bad(
                "length_m",
                format!("must be positive, got {}", show_number(self.length_m)),
            );
        }
        if !(self.av_share.is_finite() && (0.0..=1.0).contains(&self.av_share)) {
            return bad(
                "av_share",
                format!("must be in [0, 1], got {}", show_number(self.av_share)),
            );
        }
        if self.av_share > 0.0 && self.av_controller.is_none() {
            return bad(
                "av_controller",
                "required with av_share > 0 (e.g. { kind = \"follower-stopper\" })".into(),
            );
        }
        if let Some(u) = self.av_u_mps {
            if !(u.is_finite() && u >= 0.0) {
                return bad(
                    "av_u_mps",
                    format!("must be finite and >= 0 m/s, got {}", show_number(u)),
                );
            }
        }
        if !(self.insertion_decel_mps2.is_finite() && self.insertion_decel_mps2 > 0.0) {
            return bad(
                "insertion_decel_mps2",
                format!(
                    "must be positive, got {}",
                    show_number(self.insertion_decel_mps2)
                ),
            );
        }
        if !(self.min_gap_m.is_finite() && self.min_gap_m > 0.0) {
            return bad(
                "min_gap_m",
                format!(
                    "must be positive (a vehicle enters with room to its leader), got {}",
                    show_number(self.min_gap_m)
                ),
            );
        }
        if let Some(v) = self.depart_speed_mps {
            if !(v.is_finite() && v >= 0.0) {
                return bad(
                    "depart_speed_mps",
                    format!("must be finite and >= 0 m/s, got {}", show_number(v)),
                );
            }
        }
        Ok(())
    }
}

/// The cumulative demand `Λ(t)` (vehicles) of a validated profile, and its inverse.
#[derive(Debug, Clone)]
pub struct Demand {
    steps: Vec<DemandStep>,
    /// `Λ` at each step's start.
    at_start: Vec<f64>,
}

impl Demand {
    /// The demand of `steps` (time order, the first at 0 s).
    pub fn new(steps: Vec<DemandStep>) -> Demand {
        let mut at_start = Vec::with_capacity(steps.len());
        let mut acc = 0.0;
        for (k, s) in steps.iter().enumerate() {
            if k > 0 {
                let p = &steps[k - 1];
                acc += p.veh_per_h * (s.t_s - p.t_s) / 3600.0;
            }
            at_start.push(acc);
        }
        Demand { steps, at_start }
    }

    /// When the demand is first positive (None: never).
    pub fn first_positive_s(&self) -> Option<f64> {
        self.steps.iter().find(|s| s.veh_per_h > 0.0).map(|s| s.t_s)
    }

    /// `Λ(t)`: the vehicles demanded in [0, t].
    pub fn cumulative(&self, t_s: f64) -> f64 {
        let k = self
            .steps
            .partition_point(|s| s.t_s <= t_s)
            .saturating_sub(1);
        match self.steps.get(k) {
            Some(s) => self.at_start[k] + s.veh_per_h * (t_s - s.t_s).max(0.0) / 3600.0,
            None => 0.0,
        }
    }

    /// The first time `Λ` reaches `level` (None: never, the demand ends below it).
    pub fn time_of(&self, level: f64) -> Option<f64> {
        // The first step that starts at or above the level: reached at its start, unless
        // the step before reaches it sooner.
        let j = self.at_start.partition_point(|&a| a < level);
        if j < self.steps.len() && self.at_start[j] == level {
            return Some(self.steps[j].t_s);
        }
        let k = j.checked_sub(1)?;
        let s = self.steps[k];
        if s.veh_per_h > 0.0 {
            Some(s.t_s + (level - self.at_start[k]) * 3600.0 / s.veh_per_h)
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(text: &str) -> InflowSpec {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn cumulative_demand_and_its_inverse() {
        let d = Demand::new(vec![
            DemandStep {
                t_s: 0.0,
                veh_per_h: 3600.0,
            },
            DemandStep {
                t_s: 10.0,
                veh_per_h: 0.0,
            },
            DemandStep {
                t_s: 20.0,
                veh_per_h: 1800.0,
            },
        ]);
        assert_eq!(d.cumulative(5.0), 5.0);
        assert_eq!(d.cumulative(15.0), 10.0);
        assert_eq!(d.cumulative(24.0), 12.0);
        assert_eq!(d.time_of(0.0), Some(0.0));
        assert_eq!(d.time_of(3.0), Some(3.0));
        assert_eq!(d.time_of(10.0), Some(10.0));
        assert_eq!(d.time_of(11.0), Some(22.0));
        let none = Demand::new(vec![DemandStep {
            t_s: 0.0,
            veh_per_h: 0.0,
        }]);
        assert_eq!(none.time_of(1.0), None);
    }

    #[test]
    fn bad_inflows_name_their_field() {
        let field = |t: &str| spec(t).validate().unwrap_err().0;
        assert_eq!(field("demand_veh_per_h = -1"), "inflow.demand_veh_per_h");
        assert_eq!(field("demand_veh_per_h = nan"), "inflow.demand_veh_per_h");
        assert_eq!(field("demand_veh_per_h = inf"), "inflow.demand_veh_per_h");
        assert_eq!(field("av_share = 0.5"), "inflow.demand_veh_per_h");
        assert_eq!(
            field("demand_veh_per_h = 1000\nav_share = 1.5"),
            "inflow.av_share"
        );
        assert_eq!(
            field("demand_veh_per_h = 1000\nav_share = 0.1"),
            "inflow.av_controller"
        );
        assert_eq!(
            field("[[profile]]\nt_s = 0\nveh_per_h = 1\n[[profile]]\nt_s = 0\nveh_per_h = 2"),
            "inflow.profile[1].t_s"
        );
        assert_eq!(
            field("[[profile]]\nt_s = 5\nveh_per_h = 1"),
            "inflow.profile[0].t_s"
        );
        assert!(spec("demand_veh_per_h = 1800").validate().is_ok());
    }
}
