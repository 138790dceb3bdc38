//! `run`: a scenario run to the end, its trajectories as numpy arrays (frames
//! × vehicles) and its metrics computed while it went.

use crate::convert::{analysis_dict, scenario};
use crate::py_err;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use stopgo_core::analysis::metrics::AnalyzeOptions;
use stopgo_core::analysis::online::OnlineMetrics;
use stopgo_core::control::laws::{ControllerSpec, ExternalParams};
use stopgo_core::observe::{Frame, Observer, RunInfo};
use stopgo_core::vehicle::Role;
use stopgo_core::{Scenario, Sim};

/// Keeps every `every`-th frame as wide columns, frames × vehicles: column `id - 1` is
/// vehicle `id` (on a ring, its index), NaN (controller: `u16::MAX`) in the frames where the
/// vehicle is not on the road (an open road's vehicles enter and leave).
#[derive(Default)]
pub struct WideRecorder {
    every: u64,
    ring_length_m: Option<f64>,
    /// Per vehicle id - 1: length and role, once seen.
    pub lengths_m: Vec<f64>,
    pub roles: Vec<&'static str>,
    pub t_s: Vec<f64>,
    /// Each kept frame's ids, in frame order (its rows of the columns below).
    frame_ids: Vec<u32>,
    frame_len: Vec<usize>,
    pub distance_m: Vec<f64>,
    pub position_m: Vec<f64>,
    pub speed_mps: Vec<f64>,
    pub accel_mps2: Vec<f64>,
    pub gap_m: Vec<f64>,
    pub fuel_l_per_h: Vec<f64>,
    pub controller: Vec<u16>,
    pub controller_names: Vec<&'static str>,
}

impl WideRecorder {
    /// A recorder keeping every `every`-th frame (and the last).
    pub fn new(every: u64) -> Self {
        WideRecorder {
            every: every.max(1),
            ..Default::default()
        }
    }

    /// Notes vehicles `ids` with their lengths and roles (the first time each is seen).
    fn see(&mut self, ids: &[u32], lengths_m: &[f64], roles: &[stopgo_core::vehicle::Role]) {
        for ((&id, &l), r) in ids.iter().zip(lengths_m).zip(roles) {
            let k = id as usize - 1;
            if k >= self.lengths_m.len() {
                self.lengths_m.resize(k + 1, f64::NAN);
                self.roles.resize(k + 1, "human");
            }
            self.lengths_m[k] = l;
            self.roles[k] = r.as_str();
        }
    }
}

impl Observer for WideRecorder {
    fn start(&mut self, info: &RunInfo) -> stopgo_core::Result<()> {
        self.see(info.ids, info.lengths_m, info.roles);
        self.ring_length_m = info.road.is_ring().then(|| info.road.length_m());
        let n = info.ids.len();
        let f = info.frames as usize / self.every as usize + 2;
        for v in [
            &mut self.distance_m,
            &mut self.position_m,
            &mut self.speed_mps,
            &mut self.accel_mps2,
            &mut self.gap_m,
            &mut self.fuel_l_per_h,
        ] {
            v.reserve(f.saturating_mul(n).min(1 << 28));
        }
        Ok(())
    }

    fn observe(&mut self, fr: &Frame) -> stopgo_core::Result<()> {
        if !(fr.index.is_multiple_of(self.every) || fr.last) {
            return Ok(());
        }
        if !fr.road.is_ring() {
            self.see(fr.ids, fr.lengths_m, fr.roles);
        }
        self.t_s.push(fr.t_s);
        self.frame_ids.extend_from_slice(fr.ids);
        self.frame_len.push(fr.len());
        self.distance_m.extend_from_slice(fr.distance_m);
        self.position_m
            .extend((0..fr.len()).map(|i| fr.position_m(i)));
        self.speed_mps.extend_from_slice(fr.speed_mps);
        self.accel_mps2.extend_from_slice(fr.accel_mps2);
        self.gap_m.extend_from_slice(fr.gap_m);
        self.fuel_l_per_h.extend_from_slice(fr.fuel_l_per_h);
        self.controller.extend_from_slice(fr.controller);
        self.controller_names = fr.controller_names.to_vec();
        Ok(())
    }
}

/// Rows of (ids, values) per frame as a dense frames × `n` matrix (column `id - 1`), `absent`
/// where a vehicle is not in a frame. Where every frame holds vehicles 1..=n in order (a
/// ring), the rows are the matrix already and are moved, not copied.
fn dense<T: Copy>(v: Vec<T>, ids: &[u32], lens: &[usize], n: usize, absent: T) -> Vec<T> {
    let in_order = lens.iter().all(|&l| l == n)
        && ids
            .chunks(n.max(1))
            .all(|c| c.iter().enumerate().all(|(k, &id)| id as usize == k + 1));
    if in_order {
        return v;
    }
    let mut out = vec![absent; lens.len() * n];
    let mut at = 0;
    for (f, &l) in lens.iter().enumerate() {
        for k in at..at + l {
            out[f * n + ids[k] as usize - 1] = v[k];
        }
        at += l;
    }
    out
}

/// Moves a frames × vehicles column into a 2-D numpy array (no copy).
fn wide<'py, T: numpy::Element>(
    py: Python<'py>,
    v: Vec<T>,
    frames: usize,
    n: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let a = Array2::from_shape_vec((frames, n), v).map_err(py_err)?;
    Ok(a.into_pyarray(py).into_any())
}

impl WideRecorder {
    /// The columns as a dict of numpy arrays (moved, not copied, on a ring).
    pub fn into_dict<'py>(self, py: Python<'py>, d: &Bound<'py, PyDict>) -> PyResult<()> {
        let (f, n) = (self.t_s.len(), self.lengths_m.len());
        let (ids, lens) = (self.frame_ids, self.frame_len);
        let nan = |v: Vec<f64>| dense(v, &ids, &lens, n, f64::NAN);
        let vehicle_ids: Vec<u32> = (1..=n as u32).collect();
        d.set_item("t_s", PyArray1::from_vec(py, self.t_s))?;
        d.set_item("vehicle_id", PyArray1::from_vec(py, vehicle_ids))?;
        d.set_item("length_m", PyArray1::from_vec(py, self.lengths_m))?;
        d.set_item("role", PyList::new(py, self.roles)?)?;
        d.set_item("ring_length_m", self.ring_length_m)?;
        d.set_item("distance_m", wide(py, nan(self.distance_m), f, n)?)?;
        d.set_item("position_m", wide(py, nan(self.position_m), f, n)?)?;
        d.set_item("speed_mps", wide(py, nan(self.speed_mps), f, n)?)?;
        d.set_item("accel_mps2", wide(py, nan(self.accel_mps2), f, n)?)?;
        d.set_item("gap_m", wide(py, nan(self.gap_m), f, n)?)?;
        d.set_item("fuel_l_per_h", wide(py, nan(self.fuel_l_per_h), f, n)?)?;
        let controller = dense(self.controller, &ids, &lens, n, u16::MAX);
        d.set_item("controller", wide(py, controller, f, n)?)?;
        d.set_item("controller_names", PyList::new(py, self.controller_names)?)?;
        Ok(())
    }
}

/// The scenario with every controller the timeline switches to replaced by
/// the `external` law (a Python policy drives those AVs).
pub fn externalised(sc: &Scenario) -> Scenario {
    let mut sc = sc.clone();
    for e in &mut sc.events {
        if e.controller.is_some() {
            e.controller = Some(ControllerSpec::External(ExternalParams {}));
        }
    }
    sc
}

/// What a policy sees of an AV: `[v_av_mps, gap_m, v_lead_mps - v_av_mps]`.
pub fn av_observation(sim: &Sim, i: usize) -> [f64; 3] {
    let st = sim.state();
    [st.v_mps[i], st.gap_m[i], st.v_lead_mps[i] - st.v_mps[i]]
}

/// Runs a scenario to the end and returns its trajectories and metrics.
///
/// `scenario` is a built-in name, a TOML path or a dict; `overrides` set values
/// at dotted paths. With `controller`, a callable `policy(obs) -> v_cmd_mps`
/// (obs = `[v_av_mps, gap_m, dv_mps]` as a numpy array) drives every AV
/// wherever the scenario switches one to a controller.
#[pyfunction]
#[pyo3(signature = (scenario_, seed=None, *, controller=None, output_hz=None, record=true, overrides=None, threads=1))]
#[allow(clippy::too_many_arguments)]
pub fn run<'py>(
    py: Python<'py>,
    scenario_: &Bound<'py, PyAny>,
    seed: Option<u64>,
    controller: Option<Bound<'py, PyAny>>,
    output_hz: Option<f64>,
    record: bool,
    overrides: Option<&Bound<'py, PyDict>>,
    threads: i64,
) -> PyResult<Bound<'py, PyDict>> {
    let threads = crate::sim::check_threads(threads)?;
    let mut sc = scenario(scenario_, overrides)?;
    if let Some(s) = seed {
        sc.seed = s;
    }
    let every = match output_hz {
        Some(hz) => sc.decimation(hz, "output_hz").map_err(py_err)?,
        None => 1,
    };
    if record {
        stopgo_core::study::check_in_memory(&sc, "stopgo.run(record=True)").map_err(py_err)?;
    }
    let opts = AnalyzeOptions::default();
    let mut rec = WideRecorder::new(every);
    let (analysis, summary, outcome, sc) = match controller {
        None => {
            let result = py.detach(|| {
                let extra: &mut [&mut dyn Observer] =
                    if record { &mut [&mut rec] } else { &mut [] };
                let engine = stopgo_core::study::EngineSettings {
                    timings: false,
                    threads,
                };
                stopgo_core::study::simulate_online_with(&sc, &opts, extra, engine, &mut |_| {})
            });
            let r = result.map_err(py_err)?;
            (r.analysis, r.summary, r.outcome, sc)
        }
        Some(policy) => {
            let sc = externalised(&sc);
            // A policy with state starts afresh, at the scenario's step.
            if policy.hasattr("prepare")? {
                policy.call_method1("prepare", (sc.step_s,))?;
            } else if policy.hasattr("reset")? {
                policy.call_method0("reset")?;
            }
            let mut sim = Sim::new(&sc).map_err(py_err)?;
            sim.set_threads(stopgo_core::threads::for_vehicles(threads, sc.vehicles.count).used)
                .map_err(py_err)?;
            let mut online = OnlineMetrics::new(&sc, &opts);
            let avs: Vec<(usize, u32)> = sim
                .roles()
                .iter()
                .zip(sim.vehicle_ids())
                .enumerate()
                .filter(|(_, (r, _))| **r == Role::Av)
                .map(|(i, (_, id))| (i, *id))
                .collect();
            let mut failure: Option<PyErr> = None;
            let mut control = |sim: &mut Sim| -> stopgo_core::Result<()> {
                for &(i, id) in &avs {
                    if sim.controller_of(id) != "external" {
                        continue;
                    }
                    let obs = PyArray1::from_slice(py, &av_observation(sim, i));
                    let v = policy
                        .call1((obs,))
                        .and_then(|v| v.extract::<f64>())
                        .map_err(|e| {
                            failure = Some(e);
                            stopgo_core::StopgoError::Invalid("the policy failed".into())
                        })?;
                    if !v.is_finite() {
                        failure = Some(crate::StopgoError::new_err(format!(
                            "controller: the policy gave {v} for vehicle {id} at t = {:.3} s: commands must be finite (negative ones are taken as 0)",
                            sim.time_s()
                        )));
                        return Err(stopgo_core::StopgoError::Invalid(
                            "the policy failed".into(),
                        ));
                    }
                    sim.set_external_command(id, v.max(0.0)).map_err(|e| {
                        stopgo_core::StopgoError::Invalid(format!(
                            "policy command for vehicle {id}: {e}"
                        ))
                    })?;
                }
                Ok(())
            };
            let outcome = {
                let mut obs: Vec<&mut dyn Observer> = vec![&mut online];
                if record {
                    obs.push(&mut rec);
                }
                sim.run_controlled(&mut obs, &mut |_| {}, &mut control)
            };
            if let Some(e) = failure {
                return Err(e);
            }
            let outcome = outcome.map_err(py_err)?;
            (
                online.analysis().map_err(py_err)?,
                online.summary(),
                outcome,
                sc,
            )
        }
    };
    let d = analysis_dict(py, &analysis, &summary)?;
    d.set_item("scenario", &sc.name)?;
    d.set_item("seed", sc.seed)?;
    d.set_item("steps", outcome.steps)?;
    d.set_item("collisions", outcome.collisions.len())?;
    if record {
        rec.into_dict(py, &d)?;
    }
    Ok(d)
}

/// The complete TOML of a scenario (a built-in name, a TOML path or a dict), with overrides.
#[pyfunction]
#[pyo3(signature = (scenario_, overrides=None))]
pub fn scenario_toml(
    scenario_: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<String> {
    Ok(scenario(scenario_, overrides)?.to_toml())
}

/// The names of the built-in scenarios.
#[pyfunction]
pub fn built_in_scenarios() -> Vec<&'static str> {
    stopgo_core::scenario::BUILT_INS
        .iter()
        .map(|b| b.name)
        .collect()
}
