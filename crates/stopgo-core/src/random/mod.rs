//! The run's named random streams.
//!
//! Every random number of a run comes from its seed: the ChaCha8 stream `id` of
//! [`stream`] for the draws made while a run is built or by a vehicle's own sensor, and
//! the counter-based Philox draws of [`crate::random::counter_rng`] for the driver noise. Each
//! use has a stream id of its own, the base below plus a number (a vehicle, a group),
//! so no two uses ever share a stream and adding one use changes nobody else's draws.

pub mod counter_rng;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The AV gap sensor's noise: stream `AV_SENSOR + i` for the vehicle with index `i`
/// (its id minus one).
pub const AV_SENSOR: u64 = 1 << 32;
/// Driver heterogeneity: stream `HETEROGENEITY + j` for human model group `j`.
pub const HETEROGENEITY: u64 = 1 << 40;
/// Random placement of a `[[groups]]` share: stream `GROUP_PLACEMENT + k` for group `k`.
pub const GROUP_PLACEMENT: u64 = 1 << 41;
/// A driver model's own chance (a model with memory or chance): stream
/// `MODEL_CHANCE + j` for human model group `j`.
pub const MODEL_CHANCE: u64 = 1 << 42;

/// What an arriving vehicle is (AV or human, its driver's heterogeneity): stream
/// `ARRIVAL + id - 1` for the vehicle with `id`, so a vehicle's draws do not depend on
/// when it could enter or on who else arrived.
pub const ARRIVAL: u64 = 1 << 43;
/// The inflow's Poisson arrival times (one stream, drawn in arrival order).
pub const INFLOW: u64 = 1 << 44;
/// Stream base for the off-ramp each arriving vehicle is bound for (or none), by its id (`+ id - 1`).
pub const OFF_RAMP: u64 = 1 << 45;
/// Stream base for the lane an arrival takes with `depart_lane = "random"`, by its id (`+ id - 1`).
pub const DEPART_LANE: u64 = 1 << 46;

/// The random stream `id` of a run with `seed`.
pub fn stream(seed: u64, id: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(id);
    r
}
