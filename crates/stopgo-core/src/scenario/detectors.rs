//! The `[detectors]` section: loop detectors at positions along the road.

use crate::error::show_number;
use serde::{Deserialize, Serialize};

/// Loop detectors (`[detectors]`): where they are and how long each aggregation period is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectorsSpec {
    /// Positions along the road, m (from the road's start; on a ring in [0, L)).
    pub positions_m: Vec<f64>,
    /// Aggregation period, s.
    #[serde(default = "default_period")]
    pub period_s: f64,
}

fn default_period() -> f64 {
    60.0
}

impl DetectorsSpec {
    /// Checks the positions against a road of `road_m` (a ring when `ring`) and the period
    /// against the step `step_s`; the field names are relative to `detectors.`.
    pub fn validate(&self, road_m: f64, ring: bool, step_s: f64) -> Result<(), (String, String)> {
        let bad = |f: String, m: String| Err((format!("detectors.{f}"), m));
        if self.positions_m.is_empty() {
            return bad("positions_m".into(), "give at least one position".into());
        }
        for (k, &x) in self.positions_m.iter().enumerate() {
            let inside = x.is_finite() && x >= 0.0 && if ring { x < road_m } else { x <= road_m };
            if !inside {
                return bad(
                    format!("positions_m[{k}]"),
                    format!(
                        "{} m is beyond the road (0 to {} m)",
                        show_number(x),
                        show_number(road_m)
                    ),
                );
            }
        }
        if !(self.period_s.is_finite() && self.period_s >= step_s && self.period_s <= 1e7) {
            return bad(
                "period_s".into(),
                format!(
                    "must be at least one step ({} s) and at most 1e7 s, got {}",
                    show_number(step_s),
                    show_number(self.period_s)
                ),
            );
        }
        Ok(())
    }
}
