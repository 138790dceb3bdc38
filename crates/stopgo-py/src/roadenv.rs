//! `RoadEnvCore`: the core of `stopgo/Merge-v0` and `stopgo/Bottleneck-v0`
//! (python/stopgo/roads.py), FLOW's merge and bottleneck benchmarks (Vinitsky et al.
//! 2018; flow-project/flow, flow/envs/merge.py and flow/benchmarks/) on stopgo's roads.
//!
//! Each episode is one [`Sim`] of the road's scenario (the built-ins `flow-merge` or
//! `flow-bottleneck`, crates/stopgo-core/scenarios/, with overrides). Arriving AVs (`inflow.av_share`)
//! enter under the `external` law. As in FLOW's `WaveAttenuationMergePOEnv`, up to
//! `num_rl` of them are the learner's: an AV takes a free slot in order of arrival and
//! keeps it until it leaves the road; the learner's action is one acceleration per slot.
//! The AVs without a slot (and every AV through the warm-up) drive as the human drivers
//! do: the scenario's IDM, computed here and commanded through the same external law. With
//! `av_controller` naming one of stopgo's laws the AVs drive under it instead and the
//! actions are ignored (the baselines). One environment step is one call:
//! `sims_per_step` engine steps, then the observation, the reward and the ends.

use crate::convert::with_overrides;
use crate::py_err;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::VecDeque;
use stopgo_core::behaviour::car_following::{CarFollowing, HumanModelSpec, Idm, IdmParams};
use stopgo_core::control::laws::{ControllerSpec, ExternalParams};
use stopgo_core::engine::IDEAL_LAG_S;
use stopgo_core::scenario::multilane::lane_ends_m;
use stopgo_core::vehicle::fuel::FuelModel;
use stopgo_core::vehicle::Role;
use stopgo_core::{Scenario, Sim, StopgoError};

/// FLOW's merge road, the built-in `flow-merge` (`stopgo run flow-merge`).
pub const MERGE_TOML: &str = include_str!("../../stopgo-core/scenarios/flow-merge.toml");
/// FLOW's bottleneck road, the built-in `flow-bottleneck`.
pub const BOTTLENECK_TOML: &str = include_str!("../../stopgo-core/scenarios/flow-bottleneck.toml");

/// Features per slot: own speed, leader's speed minus own, headway, own speed minus the
/// follower's, the follower's headway (FLOW's `MergePOEnv`, normalized as it does).
pub const FEATURES: usize = 5;
/// Speeds in the observation are capped at this many times the road's speed limit.
const V_CAP: f64 = 2.0;

#[derive(Clone, Copy, PartialEq)]
enum RewardKind {
    /// FLOW's merge reward: desired velocity over every vehicle plus `eta2` times the
    /// headway penalty of the slotted AVs, floored at 0.
    DesiredVelocity,
    /// The outflow over the last `outflow_window_s`, veh/h, over `outflow_norm_veh_per_h`.
    Outflow,
    /// stopgo's weights (as `stopgo.multiagent`'s global scope): mean speed, minus mean
    /// squared acceleration, minus mean fuel rate over every vehicle on the road.
    Weights,
}

#[derive(Clone, Copy, PartialEq)]
enum AvMode {
    /// The learner's accelerations drive the slotted AVs.
    Rl,
    /// Every AV drives as the human drivers (the scenario's IDM); actions are ignored.
    Human,
    /// Every AV drives under a law of stopgo's (the scenario's inflow controller).
    Law,
}

struct Config {
    base: Scenario,
    num_rl: usize,
    sims_per_step: u64,
    warmup_steps: u64,
    horizon_steps: u64,
    max_accel: f64,
    max_decel: f64,
    /// The road's speed limit (FLOW's `max_speed`), m/s: the speeds' normalization.
    max_speed: f64,
    /// The road's length (FLOW's `length`), m: the headways' normalization.
    max_length: f64,
    v_max_cmd: f64,
    idm: IdmParams,
    lane_ends: Vec<f64>,
    reward: RewardKind,
    target_mps: f64,
    eta2: f64,
    t_min_s: f64,
    outflow_window_steps: usize,
    outflow_norm: f64,
    w_speed: f64,
    w_accel: f64,
    w_fuel: f64,
    collision_penalty: f64,
    safe_speed: bool,
    mode: AvMode,
    paper_fleet: bool,
}

struct Episode {
    sim: Sim,
    rng: ChaCha8Rng,
    /// The slotted AVs' ids, in slot order.
    slots: Vec<u32>,
    /// AVs waiting for a slot, in order of arrival.
    queue: VecDeque<u32>,
    steps: u64,
    done: bool,
    /// Vehicles that left in each of the last engine steps (the outflow window).
    left_window: VecDeque<u64>,
    left_last: u64,
    /// Vehicles that left since the warm-up ended.
    left_episode: u64,
    fuel_ids: Vec<u32>,
    fuel: Vec<Box<dyn FuelModel>>,
}

/// What is ahead of vehicle `i`: the gap to its leader or to its lane's end (a stopped
/// obstacle), whichever is nearer, and the speed there (None: a free road).
fn ahead(cfg: &Config, sim: &Sim, i: usize) -> Option<(f64, f64)> {
    let st = sim.state();
    let x = st.x_m[i];
    let mut out = sim
        .leader_index(i)
        .map(|j| (st.x_m[j] - st.length_m[j] - x, st.v_mps[j]));
    let lane = sim.lanes_of().map_or(0, |l| l[i] as usize);
    if let Some(&end) = cfg.lane_ends.get(lane) {
        let to_end = end - x;
        if to_end.is_finite() && out.is_none_or(|(g, _)| to_end < g) {
            out = Some((to_end, 0.0));
        }
    }
    out
}

/// FLOW's IDM acceleration (flow/controllers/car_following_models.py): the engine's own
/// law ([`Idm`]), on a free road where nothing is `ahead`.
fn idm_accel(p: &IdmParams, v: f64, ahead: Option<(f64, f64)>) -> f64 {
    let (gap, v_lead) = ahead.unwrap_or((f64::INFINITY, v));
    <Idm as CarFollowing>::accel(p, gap, v, v_lead)
}

/// Every vehicle's follower on its lane (index, usize::MAX where none).
fn followers(sim: &Sim) -> Vec<usize> {
    let mut f = vec![usize::MAX; sim.len()];
    for i in 0..sim.len() {
        if let Some(j) = sim.leader_index(i) {
            f[j] = i;
        }
    }
    f
}

impl Config {
    /// The command that gives AV `i` acceleration `a` over the next step (ideal actuation:
    /// dv/dt = (v_cmd - v) / lag), capped at Krauss's safe speed where `safe_speed`.
    fn command(&self, sim: &Sim, i: usize, a: f64, ahead: Option<(f64, f64)>) -> f64 {
        let v = sim.state().v_mps[i];
        let v_cmd = (v + IDEAL_LAG_S * a).clamp(0.0, self.v_max_cmd);
        match ahead {
            Some((g, vl)) if self.safe_speed => {
                v_cmd.min(crate::env::safe_speed_mps(g.max(0.0), v, vl))
            }
            _ => v_cmd,
        }
    }

    /// One engine step: the slotted AVs by `actions`, the other AVs as humans.
    fn engine_step(&self, ep: &mut Episode, actions: Option<&[f64]>) -> stopgo_core::Result<()> {
        if self.mode != AvMode::Law {
            let now = crate::multiagent::av_ids_and_indices(&ep.sim);
            let mut cmds = Vec::with_capacity(now.len());
            for &(id, i) in &now {
                let ah = ahead(self, &ep.sim, i);
                let slot = match (self.mode, actions) {
                    (AvMode::Rl, Some(a)) => ep.slots.iter().position(|&s| s == id).map(|k| a[k]),
                    _ => None,
                };
                let a = match slot {
                    Some(a) => a.clamp(-self.max_decel, self.max_accel),
                    None => idm_accel(&self.idm, ep.sim.state().v_mps[i], ah),
                };
                cmds.push((i, self.command(&ep.sim, i, a, ah)));
            }
            for (i, v) in cmds {
                ep.sim.set_external_command_at(i, v)?;
            }
        }
        ep.sim.step(&mut [])?;
        let left = ep.sim.outcome().road.left;
        let d = left - ep.left_last;
        ep.left_last = left;
        ep.left_window.push_back(d);
        if ep.left_window.len() > self.outflow_window_steps {
            ep.left_window.pop_front();
        }
        Ok(())
    }

    /// FLOW's `additional_command`: newly arrived AVs queue, AVs that left lose their
    /// slot or place, free slots are filled from the queue.
    fn refresh_slots(&self, ep: &mut Episode) {
        let now = crate::multiagent::av_ids_and_indices(&ep.sim);
        let on = |id: u32| now.binary_search_by_key(&id, |a| a.0).is_ok();
        for &(id, _) in &now {
            if !ep.slots.contains(&id) && !ep.queue.contains(&id) {
                ep.queue.push_back(id);
            }
        }
        ep.queue.retain(|&id| on(id));
        ep.slots.retain(|&id| on(id));
        while ep.slots.len() < self.num_rl {
            match ep.queue.pop_front() {
                Some(id) => ep.slots.push(id),
                None => break,
            }
        }
    }

    fn index_of(sim: &Sim, id: u32) -> Option<usize> {
        sim.vehicle_ids().iter().position(|&x| x == id)
    }

    /// FLOW's observation: five features per slot, zeros for empty slots.
    fn obs(&self, ep: &Episode) -> Vec<f32> {
        let mut out = vec![0.0f32; FEATURES * self.num_rl];
        if ep.slots.is_empty() {
            return out;
        }
        let sim = &ep.sim;
        let st = sim.state();
        let fol = followers(sim);
        let vc = V_CAP * self.max_speed;
        for (k, &id) in ep.slots.iter().enumerate() {
            let Some(i) = Self::index_of(sim, id) else {
                continue;
            };
            let v = st.v_mps[i].clamp(0.0, vc);
            let (lead_head, lead_v) = match ahead(self, sim, i) {
                Some((g, vl)) => (g, vl.clamp(0.0, vc)),
                None => (self.max_length, self.max_speed),
            };
            let (fol_head, fol_v) = match fol[i] {
                usize::MAX => (self.max_length, 0.0),
                f => (
                    st.x_m[i] - st.length_m[i] - st.x_m[f],
                    st.v_mps[f].clamp(0.0, vc),
                ),
            };
            let o = &mut out[FEATURES * k..FEATURES * (k + 1)];
            o[0] = (v / self.max_speed) as f32;
            o[1] = ((lead_v - v) / self.max_speed) as f32;
            o[2] = (lead_head / self.max_length).clamp(0.0, 1.0) as f32;
            o[3] = ((v - fol_v) / self.max_speed) as f32;
            o[4] = (fol_head / self.max_length).clamp(0.0, 1.0) as f32;
        }
        out
    }

    /// The outflow over the window, veh/h.
    fn outflow(&self, ep: &Episode) -> f64 {
        let n = ep.left_window.len();
        if n == 0 {
            return 0.0;
        }
        ep.left_window.iter().sum::<u64>() as f64 * 3600.0 / (n as f64 * self.base.step_s)
    }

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

    fn reward(&self, ep: &mut Episode) -> f64 {
        match self.reward {
            RewardKind::DesiredVelocity => {
                let st = ep.sim.state();
                let n = st.v_mps.len();
                if n == 0 {
                    return 0.0;
                }
                // rewards.desired_velocity: max(|v_t 1| - |v - v_t 1|, 0) / |v_t 1|.
                let max_cost = self.target_mps * (n as f64).sqrt();
                let cost = st
                    .v_mps
                    .iter()
                    .map(|v| (v - self.target_mps).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let cost1 = (max_cost - cost).max(0.0) / (max_cost + f32::EPSILON as f64);
                let mut cost2 = 0.0;
                for &id in &ep.slots {
                    let Some(i) = Self::index_of(&ep.sim, id) else {
                        continue;
                    };
                    let v = st.v_mps[i];
                    if v <= 0.0 {
                        continue;
                    }
                    if let Some(i_lead) = ep.sim.leader_index(i) {
                        let head = st.x_m[i_lead] - st.length_m[i_lead] - st.x_m[i];
                        let t_headway = (head / v).max(0.0);
                        cost2 += ((t_headway - self.t_min_s) / self.t_min_s).min(0.0);
                    }
                }
                (cost1 + self.eta2 * cost2).max(0.0)
            }
            RewardKind::Outflow => self.outflow(ep) / self.outflow_norm,
            RewardKind::Weights => {
                self.refresh_fuel(ep);
                let st = ep.sim.state();
                let n = st.v_mps.len();
                if n == 0 {
                    return 0.0;
                }
                let nf = n as f64;
                let mut r = self.w_speed * st.v_mps.iter().sum::<f64>() / nf;
                if self.w_accel != 0.0 {
                    r -= self.w_accel * st.a_mps2.iter().map(|a| a * a).sum::<f64>() / nf;
                }
                if self.w_fuel != 0.0 {
                    let f: f64 = (0..n)
                        .map(|i| {
                            ep.fuel
                                .get(i)
                                .map_or(0.0, |m| m.rate_l_per_h(st.v_mps[i], st.a_mps2[i]))
                        })
                        .sum();
                    r -= self.w_fuel * f / nf;
                }
                r
            }
        }
    }
}

fn new_episode(cfg: &Config, mut rng: ChaCha8Rng) -> stopgo_core::Result<Episode> {
    let mut sc = cfg.base.clone();
    sc.seed = rng.random();
    sc.validate("road env")?;
    let sim = Sim::new(&sc)?;
    let mut ep = Episode {
        sim,
        rng,
        slots: Vec::new(),
        queue: VecDeque::new(),
        steps: 0,
        done: false,
        left_window: VecDeque::new(),
        left_last: 0,
        left_episode: 0,
        fuel_ids: Vec::new(),
        fuel: Vec::new(),
    };
    for _ in 0..cfg.warmup_steps * cfg.sims_per_step {
        cfg.engine_step(&mut ep, None)?;
    }
    cfg.refresh_slots(&mut ep);
    Ok(ep)
}

/// What one step gives back besides the observation.
struct StepOut {
    obs: Vec<f32>,
    reward: f64,
    terminated: bool,
    truncated: bool,
}

fn step_episode(cfg: &Config, ep: &mut Episode, actions: &[f64]) -> stopgo_core::Result<StepOut> {
    if let Some(a) = actions.iter().find(|a| !a.is_finite()) {
        return Err(StopgoError::Invalid(format!(
            "action: {a}: accelerations must be finite"
        )));
    }
    ep.steps += 1;
    for _ in 0..cfg.sims_per_step {
        let before = ep.left_last;
        match cfg.engine_step(ep, Some(actions)) {
            Ok(()) => ep.left_episode += ep.left_last - before,
            Err(StopgoError::Collision { .. }) => {
                ep.done = true;
                return Ok(StepOut {
                    obs: cfg.obs(ep),
                    reward: -cfg.collision_penalty,
                    terminated: true,
                    truncated: false,
                });
            }
            Err(e) => return Err(e),
        }
    }
    cfg.refresh_slots(ep);
    let reward = cfg.reward(ep);
    let truncated = ep.steps >= cfg.horizon_steps;
    ep.done = truncated;
    Ok(StepOut {
        obs: cfg.obs(ep),
        reward,
        terminated: false,
        truncated,
    })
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

/// The core of `stopgo/Merge-v0` and `stopgo/Bottleneck-v0`.
#[pyclass(module = "stopgo._stopgo")]
pub struct RoadEnvCore {
    cfg: Config,
    ep: Option<Episode>,
}

impl RoadEnvCore {
    fn ep(&self) -> PyResult<&Episode> {
        self.ep
            .as_ref()
            .ok_or_else(|| bad("the environment is not reset: call reset()".into()))
    }
}

#[pymethods]
impl RoadEnvCore {
    /// The core of `road` ("merge" or "bottleneck"); see python/stopgo/roads.py for the
    /// options.
    #[new]
    #[pyo3(signature = (road, *, overrides=None, av_share=0.1, num_rl=5, horizon_steps=750,
        sims_per_step=1, warmup_steps=0, max_accel=1.5, max_decel=1.5, reward="desired-velocity",
        target_velocity_mps=20.0, headway_weight=0.1, t_min_s=1.0, outflow_window_s=5.0,
        outflow_norm_veh_per_h=2000.0, reward_speed=1.0, reward_accel=0.0, reward_fuel=0.0,
        collision_penalty=0.0, safe_speed=true, av_controller="rl", av_u_mps=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        road: &str,
        overrides: Option<&Bound<'_, PyDict>>,
        av_share: f64,
        num_rl: usize,
        horizon_steps: u64,
        sims_per_step: u64,
        warmup_steps: u64,
        max_accel: f64,
        max_decel: f64,
        reward: &str,
        target_velocity_mps: f64,
        headway_weight: f64,
        t_min_s: f64,
        outflow_window_s: f64,
        outflow_norm_veh_per_h: f64,
        reward_speed: f64,
        reward_accel: f64,
        reward_fuel: f64,
        collision_penalty: f64,
        safe_speed: bool,
        av_controller: &str,
        av_u_mps: Option<f64>,
    ) -> PyResult<Self> {
        let (toml, name) = match road {
            "merge" => (MERGE_TOML, "flow-merge"),
            "bottleneck" => (BOTTLENECK_TOML, "flow-bottleneck"),
            _ => return Err(bad(format!("road: `{road}` is not merge or bottleneck"))),
        };
        check((0.0..=1.0).contains(&av_share), || {
            format!("av_share must be in [0, 1], got {av_share}")
        })?;
        check((1..=1000).contains(&num_rl), || {
            format!("num_rl must be a whole number from 1 to 1000, got {num_rl}")
        })?;
        check(horizon_steps >= 1, || {
            "horizon_steps must be at least 1".into()
        })?;
        check((1..=1000).contains(&sims_per_step), || {
            format!("sims_per_step must be a whole number from 1 to 1000, got {sims_per_step}")
        })?;
        for (n, x) in [
            ("max_accel", max_accel),
            ("max_decel", max_decel),
            ("target_velocity_mps", target_velocity_mps),
            ("t_min_s", t_min_s),
            ("outflow_window_s", outflow_window_s),
            ("outflow_norm_veh_per_h", outflow_norm_veh_per_h),
        ] {
            check(x.is_finite() && x > 0.0, || {
                format!("{n} must be positive, got {x}")
            })?;
        }
        for (n, x) in [
            ("headway_weight", headway_weight),
            ("reward_speed", reward_speed),
            ("reward_accel", reward_accel),
            ("reward_fuel", reward_fuel),
            ("collision_penalty", collision_penalty),
        ] {
            check(x.is_finite(), || format!("{n} must be finite, got {x}"))?;
        }
        let reward = match reward {
            "desired-velocity" => RewardKind::DesiredVelocity,
            "outflow" => RewardKind::Outflow,
            "weights" => RewardKind::Weights,
            _ => {
                return Err(bad(format!(
                    "reward: `{reward}` is not desired-velocity, outflow or weights"
                )))
            }
        };
        let mut sc = Scenario::from_toml_str(toml, name).map_err(py_err)?;
        let (mode, law) = match av_controller {
            "rl" => (AvMode::Rl, ControllerSpec::External(ExternalParams {})),
            "human" => (AvMode::Human, ControllerSpec::External(ExternalParams {})),
            other => match ControllerSpec::from_name(other) {
                Some(ControllerSpec::External(_)) | None => {
                    return Err(bad(format!(
                        "av_controller: `{other}` is not rl, human or one of stopgo's laws ({})",
                        stopgo_core::control::laws::CONTROLLER_NAMES.join(", ")
                    )))
                }
                Some(spec) => (AvMode::Law, spec),
            },
        };
        if let Some(f) = sc.inflow.as_mut() {
            f.av_share = av_share;
            f.av_controller = Some(law);
            f.av_u_mps = av_u_mps;
        }
        let mut base = with_overrides(sc, name, overrides)?;
        if mode != AvMode::Law {
            if let Some(f) = base.inflow.as_mut() {
                f.av_controller = Some(ControllerSpec::External(ExternalParams {}));
            }
        }
        base.intervals.clear();
        base.events.clear();
        let step = base.step_s;
        base.duration_s = (warmup_steps + horizon_steps + 1) as f64 * sims_per_step as f64 * step;
        base.output_hz = 1.0 / step;
        base.validate(name).map_err(py_err)?;
        let idm = match &base.human.model {
            HumanModelSpec::Idm(p) => *p,
            other => {
                return Err(bad(format!(
                    "human.model: the AVs without a slot drive as the humans' IDM; `{}` is not idm",
                    other.name()
                )))
            }
        };
        check(
            reward_fuel == 0.0 || base.fuel.build(&[1], false).is_some(),
            || "reward: a fuel weight needs a fuel model, and the scenario's fuel is `none`".into(),
        )?;
        let lanes = base.road.lanes() as usize;
        let lane_ends = lane_ends_m(lanes, &base.lane_drops, &base.on_ramps);
        let paper_fleet = base.vehicles.fleet == Some(stopgo_core::scenario::Fleet::Paper);
        let max_speed = idm.v0_mps;
        let max_length = base.road.length_m();
        let outflow_window_steps = ((outflow_window_s / step).round() as usize).max(1);
        Ok(RoadEnvCore {
            cfg: Config {
                base,
                num_rl,
                sims_per_step,
                warmup_steps,
                horizon_steps,
                max_accel,
                max_decel,
                max_speed,
                max_length,
                v_max_cmd: V_CAP * max_speed,
                idm,
                lane_ends,
                reward,
                target_mps: target_velocity_mps,
                eta2: headway_weight,
                t_min_s,
                outflow_window_steps,
                outflow_norm: outflow_norm_veh_per_h,
                w_speed: reward_speed,
                w_accel: reward_accel,
                w_fuel: reward_fuel,
                collision_penalty,
                safe_speed,
                mode,
                paper_fleet,
            },
            ep: None,
        })
    }

    /// Starts an episode from `seed` (or, with `None`, from the last episode's stream):
    /// runs the warm-up; returns the observation.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let rng = match (seed, self.ep.as_mut()) {
            (Some(s), _) => ChaCha8Rng::seed_from_u64(s),
            (None, Some(e)) => ChaCha8Rng::seed_from_u64(e.rng.random()),
            (None, None) => {
                return Err(bad("the environment has had no episode: give a seed".into()))
            }
        };
        let cfg = &self.cfg;
        let ep = py.detach(|| new_episode(cfg, rng)).map_err(py_err)?;
        let obs = cfg.obs(&ep);
        self.ep = Some(ep);
        Ok(obs.into_pyarray(py))
    }

    /// One step: `actions` holds one acceleration per slot (m/s^2, clipped to the bounds;
    /// those of empty slots are ignored). Returns `(obs, reward, terminated, truncated)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f64, bool, bool)> {
        let cfg = &self.cfg;
        let ep = self
            .ep
            .as_mut()
            .ok_or_else(|| bad("the environment is not reset: call reset()".into()))?;
        if ep.done {
            return Err(bad("the episode has ended: call reset()".into()));
        }
        let n = cfg.num_rl;
        check(actions.len() == n, || {
            format!("give {n} action(s), one per slot, got {}", actions.len())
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
        Ok((
            out.obs.into_pyarray(py),
            out.reward,
            out.terminated,
            out.truncated,
        ))
    }

    /// The episode's traffic now: `(mean_speed_mps, vehicles, avs, slotted, left,
    /// outflow_veh_per_h, queued)`: the mean speed of the vehicles on the road, how many
    /// are there and how many are AVs, the AVs in slots, the vehicles that left since the
    /// warm-up, the outflow over the reward's window and the arrivals waiting to enter.
    fn traffic(&self) -> PyResult<(f64, usize, usize, usize, u64, f64, u64)> {
        let ep = self.ep()?;
        let st = ep.sim.state();
        let n = st.v_mps.len();
        let mean = if n == 0 {
            0.0
        } else {
            st.v_mps.iter().sum::<f64>() / n as f64
        };
        let avs = st.roles.iter().filter(|r| **r == Role::Av).count();
        Ok((
            mean,
            n,
            avs,
            ep.slots.len(),
            ep.left_episode,
            self.cfg.outflow(ep),
            ep.sim.outcome().road.queued,
        ))
    }

    /// The slotted AVs' vehicle ids, in slot order.
    fn slot_ids<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<u32>>> {
        Ok(PyArray1::from_slice(py, &self.ep()?.slots))
    }

    /// Every vehicle's speed now, m/s, in the state's order (a copy).
    fn speeds_mps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(PyArray1::from_slice(py, &self.ep()?.sim.state().v_mps))
    }

    /// The vehicles on the road now, in the state's order: `(ids, positions_m, speeds_mps,
    /// lanes, is_av)` (copies; positions are the fronts, m from the road's start).
    #[allow(clippy::type_complexity)]
    fn vehicles<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(
        Bound<'py, PyArray1<u32>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<u8>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let sim = &self.ep()?.sim;
        let st = sim.state();
        let lanes: Vec<u8> = sim
            .lanes_of()
            .map_or_else(|| vec![0; sim.len()], |l| l.to_vec());
        let av: Vec<bool> = st.roles.iter().map(|r| *r == Role::Av).collect();
        Ok((
            PyArray1::from_slice(py, sim.vehicle_ids()),
            PyArray1::from_slice(py, &st.x_m),
            PyArray1::from_slice(py, &st.v_mps),
            lanes.into_pyarray(py),
            av.into_pyarray(py),
        ))
    }

    /// Simulated time now, s (the warm-up included).
    fn time_s(&self) -> PyResult<f64> {
        Ok(self.ep()?.sim.time_s())
    }

    /// Steps taken this episode (after the warm-up).
    fn episode_steps(&self) -> PyResult<u64> {
        Ok(self.ep()?.steps)
    }

    /// The observation's bounds per slot, `(low, high)` of its 5 features.
    #[getter]
    fn obs_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        let c = V_CAP as f32;
        (vec![0.0, -c, 0.0, -c, 0.0], vec![c, c, 1.0, c, 1.0])
    }

    /// Slots (the action's length).
    #[getter]
    fn num_rl(&self) -> usize {
        self.cfg.num_rl
    }

    /// The episode's length in steps.
    #[getter]
    fn horizon_steps(&self) -> u64 {
        self.cfg.horizon_steps
    }

    /// The engine's step, s (one environment step is `sims_per_step` of them).
    #[getter]
    fn sim_step_s(&self) -> f64 {
        self.cfg.base.step_s
    }

    /// Engine steps per environment step.
    #[getter]
    fn sims_per_step(&self) -> u64 {
        self.cfg.sims_per_step
    }

    /// The scenario as TOML (after the options and overrides).
    fn scenario_toml(&self) -> String {
        self.cfg.base.to_toml()
    }
}

// The crate's lib has `test = false` (the workspace's `cargo test` skips it): run these with
// `cargo test --release -p stopgo-py --lib roadenv`; the Python tests cover the same ground.
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_roads_parse_and_validate() {
        for (toml, name, lanes, length) in [
            (MERGE_TOML, "flow-merge", 2, 700.0),
            (BOTTLENECK_TOML, "flow-bottleneck", 4, 985.0),
        ] {
            let sc = Scenario::from_toml_str(toml, name).unwrap();
            assert_eq!(sc.name, name);
            assert_eq!(sc.road.lanes(), lanes);
            assert_eq!(sc.road.length_m(), length);
            assert_eq!(sc.step_s, 0.5);
            assert!(matches!(sc.human.model, HumanModelSpec::Idm(_)));
        }
        let sc = Scenario::from_toml_str(BOTTLENECK_TOML, "b").unwrap();
        let ends = lane_ends_m(4, &sc.lane_drops, &sc.on_ramps);
        assert_eq!(ends[0], 550.0);
        assert_eq!(ends[1], 830.0);
        assert!(ends[2].is_infinite());
        assert_eq!(ends[3], 550.0);
        let sc = Scenario::from_toml_str(MERGE_TOML, "m").unwrap();
        let ends = lane_ends_m(2, &sc.lane_drops, &sc.on_ramps);
        assert_eq!(ends[0], 600.0);
        assert!(ends[1].is_infinite());
    }

    #[test]
    fn idm_is_at_rest_in_equilibrium_and_free_on_an_empty_road() {
        let p = IdmParams {
            v0_mps: 30.0,
            t_headway_s: 1.0,
            a_max_mps2: 1.0,
            b_comf_mps2: 1.5,
            delta: 4.0,
            s0_m: 2.0,
        };
        assert_eq!(idm_accel(&p, 0.0, None), 1.0);
        assert_eq!(idm_accel(&p, 30.0, None), 0.0);
        // At 20 m/s behind a leader as fast, the equilibrium gap s* / sqrt(1 - (v/v0)^4).
        let v: f64 = 20.0;
        let s = (2.0 + v) / (1.0 - (v / 30.0).powi(4)).sqrt();
        assert!(idm_accel(&p, v, Some((s, v))).abs() < 1e-12);
        assert!(idm_accel(&p, v, Some((0.5 * s, v))) < -1.0);
    }
}
