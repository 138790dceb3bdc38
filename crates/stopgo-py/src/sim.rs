//! `Sim`: a scenario driven step by step from Python, its state read as
//! numpy views, AV commands set, Python observers called at output ticks.

use crate::convert::{analysis_dict, scenario};
use crate::py_err;
use numpy::ndarray::ArrayView1;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use stopgo_core::analysis::metrics::AnalyzeOptions;
use stopgo_core::analysis::online::OnlineMetrics;
use stopgo_core::observe::{Frame, Observer};
use stopgo_core::vehicle::Role;
use stopgo_core::Scenario;

/// A Python callable as an observer: called with a dict of the frame (copies) every `every` ticks.
struct PyObserver {
    f: Py<PyAny>,
    every: u64,
}

/// One frame as a dict of numpy arrays (copies).
fn frame_dict<'py>(py: Python<'py>, fr: &Frame) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t_s", fr.t_s)?;
    d.set_item("index", fr.index)?;
    d.set_item("last", fr.last)?;
    d.set_item("vehicle_id", PyArray1::from_slice(py, fr.ids))?;
    d.set_item("distance_m", PyArray1::from_slice(py, fr.distance_m))?;
    let pos: Vec<f64> = (0..fr.len()).map(|i| fr.position_m(i)).collect();
    d.set_item("position_m", PyArray1::from_vec(py, pos))?;
    d.set_item("speed_mps", PyArray1::from_slice(py, fr.speed_mps))?;
    d.set_item("accel_mps2", PyArray1::from_slice(py, fr.accel_mps2))?;
    d.set_item("gap_m", PyArray1::from_slice(py, fr.gap_m))?;
    d.set_item("fuel_l_per_h", PyArray1::from_slice(py, fr.fuel_l_per_h))?;
    Ok(d)
}

/// The observers of one step: Python ones get the interpreter; errors are kept.
struct Observers<'a, 'py> {
    py: Python<'py>,
    list: &'a [PyObserver],
    failure: Option<PyErr>,
}

impl Observer for Observers<'_, '_> {
    fn observe(&mut self, fr: &Frame) -> stopgo_core::Result<()> {
        for o in self.list {
            if !(fr.index.is_multiple_of(o.every) || fr.last) {
                continue;
            }
            let r = frame_dict(self.py, fr).and_then(|d| o.f.call1(self.py, (d,)));
            if let Err(e) = r {
                self.failure = Some(e);
                return Err(stopgo_core::StopgoError::Invalid(
                    "an observer failed".into(),
                ));
            }
        }
        Ok(())
    }
}

/// A simulation driven step by step.
///
/// `Sim(scenario, seed=None, *, metrics=True, overrides=None)`: `scenario` is a
/// built-in name, a TOML path or a dict. State arrays (`speeds_mps`,
/// `gaps_m`, ...) are read-only numpy views of the engine's own memory: they
/// change as the simulation steps.
#[pyclass(module = "stopgo._stopgo", subclass)]
pub struct Sim {
    sim: stopgo_core::Sim,
    scenario: Scenario,
    online: Option<OnlineMetrics>,
    observers: Vec<PyObserver>,
}

/// A read-only numpy view of `data`, kept alive by `owner`; on an open road, whose
/// vehicles enter and leave (the engine's arrays grow, shrink and move), a copy.
fn view<'py>(owner: &Bound<'py, Sim>, data: &[f64]) -> PyResult<Bound<'py, PyArray1<f64>>> {
    if !owner.borrow().sim.road().is_ring() {
        let a = PyArray1::from_slice(owner.py(), data);
        a.call_method(
            "setflags",
            (),
            Some(&[("write", false)].into_py_dict(owner.py())?),
        )?;
        return Ok(a);
    }
    let v = ArrayView1::from(data);
    // SAFETY: on a ring the slice lives in the engine's state, allocated once in
    // `Sim::new` and never resized (an open road's arrays are, so it gets copies
    // above); `owner` (the Python object holding the engine) is the array's base,
    // so the memory outlives the view. Every step (`step`, `run`) writes it
    // holding the interpreter lock, so Python never reads it mid-write.
    let a = unsafe { PyArray1::borrow_from_array(&v, owner.clone().into_any()) };
    a.call_method(
        "setflags",
        (),
        Some(&[("write", false)].into_py_dict(owner.py())?),
    )?;
    Ok(a)
}

use pyo3::types::IntoPyDict;

/// `threads` checked: a whole number from 1 to 1024.
pub fn check_threads(threads: i64) -> PyResult<usize> {
    if (1..=1024).contains(&threads) {
        Ok(threads as usize)
    } else {
        Err(crate::StopgoError::new_err(format!(
            "threads: must be a whole number from 1 to 1024, got {threads}"
        )))
    }
}

#[pymethods]
impl Sim {
    #[new]
    #[pyo3(signature = (scenario_, seed=None, *, metrics=true, overrides=None, threads=1))]
    fn new(
        scenario_: &Bound<'_, PyAny>,
        seed: Option<u64>,
        metrics: bool,
        overrides: Option<&Bound<'_, PyDict>>,
        threads: i64,
    ) -> PyResult<Self> {
        let threads = check_threads(threads)?;
        let mut sc = scenario(scenario_, overrides)?;
        if let Some(s) = seed {
            sc.seed = s;
        }
        let mut sim = stopgo_core::Sim::new(&sc).map_err(py_err)?;
        sim.set_threads(stopgo_core::threads::for_vehicles(threads, sc.vehicles.count).used)
            .map_err(py_err)?;
        let online = if metrics {
            let mut o = OnlineMetrics::new(&sc, &AnalyzeOptions::default());
            o.start(&sim.run_info()).map_err(py_err)?;
            Some(o)
        } else {
            None
        };
        Ok(Sim {
            sim,
            scenario: sc,
            online,
            observers: Vec::new(),
        })
    }

    /// Advances `n` steps (stops early at the end); returns the time, s.
    #[pyo3(signature = (n=1))]
    fn step(&mut self, py: Python<'_>, n: u64) -> PyResult<f64> {
        let mut obs = Observers {
            py,
            list: &self.observers,
            failure: None,
        };
        // The views are the last step's (the steps before it write none: `Sim::advance`).
        let r = match (&mut self.online, self.observers.is_empty()) {
            (Some(o), true) => self.sim.advance(n, &mut [o]),
            (Some(o), false) => self.sim.advance(n, &mut [o, &mut obs]),
            (None, true) => self.sim.advance(n, &mut []),
            (None, false) => self.sim.advance(n, &mut [&mut obs]),
        };
        if let Some(e) = obs.failure.take() {
            return Err(e);
        }
        r.map_err(py_err)?;
        if self.sim.finished() {
            if let Some(o) = &mut self.online {
                o.finish(&self.sim.outcome()).map_err(py_err)?;
            }
        }
        Ok(self.sim.time_s())
    }

    /// Runs to the end; returns the time, s. The interpreter lock is kept: the
    /// state views may be read from other threads (for a run without Python in
    /// the loop that releases it, use `stopgo.run`).
    fn run(&mut self, py: Python<'_>) -> PyResult<f64> {
        let steps = self.scenario.total_steps().saturating_sub(self.sim.steps());
        self.step(py, steps)
    }

    /// Calls `f(frame)` at every `every`-th output tick from now on; `frame` is a
    /// dict: `t_s`, `index`, `last`, and arrays `vehicle_id`, `distance_m`,
    /// `position_m`, `speed_mps`, `accel_mps2`, `gap_m`, `fuel_l_per_h`.
    #[pyo3(signature = (f, every=1))]
    fn add_observer(&mut self, f: Py<PyAny>, every: u64) -> PyResult<()> {
        if every == 0 {
            return Err(crate::StopgoError::new_err("every must be at least 1"));
        }
        self.observers.push(PyObserver { f, every });
        Ok(())
    }

    /// Sets the commanded velocity (m/s) of AV `vehicle_id`, which must be under
    /// the `external` controller now (an event `controller = { kind = "external" }`).
    fn set_command(&mut self, vehicle_id: u32, v_cmd_mps: f64) -> PyResult<()> {
        self.sim
            .set_external_command(vehicle_id, v_cmd_mps)
            .map_err(py_err)
    }

    /// The controller driving vehicle `vehicle_id` now ("human" for none).
    fn controller_of(&self, vehicle_id: u32) -> &'static str {
        self.sim.controller_of(vehicle_id)
    }

    /// The set point U of AV `vehicle_id` now, m/s (None where there is none).
    fn set_point(&self, vehicle_id: u32) -> Option<f64> {
        self.sim.set_point(vehicle_id)
    }

    /// The paper's metrics of the run so far, once it has finished (needs `metrics=True`).
    fn analysis<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let o = self
            .online
            .as_ref()
            .ok_or_else(|| crate::StopgoError::new_err("this Sim was made with metrics=False"))?;
        if !self.sim.finished() {
            return Err(crate::StopgoError::new_err(format!(
                "the run is at {:.3} s of {:.3} s: the metrics are ready at the end",
                self.sim.time_s(),
                self.sim.duration_s()
            )));
        }
        analysis_dict(py, &o.analysis().map_err(py_err)?, &o.summary())
    }

    /// The scenario as TOML.
    fn scenario_toml(&self) -> String {
        self.scenario.to_toml()
    }

    /// Simulated time now, s.
    #[getter]
    fn time_s(&self) -> f64 {
        self.sim.time_s()
    }
    /// Integration step, s.
    #[getter]
    fn step_s(&self) -> f64 {
        self.sim.step_s()
    }
    /// Duration of the run, s.
    #[getter]
    fn duration_s(&self) -> f64 {
        self.sim.duration_s()
    }
    /// Whether the run has reached its end.
    #[getter]
    fn finished(&self) -> bool {
        self.sim.finished()
    }
    /// Steps taken.
    #[getter]
    fn steps(&self) -> u64 {
        self.sim.steps()
    }
    /// Ring circumference, m.
    #[getter]
    fn ring_length_m(&self) -> f64 {
        self.sim.road().length_m()
    }
    /// Collisions so far (with `on_collision = "continue"`).
    #[getter]
    fn collisions(&self) -> usize {
        self.sim.collisions().len()
    }
    /// Vehicle ids in driving order.
    #[getter]
    fn vehicle_ids<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        PyArray1::from_slice(py, self.sim.vehicle_ids())
    }
    /// Ids of the vehicles that are AVs at some time in the run.
    #[getter]
    fn av_ids(&self) -> Vec<u32> {
        self.sim
            .roles()
            .iter()
            .zip(self.sim.vehicle_ids())
            .filter(|(r, _)| **r == Role::Av)
            .map(|(_, id)| *id)
            .collect()
    }
    /// Vehicle lengths, m (view).
    #[getter]
    fn lengths_m<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        view(slf, &slf.borrow().sim.state().length_m)
    }
    /// Distances travelled, unwrapped, m (view).
    #[getter]
    fn distances_m<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        view(slf, &slf.borrow().sim.state().x_m)
    }
    /// Positions on the ring, m (a copy: wrapped from the distances).
    #[getter]
    fn positions_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let road = self.sim.road();
        let x: Vec<f64> = self.sim.state().x_m.iter().map(|x| road.wrap(*x)).collect();
        PyArray1::from_vec(py, x)
    }
    /// Speeds, m/s (view).
    #[getter]
    fn speeds_mps<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        view(slf, &slf.borrow().sim.state().v_mps)
    }
    /// Accelerations of the last step, m/s² (view).
    #[getter]
    fn accels_mps2<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        view(slf, &slf.borrow().sim.state().a_mps2)
    }
    /// Gaps to the leaders as of the last sensing, m (view).
    #[getter]
    fn gaps_m<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        view(slf, &slf.borrow().sim.state().gap_m)
    }
    /// Leader speeds as of the last sensing, m/s (view).
    #[getter]
    fn leader_speeds_mps<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        view(slf, &slf.borrow().sim.state().v_lead_mps)
    }
}
