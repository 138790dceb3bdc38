//! A law whose command is set from outside the engine, step by step (Python, RL).

use super::{AvInput, ControlLaw, Controller};
use serde::{Deserialize, Serialize};

/// The external law has no parameters: `controller = { kind = "external" }`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExternalParams {}

/// A law whose command is set from outside (`Sim::set_external_command`).
#[derive(Debug, Default, Clone)]
pub struct External {
    /// The last command set; `None` holds the speed at activation.
    pub command_mps: Option<f64>,
    hold_mps: f64,
}

impl ControlLaw for External {
    type Params = ExternalParams;
    const NAME: &'static str = "external";
    fn validate(_p: &ExternalParams) -> Result<(), (&'static str, String)> {
        Ok(())
    }
    fn build(_p: &ExternalParams, _control_dt_s: f64) -> Self {
        Self::default()
    }
}

impl Controller for External {
    fn name(&self) -> &'static str {
        Self::NAME
    }
    fn activate(&mut self, input: &AvInput, _h: &[f64]) {
        self.hold_mps = input.v_av_mps;
    }
    fn command(&mut self, _input: &AvInput) -> f64 {
        self.command_mps.unwrap_or(self.hold_mps)
    }
    fn set_external_command(&mut self, v_cmd_mps: f64) {
        self.command_mps = Some(v_cmd_mps);
    }
}
