//! The simulation engine: a fixed-step, ballistic, synchronous update of all
//! vehicles, humans and AVs in the same step.
//!
//! State is kept as a struct of arrays in driving order. The step allocates
//! nothing; humans are updated group by group (one dynamic call per model
//! group), AVs one by one (there are few). The engine can be driven step by
//! step from outside ([`Sim::step`], the accessors, [`Sim::set_external_command`])
//! or run to the end ([`Sim::run`]). A run is a pure function of the scenario
//! (its seed included).

use crate::controllers::{trained_human::speedometer_reading_mps, Actuation, AvInput, Controller};
use crate::error::{Result, StopgoError};
use crate::fuel::FuelModel;
use crate::lowlevel::{Plant, TwoModePid};
use crate::models::DriverGroup;
use crate::noise::NoiseStepper;
use crate::road::Road;
use crate::scenario::{CollisionPolicy, EventSpec, Fleet, Scenario, StartKind, USource};
use crate::sensing::GapSensor;
use crate::trajectory::{Role, Row, Trajectory};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use std::collections::VecDeque;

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

/// What a finished run reports besides its trajectory.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunOutcome {
    /// Steps taken.
    pub steps: u64,
    /// Collisions (only with `on_collision = "continue"`; otherwise the run errs).
    pub collisions: Vec<CollisionRecord>,
}

/// Speed history kept for controllers that average over it (seconds).
const HISTORY_S: f64 = 120.0;
/// Time constant of the ideal actuation, s.
const IDEAL_LAG_S: f64 = 0.5;

struct AvSlot {
    vehicle: usize,
    controller: Option<Box<dyn Controller>>,
    controller_name: &'static str,
    sensor: GapSensor,
    pid: TwoModePid,
    plant: Plant,
    pedal: f64,
    control_dt_s: f64,
    next_control_tick: u64,
    v_cmd_mps: f64,
    u_mps: Option<f64>,
    u_source: USource,
    history: VecDeque<f64>,
    history_cap: usize,
    lap_start_t_s: f64,
    lap_start_distance_m: f64,
    lap_speed_integral: f64,
    last_lap_mean_mps: Option<f64>,
}

/// A running simulation.
pub struct Sim {
    name: String,
    road: Road,
    n: usize,
    dt_s: f64,
    steps: u64,
    total_steps: u64,
    ids: Vec<u32>,
    len_m: Vec<f64>,
    x0_m: Vec<f64>,
    x_m: Vec<f64>,
    v_mps: Vec<f64>,
    a_mps2: Vec<f64>,
    gap_m: Vec<f64>,
    v_lead_mps: Vec<f64>,
    noise_term: Vec<f64>,
    groups: Vec<Box<dyn DriverGroup>>,
    noise: NoiseStepper,
    noise_state: Vec<f64>,
    rngs: Vec<ChaCha8Rng>,
    accel_min: f64,
    accel_max: f64,
    avs: Vec<AvSlot>,
    av_of: Vec<usize>,
    events: Vec<EventSpec>,
    next_event: usize,
    ideal_actuation: bool,
    aeb_ttc_s: f64,
    plant_limits: (f64, f64),
    policy: CollisionPolicy,
    collisions: Vec<CollisionRecord>,
    output_hz: f64,
    next_output_tick: u64,
    fuel: Option<Vec<Box<dyn FuelModel>>>,
    xs_scratch: Vec<f64>,
    vs_scratch: Vec<f64>,
    gs_scratch: Vec<f64>,
    vl_scratch: Vec<f64>,
    controller_index: Vec<u16>,
    roles: Vec<Role>,
}

fn stream(seed: u64, id: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(id);
    r
}

/// Ballistic advance by `tau` with v >= 0: returns (x, v).
#[inline]
fn advance(x: f64, v: f64, a: f64, tau: f64) -> (f64, f64) {
    let vn = v + a * tau;
    if vn >= 0.0 {
        (x + v * tau + 0.5 * a * tau * tau, vn)
    } else {
        (x - v * v / (2.0 * a), 0.0)
    }
}

impl Sim {
    /// Builds the simulation of a validated scenario.
    pub fn new(sc: &Scenario) -> Result<Sim> {
        sc.validate(&sc.name)?;
        let n = sc.vehicles.count;
        let ring = sc.road.length_m();
        let lengths = sc.lengths_m();
        let ids = sc.vehicle_ids();
        let dt = sc.step_s;
        let seed = sc.seed;

        // Human drivers: one group (one model) today; heterogeneity per driver.
        let mut het_rng = stream(seed, 1 << 40);
        let spread = sc.human.heterogeneity;
        let mut factor = move || {
            if spread == 0.0 {
                1.0
            } else {
                let z: f64 = het_rng.sample(StandardNormal);
                1.0 + spread * z.clamp(-2.0, 2.0)
            }
        };
        let group = sc.human.model.build_group(n, (0..n).collect(), &mut factor);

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
                let v = (0..n).map(|i| group.equilibrium_speed_of(i, g)).collect();
                (x, v)
            }
            StartKind::Explicit => (
                sc.vehicles.positions_m.clone().unwrap_or_default(),
                sc.vehicles.speeds_mps.clone().unwrap_or_default(),
            ),
        };
        x[0] += sc.vehicles.perturbation_m;

        // AV slots for every vehicle some event automates.
        let mut av_of = vec![usize::MAX; n];
        let mut avs = Vec::new();
        for id in sc.av_ids() {
            let i = (id - 1) as usize;
            av_of[i] = avs.len();
            let control_dt = 1.0 / sc.av.lowlevel.rate_hz;
            let cap = (HISTORY_S / control_dt) as usize;
            avs.push(AvSlot {
                vehicle: i,
                controller: None,
                controller_name: "human",
                sensor: GapSensor::new(sc.av.sensing, stream(seed, (1 << 32) + i as u64)),
                pid: TwoModePid::new(sc.av.lowlevel),
                plant: Plant::new(sc.av.plant),
                pedal: 0.0,
                control_dt_s: control_dt,
                next_control_tick: 0,
                v_cmd_mps: 0.0,
                u_mps: None,
                u_source: USource::Fixed,
                history: VecDeque::with_capacity(cap + 1),
                history_cap: cap,
                lap_start_t_s: 0.0,
                lap_start_distance_m: 0.0,
                lap_speed_integral: 0.0,
                last_lap_mean_mps: None,
            });
        }
        let roles = (0..n)
            .map(|i| {
                if av_of[i] != usize::MAX {
                    Role::Av
                } else {
                    Role::Human
                }
            })
            .collect();
        let fuel = sc.fuel.build(
            &ids,
            sc.vehicles.fleet == Some(Fleet::Paper) && sc.vehicles.lengths_m.is_none(),
        );
        let total_steps = (sc.duration_s / dt).round().max(1.0) as u64;
        let mut sim = Sim {
            name: sc.name.clone(),
            road: sc.road,
            n,
            dt_s: dt,
            steps: 0,
            total_steps,
            ids,
            len_m: lengths,
            x0_m: x.clone(),
            x_m: x,
            v_mps: v,
            a_mps2: vec![0.0; n],
            gap_m: vec![0.0; n],
            v_lead_mps: vec![0.0; n],
            noise_term: vec![0.0; n],
            groups: vec![group],
            noise: NoiseStepper::new(sc.noise, dt),
            noise_state: vec![0.0; n],
            rngs: (0..n).map(|i| stream(seed, i as u64)).collect(),
            accel_min: sc.human.min_accel_mps2.unwrap_or(f64::NEG_INFINITY),
            accel_max: sc.human.max_accel_mps2.unwrap_or(f64::INFINITY),
            avs,
            av_of,
            events: sc.events.clone(),
            next_event: 0,
            ideal_actuation: sc.av.ideal_actuation,
            aeb_ttc_s: sc.av.aeb_ttc_s,
            plant_limits: (sc.av.plant.full_brake_mps2, sc.av.plant.full_throttle_mps2),
            policy: sc.on_collision,
            collisions: Vec::new(),
            output_hz: sc.output_hz,
            next_output_tick: 0,
            fuel,
            xs_scratch: vec![0.0; n],
            vs_scratch: vec![0.0; n],
            gs_scratch: vec![0.0; n],
            vl_scratch: vec![0.0; n],
            controller_index: vec![0; n],
            roles,
        };
        sim.road.compute_gaps(
            &sim.x_m,
            &sim.v_mps,
            &sim.len_m,
            &mut sim.gap_m,
            &mut sim.v_lead_mps,
        );
        Ok(sim)
    }

    /// Scenario name.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// Current time in s.
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.dt_s
    }
    /// Duration of the scenario in s.
    pub fn duration_s(&self) -> f64 {
        self.total_steps as f64 * self.dt_s
    }
    /// True once the scenario's duration is reached.
    pub fn finished(&self) -> bool {
        self.steps >= self.total_steps
    }
    /// The road.
    pub fn road(&self) -> Road {
        self.road
    }
    /// Vehicle ids in driving order.
    pub fn vehicle_ids(&self) -> &[u32] {
        &self.ids
    }
    /// Vehicle lengths in m.
    pub fn lengths_m(&self) -> &[f64] {
        &self.len_m
    }
    /// Front-bumper positions (unwrapped) in m.
    pub fn positions_m(&self) -> &[f64] {
        &self.x_m
    }
    /// Speeds in m/s.
    pub fn speeds_mps(&self) -> &[f64] {
        &self.v_mps
    }
    /// Accelerations applied in the last step, m/s^2.
    pub fn accels_mps2(&self) -> &[f64] {
        &self.a_mps2
    }
    /// Gaps to the leaders in m (as of the last step's start).
    pub fn gaps_m(&self) -> &[f64] {
        &self.gap_m
    }
    /// Collisions recorded so far.
    pub fn collisions(&self) -> &[CollisionRecord] {
        &self.collisions
    }
    /// Name of the controller driving vehicle `id` ("human" when manual).
    pub fn controller_of(&self, id: u32) -> &'static str {
        self.index_of(id)
            .and_then(|i| self.avs.get(self.av_of[i]))
            .map(|s| s.controller_name)
            .unwrap_or("human")
    }
    /// The commanded velocity of AV `id` at its last control tick.
    pub fn commanded_velocity(&self, id: u32) -> Option<f64> {
        self.index_of(id)
            .and_then(|i| self.avs.get(self.av_of[i]))
            .map(|s| s.v_cmd_mps)
    }

    fn index_of(&self, id: u32) -> Option<usize> {
        let i = id.checked_sub(1)? as usize;
        (i < self.n).then_some(i)
    }

    /// Sets the command of an AV under the `external` controller (m/s).
    pub fn set_external_command(&mut self, id: u32, v_cmd_mps: f64) -> Result<()> {
        let i = self
            .index_of(id)
            .ok_or_else(|| StopgoError::Invalid(format!("no vehicle {id}")))?;
        let k = self.av_of[i];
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
        match self.avs[k].controller.as_mut() {
            Some(c) if c.name() == "external" => {
                c.set_external_command(v_cmd_mps);
                Ok(())
            }
            _ => Err(StopgoError::Invalid(format!(
                "vehicle {id} is not under the external controller now"
            ))),
        }
    }

    fn apply_events(&mut self) {
        let t = self.time_s();
        while self.next_event < self.events.len() && self.events[self.next_event].t_s <= t + 1e-9 {
            let e = self.events[self.next_event].clone();
            self.next_event += 1;
            let i = (e.vehicle - 1) as usize;
            let k = self.av_of[i];
            if k == usize::MAX {
                continue;
            }
            let slot = &mut self.avs[k];
            if let Some(u) = e.set_point_mps() {
                slot.u_mps = Some(u);
                slot.u_source = USource::Fixed;
            }
            if let Some(src) = e.u_source {
                slot.u_source = src;
            }
            if e.human {
                slot.controller = None;
                slot.controller_name = "human";
            }
            if let Some(spec) = &e.controller {
                let mut c = spec.build(slot.control_dt_s);
                let (g, dv) = slot
                    .sensor
                    .estimate(self.gap_m[i], self.v_lead_mps[i] - self.v_mps[i]);
                let input = AvInput {
                    t_s: t,
                    dt_s: slot.control_dt_s,
                    v_av_mps: self.v_mps[i],
                    gap_m: g,
                    dv_mps: dv,
                    v_lead_mps: self.v_mps[i] + dv,
                    u_mps: slot.u_mps,
                };
                slot.history.make_contiguous();
                c.activate(&input, slot.history.as_slices().0);
                slot.plant.accel_mps2 = self.a_mps2[i];
                slot.pid
                    .preset(slot.plant.spec.steady_pedal(self.v_mps[i]), self.v_mps[i]);
                slot.pedal = slot.pid.pedal;
                slot.v_cmd_mps = self.v_mps[i];
                slot.controller_name = c.name();
                slot.controller = Some(c);
            }
        }
    }

    fn check_collisions(&mut self) -> Result<()> {
        for i in 0..self.n {
            if self.gap_m[i] <= 0.0 {
                let l = self.road.leader_of(i, self.n).unwrap_or(i);
                let rec = CollisionRecord {
                    t_s: self.time_s(),
                    follower_id: self.ids[i],
                    leader_id: self.ids[l],
                    gap_m: self.gap_m[i],
                };
                match self.policy {
                    CollisionPolicy::Stop => {
                        return Err(StopgoError::Collision {
                            t_s: rec.t_s,
                            follower_id: rec.follower_id,
                            leader_id: rec.leader_id,
                            gap_m: rec.gap_m,
                        })
                    }
                    CollisionPolicy::Continue => {
                        self.collisions.push(rec);
                        let wrap = if l < i { self.road.length_m() } else { 0.0 };
                        self.x_m[i] = self.x_m[l] + wrap - self.len_m[l] - 0.01;
                        self.v_mps[i] = self.v_mps[i].min(self.v_mps[l]);
                        self.gap_m[i] = 0.01;
                    }
                }
            }
        }
        Ok(())
    }

    fn av_control(&mut self, mean_speed: f64) {
        let t = self.time_s();
        let dt = self.dt_s;
        let ring = self.road.length_m();
        for slot in &mut self.avs {
            let i = slot.vehicle;
            let (v, gap, vl) = (self.v_mps[i], self.gap_m[i], self.v_lead_mps[i]);
            slot.sensor.observe(t, gap);
            // Lap observer (Experiment B's external observer).
            slot.lap_speed_integral += mean_speed * dt;
            let travelled = self.x_m[i] - self.x0_m[i];
            if travelled - slot.lap_start_distance_m >= ring {
                let dur = t - slot.lap_start_t_s;
                if dur > 0.0 {
                    slot.last_lap_mean_mps = Some(slot.lap_speed_integral / dur);
                }
                slot.lap_start_t_s = t;
                slot.lap_start_distance_m += ring;
                slot.lap_speed_integral = 0.0;
            }
            let tick_due = t + 1e-9 >= slot.next_control_tick as f64 * slot.control_dt_s;
            if tick_due {
                while slot.next_control_tick as f64 * slot.control_dt_s <= t + 1e-9 {
                    slot.next_control_tick += 1;
                }
                slot.history.push_back(v);
                if slot.history.len() > slot.history_cap {
                    slot.history.pop_front();
                }
                let u = match slot.u_source {
                    USource::Fixed => slot.u_mps,
                    USource::Observer => slot.last_lap_mean_mps.or(slot.u_mps).or(Some(mean_speed)),
                };
                let (g, dv) = slot.sensor.estimate(gap, vl - v);
                let input = AvInput {
                    t_s: t,
                    dt_s: slot.control_dt_s,
                    v_av_mps: v,
                    gap_m: g,
                    dv_mps: dv,
                    v_lead_mps: v + dv,
                    u_mps: u,
                };
                if let Some(c) = slot.controller.as_mut() {
                    slot.v_cmd_mps = c.command(&input).max(0.0);
                    if c.actuation() == Actuation::Vehicle && !self.ideal_actuation {
                        slot.pedal = slot.pid.update(v, slot.v_cmd_mps, slot.control_dt_s);
                        // Emergency braking under the law: time to collision too short.
                        let closing = -dv;
                        if self.aeb_ttc_s > 0.0 && closing > 0.0 && g < closing * self.aeb_ttc_s {
                            slot.pedal = -100.0;
                        }
                    }
                }
            }
            if let Some(c) = slot.controller.as_ref() {
                self.a_mps2[i] = match c.actuation() {
                    Actuation::Vehicle if self.ideal_actuation => ((slot.v_cmd_mps - v)
                        / IDEAL_LAG_S)
                        .clamp(-self.plant_limits.0, self.plant_limits.1),
                    Actuation::Vehicle => slot.plant.step(slot.pedal, v, dt),
                    Actuation::Human {
                        gain_per_s,
                        max_accel_mps2,
                        max_decel_mps2,
                        speedometer_resolution_mph,
                    } => {
                        let v_read = speedometer_reading_mps(v, speedometer_resolution_mph);
                        (gain_per_s * (slot.v_cmd_mps - v_read))
                            .clamp(-max_decel_mps2, max_accel_mps2)
                            + self.noise_term[i]
                    }
                };
            } else {
                slot.plant.accel_mps2 = self.a_mps2[i];
            }
        }
    }

    /// Recomputes every gap and leader speed from the positions, then checks for collisions.
    fn update_gaps(&mut self) -> Result<()> {
        self.road.compute_gaps(
            &self.x_m,
            &self.v_mps,
            &self.len_m,
            &mut self.gap_m,
            &mut self.v_lead_mps,
        );
        self.check_collisions()
    }

    /// Advances one step; with a recorder, appends the output samples that fall in it.
    pub fn step(&mut self, mut recorder: Option<&mut Trajectory>) -> Result<()> {
        if self.finished() {
            return Ok(());
        }
        self.apply_events();
        self.update_gaps()?;
        for g in &self.groups {
            g.accelerate(&self.gap_m, &self.v_mps, &self.v_lead_mps, &mut self.a_mps2);
        }
        let accel_noise = self.noise.is_accel_noise();
        for i in 0..self.n {
            let w = if accel_noise {
                self.noise
                    .accel_term(&mut self.noise_state[i], &mut self.rngs[i])
            } else {
                0.0
            };
            self.noise_term[i] = w;
            self.a_mps2[i] = (self.a_mps2[i] + w).clamp(self.accel_min, self.accel_max);
        }
        if !self.avs.is_empty() {
            let mean = self.v_mps.iter().sum::<f64>() / self.n as f64;
            self.av_control(mean);
        }
        if let Some(rec) = recorder.as_deref_mut() {
            self.record(rec, false);
        }
        for i in 0..self.n {
            let (x, v) = advance(self.x_m[i], self.v_mps[i], self.a_mps2[i], self.dt_s);
            self.x_m[i] = x;
            self.v_mps[i] = v;
        }
        if self.noise.is_velocity_kick() {
            for i in 0..self.n {
                let automated = self.av_of[i] != usize::MAX
                    && self.avs[self.av_of[i]]
                        .controller
                        .as_ref()
                        .is_some_and(|c| c.actuation() == Actuation::Vehicle);
                let kick = self.noise.velocity_kick(&mut self.rngs[i]);
                if !automated {
                    self.v_mps[i] = (self.v_mps[i] + kick).max(0.0);
                }
            }
        }
        self.steps += 1;
        if self.finished() {
            self.update_gaps()?;
            if let Some(rec) = recorder {
                self.record(rec, true);
            }
        }
        Ok(())
    }

    /// Runs to the end; `progress` gets the fraction done now and then.
    pub fn run(
        &mut self,
        mut recorder: Option<&mut Trajectory>,
        progress: &mut dyn FnMut(f64),
    ) -> Result<RunOutcome> {
        if let Some(r) = recorder.as_deref_mut() {
            let samples = (self.duration_s() * self.output_hz) as usize + 1;
            r.reserve(samples * self.n);
        }
        let every = (self.total_steps / 200).max(1);
        while !self.finished() {
            self.step(recorder.as_deref_mut())?;
            if self.steps.is_multiple_of(every) {
                progress(self.steps as f64 / self.total_steps as f64);
            }
        }
        Ok(RunOutcome {
            steps: self.steps,
            collisions: self.collisions.clone(),
        })
    }

    /// Appends samples at the output ticks in [t, t + dt) (or exactly t at the end).
    fn record(&mut self, rec: &mut Trajectory, final_state: bool) {
        let t = self.time_s();
        for k in 0..self.avs.len() {
            let i = self.avs[k].vehicle;
            self.controller_index[i] = rec.intern_controller(self.avs[k].controller_name);
        }
        loop {
            let tick_t = self.next_output_tick as f64 / self.output_hz;
            let in_step = if final_state {
                tick_t <= t + 1e-9
            } else {
                tick_t < t + self.dt_s - 1e-9
            };
            if !in_step || tick_t > self.duration_s() + 1e-9 {
                break;
            }
            let tau = if final_state {
                0.0
            } else {
                (tick_t - t).max(0.0)
            };
            for i in 0..self.n {
                let (x, v) = advance(self.x_m[i], self.v_mps[i], self.a_mps2[i], tau);
                self.xs_scratch[i] = x;
                self.vs_scratch[i] = v;
            }
            self.road.compute_gaps(
                &self.xs_scratch,
                &self.vs_scratch,
                &self.len_m,
                &mut self.gs_scratch,
                &mut self.vl_scratch,
            );
            for i in 0..self.n {
                let v = self.vs_scratch[i];
                let a = if v <= 0.0 && self.a_mps2[i] < 0.0 {
                    0.0
                } else {
                    self.a_mps2[i]
                };
                let l = self.road.leader_of(i, self.n);
                let f = self.road.follower_of(i, self.n);
                let fuel = self
                    .fuel
                    .as_ref()
                    .map(|m| m[i].rate_l_per_h(v, a))
                    .unwrap_or(f64::NAN);
                rec.push(&Row {
                    veh_id: self.ids[i],
                    length_m: self.len_m[i],
                    timestamp_s: tick_t,
                    distance_m: self.xs_scratch[i],
                    velocity_mps: v,
                    acceleration_mps2: a,
                    leader_id: l.map(|l| self.ids[l]),
                    leader_gap_m: self.gs_scratch[i],
                    follower_id: f.map(|f| self.ids[f]),
                    follower_gap_m: f.map(|f| self.gs_scratch[f]).unwrap_or(f64::NAN),
                    fuel_rate_l_per_h: fuel,
                    role: self.roles[i],
                    controller: self.controller_index[i],
                    position_m: self.road.wrap(self.xs_scratch[i]),
                });
            }
            self.next_output_tick += 1;
        }
    }
}
