//! A trajectory aligned on a common time grid: one series per vehicle, NaN
//! where a vehicle has no sample. Recorded files with gaps and "nan" values
//! become panels the metrics can use.

use crate::error::{Result, StopgoError};
use crate::network::Road;
use crate::observe::trajectory::{Role, Trajectory};
use std::collections::HashMap;

/// Half-width (samples) of the smoothing differentiator.
pub const DIFF_HALF_WINDOW: usize = 4;

/// Time-aligned per-vehicle series.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// Sample times in s, increasing.
    pub times_s: Vec<f64>,
    /// Vehicle ids.
    pub ids: Vec<u32>,
    /// Roles.
    pub roles: Vec<Role>,
    /// Speed per vehicle and time, m/s (NaN missing).
    pub velocity_mps: Vec<Vec<f64>>,
    /// Acceleration per vehicle and time, m/s^2 (NaN missing).
    pub accel_mps2: Vec<Vec<f64>>,
    /// Fuel rate per vehicle and time, l/h (NaN missing).
    pub fuel_l_per_h: Vec<Vec<f64>>,
    /// Position on the ring (m, NaN unknown).
    pub position_m: Vec<Vec<f64>>,
    /// Ring length where known (None on an open road).
    pub ring_length_m: Option<f64>,
    /// The length of the open road the data was recorded on, m (None on a ring or where
    /// not known). Vehicles enter and leave such a road: a vehicle's last sample before
    /// the data's last time is taken as its exit (docs/metrics.md, "Open roads").
    pub open_road_m: Option<f64>,
    /// How many velocity values were derived from cam_distance.
    pub derived_velocity: usize,
    /// How many acceleration values were derived from velocity.
    pub derived_accel: usize,
}

/// Slope of a least-squares line through the valid points within `half` samples of each point.
pub fn smooth_derivative(t: &[f64], y: &[f64], half: usize) -> Vec<f64> {
    let n = y.len();
    let mut out = vec![f64::NAN; n];
    for i in 0..n {
        if !y[i].is_finite() {
            continue;
        }
        let lo = i.saturating_sub(half);
        let hi = (i + half + 1).min(n);
        let (mut k, mut st, mut sy) = (0.0, 0.0, 0.0);
        for j in lo..hi {
            if y[j].is_finite() {
                k += 1.0;
                st += t[j];
                sy += y[j];
            }
        }
        if k < 2.0 {
            continue;
        }
        let (tm, ym) = (st / k, sy / k);
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for j in lo..hi {
            if y[j].is_finite() {
                sxy += (t[j] - tm) * (y[j] - ym);
                sxx += (t[j] - tm) * (t[j] - tm);
            }
        }
        if sxx > 0.0 {
            out[i] = sxy / sxx;
        }
    }
    out
}

impl Panel {
    /// Aligns a trajectory; `source` names it in errors. `ring_length_m` overrides the file's.
    /// Missing velocities are derived from `cam_distance` where it has two samples of the
    /// vehicle within [`DIFF_HALF_WINDOW`] samples; a trajectory with no speed at all after
    /// that is an error (naming `cam_velocity`).
    pub fn from_trajectory(
        tr: &Trajectory,
        source: &str,
        ring_length_m: Option<f64>,
    ) -> Result<Panel> {
        Self::build(tr, source, ring_length_m.or(tr.ring_length_m))
    }

    /// Aligns a trajectory recorded on `road`: on a ring as [`Panel::from_trajectory`]
    /// with the ring's length; on an open road without a ring length (distances are not
    /// unwrapped, positions are the distances) and with [`Panel::open_road_m`] set, so
    /// that the metrics treat vehicles as entering and leaving.
    pub fn from_trajectory_on(tr: &Trajectory, source: &str, road: Road) -> Result<Panel> {
        match road {
            Road::Ring { length_m, .. } => Self::build(tr, source, Some(length_m)),
            Road::Open { length_m, .. } => {
                let mut p = Self::build(tr, source, None)?;
                p.open_road_m = Some(length_m);
                Ok(p)
            }
        }
    }

    /// The panel of `tr` with the ring length `ring` (None: not a ring, or unknown).
    fn build(tr: &Trajectory, source: &str, ring: Option<f64>) -> Result<Panel> {
        let bad = |m: String| StopgoError::Invalid(format!("{source}: {m}"));
        if tr.is_empty() {
            return Err(bad("no rows".into()));
        }
        let key = |t: f64| (t * 1e6).round() as i64;
        let mut keys: Vec<i64> = Vec::with_capacity(tr.len());
        for (k, &t) in tr.timestamp_s.iter().enumerate() {
            if !t.is_finite() {
                return Err(bad(format!(
                    "row {}: timestamp is missing or not a number",
                    k + 1
                )));
            }
            keys.push(key(t));
        }
        let mut uniq = keys.clone();
        uniq.sort_unstable();
        uniq.dedup();
        let tindex: HashMap<i64, usize> = uniq.iter().enumerate().map(|(i, &k)| (k, i)).collect();
        let ids = tr.vehicle_ids();
        if ids.len() < 2 {
            return Err(bad(format!(
                "needs at least 2 vehicles, found {}",
                ids.len()
            )));
        }
        let vindex: HashMap<u32, usize> = ids.iter().enumerate().map(|(i, &id)| (id, i)).collect();
        let (nv, nt) = (ids.len(), uniq.len());
        let nan = || vec![vec![f64::NAN; nt]; nv];
        let (mut vel, mut acc, mut fuel, mut pos, mut dist) = (nan(), nan(), nan(), nan(), nan());
        let mut roles = vec![Role::Human; nv];
        let mut last: Vec<Option<i64>> = vec![None; nv];
        for k in 0..tr.len() {
            let vi = vindex[&tr.veh_id[k]];
            if let Some(prev) = last[vi] {
                if keys[k] < prev {
                    return Err(bad(format!(
                        "row {}: timestamp {} s of vehicle {} goes backwards (after {} s)",
                        k + 1,
                        tr.timestamp_s[k],
                        tr.veh_id[k],
                        prev as f64 / 1e6
                    )));
                }
            }
            last[vi] = Some(keys[k]);
            let ti = tindex[&keys[k]];
            vel[vi][ti] = tr.velocity_mps[k];
            acc[vi][ti] = tr.acceleration_mps2[k];
            fuel[vi][ti] = tr.fuel_rate_l_per_h[k];
            pos[vi][ti] = tr.position_m[k];
            dist[vi][ti] = tr.distance_m[k];
            if tr.role[k] == Role::Av {
                roles[vi] = Role::Av;
            }
        }
        let times: Vec<f64> = uniq.iter().map(|&k| k as f64 / 1e6).collect();
        let (mut dv, mut da) = (0, 0);
        for vi in 0..nv {
            // Unwrap cam_distance that wraps at the ring length.
            if let Some(l) = ring {
                let mut offset = 0.0;
                let mut prev = f64::NAN;
                for d in dist[vi].iter_mut() {
                    if d.is_finite() {
                        if prev.is_finite() && *d + offset < prev - 0.5 * l {
                            offset += l;
                        }
                        *d += offset;
                        prev = *d;
                    }
                }
            }
            if vel[vi].iter().any(|v| v.is_nan()) {
                let der = smooth_derivative(&times, &dist[vi], DIFF_HALF_WINDOW);
                for (v, d) in vel[vi].iter_mut().zip(der) {
                    if v.is_nan() && d.is_finite() {
                        *v = d.max(0.0);
                        dv += 1;
                    }
                }
            }
            if acc[vi].iter().any(|a| a.is_nan()) {
                let der = smooth_derivative(&times, &vel[vi], DIFF_HALF_WINDOW);
                for (a, d) in acc[vi].iter_mut().zip(der) {
                    if a.is_nan() && d.is_finite() {
                        *a = d;
                        da += 1;
                    }
                }
            }
            if let Some(l) = ring {
                for (p, d) in pos[vi].iter_mut().zip(&dist[vi]) {
                    if p.is_nan() && d.is_finite() {
                        *p = d.rem_euclid(l);
                    }
                }
            }
        }
        // A file whose speeds are all missing, with no vehicle's distance giving one,
        // has nothing to measure: refused, as a file without velocities or distances
        // is (never a page or a table of nothing but NaN).
        if !vel.iter().flatten().any(|v| v.is_finite()) {
            return Err(bad(format!(
                "no usable speed: column `cam_velocity` is missing in every row and `cam_distance` gives none (a speed needs two distances of one vehicle within {DIFF_HALF_WINDOW} samples)"
            )));
        }
        Ok(Panel {
            times_s: times,
            ids,
            roles,
            velocity_mps: vel,
            accel_mps2: acc,
            fuel_l_per_h: fuel,
            position_m: pos,
            ring_length_m: ring,
            open_road_m: None,
            derived_velocity: dv,
            derived_accel: da,
        })
    }

    /// Fills missing fuel samples from `model` at the sample's speed and acceleration;
    /// returns how many were filled. Samples with recorded fuel are kept.
    pub fn fill_missing_fuel(&mut self, model: &dyn crate::vehicle::fuel::FuelModel) -> usize {
        let mut filled = 0;
        for vi in 0..self.ids.len() {
            for j in 0..self.times_s.len() {
                let (v, a) = (self.velocity_mps[vi][j], self.accel_mps2[vi][j]);
                if self.fuel_l_per_h[vi][j].is_nan() && v.is_finite() && a.is_finite() {
                    self.fuel_l_per_h[vi][j] = model.rate_l_per_h(v, a);
                    filled += 1;
                }
            }
        }
        filled
    }

    /// Number of vehicles.
    pub fn n_vehicles(&self) -> usize {
        self.ids.len()
    }

    /// Sample spacing at each time (forward difference; the last repeats the previous).
    pub fn dt_s(&self) -> Vec<f64> {
        let n = self.times_s.len();
        (0..n)
            .map(|j| {
                if j + 1 < n {
                    self.times_s[j + 1] - self.times_s[j]
                } else if n >= 2 {
                    self.times_s[n - 1] - self.times_s[n - 2]
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// The time index after which vehicle `vi` left the road: its last sample with a
    /// finite speed, where that is before the data's last time. None where the vehicle
    /// is there at the end (or has no speed), and on a ring ([`Panel::open_road_m`] None),
    /// where no vehicle leaves.
    pub fn exit_index(&self, vi: usize) -> Option<usize> {
        self.open_road_m?;
        let last = self.velocity_mps[vi].iter().rposition(|v| v.is_finite())?;
        (last + 1 < self.times_s.len()).then_some(last)
    }

    /// Index range of samples with start <= t < end.
    pub fn range(&self, start_s: f64, end_s: f64) -> std::ops::Range<usize> {
        let lo = self.times_s.partition_point(|&t| t < start_s - 1e-9);
        let hi = self.times_s.partition_point(|&t| t < end_s - 1e-9);
        lo..hi.max(lo)
    }
}

/// No lane: the vehicle has no sample at that time ([`PanelLanes::lane`]).
pub const NO_LANE: u16 = u16::MAX;

/// Each vehicle's lane at each sample of a [`Panel`], from the trajectory's `lane`
/// column ([`Panel::lanes_of`]): the per-lane pictures (space-time diagrams per lane,
/// lane changes) filter the panel's series by it.
#[derive(Debug, Clone, PartialEq)]
pub struct PanelLanes {
    /// The lanes the trajectory names, ascending.
    pub lanes: Vec<u16>,
    /// Lane per vehicle and time, as the panel's series ([`NO_LANE`] without a sample).
    pub lane: Vec<Vec<u16>>,
    /// Whether the lanes lie side by side: two lanes hold vehicles over overlapping
    /// stretches of the road. A `[[lanes]]` chain's lanes follow one
    /// another along the road instead (each holds its own stretch), and a vehicle
    /// driving from one into the next changes no lane side by side.
    pub side_by_side: bool,
}

/// A vehicle's move to another lane between two samples of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PanelLaneChange {
    /// The vehicle's index in the panel.
    pub vehicle: usize,
    /// The time index of the first sample in the new lane.
    pub index: usize,
    /// The lane it left.
    pub from: u16,
    /// The lane it took.
    pub to: u16,
}

impl PanelLanes {
    /// Whether there are several lanes side by side (one picture per lane).
    pub fn several(&self) -> bool {
        self.side_by_side && self.lanes.len() > 1
    }

    /// The lane changes: each vehicle's lane differs between consecutive samples of it
    /// (a gap without samples between them included), in vehicle then time order.
    /// None on lanes that are not side by side.
    pub fn changes(&self) -> Vec<PanelLaneChange> {
        let mut out = Vec::new();
        if !self.side_by_side {
            return out;
        }
        for (vehicle, row) in self.lane.iter().enumerate() {
            let mut prev = NO_LANE;
            for (index, &l) in row.iter().enumerate() {
                if l == NO_LANE {
                    continue;
                }
                if prev != NO_LANE && l != prev {
                    out.push(PanelLaneChange {
                        vehicle,
                        index,
                        from: prev,
                        to: l,
                    });
                }
                prev = l;
            }
        }
        out
    }

    /// Vehicle `vi`'s series `y` with the samples outside `lane` NaN.
    pub fn only(&self, vi: usize, lane: u16, y: &[f64]) -> Vec<f64> {
        y.iter()
            .zip(&self.lane[vi])
            .map(|(&y, &l)| if l == lane { y } else { f64::NAN })
            .collect()
    }
}

impl Panel {
    /// Each vehicle's lane at each of this panel's samples, from `tr`, the trajectory
    /// the panel was aligned from (rows of vehicles or times not in the panel are
    /// skipped).
    pub fn lanes_of(&self, tr: &Trajectory) -> PanelLanes {
        let key = |t: f64| (t * 1e6).round() as i64;
        let tindex: HashMap<i64, usize> = self
            .times_s
            .iter()
            .enumerate()
            .map(|(j, &t)| (key(t), j))
            .collect();
        let vindex: HashMap<u32, usize> = self
            .ids
            .iter()
            .enumerate()
            .map(|(i, &id)| (id, i))
            .collect();
        let mut lane = vec![vec![NO_LANE; self.times_s.len()]; self.ids.len()];
        let mut lanes = Vec::new();
        for k in 0..tr.len() {
            let (Some(&vi), Some(&ti)) = (
                vindex.get(&tr.veh_id[k]),
                tindex.get(&key(tr.timestamp_s[k])),
            ) else {
                continue;
            };
            let l = tr.lane(k);
            lane[vi][ti] = l;
            if !lanes.contains(&l) {
                lanes.push(l);
            }
        }
        lanes.sort_unstable();
        let side_by_side = lanes.len() > 1 && self.lanes_overlap(&lane, &lanes);
        PanelLanes {
            lanes,
            lane,
            side_by_side,
        }
    }

    /// Whether two lanes hold vehicles over overlapping stretches of the road (each
    /// lane's stretch from its least to its greatest position over the whole run).
    fn lanes_overlap(&self, lane: &[Vec<u16>], lanes: &[u16]) -> bool {
        let mut span = vec![(f64::INFINITY, f64::NEG_INFINITY); lanes.len()];
        for (row, xs) in lane.iter().zip(&self.position_m) {
            for (&l, &x) in row.iter().zip(xs) {
                if let (Some(s), true) = (lanes.iter().position(|&y| y == l), x.is_finite()) {
                    span[s] = (span[s].0.min(x), span[s].1.max(x));
                }
            }
        }
        (0..span.len()).any(|a| {
            (a + 1..span.len()).any(|b| span[a].0.max(span[b].0) < span[a].1.min(span[b].1))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::trajectory::Row;

    /// Two vehicles over 10 samples at 6 m/s, velocities missing; `distance(k, i)`
    /// gives row k's cam_distance of vehicle i.
    fn without_velocities(distance: impl Fn(usize, u32) -> f64) -> Trajectory {
        let mut tr = Trajectory::new("t", Some(260.0));
        for k in 0..10 {
            for i in 0..2u32 {
                tr.push(&Row {
                    veh_id: i + 1,
                    length_m: 4.5,
                    timestamp_s: k as f64 * 0.1,
                    distance_m: distance(k, i),
                    velocity_mps: f64::NAN,
                    acceleration_mps2: f64::NAN,
                    leader_id: None,
                    leader_gap_m: f64::NAN,
                    follower_id: None,
                    follower_gap_m: f64::NAN,
                    fuel_rate_l_per_h: f64::NAN,
                    role: Role::Human,
                    controller: 0,
                    position_m: f64::NAN,
                    v_cmd_mps: f64::NAN,
                    u_mps: f64::NAN,
                });
            }
        }
        tr
    }

    #[test]
    fn missing_velocities_come_from_distances_or_the_panel_is_refused() {
        let every = without_velocities(|k, i| 100.0 * i as f64 + 0.6 * k as f64);
        let p = Panel::from_trajectory(&every, "every.csv", None).unwrap();
        assert_eq!(p.derived_velocity, 20);
        assert!(p
            .velocity_mps
            .iter()
            .flatten()
            .all(|v| (v - 6.0).abs() < 1e-9));
        // One distance per vehicle: no speed anywhere.
        let once = without_velocities(|k, i| if k == 0 { 100.0 * i as f64 } else { f64::NAN });
        let e = Panel::from_trajectory(&once, "once.csv", None)
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("once.csv: no usable speed: column `cam_velocity`"),
            "{e}"
        );
    }

    /// Two vehicles over 10 samples at 6 m/s: `lane(k, i)` and `pos(k, i)` at sample
    /// k of vehicle i.
    fn in_lanes(lane: impl Fn(usize, u32) -> u16, pos: impl Fn(usize, u32) -> f64) -> Trajectory {
        let base = without_velocities(&pos);
        let mut tr = Trajectory::new("t", Some(260.0));
        for k in 0..base.len() {
            let r = base.row(k);
            let (s, i) = (k / 2, r.veh_id - 1);
            let r = Row {
                velocity_mps: 6.0,
                position_m: pos(s, i),
                ..r
            };
            tr.push_in_lane(&r, lane(s, i));
        }
        tr
    }

    #[test]
    fn lanes_side_by_side_and_their_changes() {
        // Two vehicles side by side; the second moves to lane 0 at sample 6.
        let tr = in_lanes(
            |k, i| if i == 1 && k < 6 { 1 } else { 0 },
            |k, i| 10.0 + 20.0 * i as f64 + 0.6 * k as f64,
        );
        let p = Panel::from_trajectory(&tr, "t", None).unwrap();
        let l = p.lanes_of(&tr);
        assert_eq!(l.lanes, vec![0, 1]);
        assert!(l.several());
        assert_eq!(
            l.changes(),
            vec![PanelLaneChange {
                vehicle: 1,
                index: 6,
                from: 1,
                to: 0
            }]
        );
        let only = l.only(1, 1, &p.position_m[1]);
        assert!(only[..6].iter().all(|x| x.is_finite()) && only[6..].iter().all(|x| x.is_nan()));
        // A chain's lanes hold stretches of their own: not side by side, no change.
        let chain = in_lanes(
            |k, i| u16::from(10.0 + 120.0 * i as f64 + 0.6 * k as f64 >= 130.0),
            |k, i| 10.0 + 120.0 * i as f64 + 0.6 * k as f64,
        );
        let p = Panel::from_trajectory(&chain, "t", None).unwrap();
        let l = p.lanes_of(&chain);
        assert_eq!(l.lanes, vec![0, 1]);
        assert!(!l.several() && l.changes().is_empty());
    }
}
