//! `RingBatch`: a batch of rings stepped in one call, the core of the
//! Gymnasium environments (`stopgo/Ring-v0` and its vector form).
//!
//! Each ring is a [`Sim`] of the base scenario with its own length and
//! vehicle count per episode; its AVs drive as humans through the warm-up,
//! then take the agent's commands through the `external` law. Observations,
//! rewards and episode ends are computed here, so one environment step is
//! one call from Python.

use crate::convert::scenario;
use crate::py_err;
use numpy::ndarray::{Array1, Array3};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use stopgo_core::control::laws::{ControllerSpec, ExternalParams};
use stopgo_core::control::sensing::GapSensor;
use stopgo_core::engine::IDEAL_LAG_S;
use stopgo_core::scenario::{EventSpec, Fleet};
use stopgo_core::vehicle::fuel::FuelModel;
use stopgo_core::{Scenario, Sim, StopgoError};

/// The base scenario of the environments: the paper's ring, all human.
pub const DEFAULT_SCENARIO: &str = "ring-human-22";

/// What the agent's action is.
#[derive(Clone, Copy, PartialEq)]
enum ActionMode {
    /// The AV's commanded velocity, m/s.
    Velocity,
    /// The AV's acceleration, m/s^2 (through ideal actuation: v_cmd = v + lag a).
    Accel,
}

/// The reward's weights: speed (mean speed, m/s), accel (mean squared
/// acceleration, m²/s⁴), fuel (total fuel rate, l/h).
#[derive(Clone, Copy)]
struct Weights {
    speed: f64,
    accel: f64,
    fuel: f64,
}

/// Everything that is the same for every ring and episode.
struct Config {
    base: Scenario,
    n_avs: usize,
    warmup_steps: u64,
    horizon_steps: u64,
    ring_length_m: (f64, f64),
    vehicles: (usize, usize),
    action: ActionMode,
    v_max_mps: f64,
    a_max_mps2: f64,
    history: usize,
    all_speeds: bool,
    /// Observations through each AV's gap sensor (`observe="sensed"`), or the true state.
    sensed: bool,
    weights: Weights,
    collision_penalty: f64,
    safe_speed: bool,
}

impl Config {
    /// Values per AV in one observation.
    fn obs_dim(&self) -> usize {
        3 * self.history + if self.all_speeds { self.vehicles.1 } else { 0 }
    }
}

/// One ring and its episode.
struct Ring {
    sim: Sim,
    /// AV indices and ids.
    avs: Vec<(usize, u32)>,
    /// Episode steps taken after the warm-up.
    steps: u64,
    /// The last `history` local observations per AV, newest last.
    past: Vec<Vec<[f64; 3]>>,
    /// Per AV, a gap sensor of the scenario's `av.sensing` (empty: true observations).
    sensors: Vec<GapSensor>,
    fuel: Option<Vec<Box<dyn FuelModel>>>,
    rng: ChaCha8Rng,
    /// The episode ended at the last step; the next step resets it (vector autoreset).
    done: bool,
    episode_return: f64,
}

impl Ring {
    /// AV `k` (index `i`)'s observation: its speed, gap and dv, the true state the last
    /// step sensed or, with sensors, through its own sensor.
    fn local(&self, k: usize, i: usize) -> [f64; 3] {
        let st = self.sim.state();
        let (v, g, dv) = (st.v_mps[i], st.gap_m[i], st.v_lead_mps[i] - st.v_mps[i]);
        match self.sensors.get(k) {
            Some(s) => {
                let (gs, dvs) = s.estimate(g, dv);
                [v, gs, dvs]
            }
            None => [v, g, dv],
        }
    }

    /// Offers each AV's sensor the gap the last step sensed, at that step's start (when
    /// the AV's own sensor took it).
    fn sense(&mut self) {
        let t = self.sim.time_s() - self.sim.step_s();
        let st = self.sim.state();
        for (s, &(i, _)) in self.sensors.iter_mut().zip(&self.avs) {
            s.observe(t, st.gap_m[i]);
        }
    }

    fn remember(&mut self, history: usize) {
        for (k, &(i, _)) in self.avs.clone().iter().enumerate() {
            let o = self.local(k, i);
            let p = &mut self.past[k];
            if p.len() == history {
                p.remove(0);
            }
            p.push(o);
        }
    }

    fn write_obs(&self, cfg: &Config, out: &mut [f64]) {
        let d = cfg.obs_dim();
        let speeds = &self.sim.state().v_mps;
        for (k, p) in self.past.iter().enumerate() {
            let o = &mut out[k * d..(k + 1) * d];
            o.fill(0.0);
            // Oldest first; a short history repeats the oldest observation.
            for h in 0..cfg.history {
                let src = p[(h + p.len()).saturating_sub(cfg.history).min(p.len() - 1)];
                o[3 * h..3 * h + 3].copy_from_slice(&src);
            }
            if cfg.all_speeds {
                o[3 * cfg.history..3 * cfg.history + speeds.len()].copy_from_slice(speeds);
            }
        }
    }

    fn reward(&self, cfg: &Config) -> f64 {
        let st = self.sim.state();
        let n = st.v_mps.len() as f64;
        let w = cfg.weights;
        let mut r = 0.0;
        if w.speed != 0.0 {
            r += w.speed * st.v_mps.iter().sum::<f64>() / n;
        }
        if w.accel != 0.0 {
            r -= w.accel * st.a_mps2.iter().map(|a| a * a).sum::<f64>() / n;
        }
        if w.fuel != 0.0 {
            if let Some(models) = &self.fuel {
                let total: f64 = models
                    .iter()
                    .zip(&st.v_mps)
                    .zip(&st.a_mps2)
                    .map(|((m, v), a)| m.rate_l_per_h(*v, *a))
                    .sum();
                r -= w.fuel * total;
            }
        }
        r
    }
}

/// The scenario of one episode: the base with this ring length, vehicle
/// count, AV events at the end of the warm-up, and the episode's seed.
fn episode_scenario(
    cfg: &Config,
    seed: u64,
    length_m: f64,
    n: usize,
) -> stopgo_core::Result<Scenario> {
    let mut sc = cfg.base.clone();
    sc.seed = seed;
    sc.road = stopgo_core::network::Road::ring(length_m);
    sc.vehicles.count = n;
    sc.duration_s = (cfg.warmup_steps.max(1) + cfg.horizon_steps) as f64 * sc.step_s;
    sc.output_hz = 1.0 / sc.step_s;
    sc.intervals.clear();
    sc.groups.clear();
    let ids = sc.vehicle_ids();
    // The AVs engage one step before the warm-up ends (holding their speed for
    // that step), so the agent's first command finds them under the external law.
    let t_s = cfg.warmup_steps.saturating_sub(1) as f64 * sc.step_s;
    sc.events = (0..cfg.n_avs)
        .map(|k| EventSpec {
            t_s,
            vehicle: Some(ids[k * n / cfg.n_avs]),
            group: None,
            controller: Some(ControllerSpec::External(ExternalParams {})),
            human: false,
            u_mps: None,
            u_mph: None,
            u_source: None,
            label: None,
        })
        .collect();
    sc.validate("env")?;
    Ok(sc)
}

fn new_ring(cfg: &Config, mut rng: ChaCha8Rng) -> stopgo_core::Result<Ring> {
    let (lo, hi) = cfg.ring_length_m;
    let length = if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        lo
    };
    let (nlo, nhi) = cfg.vehicles;
    let n = if nhi > nlo {
        rng.random_range(nlo..=nhi)
    } else {
        nlo
    };
    let seed: u64 = rng.random();
    let sc = episode_scenario(cfg, seed, length, n)?;
    let sim = Sim::new(&sc)?;
    let avs: Vec<(usize, u32)> = sc
        .events
        .iter()
        .filter_map(|e| e.vehicle)
        .map(|id| ((id_index(&sim, id)), id))
        .collect();
    // Each AV's sensor, seeded from the episode's stream (drawn only where observations
    // are sensed: true ones keep the stream as it was), sampling through the warm-up.
    let sensors: Vec<GapSensor> = if cfg.sensed {
        avs.iter()
            .map(|_| GapSensor::new(sc.av.sensing, ChaCha8Rng::seed_from_u64(rng.random())))
            .collect()
    } else {
        Vec::new()
    };
    let fuel = sc
        .fuel
        .build(sim.vehicle_ids(), sc.vehicles.fleet == Some(Fleet::Paper));
    let mut ring = Ring {
        past: vec![Vec::with_capacity(cfg.history); avs.len()],
        sensors,
        sim,
        avs,
        steps: 0,
        fuel,
        rng,
        done: false,
        episode_return: 0.0,
    };
    for _ in 0..cfg.warmup_steps.max(1) {
        ring.sim.step(&mut [])?;
        ring.sense();
    }
    ring.remember(cfg.history);
    Ok(ring)
}

/// The stream of a ring's next episode, drawn from its current one.
fn next_rng(ring: &mut Ring) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(ring.rng.random())
}

fn id_index(sim: &Sim, id: u32) -> usize {
    sim.vehicle_ids().iter().position(|x| *x == id).unwrap_or(0)
}

/// What one step of one ring gave.
struct StepResult {
    reward: f64,
    terminated: bool,
    truncated: bool,
}

/// Krauss's safe speed (SUMO's default): the fastest speed from which the AV
/// can still stop behind a leader braking at `B` with reaction time `TAU`.
pub(crate) fn safe_speed_mps(gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64 {
    const TAU_S: f64 = 1.0;
    const B_MPS2: f64 = 4.5;
    let v_bar = 0.5 * (v_mps + v_lead_mps);
    (v_lead_mps + (gap_m - v_lead_mps * TAU_S) / (v_bar / B_MPS2 + TAU_S)).max(0.0)
}

fn step_ring(cfg: &Config, ring: &mut Ring, actions: &[f64]) -> stopgo_core::Result<StepResult> {
    for (k, &(i, id)) in ring.avs.iter().enumerate() {
        let a = actions[k];
        if !a.is_finite() {
            return Err(StopgoError::Invalid(format!(
                "action for AV {k} is {a}: actions must be finite"
            )));
        }
        let v_cmd = match cfg.action {
            ActionMode::Velocity => a.clamp(0.0, cfg.v_max_mps),
            ActionMode::Accel => {
                let v = ring.sim.state().v_mps[i];
                (v + IDEAL_LAG_S * a.clamp(-cfg.a_max_mps2, cfg.a_max_mps2))
                    .clamp(0.0, cfg.v_max_mps)
            }
        };
        let v_cmd = if cfg.safe_speed {
            let st = ring.sim.state();
            v_cmd.min(safe_speed_mps(st.gap_m[i], st.v_mps[i], st.v_lead_mps[i]))
        } else {
            v_cmd
        };
        ring.sim.set_external_command(id, v_cmd)?;
    }
    let stepped = ring.sim.step(&mut []);
    ring.steps += 1;
    match stepped {
        Err(StopgoError::Collision { .. }) => Ok(StepResult {
            reward: -cfg.collision_penalty,
            terminated: true,
            truncated: false,
        }),
        Err(e) => Err(e),
        Ok(()) => {
            ring.sense();
            ring.remember(cfg.history);
            Ok(StepResult {
                reward: ring.reward(cfg),
                terminated: false,
                truncated: ring.steps >= cfg.horizon_steps,
            })
        }
    }
}

/// A batch of rings for reinforcement learning: `reset` and `step` take and
/// give arrays over the batch (observations `(rings, avs, obs_dim)`).
#[pyclass(module = "stopgo._stopgo")]
pub struct RingBatch {
    cfg: Config,
    rings: Vec<Option<Ring>>,
    threads: usize,
    pool: Option<rayon::ThreadPool>,
}

fn parse_action(s: &str) -> PyResult<ActionMode> {
    match s {
        "velocity" => Ok(ActionMode::Velocity),
        "accel" | "acceleration" => Ok(ActionMode::Accel),
        _ => Err(PyValueError::new_err(format!(
            "action_mode: `{s}` is not velocity or accel"
        ))),
    }
}

fn check(ok: bool, msg: impl FnOnce() -> String) -> PyResult<()> {
    if ok {
        Ok(())
    } else {
        Err(crate::StopgoError::new_err(msg()))
    }
}

impl RingBatch {
    /// Ring `ring`, once it has been reset.
    fn ring(&self, ring: usize) -> PyResult<&Ring> {
        self.rings
            .get(ring)
            .and_then(Option::as_ref)
            .ok_or_else(|| crate::StopgoError::new_err(format!("ring {ring} is not reset")))
    }
}

#[pymethods]
impl RingBatch {
    /// A batch of `num_rings` rings of `scenario` (its human model, noise,
    /// AV hardware and step), `n_avs` AVs each evenly spaced.
    #[new]
    #[pyo3(signature = (num_rings=1, *, scenario_=None, overrides=None, n_avs=1, warmup_s=75.0, horizon_s=300.0,
        ring_length_m=(220.0, 270.0), vehicles=(22, 22), step_s=0.1, action_mode="velocity",
        v_max_mps=30.0, a_max_mps2=3.0, history=1, observe="sensed", observe_all_speeds=false,
        reward_speed=1.0, reward_accel=0.0, reward_fuel=0.0, collision_penalty=100.0,
        ideal_actuation=true, safe_speed=true, threads=1))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        num_rings: usize,
        scenario_: Option<&Bound<'_, PyAny>>,
        overrides: Option<&Bound<'_, PyDict>>,
        n_avs: usize,
        warmup_s: f64,
        horizon_s: f64,
        ring_length_m: (f64, f64),
        vehicles: (usize, usize),
        step_s: f64,
        action_mode: &str,
        v_max_mps: f64,
        a_max_mps2: f64,
        history: usize,
        observe: &str,
        observe_all_speeds: bool,
        reward_speed: f64,
        reward_accel: f64,
        reward_fuel: f64,
        collision_penalty: f64,
        ideal_actuation: bool,
        safe_speed: bool,
        threads: usize,
    ) -> PyResult<Self> {
        let mut base = match scenario_ {
            Some(s) => scenario(s, overrides)?,
            None => crate::convert::with_overrides(
                Scenario::built_in(DEFAULT_SCENARIO).map_err(py_err)?,
                DEFAULT_SCENARIO,
                overrides,
            )?,
        };
        check(num_rings >= 1, || "num_rings must be at least 1".into())?;
        check(n_avs >= 1, || "n_avs must be at least 1".into())?;
        check(history >= 1, || "history must be at least 1".into())?;
        check(threads >= 1, || "threads must be at least 1".into())?;
        check(step_s.is_finite() && step_s > 0.0, || {
            format!("step_s must be positive, got {step_s}")
        })?;
        check(warmup_s.is_finite() && warmup_s >= 0.0, || {
            format!("warmup_s must be >= 0, got {warmup_s}")
        })?;
        check(horizon_s.is_finite() && horizon_s >= step_s, || {
            format!("horizon_s must be at least one step, got {horizon_s}")
        })?;
        let (lo, hi) = ring_length_m;
        check(
            lo.is_finite() && hi.is_finite() && lo > 0.0 && hi >= lo,
            || format!("ring_length_m must be (low, high) with 0 < low <= high, got ({lo}, {hi})"),
        )?;
        let (nlo, nhi) = vehicles;
        check(nlo >= 2 && nhi >= nlo, || {
            format!("vehicles must be (low, high) with 2 <= low <= high, got ({nlo}, {nhi})")
        })?;
        check(n_avs < nlo, || {
            format!("n_avs ({n_avs}) must be below the fewest vehicles ({nlo})")
        })?;
        check(v_max_mps.is_finite() && v_max_mps > 0.0, || {
            format!("v_max_mps must be positive, got {v_max_mps}")
        })?;
        check(a_max_mps2.is_finite() && a_max_mps2 > 0.0, || {
            format!("a_max_mps2 must be positive, got {a_max_mps2}")
        })?;
        for (name, w) in [
            ("reward_speed", reward_speed),
            ("reward_accel", reward_accel),
            ("reward_fuel", reward_fuel),
            ("collision_penalty", collision_penalty),
        ] {
            check(w.is_finite(), || format!("{name} must be finite, got {w}"))?;
        }
        base.step_s = step_s;
        base.av.ideal_actuation = ideal_actuation;
        let action = parse_action(action_mode)?;
        let sensed = match observe {
            "sensed" => true,
            "true" => false,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "observe: `{observe}` is not sensed or true"
                )))
            }
        };
        check(action != ActionMode::Accel || ideal_actuation, || {
            "action_mode=\"accel\" needs ideal_actuation=True: through the low-level controller and plant a commanded acceleration is not what the AV does".into()
        })?;
        check(
            reward_fuel == 0.0 || base.fuel.build(&[1], false).is_some(),
            || "reward: a fuel weight needs a fuel model, and the scenario's fuel is `none`".into(),
        )?;
        let cfg = Config {
            base,
            n_avs,
            warmup_steps: (warmup_s / step_s).round() as u64,
            horizon_steps: ((horizon_s / step_s).round() as u64).max(1),
            ring_length_m,
            vehicles,
            action,
            v_max_mps,
            a_max_mps2,
            history,
            all_speeds: observe_all_speeds,
            sensed,
            weights: Weights {
                speed: reward_speed,
                accel: reward_accel,
                fuel: reward_fuel,
            },
            collision_penalty,
            safe_speed,
        };
        // Both ends of the ranges must make valid scenarios.
        for (l, n) in [(lo, nlo), (hi, nhi)] {
            episode_scenario(&cfg, 0, l, n).map_err(py_err)?;
        }
        // As many threads as asked, capped at the rings and the cores.
        let threads = stopgo_core::threads::capped(Some(threads), num_rings);
        let pool = if threads.used > 1 {
            Some(threads.pool().map_err(py_err)?)
        } else {
            None
        };
        let threads = threads.used;
        Ok(RingBatch {
            rings: (0..num_rings).map(|_| None).collect(),
            cfg,
            threads,
            pool,
        })
    }

    /// Number of rings.
    #[getter]
    fn num_rings(&self) -> usize {
        self.rings.len()
    }

    /// AVs per ring.
    #[getter]
    fn n_avs(&self) -> usize {
        self.cfg.n_avs
    }

    /// Values per AV in an observation.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.cfg.obs_dim()
    }

    /// Worker threads of a batch step (the count asked for, capped at the rings and
    /// the cores).
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// Starts a new episode on ring `ring` from `seed` (its length, vehicle
    /// count and every random stream follow from it), or, with `None`, from the
    /// ring's own stream (as the batch's autoreset does); returns its
    /// observation, flat: `avs × obs_dim` values.
    #[pyo3(signature = (ring, seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        ring: usize,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        check(ring < self.rings.len(), || {
            format!("no ring {ring} (the batch has {})", self.rings.len())
        })?;
        let rng = match (seed, self.rings[ring].as_mut()) {
            (Some(s), _) => ChaCha8Rng::seed_from_u64(s),
            (None, Some(r)) => next_rng(r),
            (None, None) => {
                return Err(crate::StopgoError::new_err(format!(
                    "ring {ring} has had no episode: give a seed"
                )))
            }
        };
        let cfg = &self.cfg;
        let r = py.detach(|| new_ring(cfg, rng)).map_err(py_err)?;
        let mut obs = vec![0.0; cfg.n_avs * cfg.obs_dim()];
        r.write_obs(cfg, &mut obs);
        self.rings[ring] = Some(r);
        Ok(PyArray1::from_vec(py, obs))
    }

    /// Resets every ring, ring k from `seed + k`; returns observations `(rings, avs, obs_dim)`.
    fn reset_all<'py>(&mut self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyAny>> {
        let cfg = &self.cfg;
        let n = self.rings.len();
        let made: Vec<stopgo_core::Result<Ring>> = py.detach(|| {
            let go = || {
                use rayon::prelude::*;
                (0..n)
                    .into_par_iter()
                    .map(|k| new_ring(cfg, ChaCha8Rng::seed_from_u64(seed.wrapping_add(k as u64))))
                    .collect()
            };
            match &self.pool {
                Some(p) => p.install(go),
                None => (0..n)
                    .map(|k| new_ring(cfg, ChaCha8Rng::seed_from_u64(seed.wrapping_add(k as u64))))
                    .collect(),
            }
        });
        let d = cfg.obs_dim() * cfg.n_avs;
        let mut obs = vec![0.0; n * d];
        for (k, r) in made.into_iter().enumerate() {
            let r = r.map_err(py_err)?;
            r.write_obs(cfg, &mut obs[k * d..(k + 1) * d]);
            self.rings[k] = Some(r);
        }
        Ok(Array3::from_shape_vec((n, cfg.n_avs, cfg.obs_dim()), obs)
            .map_err(py_err)?
            .into_pyarray(py)
            .into_any())
    }

    /// One step of ring `ring` with one action per AV: `(obs, reward,
    /// terminated, truncated)`, the observation flat (`avs × obs_dim`).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        ring: usize,
        actions: Vec<f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, f64, bool, bool)> {
        let cfg = &self.cfg;
        check(actions.len() == cfg.n_avs, || {
            format!("give {} action(s), got {}", cfg.n_avs, actions.len())
        })?;
        let r = self
            .rings
            .get_mut(ring)
            .and_then(Option::as_mut)
            .ok_or_else(|| crate::StopgoError::new_err(format!("ring {ring} is not reset")))?;
        if r.done {
            return Err(crate::StopgoError::new_err(
                "the episode has ended (terminated or truncated): call reset()",
            ));
        }
        let s = step_ring(cfg, r, &actions).map_err(py_err)?;
        r.done = s.terminated || s.truncated;
        let mut obs = vec![0.0; cfg.n_avs * cfg.obs_dim()];
        r.write_obs(cfg, &mut obs);
        Ok((
            PyArray1::from_vec(py, obs),
            s.reward,
            s.terminated,
            s.truncated,
        ))
    }

    /// One step of every ring, actions `(rings, avs)`, in one call (the
    /// interpreter lock released, rings on `threads` threads). A ring whose
    /// episode ended at the previous step is reset instead (its next seed drawn
    /// from its own stream), giving its first observation, reward 0 and no end
    /// (Gymnasium's next-step autoreset). Returns `(obs, rewards, terminated,
    /// truncated, episode_returns)`, the last being each ring's return so far.
    #[allow(clippy::type_complexity)]
    fn step_all<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyAny>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<f64>>,
    )> {
        let cfg = &self.cfg;
        let n = self.rings.len();
        let shape = actions.shape();
        check(shape == [n, cfg.n_avs], || {
            format!(
                "actions must have shape ({n}, {}), got {shape:?}",
                cfg.n_avs
            )
        })?;
        let acts = actions.as_array().to_owned();
        check(self.rings.iter().all(Option::is_some), || {
            "reset the batch first (reset_all)".into()
        })?;
        let d = cfg.obs_dim() * cfg.n_avs;
        let mut obs = vec![0.0; n * d];
        let mut rew = vec![0.0; n];
        let mut term = vec![false; n];
        let mut trunc = vec![false; n];
        let mut ret = vec![0.0; n];
        let rings = &mut self.rings;
        let pool = &self.pool;
        let result: stopgo_core::Result<()> = py.detach(|| {
            let one = |(k, ((((r, o), rw), (te, tr)), rt)): (
                usize,
                (
                    (
                        ((&mut Option<Ring>, &mut [f64]), &mut f64),
                        (&mut bool, &mut bool),
                    ),
                    &mut f64,
                ),
            )|
             -> stopgo_core::Result<()> {
                let ring = r.as_mut().expect("checked above");
                if ring.done {
                    let rng = next_rng(ring);
                    *ring = new_ring(cfg, rng)?;
                } else {
                    let row = acts.row(k);
                    let a = row
                        .as_slice()
                        .map(<[f64]>::to_vec)
                        .unwrap_or_else(|| row.to_vec());
                    let s = step_ring(cfg, ring, &a)?;
                    *rw = s.reward;
                    *te = s.terminated;
                    *tr = s.truncated;
                    ring.episode_return += s.reward;
                    ring.done = s.terminated || s.truncated;
                }
                *rt = ring.episode_return;
                ring.write_obs(cfg, o);
                Ok(())
            };
            let flags: Vec<(&mut bool, &mut bool)> =
                term.iter_mut().zip(trunc.iter_mut()).collect();
            let items = rings
                .iter_mut()
                .zip(obs.chunks_mut(d))
                .zip(rew.iter_mut())
                .zip(flags)
                .zip(ret.iter_mut())
                .enumerate();
            match pool {
                Some(p) => p.install(|| {
                    use rayon::prelude::*;
                    items
                        .collect::<Vec<_>>()
                        .into_par_iter()
                        .with_min_len(8)
                        .try_for_each(one)
                }),
                None => items.into_iter().try_for_each(one),
            }
        });
        result.map_err(py_err)?;
        let obs = Array3::from_shape_vec((n, cfg.n_avs, cfg.obs_dim()), obs)
            .map_err(py_err)?
            .into_pyarray(py)
            .into_any();
        Ok((
            obs,
            Array1::from(rew).into_pyarray(py),
            Array1::from(term).into_pyarray(py),
            Array1::from(trunc).into_pyarray(py),
            Array1::from(ret).into_pyarray(py),
        ))
    }

    /// Ring `ring`'s vehicle speeds now, m/s (a copy).
    fn speeds_mps<'py>(&self, py: Python<'py>, ring: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let r = self.ring(ring)?;
        Ok(PyArray1::from_slice(py, &r.sim.state().v_mps))
    }

    /// Ring `ring`'s vehicle positions on the ring now, m (a copy).
    fn positions_m<'py>(
        &self,
        py: Python<'py>,
        ring: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let r = self.ring(ring)?;
        let road = r.sim.road();
        let x: Vec<f64> = r.sim.state().x_m.iter().map(|x| road.wrap(*x)).collect();
        Ok(PyArray1::from_vec(py, x))
    }

    /// Ring `ring`'s AVs as indices into its vehicles (driving order).
    fn av_indices(&self, ring: usize) -> PyResult<Vec<usize>> {
        let r = self.ring(ring)?;
        Ok(r.avs.iter().map(|a| a.0).collect())
    }

    /// Ring `ring`'s length (m), vehicle count and AV ids this episode.
    fn episode_info(&self, ring: usize) -> PyResult<(f64, usize, Vec<u32>)> {
        let r = self.ring(ring)?;
        Ok((
            r.sim.road().length_m(),
            r.sim.len(),
            r.avs.iter().map(|a| a.1).collect(),
        ))
    }
}
