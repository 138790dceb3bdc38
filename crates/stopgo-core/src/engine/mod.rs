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
//! 8. `integrate`: the ballistic update (and velocity-kick noise).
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

pub mod pass;

use crate::behaviour::car_following::{DriverGroup, DriverInputs};
use crate::behaviour::noise::NoiseStepper;
use crate::control::laws::{
    trained_human::speedometer_reading_mps, Actuation, AvInput, Controller,
};
use crate::control::low_level::{Plant, TwoModePid};
use crate::control::sensing::GapSensor;
use crate::error::{Result, StopgoError};
use crate::network::Road;
use crate::observe::outcome::{CollisionRecord, RunOutcome};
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
pub const STAGES: [&str; 8] = [
    "timeline",
    "sense",
    "collisions",
    "humans",
    "noise",
    "av",
    "observe",
    "integrate",
];

/// Wall time spent in each stage (`STAGES` order), when enabled.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StageTimings {
    /// Nanoseconds per stage, summed over the steps.
    pub ns: [u64; 8],
    /// Steps timed.
    pub steps: u64,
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
}

impl VehicleState {
    fn len(&self) -> usize {
        self.ids.len()
    }
    /// Recomputes every gap and leader speed from the positions.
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
    /// The run's key: vehicle `i` draws `counter_rng::normal(key, STREAM_DRIVER_NOISE, i, step)`.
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
}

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
    /// Every driver group is stateless and the noise acts on the acceleration: the
    /// fused passes apply.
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
}

impl Sim {
    /// Builds the simulation of a validated scenario.
    pub fn new(sc: &Scenario) -> Result<Sim> {
        sc.validate(&sc.name)?;
        let n = sc.vehicles.count;
        let ring = sc.road.length_m();
        let lengths = sc.lengths_m();
        let uniform_length_m = lengths
            .first()
            .copied()
            .filter(|&l| lengths.iter().all(|&x| x.to_bits() == l.to_bits()));
        let ids = sc.vehicle_ids();
        let dt = sc.step_s;
        let seed = sc.seed;

        let groups = sc.human.build_groups(n, seed, dt)?;
        let equilibrium = |i: usize, g: f64| {
            groups
                .iter()
                .find(|gr| gr.members().binary_search(&i).is_ok())
                .map(|gr| gr.equilibrium_speed_of(i, g))
                .unwrap_or(0.0)
        };

        // Initial positions and speeds.
        let (mut x, v): (Vec<f64>, Vec<f64>) = match sc.vehicles.start {
            StartKind::UniformRest => (
                (0..n).map(|i| i as f64 * ring / n as f64).collect(),
                vec![0.0; n],
            ),
            StartKind::UniformEquilibrium => {
                let total: f64 = lengths.iter().sum();
                let g = (ring - total) / n as f64;
                let mut x = vec![0.0; n];
                for i in 1..n {
                    x[i] = x[i - 1] + g + lengths[i];
                }
                let v = (0..n).map(|i| equilibrium(i, g)).collect();
                (x, v)
            }
            StartKind::Explicit => (
                sc.vehicles.positions_m.clone().unwrap_or_default(),
                sc.vehicles.speeds_mps.clone().unwrap_or_default(),
            ),
        };
        x[0] += sc.vehicles.perturbation_m;

        // AV slots for every vehicle some event automates.
        let mut slot_of = vec![usize::MAX; n];
        let mut slots = Vec::new();
        let control_dt = 1.0 / sc.av.lowlevel.rate_hz;
        // Own-speed history for laws that average over it (PI with saturation's window).
        let cap = (sc.speed_history_s() / control_dt).ceil() as usize;
        for id in sc.av_ids() {
            let i = (id - 1) as usize;
            slot_of[i] = slots.len();
            slots.push(AvSlot {
                vehicle: i,
                sensor: GapSensor::new(
                    sc.av.sensing,
                    crate::random::stream(seed, crate::random::AV_SENSOR + i as u64),
                ),
                set_point: SetPoint {
                    u_mps: None,
                    source: USource::Fixed,
                    lap_start_t_s: 0.0,
                    lap_start_distance_m: 0.0,
                    lap_speed_integral: 0.0,
                    last_lap_mean_mps: None,
                },
                law: Law {
                    controller: None,
                    name: "human",
                    control_dt_s: control_dt,
                    next_control_tick: 0,
                    v_cmd_mps: 0.0,
                    u_mps: None,
                    emergency: false,
                    beyond_safe_speed: false,
                    last_v_lead_mps: None,
                    history: VecDeque::with_capacity(cap + 1),
                    history_cap: cap,
                },
                low: LowLevel {
                    pid: TwoModePid::new(sc.av.lowlevel),
                    plant: Plant::new(sc.av.plant),
                    pedal: 0.0,
                },
            });
        }
        let roles = (0..n)
            .map(|i| {
                if slot_of[i] != usize::MAX {
                    Role::Av
                } else {
                    Role::Human
                }
            })
            .collect();
        let fuel = sc.fuel.build_groups(
            &ids,
            sc.vehicles.fleet == Some(Fleet::Paper) && sc.vehicles.lengths_m.is_none(),
        );
        let events = sc
            .events
            .iter()
            .map(|e| TimedEvent {
                spec: e.clone(),
                targets: sc
                    .event_vehicles(e)
                    .into_iter()
                    .map(|id| (id - 1) as usize)
                    .collect(),
            })
            .collect();
        let total_steps = sc.total_steps();
        let mut sim = Sim {
            name: sc.name.clone(),
            seed,
            road: sc.road,
            clock: Clock {
                dt_s: dt,
                steps: 0,
                total_steps,
            },
            state: VehicleState {
                ids,
                length_m: lengths,
                roles,
                x0_m: x.clone(),
                x_m: x,
                v_mps: v,
                a_mps2: vec![0.0; n],
                gap_m: vec![0.0; n],
                v_lead_mps: vec![0.0; n],
            },
            humans: HumanDrivers {
                groups,
                accel_min: sc.human.min_accel_mps2.unwrap_or(f64::NEG_INFINITY),
                accel_max: sc.human.max_accel_mps2.unwrap_or(f64::INFINITY),
            },
            noise: DriverNoise {
                stepper: NoiseStepper::new(sc.noise, dt),
                state: vec![0.0; n],
                key: counter_rng::key_of(seed),
            },
            avs: AvStack {
                slots,
                slot_of,
                ideal_actuation: sc.av.ideal_actuation,
                aeb_ttc_s: sc.av.aeb_ttc_s,
                safe_reaction_s: sc.av.safe_reaction_s,
                safe_gap_m: sc.av.safe_gap_m,
                safe_horizon_s: sc.av.safe_reaction_s + sc.av.plant.brake_lag_s,
                plant_limits: (sc.av.plant.full_brake_mps2, sc.av.plant.full_throttle_mps2),
            },
            timeline: Timeline { events, next: 0 },
            collisions: CollisionLog {
                policy: sc.on_collision,
                records: Vec::new(),
            },
            output: Output {
                hz: sc.output_hz,
                frames: sc.total_frames(),
                next_tick: 0,
                fuel,
                controller_names: vec!["human"],
                controller: vec![0; n],
                x: vec![0.0; n],
                v: vec![0.0; n],
                a: vec![0.0; n],
                gap: vec![0.0; n],
                fuel_rate: vec![f64::NAN; n],
                v_cmd: vec![f64::NAN; n],
                u: vec![f64::NAN; n],
            },
            timings: StageTimings::default(),
            timings_enabled: false,
            fusable: false,
            force_staged: false,
            state_finite: false,
            gaps_positive: false,
            uniform_length_m,
            threads: 1,
            chunks: Self::chunks_of(n, 1),
            pool: None,
        };
        sim.fusable = sim.humans.groups.iter().all(|g| g.stateless())
            && !sim.noise.stepper.is_velocity_kick();
        sim.state.sense(&sim.road);
        Ok(sim)
    }

    /// Scenario name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Current time in s.
    pub fn time_s(&self) -> f64 {
        self.clock.t_s()
    }
    /// Duration of the scenario in s.
    pub fn duration_s(&self) -> f64 {
        self.clock.duration_s()
    }
    /// Step size in s.
    pub fn step_s(&self) -> f64 {
        self.clock.dt_s
    }
    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.clock.steps
    }
    /// True once the scenario's duration is reached.
    pub fn finished(&self) -> bool {
        self.clock.finished()
    }
    /// The road.
    pub fn road(&self) -> Road {
        self.road
    }
    /// Number of vehicles.
    pub fn len(&self) -> usize {
        self.state.len()
    }
    /// True when the road holds no vehicle (never, for a valid scenario).
    pub fn is_empty(&self) -> bool {
        self.state.len() == 0
    }
    /// The vehicles' state.
    pub fn state(&self) -> &VehicleState {
        &self.state
    }
    /// Vehicle ids in driving order.
    pub fn vehicle_ids(&self) -> &[u32] {
        &self.state.ids
    }
    /// Vehicle lengths in m.
    pub fn lengths_m(&self) -> &[f64] {
        &self.state.length_m
    }
    /// Front-bumper positions (unwrapped) in m.
    pub fn positions_m(&self) -> &[f64] {
        &self.state.x_m
    }
    /// Speeds in m/s.
    pub fn speeds_mps(&self) -> &[f64] {
        &self.state.v_mps
    }
    /// Accelerations applied in the last step, m/s^2.
    pub fn accels_mps2(&self) -> &[f64] {
        &self.state.a_mps2
    }
    /// Gaps to the leaders in m (as of the last step's start).
    pub fn gaps_m(&self) -> &[f64] {
        &self.state.gap_m
    }
    /// Roles in driving order.
    pub fn roles(&self) -> &[Role] {
        &self.state.roles
    }
    /// Collisions recorded so far.
    pub fn collisions(&self) -> &[CollisionRecord] {
        &self.collisions.records
    }
    /// Steps each step's vehicles on `threads` threads (1: the calling thread alone), in
    /// chunks of whole blocks: the run's result is the same bits for any count. Applies
    /// where the fused passes do (stateless driver models, acceleration noise or none);
    /// a model with memory steps on one thread. `Err` if the pool cannot be started.
    pub fn set_threads(&mut self, threads: usize) -> Result<()> {
        let threads = threads.max(1);
        self.pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .thread_name(|k| format!("stopgo-step-{k}"))
                    .build()
                    .map_err(|e| StopgoError::Invalid(format!("--threads {threads}: {e}")))?,
            )
        } else {
            None
        };
        self.threads = threads;
        self.chunks = Self::chunks_of(self.state.len(), threads);
        Ok(())
    }

    /// Threads per step ([`Sim::set_threads`]).
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// True where the fused passes apply to this run ([`crate::engine::pass`]).
    pub fn is_fused(&self) -> bool {
        self.fusable && !self.force_staged
    }

    /// Tests that change the state from outside a step: the checks the last step did no
    /// longer hold.
    #[cfg(test)]
    fn state_changed(&mut self) {
        self.state_finite = false;
        self.gaps_positive = false;
    }

    /// Runs the staged step even where the fused passes apply (for comparing the two).
    #[doc(hidden)]
    pub fn force_staged(&mut self, on: bool) {
        self.force_staged = on;
    }

    /// Turns the per-stage wall-time counters on or off.
    pub fn enable_timings(&mut self, on: bool) {
        self.timings_enabled = on;
    }
    /// The per-stage wall-time counters.
    pub fn timings(&self) -> &StageTimings {
        &self.timings
    }
    /// Name of the controller driving vehicle `id` ("human" when manual).
    pub fn controller_of(&self, id: u32) -> &'static str {
        self.slot(id).map(|s| s.law.name).unwrap_or("human")
    }
    /// The commanded velocity of AV `id` at its last control tick.
    pub fn commanded_velocity(&self, id: u32) -> Option<f64> {
        self.slot(id).map(|s| s.law.v_cmd_mps)
    }
    /// The set point U of AV `id`, if it has one.
    pub fn set_point(&self, id: u32) -> Option<f64> {
        self.slot(id).and_then(|s| s.set_point.u_mps)
    }

    fn index_of(&self, id: u32) -> Option<usize> {
        let i = id.checked_sub(1)? as usize;
        (i < self.state.len()).then_some(i)
    }

    fn slot(&self, id: u32) -> Option<&AvSlot> {
        self.index_of(id)
            .and_then(|i| self.avs.slots.get(self.avs.slot_of[i]))
    }

    /// What observers learn before the first frame.
    pub fn run_info(&self) -> RunInfo<'_> {
        RunInfo {
            name: &self.name,
            seed: self.seed,
            road: self.road,
            ids: &self.state.ids,
            lengths_m: &self.state.length_m,
            roles: &self.state.roles,
            output_hz: self.output.hz,
            duration_s: self.duration_s(),
            frames: self.frames(),
            has_fuel: self.output.fuel.is_some(),
        }
    }

    /// Number of output frames of the whole run.
    pub fn frames(&self) -> u64 {
        self.output.frames
    }

    /// Sets the command of an AV under the `external` controller (m/s).
    pub fn set_external_command(&mut self, id: u32, v_cmd_mps: f64) -> Result<()> {
        let i = self
            .index_of(id)
            .ok_or_else(|| StopgoError::Invalid(format!("no vehicle {id}")))?;
        let k = self.avs.slot_of[i];
        if k == usize::MAX {
            return Err(StopgoError::Invalid(format!(
                "vehicle {id} is not an AV in this scenario"
            )));
        }
        if !(v_cmd_mps.is_finite() && v_cmd_mps >= 0.0) {
            return Err(StopgoError::Invalid(format!(
                "command must be >= 0 m/s, got {v_cmd_mps}"
            )));
        }
        match self.avs.slots[k].law.controller.as_mut() {
            Some(c)
                if c.name()
                    == <crate::control::laws::External as crate::control::laws::ControlLaw>::NAME =>
            {
                c.set_external_command(v_cmd_mps);
                Ok(())
            }
            _ => Err(StopgoError::Invalid(format!(
                "vehicle {id} is not under the external controller now"
            ))),
        }
    }

    /// Advances one step; the output ticks that fall in it go to `observers`.
    ///
    /// Driving a run step by step, call each observer's `start` with
    /// [`Sim::run_info`] first; [`Sim::run`] does all of that.
    pub fn step(&mut self, observers: &mut [&mut dyn Observer]) -> Result<()> {
        self.step_with(observers, true)
    }

    /// [`Sim::step`]; a one-pass step writes the gap and leader-speed views only with
    /// `write_views` (off for the steps of [`Sim::advance`] before its last, where nothing
    /// can read them).
    fn step_with(&mut self, observers: &mut [&mut dyn Observer], write_views: bool) -> Result<()> {
        if self.finished() {
            return Ok(());
        }
        let mut sw = Stopwatch::start(self.timings_enabled);
        let t = self.time_s();
        // The numeric guard, once a step: the state the last step left (a run that
        // fails here writes no file: its temporary output is removed). The fused
        // integrate pass has already checked it.
        if !self.state_finite {
            self.check_finite(t)?;
        }
        self.state_finite = false;
        stage_timeline(
            &mut self.timeline,
            &mut self.avs,
            &mut self.output,
            &self.state,
            t,
        );
        sw.lap(&mut self.timings, 0);
        // A collision that stops the run is looked for before the fused passes (unless the
        // last one-pass step saw every gap positive): the staged step then stops before
        // anything is written, as it always does.
        let fused = self.is_fused()
            && (self.collisions.policy == CollisionPolicy::Continue
                || self.gaps_positive
                || !pass::any_collision(
                    &self.state.x_m,
                    &self.state.length_m,
                    self.road.length_m(),
                ));
        self.gaps_positive = false;
        // Nothing between the stages (no AV, no frame due): one pass reads and writes the
        // state once.
        let one_pass =
            fused && self.avs.slots.is_empty() && (observers.is_empty() || !self.tick_due());
        if one_pass {
            self.one_pass(t, write_views)?;
            sw.lap(&mut self.timings, 3);
            // Only the output clock moves (no frame is due, or nobody watches): it reads
            // no state.
            self.observe(observers, false)?;
        } else {
            self.staged_or_fused(observers, t, fused, &mut sw)?;
        }
        self.clock.steps += 1;
        if self.finished() {
            let t_end = self.time_s();
            self.check_finite(t_end)?;
            self.state.sense(&self.road);
            stage_collisions(&mut self.collisions, &mut self.state, &self.road, t_end)?;
            self.observe(observers, true)?;
        }
        if self.timings_enabled {
            self.timings.steps += 1;
        }
        Ok(())
    }

    /// Stages sense to integrate, fused where they can be, with the AV and observe stages
    /// between.
    fn staged_or_fused(
        &mut self,
        observers: &mut [&mut dyn Observer],
        t: f64,
        fused: bool,
        sw: &mut Stopwatch,
    ) -> Result<()> {
        if fused {
            // Stages sense, collisions, humans and noise in one pass (timed as `humans`).
            self.drivers_pass(t)?;
            sw.lap(&mut self.timings, 3);
        } else {
            self.state.sense(&self.road);
            sw.lap(&mut self.timings, 1);
            stage_collisions(&mut self.collisions, &mut self.state, &self.road, t)?;
            sw.lap(&mut self.timings, 2);
            stage_humans(&mut self.humans, &mut self.state, t, self.clock.dt_s);
            sw.lap(&mut self.timings, 3);
            stage_noise(
                &mut self.noise,
                &self.humans,
                &mut self.state,
                self.clock.steps,
            );
            sw.lap(&mut self.timings, 4);
        }
        if !self.avs.slots.is_empty() {
            stage_av(
                &mut self.avs,
                &mut self.state,
                &self.noise.state,
                &self.road,
                t,
                self.clock.dt_s,
            );
        }
        sw.lap(&mut self.timings, 5);
        self.observe(observers, false)?;
        sw.lap(&mut self.timings, 6);
        if fused {
            self.integrate_pass();
        } else {
            stage_integrate(
                &mut self.state,
                &mut self.noise,
                &self.avs,
                self.clock.dt_s,
                self.clock.steps,
            );
        }
        sw.lap(&mut self.timings, 7);
        Ok(())
    }

    /// An output tick falls in this step (the observe stage would build a frame).
    fn tick_due(&self) -> bool {
        let t = self.time_s();
        let tick_t = self.output.next_tick as f64 / self.output.hz;
        tick_t < t + self.clock.dt_s - 1e-9 && tick_t <= self.duration_s() + 1e-9
    }

    /// The one-pass step ([`pass::OnePass`]): stages sense to noise and integrate.
    fn one_pass(&mut self, t: f64, write_views: bool) -> Result<()> {
        let n = self.state.len();
        if n == 0 {
            return Ok(());
        }
        let chunks = &self.chunks;
        let VehicleState {
            ids,
            length_m,
            x_m,
            v_mps,
            a_mps2,
            gap_m,
            v_lead_mps,
            ..
        } = &mut self.state;
        let seam_fix = drivers_inputs(
            x_m,
            v_mps,
            length_m,
            ids,
            &self.road,
            &self.humans,
            &self.noise,
            &self.collisions,
            self.clock.steps,
            t,
        )
        .vehicle_zero_fix();
        // Each chunk's last leader, as the step starts.
        let leader_after = |e: usize| {
            let e = if e < n { e } else { 0 };
            (x_m[e], v_mps[e])
        };
        let first = leader_after(n);
        let next: Vec<(f64, f64)> = if self.pool.is_some() && chunks.len() > 1 {
            chunks.iter().map(|&(_, e)| leader_after(e)).collect()
        } else {
            Vec::new()
        };
        let mut drivers = drivers_inputs(
            &[],
            &[],
            length_m,
            ids,
            &self.road,
            &self.humans,
            &self.noise,
            &self.collisions,
            self.clock.steps,
            t,
        );
        drivers.seam_fix = seam_fix;
        let one = pass::OnePass {
            drivers,
            dt_s: self.clock.dt_s,
            uniform_length_m: self.uniform_length_m,
            write_views,
        };
        let (mut finite, mut inner_positive) = (true, true);
        match &self.pool {
            Some(pool) if chunks.len() > 1 => {
                use rayon::prelude::*;
                let cols = [
                    &mut x_m[..],
                    &mut v_mps[..],
                    &mut gap_m[..],
                    &mut v_lead_mps[..],
                    &mut a_mps2[..],
                    &mut self.noise.state[..],
                ];
                let parts: Vec<_> = chunks
                    .iter()
                    .zip(next)
                    .zip(split_chunks(chunks, cols))
                    .collect();
                let one = &one;
                let reports = pool.install(|| {
                    parts
                        .into_par_iter()
                        .map(|((&(s, _), nx), [x, v, g, l, a, w])| {
                            one.run_chunk(s, x, v, nx, g, l, a, w)
                        })
                        .collect::<Vec<_>>()
                });
                for r in reports {
                    let (report, f, g) = r?;
                    self.collisions.records.extend(report.records);
                    finite &= f;
                    inner_positive &= g;
                }
            }
            _ => {
                // One thread: no lists (the step allocates nothing).
                let (report, f, g) = one.run_chunk(
                    0,
                    x_m,
                    v_mps,
                    first,
                    gap_m,
                    v_lead_mps,
                    a_mps2,
                    &mut self.noise.state,
                )?;
                self.collisions.records.extend(report.records);
                (finite, inner_positive) = (f, g);
            }
        }
        self.state_finite = finite;
        // The gaps the blocks could not see: each block's last vehicle (the ring's last
        // follows vehicle 0), as the sense stage computes them.
        if inner_positive {
            let st = &self.state;
            let ring = self.road.length_m();
            let positive = |g: f64| g > 0.0;
            self.gaps_positive = (BLOCK..n)
                .step_by(BLOCK)
                .all(|e| positive(st.x_m[e] - st.x_m[e - 1] - st.length_m[e]))
                && positive(st.x_m[0] + ring - st.x_m[n - 1] - st.length_m[0]);
        }
        Ok(())
    }

    /// Chunks of whole blocks, at most one per thread: `(start, end)` vehicle ranges.
    fn chunks_of(n: usize, threads: usize) -> Vec<(usize, usize)> {
        let blocks = n.div_ceil(BLOCK);
        let per = blocks.div_ceil(threads.max(1)).max(1) * BLOCK;
        (0..n).step_by(per).map(|s| (s, (s + per).min(n))).collect()
    }

    /// The fused stages sense, collisions, humans and noise ([`crate::engine::pass`]).
    fn drivers_pass(&mut self, t: f64) -> Result<()> {
        if self.state.len() == 0 {
            return Ok(());
        }
        let chunks = &self.chunks;
        let VehicleState {
            ids,
            length_m,
            x_m,
            v_mps,
            a_mps2,
            gap_m,
            v_lead_mps,
            ..
        } = &mut self.state;
        let mut pass = drivers_inputs(
            x_m,
            v_mps,
            length_m,
            ids,
            &self.road,
            &self.humans,
            &self.noise,
            &self.collisions,
            self.clock.steps,
            t,
        );
        pass.seam_fix = pass.vehicle_zero_fix();
        let reports = match &self.pool {
            Some(pool) if chunks.len() > 1 => {
                use rayon::prelude::*;
                let cols = [
                    &mut gap_m[..],
                    &mut v_lead_mps[..],
                    &mut a_mps2[..],
                    &mut self.noise.state[..],
                ];
                let parts: Vec<_> = chunks.iter().zip(split_chunks(chunks, cols)).collect();
                let pass = &pass;
                pool.install(|| {
                    parts
                        .into_par_iter()
                        .map(|(&(s, _), [g, l, a, w])| pass.run_chunk(s, g, l, a, w))
                        .collect::<Vec<_>>()
                })
            }
            _ => {
                // One thread: no lists (the step allocates nothing).
                let r = pass.run_chunk(0, gap_m, v_lead_mps, a_mps2, &mut self.noise.state)?;
                self.collisions.records.extend(r.records);
                for f in r.fixes {
                    self.state.x_m[f.vehicle] = f.x_m;
                    self.state.v_mps[f.vehicle] = f.v_mps;
                }
                return Ok(());
            }
        };
        for r in reports {
            let r = r?;
            self.collisions.records.extend(r.records);
            for f in r.fixes {
                self.state.x_m[f.vehicle] = f.x_m;
                self.state.v_mps[f.vehicle] = f.v_mps;
            }
        }
        Ok(())
    }

    /// The fused stage integrate, which also checks the new state is finite.
    fn integrate_pass(&mut self) {
        let dt = self.clock.dt_s;
        let per = self.chunks.first().map_or(BLOCK, |c| c.1 - c.0);
        let st = &mut self.state;
        self.state_finite = match &self.pool {
            Some(pool) if st.len() > per => {
                use rayon::prelude::*;
                pool.install(|| {
                    st.x_m
                        .par_chunks_mut(per)
                        .zip(st.v_mps.par_chunks_mut(per))
                        .zip(st.a_mps2.par_chunks(per))
                        .map(|((x, v), a)| pass::integrate_chunk(x, v, a, dt))
                        .reduce(|| true, |p, q| p & q)
                })
            }
            _ => pass::integrate_chunk(&mut st.x_m, &mut st.v_mps, &st.a_mps2, dt),
        };
    }

    /// The numeric guard: every position, speed and acceleration is finite, or the
    /// error names the first vehicle that is not, the time and the model or
    /// controller driving it.
    fn check_finite(&self, t: f64) -> Result<()> {
        let st = &self.state;
        let finite = |xs: &[f64]| xs.iter().all(|x| x.is_finite());
        if finite(&st.x_m) && finite(&st.v_mps) && finite(&st.a_mps2) {
            return Ok(());
        }
        for i in 0..st.len() {
            let (x, v, a) = (st.x_m[i], st.v_mps[i], st.a_mps2[i]);
            if x.is_finite() && v.is_finite() && a.is_finite() {
                continue;
            }
            let (quantity, value) = if !x.is_finite() {
                ("position_m", x)
            } else if !v.is_finite() {
                ("speed_mps", v)
            } else {
                ("accel_mps2", a)
            };
            let id = st.ids[i];
            let model = match self.controller_of(id) {
                "human" => self
                    .humans
                    .groups
                    .iter()
                    .find(|g| g.members().binary_search(&i).is_ok())
                    .map_or("human", |g| g.model_name()),
                law => law,
            };
            return Err(StopgoError::NonFinite {
                t_s: t,
                vehicle_id: id,
                model: model.to_string(),
                quantity,
                value,
            });
        }
        Ok(())
    }

    /// Advances `steps` steps (fewer at the end of the run), the output ticks that fall in
    /// them going to `observers`; returns the steps taken. The same trajectory as as many
    /// [`Sim::step`] calls, but only the last step writes the gaps ([`Sim::gaps_m`]) and
    /// leader speeds, which nothing can read between the steps: a step of a large ring then
    /// moves less memory. A collision that stops the run leaves the gaps of the state it
    /// stops at, as [`Sim::step`] does; a non-finite state that stops it (whose views are of
    /// no use) may leave the gaps and leader speeds of an earlier step than [`Sim::step`]
    /// would.
    pub fn advance(&mut self, steps: u64, observers: &mut [&mut dyn Observer]) -> Result<u64> {
        let first = self.clock.steps;
        let last = first.saturating_add(steps).min(self.clock.total_steps);
        while !self.finished() && self.clock.steps < last {
            let write_views = self.clock.steps + 1 >= last;
            self.step_with(observers, write_views)?;
        }
        Ok(self.clock.steps - first)
    }

    /// Runs to the end with `observers` watching; `progress` gets the fraction done now and then.
    pub fn run(
        &mut self,
        observers: &mut [&mut dyn Observer],
        progress: &mut dyn FnMut(f64),
    ) -> Result<RunOutcome> {
        self.run_loop(observers, progress, None)
    }

    /// [`Sim::run`] with `control` called before every step, to set the
    /// commands of AVs under the `external` controller ([`Sim::set_external_command`])
    /// from outside: a Python policy, a learned controller.
    pub fn run_controlled(
        &mut self,
        observers: &mut [&mut dyn Observer],
        progress: &mut dyn FnMut(f64),
        control: &mut dyn FnMut(&mut Sim) -> Result<()>,
    ) -> Result<RunOutcome> {
        self.run_loop(observers, progress, Some(control))
    }

    /// [`Sim::run_controlled`], or [`Sim::run`] without `control`: then nothing reads the
    /// views between steps, and the steps between progress reports go by [`Sim::advance`].
    fn run_loop(
        &mut self,
        observers: &mut [&mut dyn Observer],
        progress: &mut dyn FnMut(f64),
        mut control: Option<&mut Control<'_>>,
    ) -> Result<RunOutcome> {
        {
            let info = self.run_info();
            for o in observers.iter_mut() {
                o.start(&info)?;
            }
        }
        let every = (self.clock.total_steps / 200).max(1);
        while !self.finished() {
            match control.as_mut() {
                Some(control) => {
                    control(self)?;
                    self.step(observers)?;
                }
                None => {
                    let to_report = every - self.clock.steps % every;
                    self.advance(to_report, observers)?;
                }
            }
            if self.clock.steps.is_multiple_of(every) {
                progress(self.clock.steps as f64 / self.clock.total_steps as f64);
            }
        }
        let outcome = self.outcome();
        for o in observers.iter_mut() {
            o.finish(&outcome)?;
        }
        Ok(outcome)
    }

    /// Steps taken and collisions so far.
    pub fn outcome(&self) -> RunOutcome {
        RunOutcome {
            steps: self.clock.steps,
            collisions: self.collisions.records.clone(),
        }
    }

    /// The observe stage: hands out a frame for each output tick in [t, t + dt)
    /// (or exactly t at the end), built in the output's scratch buffers. With no
    /// observer the ticks pass unbuilt, so a later observer gets the frames from then on.
    fn observe(&mut self, observers: &mut [&mut dyn Observer], final_state: bool) -> Result<()> {
        let t = self.time_s();
        let dt = self.clock.dt_s;
        let end = self.duration_s();
        let frames = self.frames();
        let out = &mut self.output;
        let st = &self.state;
        loop {
            let tick_t = out.next_tick as f64 / out.hz;
            let in_step = if final_state {
                tick_t <= t + 1e-9
            } else {
                tick_t < t + dt - 1e-9
            };
            if !in_step || tick_t > end + 1e-9 {
                return Ok(());
            }
            if observers.is_empty() {
                out.next_tick += 1;
                continue;
            }
            let tau = if final_state {
                0.0
            } else {
                (tick_t - t).max(0.0)
            };
            pass::frame_state(
                &st.x_m, &st.v_mps, &st.a_mps2, tau, &mut out.x, &mut out.v, &mut out.a,
            );
            if !st.x_m.is_empty() {
                pass::gaps_of(&out.x, &st.length_m, self.road.length_m(), &mut out.gap);
            }
            if let Some(groups) = &out.fuel {
                for g in groups {
                    g.model
                        .rates_l_per_h(&g.members, &out.v, &out.a, &mut out.fuel_rate);
                }
            }
            // Commands and set points: only AVs have them (the rest stay NaN).
            for slot in &self.avs.slots {
                let law = Some(&slot.law).filter(|l| l.controller.is_some());
                out.v_cmd[slot.vehicle] = law.map_or(f64::NAN, |l| l.v_cmd_mps);
                out.u[slot.vehicle] = law.and_then(|l| l.u_mps).unwrap_or(f64::NAN);
            }
            let frame = Frame {
                t_s: tick_t,
                index: out.next_tick,
                last: out.next_tick + 1 >= frames,
                road: self.road,
                ids: &st.ids,
                lengths_m: &st.length_m,
                roles: &st.roles,
                distance_m: &out.x,
                speed_mps: &out.v,
                accel_mps2: &out.a,
                gap_m: &out.gap,
                fuel_l_per_h: &out.fuel_rate,
                controller: &out.controller,
                controller_names: &out.controller_names,
                v_cmd_mps: &out.v_cmd,
                u_mps: &out.u,
            };
            for o in observers.iter_mut() {
                o.observe(&frame)?;
            }
            out.next_tick += 1;
        }
    }
}

/// Splits each of the vehicle arrays `cols` at the chunks' bounds (consecutive ranges
/// from 0): per chunk, its piece of every array.
fn split_chunks<'a, const K: usize>(
    chunks: &[(usize, usize)],
    mut cols: [&'a mut [f64]; K],
) -> Vec<[&'a mut [f64]; K]> {
    chunks
        .iter()
        .map(|&(s, e)| {
            std::array::from_fn(|k| {
                let (head, tail) = std::mem::take(&mut cols[k]).split_at_mut(e - s);
                cols[k] = tail;
                head
            })
        })
        .collect()
}

/// What the fused passes read besides the arrays they write: positions and speeds
/// (empty for the one-pass step, which owns them chunk by chunk), lengths, ids, the
/// drivers, the noise and the collision policy at step `step`, time `t`.
#[allow(clippy::too_many_arguments)]
fn drivers_inputs<'a>(
    x_m: &'a [f64],
    v_mps: &'a [f64],
    length_m: &'a [f64],
    ids: &'a [u32],
    road: &Road,
    humans: &'a HumanDrivers,
    noise: &DriverNoise,
    collisions: &CollisionLog,
    step: u64,
    t: f64,
) -> DriversPass<'a> {
    let (rho, scale) = noise.stepper.coefficients();
    DriversPass {
        x_m,
        v_mps,
        length_m,
        ids,
        ring_m: road.length_m(),
        groups: &humans.groups,
        rho,
        scale,
        accel_noise: noise.stepper.is_accel_noise(),
        key: noise.key,
        step,
        accel_min: humans.accel_min,
        accel_max: humans.accel_max,
        policy: collisions.policy,
        t_s: t,
        seam_fix: None,
    }
}

/// Stage `timeline`: applies the events due at `t`.
fn stage_timeline(
    tl: &mut Timeline,
    avs: &mut AvStack,
    out: &mut Output,
    st: &VehicleState,
    t: f64,
) {
    while tl.next < tl.events.len() && tl.events[tl.next].spec.t_s <= t + 1e-9 {
        let ev = &tl.events[tl.next];
        tl.next += 1;
        for &i in &ev.targets {
            let k = avs.slot_of[i];
            if k == usize::MAX {
                continue;
            }
            let slot = &mut avs.slots[k];
            apply_event(slot, &ev.spec, st, t);
            out.controller[i] = out.intern(slot.law.name);
        }
    }
}

/// One event on one AV.
fn apply_event(slot: &mut AvSlot, e: &EventSpec, st: &VehicleState, t: f64) {
    let i = slot.vehicle;
    if let Some(u) = e.set_point_mps() {
        slot.set_point.u_mps = Some(u);
        slot.set_point.source = USource::Fixed;
    }
    if let Some(src) = e.u_source {
        slot.set_point.source = src;
    }
    if e.human {
        slot.law.controller = None;
        slot.law.name = "human";
    }
    if let Some(spec) = &e.controller {
        let law = &mut slot.law;
        let mut c = spec.build(law.control_dt_s);
        let (g, dv) = slot
            .sensor
            .estimate(st.gap_m[i], st.v_lead_mps[i] - st.v_mps[i]);
        let input = AvInput {
            t_s: t,
            dt_s: law.control_dt_s,
            v_av_mps: st.v_mps[i],
            gap_m: g,
            dv_mps: dv,
            v_lead_mps: st.v_mps[i] + dv,
            u_mps: slot.set_point.u_mps,
        };
        law.history.make_contiguous();
        c.activate(&input, law.history.as_slices().0);
        let low = &mut slot.low;
        low.plant.accel_mps2 = st.a_mps2[i];
        low.pid
            .preset(low.plant.spec.steady_pedal(st.v_mps[i]), st.v_mps[i]);
        low.pedal = low.pid.pedal;
        law.v_cmd_mps = st.v_mps[i];
        law.name = c.name();
        law.last_v_lead_mps = None;
        law.controller = Some(c);
    }
}

/// Stage `collisions`: a gap at or below zero ends the run or is resolved.
fn stage_collisions(
    log: &mut CollisionLog,
    st: &mut VehicleState,
    road: &Road,
    t: f64,
) -> Result<()> {
    let n = st.len();
    for i in 0..n {
        if st.gap_m[i] > 0.0 {
            continue;
        }
        let l = road.leader_of(i, n).unwrap_or(i);
        let rec = CollisionRecord {
            t_s: t,
            follower_id: st.ids[i],
            leader_id: st.ids[l],
            gap_m: st.gap_m[i],
        };
        match log.policy {
            CollisionPolicy::Stop => return Err(rec.into()),
            CollisionPolicy::Continue => {
                log.records.push(rec);
                let wrap = if l < i { road.length_m() } else { 0.0 };
                st.x_m[i] = st.x_m[l] + wrap - st.length_m[l] - 0.01;
                st.v_mps[i] = st.v_mps[i].min(st.v_mps[l]);
                st.gap_m[i] = 0.01;
            }
        }
    }
    Ok(())
}

/// Stage `humans`: every driver group writes its members' accelerations.
fn stage_humans(h: &mut HumanDrivers, st: &mut VehicleState, t: f64, dt: f64) {
    let inputs = DriverInputs {
        t_s: t,
        dt_s: dt,
        gap_m: &st.gap_m,
        v_mps: &st.v_mps,
        v_lead_mps: &st.v_lead_mps,
    };
    for g in &mut h.groups {
        g.accelerate(&inputs, &mut st.a_mps2);
    }
}

/// Stage `noise`: acceleration noise (vehicle `i`'s draw of step `step`), then the
/// human acceleration bounds.
fn stage_noise(noise: &mut DriverNoise, h: &HumanDrivers, st: &mut VehicleState, step: u64) {
    let (lo, hi) = (h.accel_min, h.accel_max);
    if noise.stepper.is_accel_noise() {
        let s = &noise.stepper;
        for (i, (a, w)) in st.a_mps2.iter_mut().zip(&mut noise.state).enumerate() {
            let z = counter_rng::normal(noise.key, STREAM_DRIVER_NOISE, i as u32, step);
            *a = (*a + s.accel_term(w, z)).clamp(lo, hi);
        }
    } else {
        for a in st.a_mps2.iter_mut() {
            *a = a.clamp(lo, hi);
        }
    }
}

/// Stage `av`: sensor, lap observer and set point, law, low-level controller and plant.
fn stage_av(
    avs: &mut AvStack,
    st: &mut VehicleState,
    noise_term: &[f64],
    road: &Road,
    t: f64,
    dt: f64,
) {
    let mean_speed = st.v_mps.iter().sum::<f64>() / st.len() as f64;
    let ring = road.length_m();
    for slot in &mut avs.slots {
        let i = slot.vehicle;
        let (v, gap, vl) = (st.v_mps[i], st.gap_m[i], st.v_lead_mps[i]);
        slot.sensor.observe(t, gap);
        // Lap observer (Experiment B's external observer).
        let sp = &mut slot.set_point;
        sp.lap_speed_integral += mean_speed * dt;
        let travelled = st.x_m[i] - st.x0_m[i];
        if travelled - sp.lap_start_distance_m >= ring {
            let dur = t - sp.lap_start_t_s;
            if dur > 0.0 {
                sp.last_lap_mean_mps = Some(sp.lap_speed_integral / dur);
            }
            sp.lap_start_t_s = t;
            sp.lap_start_distance_m += ring;
            sp.lap_speed_integral = 0.0;
        }
        let law = &mut slot.law;
        let low = &mut slot.low;
        let tick_due = t + 1e-9 >= law.next_control_tick as f64 * law.control_dt_s;
        if tick_due {
            while law.next_control_tick as f64 * law.control_dt_s <= t + 1e-9 {
                law.next_control_tick += 1;
            }
            if law.history_cap > 0 {
                law.history.push_back(v);
                if law.history.len() > law.history_cap {
                    law.history.pop_front();
                }
            }
            let u = match sp.source {
                USource::Fixed => sp.u_mps,
                USource::Observer => sp.last_lap_mean_mps.or(sp.u_mps).or(Some(mean_speed)),
            };
            law.u_mps = u;
            let (g, dv) = slot.sensor.estimate(gap, vl - v);
            let input = AvInput {
                t_s: t,
                dt_s: law.control_dt_s,
                v_av_mps: v,
                gap_m: g,
                dv_mps: dv,
                v_lead_mps: v + dv,
                u_mps: u,
            };
            if let Some(c) = law.controller.as_mut() {
                law.v_cmd_mps = c.command(&input).max(0.0);
                // Safe-speed layer under the law: the command never exceeds the safe
                // speed, and a vehicle already faster than it brakes fully.
                let mut unsafe_speed = false;
                let v_lead_sensed = v + dv;
                // The leader's sensed deceleration when it brakes hard (beyond
                // HARD_BRAKING_MPS2; 0 otherwise, so ordinary wave braking and sensor
                // jitter leave the cap as Gipps's).
                let a_lead = law.last_v_lead_mps.map_or(0.0, |p| {
                    let a = (v_lead_sensed - p) / law.control_dt_s;
                    if a < -HARD_BRAKING_MPS2 {
                        a
                    } else {
                        0.0
                    }
                });
                law.last_v_lead_mps = Some(v_lead_sensed);
                if avs.safe_reaction_s > 0.0 {
                    // A leader braking now is taken at the speed it will have when the
                    // AV's own brakes act (its reaction and brake lag later).
                    let v_lead_then = (v_lead_sensed + a_lead * avs.safe_horizon_s).max(0.0);
                    let cap = safe_speed_mps(
                        g,
                        v_lead_then,
                        avs.safe_reaction_s,
                        avs.plant_limits.0,
                        avs.safe_gap_m,
                    );
                    law.v_cmd_mps = law.v_cmd_mps.min(cap);
                    unsafe_speed = v > cap;
                }
                // Emergency braking under the law: time to collision too short.
                let closing = -dv;
                law.beyond_safe_speed = unsafe_speed;
                law.emergency = unsafe_speed
                    || (avs.aeb_ttc_s > 0.0 && closing > 0.0 && g < closing * avs.aeb_ttc_s);
                if c.actuation() == Actuation::Vehicle && !avs.ideal_actuation {
                    low.pedal = low.pid.update(v, law.v_cmd_mps, law.control_dt_s);
                    if law.emergency {
                        low.pedal = -100.0;
                    }
                }
            }
        }
        if let Some(c) = law.controller.as_ref() {
            st.a_mps2[i] = match c.actuation() {
                Actuation::Vehicle if avs.ideal_actuation && law.emergency => -avs.plant_limits.0,
                Actuation::Vehicle if avs.ideal_actuation => ((law.v_cmd_mps - v) / IDEAL_LAG_S)
                    .clamp(-avs.plant_limits.0, avs.plant_limits.1),
                Actuation::Vehicle => low.plant.step(low.pedal, v, dt),
                // The safe-speed layer under a driven law (Experiment B's trained driver):
                // beyond the safe speed the driver brakes as hard as they can, since the
                // proportional response to the capped command is far too gentle (at U of
                // 10-15 m/s it rear-ended braking leaders). Emergency braking by time to
                // collision stays the plant's.
                Actuation::Human { max_decel_mps2, .. } if law.beyond_safe_speed => -max_decel_mps2,
                Actuation::Human {
                    gain_per_s,
                    max_accel_mps2,
                    max_decel_mps2,
                    speedometer_resolution_mph,
                } => {
                    let v_read = speedometer_reading_mps(v, speedometer_resolution_mph);
                    (gain_per_s * (law.v_cmd_mps - v_read)).clamp(-max_decel_mps2, max_accel_mps2)
                        + noise_term[i]
                }
            };
        } else {
            low.plant.accel_mps2 = st.a_mps2[i];
        }
    }
}

/// Stage `integrate`: the ballistic update, then velocity-kick noise (vehicle `i`'s
/// draw of step `step`).
fn stage_integrate(
    st: &mut VehicleState,
    noise: &mut DriverNoise,
    avs: &AvStack,
    dt: f64,
    step: u64,
) {
    for ((x, v), a) in st.x_m.iter_mut().zip(&mut st.v_mps).zip(&st.a_mps2) {
        let (xn, vn) = crate::vehicle::advance(*x, *v, *a, dt);
        *x = xn;
        *v = vn;
    }
    if noise.stepper.is_velocity_kick() {
        for i in 0..st.len() {
            let automated = avs.slot_of[i] != usize::MAX
                && avs.slots[avs.slot_of[i]]
                    .law
                    .controller
                    .as_ref()
                    .is_some_and(|c| c.actuation() == Actuation::Vehicle);
            let z = counter_rng::normal(noise.key, STREAM_DRIVER_NOISE, i as u32, step);
            let kick = noise.stepper.velocity_kick(z);
            if !automated {
                st.v_mps[i] = (st.v_mps[i] + kick).max(0.0);
            }
        }
    }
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
            sc.road = Road::Ring {
                length_m: 2000.0 * 11.8,
            };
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
