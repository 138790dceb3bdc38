//! Loop detectors: an observer that counts the vehicles crossing fixed points of the
//! road and aggregates them over periods, as a road's inductive loops do.
//!
//! For each detector position `p` and each aggregation period `[a, b)` of `period_s`
//! (the first starting at the run's first frame) a [`DetectorRow`] holds:
//!
//! - `count` `N`: the vehicles whose front crossed `p` in `[a, b)`;
//! - `flow` `q = N / (b - a)`, in veh/h;
//! - the time-mean speed `v_t = (1/N) Σ v_i`, the arithmetic mean of the crossing speeds;
//! - the space-mean speed `v_s = N / Σ (1/v_i)`, their harmonic mean (the mean speed
//!   of the vehicles on a short stretch around `p`; `v_s <= v_t`);
//! - the occupancy: the share of `[a, b)` during which the point `p` lies under a
//!   vehicle's body (after its rear bumper, at or before its front bumper).
//!
//! (Treiber & Kesting, *Traffic Flow Dynamics*, 2013, ch. 3 "Data from stationary
//! detectors"; the HCM's flow rate and space-mean speed; docs/metrics.md, Detectors.)
//!
//! **Crossings.** The engine hands out frames, not continuous paths: a crossing is found
//! between two consecutive frames, vehicle by vehicle (matched by id), when the front
//! bumper's unwrapped distance `x` passes `p` (on a ring every `p + kL`), that is
//! `x(t0) < p + kL <= x(t1)`. Its time and speed are interpolated linearly between the
//! two frames (a speed that interpolates to 0 or less, possible only when the vehicle
//! barely moves, is replaced by the frame interval's mean speed `Δx/Δt`, which is positive).
//! The rear bumper (`x - length`) crossing the same point ends the vehicle's cover of it.
//!
//! **Occupancy** is `(1/(b - a)) ∫ c(t) dt` over the period, `c(t)` the number of
//! vehicles covering `p`: covering at the period's start, plus each front crossing's
//! time to the period's end, minus each rear crossing's. With no collisions `c` is 0
//! or 1 and this is the covered share exactly, up to the interpolation of the two
//! crossing times: exact at constant speed, otherwise off by about `a Δt² / (8 v)` at
//! most (a vehicle accelerating at `a` over the output interval `Δt` at speed `v`: 0.6 ms
//! at 10 Hz, 1 m/s² and 2 m/s), which is what each vehicle's cover is off by. Overlapping bodies
//! (collisions with `on_collision = "continue"`) are counted once each and the share is
//! capped at 1.
//!
//! **Open roads.** A vehicle that appears between two frames (it entered at the road's
//! start) is taken to have driven at its first-seen speed since the earlier frame, its
//! front at the road's start or upstream of it then: its front's crossings (a detector
//! at 0 included) and its rear's are counted at the times that gives. A vehicle that
//! vanished (it left at the road's end) is taken to drive on at its last-seen speed (at
//! least what takes its front to the end by the frame it vanished in): its front's
//! crossings of the last points and its rear's crossings of the points it still covered
//! are counted at the times that speed gives, in whatever period those fall. So a
//! detector at 0 counts the vehicles that entered, one at the end those that left.
//!
//! **Lanes.** On a road of several lanes side by side each detector is a loop across
//! every lane, and its rows come per period as the all-lanes row (`lane` None, the
//! numbers above over every lane) followed by one row per lane (`lane` Some(k), 0 the
//! rightmost, the same numbers over that lane's vehicles: its counts add up to the
//! all-lanes count; the all-lanes occupancy is the mean of the lanes', a lane that ended
//! upstream counting as empty). A crossing is in the lane the vehicle is in at the frame after it.
//! A vehicle that changes lanes while its body covers a detector takes its cover along:
//! from the earlier frame on it covers the point in its new lane. On a one-lane road
//! there are only the all-lanes rows, as before lanes existed.
//!
//! **Periods.** Rows are handed to the sink as each period closes: when a frame at or
//! after its end arrives. The period in progress at the run's last frame is handed out
//! too, ending at that frame, with `complete = false` (its flow is over its own,
//! shorter length); a run whose last frame closes a period exactly has none. Crossings
//! after the last frame (the extrapolated rear of a vehicle that left) are dropped.

use crate::error::{Result, StopgoError};
use crate::network::Road;
use crate::observe::outcome::RunOutcome;
use crate::observe::{Frame, Observer, RunInfo};
use crate::scenario::detectors::DetectorsSpec;
use std::collections::HashMap;

/// One detector's aggregate over one period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorRow {
    /// Index of the detector in `[detectors] positions_m` (0 for the first).
    pub detector: usize,
    /// The detector's position along the road, m.
    pub position_m: f64,
    /// Start of the period, s.
    pub period_start_s: f64,
    /// End of the period, s (the last frame's time for the run's last, partial period).
    pub period_end_s: f64,
    /// Fronts that crossed the position in the period.
    pub count: u64,
    /// `count` per hour of the period, veh/h.
    pub flow_veh_per_h: f64,
    /// Arithmetic mean of the crossing speeds, m/s (NaN when `count` is 0).
    pub time_mean_speed_mps: f64,
    /// Harmonic mean of the crossing speeds, m/s (NaN when `count` is 0).
    pub space_mean_speed_mps: f64,
    /// Share of the period the position was under a vehicle's body, in [0, 1].
    pub occupancy: f64,
    /// False for the run's last period when the run ended before its end.
    pub complete: bool,
    /// The lane this row is of (0 the rightmost), on a road of several lanes side by
    /// side; None: every lane (the only rows of a one-lane road).
    pub lane: Option<u16>,
}

/// How far inside the road (m, beyond what a frame's travel explains) a vehicle must first
/// or last be seen to have entered or left there (an on-ramp or off-ramp), not at the road's ends.
const MID_ROAD_M: f64 = 50.0;

impl DetectorRow {
    /// Column names of a detector file, in order (the fields of this row).
    pub const COLUMNS: [&'static str; 10] = [
        "detector",
        "position_m",
        "period_start_s",
        "period_end_s",
        "count",
        "flow_veh_per_h",
        "time_mean_speed_mps",
        "space_mean_speed_mps",
        "occupancy",
        "complete",
    ];

    /// The column a detector file of a road of several lanes has after
    /// [`DetectorRow::COLUMNS`]: the row's lane, empty for the all-lanes row.
    pub const LANE_COLUMN: &'static str = "lane";
}

/// Where the rows go as periods close.
pub trait DetectorSink {
    /// Told once when the run starts, before any row: whether the road has several
    /// lanes side by side, so that rows of single lanes follow (a file writes its `lane`
    /// column then).
    fn lanes(&mut self, several: bool) -> Result<()> {
        let _ = several;
        Ok(())
    }
    /// Takes one row (rows come period by period, detectors in order within a period;
    /// on several lanes each detector's all-lanes row, then its lanes' in order).
    fn row(&mut self, row: &DetectorRow) -> Result<()>;
    /// Called once after the run's last row (a file sink commits its file here).
    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
}

/// Keeps every row.
impl DetectorSink for Vec<DetectorRow> {
    fn row(&mut self, row: &DetectorRow) -> Result<()> {
        self.push(*row);
        Ok(())
    }
}

/// Discards the rows (the detectors' totals are still kept).
impl DetectorSink for () {
    fn row(&mut self, _row: &DetectorRow) -> Result<()> {
        Ok(())
    }
}

/// A sink or none (the rows discarded).
impl<S: DetectorSink> DetectorSink for Option<S> {
    fn lanes(&mut self, several: bool) -> Result<()> {
        self.as_mut().map_or(Ok(()), |s| s.lanes(several))
    }
    fn row(&mut self, row: &DetectorRow) -> Result<()> {
        self.as_mut().map_or(Ok(()), |s| s.row(row))
    }
    fn finish(&mut self) -> Result<()> {
        self.as_mut().map_or(Ok(()), |s| s.finish())
    }
}

impl<S: DetectorSink + ?Sized> DetectorSink for &mut S {
    fn lanes(&mut self, several: bool) -> Result<()> {
        (**self).lanes(several)
    }
    fn row(&mut self, row: &DetectorRow) -> Result<()> {
        (**self).row(row)
    }
    fn finish(&mut self) -> Result<()> {
        (**self).finish()
    }
}

/// A detector's totals over the whole run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorTotals {
    /// The detector's position, m.
    pub position_m: f64,
    /// Fronts that crossed it over the run.
    pub count: u64,
    /// The time observed, s (first to last frame).
    pub observed_s: f64,
}

impl DetectorTotals {
    /// Mean flow over the run, veh/h (NaN when no time was observed).
    pub fn mean_flow_veh_per_h(&self) -> f64 {
        if self.observed_s > 0.0 {
            self.count as f64 / self.observed_s * 3600.0
        } else {
            f64::NAN
        }
    }
}

/// What one crossing event is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// A front crossing, with its speed (counted).
    Front(f64),
    /// A rear crossing (the cover ends).
    Rear,
    /// A lane change of a vehicle covering the point: its cover moves from this lane to
    /// the event's lane (the all-lanes cover is unchanged).
    Moved(u8),
}

#[derive(Debug, Clone, Copy)]
struct Event {
    t_s: f64,
    detector: usize,
    kind: Kind,
    /// The vehicle's lane (0 on a one-lane road).
    lane: u8,
}

/// One detector's accumulator for the period in progress.
#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    count: u64,
    speed_sum: f64,
    inv_speed_sum: f64,
    /// Σ (end - t) over the period's front crossings, minus that over its rears.
    events_cover_s: f64,
    /// Vehicles covering the point at the period's start.
    covering_start: i64,
    /// Vehicles covering the point after the period's events so far.
    covering_now: i64,
}

/// The last frame's state of one vehicle.
#[derive(Debug, Clone, Copy)]
struct Seen {
    x_m: f64,
    v_mps: f64,
    length_m: f64,
    lane: u8,
}

/// Loop detectors as an observer: rows go to `sink` as each period closes.
///
/// ```
/// use stopgo_core::observe::detectors::{DetectorRow, LoopDetectors};
/// use stopgo_core::scenario::detectors::DetectorsSpec;
/// use stopgo_core::{Scenario, Sim};
///
/// let mut sc = Scenario::built_in("ring-human-22").unwrap();
/// sc.duration_s = 120.0;
/// let spec = DetectorsSpec { positions_m: vec![0.0, 130.0], period_s: 60.0 };
/// let mut det = LoopDetectors::new(&spec, Vec::<DetectorRow>::new()).unwrap();
/// Sim::new(&sc).unwrap().run(&mut [&mut det], &mut |_| {}).unwrap();
/// let rows = det.into_sink();
/// assert_eq!(rows.len(), 4); // two periods, two detectors
/// assert!(rows.iter().all(|r| r.complete && r.count > 0));
/// ```
pub struct LoopDetectors<S: DetectorSink> {
    positions_m: Vec<f64>,
    period_s: f64,
    sink: S,
    road: Road,
    /// Start of the first period (the first frame's time); NaN before it.
    t_first_s: f64,
    /// Index of the period in progress.
    period: u64,
    t_prev_s: f64,
    prev_ids: Vec<u32>,
    /// Whether `prev_ids` are distinct (None: not known yet).
    prev_distinct: Option<bool>,
    /// The last frame's vehicles (positions, speeds, lengths).
    prev_x: Vec<f64>,
    prev_v: Vec<f64>,
    prev_len: Vec<f64>,
    prev_lane: Vec<u8>,
    by_id: HashMap<u32, usize>,
    /// One accumulator per detector and slot: slot 0 every lane, slot `1 + k` lane `k`
    /// (only slot 0 on a one-lane road); detector `d`'s slot `s` at `d * slots + s`.
    acc: Vec<Acc>,
    /// Accumulators per detector: 1, or 1 + the road's lanes side by side.
    slots: usize,
    /// Events not yet in a closed period, in no order.
    pending: Vec<Event>,
    totals: Vec<DetectorTotals>,
    finished: bool,
}

impl<S: DetectorSink> LoopDetectors<S> {
    /// Detectors at `spec.positions_m`, aggregated over `spec.period_s`, rows to `sink`.
    /// The positions are checked against the road when the run starts.
    pub fn new(spec: &DetectorsSpec, sink: S) -> Result<Self> {
        if !(spec.period_s.is_finite() && spec.period_s > 0.0) {
            return Err(StopgoError::Invalid(format!(
                "detectors.period_s: must be a positive number of seconds, got {}",
                crate::error::show_number(spec.period_s)
            )));
        }
        let n = spec.positions_m.len();
        Ok(Self {
            positions_m: spec.positions_m.clone(),
            period_s: spec.period_s,
            sink,
            road: Road::default(),
            t_first_s: f64::NAN,
            period: 0,
            t_prev_s: f64::NAN,
            prev_ids: Vec::new(),
            prev_distinct: None,
            prev_x: Vec::new(),
            prev_v: Vec::new(),
            prev_len: Vec::new(),
            prev_lane: Vec::new(),
            by_id: HashMap::new(),
            acc: vec![Acc::default(); n],
            slots: 1,
            pending: Vec::new(),
            totals: spec
                .positions_m
                .iter()
                .map(|&p| DetectorTotals {
                    position_m: p,
                    count: 0,
                    observed_s: 0.0,
                })
                .collect(),
            finished: false,
        })
    }

    /// The sink.
    pub fn sink(&self) -> &S {
        &self.sink
    }

    /// The sink, taken out (after the run: a `Vec<DetectorRow>` holds every row).
    pub fn into_sink(self) -> S {
        self.sink
    }

    /// Each detector's totals so far, in the order of the positions.
    pub fn totals(&self) -> &[DetectorTotals] {
        &self.totals
    }

    fn period_start(&self, k: u64) -> f64 {
        self.t_first_s + k as f64 * self.period_s
    }

    /// The points `p + kL` in `(lo, hi]` (on an open road `p` alone).
    fn points(road: Road, p: f64, lo: f64, hi: f64, mut each: impl FnMut(f64)) {
        if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
            return;
        }
        match road {
            Road::Open { .. } => {
                if lo < p && p <= hi {
                    each(p);
                }
            }
            Road::Ring { length_m: l, .. } => {
                let mut k = ((lo - p) / l).floor() + 1.0;
                // Guard the float: the first point above lo.
                while p + (k - 1.0) * l > lo {
                    k -= 1.0;
                }
                while p + k * l <= lo {
                    k += 1.0;
                }
                let mut q = p + k * l;
                // A vehicle moves less than a lap between frames; a few laps at most.
                let mut guard = 0;
                while q <= hi && guard < 64 {
                    each(q);
                    k += 1.0;
                    q = p + k * l;
                    guard += 1;
                }
            }
        }
    }

    /// Whether a body from `rear` (excluded) to `front` (included) covers detector `d`.
    fn covers(&self, d: usize, rear: f64, front: f64) -> bool {
        let p = self.positions_m[d];
        match self.road {
            Road::Open { .. } => rear < p && p <= front,
            Road::Ring { length_m: l, .. } => {
                let ahead = (front - p).rem_euclid(l);
                ahead < front - rear
            }
        }
    }

    /// The events of one vehicle moving from `a` at `t0` to `b` at `t1` (linear in time
    /// between them, speeds interpolated).
    #[inline(always)]
    fn crossings(&mut self, t0: f64, t1: f64, a: Seen, b: Seen) {
        if let Road::Open { .. } = self.road {
            // No point between the rear at the start and the front at the end: no
            // crossing (what follows would find none; most vehicles of a frame).
            let lo = a.x_m.min(a.x_m - a.length_m);
            let hi = b.x_m.max(b.x_m - b.length_m);
            if !self.positions_m.iter().any(|&p| lo < p && p <= hi) {
                return;
            }
        }
        self.crossings_found(t0, t1, a, b);
    }

    /// Vehicle `k` of the last frame.
    fn prev_at(&self, k: usize) -> Seen {
        Seen {
            x_m: self.prev_x[k],
            v_mps: self.prev_v[k],
            length_m: self.prev_len[k],
            lane: self.prev_lane[k],
        }
    }

    /// Where a vehicle first seen at `b` was a frame interval `dt` before: it entered at
    /// its first-seen speed since then, its front at the road's start or before it (or,
    /// first seen well inside the road, where it was at that speed).
    fn entered_from(&self, b: Seen, dt: f64) -> Seen {
        let back = b.x_m - b.v_mps.max(0.0) * dt;
        // Its rear then well inside the road: it entered there (an on-ramp of a road of
        // several lanes), not at the start; it crosses nothing behind where it was.
        if back - b.length_m > MID_ROAD_M {
            return Seen { x_m: back, ..b };
        }
        Seen {
            x_m: back.min(-1e-6),
            ..b
        }
    }

    /// The events of a vehicle last seen at `a` (at `t0`) and gone by `t1`: it left, on
    /// at its last speed, its front at the end by `t1` at least.
    fn left(&mut self, t0: f64, t1: f64, a: Seen) {
        let end = self.road.length_m();
        // Too far from the end to have reached it by `t1`: it left there (an off-ramp of a
        // road of several lanes), going on at its speed until `t1` at most.
        if end - a.x_m > 2.0 * a.v_mps.max(0.0) * (t1 - t0) + MID_ROAD_M {
            let b = Seen {
                x_m: a.x_m + a.v_mps.max(0.0) * (t1 - t0),
                ..a
            };
            self.crossings(t0, t1, a, b);
            return;
        }
        let v = a.v_mps.max((end - a.x_m) / (t1 - t0)).max(1e-3);
        let reach = a.x_m + v * (t1 - t0) + a.length_m.max(0.0) + 1.0;
        let t_reach = t0 + (reach - a.x_m) / v;
        let b = Seen {
            x_m: reach,
            v_mps: v,
            ..a
        };
        let a = Seen { v_mps: v, ..a };
        self.crossings(t0, t_reach, a, b);
    }

    /// [`LoopDetectors::crossings`] past the test for a point in reach.
    #[inline(never)]
    fn crossings_found(&mut self, t0: f64, t1: f64, a: Seen, b: Seen) {
        let dt = t1 - t0;
        let dx = b.x_m - a.x_m;
        if !(dt > 0.0 && dx > 0.0) {
            return;
        }
        let mean_v = dx / dt;
        let road = self.road;
        let (ra, rb) = (a.x_m - a.length_m, b.x_m - b.length_m);
        let lane = b.lane;
        if a.lane != lane && self.slots > 1 {
            // A lane change: what the vehicle covered at t0 it covers in its new lane.
            for d in 0..self.positions_m.len() {
                if self.covers(d, ra, a.x_m) {
                    self.pending.push(Event {
                        t_s: t0,
                        detector: d,
                        kind: Kind::Moved(a.lane),
                        lane,
                    });
                }
            }
        }
        for (d, &p) in self.positions_m.iter().enumerate() {
            let pending = &mut self.pending;
            Self::points(road, p, a.x_m, b.x_m, |q| {
                let s = (q - a.x_m) / dx;
                let v = a.v_mps + (b.v_mps - a.v_mps) * s;
                let v = if v > 0.0 { v } else { mean_v };
                pending.push(Event {
                    t_s: t0 + s * dt,
                    detector: d,
                    kind: Kind::Front(v),
                    lane,
                });
            });
            if rb > ra {
                Self::points(road, p, ra, rb, |q| {
                    let s = (q - ra) / (rb - ra);
                    pending.push(Event {
                        t_s: t0 + s * dt,
                        detector: d,
                        kind: Kind::Rear,
                        lane,
                    });
                });
            }
        }
    }

    /// Closes every period that ends at or before `t`, handing its rows to the sink.
    fn close_until(&mut self, t: f64) -> Result<()> {
        let tol = 1e-9 * self.period_s.max(1.0);
        while self.period_start(self.period + 1) <= t + tol {
            let (a, b) = (
                self.period_start(self.period),
                self.period_start(self.period + 1),
            );
            self.emit(a, b, true)?;
            self.period += 1;
        }
        Ok(())
    }

    /// Applies the pending events before `b` to the period `[a, b)` and hands out its rows.
    fn emit(&mut self, a: f64, b: f64, complete: bool) -> Result<()> {
        let mut k = 0;
        while k < self.pending.len() {
            let e = self.pending[k];
            if e.t_s < b || !complete {
                self.pending.swap_remove(k);
                if e.t_s > b {
                    continue; // after the last frame: dropped
                }
                let t = e.t_s.max(a);
                let base = e.detector * self.slots;
                let lane_slot = (self.slots > 1).then(|| base + 1 + e.lane as usize);
                match e.kind {
                    Kind::Moved(from) => {
                        if let Some(to) = lane_slot {
                            let from = base + 1 + from as usize;
                            self.acc[from].events_cover_s -= b - t;
                            self.acc[from].covering_now -= 1;
                            self.acc[to].events_cover_s += b - t;
                            self.acc[to].covering_now += 1;
                        }
                    }
                    kind => {
                        for slot in std::iter::once(base).chain(lane_slot) {
                            let acc = &mut self.acc[slot];
                            match kind {
                                Kind::Front(v) => {
                                    acc.count += 1;
                                    acc.speed_sum += v;
                                    acc.inv_speed_sum += 1.0 / v;
                                    acc.events_cover_s += b - t;
                                    acc.covering_now += 1;
                                }
                                _ => {
                                    acc.events_cover_s -= b - t;
                                    acc.covering_now -= 1;
                                }
                            }
                        }
                    }
                }
            } else {
                k += 1;
            }
        }
        let len = b - a;
        for d in 0..self.positions_m.len() {
            for slot in 0..self.slots {
                let k = d * self.slots + slot;
                let lanes_over = if slot == 0 && self.slots > 1 {
                    (self.slots - 1) as f64
                } else {
                    1.0
                };
                let acc = self.acc[k];
                let cover_s = acc.covering_start.max(0) as f64 * len + acc.events_cover_s;
                let n = acc.count as f64;
                let row = DetectorRow {
                    detector: d,
                    position_m: self.positions_m[d],
                    period_start_s: a,
                    period_end_s: b,
                    count: acc.count,
                    flow_veh_per_h: if len > 0.0 { n / len * 3600.0 } else { 0.0 },
                    time_mean_speed_mps: if acc.count > 0 {
                        acc.speed_sum / n
                    } else {
                        f64::NAN
                    },
                    space_mean_speed_mps: if acc.count > 0 {
                        n / acc.inv_speed_sum
                    } else {
                        f64::NAN
                    },
                    // Every lane's row: the mean over the road's lanes (`covered`
                    // counts a vehicle in each lane it covers the point in).
                    occupancy: if len > 0.0 {
                        (cover_s / (len * lanes_over)).clamp(0.0, 1.0)
                    } else {
                        0.0
                    },
                    complete,
                    lane: slot.checked_sub(1).map(|l| l as u16),
                };
                if slot == 0 {
                    self.totals[d].count += acc.count;
                    self.totals[d].observed_s += len;
                }
                self.sink.row(&row)?;
                // The next period starts with the cover this one ended with.
                let covering = acc.covering_now.max(0);
                self.acc[k] = Acc {
                    covering_start: covering,
                    covering_now: covering,
                    ..Acc::default()
                };
            }
        }
        Ok(())
    }
}

impl<S: DetectorSink> Observer for LoopDetectors<S> {
    fn start(&mut self, info: &RunInfo) -> Result<()> {
        let spec = DetectorsSpec {
            positions_m: self.positions_m.clone(),
            period_s: self.period_s,
        };
        spec.validate(info.road.length_m(), info.road.is_ring(), 0.0)
            .map_err(|(f, m)| StopgoError::Invalid(format!("{f}: {m}")))?;
        self.road = info.road;
        let lanes = info.road.lanes().max(1) as usize;
        self.slots = if lanes > 1 { 1 + lanes } else { 1 };
        self.acc = vec![Acc::default(); self.positions_m.len() * self.slots];
        self.sink.lanes(lanes > 1)
    }

    fn observe(&mut self, f: &Frame) -> Result<()> {
        let t1 = f.t_s;
        // Whether this frame's ids are distinct, for the next (None: not known).
        let mut next_distinct = None;
        if self.t_first_s.is_nan() {
            self.t_first_s = t1;
            // What covers each point at the first frame covers it from the start.
            for i in 0..f.len() {
                let (x, l) = (f.distance_m[i], f.lengths_m[i]);
                for d in 0..self.positions_m.len() {
                    if self.covers(d, x - l, x) {
                        let base = d * self.slots;
                        let lane_slot = (self.slots > 1).then(|| base + 1 + f.lane_of(i) as usize);
                        for slot in std::iter::once(base).chain(lane_slot) {
                            self.acc[slot].covering_start += 1;
                            self.acc[slot].covering_now += 1;
                        }
                    }
                }
            }
        } else {
            let t0 = self.t_prev_s;
            let now = |i: usize| Seen {
                x_m: f.distance_m[i],
                v_mps: f.speed_mps[i],
                length_m: f.lengths_m[i],
                lane: f.lane_of(i),
            };
            // The vehicles entered at the start, the rest matched by position (an open
            // road's frames, [`crate::observe::entered_at_start`]), or None: by id.
            let shift = if f.ids == self.prev_ids.as_slice() {
                Some(0)
            } else {
                let s = crate::observe::entered_at_start(
                    &self.prev_ids,
                    f.ids,
                    &mut self.prev_distinct,
                );
                next_distinct = s.map(|_| true);
                if s.is_none() {
                    self.by_id.clear();
                    for (k, id) in self.prev_ids.iter().enumerate() {
                        self.by_id.insert(*id, k);
                    }
                }
                s
            };
            let n_prev = self.prev_x.len();
            if let (Some(entered), Road::Open { .. }) = (shift, self.road) {
                // The same order as below: the entered, the others, those that left.
                let kept = f.len() - entered;
                for i in 0..entered {
                    let b = now(i);
                    self.crossings(t0, t1, self.entered_from(b, t1 - t0), b);
                }
                for j in 0..kept {
                    // The test for a point in reach first, on the columns.
                    let i = j + entered;
                    let (ax, al) = (self.prev_x[j], self.prev_len[j]);
                    let (bx, bl) = (f.distance_m[i], f.lengths_m[i]);
                    let (lo, hi) = (ax.min(ax - al), bx.max(bx - bl));
                    if self.positions_m.iter().any(|&p| lo < p && p <= hi) {
                        self.crossings_found(t0, t1, self.prev_at(j), now(i));
                    }
                }
                for k in kept..n_prev {
                    self.left(t0, t1, self.prev_at(k));
                }
            } else if shift == Some(0) && f.len() == n_prev {
                for i in 0..f.len() {
                    self.crossings(t0, t1, self.prev_at(i), now(i));
                }
            } else {
                let mut matched = vec![false; n_prev];
                for i in 0..f.len() {
                    let b = now(i);
                    let k = match shift {
                        Some(entered) => i.checked_sub(entered),
                        None => self.by_id.get(&f.ids[i]).copied(),
                    };
                    match k {
                        Some(k) => {
                            matched[k] = true;
                            self.crossings(t0, t1, self.prev_at(k), b);
                        }
                        None => self.crossings(t0, t1, self.entered_from(b, t1 - t0), b),
                    }
                }
                for (k, seen) in matched.iter().enumerate() {
                    if !*seen {
                        self.left(t0, t1, self.prev_at(k));
                    }
                }
            }
            self.close_until(t1)?;
        }
        self.t_prev_s = t1;
        if self.prev_ids.as_slice() != f.ids {
            self.prev_distinct = next_distinct;
            self.prev_ids.clear();
            self.prev_ids.extend_from_slice(f.ids);
        }
        for (col, now) in [
            (&mut self.prev_x, f.distance_m),
            (&mut self.prev_v, f.speed_mps),
            (&mut self.prev_len, f.lengths_m),
        ] {
            col.clear();
            col.extend_from_slice(&now[..f.len()]);
        }
        self.prev_lane.clear();
        match &f.lanes {
            Some(l) => self.prev_lane.extend_from_slice(&l.lane[..f.len()]),
            None => self.prev_lane.resize(f.len(), 0),
        }
        if f.last {
            let a = self.period_start(self.period);
            let tol = 1e-9 * self.period_s.max(1.0);
            if t1 > a + tol {
                self.emit(a, t1, false)?;
                self.period += 1;
            }
            self.pending.clear();
        }
        Ok(())
    }

    fn finish(&mut self, _outcome: &RunOutcome) -> Result<()> {
        if !self.finished {
            self.finished = true;
            self.sink.finish()?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Scenario, Sim};

    /// The rows of `name` run for `secs` s with detectors at `positions_m`.
    fn rows_of(name: &str, secs: f64, positions_m: Vec<f64>, period_s: f64) -> Vec<DetectorRow> {
        let mut sc = Scenario::built_in(name).unwrap();
        sc.duration_s = secs;
        let spec = DetectorsSpec {
            positions_m,
            period_s,
        };
        let mut det = LoopDetectors::new(&spec, Vec::<DetectorRow>::new()).unwrap();
        Sim::new(&sc)
            .unwrap()
            .run(&mut [&mut det], &mut |_| {})
            .unwrap();
        det.into_sink()
    }

    #[test]
    fn several_lanes_give_each_lane_its_rows_after_the_all_lanes_row() {
        let lanes = 3;
        let rows = rows_of("lane-drop", 600.0, vec![1000.0, 7500.0, 8500.0], 120.0);
        assert_eq!(rows.len(), 5 * 3 * (1 + lanes));
        let mut drop_reached = false;
        for block in rows.chunks(1 + lanes) {
            let (all, each) = (block[0], &block[1..]);
            assert_eq!(all.lane, None);
            for (k, r) in each.iter().enumerate() {
                assert_eq!(r.lane, Some(k as u16));
                assert_eq!(
                    (r.detector, r.period_start_s),
                    (all.detector, all.period_start_s)
                );
                assert!((0.0..=1.0).contains(&r.occupancy));
            }
            // The lanes' counts and covers add up to every lane's.
            assert_eq!(each.iter().map(|r| r.count).sum::<u64>(), all.count);
            let mean_occ = each.iter().map(|r| r.occupancy).sum::<f64>() / lanes as f64;
            assert!((mean_occ - all.occupancy).abs() < 1e-9, "{all:?}");
            drop_reached |= all.position_m == 7500.0 && all.count > 0;
        }
        assert!(drop_reached);
        // Past the drop at 8 km the left lane (2) has nobody.
        assert!(rows
            .iter()
            .filter(|r| r.position_m == 8500.0 && r.lane == Some(2))
            .all(|r| r.count == 0 && r.occupancy == 0.0));
        // Upstream, every lane carries traffic.
        assert!((0..3).all(|k| rows
            .iter()
            .any(|r| r.position_m == 1000.0 && r.lane == Some(k) && r.count > 0)));
    }

    #[test]
    fn a_one_lane_road_has_only_the_all_lanes_rows() {
        let rows = rows_of("ring-human-22", 120.0, vec![0.0, 130.0], 60.0);
        assert_eq!(rows.len(), 4);
        assert!(rows.iter().all(|r| r.lane.is_none()));
    }
}
