//! Online metrics: the paper's interval table, computed while a run goes.
//!
//! [`OnlineMetrics`] is an [`Observer`] that gives, after the run, what the
//! batch path ([`crate::study::analyze_run`] on a recorded trajectory, and
//! [`Summary::of`] on its panel) gives for the same run, without keeping the
//! run: its memory is a few values per vehicle, a few per interval, and the
//! braking keys described below.
//!
//! How each batch quantity is reproduced:
//!
//! - Times are rounded to the microsecond as [`crate::panel::Panel`] aligns
//!   them, and each frame's sums use the panel's forward-difference `dt`: a
//!   frame is processed when the next one arrives (the last one when the run
//!   finishes, with the previous `dt`), so one frame of per-vehicle values is
//!   kept.
//! - Vehicles are summed in the panel's order (first appearance).
//! - The instantaneous statistics are computed per frame as
//!   [`crate::metrics::instantaneous_stats`] does; the interval's velocity
//!   variance merges each frame's mean and sum of squares (Chan et al.), so it
//!   stays accurate when the spread is small.
//! - Intervals are chosen as [`crate::study::run_interval_starts`] chooses
//!   them. The detected onset opens "Waves start" at the frame that detects it.
//!   Because a frame is processed one frame late, every start at or before it
//!   is known to lie before the data's end; the last frame is placed once the
//!   end is known, so intervals that start at or after the end are dropped as
//!   the batch path drops them.
//! - The braking threshold tau is the mean over vehicles of the sample std of
//!   acceleration in its interval (Welford per vehicle, for the waves interval,
//!   the onset range and the whole record until one of them is known to be
//!   tau's).
//! - Braking events: each vehicle's deceleration in the open interval goes
//!   through a [`PeakTracker`], which finalises every peak's key
//!   min(height, prominence) as soon as it is known. A peak counts when its key
//!   exceeds tau ([`crate::metrics::count_peaks`] with height and prominence
//!   tau). While tau is unknown, keys above 0 are kept (tau >= 0, so others can
//!   never count), per interval and vehicle with that vehicle's distance, and
//!   counted when tau is known; afterwards peaks are counted at once.

use crate::engine::RunOutcome;
use crate::error::{Result, StopgoError};
use crate::metrics::{is_waves_label, Analysis, AnalyzeOptions, FuelAveraging, IntervalMetrics};
use crate::observer::{Frame, Observer, RunInfo};
use crate::scenario::Scenario;
use crate::study::Summary;
use crate::trajectory::Role;
use std::collections::HashMap;

/// Tolerance of interval bounds, as in [`crate::panel::Panel::range`].
const BOUND_EPS_S: f64 = 1e-9;
/// Padding of the data's end for the last interval, as in [`crate::metrics::analyze`].
const END_PAD_S: f64 = 1e-6;

/// A peak whose right side is still open.
#[derive(Debug, Clone, Copy)]
struct OpenPeak {
    /// Height.
    h: f64,
    /// Lowest point between it and the nearest higher sample on the left (or the start).
    left: f64,
    /// Lowest sample after it up to the next open peak (or now).
    seg: f64,
}

/// Online peak and prominence tracker over one signal, sample by sample.
///
/// Finds the peaks [`crate::metrics::count_peaks`] finds (local maxima, the
/// middle of a flat top once, never the first or last sample) and hands out
/// each peak's key `min(height, prominence)` as soon as it is fixed: when a
/// higher sample arrives on the right, when the right side has gone as low as
/// the left base (the prominence cannot change any more), or at
/// [`PeakTracker::finish`]. `count_peaks(x, tau, tau)` is the number of keys
/// `> tau`.
///
/// `floor` (given with each sample) says which peaks matter: a peak whose key
/// cannot exceed it is not kept (its key is not handed out), and the left
/// stack forgets what only such peaks would need. Raising the floor over time
/// is allowed; keys above the floor at every sample of the peak's life are
/// exact. Use 0 while the threshold is unknown (a key is never above a
/// threshold >= 0 unless it is above 0), then the threshold.
///
/// Memory: two stacks, reset by [`PeakTracker::finish`]. The left stack holds
/// samples with strictly decreasing values above the floor and strictly rising
/// minima between them; the open peaks have non-increasing heights and rising
/// left bases, each with its right side above its left base. Both only grow
/// with nested swings (each swing inside the previous one's range, like a
/// damped oscillation); one swing that leaves the range pops them.
#[derive(Debug, Clone, Default)]
pub struct PeakTracker {
    /// (value, lowest sample since the entry below), values strictly decreasing.
    left: Vec<(f64, f64)>,
    /// Peaks whose right side is open.
    open: Vec<OpenPeak>,
    /// Previous finite sample.
    prev: Option<f64>,
    /// A flat top that began with a rise: (height, left base).
    plateau: Option<(f64, f64)>,
}

impl PeakTracker {
    /// An empty tracker.
    pub fn new() -> Self {
        Self::default()
    }

    /// Number of values held now (both stacks), for memory checks.
    pub fn held(&self) -> usize {
        self.left.len() + self.open.len()
    }

    /// Adds one sample; `key` gets the keys of the peaks fixed by it.
    /// Non-finite samples are skipped, as `count_peaks` skips them.
    pub fn push(&mut self, x: f64, floor: f64, key: &mut impl FnMut(f64)) {
        if !x.is_finite() {
            return;
        }
        let Some(prev) = self.prev else {
            self.prev = Some(x);
            self.push_left(x, floor);
            return;
        };
        let mut rises = false;
        match self.plateau {
            Some((h, _)) if x == h => {}
            Some((h, left)) if x < h => {
                self.plateau = None;
                if h.min(h - left) > floor {
                    self.open.push(OpenPeak {
                        h,
                        left,
                        seg: f64::INFINITY,
                    });
                }
            }
            Some(_) => {
                self.plateau = None;
                rises = true;
            }
            None => rises = x > prev,
        }
        // Peaks lower than x: their right side ends here.
        let mut below = f64::INFINITY;
        while let Some(p) = self.open.last().copied() {
            if p.h >= x {
                break;
            }
            self.open.pop();
            below = below.min(p.seg);
            key(p.h.min(p.h - p.left.max(below)));
            below = below.min(p.h);
        }
        // Peaks whose right side has reached their left base: fixed.
        while let Some(p) = self.open.last().copied() {
            if p.left < x {
                break;
            }
            self.open.pop();
            key(p.h.min(p.h - p.left));
            below = below.min(p.seg).min(p.h);
        }
        if let Some(p) = self.open.last_mut() {
            p.seg = p.seg.min(below).min(x);
        }
        let base = self.push_left(x, floor);
        if rises {
            self.plateau = Some((x, base));
        }
        self.prev = Some(x);
    }

    /// Ends the signal: hands out the keys of the open peaks and resets.
    pub fn finish(&mut self, key: &mut impl FnMut(f64)) {
        let mut below = f64::INFINITY;
        while let Some(p) = self.open.pop() {
            below = below.min(p.seg);
            key(p.h.min(p.h - p.left.max(below)));
            below = below.min(p.h);
        }
        self.left.clear();
        self.prev = None;
        self.plateau = None;
    }

    /// Pushes `x` on the left stack; returns the lowest sample since the last
    /// sample above `x` (x included): the left base of a peak starting here.
    fn push_left(&mut self, x: f64, floor: f64) -> f64 {
        // A value at or below the floor never stops a walk that matters.
        let v = x.max(floor);
        let mut lo = x;
        while let Some(&(u, l)) = self.left.last() {
            if u > v {
                break;
            }
            lo = lo.min(l);
            self.left.pop();
        }
        // An entry whose segment is no lower than everything after it changes
        // no left base: a walk past it finds the same minimum.
        while let Some(&(_, l)) = self.left.last() {
            if l < lo {
                break;
            }
            self.left.pop();
        }
        self.left.push((v, lo));
        lo
    }
}

/// Running mean and sum of squared deviations (Welford).
#[derive(Debug, Clone, Copy, Default)]
struct Welford {
    n: usize,
    mean: f64,
    m2: f64,
}

impl Welford {
    fn push(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }
    fn std(&self) -> Option<f64> {
        (self.n >= 2).then(|| (self.m2.max(0.0) / (self.n - 1) as f64).sqrt())
    }
}

/// Sums of one interval.
#[derive(Debug, Clone, Default)]
struct IntervalSums {
    /// Frames in the interval (the batch path's time indices).
    frames: usize,
    /// Frames from its start to the next start, ignoring `end_s` (which only
    /// bounds the last interval): what decides whether a middle interval is empty.
    raw_frames: usize,
    /// Finite velocity samples, their sum, and their mean and squared deviations.
    n: usize,
    sum_v: f64,
    mean_v: f64,
    m2_v: f64,
    fuel_l: f64,
    fuel_dist_m: f64,
    fuel_samples: usize,
    fuel_sum_c: f64,
    /// Sum over vehicles of peaks / km, where tau was known when the interval closed.
    braking: f64,
    /// Vehicles with a positive distance.
    braking_vehicles: usize,
    /// While tau was unknown at the close: per vehicle with kept keys, (distance m, key count) ...
    deferred: Vec<(f64, u32)>,
    /// ... and the keys, vehicle after vehicle.
    deferred_keys: Vec<f64>,
}

impl IntervalSums {
    fn merge_frame(&mut self, k: usize, sum: f64, mean: f64, ss: f64) {
        if k == 0 {
            return;
        }
        self.sum_v += sum;
        if self.n == 0 {
            self.n = k;
            self.mean_v = mean;
            self.m2_v = ss;
            return;
        }
        let (na, nb) = (self.n as f64, k as f64);
        let n = na + nb;
        let d = mean - self.mean_v;
        self.mean_v += d * (nb / n);
        self.m2_v += ss + d * d * (na * nb / n);
        self.n += k;
    }

    /// Sum over vehicles (in order) of peaks above `tau` per km.
    fn braking_sum(&self, tau: f64) -> f64 {
        let mut sum = self.braking;
        let mut at = 0;
        for &(dist, len) in &self.deferred {
            let keys = &self.deferred_keys[at..at + len as usize];
            at += len as usize;
            let c = keys.iter().filter(|&&k| k > tau).count();
            sum += c as f64 / (dist / 1000.0);
        }
        sum
    }

    /// Braking events per vehicle-km with threshold `tau`.
    fn braking(&self, tau: f64) -> f64 {
        if self.braking_vehicles > 0 {
            self.braking_sum(tau) / self.braking_vehicles as f64
        } else {
            f64::NAN
        }
    }
}

/// A labelled interval start and its sums.
#[derive(Debug, Clone)]
struct Slot {
    id: usize,
    label: String,
    start_s: f64,
    waves: bool,
    sums: IntervalSums,
}

/// Where tau comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
enum TauSource {
    /// The waves-labelled interval with this slot id.
    Waves(usize),
    /// From the onset to the next start.
    Onset,
    /// The whole record.
    Whole,
}

/// One vehicle's state.
#[derive(Debug, Clone, Default)]
struct Vehicle {
    av: bool,
    /// Distance in the open interval, m.
    dist_m: f64,
    peaks: PeakTracker,
    /// Peaks above tau in the open interval (tau known).
    count: usize,
    /// Keys above 0 in the open interval (tau unknown).
    keys: Vec<f64>,
    /// Acceleration statistics for tau: whole record, onset range, waves interval.
    whole: Welford,
    onset: Welford,
    waves: Welford,
}

/// Hands a fixed peak key to the vehicle's count or kept keys.
fn take_key(count: &mut usize, keys: &mut Vec<f64>, tau: Option<f64>, k: f64) {
    match tau {
        Some(tau) => {
            if k > tau {
                *count += 1;
            }
        }
        None => {
            if k > 0.0 {
                keys.push(k);
            }
        }
    }
}

/// A frame in the panel's vehicle order (NaN for a vehicle not in it).
#[derive(Debug, Clone, Default)]
struct Columns {
    t_s: f64,
    v: Vec<f64>,
    a: Vec<f64>,
    fuel: Vec<f64>,
}

impl Columns {
    fn reset(&mut self, n: usize) {
        for c in [&mut self.v, &mut self.a, &mut self.fuel] {
            c.clear();
            c.resize(n, f64::NAN);
        }
    }
}

/// The paper's metrics of a run, computed frame by frame (see the module docs).
///
/// ```
/// use stopgo_core::metrics::AnalyzeOptions;
/// use stopgo_core::online::OnlineMetrics;
/// use stopgo_core::{Scenario, Sim};
///
/// let mut sc = Scenario::built_in("ring-human-22").unwrap();
/// sc.duration_s = 20.0;
/// let mut online = OnlineMetrics::new(&sc, &AnalyzeOptions::default());
/// Sim::new(&sc).unwrap().run(&mut [&mut online], &mut |_| {}).unwrap();
/// let analysis = online.analysis().unwrap();
/// assert_eq!(analysis.intervals[0].label, "Exp. start");
/// assert_eq!(online.summary().vehicles, 22);
/// ```
#[derive(Debug, Clone)]
pub struct OnlineMetrics {
    name: String,
    ring_length_m: f64,
    threshold_mps: f64,
    end_s: Option<f64>,
    fuel: FuelAveraging,
    keep_series: bool,
    /// The scenario gives its own intervals (no onset interval then).
    own_intervals: bool,
    /// Start of the first labelled event (the onset interval must come before it).
    first_event_s: f64,
    slots: Vec<Slot>,
    next_slot_id: usize,
    vehicles: Vec<Vehicle>,
    index: HashMap<u32, usize>,
    /// Panel index of each position of the last frame's ids.
    order: Vec<usize>,
    order_ids: Vec<u32>,
    /// The frame waiting for the next one (its dt), and the incoming one.
    pending: Option<Columns>,
    spare: Columns,
    frames: u64,
    last_key: Option<i64>,
    first_t_s: f64,
    last_t_s: f64,
    last_dt_s: f64,
    inst_mean: Vec<f64>,
    inst_std: Vec<f64>,
    speed_n: usize,
    speed_sum: f64,
    max_std: f64,
    onset_s: Option<f64>,
    /// The onset range is still taking frames.
    onset_open: bool,
    onset_closed: bool,
    /// Slot id of the interval the frames go to now.
    open: Option<usize>,
    /// The waves-labelled interval whose accelerations were gathered, and whether it ended.
    waves_slot: Option<usize>,
    waves_closed: bool,
    tau: Option<(f64, TauSource)>,
    failure: Option<StopgoError>,
    finished: bool,
}

impl OnlineMetrics {
    /// Metrics of a run of `sc` with `opts`, as [`crate::study::analyze_run`] gives them.
    ///
    /// `opts.end_s`, if given, ends the last interval and the tau ranges there, as
    /// in [`crate::metrics::analyze`]. The instantaneous series are not kept
    /// (see [`OnlineMetrics::keep_instantaneous`]).
    pub fn new(sc: &Scenario, opts: &AnalyzeOptions) -> Self {
        let own_intervals = !sc.intervals.is_empty();
        let mut starts: Vec<(String, f64)> = Vec::new();
        let mut first_event_s = f64::INFINITY;
        if own_intervals {
            starts.extend(sc.intervals.iter().map(|i| (i.label.clone(), i.start_s)));
        } else {
            let labelled = sc.interval_starts();
            first_event_s = labelled.first().map(|i| i.start_s).unwrap_or(f64::INFINITY);
            starts.push(("Exp. start".into(), 0.0));
            starts.extend(labelled.into_iter().map(|i| (i.label, i.start_s)));
        }
        let slots: Vec<Slot> = starts
            .into_iter()
            .enumerate()
            .map(|(id, (label, start_s))| Slot {
                id,
                waves: is_waves_label(&label),
                label,
                start_s,
                sums: IntervalSums::default(),
            })
            .collect();
        Self {
            name: sc.name.clone(),
            ring_length_m: sc.road.length_m(),
            threshold_mps: opts.wave_threshold_mps,
            end_s: opts.end_s,
            fuel: opts.fuel,
            keep_series: false,
            own_intervals,
            first_event_s,
            next_slot_id: slots.len(),
            slots,
            vehicles: Vec::new(),
            index: HashMap::new(),
            order: Vec::new(),
            order_ids: Vec::new(),
            pending: None,
            spare: Columns::default(),
            frames: 0,
            last_key: None,
            first_t_s: 0.0,
            last_t_s: 0.0,
            last_dt_s: 0.0,
            inst_mean: Vec::new(),
            inst_std: Vec::new(),
            speed_n: 0,
            speed_sum: 0.0,
            max_std: 0.0,
            onset_s: None,
            onset_open: false,
            onset_closed: false,
            open: None,
            waves_slot: None,
            waves_closed: false,
            tau: None,
            failure: None,
            finished: false,
        }
    }

    /// Whether to keep the instantaneous mean and std per frame (`inst_mean_mps`,
    /// `inst_std_mps` of the analysis): two values per frame. Off by default,
    /// leaving them empty.
    pub fn keep_instantaneous(mut self, on: bool) -> Self {
        self.keep_series = on;
        self
    }

    /// Frames seen so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Number of values held beyond the fixed per-vehicle and per-interval state:
    /// the peak trackers' stacks and the braking keys kept until tau is known
    /// (the instantaneous series, if kept, not counted).
    pub fn held_values(&self) -> usize {
        self.vehicles
            .iter()
            .map(|v| v.peaks.held() + v.keys.len())
            .sum::<usize>()
            + self
                .slots
                .iter()
                .map(|s| s.sums.deferred_keys.len() + 2 * s.sums.deferred.len())
                .sum::<usize>()
    }

    /// The analysis, as [`crate::study::analyze_run`] gives it for the run's
    /// trajectory (with the instantaneous series only if kept). Before the run
    /// has finished, the analysis of the frames so far.
    ///
    /// Errs where the batch path errs (no frames, fewer than 2 vehicles,
    /// intervals out of order, an interval without samples), with the same
    /// message, and where it could not be followed exactly: a non-finite speed
    /// or acceleration (the batch path derives those from the neighbours) or
    /// frames that do not come after each other to the microsecond.
    pub fn analysis(&self) -> Result<Analysis> {
        if self.finished {
            self.build_analysis()
        } else {
            let mut done = self.clone();
            done.finalize();
            done.build_analysis()
        }
    }

    /// The summary, as [`Summary::of`] gives it for the run's panel. Before the
    /// run has finished, the summary of the frames so far.
    pub fn summary(&self) -> Summary {
        if self.finished {
            self.build_summary()
        } else {
            let mut done = self.clone();
            done.finalize();
            done.build_summary()
        }
    }

    fn fail(&mut self, message: String) {
        if self.failure.is_none() {
            self.failure = Some(StopgoError::Invalid(format!(
                "{}: online metrics: {message}",
                self.name
            )));
        }
    }

    fn slot_pos(&self, id: usize) -> Option<usize> {
        self.slots.iter().position(|s| s.id == id)
    }

    /// Which slots survive a data end at `t_end` (run_interval_starts).
    fn kept(&self, t_end: f64) -> Vec<bool> {
        let mut keep: Vec<bool> = self.slots.iter().map(|s| s.start_s < t_end).collect();
        if !keep.iter().any(|k| *k) {
            if let Some(k) = keep.first_mut() {
                *k = true;
            }
        }
        keep
    }

    /// Maps the frame's ids to panel indices, adding new vehicles.
    fn map_ids(&mut self, f: &Frame) {
        if self.order_ids.as_slice() == f.ids {
            return;
        }
        self.order.clear();
        for &id in f.ids {
            let i = match self.index.get(&id) {
                Some(&i) => i,
                None => {
                    let i = self.vehicles.len();
                    self.index.insert(id, i);
                    self.vehicles.push(Vehicle::default());
                    i
                }
            };
            self.order.push(i);
        }
        self.order_ids.clear();
        self.order_ids.extend_from_slice(f.ids);
    }

    /// Processes the pending frame as the last one and closes the open interval.
    fn finalize(&mut self) {
        if self.finished {
            return;
        }
        self.finished = true;
        if let Some(mut c) = self.pending.take() {
            let dt = if self.frames >= 2 {
                self.last_dt_s
            } else {
                0.0
            };
            let n = self.vehicles.len();
            for col in [&mut c.v, &mut c.a, &mut c.fuel] {
                col.resize(n, f64::NAN);
            }
            self.process(&c, dt, true);
        }
        if let Some(id) = self.open {
            self.close(id);
        }
    }

    /// The current threshold for peaks: tau when known, else 0.
    fn floor(&self) -> f64 {
        self.tau.map(|t| t.0).unwrap_or(0.0)
    }

    /// Adds one frame with its forward dt; `last`: the data ends with it.
    fn process(&mut self, c: &Columns, dt: f64, last: bool) {
        let t = c.t_s;
        let nv = self.vehicles.len();
        // Instantaneous statistics, as instantaneous_stats computes them.
        let (mut k, mut sum) = (0usize, 0.0);
        for &x in &c.v {
            if x.is_finite() {
                k += 1;
                sum += x;
            }
        }
        let (mut mean, mut ss, mut std) = (f64::NAN, 0.0, f64::NAN);
        if k > 0 {
            mean = sum / k as f64;
            ss =
                c.v.iter()
                    .filter(|x| x.is_finite())
                    .map(|x| (x - mean).powi(2))
                    .sum();
            if k >= 2 {
                std = (ss / (k - 1) as f64).sqrt();
            }
        }
        if self.keep_series {
            self.inst_mean.push(mean);
            self.inst_std.push(std);
        }
        self.speed_n += k;
        self.speed_sum += sum;
        if std.is_finite() {
            self.max_std = self.max_std.max(std);
        }
        if self.onset_s.is_none() && std > self.threshold_mps {
            self.onset_s = Some(t);
            if !self.own_intervals && t > 0.0 && t < self.first_event_s {
                let id = self.next_slot_id;
                self.next_slot_id += 1;
                self.slots.insert(
                    1.min(self.slots.len()),
                    Slot {
                        id,
                        label: "Waves start".into(),
                        start_s: t,
                        waves: is_waves_label("Waves start"),
                        sums: IntervalSums::default(),
                    },
                );
            }
            self.onset_open = true;
        }
        // Which starts count: at a frame before the last, every start at or
        // before it lies before the data's end; the last sees the kept ones.
        let keep = last.then(|| self.kept(t));
        let kept = |i: usize| keep.as_ref().is_none_or(|k| k[i]);
        let in_end = match self.end_s {
            Some(e) => t < e - BOUND_EPS_S,
            None => !last || t < (t + END_PAD_S) - BOUND_EPS_S,
        };
        let raw = self
            .slots
            .iter()
            .enumerate()
            .rfind(|(i, s)| kept(*i) && t >= s.start_s - BOUND_EPS_S)
            .map(|(_, s)| s.id);
        if let Some(p) = raw.and_then(|id| self.slot_pos(id)) {
            self.slots[p].sums.raw_frames += 1;
        }
        // A frame at or after end_s is in no interval: were it in one before the
        // last, the last would be empty and the analysis an error anyway.
        let cur = if in_end { raw } else { None };
        if cur != self.open {
            if let Some(id) = self.open {
                self.close(id);
            }
            self.open = cur;
        }
        // Tau ranges.
        let tau_open = self.tau.is_none();
        let whole = tau_open && in_end;
        let mut onset = false;
        if tau_open && self.onset_open {
            let o = self.onset_s.unwrap_or(f64::NAN);
            let next_started = self
                .slots
                .iter()
                .enumerate()
                .any(|(i, s)| kept(i) && s.start_s > o && t >= s.start_s - BOUND_EPS_S);
            if in_end && !next_started {
                onset = true;
            } else {
                self.onset_open = false;
                self.onset_closed = true;
            }
        }
        let mut waves = false;
        let pos = cur.and_then(|id| self.slot_pos(id));
        if let Some(p) = pos {
            let s = &self.slots[p];
            if tau_open
                && s.waves
                && !self.waves_closed
                && self.waves_slot.is_none_or(|w| w == s.id)
            {
                self.waves_slot = Some(s.id);
                waves = true;
            }
            let sums = &mut self.slots[p].sums;
            sums.frames += 1;
            sums.merge_frame(k, sum, mean, ss);
        }
        let tau = self.tau.map(|t| t.0);
        let floor = self.floor();
        for i in 0..nv {
            let (v, a, f) = (c.v[i], c.a[i], c.fuel[i]);
            let veh = &mut self.vehicles[i];
            if a.is_finite() {
                if whole {
                    veh.whole.push(a);
                }
                if onset {
                    veh.onset.push(a);
                }
                if waves {
                    veh.waves.push(a);
                }
            }
            let Some(p) = pos else { continue };
            if v.is_finite() {
                veh.dist_m += v * dt;
                if f.is_finite() {
                    let sums = &mut self.slots[p].sums;
                    sums.fuel_l += f / 3600.0 * dt;
                    sums.fuel_dist_m += v * dt;
                    if v >= 1.0 {
                        sums.fuel_sum_c += f / (v * 3.6) * 100.0;
                        sums.fuel_samples += 1;
                    }
                }
            }
            let Vehicle {
                peaks, count, keys, ..
            } = veh;
            peaks.push(-a, floor, &mut |key| take_key(count, keys, tau, key));
        }
        if !last && self.tau.is_none() {
            self.try_resolve_tau(t);
        }
    }

    /// Fixes tau as soon as its range has ended and no later start can change it.
    fn try_resolve_tau(&mut self, t: f64) {
        let (value, source) = if let (Some(id), true) = (self.waves_slot, self.waves_closed) {
            (
                mean_std(self.vehicles.iter().map(|v| v.waves)),
                TauSource::Waves(id),
            )
        } else if self.waves_slot.is_none()
            && self.onset_closed
            && !self
                .slots
                .iter()
                .any(|s| s.waves && t < s.start_s - BOUND_EPS_S)
        {
            (
                mean_std(self.vehicles.iter().map(|v| v.onset)),
                TauSource::Onset,
            )
        } else {
            return;
        };
        self.tau = Some((value, source));
        for v in &mut self.vehicles {
            v.count += v.keys.iter().filter(|&&k| k > value).count();
            v.keys = Vec::new();
        }
        for s in &mut self.slots {
            if !s.sums.deferred.is_empty() {
                s.sums.braking = s.sums.braking_sum(value);
                s.sums.deferred = Vec::new();
                s.sums.deferred_keys = Vec::new();
            }
        }
    }

    /// Closes the interval `id`: ends each vehicle's peak signal and banks its braking.
    fn close(&mut self, id: usize) {
        let tau = self.tau.map(|t| t.0);
        let Some(p) = self.slot_pos(id) else { return };
        let sums = &mut self.slots[p].sums;
        for veh in &mut self.vehicles {
            let Vehicle {
                peaks, count, keys, ..
            } = veh;
            peaks.finish(&mut |key| take_key(count, keys, tau, key));
            if veh.dist_m > 0.0 {
                sums.braking_vehicles += 1;
                match tau {
                    Some(_) => sums.braking += veh.count as f64 / (veh.dist_m / 1000.0),
                    None => {
                        if !veh.keys.is_empty() {
                            sums.deferred.push((veh.dist_m, veh.keys.len() as u32));
                            sums.deferred_keys.append(&mut veh.keys);
                        }
                    }
                }
            }
            veh.count = 0;
            veh.keys.clear();
            veh.dist_m = 0.0;
        }
        if self.waves_slot == Some(id) {
            self.waves_closed = true;
        }
        if self.open == Some(id) {
            self.open = None;
        }
    }

    fn build_summary(&self) -> Summary {
        Summary {
            vehicles: self.vehicles.len(),
            avs: self.vehicles.iter().filter(|v| v.av).count(),
            duration_s: if self.frames > 0 {
                self.last_t_s - self.first_t_s
            } else {
                0.0
            },
            mean_speed_mps: if self.speed_n > 0 {
                self.speed_sum / self.speed_n as f64
            } else {
                f64::NAN
            },
            max_inst_std_mps: self.max_std,
            onset_s: self.onset_s,
        }
    }

    fn build_analysis(&self) -> Result<Analysis> {
        if let Some(e) = &self.failure {
            return Err(e.clone());
        }
        if self.frames == 0 {
            return Err(StopgoError::Invalid(format!("{}: no rows", self.name)));
        }
        if self.vehicles.len() < 2 {
            return Err(StopgoError::Invalid(format!(
                "{}: needs at least 2 vehicles, found {}",
                self.name,
                self.vehicles.len()
            )));
        }
        let t_end = self.last_t_s;
        let keep = self.kept(t_end);
        let kept: Vec<&Slot> = self
            .slots
            .iter()
            .zip(&keep)
            .filter(|(_, k)| **k)
            .map(|(s, _)| s)
            .collect();
        for w in kept.windows(2) {
            if w[1].start_s < w[0].start_s {
                return Err(StopgoError::Invalid(format!(
                    "interval `{}` starts before `{}`",
                    w[1].label, w[0].label
                )));
            }
        }
        let end = self.end_s.unwrap_or(t_end + END_PAD_S);
        let bounds: Vec<(&Slot, f64)> = kept
            .iter()
            .enumerate()
            .map(|(k, s)| (*s, kept.get(k + 1).map(|n| n.start_s).unwrap_or(end)))
            .collect();
        let (tau_interval, source) = match bounds.iter().find(|(s, _)| s.waves) {
            Some((s, e)) => ((s.label.clone(), s.start_s, *e), TauSource::Waves(s.id)),
            None => match self.onset_s {
                Some(o) => {
                    let next = kept
                        .iter()
                        .map(|s| s.start_s)
                        .find(|&s| s > o)
                        .unwrap_or(end);
                    (("onset".to_string(), o, next), TauSource::Onset)
                }
                None => (
                    ("whole record".to_string(), self.first_t_s, end),
                    TauSource::Whole,
                ),
            },
        };
        for (k, (s, e)) in bounds.iter().enumerate() {
            let frames = if k + 1 < bounds.len() {
                s.sums.raw_frames
            } else {
                s.sums.frames
            };
            if frames == 0 {
                return Err(StopgoError::Invalid(format!(
                    "interval `{}` ({} s to {} s) holds no samples",
                    s.label, s.start_s, e
                )));
            }
        }
        let tau = match self.tau {
            Some((tau, src)) if src == source => tau,
            Some(_) => {
                return Err(StopgoError::Invalid(format!(
                "{}: online metrics: tau was taken from another interval than the batch rule gives",
                self.name
            )))
            }
            None => match source {
                TauSource::Waves(id) if self.waves_slot == Some(id) => {
                    mean_std(self.vehicles.iter().map(|v| v.waves))
                }
                TauSource::Waves(_) => f64::NAN,
                TauSource::Onset => mean_std(self.vehicles.iter().map(|v| v.onset)),
                TauSource::Whole => mean_std(self.vehicles.iter().map(|v| v.whole)),
            },
        };
        let n_veh = self.vehicles.len() as f64;
        let intervals = bounds
            .iter()
            .map(|(s, e)| {
                let m = &s.sums;
                let mean = if m.n > 0 {
                    m.sum_v / m.n as f64
                } else {
                    f64::NAN
                };
                let std = if m.n >= 2 {
                    (m.m2_v.max(0.0) / (m.n - 1) as f64).sqrt()
                } else {
                    f64::NAN
                };
                let fuel_l_per_100km = match self.fuel {
                    FuelAveraging::TotalOverDistance if m.fuel_dist_m > 0.0 => {
                        m.fuel_l / (m.fuel_dist_m / 1e5)
                    }
                    FuelAveraging::PerSample if m.fuel_samples > 0 => {
                        m.fuel_sum_c / m.fuel_samples as f64
                    }
                    _ => f64::NAN,
                };
                IntervalMetrics {
                    label: s.label.clone(),
                    start_s: s.start_s,
                    end_s: *e,
                    mean_velocity_mps: mean,
                    velocity_std_mps: std,
                    fuel_l_per_100km,
                    braking_events_per_veh_km: m.braking(tau),
                    throughput_veh_per_h: n_veh / self.ring_length_m * mean * 3600.0,
                }
            })
            .collect();
        Ok(Analysis {
            onset_s: self.onset_s,
            tau_mps2: tau,
            tau_interval,
            intervals,
            inst_mean_mps: self.inst_mean.clone(),
            inst_std_mps: self.inst_std.clone(),
        })
    }
}

/// Mean over vehicles of the acceleration std (vehicles with two samples or more).
fn mean_std(ws: impl Iterator<Item = Welford>) -> f64 {
    let (mut sum, mut k) = (0.0, 0usize);
    for w in ws {
        if let Some(s) = w.std() {
            sum += s;
            k += 1;
        }
    }
    if k == 0 {
        f64::NAN
    } else {
        sum / k as f64
    }
}

impl Observer for OnlineMetrics {
    fn start(&mut self, _info: &RunInfo) -> Result<()> {
        if self.frames > 0 || self.finished {
            return Err(StopgoError::Invalid(format!(
                "{}: online metrics watch one run; make a new OnlineMetrics",
                self.name
            )));
        }
        Ok(())
    }

    fn observe(&mut self, f: &Frame) -> Result<()> {
        if self.failure.is_some() {
            return Ok(());
        }
        if self.finished {
            self.fail("a frame came after the run finished".into());
            return Ok(());
        }
        if !f.t_s.is_finite() {
            self.fail(format!("frame {} has time {}", f.index, f.t_s));
            return Ok(());
        }
        let key = (f.t_s * 1e6).round() as i64;
        if self.last_key.is_some_and(|k| key <= k) {
            self.fail(format!(
                "frame {} at {} s does not come after the previous one (to the microsecond)",
                f.index, f.t_s
            ));
            return Ok(());
        }
        self.last_key = Some(key);
        let t = key as f64 / 1e6;
        self.map_ids(f);
        let n = self.vehicles.len();
        let mut cols = std::mem::take(&mut self.spare);
        cols.reset(n);
        cols.t_s = t;
        for (pos, &i) in self.order.iter().enumerate() {
            let (v, a) = (f.speed_mps[pos], f.accel_mps2[pos]);
            if !(v.is_finite() && a.is_finite()) {
                // The batch path would derive such a value from its neighbours.
                self.fail(format!(
                    "vehicle {} at {} s has speed {v} and acceleration {a}; only finite values are supported",
                    f.ids[pos], f.t_s
                ));
                return Ok(());
            }
            cols.v[i] = v;
            cols.a[i] = a;
            cols.fuel[i] = f.fuel_l_per_h[pos];
            if f.roles[pos] == Role::Av {
                self.vehicles[i].av = true;
            }
        }
        if let Some(mut prev) = self.pending.take() {
            for col in [&mut prev.v, &mut prev.a, &mut prev.fuel] {
                col.resize(n, f64::NAN);
            }
            let dt = t - prev.t_s;
            self.process(&prev, dt, false);
            self.last_dt_s = dt;
            self.spare = prev;
        } else {
            self.first_t_s = t;
        }
        self.pending = Some(cols);
        self.last_t_s = t;
        self.frames += 1;
        Ok(())
    }

    fn finish(&mut self, _outcome: &RunOutcome) -> Result<()> {
        self.finalize();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_pass(xs: &[f64]) -> (f64, f64) {
        let m = xs.iter().sum::<f64>() / xs.len() as f64;
        let ss: f64 = xs.iter().map(|x| (x - m).powi(2)).sum();
        (m, (ss / (xs.len() - 1) as f64).sqrt())
    }

    #[test]
    fn frame_merges_and_welford_match_two_pass_statistics() {
        // Frames of 7 speeds near 6 m/s with a tiny spread: the merge keeps it.
        let xs: Vec<f64> = (0..700)
            .map(|k| 6.0 + 1e-6 * (((k * 7919) % 101) as f64 - 50.0))
            .collect();
        let mut sums = IntervalSums::default();
        let mut w = Welford::default();
        for f in xs.chunks(7) {
            let (m, _) = two_pass(f);
            let ss: f64 = f.iter().map(|x| (x - m).powi(2)).sum();
            sums.merge_frame(f.len(), f.iter().sum(), m, ss);
            f.iter().for_each(|x| w.push(*x));
        }
        let (m, s) = two_pass(&xs);
        assert!((sums.sum_v / sums.n as f64 - m).abs() <= 1e-12 * m);
        let merged = (sums.m2_v / (sums.n - 1) as f64).sqrt();
        assert!((merged - s).abs() <= 1e-9 * s, "{merged} vs {s}");
        assert!((w.std().unwrap() - s).abs() <= 1e-9 * s);
        assert_eq!(Welford::default().std(), None);
    }

    #[test]
    fn kept_braking_keys_count_once_tau_is_known() {
        let sums = IntervalSums {
            braking_vehicles: 3,
            deferred: vec![(500.0, 2), (2000.0, 1)],
            deferred_keys: vec![0.2, 0.9, 0.6],
            ..IntervalSums::default()
        };
        // tau 0.5: 1 peak over 0.5 km, 1 over 2 km, a third vehicle without peaks.
        assert_eq!(sums.braking(0.5), (2.0 + 0.5) / 3.0);
        assert_eq!(sums.braking(1.0), 0.0);
        assert!(sums.braking(f64::NAN) == 0.0);
    }
}
