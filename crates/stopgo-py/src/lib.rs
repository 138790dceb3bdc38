//! `stopgo._stopgo`: the Python bindings of stopgo (PyO3). The Python package
//! `stopgo` (python/stopgo) wraps them: runs with numpy trajectories and the
//! paper's metrics, analyses of files or arrays, step-by-step simulation, the
//! batched ring core behind the Gymnasium environments, the multi-agent core
//! behind the PettingZoo environment, the road core behind the merge and bottleneck
//! environments, and sweep shards.
//!
//! Every function is thin: the work is in stopgo-core and stopgo-io.

mod analyze;
mod controller;
mod convert;
mod env;
mod multiagent;
mod platoon;
mod roadenv;
mod run;
mod sim;
mod sweep;

use pyo3::prelude::*;

pyo3::create_exception!(
    _stopgo,
    StopgoError,
    pyo3::exceptions::PyValueError,
    "An error of stopgo: its message is the CLI's one line, naming the input, the field and the problem."
);

/// A library error as a Python `StopgoError` with the CLI's one-line message.
pub(crate) fn py_err(e: impl std::fmt::Display) -> PyErr {
    StopgoError::new_err(e.to_string().replace('\n', " "))
}

#[pymodule]
fn _stopgo(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("StopgoError", m.py().get_type::<StopgoError>())?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(run::scenario_toml, m)?)?;
    m.add_function(wrap_pyfunction!(run::built_in_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(analyze::analyze, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_plan, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_shard, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_merge, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep_run, m)?)?;
    m.add_class::<sim::Sim>()?;
    m.add_class::<controller::Controller>()?;
    m.add_class::<env::RingBatch>()?;
    m.add_class::<platoon::PlatoonCore>()?;
    m.add_class::<platoon::PlatoonBatch>()?;
    m.add_class::<multiagent::MultiAgentCore>()?;
    m.add_class::<roadenv::RoadEnvCore>()?;
    Ok(())
}
