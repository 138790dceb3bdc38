//! Human driver (car-following) models.
//!
//! Each model lives in a module of its own and implements [`CarFollowing`]:
//! an acceleration law `a = f(gap, v, v_lead)` over a per-driver parameter set,
//! and its equilibrium speed. The engine groups vehicles by model in a
//! [`ModelGroup`], so the inner loop is monomorphised per model and dynamic
//! dispatch happens once per group and step, never per vehicle.
//!
//! A new model is a new file here plus one variant of [`HumanModelSpec`].

use serde::{Deserialize, Serialize};

pub mod idm;
pub mod optimal_velocity;
pub mod ovftl;
pub mod ovm;

pub use idm::{Idm, IdmParams};
pub use optimal_velocity::OptimalVelocity;
pub use ovftl::{OvFtl, OvFtlParams};
pub use ovm::{Ovm, OvmParams};

/// A car-following law.
pub trait CarFollowing: Send + Sync + 'static {
    /// One driver's parameters.
    type Params: Copy + Send + Sync + std::fmt::Debug + 'static;
    /// The model's name as used in scenarios.
    const NAME: &'static str;
    /// Acceleration in m/s^2 for bumper-to-bumper `gap_m`, own speed and leader speed.
    fn accel(p: &Self::Params, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64;
    /// Speed of uniform flow at constant gap `gap_m` (where `accel` is zero).
    fn equilibrium_speed(p: &Self::Params, gap_m: f64) -> f64;
    /// Validates a parameter set, naming the offending field.
    fn validate(p: &Self::Params) -> Result<(), (&'static str, String)>;
    /// A copy with each physical parameter multiplied by a factor from `factor`.
    fn perturbed(p: &Self::Params, factor: &mut dyn FnMut() -> f64) -> Self::Params;
}

/// What the engine hands every driver group at each step: the time, the step
/// size and the sensed state of all vehicles (indexed by vehicle).
#[derive(Debug, Clone, Copy)]
pub struct DriverInputs<'a> {
    /// Time at the step's start, s.
    pub t_s: f64,
    /// Step size, s (a delayed model counts its reaction time in steps of this).
    pub dt_s: f64,
    /// Bumper-to-bumper gap to the leader, m.
    pub gap_m: &'a [f64],
    /// Own speed, m/s.
    pub v_mps: &'a [f64],
    /// Leader's speed, m/s.
    pub v_lead_mps: &'a [f64],
}

/// A group of vehicles driven by the same model, each with its own parameters.
///
/// A group may keep per-driver state (a reaction-time buffer, say) and its own
/// random stream, seeded from the scenario's seed when it is built: the engine
/// calls [`DriverGroup::accelerate`] once per step, in time order.
pub trait DriverGroup: Send + Sync {
    /// Model name.
    fn model_name(&self) -> &'static str;
    /// Indices (in driving order, increasing) of the vehicles in this group.
    fn members(&self) -> &[usize];
    /// Writes the acceleration of every member into `accel_mps2[member]`.
    fn accelerate(&mut self, inputs: &DriverInputs, accel_mps2: &mut [f64]);
    /// Equilibrium speed of vehicle `vehicle` (must be a member) at `gap_m`.
    fn equilibrium_speed_of(&self, vehicle: usize, gap_m: f64) -> f64;
}

/// Vehicles of one model with their parameters (struct of arrays).
#[derive(Debug, Clone)]
pub struct ModelGroup<M: CarFollowing> {
    members: Vec<usize>,
    params: Vec<M::Params>,
}

impl<M: CarFollowing> ModelGroup<M> {
    /// A group of `members` (vehicle indices, increasing) with one parameter set each.
    pub fn new(members: Vec<usize>, params: Vec<M::Params>) -> Self {
        assert_eq!(members.len(), params.len());
        debug_assert!(members.windows(2).all(|w| w[0] < w[1]));
        Self { members, params }
    }

    /// Acceleration of the `k`-th member for the given inputs.
    pub fn accel_of_member(&self, k: usize, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64 {
        M::accel(&self.params[k], gap_m, v_mps, v_lead_mps)
    }
}

impl<M: CarFollowing> DriverGroup for ModelGroup<M> {
    fn model_name(&self) -> &'static str {
        M::NAME
    }
    fn members(&self) -> &[usize] {
        &self.members
    }
    #[inline]
    fn accelerate(&mut self, inp: &DriverInputs, accel_mps2: &mut [f64]) {
        for (&i, p) in self.members.iter().zip(&self.params) {
            accel_mps2[i] = M::accel(p, inp.gap_m[i], inp.v_mps[i], inp.v_lead_mps[i]);
        }
    }
    fn equilibrium_speed_of(&self, vehicle: usize, gap_m: f64) -> f64 {
        match self.members.binary_search(&vehicle) {
            Ok(k) => M::equilibrium_speed(&self.params[k], gap_m),
            Err(_) => f64::NAN,
        }
    }
}

/// A human driver model and its nominal parameters, as written in scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum HumanModelSpec {
    /// Bando optimal velocity + follow-the-leader.
    OvFtl(OvFtlParams),
    /// Treiber's Intelligent Driver Model.
    Idm(IdmParams),
    /// Bando's plain optimal velocity model.
    Ovm(OvmParams),
}

impl Default for HumanModelSpec {
    fn default() -> Self {
        HumanModelSpec::OvFtl(OvFtlParams::default())
    }
}

/// Names of the human models, for messages.
pub const HUMAN_MODEL_NAMES: &str = "ov-ftl, idm, ovm";

impl HumanModelSpec {
    /// The model's name.
    pub fn name(&self) -> &'static str {
        match self {
            HumanModelSpec::OvFtl(_) => OvFtl::NAME,
            HumanModelSpec::Idm(_) => Idm::NAME,
            HumanModelSpec::Ovm(_) => Ovm::NAME,
        }
    }

    /// Nominal acceleration.
    pub fn accel(&self, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64 {
        match self {
            HumanModelSpec::OvFtl(p) => OvFtl::accel(p, gap_m, v_mps, v_lead_mps),
            HumanModelSpec::Idm(p) => Idm::accel(p, gap_m, v_mps, v_lead_mps),
            HumanModelSpec::Ovm(p) => Ovm::accel(p, gap_m, v_mps, v_lead_mps),
        }
    }

    /// Nominal equilibrium speed at `gap_m`.
    pub fn equilibrium_speed(&self, gap_m: f64) -> f64 {
        match self {
            HumanModelSpec::OvFtl(p) => OvFtl::equilibrium_speed(p, gap_m),
            HumanModelSpec::Idm(p) => Idm::equilibrium_speed(p, gap_m),
            HumanModelSpec::Ovm(p) => Ovm::equilibrium_speed(p, gap_m),
        }
    }

    /// Validates the parameters; the error names the parameter.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        match self {
            HumanModelSpec::OvFtl(p) => OvFtl::validate(p),
            HumanModelSpec::Idm(p) => Idm::validate(p),
            HumanModelSpec::Ovm(p) => Ovm::validate(p),
        }
    }

    /// A group for `members` (increasing), each driver perturbed by `factor` (heterogeneity).
    pub fn build_group(
        &self,
        members: Vec<usize>,
        factor: &mut dyn FnMut() -> f64,
    ) -> Box<dyn DriverGroup> {
        fn build<M: CarFollowing>(
            p: &M::Params,
            members: Vec<usize>,
            factor: &mut dyn FnMut() -> f64,
        ) -> Box<dyn DriverGroup> {
            let params = members.iter().map(|_| M::perturbed(p, factor)).collect();
            Box::new(ModelGroup::<M>::new(members, params))
        }
        match self {
            HumanModelSpec::OvFtl(p) => build::<OvFtl>(p, members, factor),
            HumanModelSpec::Idm(p) => build::<Idm>(p, members, factor),
            HumanModelSpec::Ovm(p) => build::<Ovm>(p, members, factor),
        }
    }
}

/// Checks that a parameter is finite and positive.
pub(crate) fn positive(name: &'static str, x: f64) -> Result<(), (&'static str, String)> {
    if x.is_finite() && x > 0.0 {
        Ok(())
    } else {
        Err((name, format!("must be a positive number, got {x}")))
    }
}
