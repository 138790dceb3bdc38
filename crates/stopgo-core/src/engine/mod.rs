//! The simulation engine: a fixed-step, ballistic, synchronous update of all
//! vehicles, humans and AVs in the same step.
//!
//! [`Sim::step`] reads top-down as named stages, each a function over the part
//! of the state it needs (see docs/engine.md):
//!
//! 1. `timeline`: scheduled events switch controllers and set points;
//! 2. `sense`: gaps and leader speeds from the positions;
//! 3. `collisions`: a gap at or below zero stops the run or is resolved;
//! 4. `humans`: each driver group writes its members' accelerations;
//! 5. `noise`: driver noise and the human acceleration bounds;
//! 6. `av`: each AV's sensor, lap observer and set point, law, low-level
//!    controller and plant;
//! 7. `observe`: the output ticks that fall in this step go to the observers;
//! 8. `integrate`: the ballistic update (and velocity-kick noise);
//! 9. `lane_change`: on a road of several lanes, every driver's decision on the moved
//!    state, then the changes ([`multilane`]).
//!
//! State is grouped in parts with one job each: [`VehicleState`] (struct of
//! arrays in driving order), `HumanDrivers`, `DriverNoise`, `AvStack`,
//! `Timeline`, `CollisionLog` and `Output` (its scratch buffers apart from
//! the state). On one thread the step allocates nothing. A run is a pure function of the
//! scenario (its seed included); it keeps no output itself: observers
//! ([`crate::observe`]) get one borrowed frame per output tick.
//!
//! Where every driver group is stateless, stages 2-5 run fused, block by block,
//! and stage 8 as a second pass (or in the same pass, in a step with no AV and no
//! frame due), vectorised and split over
//! [`Sim::set_threads`] threads ([`pass`]); the result is the same bits as
//! the staged step's, for any number of threads.

mod access;
mod boundary;
mod build;
mod fused;
mod guard;
pub mod multilane;
pub mod pass;
mod stages;
mod step;
mod threads;

use boundary::Inflow;
use stages::*;

use crate::behaviour::car_following::{DriverGroup, DriverInputs};
use crate::behaviour::noise::NoiseStepper;
use crate::control::laws::{
    trained_human::speedometer_reading_mps, Actuation, AvInput, Controller,
};
use crate::control::low_level::{Plant, TwoModePid};
use crate::control::sensing::GapSensor;
use crate::error::{Result, StopgoError};
use crate::network::Road;
use crate::observe::outcome::{CollisionRecord, RoadCounts, RunOutcome};
use crate::observe::{Frame, Observer, RunInfo};
use crate::random::counter_rng::{self, STREAM_DRIVER_NOISE};
use crate::scenario::{CollisionPolicy, EventSpec, Fleet, Scenario, StartKind, USource};
use crate::vehicle::fuel::FuelGroup;
use crate::vehicle::Role;
use pass::{DriversPass, BLOCK};
use std::collections::VecDeque;
use std::time::Instant;

/// The first-order lag of ideal actuation (`av.ideal_actuation`), s: the speed follows the command as dv/dt = (v_cmd - v) / lag.
pub const IDEAL_LAG_S: f64 = 0.5;

/// The named stages of a step, in order.
pub const STAGES: [&str; 9] = [
    "timeline",
    "sense",
    "collisions",
    "humans",
    "noise",
    "av",
    "observe",
    "integrate",
    "lane_change",
];

/// Wall time spent in each stage (`STAGES` order), when enabled.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StageTimings {
    /// Nanoseconds per stage, summed over the steps.
    pub ns: [u64; 9],
    /// Steps timed.
    pub steps: u64,
    /// Vehicle-steps timed (the vehicles on the road, summed over the steps timed).
    pub vehicle_steps: u64,
}

impl StageTimings {
    /// (stage name, total seconds) pairs in stage order.
    pub fn seconds(&self) -> Vec<(&'static str, f64)> {
        STAGES
            .iter()
            .zip(self.ns)
            .map(|(n, ns)| (*n, ns as f64 * 1e-9))
            .collect()
    }
    /// Total seconds over all stages.
    pub fn total_s(&self) -> f64 {
        self.ns.iter().sum::<u64>() as f64 * 1e-9
    }
}

/// Per-stage stopwatch: a no-op when timings are off.
struct Stopwatch {
    enabled: bool,
    last: Option<Instant>,
}

impl Stopwatch {
    fn start(enabled: bool) -> Self {
        Stopwatch {
            enabled,
            last: enabled.then(Instant::now),
        }
    }
    #[inline]
    fn lap(&mut self, timings: &mut StageTimings, stage: usize) {
        if self.enabled {
            let now = Instant::now();
            if let Some(l) = self.last {
                timings.ns[stage] += (now - l).as_nanos() as u64;
            }
            self.last = Some(now);
        }
    }
}

/// The clock: step size and steps taken.
#[derive(Debug, Clone, Copy)]
struct Clock {
    dt_s: f64,
    steps: u64,
    total_steps: u64,
}

impl Clock {
    fn t_s(&self) -> f64 {
        self.steps as f64 * self.dt_s
    }
    fn finished(&self) -> bool {
        self.steps >= self.total_steps
    }
    fn duration_s(&self) -> f64 {
        self.total_steps as f64 * self.dt_s
    }
}

/// The vehicles' state, struct of arrays in driving order.
#[derive(Debug, Clone)]
pub struct VehicleState {
    /// Ids.
    pub ids: Vec<u32>,
    /// Lengths in m.
    pub length_m: Vec<f64>,
    /// Roles.
    pub roles: Vec<Role>,
    /// Start positions in m (for distances travelled).
    pub x0_m: Vec<f64>,
    /// Front-bumper positions, unwrapped, m.
    pub x_m: Vec<f64>,
    /// Speeds in m/s.
    pub v_mps: Vec<f64>,
    /// Accelerations of the current step in m/s^2.
    pub a_mps2: Vec<f64>,
    /// Gaps to the leaders in m, as of the last sensing.
    pub gap_m: Vec<f64>,
    /// Leader speeds in m/s, as of the last sensing.
    pub v_lead_mps: Vec<f64>,
    /// When each vehicle entered the road, s (0 for those on it at the start).
    pub entered_s: Vec<f64>,
}

impl VehicleState {
    fn len(&self) -> usize {
        self.ids.len()
    }
    /// Recomputes every gap and leader speed from the positions (one lane).
    fn sense(&mut self, road: &Road) {
        road.compute_gaps(
            &self.x_m,
            &self.v_mps,
            &self.length_m,
            &mut self.gap_m,
            &mut self.v_lead_mps,
        );
    }
}

/// The human drivers: model groups and acceleration bounds.
struct HumanDrivers {
    groups: Vec<Box<dyn DriverGroup>>,
    accel_min: f64,
    accel_max: f64,
}

/// Driver noise: per-vehicle state and the counter-based generator's key.
struct DriverNoise {
    stepper: NoiseStepper,
    /// Per vehicle: the acceleration noise term of this step (the OU state; white
    /// noise's draw; the trained-human law adds it).
    state: Vec<f64>,
    /// The run's key: the vehicle with id `id` draws `counter_rng::normal(key, STREAM_DRIVER_NOISE, id - 1, step)`
    /// (on a ring `id - 1` is its index; the fused passes draw by index).
    key: [u32; 2],
}

/// An AV's law: the active controller and its tick.
struct Law {
    controller: Option<Box<dyn Controller>>,
    name: &'static str,
    control_dt_s: f64,
    next_control_tick: u64,
    v_cmd_mps: f64,
    /// The set point U given to the law at its last control tick, m/s.
    u_mps: Option<f64>,
    /// Emergency braking is on (time to collision under `av.aeb_ttc_s`), as of the last control tick.
    emergency: bool,
    /// Faster than the safe-speed layer's cap, as of the last control tick.
    beyond_safe_speed: bool,
    /// The sensed leader speed at the last control tick (for its deceleration).
    last_v_lead_mps: Option<f64>,
    /// Own speeds at past control ticks (for laws that average).
    history: VecDeque<f64>,
    history_cap: usize,
}

/// Set point U and the lap observer that can supply it (Experiment B).
struct SetPoint {
    u_mps: Option<f64>,
    source: USource,
    lap_start_t_s: f64,
    lap_start_distance_m: f64,
    lap_speed_integral: f64,
    last_lap_mean_mps: Option<f64>,
}

/// The low-level loop: two-mode PID and the vehicle plant.
struct LowLevel {
    pid: TwoModePid,
    plant: Plant,
    pedal: f64,
}

/// One AV: sensor, set point, law, low-level controller and plant.
struct AvSlot {
    vehicle: usize,
    sensor: GapSensor,
    set_point: SetPoint,
    law: Law,
    low: LowLevel,
}

/// The AV stack of every vehicle some event automates.
struct AvStack {
    slots: Vec<AvSlot>,
    /// slot index per vehicle, usize::MAX for humans-only vehicles.
    slot_of: Vec<usize>,
    ideal_actuation: bool,
    aeb_ttc_s: f64,
    /// Reaction time and standstill gap of the safe-speed layer (0 s: off).
    safe_reaction_s: f64,
    safe_gap_m: f64,
    /// How far ahead the safe-speed layer projects a braking leader's speed, s: its
    /// reaction time plus the plant's brake lag (the AV's delay before it brakes fully).
    safe_horizon_s: f64,
    plant_limits: (f64, f64),
    /// The AV hardware, the seed and the own-speed history's length, for AVs that arrive.
    spec: crate::scenario::AvSpec,
    seed: u64,
    history_cap: usize,
}

/// What an AV's gap sensor reads where there is no leader (an open road's first vehicle),
/// m: the range of an automotive long-range radar (about 250 m), with the leader's speed
/// taken as the AV's own.
pub const NO_LEADER_SENSED_GAP_M: f64 = 250.0;

/// A leader decelerating harder than this (m/s^2) is projected ahead by the
/// safe-speed layer (see `AvStack::safe_horizon_s`).
pub const HARD_BRAKING_MPS2: f64 = 2.0;

/// The highest speed from which a vehicle that reacts after `reaction_s` and then
/// brakes at `brake_mps2` stops `min_gap_m` behind a leader now `gap_m` ahead at
/// `v_lead_mps` that brakes as hard (Gipps 1981, eq. 5 with equal decelerations).
pub fn safe_speed_mps(
    gap_m: f64,
    v_lead_mps: f64,
    reaction_s: f64,
    brake_mps2: f64,
    min_gap_m: f64,
) -> f64 {
    let b = brake_mps2;
    let room = (gap_m - min_gap_m).max(0.0) + v_lead_mps.max(0.0).powi(2) / (2.0 * b);
    b * (-reaction_s + (reaction_s * reaction_s + 2.0 * room / b).sqrt())
}

/// An event resolved to the vehicles it addresses.
struct TimedEvent {
    spec: EventSpec,
    targets: Vec<usize>,
}

/// The timeline of events.
struct Timeline {
    events: Vec<TimedEvent>,
    next: usize,
}

/// Collisions: the policy and what was seen.
struct CollisionLog {
    policy: CollisionPolicy,
    records: Vec<CollisionRecord>,
}

/// Output ticks and the scratch buffers frames are built in.
struct Output {
    hz: f64,
    /// Frames of the whole run ([`Scenario::total_frames`]).
    frames: u64,
    next_tick: u64,
    /// The fuel models, grouped by model and parameters.
    fuel: Option<Vec<FuelGroup>>,
    controller_names: Vec<&'static str>,
    /// Index into `controller_names` per vehicle.
    controller: Vec<u16>,
    x: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    gap: Vec<f64>,
    fuel_rate: Vec<f64>,
    /// Commanded velocity and set point per vehicle (NaN without an AV controller).
    v_cmd: Vec<f64>,
    u: Vec<f64>,
}

impl Output {
    fn intern(&mut self, name: &'static str) -> u16 {
        match self.controller_names.iter().position(|n| *n == name) {
            Some(k) => k as u16,
            None => {
                self.controller_names.push(name);
                (self.controller_names.len() - 1) as u16
            }
        }
    }
}

/// A hook that sets commands before a step ([`Sim::run_controlled`]).
type Control<'a> = dyn FnMut(&mut Sim) -> Result<()> + 'a;

/// A running simulation.
pub struct Sim {
    name: String,
    seed: u64,
    road: Road,
    clock: Clock,
    state: VehicleState,
    humans: HumanDrivers,
    noise: DriverNoise,
    avs: AvStack,
    timeline: Timeline,
    collisions: CollisionLog,
    output: Output,
    timings: StageTimings,
    timings_enabled: bool,
    /// The fused passes apply ([`Sim::fusable`]'s conditions, worked out at the build).
    fusable: bool,
    /// Run the staged step even where the fused passes apply (tests compare the two).
    force_staged: bool,
    /// The last step's integrate pass found the whole state finite (the guard then has
    /// nothing to look at).
    state_finite: bool,
    /// The last one-pass step found every new gap positive (the next need not look for a
    /// collision before it moves anything).
    gaps_positive: bool,
    /// Every vehicle's length, m, where all are the same (the one-pass step then reads none).
    uniform_length_m: Option<f64>,
    /// Threads for one step's passes, their chunks of vehicles and their pool (none for 1).
    threads: usize,
    chunks: Vec<(usize, usize)>,
    pool: Option<rayon::ThreadPool>,
    /// The one-pass step's block copies, one per chunk (scratch kept between steps).
    block_copies: Vec<pass::BlockCopies>,
    /// An open road's inflow (None on a ring, or an open road without one).
    inflow: Option<Inflow>,
    /// An open road's vehicle accounting.
    counts: RoadCounts,
    /// The recorded leader an open road's first vehicle replays.
    leader: Option<Leader>,
    /// Speed-limit zones, and each vehicle's cap from them this step (scratch).
    zones: Vec<crate::scenario::zones::ZoneSpec>,
    zone_cap_mps: Vec<f64>,
    /// Moving bottlenecks (`[[slowdowns]]`).
    slowdowns: Vec<stages::Slowdown>,
    /// The road's lanes in driving order (one without `[[lanes]]`).
    lanes: crate::network::lanes::LaneChain,
    /// Lanes side by side (None on a one-lane road).
    multilane: Option<Box<multilane::MultiLane>>,
}

/// The controller name frames give the recorded leader.
pub const RECORDED_LEADER: &str = "recorded-leader";

/// A vehicle that replays a recorded speed series ([`crate::scenario::leader`]).
struct Leader {
    id: u32,
    series: crate::scenario::leader::SpeedSeries,
    start_s: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_nan_in_the_state_stops_the_run_naming_vehicle_time_and_model() {
        let sc = Scenario::built_in("ring-human-22").unwrap();
        let mut sim = Sim::new(&sc).unwrap();
        for _ in 0..10 {
            sim.step(&mut []).unwrap();
        }
        sim.state.v_mps[4] = f64::NAN;
        // Poisoned from outside the step: the fused pass's own check did not see it.
        sim.state_changed();
        let t = sim.time_s();
        let e = sim.step(&mut []).unwrap_err();
        let StopgoError::NonFinite {
            t_s,
            vehicle_id,
            ref model,
            quantity,
            ..
        } = e
        else {
            panic!("{e}")
        };
        assert_eq!((t_s, vehicle_id, quantity), (t, 5, "speed_mps"));
        assert_eq!(model, sc.human.model.name());
        let msg = e.to_string();
        assert!(
            msg.contains("vehicle 5") && msg.contains(model.as_str()),
            "{msg}"
        );
    }

    /// A state that overflows in a one-pass step: `Sim::advance` (no views before its last
    /// step) stops with the guard's report of the step-by-step run, word for word.
    #[test]
    fn advance_stops_on_a_non_finite_state_as_the_steps_do() {
        for (i, v) in [(4, 1e308), (700, -1e308), (1500, f64::MAX)] {
            let mut sc = Scenario::built_in("ring-large").unwrap();
            sc.vehicles.count = 2000;
            sc.road = Road::ring(2000.0 * 11.8);
            sc.groups.clear();
            sc.events.clear();
            let poisoned = || {
                let mut sim = Sim::new(&sc).unwrap();
                sim.advance(20, &mut []).unwrap();
                sim.state.v_mps[i] = v;
                sim.state_changed();
                sim
            };
            let mut stepped = poisoned();
            let e1 = (0..5)
                .find_map(|_| stepped.step(&mut []).err())
                .expect("the state overflows");
            let mut advanced = poisoned();
            let e2 = advanced.advance(5, &mut []).unwrap_err();
            assert!(matches!(e2, StopgoError::NonFinite { .. }), "{e2}");
            assert_eq!(e1.to_string(), e2.to_string(), "vehicle {i} at {v}");
            assert_eq!(stepped.steps(), advanced.steps());
            // The state the run stops at is the same, accelerations included (the gap and
            // leader-speed views may be older: `Sim::advance`'s doc).
            let (a, b) = (&stepped.state, &advanced.state);
            for (name, x, y) in [
                ("x", &a.x_m, &b.x_m),
                ("v", &a.v_mps, &b.v_mps),
                ("a", &a.a_mps2, &b.a_mps2),
            ] {
                let bits = |z: &Vec<f64>| z.iter().map(|z| z.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(x), bits(y), "{name}: vehicle {i} at {v}");
            }
        }
    }

    /// Vehicles 0 and n - 1 collide in the same step: the last one's resolution uses
    /// vehicle 0's resolved position and speed, in the fused passes as in the staged step.
    #[test]
    fn a_collision_at_the_ring_seam_resolves_as_the_staged_step() {
        let mut sc = Scenario::built_in("ring-human-22").unwrap();
        sc.on_collision = CollisionPolicy::Continue;
        let run = |staged: bool, threads: usize| {
            let mut sim = Sim::new(&sc).unwrap();
            sim.force_staged(staged);
            sim.set_threads(threads).unwrap();
            for _ in 0..20 {
                sim.step(&mut []).unwrap();
            }
            let n = sim.len();
            let ring = sim.road.length_m();
            // Vehicle 0 onto vehicle 1, and vehicle n - 1 onto vehicle 0 (around the ring).
            let st = &mut sim.state;
            st.x_m[0] = st.x_m[1] - st.length_m[1] + 0.3;
            st.x_m[n - 1] = st.x_m[0] + ring - st.length_m[0] + 0.2;
            st.v_mps[0] = 1.0;
            st.v_mps[n - 1] = 6.0;
            sim.state_changed();
            sim.step(&mut []).unwrap();
            let c: Vec<(u32, u32)> = sim
                .collisions()
                .iter()
                .map(|c| (c.follower_id, c.leader_id))
                .collect();
            assert!(c.contains(&(1, 2)) && c.contains(&(n as u32, 1)), "{c:?}");
            for _ in 0..20 {
                sim.step(&mut []).unwrap();
            }
            let st = &sim.state;
            [&st.x_m, &st.v_mps, &st.a_mps2, &st.gap_m]
                .iter()
                .flat_map(|xs| xs.iter().map(|x| x.to_bits()))
                .collect::<Vec<u64>>()
        };
        let staged = run(true, 1);
        assert_eq!(staged, run(false, 1));
        assert_eq!(staged, run(false, 2));
    }

    #[test]
    fn an_infinite_position_of_an_av_names_its_controller() {
        let sc = Scenario::built_in("experiment-a").unwrap();
        let mut sim = Sim::new(&sc).unwrap();
        // Run until some vehicle is automated, then poison its position.
        let id = *sc.av_ids().first().expect("experiment-a has an AV");
        while sim.controller_of(id) == "human" {
            sim.step(&mut []).unwrap();
        }
        sim.state.x_m[(id - 1) as usize] = f64::INFINITY;
        sim.state_changed();
        let msg = sim.step(&mut []).unwrap_err().to_string();
        assert!(
            msg.contains(&format!("vehicle {id} ({})", sim.controller_of(id)))
                && msg.contains("position_m = inf"),
            "{msg}"
        );
    }
}
