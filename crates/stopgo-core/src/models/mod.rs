//! Human driver (car-following) models.
//!
//! Each model lives in a file of its own and implements [`CarFollowing`]: its
//! name, its parameter set, an acceleration law `a = f(gap, v, v_lead)` and its
//! equilibrium speed, and, for a model with memory or chance (a reaction time,
//! dawdling), a per-driver state and a step that sees the state, the time step
//! and the group's random stream. The engine groups vehicles by model in a
//! [`ModelGroup`], so the inner loop is monomorphised per model and dynamic
//! dispatch happens once per group and step, never per vehicle.
//!
//! The models are declared once, in the `human_models!` registry at the end of
//! this file: it generates the scenario enum [`HumanModelSpec`], the list
//! [`HUMAN_MODEL_NAMES`] and every dispatch over models. A new model is a new
//! file here (with its tests) plus one registry line (docs/models.md).

use rand_chacha::ChaCha8Rng;
use serde::{de::DeserializeOwned, Deserialize, Serialize};

pub mod idm;
pub mod optimal_velocity;
pub mod ovftl;
pub mod ovftl_delayed;
pub mod ovm;

pub use idm::{Idm, IdmParams};
pub use optimal_velocity::OptimalVelocity;
pub use ovftl::{OvFtl, OvFtlParams};
pub use ovftl_delayed::{OvFtlDelayed, OvFtlDelayedParams, OvFtlDelayedState};
pub use ovm::{Ovm, OvmParams};

/// A car-following law.
///
/// A law without memory or chance implements the plain [`CarFollowing::accel`],
/// sets `type State = ();` and keeps the provided [`CarFollowing::init_state`]
/// and [`CarFollowing::accel_step`]. A delayed or stochastic law keeps what it
/// needs in `State` and overrides both.
pub trait CarFollowing: Send + Sync + 'static {
    /// One driver's parameters, as written in scenarios (`[human.model]` less `kind`).
    type Params: Copy
        + Default
        + PartialEq
        + Send
        + Sync
        + std::fmt::Debug
        + Serialize
        + DeserializeOwned
        + 'static;
    /// One driver's state carried from step to step (`()` for a law without memory).
    type State: Default + Clone + Send + Sync + std::fmt::Debug + 'static;
    /// The model's name as used in scenarios (`kind = NAME`); the kebab-case of its
    /// registry variant (checked at compile time).
    const NAME: &'static str;
    /// Acceleration in m/s^2 for bumper-to-bumper `gap_m`, own speed and leader speed,
    /// acting on the present (the nominal law, also used for stability analysis).
    fn accel(p: &Self::Params, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64;
    /// Speed of uniform flow at constant gap `gap_m` (where `accel` is zero).
    fn equilibrium_speed(p: &Self::Params, gap_m: f64) -> f64;
    /// Validates a parameter set, naming the offending field.
    fn validate(p: &Self::Params) -> Result<(), (&'static str, String)>;
    /// Reaction time in s: how long ago the stimuli `accel_step` acts on were seen
    /// (0 for a law acting on the present). Used by the stability analysis.
    fn reaction_s(_p: &Self::Params) -> f64 {
        0.0
    }
    /// A copy with each physical parameter multiplied by a factor from `factor`.
    fn perturbed(p: &Self::Params, factor: &mut dyn FnMut() -> f64) -> Self::Params;
    /// The state of a driver with parameters `p` before the first step of `dt_s`.
    fn init_state(_p: &Self::Params, _dt_s: f64) -> Self::State {
        Self::State::default()
    }
    /// One driver's acceleration at one step, in m/s^2: `view` is what the driver
    /// sees now (with the time and the step size), `state` its own memory and `rng`
    /// the random stream of its group (seeded from the scenario's seed). Called
    /// once per step, in time order. The default is [`CarFollowing::accel`] on `view`.
    #[inline]
    fn accel_step(
        p: &Self::Params,
        _state: &mut Self::State,
        view: &DriverView,
        _rng: &mut ChaCha8Rng,
    ) -> f64 {
        Self::accel(p, view.gap_m, view.v_mps, view.v_lead_mps)
    }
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

impl DriverInputs<'_> {
    /// What vehicle `i` sees.
    #[inline]
    pub fn view(&self, i: usize) -> DriverView {
        DriverView {
            t_s: self.t_s,
            dt_s: self.dt_s,
            gap_m: self.gap_m[i],
            v_mps: self.v_mps[i],
            v_lead_mps: self.v_lead_mps[i],
        }
    }
}

/// What one driver sees at one step (its entry of [`DriverInputs`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriverView {
    /// Time at the step's start, s.
    pub t_s: f64,
    /// Step size, s.
    pub dt_s: f64,
    /// Bumper-to-bumper gap to the leader, m.
    pub gap_m: f64,
    /// Own speed, m/s.
    pub v_mps: f64,
    /// Leader's speed, m/s.
    pub v_lead_mps: f64,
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

/// Vehicles of one model with their parameters and states (struct of arrays) and
/// the group's random stream.
#[derive(Debug, Clone)]
pub struct ModelGroup<M: CarFollowing> {
    members: Vec<usize>,
    params: Vec<M::Params>,
    states: Vec<M::State>,
    rng: ChaCha8Rng,
}

impl<M: CarFollowing> ModelGroup<M> {
    /// A group of `members` (vehicle indices, increasing) with one parameter set each,
    /// stepping by `dt_s`, drawing from `rng`.
    pub fn new(members: Vec<usize>, params: Vec<M::Params>, dt_s: f64, rng: ChaCha8Rng) -> Self {
        assert_eq!(members.len(), params.len());
        debug_assert!(members.windows(2).all(|w| w[0] < w[1]));
        let states = params.iter().map(|p| M::init_state(p, dt_s)).collect();
        Self {
            members,
            params,
            states,
            rng,
        }
    }

    /// The nominal (present-acting, stateless) acceleration of the `k`-th member.
    pub fn accel_of_member(&self, k: usize, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64 {
        M::accel(&self.params[k], gap_m, v_mps, v_lead_mps)
    }

    /// The parameters of the `k`-th member (after heterogeneity).
    pub fn params_of_member(&self, k: usize) -> &M::Params {
        &self.params[k]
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
        let Self {
            members,
            params,
            states,
            rng,
        } = self;
        for ((&i, p), s) in members.iter().zip(params.iter()).zip(states.iter_mut()) {
            accel_mps2[i] = M::accel_step(p, s, &inp.view(i), rng);
        }
    }
    fn equilibrium_speed_of(&self, vehicle: usize, gap_m: f64) -> f64 {
        match self.members.binary_search(&vehicle) {
            Ok(k) => M::equilibrium_speed(&self.params[k], gap_m),
            Err(_) => f64::NAN,
        }
    }
}

/// A driver group of model `M` over `members`, each driver's parameters `p`
/// perturbed by `factor`.
fn build_model_group<M: CarFollowing>(
    p: &M::Params,
    members: Vec<usize>,
    factor: &mut dyn FnMut() -> f64,
    dt_s: f64,
    rng: ChaCha8Rng,
) -> Box<dyn DriverGroup> {
    let params = members.iter().map(|_| M::perturbed(p, factor)).collect();
    Box::new(ModelGroup::<M>::new(members, params, dt_s, rng))
}

/// Declares the human models, once each: `Variant => model type`, the variant's
/// kebab-case being the model's scenario name (`kind = "..."`, equal to its
/// `CarFollowing::NAME`, checked at compile time). Generates [`HumanModelSpec`],
/// [`HUMAN_MODEL_NAMES`] and the dispatch of `HumanModelSpec`'s methods.
macro_rules! human_models {
    ($($(#[$doc:meta])* $variant:ident => $model:ty),+ $(,)?) => {
        /// A human driver model and its nominal parameters, as written in scenarios:
        /// `kind = "<name>"` beside the model's parameters (generated by the registry).
        #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
        #[serde(tag = "kind", rename_all = "kebab-case")]
        pub enum HumanModelSpec {
            $($(#[$doc])* $variant(<$model as CarFollowing>::Params),)+
        }

        $(const _: () = assert!(
            crate::registry::is_kebab_case_of(stringify!($variant), <$model as CarFollowing>::NAME),
            concat!("human_models!: `", stringify!($variant), "` is not the kebab-case spelling of ",
                stringify!($model), "::NAME")
        );)+

        /// Names of the human models as written in scenarios, in registry order.
        pub const HUMAN_MODEL_NAMES: &[&str] = &[$(<$model as CarFollowing>::NAME),+];

        impl HumanModelSpec {
            /// The model's name.
            pub fn name(&self) -> &'static str {
                match self {
                    $(Self::$variant(_) => <$model as CarFollowing>::NAME,)+
                }
            }

            /// The model `name` with its default parameters.
            pub fn from_name(name: &str) -> Option<HumanModelSpec> {
                $(if name == <$model as CarFollowing>::NAME {
                    return Some(Self::$variant(Default::default()));
                })+
                None
            }

            /// Nominal acceleration (the present-acting law).
            pub fn accel(&self, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64 {
                match self {
                    $(Self::$variant(p) => <$model as CarFollowing>::accel(p, gap_m, v_mps, v_lead_mps),)+
                }
            }

            /// Nominal equilibrium speed at `gap_m`.
            pub fn equilibrium_speed(&self, gap_m: f64) -> f64 {
                match self {
                    $(Self::$variant(p) => <$model as CarFollowing>::equilibrium_speed(p, gap_m),)+
                }
            }

            /// Reaction time in s (0 for a law acting on the present).
            pub fn reaction_s(&self) -> f64 {
                match self {
                    $(Self::$variant(p) => <$model as CarFollowing>::reaction_s(p),)+
                }
            }

            /// Validates the parameters; the error names the parameter.
            pub fn validate(&self) -> Result<(), (&'static str, String)> {
                match self {
                    $(Self::$variant(p) => <$model as CarFollowing>::validate(p),)+
                }
            }

            /// A group for `members` (increasing), each driver perturbed by `factor`
            /// (heterogeneity), stepping by `dt_s` and drawing from `rng`.
            pub fn build_group(
                &self,
                members: Vec<usize>,
                factor: &mut dyn FnMut() -> f64,
                dt_s: f64,
                rng: ChaCha8Rng,
            ) -> Box<dyn DriverGroup> {
                match self {
                    $(Self::$variant(p) => build_model_group::<$model>(p, members, factor, dt_s, rng),)+
                }
            }
        }
    };
}

human_models! {
    /// Bando optimal velocity + follow-the-leader.
    OvFtl => OvFtl,
    /// Treiber's Intelligent Driver Model.
    Idm => Idm,
    /// Bando's plain optimal velocity model.
    Ovm => Ovm,
    /// OV-FTL acting on what the driver saw a reaction time ago.
    OvFtlDelayed => OvFtlDelayed,
}

impl Default for HumanModelSpec {
    fn default() -> Self {
        HumanModelSpec::OvFtl(OvFtlParams::default())
    }
}

impl HumanModelSpec {
    /// The human model names joined for messages (`ov-ftl, idm, ...`).
    pub fn names_joined() -> String {
        HUMAN_MODEL_NAMES.join(", ")
    }

    /// The names of this model's parameters as scenarios write them (dotted for a
    /// nested law: `ov_ftl.alpha_per_s`), in order.
    pub fn param_names(&self) -> Vec<String> {
        fn walk(prefix: &str, t: &toml::Table, out: &mut Vec<String>) {
            for (k, v) in t {
                if prefix.is_empty() && k == "kind" {
                    continue;
                }
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                match v {
                    toml::Value::Table(inner) => walk(&name, inner, out),
                    _ => out.push(name),
                }
            }
        }
        let mut out = Vec::new();
        if let Ok(toml::Value::Table(t)) = toml::Value::try_from(self) {
            walk("", &t, &mut out);
        }
        out
    }

    /// A copy with the parameters `name = value` set (names as [`Self::param_names`]
    /// gives them) and validated; `Err` names the parameter and the problem.
    pub fn with_params(&self, params: &[(String, f64)]) -> Result<Self, String> {
        let known = self.param_names();
        let mut root = toml::Value::try_from(self).map_err(|e| e.to_string())?;
        for (name, value) in params {
            if !known.contains(name) {
                return Err(format!(
                    "`{name}` is not a parameter of {} (it has {})",
                    self.name(),
                    known.join(", ")
                ));
            }
            if !value.is_finite() {
                return Err(format!("`{name}` must be a finite number, got {value}"));
            }
            crate::sweep::set_path(&mut root, name, toml::Value::Float(*value))
                .map_err(|e| format!("`{name}`: {e}"))?;
        }
        let spec: HumanModelSpec = root
            .try_into()
            .map_err(|e: toml::de::Error| format!("{}: {}", self.name(), e.message()))?;
        spec.validate()
            .map_err(|(field, message)| format!("`{field}`: {message}"))?;
        Ok(spec)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::stream;
    use rand::Rng;
    use std::collections::VecDeque;

    /// Test-only: OV-FTL acting on the gap seen `k` steps ago, minus a random
    /// dawdle in [0, `dawdle_mps2`) drawn from the group's stream.
    struct LateDawdler;

    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    struct LateParams {
        k_steps: usize,
        dawdle_mps2: f64,
    }

    #[derive(Debug, Clone, Default)]
    struct LateState {
        seen_gap_m: VecDeque<f64>,
        k: usize,
        step_s: f64,
    }

    impl CarFollowing for LateDawdler {
        type Params = LateParams;
        type State = LateState;
        const NAME: &'static str = "late-dawdler";
        fn accel(_p: &LateParams, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64 {
            OvFtl::accel(&OvFtlParams::default(), gap_m, v_mps, v_lead_mps)
        }
        fn equilibrium_speed(_p: &LateParams, gap_m: f64) -> f64 {
            OvFtl::equilibrium_speed(&OvFtlParams::default(), gap_m)
        }
        fn validate(_p: &LateParams) -> Result<(), (&'static str, String)> {
            Ok(())
        }
        fn perturbed(p: &LateParams, _f: &mut dyn FnMut() -> f64) -> LateParams {
            *p
        }
        fn init_state(p: &LateParams, dt_s: f64) -> LateState {
            LateState {
                seen_gap_m: VecDeque::with_capacity(p.k_steps + 1),
                k: p.k_steps,
                step_s: dt_s,
            }
        }
        fn accel_step(
            p: &LateParams,
            s: &mut LateState,
            view: &DriverView,
            rng: &mut ChaCha8Rng,
        ) -> f64 {
            assert_eq!(view.dt_s, s.step_s);
            s.seen_gap_m.push_back(view.gap_m);
            if s.seen_gap_m.len() > s.k + 1 {
                s.seen_gap_m.pop_front();
            }
            let gap = s.seen_gap_m[0];
            let dawdle = if p.dawdle_mps2 > 0.0 {
                rng.random_range(0.0..p.dawdle_mps2)
            } else {
                0.0
            };
            Self::accel(p, gap, view.v_mps, view.v_lead_mps) - dawdle
        }
    }

    /// Steps `group` over `gaps` (one entry per step, same for every vehicle) on a ring of 3.
    fn run(group: &mut dyn DriverGroup, gaps: &[f64]) -> Vec<[f64; 3]> {
        gaps.iter()
            .enumerate()
            .map(|(j, &g)| {
                let gap = [g, g + 1.0, g + 2.0];
                let (v, vl) = ([5.0, 5.5, 6.0], [5.5, 6.0, 5.0]);
                let inputs = DriverInputs {
                    t_s: j as f64 * 0.1,
                    dt_s: 0.1,
                    gap_m: &gap,
                    v_mps: &v,
                    v_lead_mps: &vl,
                };
                let mut a = [f64::NAN; 3];
                group.accelerate(&inputs, &mut a);
                a
            })
            .collect()
    }

    const GAPS: [f64; 6] = [10.0, 9.0, 8.0, 7.5, 7.0, 6.0];

    #[test]
    fn stateless_models_step_as_their_plain_law() {
        let p = OvFtlParams::default();
        let mut g = ModelGroup::<OvFtl>::new(vec![0, 1, 2], vec![p; 3], 0.1, stream(1, 7));
        let out = run(&mut g, &GAPS);
        for (j, a) in out.iter().enumerate() {
            let vl = [5.5, 6.0, 5.0];
            for (i, ai) in a.iter().enumerate() {
                let v = 5.0 + 0.5 * i as f64;
                let want = OvFtl::accel(&p, GAPS[j] + i as f64, v, vl[i]);
                assert_eq!(ai.to_bits(), want.to_bits());
            }
        }
    }

    #[test]
    fn a_stateful_model_acts_on_what_it_saw_k_steps_ago() {
        let p = LateParams {
            k_steps: 2,
            dawdle_mps2: 0.0,
        };
        let mut g = ModelGroup::<LateDawdler>::new(vec![0, 1, 2], vec![p; 3], 0.1, stream(1, 7));
        let out = run(&mut g, &GAPS);
        for (j, a) in out.iter().enumerate() {
            let seen = GAPS[j.saturating_sub(2)];
            let want = OvFtl::accel(&OvFtlParams::default(), seen, 5.0, 5.5);
            assert_eq!(a[0], want, "step {j}");
        }
        // Only members are written.
        let mut g = ModelGroup::<LateDawdler>::new(vec![1], vec![p], 0.1, stream(1, 7));
        let out = run(&mut g, &GAPS);
        assert!(out
            .iter()
            .all(|a| a[0].is_nan() && a[2].is_nan() && a[1].is_finite()));
    }

    #[test]
    fn the_random_stream_is_the_groups_own_and_seeded() {
        let p = LateParams {
            k_steps: 0,
            dawdle_mps2: 0.5,
        };
        let mk = |id| ModelGroup::<LateDawdler>::new(vec![0, 1, 2], vec![p; 3], 0.1, stream(1, id));
        let (a, b, c) = (
            run(&mut mk(7), &GAPS),
            run(&mut mk(7), &GAPS),
            run(&mut mk(8), &GAPS),
        );
        assert_eq!(a, b);
        assert_ne!(a, c);
        for (j, row) in a.iter().enumerate() {
            let plain = OvFtl::accel(&OvFtlParams::default(), GAPS[j], 5.0, 5.5);
            assert!(
                row[0] <= plain && row[0] > plain - 0.5,
                "{} vs {plain}",
                row[0]
            );
        }
    }

    #[test]
    fn parameters_are_set_by_name_and_checked() {
        let spec = HumanModelSpec::default();
        assert_eq!(
            spec.param_names(),
            ["alpha_per_s", "beta_m2_per_s", "vm_mps", "d0_m", "d_star"]
        );
        let s = spec
            .with_params(&[("alpha_per_s".into(), 0.8), ("vm_mps".into(), 9.0)])
            .unwrap();
        let HumanModelSpec::OvFtl(p) = s else {
            panic!("{s:?}")
        };
        assert_eq!((p.alpha_per_s, p.vm_mps), (0.8, 9.0));
        let d = HumanModelSpec::from_name("ov-ftl-delayed").unwrap();
        assert!(d
            .param_names()
            .contains(&"ov_ftl.beta_m2_per_s".to_string()));
        let d = d
            .with_params(&[
                ("ov_ftl.beta_m2_per_s".into(), 30.0),
                ("reaction_s".into(), 0.5),
            ])
            .unwrap();
        assert_eq!(d.reaction_s(), 0.5);
        let err = spec.with_params(&[("alpha".into(), 1.0)]).unwrap_err();
        assert!(
            err.contains("`alpha` is not a parameter of ov-ftl"),
            "{err}"
        );
        let err = spec.with_params(&[("d0_m".into(), -1.0)]).unwrap_err();
        assert!(err.contains("d0_m"), "{err}");
        let err = spec.with_params(&[("d0_m".into(), f64::NAN)]).unwrap_err();
        assert!(err.contains("finite"), "{err}");
    }

    #[test]
    fn the_registry_lists_every_model_once() {
        assert_eq!(HUMAN_MODEL_NAMES[0], OvFtl::NAME);
        for name in HUMAN_MODEL_NAMES {
            let spec = HumanModelSpec::from_name(name).unwrap();
            assert_eq!(spec.name(), *name);
            assert!(spec.validate().is_ok(), "{name}");
            let text = toml::to_string(&spec).unwrap();
            assert!(text.contains(&format!("kind = \"{name}\"")), "{text}");
            let back: HumanModelSpec = toml::from_str(&text).unwrap();
            assert_eq!(back, spec);
            let eq = spec.equilibrium_speed(7.33);
            assert!(spec.accel(7.33, eq, eq).abs() < 1e-9, "{name}");
        }
        let mut names = HUMAN_MODEL_NAMES.to_vec();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), HUMAN_MODEL_NAMES.len());
        assert!(HumanModelSpec::from_name("krauss").is_none());
        assert_eq!(HumanModelSpec::names_joined(), HUMAN_MODEL_NAMES.join(", "));
    }
}
