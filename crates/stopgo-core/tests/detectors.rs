//! Loop detectors against crossings counted from the recorded trajectory, on an open
//! road and on a ring.

use std::collections::BTreeMap;
use stopgo_core::observe::detectors::{DetectorRow, LoopDetectors};
use stopgo_core::observe::trajectory::Trajectory;
use stopgo_core::observe::TrajectoryRecorder;
use stopgo_core::scenario::detectors::DetectorsSpec;
use stopgo_core::{RunOutcome, Scenario, Sim};

const OPEN: &str = r#"
name = "open-test"
duration_s = 330.0
step_s = 0.1
output_hz = 10.0
[road]
kind = "open"
length_m = 5000.0
[vehicles]
count = 0
length_m = 5.0
[human.model]
kind = "idm"
[noise]
kind = "none"
[fuel]
kind = "none"
[inflow]
demand_veh_per_h = 1800
arrivals = "poisson"
length_m = 5.0
[detectors]
positions_m = [0.0, 500.0, 2500.0, 4500.0, 5000.0]
period_s = 60.0
"#;

/// What the test counts itself for one detector and period.
#[derive(Debug, Default, Clone)]
struct Counted {
    speeds: Vec<f64>,
    cover_s: f64,
}

/// The crossings of `p + kL` (k = 0 alone without a ring) in `(lo, hi]`, as (k, fraction).
fn crossings(lo: f64, hi: f64, p: f64, ring: Option<f64>) -> Vec<(i64, f64)> {
    let mut out = Vec::new();
    if hi <= lo {
        return out;
    }
    let ks: Vec<i64> = match ring {
        None => vec![0],
        Some(l) => {
            let k0 = ((lo - p) / l).floor() as i64 - 1;
            (k0..k0 + 4 + ((hi - lo) / l) as i64).collect()
        }
    };
    for k in ks {
        let q = p + k as f64 * ring.unwrap_or(0.0);
        if lo < q && q <= hi {
            out.push((k, (q - lo) / (hi - lo)));
        }
    }
    out
}

/// Counts each detector's crossings per period from the trajectory, vehicle by vehicle,
/// and its covered time from each vehicle's front and rear crossing times.
fn count(
    tr: &Trajectory,
    spec: &DetectorsSpec,
    ring: Option<f64>,
    end_s: f64,
) -> Vec<Vec<Counted>> {
    let periods = (end_s / spec.period_s).ceil() as usize;
    let mut out = vec![vec![Counted::default(); periods]; spec.positions_m.len()];
    let mut by_id: BTreeMap<u32, Vec<usize>> = BTreeMap::new();
    for k in 0..tr.len() {
        by_id.entry(tr.veh_id[k]).or_default().push(k);
    }
    for rows in by_id.values() {
        for (d, &p) in spec.positions_m.iter().enumerate() {
            // (k, front time) and (k, rear time) of each point this vehicle passed.
            let mut fronts: BTreeMap<i64, f64> = BTreeMap::new();
            let mut rears: BTreeMap<i64, f64> = BTreeMap::new();
            for w in rows.windows(2) {
                let (a, b) = (w[0], w[1]);
                let (t0, t1) = (tr.timestamp_s[a], tr.timestamp_s[b]);
                let (x0, x1) = (tr.distance_m[a], tr.distance_m[b]);
                let len = tr.length_m[a];
                for (k, s) in crossings(x0, x1, p, ring) {
                    let t = t0 + s * (t1 - t0);
                    let v = tr.velocity_mps[a] + s * (tr.velocity_mps[b] - tr.velocity_mps[a]);
                    let v = if v > 0.0 { v } else { (x1 - x0) / (t1 - t0) };
                    out[d][((t / spec.period_s) as usize).min(periods - 1)]
                        .speeds
                        .push(v);
                    fronts.insert(k, t);
                }
                for (k, s) in crossings(x0 - len, x1 - len, p, ring) {
                    rears.insert(k, t0 + s * (t1 - t0));
                }
            }
            // Covered from the front's crossing (or the vehicle's first sample) to the
            // rear's (or its last sample).
            let first = tr.timestamp_s[rows[0]];
            let last = tr.timestamp_s[*rows.last().unwrap()];
            let mut spans: Vec<(f64, f64)> = Vec::new();
            for (k, &tf) in &fronts {
                spans.push((tf, rears.get(k).copied().unwrap_or(last)));
            }
            for (k, &tr_) in &rears {
                if !fronts.contains_key(k) {
                    spans.push((first, tr_));
                }
            }
            for (a, b) in spans {
                for (j, c) in out[d].iter_mut().enumerate() {
                    let (pa, pb) = (
                        j as f64 * spec.period_s,
                        ((j + 1) as f64 * spec.period_s).min(end_s),
                    );
                    c.cover_s += (b.min(pb) - a.max(pa)).max(0.0);
                }
            }
        }
    }
    out
}

fn run(sc: &Scenario) -> (Trajectory, Vec<DetectorRow>, RunOutcome) {
    let spec = sc.detectors.clone().unwrap();
    let mut rec = TrajectoryRecorder::new();
    let mut det = LoopDetectors::new(&spec, Vec::new()).unwrap();
    let outcome = Sim::new(sc)
        .unwrap()
        .run(&mut [&mut rec, &mut det], &mut |_| {})
        .unwrap();
    (rec.into_trajectory(), det.into_sink(), outcome)
}

fn close(a: f64, b: f64, tol: f64, what: &str) {
    assert!(
        (a.is_nan() && b.is_nan()) || (a - b).abs() <= tol * a.abs().max(b.abs()).max(1.0),
        "{what}: detector {a} vs counted {b}"
    );
}

/// The rows against the test's own count: counts exactly, flows and both mean speeds
/// to rounding, occupancy to `occ_tol` (absolute).
fn check(
    rows: &[DetectorRow],
    want: &[Vec<Counted>],
    spec: &DetectorsSpec,
    end_s: f64,
    occ_tol: f64,
) {
    let periods = want[0].len();
    for r in rows {
        let j = (r.period_start_s / spec.period_s).round() as usize;
        let c = &want[r.detector][j];
        let what = format!("detector {} ({} m), period {j}", r.detector, r.position_m);
        assert_eq!(r.position_m, spec.positions_m[r.detector]);
        assert_eq!(r.count as usize, c.speeds.len(), "{what}: count");
        let len = r.period_end_s - r.period_start_s;
        let full = j + 1 < periods || (end_s / spec.period_s).fract() == 0.0;
        assert_eq!(r.complete, full, "{what}: complete");
        close(
            len,
            if full {
                spec.period_s
            } else {
                end_s - r.period_start_s
            },
            1e-9,
            &what,
        );
        close(
            r.flow_veh_per_h,
            c.speeds.len() as f64 / len * 3600.0,
            1e-12,
            &what,
        );
        let n = c.speeds.len() as f64;
        let (vt, vs) = if c.speeds.is_empty() {
            (f64::NAN, f64::NAN)
        } else {
            (
                c.speeds.iter().sum::<f64>() / n,
                n / c.speeds.iter().map(|v| 1.0 / v).sum::<f64>(),
            )
        };
        close(
            r.time_mean_speed_mps,
            vt,
            1e-9,
            &format!("{what}: time-mean speed"),
        );
        close(
            r.space_mean_speed_mps,
            vs,
            1e-9,
            &format!("{what}: space-mean speed"),
        );
        assert!(
            r.space_mean_speed_mps.is_nan()
                || r.space_mean_speed_mps <= r.time_mean_speed_mps + 1e-9
        );
        assert!(
            (r.occupancy - c.cover_s / len).abs() <= occ_tol,
            "{what}: occupancy {} vs counted {}",
            r.occupancy,
            c.cover_s / len
        );
    }
}

#[test]
fn open_road_detectors_match_the_trajectorys_crossings() {
    let sc = Scenario::from_toml_str(OPEN, "open-test").unwrap();
    let spec = sc.detectors.clone().unwrap();
    let (tr, rows, outcome) = run(&sc);
    assert_eq!(tr.ring_length_m, None, "an open road has no ring length");
    let want = count(&tr, &spec, None, sc.duration_s);
    // The detectors at 500, 2500 and 4500 m see whole vehicles in the trajectory: the
    // same crossings exactly, the same covered time to rounding.
    let inner: Vec<DetectorRow> = rows
        .iter()
        .filter(|r| (1..=3).contains(&r.detector))
        .copied()
        .collect();
    let inner_spec = DetectorsSpec {
        positions_m: spec.positions_m.clone(),
        period_s: spec.period_s,
    };
    check(&inner, &want, &inner_spec, sc.duration_s, 1e-9);
    // Five full periods and the last half one, flagged.
    assert_eq!(rows.len(), 6 * 5);
    assert!(rows
        .iter()
        .filter(|r| !r.complete)
        .all(|r| r.period_start_s == 300.0 && r.period_end_s == 330.0));
    // The detector at the start counts the vehicles that entered, the one at the end
    // those that left (neither is in the trajectory between two of its frames).
    let sum = |d: usize| {
        rows.iter()
            .filter(|r| r.detector == d)
            .map(|r| r.count)
            .sum::<u64>()
    };
    assert!(
        outcome.road.entered > 100 && outcome.road.left > 50,
        "{:?}",
        outcome.road
    );
    assert_eq!(sum(0), outcome.road.entered);
    assert_eq!(sum(4), outcome.road.left);
    // Steady traffic: occupancy is flow times length over speed (q L / v_s).
    let r = rows
        .iter()
        .find(|r| r.detector == 2 && r.period_start_s == 240.0)
        .unwrap();
    let predicted = r.flow_veh_per_h / 3600.0 * 5.0 / r.space_mean_speed_mps;
    assert!(
        (r.occupancy - predicted).abs() < 0.1 * predicted,
        "{r:?} vs {predicted}"
    );
}

#[test]
fn ring_detectors_match_the_trajectorys_crossings() {
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.duration_s = 250.0;
    let l = sc.road.length_m();
    sc.detectors = Some(DetectorsSpec {
        positions_m: vec![0.0, 100.0, l - 0.01],
        period_s: 60.0,
    });
    let spec = sc.detectors.clone().unwrap();
    let (tr, rows, _) = run(&sc);
    assert_eq!(tr.ring_length_m, Some(l));
    let want = count(&tr, &spec, Some(l), sc.duration_s);
    // On a ring every body covering a point at the start is counted as covering from the
    // start by both; the counted spans and the signed sums agree to rounding.
    assert_eq!(rows.len(), 5 * 3);
    check(&rows, &want, &spec, sc.duration_s, 1e-9);
    let total: u64 = rows
        .iter()
        .filter(|r| r.detector == 1)
        .map(|r| r.count)
        .sum();
    // 22 vehicles at about 5 m/s on 260 m: some 90 laps' crossings in 250 s.
    assert!(total > 50, "{total}");
}
