//! Python values to scenarios and back: a scenario given as a built-in name,
//! a TOML path or a dict; overrides as dotted paths; metrics as dicts.

use crate::py_err;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use stopgo_core::analysis::metrics::Analysis;
use stopgo_core::study::Summary;
use stopgo_core::Scenario;
use toml::Value;

/// A Python value as TOML (`where_` names it in errors).
pub fn to_toml(v: &Bound<'_, PyAny>, where_: &str) -> PyResult<Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(Value::Integer(v.extract()?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(Value::String(v.extract()?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k
                .extract()
                .map_err(|_| PyTypeError::new_err(format!("{where_}: keys must be strings")))?;
            let at = format!("{where_}.{k}");
            t.insert(k, to_toml(&x, &at)?);
        }
        return Ok(Value::Table(t));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let mut a = Vec::new();
        for (i, x) in v.try_iter()?.enumerate() {
            a.push(to_toml(&x?, &format!("{where_}.{i}"))?);
        }
        return Ok(Value::Array(a));
    }
    // numpy scalars (booleans first: they also convert to numbers) and other numbers.
    if let Ok(kind) = v.getattr("dtype").and_then(|d| d.getattr("kind")) {
        if kind.extract::<String>().is_ok_and(|k| k == "b") {
            return Ok(Value::Boolean(v.is_truthy()?));
        }
    }
    if let Ok(i) = v.call_method0("__index__").and_then(|i| i.extract::<i64>()) {
        return Ok(Value::Integer(i));
    }
    if let Ok(x) = v.call_method0("__float__").and_then(|x| x.extract::<f64>()) {
        return Ok(Value::Float(x));
    }
    if let Ok(l) = v.call_method0("tolist") {
        return to_toml(&l, where_);
    }
    Err(PyTypeError::new_err(format!(
        "{where_}: cannot use a {} as a scenario value",
        v.get_type().name()?
    )))
}

/// The scenario of `scenario` (a built-in name, a TOML path or a dict) with
/// `overrides` set at their paths: keys are dotted paths (`"events.0.u_mps"`)
/// or keyword names with `__` for the dots (`human__model__vm_mps`).
pub fn scenario(
    scenario: &Bound<'_, PyAny>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<Scenario> {
    let (sc, source) = if let Ok(d) = scenario.cast::<PyDict>() {
        let v = to_toml(d.as_any(), "scenario")?;
        (
            stopgo_core::study::sweep::scenario_from_value(&v, "scenario").map_err(py_err)?,
            "scenario".to_string(),
        )
    } else {
        let name: String = match scenario.extract::<String>() {
            Ok(s) => s,
            Err(_) => scenario
                .call_method0("__fspath__")
                .and_then(|p| p.extract())
                .map_err(|_| {
                    PyTypeError::new_err("scenario: give a built-in name, a TOML path or a dict")
                })?,
        };
        (Scenario::load(&name).map_err(py_err)?, name)
    };
    with_overrides(sc, &source, overrides)
}

/// `sc` with `overrides` set at their paths (see [`scenario`]); `source` names it in errors.
pub fn with_overrides(
    sc: Scenario,
    source: &str,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<Scenario> {
    let Some(o) = overrides else {
        return Ok(sc);
    };
    if o.is_empty() {
        return Ok(sc);
    }
    let mut values = Vec::new();
    for (k, v) in o.iter() {
        let k: String = k.extract()?;
        let path = k.replace("__", ".");
        let v = to_toml(&v, &path)?;
        values.push((path, v));
    }
    stopgo_core::study::sweep::with_paths(&sc, &values, source).map_err(py_err)
}

/// A float, `None` for NaN.
pub fn num(x: f64) -> Option<f64> {
    (!x.is_nan()).then_some(x)
}

/// An analysis and its summary as a dict: `intervals` (a list of dicts, with `wave_speed_mps`
/// where the analysis computed it), `onset_s`, `tau_mps2`, `summary`.
pub fn analysis_dict<'py>(
    py: Python<'py>,
    a: &Analysis,
    s: &Summary,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let intervals = PyList::empty(py);
    for (k, m) in a.intervals.iter().enumerate() {
        let r = PyDict::new(py);
        r.set_item("label", &m.label)?;
        r.set_item("start_s", m.start_s)?;
        r.set_item("end_s", m.end_s)?;
        r.set_item("mean_velocity_mps", num(m.mean_velocity_mps))?;
        r.set_item("velocity_std_mps", num(m.velocity_std_mps))?;
        r.set_item("fuel_l_per_100km", num(m.fuel_l_per_100km))?;
        r.set_item(
            "braking_events_per_veh_km",
            num(m.braking_events_per_veh_km),
        )?;
        r.set_item("throughput_veh_per_h", num(m.throughput_veh_per_h))?;
        if let Some(w) = a.wave_speed_mps.get(k) {
            // Only where computed (analyze of a file): None for an interval without waves.
            r.set_item("wave_speed_mps", w.and_then(num))?;
        }
        intervals.append(r)?;
    }
    d.set_item("intervals", intervals)?;
    d.set_item("onset_s", a.onset_s)?;
    d.set_item("tau_mps2", num(a.tau_mps2))?;
    let sm = PyDict::new(py);
    sm.set_item("vehicles", s.vehicles)?;
    sm.set_item("avs", s.avs)?;
    sm.set_item("duration_s", s.duration_s)?;
    sm.set_item("mean_speed_mps", num(s.mean_speed_mps))?;
    sm.set_item("max_inst_std_mps", num(s.max_inst_std_mps))?;
    sm.set_item("onset_s", s.onset_s)?;
    d.set_item("summary", sm)?;
    Ok(d)
}

/// A TOML value as a Python object (tables as dicts, arrays as lists).
pub fn to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    use pyo3::IntoPyObjectExt;
    Ok(match v {
        Value::String(s) => s.into_bound_py_any(py)?,
        Value::Integer(i) => i.into_bound_py_any(py)?,
        Value::Float(x) => x.into_bound_py_any(py)?,
        Value::Boolean(b) => b.into_bound_py_any(py)?,
        Value::Datetime(d) => d.to_string().into_bound_py_any(py)?,
        Value::Array(a) => {
            let l = PyList::empty(py);
            for x in a {
                l.append(to_py(py, x)?)?;
            }
            l.into_any()
        }
        Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}
