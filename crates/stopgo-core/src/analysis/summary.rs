//! The short summary of a run: vehicles, duration, mean speed, the largest
//! instantaneous velocity std and the wave onset.

use crate::analysis::metrics::{instantaneous_stats, wave_onset};
use crate::analysis::panel::Panel;

/// The short summary `stopgo run` prints and `stopgo analyze` repeats.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Number of vehicles.
    pub vehicles: usize,
    /// Number of AVs.
    pub avs: usize,
    /// Time span of the data in s.
    pub duration_s: f64,
    /// Mean speed over all vehicles and samples, m/s.
    pub mean_speed_mps: f64,
    /// Largest instantaneous velocity std, m/s.
    pub max_inst_std_mps: f64,
    /// Wave onset (first inst. std above the threshold), s.
    pub onset_s: Option<f64>,
}

impl Summary {
    /// Summarises a panel with the wave threshold `threshold_mps`.
    pub fn of(p: &Panel, threshold_mps: f64) -> Summary {
        let (_, std) = instantaneous_stats(p);
        let (mut n, mut s) = (0usize, 0.0);
        for v in p.velocity_mps.iter().flatten() {
            if v.is_finite() {
                n += 1;
                s += v;
            }
        }
        Summary {
            vehicles: p.n_vehicles(),
            avs: p
                .roles
                .iter()
                .filter(|r| **r == crate::observe::trajectory::Role::Av)
                .count(),
            duration_s: p.times_s.last().copied().unwrap_or(0.0)
                - p.times_s.first().copied().unwrap_or(0.0),
            mean_speed_mps: if n > 0 { s / n as f64 } else { f64::NAN },
            max_inst_std_mps: std
                .iter()
                .copied()
                .filter(|x| x.is_finite())
                .fold(0.0, f64::max),
            onset_s: wave_onset(&p.times_s, &std, threshold_mps),
        }
    }

    /// The summary lines.
    pub fn lines(&self) -> Vec<String> {
        // A number that is not finite (no data to average) prints as a dash, never NaN.
        let num = |x: f64, d: usize| {
            if x.is_finite() {
                format!("{x:.d$}")
            } else {
                "-".to_string()
            }
        };
        vec![
            format!("vehicles:          {} ({} AV)", self.vehicles, self.avs),
            format!("duration:          {} s", num(self.duration_s, 2)),
            format!("mean speed:        {} m/s", num(self.mean_speed_mps, 3)),
            format!("max inst. std:     {} m/s", num(self.max_inst_std_mps, 3)),
            match self.onset_s {
                Some(t) => format!("wave onset:        {} s", num(t, 2)),
                None => "wave onset:        no wave".to_string(),
            },
        ]
    }
}
