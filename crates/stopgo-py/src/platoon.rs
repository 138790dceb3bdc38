//! `PlatoonCore`: the core of `stopgo/Platoon-v0`, an AV and N human drivers
//! behind a leader replayed from a recorded speed series (as the field's RL
//! controllers were trained: one AV and 5 IDM followers, 0.1 s steps).
//!
//! Each episode is a [`Sim`] of an open road whose first vehicle replays one
//! series (drawn from the given files) from a drawn start time; the AV right
//! behind it takes the agent's commands through the `external` law, and the
//! humans follow it on the IDM. The AV's observation goes through a
//! [`GapSensor`] of the scenario's AV sensing settings (a 0.3 s least-squares
//! window by default, sampled at most once a step), or is the true state. One
//! environment step is one call.

use crate::py_err;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;
use stopgo_core::control::laws::ControllerSpec;
use stopgo_core::control::sensing::GapSensor;
use stopgo_core::engine::IDEAL_LAG_S;
use stopgo_core::scenario::leader::{LeaderSpec, SpeedSeries};
use stopgo_core::vehicle::fuel::FuelModel;
use stopgo_core::{Scenario, Sim, StopgoError};

/// What the agent's action is.
#[derive(Clone, Copy, PartialEq)]
enum ActionMode {
    /// The AV's acceleration, m/s^2 (through ideal actuation: v_cmd = v + lag a).
    Accel,
    /// The AV's commanded velocity, m/s.
    Velocity,
}

/// The energy term of the reward.
#[derive(Clone, Copy, PartialEq)]
enum Energy {
    /// Mean fuel rate of the AV and its followers, l/h (the scenario's VT-Micro model).
    Fuel,
    /// Mean squared acceleration of the AV and its followers, m²/s⁴.
    Accel,
}

/// Who drives the AV.
#[derive(Clone, Copy, PartialEq)]
enum AvMode {
    /// The agent, through the `external` law.
    Rl,
    /// The AV is one more human driver (the followers' IDM and noise); actions are ignored.
    Human,
    /// One of stopgo's laws (the event's controller); actions are ignored.
    Law,
}

/// One recorded series: its file, its samples and span.
#[derive(Clone)]
struct Series {
    path: String,
    /// The series, read once.
    data: Arc<SpeedSeries>,
    t0_s: f64,
    t1_s: f64,
    /// Its mean speed, m/s (a law's set point when none is given).
    mean_mps: f64,
}

#[derive(Clone)]
struct Config {
    base: Scenario,
    series: Vec<Series>,
    n_humans: usize,
    horizon_steps: u64,
    action: ActionMode,
    a_min_mps2: f64,
    a_max_mps2: f64,
    v_max_mps: f64,
    energy: Energy,
    w_energy: f64,
    w_gap: f64,
    gap_min_m: f64,
    gap_max_m: f64,
    collision_penalty: f64,
    sensed: bool,
    normalize: bool,
    safe_speed: bool,
    mode: AvMode,
    av_u_mps: Option<f64>,
}

/// Normalization scales of the observation (with `normalize`): speeds by 30 m/s, the gap by 100 m.
const V_SCALE_MPS: f64 = 30.0;
const GAP_SCALE_M: f64 = 100.0;

struct Episode {
    sim: Sim,
    av: (usize, u32),
    leader: usize,
    /// The AV and its followers (indices).
    platoon: Vec<usize>,
    sensor: GapSensor,
    fuel: Option<Vec<Box<dyn FuelModel>>>,
    series: usize,
    start_s: f64,
    horizon_steps: u64,
    steps: u64,
    done: bool,
    rng: ChaCha8Rng,
}

impl Episode {
    /// The AV's observation: speed, gap and leader speed (sensed or true).
    fn obs(&self, cfg: &Config) -> [f64; 3] {
        let st = self.sim.state();
        let i = self.av.0;
        let (v, g, vl) = (st.v_mps[i], st.gap_m[i], st.v_lead_mps[i]);
        let (g, vl) = if cfg.sensed {
            let (gs, dv) = self.sensor.estimate(g, vl - v);
            (gs, v + dv)
        } else {
            (g, vl)
        };
        if cfg.normalize {
            [v / V_SCALE_MPS, g / GAP_SCALE_M, vl / V_SCALE_MPS]
        } else {
            [v, g, vl]
        }
    }

    fn sense(&mut self) {
        let st = self.sim.state();
        self.sensor.observe(self.sim.time_s(), st.gap_m[self.av.0]);
    }

    fn reward(&self, cfg: &Config) -> f64 {
        let st = self.sim.state();
        let n = self.platoon.len() as f64;
        let mut r = 0.0;
        if cfg.w_energy != 0.0 {
            let e = match (cfg.energy, &self.fuel) {
                (Energy::Fuel, Some(models)) => self
                    .platoon
                    .iter()
                    .map(|&i| models[i].rate_l_per_h(st.v_mps[i], st.a_mps2[i]))
                    .sum::<f64>(),
                _ => self
                    .platoon
                    .iter()
                    .map(|&i| st.a_mps2[i] * st.a_mps2[i])
                    .sum::<f64>(),
            };
            r -= cfg.w_energy * e / n;
        }
        if cfg.w_gap != 0.0 {
            let g = st.gap_m[self.av.0];
            r -= cfg.w_gap * ((cfg.gap_min_m - g).max(0.0) + (g - cfg.gap_max_m).max(0.0));
        }
        r
    }
}

fn id_index(sim: &Sim, id: u32) -> usize {
    sim.vehicle_ids().iter().position(|x| *x == id).unwrap_or(0)
}

/// A new episode: series `forced` or a drawn one, a drawn start, seeds from `rng`.
fn new_episode(
    cfg: &Config,
    mut rng: ChaCha8Rng,
    forced: Option<usize>,
) -> stopgo_core::Result<Episode> {
    let drawn = rng.random_range(0..cfg.series.len());
    let k = forced.unwrap_or(drawn);
    let s = &cfg.series[k];
    let step = cfg.base.step_s;
    let span = s.t1_s - s.t0_s;
    // The series must cover the episode's steps and the one before them.
    let span_steps = ((span / step + 1e-9).floor() as u64).max(2);
    let horizon_steps = cfg.horizon_steps.min(span_steps - 1);
    let slack_steps = span_steps - horizon_steps - 1;
    let start_s = s.t0_s + rng.random_range(0..=slack_steps) as f64 * step;
    let mut sc = cfg.base.clone();
    sc.seed = rng.random();
    sc.duration_s = (horizon_steps + 1) as f64 * step;
    sc.leader = Some(LeaderSpec {
        series: None,
        series_path: Some(s.path.clone()),
        speed_mps: None,
        vehicle_id: None,
        start_s,
        preloaded: Some(Arc::clone(&s.data)),
    });
    if cfg.mode == AvMode::Law {
        for e in &mut sc.events {
            e.u_mps = Some(cfg.av_u_mps.unwrap_or(s.mean_mps));
        }
    }
    let mut sim = Sim::new(&sc)?;
    let n = cfg.n_humans;
    let av_id = n as u32 + 1;
    let av = (id_index(&sim, av_id), av_id);
    let leader = id_index(&sim, n as u32 + 2);
    let platoon = (1..=av_id).map(|id| id_index(&sim, id)).collect();
    let fuel = sc.fuel.build(sim.vehicle_ids(), false);
    // The sensor is offered the gap once a step: at most one sample a step, so that
    // its window (0.3 s by default) holds the samples of its length of time.
    let mut sensing = sc.av.sensing;
    sensing.rate_hz = sensing.rate_hz.min(1.0 / step);
    let sensor = GapSensor::new(sensing, ChaCha8Rng::seed_from_u64(rng.random()));
    // One step before the agent's first: the AV takes the external law at 0 s
    // (holding its speed through this step), so the first command finds it there.
    sim.step(&mut [])?;
    let mut ep = Episode {
        sim,
        av,
        leader,
        platoon,
        sensor,
        fuel,
        series: k,
        start_s,
        horizon_steps,
        steps: 0,
        done: false,
        rng,
    };
    ep.sense();
    Ok(ep)
}

struct StepResult {
    reward: f64,
    terminated: bool,
    truncated: bool,
}

fn step_episode(cfg: &Config, ep: &mut Episode, a: f64) -> stopgo_core::Result<StepResult> {
    if !a.is_finite() {
        return Err(StopgoError::Invalid(format!(
            "the action is {a}: it must be finite"
        )));
    }
    if cfg.mode == AvMode::Rl {
        command(cfg, ep, a)?;
    }
    let stepped = ep.sim.step(&mut []);
    ep.steps += 1;
    match stepped {
        Err(StopgoError::Collision { .. }) => Ok(StepResult {
            reward: -cfg.collision_penalty,
            terminated: true,
            truncated: false,
        }),
        Err(e) => Err(e),
        Ok(()) => {
            ep.sense();
            Ok(StepResult {
                reward: ep.reward(cfg),
                terminated: false,
                truncated: ep.steps >= ep.horizon_steps,
            })
        }
    }
}

/// Commands the AV with the agent's action `a` (through the external law).
fn command(cfg: &Config, ep: &mut Episode, a: f64) -> stopgo_core::Result<()> {
    let i = ep.av.0;
    let (v, gap, vl) = {
        let st = ep.sim.state();
        (st.v_mps[i], st.gap_m[i], st.v_lead_mps[i])
    };
    let v_cmd = match cfg.action {
        ActionMode::Accel => {
            (v + IDEAL_LAG_S * a.clamp(cfg.a_min_mps2, cfg.a_max_mps2)).clamp(0.0, cfg.v_max_mps)
        }
        ActionMode::Velocity => a.clamp(0.0, cfg.v_max_mps),
    };
    let v_cmd = if cfg.safe_speed {
        v_cmd.min(crate::env::safe_speed_mps(gap, v, vl))
    } else {
        v_cmd
    };
    ep.sim.set_external_command(ep.av.1, v_cmd)
}

fn bad(msg: String) -> PyErr {
    pyo3::exceptions::PyValueError::new_err(msg)
}

fn check(ok: bool, msg: impl FnOnce() -> String) -> PyResult<()> {
    if ok {
        Ok(())
    } else {
        Err(bad(msg()))
    }
}

/// The platoon's scenario (without its leader series): an open road, `n_humans`
/// IDM drivers behind the AV behind the leader, the field's parameters.
#[allow(clippy::too_many_arguments)]
fn base_toml(
    n_humans: usize,
    step_s: f64,
    length_m: f64,
    idm: (f64, f64, f64, f64, f64),
    accel: (f64, f64),
    noise_mps2: f64,
) -> String {
    let (v0, t, a, b, s0) = idm;
    // White acceleration noise of std `noise_mps2` per step: sigma / sqrt(dt) = noise.
    let noise = if noise_mps2 > 0.0 {
        format!(
            "[noise]\nkind = \"white-accel\"\nsigma = {}\n",
            noise_mps2 * step_s.sqrt()
        )
    } else {
        "[noise]\nkind = \"none\"\n".to_string()
    };
    format!(
        r#"name = "platoon-env"
seed = 1
duration_s = 600.0
step_s = {step_s}
output_hz = {hz}

[road]
kind = "open"
length_m = {length_m}

[vehicles]
count = {count}
length_m = 4.5
start = "platoon"

[human]
heterogeneity = 0.0
min_accel_mps2 = {amin}
max_accel_mps2 = {amax}

[human.model]
kind = "idm"
v0_mps = {v0}
t_headway_s = {t}
a_max_mps2 = {a}
b_comf_mps2 = {b}
s0_m = {s0}

{noise}
[fuel]
kind = "vt-micro"
min_accel_kmh_per_s = -5.0
max_accel_kmh_per_s = 12.0

[av]
ideal_actuation = true

[leader]
series = "ring-wave"

[[events]]
t_s = 0.0
vehicle = {av}
controller = {{ kind = "external" }}
"#,
        hz = 1.0 / step_s,
        count = n_humans + 2,
        amin = accel.0,
        amax = accel.1,
        av = n_humans + 1,
    )
}

/// One platoon behind a recorded leader for reinforcement learning.
#[pyclass(module = "stopgo._stopgo")]
pub struct PlatoonCore {
    cfg: Config,
    ep: Option<Episode>,
}

impl PlatoonCore {
    fn ep(&self) -> PyResult<&Episode> {
        self.ep
            .as_ref()
            .ok_or_else(|| crate::StopgoError::new_err("the platoon is not reset"))
    }
}

#[pymethods]
impl PlatoonCore {
    /// A platoon behind a leader replaying one of `series_paths` (CSV files of
    /// `t_s, v_mps`) per episode.
    #[new]
    #[pyo3(signature = (series_paths, *, n_humans=5, horizon_s=300.0, step_s=0.1, action_mode="accel",
        a_min_mps2=-3.0, a_max_mps2=1.5, v_max_mps=40.0, idm=(45.0, 1.0, 1.3, 2.0, 2.0),
        noise_mps2=0.3, energy="fuel", reward_energy=1.0, reward_gap=0.1, gap_min_m=5.0,
        gap_max_m=100.0, collision_penalty=100.0, observe="sensed", normalize=false, safe_speed=true,
        av_controller="rl", av_u_mps=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        series_paths: Vec<String>,
        n_humans: usize,
        horizon_s: f64,
        step_s: f64,
        action_mode: &str,
        a_min_mps2: f64,
        a_max_mps2: f64,
        v_max_mps: f64,
        idm: (f64, f64, f64, f64, f64),
        noise_mps2: f64,
        energy: &str,
        reward_energy: f64,
        reward_gap: f64,
        gap_min_m: f64,
        gap_max_m: f64,
        collision_penalty: f64,
        observe: &str,
        normalize: bool,
        safe_speed: bool,
        av_controller: &str,
        av_u_mps: Option<f64>,
    ) -> PyResult<Self> {
        check(!series_paths.is_empty(), || {
            "series: no CSV files of t_s, v_mps given".into()
        })?;
        check(step_s.is_finite() && step_s > 0.0, || {
            format!("step_s must be positive, got {step_s}")
        })?;
        check(horizon_s.is_finite() && horizon_s >= step_s, || {
            format!("horizon_s must be at least one step ({step_s} s), got {horizon_s}")
        })?;
        check(
            a_min_mps2.is_finite()
                && a_max_mps2.is_finite()
                && a_min_mps2 < 0.0
                && a_max_mps2 > 0.0,
            || {
                format!("the action range must have a_min_mps2 < 0 < a_max_mps2, got [{a_min_mps2}, {a_max_mps2}]")
            },
        )?;
        check(v_max_mps.is_finite() && v_max_mps > 0.0, || {
            format!("v_max_mps must be positive, got {v_max_mps}")
        })?;
        check(noise_mps2.is_finite() && noise_mps2 >= 0.0, || {
            format!("noise_mps2 must be >= 0, got {noise_mps2}")
        })?;
        let (v0, t, a, b, s0) = idm;
        check(
            [v0, t, a, b].iter().all(|x| x.is_finite() && *x > 0.0) && s0.is_finite() && s0 >= 0.0,
            || {
                format!("idm must be (v0_mps, t_headway_s, a_max_mps2, b_comf_mps2, s0_m), all positive (s0 >= 0), got {idm:?}")
            },
        )?;
        for (name, w) in [
            ("reward_energy", reward_energy),
            ("reward_gap", reward_gap),
            ("collision_penalty", collision_penalty),
        ] {
            check(w.is_finite(), || format!("{name} must be finite, got {w}"))?;
        }
        check(
            gap_min_m.is_finite()
                && gap_max_m.is_finite()
                && 0.0 <= gap_min_m
                && gap_min_m < gap_max_m,
            || {
                format!("the gap band must have 0 <= gap_min_m < gap_max_m, got [{gap_min_m}, {gap_max_m}]")
            },
        )?;
        let action = match action_mode {
            "accel" | "acceleration" => ActionMode::Accel,
            "velocity" => ActionMode::Velocity,
            _ => {
                return Err(bad(format!(
                    "action_mode: `{action_mode}` is not accel or velocity"
                )))
            }
        };
        let energy = match energy {
            "fuel" => Energy::Fuel,
            "accel" => Energy::Accel,
            _ => return Err(bad(format!("energy: `{energy}` is not fuel or accel"))),
        };
        let sensed = match observe {
            "sensed" => true,
            "true" => false,
            _ => return Err(bad(format!("observe: `{observe}` is not sensed or true"))),
        };
        let (mode, law) = match av_controller {
            "rl" => (AvMode::Rl, None),
            "human" => (AvMode::Human, None),
            other => match ControllerSpec::from_name(other) {
                Some(ControllerSpec::External(_)) | None => {
                    return Err(bad(format!(
                        "av_controller: `{other}` is not rl, human or one of stopgo's laws ({})",
                        stopgo_core::control::laws::CONTROLLER_NAMES.join(", ")
                    )))
                }
                Some(spec) => (AvMode::Law, Some(spec)),
            },
        };
        if let Some(u) = av_u_mps {
            check(u.is_finite() && u > 0.0, || {
                format!("av_u_mps must be positive, got {u}")
            })?;
        }
        check(n_humans <= 1000, || {
            format!("n_humans must be at most 1000, got {n_humans}")
        })?;
        let mut series = Vec::with_capacity(series_paths.len());
        let mut v_top: f64 = 0.0;
        for p in &series_paths {
            let spec = LeaderSpec {
                series: None,
                series_path: Some(p.clone()),
                speed_mps: None,
                vehicle_id: None,
                start_s: 0.0,
                preloaded: None,
            };
            let s = spec
                .load()
                .map_err(|(f, m)| bad(format!("series: {f}: {m}")))?;
            let (t0, t1) = s.span_s();
            check(t1 - t0 >= 2.0 * step_s, || {
                format!("series: {p}: spans {} s, shorter than two steps", t1 - t0)
            })?;
            v_top = s.v_mps.iter().fold(v_top, |m, v| m.max(*v));
            let mean_mps = s.v_mps.iter().sum::<f64>() / s.v_mps.len().max(1) as f64;
            series.push(Series {
                path: p.clone(),
                data: Arc::new(s),
                t0_s: t0,
                t1_s: t1,
                mean_mps,
            });
        }
        // The road is long enough for the leader's whole episode at its top speed.
        let length_m = (v_top.max(1.0) * horizon_s + 2000.0).max(10000.0).ceil();
        let text = base_toml(
            n_humans,
            step_s,
            length_m,
            idm,
            (a_min_mps2, a_max_mps2),
            noise_mps2,
        );
        let mut base = Scenario::from_toml_str(&text, "platoon-env")
            .map_err(|e| bad(e.to_string().replace('\n', " ")))?;
        match mode {
            AvMode::Rl => {}
            AvMode::Human => base.events.clear(),
            AvMode::Law => {
                for e in &mut base.events {
                    e.controller = law;
                }
            }
        }
        let cfg = Config {
            base,
            series,
            n_humans,
            horizon_steps: ((horizon_s / step_s).round() as u64).max(1),
            action,
            a_min_mps2,
            a_max_mps2,
            v_max_mps,
            energy,
            w_energy: reward_energy,
            w_gap: reward_gap,
            gap_min_m,
            gap_max_m,
            collision_penalty,
            sensed,
            normalize,
            safe_speed,
            mode,
            av_u_mps,
        };
        // Every series must make a valid episode.
        for k in 0..cfg.series.len() {
            new_episode(&cfg, ChaCha8Rng::seed_from_u64(0), Some(k))
                .map_err(|e| bad(e.to_string().replace('\n', " ")))?;
        }
        Ok(PlatoonCore { cfg, ep: None })
    }

    /// Starts an episode from `seed` (series, start time and every random stream
    /// follow from it), or with `None` from the last episode's stream; returns the
    /// observation `[v_av, gap, v_lead]`.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let rng = match (seed, self.ep.as_mut()) {
            (Some(s), _) => ChaCha8Rng::seed_from_u64(s),
            (None, Some(e)) => ChaCha8Rng::seed_from_u64(e.rng.random()),
            (None, None) => {
                return Err(crate::StopgoError::new_err(
                    "the platoon has had no episode: give a seed",
                ))
            }
        };
        let ep = new_episode(&self.cfg, rng, None).map_err(py_err)?;
        let obs = ep.obs(&self.cfg);
        self.ep = Some(ep);
        Ok(PyArray1::from_slice(py, &obs))
    }

    /// One step with the AV's action: `(obs, reward, terminated, truncated)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: f64,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, f64, bool, bool)> {
        let cfg = &self.cfg;
        let ep = self
            .ep
            .as_mut()
            .ok_or_else(|| crate::StopgoError::new_err("the platoon is not reset"))?;
        if ep.done {
            return Err(crate::StopgoError::new_err(
                "the episode has ended (terminated or truncated): call reset()",
            ));
        }
        let s = step_episode(cfg, ep, action).map_err(py_err)?;
        ep.done = s.terminated || s.truncated;
        let obs = ep.obs(cfg);
        Ok((
            PyArray1::from_slice(py, &obs),
            s.reward,
            s.terminated,
            s.truncated,
        ))
    }

    /// Every vehicle's speed now, m/s, upstream first: the humans, the AV, the leader.
    fn speeds_mps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let ep = self.ep()?;
        let st = ep.sim.state();
        let mut v: Vec<f64> = ep.platoon.iter().map(|&i| st.v_mps[i]).collect();
        v.push(st.v_mps[ep.leader]);
        Ok(PyArray1::from_vec(py, v))
    }

    /// The AV's true `[v_av, gap, v_lead]` now (unnormalized).
    fn true_state(&self) -> PyResult<(f64, f64, f64)> {
        let ep = self.ep()?;
        let st = ep.sim.state();
        let i = ep.av.0;
        Ok((st.v_mps[i], st.gap_m[i], st.v_lead_mps[i]))
    }

    /// The simulation's time now, s (one step at reset: the leader's speed now is the
    /// series' at `start_s` plus this).
    fn time_s(&self) -> PyResult<f64> {
        Ok(self.ep()?.sim.time_s())
    }

    /// This episode's series (its file), start in the series (s) and horizon (steps).
    fn episode_info(&self) -> PyResult<(String, f64, u64)> {
        let ep = self.ep()?;
        Ok((
            self.cfg.series[ep.series].path.clone(),
            ep.start_s,
            ep.horizon_steps,
        ))
    }

    /// The observation's length (3).
    #[getter]
    fn obs_dim(&self) -> usize {
        3
    }
}

/// A batch of platoons of one configuration (a [`PlatoonCore`]'s), stepped in one call:
/// the core of `Platoon-v0`'s vector form.
#[pyclass(module = "stopgo._stopgo")]
pub struct PlatoonBatch {
    cfg: Config,
    eps: Vec<Option<Episode>>,
    threads: usize,
    pool: Option<rayon::ThreadPool>,
}

impl PlatoonBatch {
    fn ep(&self, k: usize) -> PyResult<&Episode> {
        self.eps
            .get(k)
            .and_then(Option::as_ref)
            .ok_or_else(|| crate::StopgoError::new_err(format!("platoon {k} is not reset")))
    }
}

/// The next episode's stream of an episode (as `PlatoonCore.reset(None)` draws it).
fn next_rng(ep: &mut Episode) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(ep.rng.random())
}

#[pymethods]
impl PlatoonBatch {
    /// `num_envs` platoons of `like`'s configuration (series, drivers, reward, AV), a
    /// batch step on `threads` worker threads (capped at the platoons and the cores).
    #[new]
    #[pyo3(signature = (num_envs, like, *, threads=1))]
    fn new(num_envs: usize, like: PyRef<'_, PlatoonCore>, threads: usize) -> PyResult<Self> {
        check(num_envs >= 1, || "num_envs must be at least 1".into())?;
        check(threads >= 1, || "threads must be at least 1".into())?;
        let threads = stopgo_core::threads::capped(Some(threads), num_envs);
        let pool = if threads.used > 1 {
            Some(threads.pool().map_err(py_err)?)
        } else {
            None
        };
        Ok(PlatoonBatch {
            cfg: like.cfg.clone(),
            eps: (0..num_envs).map(|_| None).collect(),
            threads: threads.used,
            pool,
        })
    }

    /// Worker threads of a batch step.
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// Number of platoons.
    #[getter]
    fn num_envs(&self) -> usize {
        self.eps.len()
    }

    /// The observation's length (3).
    #[getter]
    fn obs_dim(&self) -> usize {
        3
    }

    /// Starts platoon `k`'s episode from `seed`, or with `None` from its last episode's
    /// stream (as `PlatoonCore.reset`); returns its observation.
    #[pyo3(signature = (k, seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        k: usize,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        check(k < self.eps.len(), || {
            format!("no platoon {k} (the batch has {})", self.eps.len())
        })?;
        let rng = match (seed, self.eps[k].as_mut()) {
            (Some(s), _) => ChaCha8Rng::seed_from_u64(s),
            (None, Some(e)) => next_rng(e),
            (None, None) => {
                return Err(crate::StopgoError::new_err(format!(
                    "platoon {k} has had no episode: give a seed"
                )))
            }
        };
        let ep = new_episode(&self.cfg, rng, None).map_err(py_err)?;
        let obs = ep.obs(&self.cfg);
        self.eps[k] = Some(ep);
        Ok(PyArray1::from_slice(py, &obs))
    }

    /// Resets every platoon, platoon k from `seed + k`; returns observations `(n, 3)`.
    fn reset_all<'py>(
        &mut self,
        py: Python<'py>,
        seed: u64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.eps.len();
        let cfg = &self.cfg;
        let mut obs = Vec::with_capacity(3 * n);
        for k in 0..n {
            let rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(k as u64));
            let ep = new_episode(cfg, rng, None).map_err(py_err)?;
            obs.extend_from_slice(&ep.obs(cfg));
            self.eps[k] = Some(ep);
        }
        Ok(Array2::from_shape_vec((n, 3), obs)
            .map_err(py_err)?
            .into_pyarray(py))
    }

    /// One step of every platoon, one action each, in one call (the interpreter lock
    /// released). A platoon whose episode ended at the previous step is reset instead
    /// (its next seed from its own stream), giving its first observation, reward 0 and no
    /// end (Gymnasium's next-step autoreset). Returns `(obs (n, 3), rewards, terminated,
    /// truncated, reset)`, `reset` marking the platoons reset in this call.
    #[allow(clippy::type_complexity)]
    fn step_all<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let n = self.eps.len();
        check(actions.len() == n, || {
            format!("give {n} action(s), one per platoon, got {}", actions.len())
        })?;
        check(self.eps.iter().all(Option::is_some), || {
            "reset the batch first (reset_all)".into()
        })?;
        let owned;
        let acts: &[f64] = match actions.as_slice() {
            Ok(s) => s,
            Err(_) => {
                owned = actions.as_array().to_vec();
                &owned
            }
        };
        let cfg = &self.cfg;
        let eps = &mut self.eps;
        let pool = &self.pool;
        let mut obs = vec![0.0; 3 * n];
        let mut rew = vec![0.0; n];
        let mut term = vec![false; n];
        let mut trunc = vec![false; n];
        let mut reset = vec![false; n];
        type Row<'a> = (
            (
                ((&'a mut Option<Episode>, &'a mut [f64]), &'a mut f64),
                &'a f64,
            ),
            ((&'a mut bool, &'a mut bool), &'a mut bool),
        );
        let one = |((((slot, o), rw), &a), ((te, tr), rs)): Row<'_>| -> stopgo_core::Result<()> {
            let ep = slot.as_mut().expect("checked above");
            if ep.done {
                let rng = next_rng(ep);
                *ep = new_episode(cfg, rng, None)?;
                *rs = true;
            } else {
                let s = step_episode(cfg, ep, a)?;
                ep.done = s.terminated || s.truncated;
                *rw = s.reward;
                *te = s.terminated;
                *tr = s.truncated;
            }
            o.copy_from_slice(&ep.obs(cfg));
            Ok(())
        };
        py.detach(|| -> stopgo_core::Result<()> {
            let items = eps
                .iter_mut()
                .zip(obs.chunks_mut(3))
                .zip(rew.iter_mut())
                .zip(acts.iter())
                .zip(term.iter_mut().zip(trunc.iter_mut()).zip(reset.iter_mut()));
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
        })
        .map_err(py_err)?;
        Ok((
            Array2::from_shape_vec((n, 3), obs)
                .map_err(py_err)?
                .into_pyarray(py),
            rew.into_pyarray(py),
            term.into_pyarray(py),
            trunc.into_pyarray(py),
            reset.into_pyarray(py),
        ))
    }

    /// Platoon `k`'s speeds now, m/s, upstream first: the humans, the AV, the leader.
    fn speeds_mps<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let ep = self.ep(k)?;
        let st = ep.sim.state();
        let mut v: Vec<f64> = ep.platoon.iter().map(|&i| st.v_mps[i]).collect();
        v.push(st.v_mps[ep.leader]);
        Ok(PyArray1::from_vec(py, v))
    }

    /// Platoon `k`'s episode: its series (file), start in it (s) and horizon (steps).
    fn episode_info(&self, k: usize) -> PyResult<(String, f64, u64)> {
        let ep = self.ep(k)?;
        Ok((
            self.cfg.series[ep.series].path.clone(),
            ep.start_s,
            ep.horizon_steps,
        ))
    }
}
