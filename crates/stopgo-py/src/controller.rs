//! `Controller`: one of stopgo's velocity laws (FollowerStopper, PI with
//! saturation, ...) outside a simulation, for baseline policies.

use crate::convert::to_toml;
use crate::py_err;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use stopgo_core::control::laws::{AvInput, ControllerSpec};

/// A velocity control law: `Controller("follower-stopper", dx0_m=[...])`.
#[pyclass(module = "stopgo._stopgo")]
pub struct Controller {
    law: Box<dyn stopgo_core::control::laws::Controller>,
    spec: ControllerSpec,
    dt_s: f64,
    active: bool,
    t_s: f64,
}

#[pymethods]
impl Controller {
    /// The law `kind` (a scenario's controller name) with its parameters,
    /// ticking every `control_dt_s`.
    #[new]
    #[pyo3(signature = (kind, *, control_dt_s=0.05, params=None))]
    fn new(kind: &str, control_dt_s: f64, params: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        if !(control_dt_s.is_finite() && control_dt_s > 0.0) {
            return Err(crate::StopgoError::new_err(format!(
                "control_dt_s must be positive, got {control_dt_s}"
            )));
        }
        let mut t = toml::Table::new();
        t.insert("kind".into(), toml::Value::String(kind.into()));
        if let Some(p) = params {
            if let toml::Value::Table(extra) = to_toml(p.as_any(), "params")? {
                t.extend(extra);
            }
        }
        let spec: ControllerSpec = toml::Value::Table(t).try_into().map_err(|e| {
            crate::StopgoError::new_err(format!(
                "controller `{kind}`: {} (known: {})",
                e.to_string().trim(),
                ControllerSpec::names_joined()
            ))
        })?;
        spec.validate().map_err(|(f, m)| {
            crate::StopgoError::new_err(format!("controller `{kind}`: `{f}`: {m}"))
        })?;
        Ok(Controller {
            law: spec.build(control_dt_s),
            spec,
            dt_s: control_dt_s,
            active: false,
            t_s: 0.0,
        })
    }

    /// The commanded velocity (m/s) for an AV at `v_av_mps` with `gap_m` to a
    /// leader at `v_lead_mps`, desired speed `u_mps` where the law takes one;
    /// the first call activates the law. Call it every `control_dt_s`.
    #[pyo3(signature = (v_av_mps, gap_m, v_lead_mps, u_mps=None))]
    fn command(
        &mut self,
        v_av_mps: f64,
        gap_m: f64,
        v_lead_mps: f64,
        u_mps: Option<f64>,
    ) -> PyResult<f64> {
        for (name, x) in [
            ("v_av_mps", v_av_mps),
            ("gap_m", gap_m),
            ("v_lead_mps", v_lead_mps),
        ] {
            if !x.is_finite() {
                return Err(crate::StopgoError::new_err(format!(
                    "{name} must be finite, got {x}"
                )));
            }
        }
        if self.law.needs_desired_speed() && u_mps.is_none() {
            return Err(crate::StopgoError::new_err(format!(
                "{} needs a desired speed: give u_mps",
                self.spec.name()
            )));
        }
        let input = AvInput {
            t_s: self.t_s,
            dt_s: self.dt_s,
            v_av_mps,
            gap_m,
            dv_mps: v_lead_mps - v_av_mps,
            v_lead_mps,
            u_mps,
        };
        if !self.active {
            self.law.activate(&input, &[v_av_mps]);
            self.active = true;
        }
        self.t_s += self.dt_s;
        Ok(self.law.command(&input))
    }

    /// Forgets the law's state (its next call activates it again).
    fn reset(&mut self) {
        self.law = self.spec.build(self.dt_s);
        self.active = false;
        self.t_s = 0.0;
    }

    /// The law's name.
    #[getter]
    fn name(&self) -> &'static str {
        self.spec.name()
    }

    /// The law's parameters as a dict (the scenario's `controller` table).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = toml::Value::try_from(self.spec).map_err(py_err)?;
        crate::convert::to_py(py, &v)
    }
}
