//! AV velocity controllers (paper section 3).
//!
//! A controller sees only what the AV can measure — its own speed, the gap to
//! its leader as sensed (smoothed, differentiated for dv), the lead speed
//! estimated as `v_AV + dv` — plus an external desired speed U where the law
//! needs one, and returns a commanded velocity. Each law is a module of its
//! own behind [`Controller`]; [`ControllerSpec`] is how scenarios name them.

use serde::{Deserialize, Serialize};

pub mod follower_stopper;
pub mod pi_saturation;
pub mod replay;
pub mod trained_human;

pub use follower_stopper::{FollowerStopper, FollowerStopperParams};
pub use pi_saturation::{PiSaturation, PiSaturationParams, SafetyDistance};
pub use replay::{replay, ReplayError, ReplaySample};
pub use trained_human::{TrainedHuman, TrainedHumanParams};

/// What a controller is given at each control tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AvInput {
    /// Time in s.
    pub t_s: f64,
    /// Time since the previous control tick in s.
    pub dt_s: f64,
    /// The AV's own speed in m/s.
    pub v_av_mps: f64,
    /// Sensed (smoothed) gap to the leader in m.
    pub gap_m: f64,
    /// Estimated velocity difference `d gap / dt = v_lead - v_AV` in m/s.
    pub dv_mps: f64,
    /// Estimated lead speed `v_AV + dv` in m/s.
    pub v_lead_mps: f64,
    /// External desired speed U in m/s, where a source gives one.
    pub u_mps: Option<f64>,
}

/// How the commanded velocity reaches the wheels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Actuation {
    /// The vehicle's low-level controller and plant (section 3.3).
    Vehicle,
    /// A person on the pedals: `a = gain (v_cmd - v)`, clipped, with human noise.
    Human {
        /// Speed-tracking gain in 1/s.
        gain_per_s: f64,
        /// Largest acceleration in m/s^2.
        max_accel_mps2: f64,
        /// Largest deceleration (positive) in m/s^2.
        max_decel_mps2: f64,
        /// The speedometer's resolution in mph: the driver acts on the reading.
        speedometer_resolution_mph: f64,
    },
}

/// A velocity control law.
pub trait Controller: Send {
    /// Name as written in scenarios and trajectory files.
    fn name(&self) -> &'static str;
    /// Called once when the law takes over; `speed_history_mps` are the AV's
    /// own speeds at past control ticks, oldest first.
    fn activate(&mut self, _input: &AvInput, _speed_history_mps: &[f64]) {}
    /// The commanded velocity in m/s for this control tick.
    fn command(&mut self, input: &AvInput) -> f64;
    /// Whether the law needs an external desired speed U.
    fn needs_desired_speed(&self) -> bool {
        false
    }
    /// How the command is executed.
    fn actuation(&self) -> Actuation {
        Actuation::Vehicle
    }
    /// Receives a command from outside the engine (only the `external` law uses it).
    fn set_external_command(&mut self, _v_cmd_mps: f64) {}
}

/// A controller as named in a scenario, with its parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum ControllerSpec {
    /// FollowerStopper, equations (1)-(2).
    FollowerStopper(FollowerStopperParams),
    /// PI with saturation, section 3.2, equation (3).
    PiSaturation(PiSaturationParams),
    /// A trained person executing the FollowerStopper strategy (Experiment B).
    TrainedHuman(TrainedHumanParams),
    /// Commands set from outside the engine, step by step (Python, RL).
    External,
}

/// Names of the controllers, for messages.
pub const CONTROLLER_NAMES: &str = "follower-stopper, pi-saturation, trained-human, external";

impl ControllerSpec {
    /// Name of the law.
    pub fn name(&self) -> &'static str {
        match self {
            ControllerSpec::FollowerStopper(_) => "follower-stopper",
            ControllerSpec::PiSaturation(_) => "pi-saturation",
            ControllerSpec::TrainedHuman(_) => "trained-human",
            ControllerSpec::External => "external",
        }
    }

    /// Validates the parameters; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        match self {
            ControllerSpec::FollowerStopper(p) => p.validate(),
            ControllerSpec::PiSaturation(p) => p.validate(),
            ControllerSpec::TrainedHuman(p) => p.validate(),
            ControllerSpec::External => Ok(()),
        }
    }

    /// How much of the AV's own speed history the law reads when it takes over, s.
    pub fn history_s(&self) -> f64 {
        match self {
            ControllerSpec::PiSaturation(p) => p.window_s,
            _ => 0.0,
        }
    }

    /// A fresh instance ticking every `control_dt_s`.
    pub fn build(&self, control_dt_s: f64) -> Box<dyn Controller> {
        match self {
            ControllerSpec::FollowerStopper(p) => Box::new(FollowerStopper::new(*p)),
            ControllerSpec::PiSaturation(p) => Box::new(PiSaturation::new(*p, control_dt_s)),
            ControllerSpec::TrainedHuman(p) => Box::new(TrainedHuman::new(*p, control_dt_s)),
            ControllerSpec::External => Box::new(External::default()),
        }
    }

    /// The spec for a law name with default parameters.
    pub fn from_name(name: &str) -> Option<ControllerSpec> {
        Some(match name {
            "follower-stopper" => ControllerSpec::FollowerStopper(Default::default()),
            "pi-saturation" => ControllerSpec::PiSaturation(Default::default()),
            "trained-human" => ControllerSpec::TrainedHuman(Default::default()),
            "external" => ControllerSpec::External,
            _ => return None,
        })
    }
}

/// A law whose command is set from outside (`Sim::set_external_command`).
#[derive(Debug, Default, Clone)]
pub struct External {
    /// The last command set; `None` holds the speed at activation.
    pub command_mps: Option<f64>,
    hold_mps: f64,
}

impl Controller for External {
    fn name(&self) -> &'static str {
        "external"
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

pub(crate) fn check(
    name: &'static str,
    ok: bool,
    msg: String,
) -> Result<(), (&'static str, String)> {
    if ok {
        Ok(())
    } else {
        Err((name, msg))
    }
}
