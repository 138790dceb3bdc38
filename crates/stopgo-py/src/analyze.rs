//! `analyze`: the paper's metrics on a trajectory file or on arrays laid out
//! as `run` returns them.

use crate::convert::analysis_dict;
use crate::py_err;
use numpy::{PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use stopgo_core::analysis::metrics::{AnalyzeOptions, FuelAveraging, IntervalStart};
use stopgo_core::observe::trajectory::{Role, Row, Trajectory};
use stopgo_core::study::{prepare_trajectory, TrajectoryContext};
use stopgo_core::vehicle::fuel::FillModel;

/// A wide column `(frames, vehicles)` of `d`, if present.
fn wide<'py>(
    d: &Bound<'py, PyDict>,
    key: &str,
    shape: (usize, usize),
) -> PyResult<Option<PyReadonlyArray2<'py, f64>>> {
    let Some(v) = d.get_item(key)? else {
        return Ok(None);
    };
    let a: PyReadonlyArray2<f64> = v.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "`{key}`: give a 2-D float64 array (frames, vehicles)"
        ))
    })?;
    if a.shape() != [shape.0, shape.1] {
        return Err(crate::StopgoError::new_err(format!(
            "`{key}` has shape {:?}, expected ({}, {}) (frames, vehicles)",
            a.shape(),
            shape.0,
            shape.1
        )));
    }
    Ok(Some(a))
}

/// A trajectory from arrays laid out as `run` returns them.
fn from_arrays(d: &Bound<'_, PyDict>) -> PyResult<Trajectory> {
    let need = |k: &str| {
        d.get_item(k)?
            .ok_or_else(|| crate::StopgoError::new_err(format!("arrays: `{k}` is missing")))
    };
    let t: PyReadonlyArray1<f64> = need("t_s")?
        .extract()
        .map_err(|_| PyTypeError::new_err("`t_s`: give a 1-D float64 array"))?;
    let ids: Vec<u32> = need("vehicle_id")?.extract()?;
    let shape = (t.len(), ids.len());
    let speed = wide(d, "speed_mps", shape)?
        .ok_or_else(|| crate::StopgoError::new_err("arrays: `speed_mps` is missing"))?;
    let dist = wide(d, "distance_m", shape)?
        .ok_or_else(|| crate::StopgoError::new_err("arrays: `distance_m` is missing"))?;
    let accel = wide(d, "accel_mps2", shape)?;
    let gap = wide(d, "gap_m", shape)?;
    let fuel = wide(d, "fuel_l_per_h", shape)?;
    let lengths: Option<Vec<f64>> = d.get_item("length_m")?.map(|v| v.extract()).transpose()?;
    let roles: Option<Vec<String>> = d.get_item("role")?.map(|v| v.extract()).transpose()?;
    for (key, len) in [
        ("length_m", lengths.as_ref().map(Vec::len)),
        ("role", roles.as_ref().map(Vec::len)),
    ] {
        if let Some(len) = len {
            if len != ids.len() {
                return Err(crate::StopgoError::new_err(format!(
                    "arrays: `{key}` has {len} values for {} vehicles",
                    ids.len()
                )));
            }
        }
    }
    let ring: Option<f64> = match d.get_item("ring_length_m")? {
        Some(v) if !v.is_none() => Some(v.extract()?),
        _ => None,
    };
    let name: String = match d.get_item("scenario")? {
        Some(v) => v.extract().unwrap_or_else(|_| "arrays".into()),
        None => "arrays".into(),
    };
    let (t, speed, dist) = (t.as_array(), speed.as_array(), dist.as_array());
    let get = |a: &Option<PyReadonlyArray2<f64>>, f: usize, i: usize| {
        a.as_ref().map(|a| a.as_array()[[f, i]]).unwrap_or(f64::NAN)
    };
    let mut tr = Trajectory::new(&name, ring);
    let c = tr.intern_controller("human");
    for f in 0..shape.0 {
        for (i, id) in ids.iter().enumerate() {
            let role = match roles.as_ref().map(|r| r[i].as_str()) {
                Some("av") => Role::Av,
                _ => Role::Human,
            };
            tr.push(&Row {
                veh_id: *id,
                length_m: lengths.as_ref().map(|l| l[i]).unwrap_or(f64::NAN),
                timestamp_s: t[f],
                distance_m: dist[[f, i]],
                velocity_mps: speed[[f, i]],
                acceleration_mps2: get(&accel, f, i),
                leader_id: None,
                leader_gap_m: get(&gap, f, i),
                follower_id: None,
                follower_gap_m: f64::NAN,
                fuel_rate_l_per_h: get(&fuel, f, i),
                role,
                controller: c,
                position_m: ring.map(|l| dist[[f, i]].rem_euclid(l)).unwrap_or(f64::NAN),
                v_cmd_mps: f64::NAN,
                u_mps: f64::NAN,
            });
        }
    }
    Ok(tr)
}

/// Interval starts from a dict `{label: start_s}` or a list of `(label, start_s)`.
fn interval_starts(v: &Bound<'_, PyAny>) -> PyResult<Vec<IntervalStart>> {
    let pairs: Vec<(String, f64)> = if let Ok(d) = v.cast::<PyDict>() {
        d.iter()
            .map(|(k, x)| Ok((k.extract()?, x.extract()?)))
            .collect::<PyResult<_>>()?
    } else {
        v.extract().map_err(|_| {
            PyTypeError::new_err("intervals: give {label: start_s} or [(label, start_s), ...]")
        })?
    };
    if pairs.is_empty() {
        return Err(crate::StopgoError::new_err("intervals: no interval given"));
    }
    Ok(pairs
        .into_iter()
        .map(|(label, start_s)| IntervalStart { label, start_s })
        .collect())
}

/// The paper's metrics of a trajectory file (.csv/.parquet) or of arrays
/// laid out as `run` returns them.
#[pyfunction]
#[pyo3(signature = (source, *, intervals=None, ring_length_m=None, end_s=None, wave_threshold_mps=2.5,
    fuel_averaging="total", fuel_model="vt-micro", av_ids=None))]
#[allow(clippy::too_many_arguments)]
pub fn analyze<'py>(
    py: Python<'py>,
    source: &Bound<'py, PyAny>,
    intervals: Option<&Bound<'py, PyAny>>,
    ring_length_m: Option<f64>,
    end_s: Option<f64>,
    wave_threshold_mps: f64,
    fuel_averaging: &str,
    fuel_model: &str,
    av_ids: Option<Vec<u32>>,
) -> PyResult<Bound<'py, PyDict>> {
    if !(wave_threshold_mps.is_finite() && wave_threshold_mps > 0.0) {
        return Err(crate::StopgoError::new_err(format!(
            "wave_threshold_mps must be positive, got {wave_threshold_mps}"
        )));
    }
    if let Some(l) = ring_length_m {
        if !(l.is_finite() && l > 0.0) {
            return Err(crate::StopgoError::new_err(format!(
                "ring_length_m must be positive, got {l}"
            )));
        }
    }
    let fuel: FuelAveraging = fuel_averaging
        .parse()
        .map_err(|e| crate::StopgoError::new_err(format!("fuel_averaging: {e}")))?;
    let fill: FillModel = fuel_model
        .parse()
        .map_err(|e| crate::StopgoError::new_err(format!("fuel_model: {e}")))?;
    let (mut tr, name) = if let Ok(d) = source.cast::<PyDict>() {
        (from_arrays(d)?, "arrays".to_string())
    } else {
        let p: String = source
            .extract::<String>()
            .or_else(|_| source.call_method0("__fspath__").and_then(|p| p.extract()))
            .map_err(|_| PyTypeError::new_err("source: give a file path or a dict of arrays"))?;
        let path = std::path::PathBuf::from(&p);
        (
            py.detach(|| stopgo_io::read_trajectory(&path))
                .map_err(py_err)?,
            p,
        )
    };
    if let Some(ids) = av_ids {
        stopgo_core::study::mark_avs(&mut tr, &ids).map_err(|id| {
            crate::StopgoError::new_err(format!("av_ids: {name} has no vehicle {id}"))
        })?;
    }
    let starts = intervals.map(interval_starts).transpose()?;
    let opts = AnalyzeOptions {
        wave_threshold_mps,
        end_s,
        fuel,
        ..AnalyzeOptions::default()
    };
    let ctx = TrajectoryContext {
        ring_length_m,
        intervals: starts.as_deref(),
        scenario: None,
        fill,
    };
    let p = py
        .detach(|| prepare_trajectory(&tr, &name, &ctx, &opts))
        .map_err(py_err)?;
    analysis_dict(py, &p.analysis, &p.summary)
}
