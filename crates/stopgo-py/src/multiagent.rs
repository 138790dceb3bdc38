//! `MultiAgentCore`: the core of `stopgo.multiagent` (a PettingZoo `ParallelEnv`), one
//! agent per AV of any scenario: rings, open roads whose inflow brings AVs, and any road
//! whose vehicles the engine keeps in its state arrays.
//!
//! Each episode is one [`Sim`] of the scenario. Its AVs drive under the scenario's own
//! timeline through the warm-up, then every one takes the agent's commands through the
//! `external` law (the scenario's events from then on are dropped); an open road's
//! arriving AVs (`inflow.av_share`) enter under it. The agents are the AVs on the road,
//! found by their role in the state arrays and kept by id, so vehicles that enter, leave
//! or change places in the arrays only change which rows a step returns. Each agent's gap
//! and leader speed go through a [`GapSensor`] of its own (the scenario's AV sensing
//! settings, as `Platoon-v0`'s), or are the true state. One joint step is one call:
//! actions in, arrays of every agent's observation, reward and ends out.

use crate::convert::scenario;
use crate::py_err;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;
use stopgo_core::control::laws::{ControllerSpec, ExternalParams};
use stopgo_core::control::sensing::{GapSensor, SensingSpec};
use stopgo_core::engine::{IDEAL_LAG_S, NO_LEADER_SENSED_GAP_M};
use stopgo_core::scenario::inflow::{Arrivals, Demand};
use stopgo_core::scenario::{EventSpec, Fleet, Placement, USource};
use stopgo_core::vehicle::fuel::FuelModel;
use stopgo_core::vehicle::Role;
use stopgo_core::{Scenario, Sim, StopgoError};

/// The default scenario's base: `ring-large` (its density, OV-FTL drivers with noise, one
/// FollowerStopper AV per 22) resized to [`DEFAULT_VEHICLES`] vehicles.
pub const DEFAULT_SCENARIO: &str = "ring-large";
/// Vehicles of the default ring: 220, so 10 AVs on 2,600 m.
pub const DEFAULT_VEHICLES: usize = 220;

/// Normalization scales of the observation (with `normalize`), as `Platoon-v0`'s.
const V_SCALE_MPS: f64 = 30.0;
const GAP_SCALE_M: f64 = 100.0;
/// The observation's bound on speeds, m/s (a recorded leader's series is checked to it).
const V_MAX_OBS_MPS: f64 = 100.0;

#[derive(Clone, Copy, PartialEq)]
enum ActionMode {
    Velocity,
    Accel,
}

/// Who drives the AVs after the warm-up.
#[derive(Clone, Copy, PartialEq)]
enum AvMode {
    /// The agents, through the `external` law.
    Rl,
    /// The humans' model (the AVs return to human driving); actions are ignored.
    Human,
    /// One of stopgo's laws; actions are ignored.
    Law(ControllerSpec),
}

/// Everything that is the same for every episode.
struct Config {
    base: Scenario,
    warmup_steps: u64,
    horizon_steps: u64,
    action: ActionMode,
    v_max_mps: f64,
    a_max_mps2: f64,
    normalize: bool,
    max_gap_m: f64,
    w_speed: f64,
    w_accel: f64,
    w_fuel: f64,
    local: bool,
    collision_penalty: f64,
    safe_speed: bool,
    threads: usize,
    paper_fleet: bool,
    mode: AvMode,
    av_u_mps: Option<f64>,
    /// Whether the gap and leader speed go through the agents' sensors (`observe="sensed"`).
    sensed: bool,
    /// The sensors' settings: the scenario's `av.sensing`, sampled at most once a step.
    sensing: SensingSpec,
}

/// One agent: its AV's id, its index in the state arrays now, its last observation and
/// its gap sensor (with `observe="sensed"`).
struct Agent {
    id: u32,
    idx: usize,
    obs: [f64; 3],
    sensor: Option<GapSensor>,
}

struct Episode {
    sim: Sim,
    /// The live agents, by increasing id.
    agents: Vec<Agent>,
    steps: u64,
    done: bool,
    rng: ChaCha8Rng,
    /// The episode's scenario seed (drawn from `rng`'s stream): the agents' sensors draw
    /// their noise from its streams, one per vehicle id.
    seed: u64,
    /// Fuel models of the vehicles `fuel_ids` (index-aligned), rebuilt when they change.
    fuel_ids: Vec<u32>,
    fuel: Vec<Box<dyn FuelModel>>,
}

/// Every lane's vehicles by position now, to find each vehicle's leader on its own lane
/// after a step. Written when the state's `gap_m` and `v_lead_mps` on several lanes were
/// those the step sensed before its lane changes. The engine now senses the lanes again at
/// the step's end, and the two agree bit for bit but where this finds no vehicle ahead on
/// the lane and the state still gives one a few hundred metres on (5 of 44,453 readings
/// over a lane-drop and a two-lane ring episode): kept, so the true observation is the
/// one it was.
struct LaneLeaders {
    /// Per lane: `(position on the road, index)`, by position.
    lanes: Vec<Vec<(f64, usize)>>,
}

impl LaneLeaders {
    /// `None` on a one-lane road (the state's gaps are its leaders').
    fn of(sim: &Sim) -> Option<Self> {
        let col = sim.lanes_of()?;
        let road = sim.road();
        let x = &sim.state().x_m;
        let n_lanes = col.iter().map(|&l| l as usize + 1).max().unwrap_or(1);
        let mut lanes = vec![Vec::new(); n_lanes];
        for (i, &l) in col.iter().enumerate() {
            lanes[l as usize].push((road.wrap(x[i]), i));
        }
        for l in &mut lanes {
            l.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        }
        Some(LaneLeaders { lanes })
    }

    /// Vehicle `i`'s gap to its leader on its lane now and the leader's speed (an
    /// infinite gap with no leader).
    fn gap_and_speed(&self, sim: &Sim, i: usize) -> (f64, f64) {
        let st = sim.state();
        let road = sim.road();
        let lane = sim.lanes_of().map_or(0, |c| c[i] as usize);
        let order = &self.lanes[lane];
        let xi = road.wrap(st.x_m[i]);
        let k = order.partition_point(|&(x, j)| (x, j) <= (xi, i));
        let j = match order.get(k) {
            Some(&(_, j)) => j,
            None if road.is_ring() => order[0].1,
            None => return (f64::INFINITY, st.v_mps[i]),
        };
        let mut d = road.wrap(st.x_m[j] - st.x_m[i]);
        if j == i {
            d = road.length_m();
        }
        (d - st.length_m[j], st.v_mps[j])
    }
}

/// The AVs on the road now as `(id, index)`, by increasing id.
pub(crate) fn av_ids_and_indices(sim: &Sim) -> Vec<(u32, usize)> {
    let mut out: Vec<(u32, usize)> = sim
        .roles()
        .iter()
        .zip(sim.vehicle_ids())
        .enumerate()
        .filter(|(_, (r, _))| **r == Role::Av)
        .map(|(i, (_, id))| (*id, i))
        .collect();
    out.sort_unstable_by_key(|a| a.0);
    out
}

impl Config {
    /// Vehicle `i`'s true gap and leader speed as the observation reads them (an infinite
    /// gap without a leader), and the time they belong to. On one lane the state's, which
    /// the step sensed at its start (before the move), so one step before now; on several
    /// lanes the leader on the vehicle's lane from the positions now.
    fn true_gap(&self, sim: &Sim, lanes: Option<&LaneLeaders>, i: usize) -> (f64, f64, f64) {
        match lanes {
            Some(l) => {
                let (g, vl) = l.gap_and_speed(sim, i);
                (g, vl, sim.time_s())
            }
            None => {
                let st = sim.state();
                (
                    st.gap_m[i],
                    st.v_lead_mps[i],
                    sim.time_s() - self.base.step_s,
                )
            }
        }
    }

    /// A new sensor for the AV `id` of the episode of `seed`: its noise from the AV's own
    /// sensor stream of the seed (as `stopgo.run`'s sensed observations).
    fn sensor(&self, seed: u64, id: u32) -> GapSensor {
        let k = stopgo_core::random::AV_SENSOR + u64::from(id.saturating_sub(1));
        GapSensor::new(self.sensing, stopgo_core::random::stream(seed, k))
    }

    /// An agent's sensor as it appears: with `observe="sensed"`, a new one.
    fn new_sensor(&self, seed: u64, id: u32) -> Option<GapSensor> {
        self.sensed.then(|| self.sensor(seed, id))
    }

    /// Offers vehicle `i`'s true gap to its sensor (without a leader the sensor's range,
    /// [`NO_LEADER_SENSED_GAP_M`], as the engine's AV sensors read); returns the gap and
    /// leader speed it was offered.
    fn feed(
        &self,
        sim: &Sim,
        lanes: Option<&LaneLeaders>,
        i: usize,
        s: &mut GapSensor,
    ) -> (f64, f64) {
        let (g, vl, t) = self.true_gap(sim, lanes, i);
        let (g, vl) = if g.is_finite() {
            (g, vl)
        } else {
            (NO_LEADER_SENSED_GAP_M, sim.state().v_mps[i])
        };
        s.observe(t, g);
        (g, vl)
    }

    /// Vehicle `i`'s observation; with a sensor, the gap it has now is offered to it first
    /// and the gap and leader speed (the AV's own plus the sensed dv) are its estimate.
    fn obs(
        &self,
        sim: &Sim,
        lanes: Option<&LaneLeaders>,
        i: usize,
        sensor: Option<&mut GapSensor>,
    ) -> [f64; 3] {
        let st = sim.state();
        let v = st.v_mps[i].clamp(0.0, V_MAX_OBS_MPS);
        let (g, vl) = match sensor {
            Some(s) => {
                let (g, vl) = self.feed(sim, lanes, i, s);
                let v_own = st.v_mps[i];
                let (gs, dv) = s.estimate(g, vl - v_own);
                (gs, v_own + dv)
            }
            None => {
                let (g, vl, _) = self.true_gap(sim, lanes, i);
                (g, vl)
            }
        };
        // No leader (an open road's first vehicle): the largest gap, a leader at its own speed.
        let (g, vl) = if g.is_finite() {
            (g.clamp(0.0, self.max_gap_m), vl.clamp(0.0, V_MAX_OBS_MPS))
        } else {
            (self.max_gap_m, v)
        };
        if self.normalize {
            [v / V_SCALE_MPS, g / GAP_SCALE_M, vl / V_SCALE_MPS]
        } else {
            [v, g, vl]
        }
    }

    fn fuel_rate(&self, ep: &Episode, i: usize) -> f64 {
        let st = ep.sim.state();
        ep.fuel
            .get(i)
            .map_or(0.0, |m| m.rate_l_per_h(st.v_mps[i], st.a_mps2[i]))
    }

    /// The reward of the vehicle at index `i` alone (the `local` scope).
    fn local_reward(&self, ep: &Episode, i: usize) -> f64 {
        let st = ep.sim.state();
        let mut r = self.w_speed * st.v_mps[i];
        if self.w_accel != 0.0 {
            r -= self.w_accel * st.a_mps2[i] * st.a_mps2[i];
        }
        if self.w_fuel != 0.0 {
            r -= self.w_fuel * self.fuel_rate(ep, i);
        }
        r
    }

    /// The shared reward: the means over every vehicle on the road.
    fn global_reward(&self, ep: &Episode) -> f64 {
        let st = ep.sim.state();
        let n = st.v_mps.len();
        if n == 0 {
            return 0.0;
        }
        let nf = n as f64;
        let mut r = 0.0;
        if self.w_speed != 0.0 {
            r += self.w_speed * st.v_mps.iter().sum::<f64>() / nf;
        }
        if self.w_accel != 0.0 {
            r -= self.w_accel * st.a_mps2.iter().map(|a| a * a).sum::<f64>() / nf;
        }
        if self.w_fuel != 0.0 {
            r -= self.w_fuel * (0..n).map(|i| self.fuel_rate(ep, i)).sum::<f64>() / nf;
        }
        r
    }

    /// Keeps the fuel models aligned with the vehicles on the road.
    fn refresh_fuel(&self, ep: &mut Episode) {
        if self.w_fuel == 0.0 || ep.fuel_ids.as_slice() == ep.sim.vehicle_ids() {
            return;
        }
        ep.fuel_ids = ep.sim.vehicle_ids().to_vec();
        ep.fuel = self
            .base
            .fuel
            .build(&ep.fuel_ids, self.paper_fleet)
            .unwrap_or_default();
    }

    /// The agents' time step at which they engage (take the external law): one step
    /// before the warm-up ends, so that the first command finds them under it.
    fn engage_s(&self) -> f64 {
        self.warmup_steps.saturating_sub(1) as f64 * self.base.step_s
    }

    /// Steps a reset takes (the warm-up, at least the engaging step).
    fn reset_steps(&self) -> u64 {
        self.warmup_steps.max(1)
    }
}

/// The scenario of one episode: the base with its seed, its AV events before the agents
/// engage, and one event per AV putting it under the external law then.
fn episode_scenario(cfg: &Config, seed: u64) -> stopgo_core::Result<Scenario> {
    let mut sc = cfg.base.clone();
    sc.seed = seed;
    let step = sc.step_s;
    let t = cfg.engage_s();
    // The AVs of this seed (a group with random placement draws them from it).
    let avs = sc.av_ids();
    sc.events.retain(|e| e.t_s < t - 0.5 * step);
    let (controller, human, u_mps, u_source) = match cfg.mode {
        AvMode::Rl => (
            Some(ControllerSpec::External(ExternalParams {})),
            false,
            None,
            None,
        ),
        AvMode::Human => (None, true, None, None),
        AvMode::Law(spec) => {
            // Without a set point: on a ring the observer's (the mean speed over the AV's
            // previous lap), on an open road the law's own.
            let src = (cfg.av_u_mps.is_none() && sc.road.is_ring()).then_some(USource::Observer);
            (Some(spec), false, cfg.av_u_mps, src)
        }
    };
    sc.events.extend(avs.iter().map(|&id| EventSpec {
        t_s: t,
        vehicle: Some(id),
        group: None,
        controller,
        human,
        u_mps,
        u_mph: None,
        u_source,
        label: None,
    }));
    sc.intervals.clear();
    let need_s = (cfg.reset_steps() + cfg.horizon_steps + 1) as f64 * step;
    sc.duration_s = sc.duration_s.max(need_s);
    sc.validate("multiagent")?;
    Ok(sc)
}

fn new_episode(cfg: &Config, mut rng: ChaCha8Rng) -> stopgo_core::Result<Episode> {
    let sc = episode_scenario(cfg, rng.random())?;
    let seed = sc.seed;
    let mut sim = Sim::new(&sc)?;
    if cfg.threads > 1 {
        sim.set_threads(stopgo_core::threads::for_vehicles(cfg.threads, sim.len()).used)?;
    }
    // The AVs' sensors run through the warm-up's last steps, as many as their buffer holds
    // (the last of them the agents' first observation), so that it starts with a full window.
    let n = cfg.reset_steps();
    let window = ((cfg.sensing.window_s * cfg.sensing.rate_hz).round() as u64).max(2);
    let mut sensors: BTreeMap<u32, GapSensor> = BTreeMap::new();
    for k in 0..n {
        sim.step(&mut [])?;
        if cfg.sensed && k + 1 < n && k + 1 + window >= n {
            let lanes = LaneLeaders::of(&sim);
            for (id, idx) in av_ids_and_indices(&sim) {
                let s = sensors.entry(id).or_insert_with(|| cfg.sensor(seed, id));
                cfg.feed(&sim, lanes.as_ref(), idx, s);
            }
        }
    }
    let mut ep = Episode {
        sim,
        agents: Vec::new(),
        steps: 0,
        done: false,
        rng,
        seed,
        fuel_ids: Vec::new(),
        fuel: Vec::new(),
    };
    cfg.refresh_fuel(&mut ep);
    let lanes = LaneLeaders::of(&ep.sim);
    ep.agents = av_ids_and_indices(&ep.sim)
        .into_iter()
        .map(|(id, idx)| {
            let mut sensor = sensors.remove(&id).or_else(|| cfg.new_sensor(seed, id));
            Agent {
                id,
                idx,
                obs: cfg.obs(&ep.sim, lanes.as_ref(), idx, sensor.as_mut()),
                sensor,
            }
        })
        .collect();
    Ok(ep)
}

/// What a joint step returns, row by row: the agents live before it (in their order),
/// then those that entered in it (by increasing id).
#[derive(Default)]
struct StepOut {
    ids: Vec<u32>,
    obs: Vec<f64>,
    reward: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    /// Whether the live agents after the step differ from those before it.
    changed: bool,
}

impl StepOut {
    fn push(&mut self, id: u32, obs: [f64; 3], r: f64, term: bool, trunc: bool) {
        self.ids.push(id);
        self.obs.extend_from_slice(&obs);
        self.reward.push(r);
        self.terminated.push(term);
        self.truncated.push(trunc);
    }
}

fn command(cfg: &Config, sim: &Sim, i: usize, a: f64) -> f64 {
    let st = sim.state();
    let v = st.v_mps[i];
    let v_cmd = match cfg.action {
        ActionMode::Velocity => a.clamp(0.0, cfg.v_max_mps),
        ActionMode::Accel => {
            (v + IDEAL_LAG_S * a.clamp(-cfg.a_max_mps2, cfg.a_max_mps2)).clamp(0.0, cfg.v_max_mps)
        }
    };
    let g = st.gap_m[i];
    if cfg.safe_speed && g.is_finite() {
        v_cmd.min(crate::env::safe_speed_mps(g, v, st.v_lead_mps[i]))
    } else {
        v_cmd
    }
}

fn step_episode(cfg: &Config, ep: &mut Episode, actions: &[f64]) -> stopgo_core::Result<StepOut> {
    // The baselines drive themselves: the actions are ignored.
    let n_act = if cfg.mode == AvMode::Rl {
        actions.len()
    } else {
        0
    };
    for (ag, &a) in ep.agents.iter().zip(&actions[..n_act]) {
        if a.is_nan() {
            continue; // no action: the AV keeps its last command
        }
        if !a.is_finite() {
            return Err(StopgoError::Invalid(format!(
                "actions: av_{}'s action is {a}: actions must be finite (or NaN: keep the last command)",
                ag.id
            )));
        }
        let v = command(cfg, &ep.sim, ag.idx, a);
        ep.sim.set_external_command_at(ag.idx, v)?;
    }
    let stepped = ep.sim.step(&mut []);
    ep.steps += 1;
    let mut out = StepOut::default();
    match stepped {
        Err(StopgoError::Collision { .. }) => {
            for ag in &ep.agents {
                out.push(ag.id, ag.obs, -cfg.collision_penalty, true, false);
            }
            // Clearing the agents drops their sensors.
            out.changed = !ep.agents.is_empty();
            ep.agents.clear();
            ep.done = true;
            return Ok(out);
        }
        Err(e) => return Err(e),
        Ok(()) => {}
    }
    cfg.refresh_fuel(ep);
    let trunc = ep.steps >= cfg.horizon_steps;
    let global = if cfg.local {
        0.0
    } else {
        cfg.global_reward(ep)
    };
    let reward = |ep: &Episode, i: usize| {
        if cfg.local {
            cfg.local_reward(ep, i)
        } else {
            global
        }
    };
    let lanes = LaneLeaders::of(&ep.sim);
    // The agents' indices: where every one still sits at its index (a ring), no search.
    let st_ids = ep.sim.vehicle_ids();
    let same =
        ep.sim.road().is_ring() && ep.agents.iter().all(|a| st_ids.get(a.idx) == Some(&a.id));
    let n = ep.agents.len();
    out.ids.reserve(n);
    out.obs.reserve(3 * n);
    if same {
        for k in 0..n {
            let ag = &mut ep.agents[k];
            let (id, idx) = (ag.id, ag.idx);
            let obs = cfg.obs(&ep.sim, lanes.as_ref(), idx, ag.sensor.as_mut());
            ag.obs = obs;
            let r = reward(ep, idx);
            out.push(id, obs, r, false, trunc);
        }
    } else {
        let now = av_ids_and_indices(&ep.sim);
        let mut next = Vec::with_capacity(now.len());
        let mut fresh = Vec::new();
        let mut j = 0;
        for mut ag in std::mem::take(&mut ep.agents) {
            while j < now.len() && now[j].0 < ag.id {
                fresh.push(now[j]);
                j += 1;
            }
            if j < now.len() && now[j].0 == ag.id {
                let idx = now[j].1;
                let obs = cfg.obs(&ep.sim, lanes.as_ref(), idx, ag.sensor.as_mut());
                out.push(ag.id, obs, reward(ep, idx), false, trunc);
                next.push(Agent { idx, obs, ..ag });
                j += 1;
            } else {
                // Left the road: its last observation; the shared reward, or nothing of its
                // own. Its sensor goes with it.
                out.changed = true;
                out.push(ag.id, ag.obs, global, true, false);
            }
        }
        fresh.extend_from_slice(&now[j..]);
        for &(id, idx) in &fresh {
            // An AV that entered: its sensor starts with this step's gap.
            out.changed = true;
            let mut sensor = cfg.new_sensor(ep.seed, id);
            let obs = cfg.obs(&ep.sim, lanes.as_ref(), idx, sensor.as_mut());
            out.push(id, obs, reward(ep, idx), false, trunc);
            next.push(Agent {
                id,
                idx,
                obs,
                sensor,
            });
        }
        next.sort_unstable_by_key(|a| a.id);
        ep.agents = next;
    }
    if trunc {
        out.changed |= !ep.agents.is_empty();
        ep.agents.clear();
        ep.done = true;
    }
    Ok(out)
}

fn bad(msg: String) -> PyErr {
    crate::StopgoError::new_err(msg)
}

fn check(ok: bool, msg: impl FnOnce() -> String) -> PyResult<()> {
    if ok {
        Ok(())
    } else {
        Err(bad(msg()))
    }
}

/// Every AV id the scenario can have in an episode of `steps` steps: its AVs (every
/// vehicle where a group places them at random), and on an open road whose inflow brings
/// AVs, every id that can arrive (regular arrivals: their count; Poisson: the mean and
/// 10 standard deviations, more than any episode draws).
fn possible_ids(sc: &Scenario, steps: u64) -> Vec<u32> {
    let random = sc.events.iter().any(|e| {
        e.controller.is_some()
            && e.group.as_deref().is_some_and(|g| {
                sc.groups
                    .iter()
                    .any(|s| s.name == g && s.share.is_some() && s.placement == Placement::Random)
            })
    });
    let mut ids = if random {
        sc.vehicle_ids()
    } else {
        sc.av_ids()
    };
    if let Some(f) = sc.inflow.as_ref().filter(|f| f.av_share > 0.0) {
        let first = sc.vehicle_ids().last().copied().unwrap_or(0) + 1;
        let level = Demand::new(f.steps()).cumulative(steps as f64 * sc.step_s);
        let count = match f.arrivals {
            Arrivals::Regular => level.floor() + 1.0,
            Arrivals::Poisson => level + 10.0 * level.sqrt() + 20.0,
        };
        let count = count.ceil().min(u32::MAX as f64 / 2.0) as u32;
        ids.extend(first..first.saturating_add(count));
    }
    ids.sort_unstable();
    ids.dedup();
    ids
}

/// One agent per AV of a scenario, stepped together (`stopgo.multiagent`'s core).
#[pyclass(module = "stopgo._stopgo")]
pub struct MultiAgentCore {
    cfg: Config,
    ep: Option<Episode>,
    possible: Vec<u32>,
    ring: bool,
}

impl MultiAgentCore {
    fn ep(&self) -> PyResult<&Episode> {
        self.ep
            .as_ref()
            .ok_or_else(|| bad("the environment is not reset: call reset()".into()))
    }
}

/// Agent ids and their observations `(n, 3)`, as numpy arrays.
type IdsObs<'py> = (Bound<'py, PyArray1<u32>>, Bound<'py, PyArray2<f64>>);

fn arrays<'py>(py: Python<'py>, ids: Vec<u32>, obs: Vec<f64>) -> PyResult<IdsObs<'py>> {
    let n = ids.len();
    Ok((
        ids.into_pyarray(py),
        Array2::from_shape_vec((n, 3), obs)
            .map_err(py_err)?
            .into_pyarray(py),
    ))
}

#[pymethods]
impl MultiAgentCore {
    /// The agents of `scenario` (a built-in name, a TOML path or a dict; default: `ring-large`
    /// resized to 220 vehicles, 10 AVs); `vehicles` resizes a ring at its density.
    #[new]
    #[pyo3(signature = (scenario_=None, *, overrides=None, vehicles=None, warmup_s=None, horizon_s=300.0,
        step_s=None, action_mode="velocity", v_max_mps=30.0, a_max_mps2=3.0, normalize=false,
        max_gap_m=200.0, reward_speed=1.0, reward_accel=0.0, reward_fuel=0.0, reward_scope="global",
        collision_penalty=100.0, ideal_actuation=true, safe_speed=true, threads=1, av_controller="rl",
        av_u_mps=None, observe="sensed"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        scenario_: Option<&Bound<'_, PyAny>>,
        overrides: Option<&Bound<'_, PyDict>>,
        vehicles: Option<usize>,
        warmup_s: Option<f64>,
        horizon_s: f64,
        step_s: Option<f64>,
        action_mode: &str,
        v_max_mps: f64,
        a_max_mps2: f64,
        normalize: bool,
        max_gap_m: f64,
        reward_speed: f64,
        reward_accel: f64,
        reward_fuel: f64,
        reward_scope: &str,
        collision_penalty: f64,
        ideal_actuation: bool,
        safe_speed: bool,
        threads: usize,
        av_controller: &str,
        av_u_mps: Option<f64>,
        observe: &str,
    ) -> PyResult<Self> {
        let sensed = match observe {
            "sensed" => true,
            "true" => false,
            _ => return Err(bad(format!("observe: `{observe}` is not sensed or true"))),
        };
        let mode = match av_controller {
            "rl" => AvMode::Rl,
            "human" => AvMode::Human,
            other => match ControllerSpec::from_name(other) {
                Some(ControllerSpec::External(_)) | None => {
                    return Err(bad(format!(
                        "av_controller: `{other}` is not rl, human or one of stopgo's laws ({})",
                        stopgo_core::control::laws::CONTROLLER_NAMES.join(", ")
                    )))
                }
                Some(spec) => AvMode::Law(spec),
            },
        };
        if let Some(u) = av_u_mps {
            check(u.is_finite() && u > 0.0, || {
                format!("av_u_mps must be positive, got {u}")
            })?;
        }
        let (sc, vehicles) = match scenario_ {
            Some(s) => (scenario(s, None)?, vehicles),
            None => (
                Scenario::built_in(DEFAULT_SCENARIO).map_err(py_err)?,
                Some(vehicles.unwrap_or(DEFAULT_VEHICLES)),
            ),
        };
        // Arriving AVs take the agents' commands: an override of `inflow.av_share` alone
        // needs no controller of its own.
        let mut sc = sc;
        if let Some(f) = sc.inflow.as_mut().filter(|f| f.av_controller.is_none()) {
            f.av_controller = Some(ControllerSpec::External(ExternalParams {}));
        }
        let source = sc.name.clone();
        let mut base = crate::convert::with_overrides(sc, &source, overrides)?;
        let ring = base.road.is_ring();
        if let Some(n) = vehicles {
            check(ring, || {
                "vehicles: resizes a ring at its density; on an open road set vehicles.count or the inflow in overrides".into()
            })?;
            check(n >= 2, || format!("vehicles must be at least 2, got {n}"))?;
            let per = base.road.length_m() / base.vehicles.count.max(1) as f64;
            base.road =
                stopgo_core::network::Road::ring(per * n as f64).with_lanes(base.road.lanes());
            base.vehicles.count = n;
        }
        if let Some(s) = step_s {
            check(s.is_finite() && s > 0.0, || {
                format!("step_s must be positive, got {s}")
            })?;
            base.step_s = s;
        }
        let step = base.step_s;
        let warmup_s = warmup_s.unwrap_or(if ring { 75.0 } else { 0.0 });
        check(warmup_s.is_finite() && warmup_s >= 0.0, || {
            format!("warmup_s must be >= 0, got {warmup_s}")
        })?;
        check(horizon_s.is_finite() && horizon_s >= step, || {
            format!("horizon_s must be at least one step ({step} s), got {horizon_s}")
        })?;
        check(v_max_mps.is_finite() && v_max_mps > 0.0, || {
            format!("v_max_mps must be positive, got {v_max_mps}")
        })?;
        check(a_max_mps2.is_finite() && a_max_mps2 > 0.0, || {
            format!("a_max_mps2 must be positive, got {a_max_mps2}")
        })?;
        check(max_gap_m.is_finite() && max_gap_m > 0.0, || {
            format!("max_gap_m must be positive, got {max_gap_m}")
        })?;
        check((1..=1024).contains(&threads), || {
            format!("threads must be a whole number from 1 to 1024, got {threads}")
        })?;
        for (name, w) in [
            ("reward_speed", reward_speed),
            ("reward_accel", reward_accel),
            ("reward_fuel", reward_fuel),
            ("collision_penalty", collision_penalty),
        ] {
            check(w.is_finite(), || format!("{name} must be finite, got {w}"))?;
        }
        let action = match action_mode {
            "velocity" => ActionMode::Velocity,
            "accel" | "acceleration" => ActionMode::Accel,
            _ => {
                return Err(bad(format!(
                    "action_mode: `{action_mode}` is not velocity or accel"
                )))
            }
        };
        let local = match reward_scope {
            "global" => false,
            "local" => true,
            _ => {
                return Err(bad(format!(
                    "reward_scope: `{reward_scope}` is not global or local"
                )))
            }
        };
        base.av.ideal_actuation = ideal_actuation;
        check(action != ActionMode::Accel || ideal_actuation, || {
            "action_mode=\"accel\" needs ideal_actuation=True: through the low-level controller and plant a commanded acceleration is not what the AV does".into()
        })?;
        check(
            reward_fuel == 0.0 || base.fuel.build(&[1], false).is_some(),
            || "reward: a fuel weight needs a fuel model, and the scenario's fuel is `none`".into(),
        )?;
        base.output_hz = 1.0 / step;
        let arriving = base.inflow.as_ref().is_some_and(|f| f.av_share > 0.0);
        check(!(arriving && mode == AvMode::Human), || {
            "av_controller=\"human\": an open road's arriving AVs (inflow.av_share) have no human form here; give rl or a law".into()
        })?;
        if let Some(f) = base.inflow.as_mut().filter(|f| f.av_share > 0.0) {
            f.av_controller = Some(match mode {
                AvMode::Law(spec) => spec,
                _ => ControllerSpec::External(ExternalParams {}),
            });
            if let AvMode::Law(_) = mode {
                f.av_u_mps = av_u_mps.or(f.av_u_mps);
            }
        }
        let warmup_steps = (warmup_s / step).round() as u64;
        check(!arriving || warmup_steps == 0, || {
            format!("warmup_s: an open road's arriving AVs (inflow.av_share) are agents from their entry, so there is no warm-up: give warmup_s=0, got {warmup_s}")
        })?;
        let paper_fleet = base.vehicles.fleet == Some(Fleet::Paper);
        // The sensors are offered the gap once a step: at most one sample a step, so that
        // their window (0.3 s by default) holds the samples of its length of time.
        let mut sensing = base.av.sensing;
        sensing.rate_hz = sensing.rate_hz.min(1.0 / step);
        let cfg = Config {
            base,
            warmup_steps,
            horizon_steps: ((horizon_s / step).round() as u64).max(1),
            action,
            v_max_mps,
            a_max_mps2,
            normalize,
            max_gap_m,
            w_speed: reward_speed,
            w_accel: reward_accel,
            w_fuel: reward_fuel,
            local,
            collision_penalty,
            safe_speed,
            threads,
            paper_fleet,
            mode,
            av_u_mps,
            sensed,
            sensing,
        };
        let probe = episode_scenario(&cfg, cfg.base.seed).map_err(py_err)?;
        let possible = possible_ids(&probe, cfg.reset_steps() + cfg.horizon_steps);
        check(!possible.is_empty(), || {
            format!("scenario `{}` has no AVs: give one whose [[events]] put vehicles under a controller, or an open road with inflow.av_share > 0 (overrides={{\"inflow.av_share\": 0.1}})", cfg.base.name)
        })?;
        Ok(MultiAgentCore {
            cfg,
            ep: None,
            possible,
            ring,
        })
    }

    /// Every AV id an episode can have (an upper bound on an open road).
    fn possible_ids<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        PyArray1::from_slice(py, &self.possible)
    }

    /// Starts an episode from `seed` (or, with `None`, from the last episode's stream):
    /// runs the warm-up; returns the live agents' ids (increasing) and observations `(n, 3)`.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> PyResult<IdsObs<'py>> {
        let rng = match (seed, self.ep.as_mut()) {
            (Some(s), _) => ChaCha8Rng::seed_from_u64(s),
            (None, Some(e)) => ChaCha8Rng::seed_from_u64(e.rng.random()),
            (None, None) => {
                return Err(bad("the environment has had no episode: give a seed".into()))
            }
        };
        let cfg = &self.cfg;
        let ep = py.detach(|| new_episode(cfg, rng)).map_err(py_err)?;
        let ids = ep.agents.iter().map(|a| a.id).collect();
        let obs = ep.agents.iter().flat_map(|a| a.obs).collect();
        self.ep = Some(ep);
        arrays(py, ids, obs)
    }

    /// One joint step, one action per live agent in their order (NaN: keep the last
    /// command). Returns `(ids, obs (m, 3), rewards, terminated, truncated, changed)`, one
    /// row per agent live before the step, then per agent that entered in it; `changed`
    /// tells whether the live agents now differ from those before.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray1<u32>>,
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        bool,
    )> {
        let cfg = &self.cfg;
        let ep = self
            .ep
            .as_mut()
            .ok_or_else(|| bad("the environment is not reset: call reset()".into()))?;
        if ep.done {
            return Err(bad(
                "the episode has ended (every agent terminated or truncated): call reset()".into(),
            ));
        }
        let n = ep.agents.len();
        check(actions.len() == n, || {
            format!(
                "give {n} action(s), one per live agent, got {}",
                actions.len()
            )
        })?;
        let owned;
        let acts: &[f64] = match actions.as_slice() {
            Ok(s) => s,
            Err(_) => {
                owned = actions.as_array().to_vec();
                &owned
            }
        };
        let out = py.detach(|| step_episode(cfg, ep, acts)).map_err(py_err)?;
        let changed = out.changed;
        let (ids, obs) = arrays(py, out.ids, out.obs)?;
        Ok((
            ids,
            obs,
            out.reward.into_pyarray(py),
            out.terminated.into_pyarray(py),
            out.truncated.into_pyarray(py),
            changed,
        ))
    }

    /// The live agents' ids now (increasing).
    fn agent_ids<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        let ids: Vec<u32> = self
            .ep
            .as_ref()
            .map(|e| e.agents.iter().map(|a| a.id).collect())
            .unwrap_or_default();
        ids.into_pyarray(py)
    }

    /// Every vehicle's speed now, m/s, in the state's order (a copy).
    fn speeds_mps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(py, &self.ep()?.sim.state().v_mps))
    }

    /// Every vehicle's lane now, in the state's order (0 the rightmost; all 0 on one lane).
    fn lanes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<u8>>> {
        let sim = &self.ep()?.sim;
        Ok(match sim.lanes_of() {
            Some(l) => PyArray1::from_slice(py, l),
            None => vec![0u8; sim.len()].into_pyarray(py),
        })
    }

    /// Every vehicle's position now, m (front bumper, unwrapped), in the state's order.
    fn positions_m<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(py, &self.ep()?.sim.state().x_m))
    }

    /// Every vehicle's id now, in the state's order.
    fn vehicle_ids<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<u32>>> {
        Ok(PyArray1::from_slice(py, self.ep()?.sim.vehicle_ids()))
    }

    /// Every vehicle's length now, m, in the state's order.
    fn lengths_m<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(py, &self.ep()?.sim.state().length_m))
    }

    /// The lane changes so far this episode: `(t_s, vehicle_id, from_lane, to_lane)` each.
    fn lane_changes(&self) -> PyResult<Vec<(f64, u32, u8, u8)>> {
        Ok(self
            .ep()?
            .sim
            .lane_changes()
            .iter()
            .map(|r| (r.t_s, r.vehicle_id, r.from_lane, r.to_lane))
            .collect())
    }

    /// Simulated time now, s.
    fn time_s(&self) -> PyResult<f64> {
        Ok(self.ep()?.sim.time_s())
    }

    /// Agent steps taken this episode (after the warm-up).
    fn episode_steps(&self) -> PyResult<u64> {
        Ok(self.ep()?.steps)
    }

    /// Vehicles on the road now.
    fn vehicles(&self) -> PyResult<usize> {
        Ok(self.ep()?.sim.len())
    }

    /// Whether the road is a ring.
    #[getter]
    fn is_ring(&self) -> bool {
        self.ring
    }

    /// The episode's length in agent steps.
    #[getter]
    fn horizon_steps(&self) -> u64 {
        self.cfg.horizon_steps
    }

    /// The step, s.
    #[getter]
    fn step_s(&self) -> f64 {
        self.cfg.base.step_s
    }

    /// The observation's upper bounds `[speed, gap, leader speed]` (speeds at 100 m/s).
    #[getter]
    fn obs_high(&self) -> (f64, f64, f64) {
        if self.cfg.normalize {
            let v = V_MAX_OBS_MPS / V_SCALE_MPS;
            (v, self.cfg.max_gap_m / GAP_SCALE_M, v)
        } else {
            (V_MAX_OBS_MPS, self.cfg.max_gap_m, V_MAX_OBS_MPS)
        }
    }

    /// The scenario's name.
    #[getter]
    fn scenario_name(&self) -> String {
        self.cfg.base.name.clone()
    }
}
