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
}
