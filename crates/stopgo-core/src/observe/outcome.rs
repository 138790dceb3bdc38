//! What a finished run reports besides what its observers kept: steps and collisions.

use crate::error::StopgoError;

/// A collision seen by the engine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionRecord {
    /// Time in s.
    pub t_s: f64,
    /// Id of the vehicle that ran into its leader.
    pub follower_id: u32,
    /// Id of the leader.
    pub leader_id: u32,
    /// Gap when detected (<= 0).
    pub gap_m: f64,
}

impl From<CollisionRecord> for StopgoError {
    /// The error that ends a run with `on_collision = "stop"`.
    fn from(rec: CollisionRecord) -> Self {
        StopgoError::Collision {
            t_s: rec.t_s,
            follower_id: rec.follower_id,
            leader_id: rec.leader_id,
            gap_m: rec.gap_m,
        }
    }
}

/// What a finished run reports besides what its observers kept.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunOutcome {
    /// Steps taken.
    pub steps: u64,
    /// Collisions (only with `on_collision = "continue"`; otherwise the run errs).
    pub collisions: Vec<CollisionRecord>,
    /// The vehicle accounting of an open road (zeros but `initial` and `on_road` on a ring).
    pub road: RoadCounts,
}

/// An open road's vehicle accounting, as of the last step: every vehicle that arrived
/// entered or is queued, and every one that entered left or is on the road
/// (`initial + entered = left + on_road`, `arrived = entered + queued`).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RoadCounts {
    /// Vehicles on the road at the start.
    pub initial: u64,
    /// Vehicles that arrived at the road's start (the inflow's demand so far).
    pub arrived: u64,
    /// Vehicles that entered the road from the inflow.
    pub entered: u64,
    /// Vehicles that left at the road's end.
    pub left: u64,
    /// Vehicles on the road.
    pub on_road: u64,
    /// Arrived vehicles waiting outside the road for room to enter.
    pub queued: u64,
    /// The longest the queue has been.
    pub max_queued: u64,
    /// Vehicles that entered from the inflow and left (complete trips).
    pub trips: u64,
    /// Sum of the complete trips' travel times (entry to exit), s.
    pub travel_time_sum_s: f64,
    /// Sum over the vehicles that entered from the inflow of their waits in the queue, s.
    pub queue_wait_sum_s: f64,
    /// Lane changes so far (on a road of several lanes).
    pub lane_changes: u64,
    /// Vehicles that left by an off-ramp (counted in `left` too).
    pub exited: u64,
    /// Vehicles bound for an off-ramp that passed it on another lane (and drove on).
    pub missed_exits: u64,
    /// Lane changes into the gap of an AV under a controller (cut-ins).
    pub cut_ins: u64,
}

impl RoadCounts {
    /// Mean travel time of the complete trips, s (NaN without one).
    pub fn mean_travel_time_s(&self) -> f64 {
        if self.trips == 0 {
            f64::NAN
        } else {
            self.travel_time_sum_s / self.trips as f64
        }
    }
}
