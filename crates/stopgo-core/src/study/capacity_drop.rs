//! The capacity drop at a bottleneck, from loop detectors (`stopgo study capacity-drop`):
//! the flow a queue discharges at, downstream of the bottleneck, against the most
//! the bottleneck carried before the queue formed.
//!
//! From two detectors' rows (`[detectors]`, one row per detector and period):
//!
//! - **breakdown**: the start of the first complete period in which the *upstream*
//!   detector's space-mean speed falls below `queue_speed_mps` (a queue reaches it);
//! - **pre-queue maximum flow**: the largest mean flow at the *downstream* detector over
//!   `window` consecutive complete periods that all end at or before the breakdown (Hall and
//!   Agyemang-Duah 1991 compare 5-minute flows);
//! - **queue discharge rate**: the mean downstream flow over the complete periods that
//!   start at or after breakdown + `skip_s` (the queue's first minutes left out) and end at
//!   or before `until_s` (default: the record's end), counting only those in which the upstream
//!   detector still sees the queue (speed below `queue_speed_mps`) unless `whole_queue` is set;
//! - **drop** = 1 − discharge / pre-queue maximum.
//!
//! A period with no vehicle crossing has no speed: it is not queued.

use crate::error::{Result, StopgoError};
use crate::observe::detectors::{DetectorRow, LoopDetectors};
use crate::scenario::Scenario;

/// How the capacity drop is measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CapacityDropOptions {
    /// Index (in `[detectors] positions_m`) of the detector upstream of the bottleneck,
    /// where the queue shows.
    pub upstream: usize,
    /// Index of the detector downstream of the bottleneck, whose flow is measured.
    pub downstream: usize,
    /// A period is queued at the upstream detector when its space-mean speed is below this, m/s.
    pub queue_speed_mps: f64,
    /// Consecutive periods averaged for the pre-queue maximum (1: the largest single period).
    pub window: usize,
    /// Time after the breakdown left out of the discharge rate, s.
    pub skip_s: f64,
    /// The discharge rate's periods end by then, s (None: the record's end).
    pub until_s: Option<f64>,
    /// Count every period after breakdown + `skip_s` in the discharge rate, queued
    /// upstream or not (a queue that is known to stand to the end).
    pub whole_queue: bool,
}

impl Default for CapacityDropOptions {
    fn default() -> Self {
        CapacityDropOptions {
            upstream: 0,
            downstream: 1,
            queue_speed_mps: 20.0,
            window: 5,
            skip_s: 300.0,
            until_s: None,
            whole_queue: false,
        }
    }
}

/// A measured capacity drop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CapacityDrop {
    /// Position of the upstream detector, m.
    pub upstream_m: f64,
    /// Position of the downstream detector, m.
    pub downstream_m: f64,
    /// Start of the first queued period upstream, s.
    pub breakdown_s: f64,
    /// The largest `window`-period mean flow downstream before the breakdown, veh/h.
    pub pre_queue_max_veh_per_h: f64,
    /// Start of that window, s.
    pub pre_queue_max_at_s: f64,
    /// Mean downstream flow while the queue stands, veh/h.
    pub discharge_veh_per_h: f64,
    /// Periods averaged into the discharge rate.
    pub discharge_periods: usize,
    /// 1 − discharge / pre-queue maximum (0.07 is a 7 % drop).
    pub drop: f64,
}

/// Measures the capacity drop from detector rows (as [`LoopDetectors`] hands them out).
pub fn measure(rows: &[DetectorRow], o: &CapacityDropOptions) -> Result<CapacityDrop> {
    let bad = |m: String| StopgoError::Invalid(format!("capacity drop: {m}"));
    if o.window == 0 {
        return Err(bad("the window must be at least one period".into()));
    }
    if !(o.queue_speed_mps.is_finite() && o.queue_speed_mps > 0.0) {
        return Err(bad(format!(
            "the queue speed must be a positive number, got {}",
            o.queue_speed_mps
        )));
    }
    let series = |d: usize| -> Vec<&DetectorRow> {
        let mut s: Vec<&DetectorRow> = rows
            .iter()
            .filter(|r| r.detector == d && r.complete && r.lane.is_none())
            .collect();
        s.sort_by(|a, b| a.period_start_s.total_cmp(&b.period_start_s));
        s
    };
    let (up, down) = (series(o.upstream), series(o.downstream));
    if up.is_empty() || down.is_empty() {
        let missing = if up.is_empty() {
            o.upstream
        } else {
            o.downstream
        };
        return Err(bad(format!("no complete period of detector {missing}")));
    }
    let queued = |r: &DetectorRow| r.count > 0 && r.space_mean_speed_mps < o.queue_speed_mps;
    let Some(first) = up.iter().find(|r| queued(r)) else {
        return Err(bad(format!(
            "no queue: the upstream detector (at {} m) never sees a period below {} m/s",
            up[0].position_m, o.queue_speed_mps
        )));
    };
    let breakdown_s = first.period_start_s;
    let eps = 1e-9;
    // Pre-queue: windows of consecutive periods ending by the breakdown.
    let before: Vec<&DetectorRow> = down
        .iter()
        .copied()
        .filter(|r| r.period_end_s <= breakdown_s + eps)
        .collect();
    if before.len() < o.window {
        return Err(bad(format!(
            "the queue reaches the upstream detector at {breakdown_s} s, before {} complete period(s) downstream",
            o.window
        )));
    }
    let (mut best, mut best_at) = (f64::NEG_INFINITY, f64::NAN);
    for w in before.windows(o.window) {
        let q = w.iter().map(|r| r.flow_veh_per_h).sum::<f64>() / o.window as f64;
        if q > best {
            (best, best_at) = (q, w[0].period_start_s);
        }
    }
    // Discharge: downstream periods after breakdown + skip while the queue stands upstream.
    let queued_at = |start: f64| {
        up.iter()
            .find(|r| (r.period_start_s - start).abs() < eps)
            .is_some_and(|r| queued(r))
    };
    let until = o.until_s.unwrap_or(f64::INFINITY);
    let dis: Vec<f64> = down
        .iter()
        .filter(|r| r.period_start_s >= breakdown_s + o.skip_s - eps)
        .filter(|r| r.period_end_s <= until + eps)
        .filter(|r| o.whole_queue || queued_at(r.period_start_s))
        .map(|r| r.flow_veh_per_h)
        .collect();
    if dis.is_empty() {
        return Err(bad(format!(
            "no period of queue discharge after {} s (breakdown at {breakdown_s} s, skip {} s)",
            breakdown_s + o.skip_s,
            o.skip_s
        )));
    }
    let discharge = dis.iter().sum::<f64>() / dis.len() as f64;
    Ok(CapacityDrop {
        upstream_m: up[0].position_m,
        downstream_m: down[0].position_m,
        breakdown_s,
        pre_queue_max_veh_per_h: best,
        pre_queue_max_at_s: best_at,
        discharge_veh_per_h: discharge,
        discharge_periods: dis.len(),
        drop: 1.0 - discharge / best,
    })
}

/// Runs `sc` with `seed` and its `[detectors]`, keeping every detector row; `need`
/// are detector indices that must exist (named in the error).
pub fn detector_rows(sc: &Scenario, seed: u64, need: &[(&str, usize)]) -> Result<Vec<DetectorRow>> {
    let spec = sc.detectors.as_ref().ok_or_else(|| {
        StopgoError::Invalid(format!(
            "{}: the capacity drop needs loop detectors (a [detectors] section)",
            sc.name
        ))
    })?;
    let n = spec.positions_m.len();
    for &(what, k) in need {
        if k >= n {
            return Err(StopgoError::Invalid(format!(
                "{}: no {what} detector {k} (the scenario has detectors 0 to {})",
                sc.name,
                n.saturating_sub(1)
            )));
        }
    }
    let mut sc = sc.clone();
    sc.seed = seed;
    let mut sim = crate::Sim::new(&sc)?;
    let mut det = LoopDetectors::new(spec, Vec::<DetectorRow>::new())?;
    sim.run(&mut [&mut det], &mut |_| {})?;
    Ok(det.into_sink())
}

/// Runs `sc` with `seed` and its `[detectors]`, and measures the capacity drop.
pub fn run(sc: &Scenario, seed: u64, o: &CapacityDropOptions) -> Result<CapacityDrop> {
    let rows = detector_rows(
        sc,
        seed,
        &[("upstream", o.upstream), ("downstream", o.downstream)],
    )?;
    measure(&rows, o).map_err(|e| StopgoError::Invalid(format!("{} (seed {seed}): {e}", sc.name)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A row of detector `d` for the period starting at minute `k`.
    fn row(d: usize, k: usize, flow: f64, speed: f64) -> DetectorRow {
        DetectorRow {
            lane: None,
            detector: d,
            position_m: [7500.0, 8500.0][d],
            period_start_s: 60.0 * k as f64,
            period_end_s: 60.0 * (k + 1) as f64,
            count: (flow / 60.0).round() as u64,
            flow_veh_per_h: flow,
            time_mean_speed_mps: speed,
            space_mean_speed_mps: speed,
            occupancy: 0.1,
            complete: true,
        }
    }

    /// 30 one-minute periods: the downstream flow ramps up to 4000 veh/h (minutes 10-14),
    /// the queue reaches the upstream detector at minute 15 and stands there, and the
    /// downstream flow falls to 3600 veh/h (a 10 % drop) from minute 17.
    fn synthetic() -> Vec<DetectorRow> {
        let mut rows = Vec::new();
        for k in 0..30 {
            let down = match k {
                0..=9 => 3000.0 + 80.0 * k as f64,
                10..=14 => 4000.0,
                15 | 16 => 3800.0,
                _ => 3600.0,
            };
            let up_speed = if k >= 15 { 8.0 } else { 27.0 };
            rows.push(row(0, k, 3900.0, up_speed));
            rows.push(row(1, k, down, 27.0));
        }
        // The run's last, partial period is ignored.
        let mut last = row(1, 30, 100.0, 27.0);
        last.complete = false;
        rows.push(last);
        rows
    }

    #[test]
    fn the_drop_of_a_synthetic_series_is_its_construction() {
        let o = CapacityDropOptions {
            upstream: 0,
            downstream: 1,
            queue_speed_mps: 20.0,
            window: 5,
            skip_s: 120.0,
            until_s: None,
            whole_queue: false,
        };
        let c = measure(&synthetic(), &o).unwrap();
        assert_eq!(c.breakdown_s, 900.0);
        assert_eq!(c.pre_queue_max_veh_per_h, 4000.0);
        assert_eq!(c.pre_queue_max_at_s, 600.0);
        assert_eq!(c.discharge_periods, 13, "minutes 17-29");
        assert_eq!(c.discharge_veh_per_h, 3600.0);
        assert!((c.drop - 0.10).abs() < 1e-12, "{}", c.drop);
        assert_eq!((c.upstream_m, c.downstream_m), (7500.0, 8500.0));
        // Without the skip the transition is averaged in; one-period windows give the
        // largest single minute.
        let c = measure(
            &synthetic(),
            &CapacityDropOptions {
                skip_s: 0.0,
                window: 1,
                ..o
            },
        )
        .unwrap();
        assert_eq!(c.discharge_periods, 15);
        assert!((c.discharge_veh_per_h - (2.0 * 3800.0 + 13.0 * 3600.0) / 15.0).abs() < 1e-9);
        // An `until` ends the discharge periods.
        let c = measure(
            &synthetic(),
            &CapacityDropOptions {
                until_s: Some(1200.0),
                ..o
            },
        )
        .unwrap();
        assert_eq!(c.discharge_periods, 3, "minutes 17-19");
    }

    #[test]
    fn periods_the_queue_has_left_count_only_with_whole_queue() {
        let mut rows = synthetic();
        // The queue leaves the upstream detector in minutes 20-24 (and the downstream
        // flow there, 3000 veh/h, is no discharge of it).
        for r in rows.iter_mut() {
            let k = (r.period_start_s / 60.0) as usize;
            if (20..25).contains(&k) {
                if r.detector == 0 {
                    r.space_mean_speed_mps = 27.0;
                } else {
                    r.flow_veh_per_h = 3000.0;
                }
            }
        }
        let o = CapacityDropOptions {
            skip_s: 120.0,
            ..CapacityDropOptions {
                upstream: 0,
                downstream: 1,
                ..Default::default()
            }
        };
        let c = measure(&rows, &o).unwrap();
        assert_eq!(c.discharge_periods, 8);
        assert_eq!(c.discharge_veh_per_h, 3600.0);
        let w = measure(
            &rows,
            &CapacityDropOptions {
                whole_queue: true,
                ..o
            },
        )
        .unwrap();
        assert_eq!(w.discharge_periods, 13);
        assert!(w.discharge_veh_per_h < 3600.0);
    }

    #[test]
    fn no_queue_or_too_early_a_queue_is_an_error() {
        let o = CapacityDropOptions::default();
        let free: Vec<DetectorRow> = (0..10)
            .flat_map(|k| [row(0, k, 3000.0, 27.0), row(1, k, 3000.0, 27.0)])
            .collect();
        let e = measure(&free, &o).unwrap_err().to_string();
        assert!(e.contains("no queue"), "{e}");
        let early: Vec<DetectorRow> = (0..10)
            .flat_map(|k| [row(0, k, 3000.0, 5.0), row(1, k, 3000.0, 27.0)])
            .collect();
        let e = measure(&early, &o).unwrap_err().to_string();
        assert!(e.contains("before 5 complete period"), "{e}");
        let e = measure(&free[..0], &o).unwrap_err().to_string();
        assert!(e.contains("no complete period"), "{e}");
    }

    #[test]
    fn a_run_names_a_detector_it_lacks() {
        let mut sc = Scenario::built_in("lane-drop").unwrap();
        sc.duration_s = 60.0;
        let o = CapacityDropOptions {
            upstream: 9,
            ..Default::default()
        };
        let e = run(&sc, 1, &o).unwrap_err().to_string();
        assert!(e.contains("no upstream detector 9"), "{e}");
    }
}
