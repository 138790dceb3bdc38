//! Output observers: what a run hands out at each output tick.
//!
//! At every output tick (`output_hz`, independent of the step) the engine
//! builds one [`Frame`], borrowed slices of the state at that instant in
//! driving order, and passes it to each observer in turn. Nothing is stored by
//! the engine: an observer keeps what it needs (a whole trajectory, a file
//! written as the run goes, running metrics, a user callback). Several
//! observers can watch one run.
//!
//! ```
//! use stopgo_core::observe::{Frame, Observer, RunInfo};
//! use stopgo_core::{Scenario, Sim};
//!
//! /// Counts frames and keeps the lowest speed seen.
//! #[derive(Default)]
//! struct Slowest { frames: usize, min_speed_mps: f64 }
//!
//! impl Observer for Slowest {
//!     fn start(&mut self, _info: &RunInfo) -> stopgo_core::Result<()> {
//!         self.min_speed_mps = f64::INFINITY;
//!         Ok(())
//!     }
//!     fn observe(&mut self, f: &Frame) -> stopgo_core::Result<()> {
//!         self.frames += 1;
//!         self.min_speed_mps = f.speed_mps.iter().copied().fold(self.min_speed_mps, f64::min);
//!         Ok(())
//!     }
//! }
//!
//! let mut sc = Scenario::built_in("ring-human-22").unwrap();
//! sc.duration_s = 10.0;
//! let mut slowest = Slowest::default();
//! Sim::new(&sc).unwrap().run(&mut [&mut slowest], &mut |_| {}).unwrap();
//! assert_eq!(slowest.frames, 301); // 10 s at 30 Hz, both ends included
//! ```

pub mod detectors;
pub mod outcome;
pub mod trajectory;

use crate::error::Result;
use crate::network::lanes::LaneChain;
use crate::network::Road;
use crate::observe::outcome::RunOutcome;
use crate::observe::trajectory::{Role, Row, Trajectory};

/// What an observer learns once, before the first frame.
#[derive(Debug, Clone)]
pub struct RunInfo<'a> {
    /// Scenario name.
    pub name: &'a str,
    /// Seed of the run.
    pub seed: u64,
    /// The road.
    pub road: Road,
    /// Vehicle ids in driving order.
    pub ids: &'a [u32],
    /// Vehicle lengths in m.
    pub lengths_m: &'a [f64],
    /// Roles (a vehicle that some event automates is an AV for the whole run).
    pub roles: &'a [Role],
    /// Output rate in Hz.
    pub output_hz: f64,
    /// Scheduled duration in s.
    pub duration_s: f64,
    /// Number of frames the run will hand out.
    pub frames: u64,
    /// Whether frames carry fuel rates.
    pub has_fuel: bool,
    /// The road's lanes in driving order: which lane a position is on.
    pub lanes: &'a LaneChain,
}

/// The state at one output tick, borrowed from the engine: slices in driving order.
#[derive(Debug, Clone, Copy)]
pub struct Frame<'a> {
    /// Time in s.
    pub t_s: f64,
    /// Index of this frame (0 for the first).
    pub index: u64,
    /// True for the run's last frame.
    pub last: bool,
    /// The road.
    pub road: Road,
    /// Vehicle ids.
    pub ids: &'a [u32],
    /// Vehicle lengths in m.
    pub lengths_m: &'a [f64],
    /// Roles.
    pub roles: &'a [Role],
    /// Front-bumper distance from the road's origin, unwrapped, m (the data set's cam_distance).
    pub distance_m: &'a [f64],
    /// Speeds in m/s.
    pub speed_mps: &'a [f64],
    /// Accelerations in m/s^2 (0 for a vehicle at rest that would brake).
    pub accel_mps2: &'a [f64],
    /// Bumper-to-bumper gap to the leader in m.
    pub gap_m: &'a [f64],
    /// Fuel rate in l/h (NaN everywhere when the scenario has no fuel model).
    pub fuel_l_per_h: &'a [f64],
    /// Index into `controller_names` of each vehicle's active controller.
    pub controller: &'a [u16],
    /// Names of the controllers indexed by `controller` ("human" is 0).
    pub controller_names: &'a [&'static str],
    /// Each vehicle's AV controller's commanded velocity at its last control tick, m/s (NaN without one).
    pub v_cmd_mps: &'a [f64],
    /// Each vehicle's AV controller's set point U at its last control tick, m/s (NaN without one).
    pub u_mps: &'a [f64],
    /// On a road of several lanes: each vehicle's lane, leader and follower (None: one
    /// lane, the vehicles in driving order).
    pub lanes: Option<FrameLanes<'a>>,
}

/// Each vehicle's lane and neighbours on a road of several lanes, by index.
#[derive(Debug, Clone, Copy)]
pub struct FrameLanes<'a> {
    /// The lane (0 the rightmost).
    pub lane: &'a [u8],
    /// The leader's index on the same lane ([`crate::network::multilane::NONE`]: none).
    pub leader: &'a [u32],
    /// The follower's index on the same lane (`NONE`: none).
    pub follower: &'a [u32],
}

impl Frame<'_> {
    /// Number of vehicles.
    pub fn len(&self) -> usize {
        self.ids.len()
    }
    /// True when the frame holds no vehicle.
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }
    /// Index of vehicle `i`'s leader (on its lane).
    pub fn leader_of(&self, i: usize) -> Option<usize> {
        match &self.lanes {
            Some(l) => Some(l.leader[i])
                .filter(|&j| j != crate::network::multilane::NONE)
                .map(|j| j as usize),
            None => self.road.leader_of(i, self.len()),
        }
    }
    /// Index of vehicle `i`'s follower (on its lane).
    pub fn follower_of(&self, i: usize) -> Option<usize> {
        match &self.lanes {
            Some(l) => Some(l.follower[i])
                .filter(|&j| j != crate::network::multilane::NONE)
                .map(|j| j as usize),
            None => self.road.follower_of(i, self.len()),
        }
    }
    /// Vehicle `i`'s lane side by side (0 the rightmost; 0 on a one-lane road).
    pub fn lane_of(&self, i: usize) -> u8 {
        self.lanes.as_ref().map_or(0, |l| l.lane[i])
    }
    /// Position of vehicle `i` on the road, in [0, L).
    pub fn position_m(&self, i: usize) -> f64 {
        self.road.wrap(self.distance_m[i])
    }
    /// The data set's row of vehicle `i`; `controller` is the index into `controller_names`.
    pub fn row(&self, i: usize) -> Row {
        let l = self.leader_of(i);
        let f = self.follower_of(i);
        Row {
            veh_id: self.ids[i],
            length_m: self.lengths_m[i],
            timestamp_s: self.t_s,
            distance_m: self.distance_m[i],
            velocity_mps: self.speed_mps[i],
            acceleration_mps2: self.accel_mps2[i],
            leader_id: l.map(|l| self.ids[l]),
            leader_gap_m: self.gap_m[i],
            follower_id: f.map(|f| self.ids[f]),
            follower_gap_m: f.map(|f| self.gap_m[f]).unwrap_or(f64::NAN),
            fuel_rate_l_per_h: self.fuel_l_per_h[i],
            role: self.roles[i],
            controller: self.controller[i],
            position_m: self.position_m(i),
            v_cmd_mps: self.v_cmd_mps[i],
            u_mps: self.u_mps[i],
        }
    }
}

/// Something that watches a run's output ticks.
pub trait Observer {
    /// Called once before the first frame.
    fn start(&mut self, _info: &RunInfo) -> Result<()> {
        Ok(())
    }
    /// Called at every output tick, in time order.
    fn observe(&mut self, frame: &Frame) -> Result<()>;
    /// Called once after the last frame (a run that fails gets no `finish`).
    fn finish(&mut self, _outcome: &RunOutcome) -> Result<()> {
        Ok(())
    }
}

/// A user callback as an observer: `FnObserver(|frame| { ...; Ok(()) })`.
pub struct FnObserver<F>(pub F);

impl<F: FnMut(&Frame) -> Result<()>> Observer for FnObserver<F> {
    fn observe(&mut self, frame: &Frame) -> Result<()> {
        (self.0)(frame)
    }
}

/// Keeps the whole trajectory in memory (tests, small runs, the viewer).
#[derive(Debug, Clone, Default)]
pub struct TrajectoryRecorder {
    /// The rows so far.
    pub trajectory: Trajectory,
    /// Frames are kept only every `every`-th tick (1: all), the last always.
    every: u64,
    /// The road's lanes (the `lane` of each row).
    lanes: Option<LaneChain>,
}

impl TrajectoryRecorder {
    /// A recorder that keeps every frame.
    pub fn new() -> Self {
        Self::every(1)
    }
    /// A recorder that keeps every `every`-th frame (the first and the last included).
    pub fn every(every: u64) -> Self {
        Self {
            trajectory: Trajectory::default(),
            every: every.max(1),
            lanes: None,
        }
    }
    /// The recorded trajectory.
    pub fn into_trajectory(self) -> Trajectory {
        self.trajectory
    }
}

impl Observer for TrajectoryRecorder {
    fn start(&mut self, info: &RunInfo) -> Result<()> {
        // The ring's length; an open road has none (its positions are not wrapped).
        self.trajectory = Trajectory::new(
            &format!("{}-seed{}", info.name, info.seed),
            info.road.is_ring().then(|| info.road.length_m()),
        );
        self.trajectory.open_road = !info.road.is_ring();
        self.lanes = (info.lanes.lanes.len() > 1).then(|| info.lanes.clone());
        Ok(())
    }
    fn observe(&mut self, f: &Frame) -> Result<()> {
        if !(f.index.is_multiple_of(self.every) || f.last) {
            return Ok(());
        }
        let map: Vec<u16> = f
            .controller_names
            .iter()
            .map(|n| self.trajectory.intern_controller(n))
            .collect();
        for i in 0..f.len() {
            let mut r = f.row(i);
            r.controller = map[r.controller as usize];
            let lane = match (&f.lanes, &self.lanes) {
                (Some(l), _) => l.lane[i] as u16,
                (None, Some(chain)) => chain.lane_at(r.position_m),
                (None, None) => 0,
            };
            self.trajectory.push_in_lane(&r, lane);
        }
        Ok(())
    }
}

/// The most vehicles [`entered_at_start`] looks for between two frames.
const MAX_ENTERED: usize = 256;

/// How a frame's `ids` follow the last frame's `prev` on an open road, where vehicles
/// enter at index 0 and leave from the end: `Some(k)` when `ids` are `k` new ids followed
/// by `prev` less some of its last ids, `ids = entered ++ prev[..ids.len() - k]`, the
/// entered ids distinct and above every id of `prev`, and `prev`'s ids distinct. Then
/// `prev[ids.len() - k..]` left and the `k` first of `ids` entered, and an observer can
/// match the two frames' vehicles by position instead of by id (the same matching).
/// `prev_distinct` caches whether `prev`'s ids are distinct (None: not known yet; the
/// caller keeps it for its `prev`: after a match its new `prev`, `ids`, has distinct ids).
/// None where the frames do not follow so (the first frame, a ring's frames, an empty
/// road, many vehicles entering at once, frames from elsewhere): match by id.
pub(crate) fn entered_at_start(
    prev: &[u32],
    ids: &[u32],
    prev_distinct: &mut Option<bool>,
) -> Option<usize> {
    let &first = prev.first()?;
    let k = ids
        .iter()
        .take(MAX_ENTERED + 1)
        .position(|&id| id == first)?;
    let kept = ids.len() - k;
    if kept > prev.len() || ids[k..] != prev[..kept] {
        return None;
    }
    let entered = &ids[..k];
    if k > 0 {
        let max_prev = prev.iter().copied().fold(0, u32::max);
        if entered.iter().any(|&id| id <= max_prev) {
            return None;
        }
        let mut sorted = entered.to_vec();
        sorted.sort_unstable();
        if sorted.windows(2).any(|w| w[0] == w[1]) {
            return None;
        }
    }
    let distinct = *prev_distinct.get_or_insert_with(|| {
        let mut sorted = prev.to_vec();
        sorted.sort_unstable();
        sorted.windows(2).all(|w| w[0] != w[1])
    });
    distinct.then_some(k)
}

#[cfg(test)]
mod entered_tests {
    use super::entered_at_start;

    #[test]
    fn frames_that_follow_an_open_road_match_by_position() {
        let prev = [7, 3, 1, 2, 4];
        let mut d = None;
        assert_eq!(entered_at_start(&prev, &[9, 8, 7, 3, 1], &mut d), Some(2));
        assert_eq!(d, Some(true));
        assert_eq!(entered_at_start(&prev, &[7, 3, 1, 2, 4], &mut d), Some(0));
        assert_eq!(entered_at_start(&prev, &[7, 3], &mut d), Some(0));
        assert_eq!(entered_at_start(&prev, &[8], &mut d), None, "all left");
        assert_eq!(
            entered_at_start(&prev, &[6, 7, 3], &mut d),
            None,
            "an old id"
        );
        assert_eq!(
            entered_at_start(&prev, &[9, 9, 7, 3], &mut d),
            None,
            "twice"
        );
        assert_eq!(
            entered_at_start(&prev, &[9, 7, 1, 2], &mut d),
            None,
            "not kept"
        );
        assert_eq!(
            entered_at_start(&prev, &[9, 7, 3, 1, 2, 4, 5], &mut d),
            None
        );
        assert_eq!(entered_at_start(&[], &[1], &mut None), None);
        let mut twice = None;
        assert_eq!(entered_at_start(&[2, 1, 2], &[3, 2], &mut twice), None);
        assert_eq!(twice, Some(false));
    }
}
