//! Lane-changing models: whether a driver changes to the lane beside it.
//!
//! Each model lives in a file of its own and implements [`LaneChanging`]: its name, its
//! parameters, and a decision on a [`Situation`], the accelerations the car-following
//! model gives the driver and the followers concerned before and after the change (as
//! MOBIL is written, Kesting, Treiber and Helbing 2007). The engine's `lane_change` stage
//! builds the situations from the sensed state of every lane, decides for every vehicle,
//! then applies the changes (docs/roads.md). The models are declared once, in the
//! `lane_change_models!` registry at the end of this file: a new model is a new file and
//! one registry line.

use serde::{de::DeserializeOwned, Deserialize, Serialize};

pub mod mobil;
pub mod never;

pub use mobil::{Mobil, MobilParams};
pub use never::{Never, NeverParams};

/// The accelerations of one follower before and after a lane change, m/s^2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowerChange {
    /// Its acceleration now.
    pub before_mps2: f64,
    /// Its acceleration after the change.
    pub after_mps2: f64,
}

/// What a driver weighs on changing to the lane beside it (primes in MOBIL's notation:
/// after the change).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Situation {
    /// Own speed, m/s.
    pub v_mps: f64,
    /// Own desired speed on a free road, m/s (NaN unless a model of the road asks for it:
    /// [`LaneChanging::uses_desired_speed`]).
    pub v0_mps: f64,
    /// Own acceleration on its lane now (a_c), m/s^2.
    pub accel_mps2: f64,
    /// Own acceleration on the target lane (a'_c), m/s^2.
    pub accel_after_mps2: f64,
    /// The target lane's follower, the new follower (a_n, a'_n); None for a free road behind.
    pub new_follower: Option<FollowerChange>,
    /// The own lane's follower, the old follower (a_o, a'_o); None for a free road behind.
    pub old_follower: Option<FollowerChange>,
    /// Bumper-to-bumper gap to the target lane's leader after the change, m.
    pub gap_ahead_m: f64,
    /// Bumper-to-bumper gap from the new follower to this vehicle after the change, m.
    pub gap_behind_m: f64,
    /// The target lane is to the right (lane index down).
    pub to_right: bool,
    /// The own lane ends ahead and the target lane goes on: the change is mandatory.
    pub mandatory: bool,
}

/// A lane-changing law.
pub trait LaneChanging: Send + Sync + 'static {
    /// Its parameters, as written in scenarios (`[lane_change]` less `kind`).
    type Params: Copy
        + Default
        + PartialEq
        + Send
        + Sync
        + std::fmt::Debug
        + Serialize
        + DeserializeOwned
        + 'static;
    /// The model's name as used in scenarios (`kind = NAME`).
    const NAME: &'static str;
    /// The incentive (m/s^2, larger is more wanted) where the change is safe and wanted;
    /// None otherwise.
    fn decide(p: &Self::Params, s: &Situation) -> Option<f64>;
    /// The least time between two changes of one driver, s.
    fn cooldown_s(_p: &Self::Params) -> f64 {
        0.0
    }
    /// The least bumper-to-bumper gap ahead and behind a change may leave, m: the engine
    /// skips the accelerations of a change whose gaps are shorter (it would not be safe).
    fn min_gap_m(_p: &Self::Params) -> f64 {
        f64::NEG_INFINITY
    }
    /// True where [`Situation::v0_mps`] is needed (the engine works it out only then).
    fn uses_desired_speed(_p: &Self::Params) -> bool {
        false
    }
    /// How long one change takes, s (0: instantaneous); during it the vehicle is a leader
    /// on the lane it left as well as on the one it took.
    fn duration_s(_p: &Self::Params) -> f64 {
        0.0
    }
    /// True where the model never changes lanes (the stage then does nothing).
    fn never(_p: &Self::Params) -> bool {
        false
    }
    /// Validates a parameter set, naming the offending field.
    fn validate(p: &Self::Params) -> Result<(), (&'static str, String)>;
}

/// Declares the lane-changing models, once each: `Variant => model type`. Generates
/// [`LaneChangeSpec`], [`LANE_CHANGE_MODEL_NAMES`] and the dispatch over models.
macro_rules! lane_change_models {
    ($($(#[$doc:meta])* $variant:ident => $model:ty),+ $(,)?) => {
        /// A lane-changing model and its parameters, as written in scenarios
        /// (`[lane_change]`: `kind = "<name>"` beside the parameters).
        #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "kind", rename_all = "kebab-case")]
        pub enum LaneChangeSpec {
            $($(#[$doc])* $variant(<$model as LaneChanging>::Params),)+
        }

        $(const _: () = assert!(
            crate::registry::is_kebab_case_of_split_digits(stringify!($variant), <$model as LaneChanging>::NAME),
            concat!("lane_change_models!: `", stringify!($variant), "` is not the kebab-case spelling of ",
                stringify!($model), "::NAME")
        );)+

        /// Names of the lane-changing models as written in scenarios, in registry order.
        pub const LANE_CHANGE_MODEL_NAMES: &[&str] = &[$(<$model as LaneChanging>::NAME),+];

        impl LaneChangeSpec {
            /// The model's name.
            pub fn name(&self) -> &'static str {
                match self {
                    $(Self::$variant(_) => <$model as LaneChanging>::NAME,)+
                }
            }
            /// [`LaneChanging::decide`].
            #[inline]
            pub fn decide(&self, s: &Situation) -> Option<f64> {
                match self {
                    $(Self::$variant(p) => <$model as LaneChanging>::decide(p, s),)+
                }
            }
            /// [`LaneChanging::cooldown_s`].
            pub fn cooldown_s(&self) -> f64 {
                match self {
                    $(Self::$variant(p) => <$model as LaneChanging>::cooldown_s(p),)+
                }
            }
            /// [`LaneChanging::min_gap_m`].
            #[inline]
            pub fn min_gap_m(&self) -> f64 {
                match self {
                    $(Self::$variant(p) => <$model as LaneChanging>::min_gap_m(p),)+
                }
            }
            /// [`LaneChanging::uses_desired_speed`].
            pub fn uses_desired_speed(&self) -> bool {
                match self {
                    $(Self::$variant(p) => <$model as LaneChanging>::uses_desired_speed(p),)+
                }
            }
            /// [`LaneChanging::duration_s`].
            pub fn duration_s(&self) -> f64 {
                match self {
                    $(Self::$variant(p) => <$model as LaneChanging>::duration_s(p),)+
                }
            }
            /// [`LaneChanging::never`].
            pub fn never(&self) -> bool {
                match self {
                    $(Self::$variant(p) => <$model as LaneChanging>::never(p),)+
                }
            }
            /// Validates the parameters; the error names the parameter.
            pub fn validate(&self) -> Result<(), (&'static str, String)> {
                match self {
                    $(Self::$variant(p) => <$model as LaneChanging>::validate(p),)+
                }
            }
        }
    };
}

lane_change_models! {
    /// MOBIL (Kesting, Treiber and Helbing 2007).
    Mobil => Mobil,
    /// Drivers keep their lane.
    Never => Never,
}

impl Default for LaneChangeSpec {
    fn default() -> Self {
        LaneChangeSpec::Mobil(MobilParams::default())
    }
}

impl LaneChangeSpec {
    /// The model names joined for messages.
    pub fn names_joined() -> String {
        LANE_CHANGE_MODEL_NAMES.join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_registry_parses_each_model_by_name() {
        for name in LANE_CHANGE_MODEL_NAMES {
            let spec: LaneChangeSpec = toml::from_str(&format!("kind = \"{name}\"")).unwrap();
            assert_eq!(spec.name(), *name);
            spec.validate().unwrap();
        }
        let never: LaneChangeSpec = toml::from_str("kind = \"never\"").unwrap();
        assert!(never.never() && !LaneChangeSpec::default().never());
    }
}
