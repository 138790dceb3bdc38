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

pub mod hdm;
pub mod idm;
pub mod idm_2d;
pub mod idm_action_points;
pub mod optimal_velocity;
pub mod ovftl;
pub mod ovftl_delayed;
pub mod ovm;

pub use hdm::{Hdm, HdmParams, HdmState};
pub use idm::{Idm, IdmParams};
pub use idm_2d::{Idm2d, Idm2dParams, Idm2dState};
pub use idm_action_points::{IdmActionPoints, IdmActionPointsParams, IdmActionPointsState};
pub use optimal_velocity::{OptimalVelocity, OvCoef};
pub use ovftl::{OvFtl, OvFtlParams};
pub use ovftl_delayed::{OvFtlDelayed, OvFtlDelayedParams, OvFtlDelayedState};
pub use ovm::{Ovm, OvmParams};

/// A car-following law.
///
/// A law without memory or chance implements the plain [`CarFollowing::accel`] and its
/// kernel, sets `type State = ();` and `STATELESS = true`: the engine runs its kernel
/// over blocks of drivers. A delayed or stochastic law sets `STATELESS = false`, keeps
/// what it needs in `State` and overrides [`CarFollowing::init_state`] and
/// [`CarFollowing::accel_step`].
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
    /// Per-driver coefficients of the fast kernel, precomputed from the parameters
    /// (reciprocals, `tanh(d*)`, ...).
    type Coef: Copy + PartialEq + Send + Sync + std::fmt::Debug + 'static;
    /// True for a law without memory or chance: the engine then runs it through
    /// [`CarFollowing::accel_block`] (never `accel_step`), on any block of vehicles and
    /// from any thread. A law with state or a random draw sets it to false and is stepped
    /// by `accel_step`, driver by driver, in order.
    const STATELESS: bool;
    /// Acceleration in m/s^2 for bumper-to-bumper `gap_m`, own speed and leader speed,
    /// acting on the present (the nominal law, also used for stability analysis).
    fn accel(p: &Self::Params, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64;
    /// The kernel's coefficients of parameters `p`.
    fn coef(p: &Self::Params) -> Self::Coef;
    /// [`CarFollowing::accel`] from precomputed coefficients, without branches or calls
    /// that stop a loop from vectorising (the fast `tanh` of [`crate::numeric::fastmath`], whole
    /// powers as products). Each model documents how far it may be from `accel`
    /// (tested in `kernels_match_the_formulas`).
    fn accel_kernel(c: &Self::Coef, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64;
    /// The kernel over a block of drivers: `out[j]` is the acceleration of the group's
    /// driver `k0 + j` at `gap_m[j]`, `v_mps[j]`, `v_lead_mps[j]`. The default is
    /// [`CarFollowing::accel_kernel`] in [`each_driver`]'s loop; a model overrides it to
    /// pick a specialised loop once per block (the IDM's delta = 4).
    #[inline(always)]
    fn accel_block(
        coefs: &Coefs<Self::Coef>,
        k0: usize,
        gap_m: &[f64],
        v_mps: &[f64],
        v_lead_mps: &[f64],
        out: &mut [f64],
    ) {
        each_driver(coefs, k0, gap_m, v_mps, v_lead_mps, out, Self::accel_kernel);
    }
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
    /// The parameters of this driver obeying a speed limit of `v_limit_mps` (a
    /// speed-limit zone, docs/roads.md): its free-road speed at most the limit.
    fn limited(p: &Self::Params, v_limit_mps: f64) -> Self::Params;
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

/// The kernel coefficients of a group's drivers: one set for all (no heterogeneity) or
/// one per driver.
#[derive(Debug, Clone, PartialEq)]
pub enum Coefs<C> {
    /// Every driver has the same parameters.
    Uniform(C),
    /// Driver `k` of the group has `coefs[k]`.
    PerDriver(Vec<C>),
}

impl<C: Copy + PartialEq> Coefs<C> {
    /// The coefficients of one set per driver, collapsed to one when all are equal.
    pub fn new(per_driver: Vec<C>) -> Self {
        match per_driver.first() {
            Some(&c) if per_driver.iter().all(|d| *d == c) => Coefs::Uniform(c),
            _ => Coefs::PerDriver(per_driver),
        }
    }
    /// The coefficients of driver `k`.
    #[inline(always)]
    pub fn get(&self, k: usize) -> &C {
        match self {
            Coefs::Uniform(c) => c,
            Coefs::PerDriver(cs) => &cs[k],
        }
    }
    /// True when every driver's coefficients satisfy `f`.
    pub fn all(&self, f: impl Fn(&C) -> bool) -> bool {
        match self {
            Coefs::Uniform(c) => f(c),
            Coefs::PerDriver(cs) => cs.iter().all(f),
        }
    }
}

/// The kernels' loop: `out[j] = f(coefficients of driver k0 + j, gap_m[j], v_mps[j],
/// v_lead_mps[j])`, over slices of one length, so that the compiler vectorises it.
#[inline(always)]
pub fn each_driver<C: Copy + PartialEq>(
    coefs: &Coefs<C>,
    k0: usize,
    gap_m: &[f64],
    v_mps: &[f64],
    v_lead_mps: &[f64],
    out: &mut [f64],
    f: impl Fn(&C, f64, f64, f64) -> f64,
) {
    let n = out.len();
    let (gap_m, v_mps, v_lead_mps) = (&gap_m[..n], &v_mps[..n], &v_lead_mps[..n]);
    match coefs {
        Coefs::Uniform(c) => {
            for j in 0..n {
                out[j] = f(c, gap_m[j], v_mps[j], v_lead_mps[j]);
            }
        }
        Coefs::PerDriver(cs) => {
            let cs = &cs[k0..k0 + n];
            for j in 0..n {
                out[j] = f(&cs[j], gap_m[j], v_mps[j], v_lead_mps[j]);
            }
        }
    }
}

crate::numeric::simd::dispatched! {
    /// [`CarFollowing::accel_block`] of model `M`, compiled for the CPU's widest vectors
    /// ([`crate::numeric::simd`]).
    pub fn run_kernel<M: CarFollowing>(
        coefs: &Coefs<M::Coef>,
        k0: usize,
        gap_m: &[f64],
        v_mps: &[f64],
        v_lead_mps: &[f64],
        out: &mut [f64],
    ) {
        M::accel_block(coefs, k0, gap_m, v_mps, v_lead_mps, out)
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
    /// Vehicle ids (1, 2, ...), by index: a stochastic model keys its draws by them.
    pub ids: &'a [u32],
    /// The step's number (0 at the start), for counter-based draws.
    pub step: u64,
    /// The run's counter-based key ([`crate::random::counter_rng::key_of`] of the seed).
    pub key: [u32; 2],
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
            id: self.ids.get(i).copied().unwrap_or(i as u32 + 1),
            step: self.step,
            key: self.key,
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
    /// The vehicle's id: a stochastic model draws from
    /// [`crate::random::counter_rng`] keyed by (`key`, its stream, `id - 1`, `step`), so a
    /// driver's draws depend on nobody else (removing a vehicle changes no one's draws).
    pub id: u32,
    /// The step's number (0 at the start).
    pub step: u64,
    /// The run's counter-based key (from the scenario's seed).
    pub key: [u32; 2],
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
    /// True when vehicles `a` and `b` are both members with the same parameters, bit for
    /// bit (their laws then give the same numbers); false where that is not known.
    fn same_params(&self, _a: usize, _b: usize) -> bool {
        false
    }
    /// True when the model has no memory or chance ([`CarFollowing::STATELESS`]): then
    /// [`DriverGroup::accelerate_range`] may run on any block, from any thread.
    fn stateless(&self) -> bool;
    /// For a stateless group: writes `out[i - lo]` for every member `i` in `lo..hi`, from
    /// the block's sensed inputs `gap_m[i - lo]`, `v_mps[i - lo]`, `v_lead_mps[i - lo]`
    /// (the vectorised kernel where the members are consecutive, the same kernel per
    /// member otherwise). A group with state writes nothing.
    fn accelerate_range(
        &self,
        lo: usize,
        hi: usize,
        gap_m: &[f64],
        v_mps: &[f64],
        v_lead_mps: &[f64],
        out: &mut [f64],
    );
    /// A vehicle enters the driving order at index `at` (on an open road: at its start,
    /// index 0): the members from `at` on move up by one. With `factor`, the new vehicle is
    /// a member, its parameters the group's nominal ones perturbed by `factor` (as when the
    /// group was built).
    fn insert_vehicle(&mut self, at: usize, factor: Option<&mut dyn FnMut() -> f64>);
    /// The vehicle at index `at` leaves the driving order: it is no longer a member, and
    /// the members after it move down by one.
    fn remove_vehicle(&mut self, at: usize);
    /// The nominal (present-acting) acceleration member `vehicle` would have at `gap_m`,
    /// `v_mps` and `v_lead_mps` (its parameters' kernel, [`CarFollowing::accel_kernel`]:
    /// what a lane change weighs); None for a vehicle not in the group.
    fn accel_of(&self, vehicle: usize, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> Option<f64>;
    /// The acceleration member `vehicle` would have under a speed limit of `v_limit_mps`
    /// ([`CarFollowing::limited`], the reference law [`CarFollowing::accel`]); None for a
    /// vehicle not in the group or a group with memory.
    fn accel_limited(
        &self,
        vehicle: usize,
        v_limit_mps: f64,
        gap_m: f64,
        v_mps: f64,
        v_lead_mps: f64,
    ) -> Option<f64>;
}

/// Vehicles of one model with their parameters and states (struct of arrays) and
/// the group's random stream.
#[derive(Debug, Clone)]
pub struct ModelGroup<M: CarFollowing> {
    members: Vec<usize>,
    params: Vec<M::Params>,
    states: Vec<M::State>,
    rng: ChaCha8Rng,
    coefs: Coefs<M::Coef>,
    /// `(first, last + 1)` when the members are consecutive vehicles.
    span: Option<(usize, usize)>,
    /// The nominal parameters new members are drawn around (`None`: the group was built
    /// from given parameters and admits no one).
    nominal: Option<M::Params>,
    /// Every member's parameters are the nominal ones times positive factors: equal
    /// parameters are then the same bits (a zero keeps the nominal's sign).
    positive_factors: bool,
    /// Every member's parameters are equal (`==`).
    one_set: bool,
    /// The step, for a new member's initial state.
    dt_s: f64,
}

impl<M: CarFollowing> ModelGroup<M> {
    /// A group of `members` (vehicle indices, increasing) with one parameter set each,
    /// stepping by `dt_s`, drawing from `rng`.
    pub fn new(members: Vec<usize>, params: Vec<M::Params>, dt_s: f64, rng: ChaCha8Rng) -> Self {
        assert_eq!(members.len(), params.len());
        debug_assert!(members.windows(2).all(|w| w[0] < w[1]));
        let states = params.iter().map(|p| M::init_state(p, dt_s)).collect();
        let coefs = Coefs::new(params.iter().map(M::coef).collect());
        let span = Self::span_of(&members);
        let one_set = params.windows(2).all(|w| w[0] == w[1]);
        Self {
            members,
            params,
            states,
            rng,
            coefs,
            span,
            nominal: None,
            positive_factors: false,
            one_set,
            dt_s,
        }
    }

    /// `(first, last + 1)` when `members` are consecutive.
    fn span_of(members: &[usize]) -> Option<(usize, usize)> {
        match (members.first(), members.last()) {
            (Some(&a), Some(&b)) if b - a + 1 == members.len() => Some((a, b + 1)),
            _ => None,
        }
    }

    /// The coefficients and span after the members changed.
    fn refresh(&mut self) {
        self.coefs = Coefs::new(self.params.iter().map(M::coef).collect());
        self.span = Self::span_of(&self.members);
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
        if M::STATELESS {
            let n = accel_mps2.len();
            self.accelerate_range(0, n, inp.gap_m, inp.v_mps, inp.v_lead_mps, accel_mps2);
            return;
        }
        let Self {
            members,
            params,
            states,
            rng,
            ..
        } = self;
        for ((&i, p), s) in members.iter().zip(params.iter()).zip(states.iter_mut()) {
            accel_mps2[i] = M::accel_step(p, s, &inp.view(i), rng);
        }
    }
    fn stateless(&self) -> bool {
        M::STATELESS
    }
    fn accelerate_range(
        &self,
        lo: usize,
        hi: usize,
        gap_m: &[f64],
        v_mps: &[f64],
        v_lead_mps: &[f64],
        out: &mut [f64],
    ) {
        if !M::STATELESS {
            return;
        }
        match self.span {
            Some((a, b)) => {
                let (s, e) = (a.max(lo), b.min(hi));
                if s < e {
                    let r = s - lo..e - lo;
                    run_kernel::<M>(
                        &self.coefs,
                        s - a,
                        &gap_m[r.clone()],
                        &v_mps[r.clone()],
                        &v_lead_mps[r.clone()],
                        &mut out[r],
                    );
                }
            }
            None => {
                let k0 = self.members.partition_point(|&i| i < lo);
                for (k, &i) in self.members.iter().enumerate().skip(k0) {
                    if i >= hi {
                        break;
                    }
                    let j = i - lo;
                    out[j] = M::accel_kernel(self.coefs.get(k), gap_m[j], v_mps[j], v_lead_mps[j]);
                }
            }
        }
    }
    fn same_params(&self, a: usize, b: usize) -> bool {
        let k = |i: usize| match self.span {
            Some((first, end)) if (first..end).contains(&i) => Ok(i - first),
            _ => self.members.binary_search(&i),
        };
        match (k(a), k(b)) {
            (Ok(ka), Ok(kb)) => {
                self.nominal.is_some()
                    && self.positive_factors
                    && self.params[ka] == self.params[kb]
            }
            _ => false,
        }
    }
    fn equilibrium_speed_of(&self, vehicle: usize, gap_m: f64) -> f64 {
        match self.members.binary_search(&vehicle) {
            Ok(k) => M::equilibrium_speed(&self.params[k], gap_m),
            Err(_) => f64::NAN,
        }
    }
    fn insert_vehicle(&mut self, at: usize, factor: Option<&mut dyn FnMut() -> f64>) {
        let k = self.members.partition_point(|&i| i < at);
        let (Some(factor), Some(nominal)) = (factor, self.nominal.as_ref()) else {
            for i in &mut self.members[k..] {
                *i += 1;
            }
            self.span = Self::span_of(&self.members);
            return;
        };
        let positive = &mut self.positive_factors;
        let p = M::perturbed(nominal, &mut || {
            let f = factor();
            *positive &= f > 0.0;
            f
        });
        let c = M::coef(&p);
        self.one_set &= self.params.first().is_none_or(|q| *q == p);
        match self.span {
            // Consecutive members from `at` on, with one set of parameters (the same bits:
            // positive factors) and no state: `at` joining at their start gives the lists
            // one more member at their end would (an open road's entering driver).
            Some((a, b)) if a == at && M::STATELESS && self.one_set && self.positive_factors => {
                self.members.push(b);
                self.params.push(p);
                self.states.push(M::init_state(&p, self.dt_s));
            }
            _ => {
                for i in &mut self.members[k..] {
                    *i += 1;
                }
                self.states.insert(k, M::init_state(&p, self.dt_s));
                self.params.insert(k, p);
                self.members.insert(k, at);
            }
        }
        // What `refresh` would give, without a pass over every member where they all
        // share one set (an open road's entering drivers, without heterogeneity;
        // `Coefs::new` keeps the first member's set).
        match &self.coefs {
            Coefs::Uniform(u) if *u == c && self.params.len() > 1 => {
                if k == 0 {
                    self.coefs = Coefs::Uniform(c);
                }
            }
            _ => self.refresh(),
        }
        self.span = Self::span_of(&self.members);
    }
    #[inline]
    fn accel_of(&self, vehicle: usize, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> Option<f64> {
        let k = match self.span {
            Some((first, end)) if (first..end).contains(&vehicle) => vehicle - first,
            Some(_) => return None,
            None => self.members.binary_search(&vehicle).ok()?,
        };
        // The kernel: the law as the drivers' stage computes it (within each model's
        // documented distance of `accel`).
        Some(M::accel_kernel(self.coefs.get(k), gap_m, v_mps, v_lead_mps))
    }
    fn accel_limited(
        &self,
        vehicle: usize,
        v_limit_mps: f64,
        gap_m: f64,
        v_mps: f64,
        v_lead_mps: f64,
    ) -> Option<f64> {
        if !M::STATELESS {
            return None;
        }
        let k = self.members.binary_search(&vehicle).ok()?;
        let p = M::limited(&self.params[k], v_limit_mps);
        Some(M::accel(&p, gap_m, v_mps, v_lead_mps))
    }
    fn remove_vehicle(&mut self, at: usize) {
        let k = self.members.partition_point(|&i| i < at);
        let removed = self.members.get(k) == Some(&at);
        if removed {
            self.members.remove(k);
            self.params.remove(k);
            self.states.remove(k);
        }
        for i in &mut self.members[k..] {
            *i -= 1;
        }
        // What `refresh` would give: one set for all stays one set (the first member's,
        // as `Coefs::new` keeps it); with none left or one set per driver, `refresh`.
        match &self.coefs {
            _ if !removed => {}
            Coefs::Uniform(_) if !self.params.is_empty() => {
                if k == 0 {
                    self.coefs = Coefs::Uniform(M::coef(&self.params[0]));
                }
            }
            _ => self.refresh(),
        }
        self.span = Self::span_of(&self.members);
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
    let mut positive = true;
    let mut each = || {
        let f = factor();
        positive &= f > 0.0;
        f
    };
    let params = members.iter().map(|_| M::perturbed(p, &mut each)).collect();
    let mut g = ModelGroup::<M>::new(members, params, dt_s, rng);
    g.nominal = Some(*p);
    g.positive_factors = positive;
    Box::new(g)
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
            crate::registry::is_kebab_case_of_split_digits(stringify!($variant), <$model as CarFollowing>::NAME),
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

            /// True for a law without memory or chance ([`CarFollowing::STATELESS`]).
            pub fn stateless(&self) -> bool {
                match self {
                    $(Self::$variant(_) => <$model as CarFollowing>::STATELESS,)+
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
    /// The IDM deciding at action points, with acceleration noise (Treiber and Kesting 2017).
    IdmActionPoints => IdmActionPoints,
    /// The 2D-IDM: the IDM whose time gap wanders (Jiang et al. 2014).
    #[serde(rename = "idm-2d")]
    Idm2d => Idm2d,
    /// The Human Driver Model on the IDM (Treiber, Kesting and Helbing 2006).
    Hdm => Hdm,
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

    /// The names of this model's numeric parameters as scenarios write them (dotted for a
    /// nested law: `ov_ftl.alpha_per_s`), in order (switches such as the HDM's
    /// `anticipation` left out: they are set in the scenario, not by `--param` or a fit).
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
                    // A switch (the HDM's `anticipation`) is no number to set or fit.
                    toml::Value::Boolean(_) => {}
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
            crate::toml_path::set(&mut root, name, toml::Value::Float(*value))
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

/// Draw `k` of a model's own chance for the driver of `view` at its step: a standard
/// normal from the counter-based stream `STREAM_MODEL_CHANCE + k`, keyed by the run's seed
/// and the vehicle's id (never by its index or its group), so removing one vehicle
/// changes nobody else's draws.
#[inline]
pub(crate) fn chance_normal(view: &DriverView, k: u32) -> f64 {
    use crate::random::counter_rng::{normal, STREAM_MODEL_CHANCE};
    normal(
        view.key,
        STREAM_MODEL_CHANCE + k,
        view.id.wrapping_sub(1),
        view.step,
    )
}

/// Draw `k` of a model's own chance as a uniform in (0, 1) (as [`chance_normal`]).
#[inline]
pub(crate) fn chance_uniform(view: &DriverView, k: u32) -> f64 {
    use crate::random::counter_rng::{uniform, STREAM_MODEL_CHANCE};
    uniform(
        view.key,
        STREAM_MODEL_CHANCE + k,
        view.id.wrapping_sub(1),
        view.step,
    )
}

/// One step of `dt_s` of an Ornstein-Uhlenbeck process of stationary std `sigma` and
/// correlation time `tau_s`, exactly discretised: `w <- rho w + sigma sqrt(1 - rho^2) z`,
/// `rho = exp(-dt / tau)` (a Wiener process with drift back to 0, as the estimation errors
/// of the HDM and the acceleration noise of the stochastic IDM; for `dt << tau` it is their
/// `w <- rho w + sigma sqrt(2 dt / tau) z`).
#[inline]
pub(crate) fn ou_step(w: f64, sigma: f64, tau_s: f64, dt_s: f64, z: f64) -> f64 {
    let rho = (-dt_s / tau_s).exp();
    rho * w + sigma * (1.0 - rho * rho).sqrt() * z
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
    use crate::random::stream;
    use rand::Rng;
    use std::collections::VecDeque;

    /// Members entering and leaving keep the coefficients `refresh` computes from the
    /// parameters: one set for all, one per driver, none left.
    #[test]
    fn entering_and_leaving_keep_the_coefficients_refresh_gives() {
        for spread in [0.0, 0.1] {
            let nominal = IdmParams::default();
            let mut draws = stream(7, 1);
            let mut factor = move || {
                let z: f64 = draws.random::<f64>() - 0.5;
                1.0 + spread * z
            };
            let mut g = ModelGroup::<Idm>::new(Vec::new(), Vec::new(), 0.1, stream(7, 2));
            g.nominal = Some(nominal);
            let check = |g: &ModelGroup<Idm>, what: &str| {
                let want = Coefs::new(g.params.iter().map(Idm::coef).collect());
                assert_eq!(g.coefs, want, "spread {spread}: {what}");
                assert_eq!(g.span, ModelGroup::<Idm>::span_of(&g.members), "{what}");
            };
            let mut params = Vec::new();
            for k in 0..6 {
                g.insert_vehicle(0, Some(&mut factor));
                check(&g, &format!("entered {k}"));
                assert_eq!(g.members, (0..=k).collect::<Vec<_>>());
                params.insert(0, g.params[0]);
                let bits = |ps: &[IdmParams]| format!("{ps:?}");
                assert_eq!(
                    bits(&g.params),
                    bits(&params),
                    "spread {spread}: entered {k}"
                );
            }
            g.insert_vehicle(3, None);
            check(&g, "another vehicle entered");
            assert_eq!(g.members, [0, 1, 2, 4, 5, 6]);
            // Members, a vehicle outside the group (2), the last member.
            for at in [6, 0, 2, 3, 1, 0, 0] {
                g.remove_vehicle(at);
                check(&g, &format!("left {at}"));
            }
            assert!(g.members.is_empty());
        }
    }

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
        type Coef = ();
        const STATELESS: bool = false;
        const NAME: &'static str = "late-dawdler";
        fn accel(_p: &LateParams, gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64 {
            OvFtl::accel(&OvFtlParams::default(), gap_m, v_mps, v_lead_mps)
        }
        fn coef(_p: &LateParams) {}
        fn accel_kernel(_c: &(), gap_m: f64, v_mps: f64, v_lead_mps: f64) -> f64 {
            Self::accel(&LateParams::default(), gap_m, v_mps, v_lead_mps)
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
        fn limited(p: &LateParams, _v_limit_mps: f64) -> LateParams {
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
                    ids: &[1, 2, 3],
                    step: j as u64,
                    key: [1, 0],
                };
                let mut a = [f64::NAN; 3];
                group.accelerate(&inputs, &mut a);
                a
            })
            .collect()
    }

    const GAPS: [f64; 6] = [10.0, 9.0, 8.0, 7.5, 7.0, 6.0];

    #[test]
    fn stateless_models_step_as_their_kernel() {
        let p = OvFtlParams::default();
        let c = OvFtl::coef(&p);
        for members in [vec![0, 1, 2], vec![0, 2]] {
            let params = vec![p; members.len()];
            let mut g = ModelGroup::<OvFtl>::new(members.clone(), params, 0.1, stream(1, 7));
            let out = run(&mut g, &GAPS);
            for (j, a) in out.iter().enumerate() {
                let vl = [5.5, 6.0, 5.0];
                for (i, ai) in a.iter().enumerate() {
                    if !members.contains(&i) {
                        assert!(ai.is_nan());
                        continue;
                    }
                    let v = 5.0 + 0.5 * i as f64;
                    let want = OvFtl::accel_kernel(&c, GAPS[j] + i as f64, v, vl[i]);
                    assert_eq!(ai.to_bits(), want.to_bits());
                }
            }
        }
    }

    /// Inputs over the ring's range: gaps 0-80 m (some below 0.01 m), speeds 0-35 m/s.
    fn inputs(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut x = 0x2545_f491_4f6c_dd1du64;
        let mut u = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let gap = (0..n)
            .map(|k| if k % 97 == 0 { 0.005 } else { 80.0 * u() * u() })
            .collect();
        let v = (0..n).map(|_| 35.0 * u()).collect();
        let vl = (0..n).map(|_| 35.0 * u()).collect();
        (gap, v, vl)
    }

    /// The worst error of `M`'s vectorised kernel against its formula, in units of
    /// f64::EPSILON times `scale(gap, v, vl)` (the size of the law's terms).
    fn kernel_error<M: CarFollowing>(p: &M::Params, scale: impl Fn(f64, f64, f64) -> f64) -> f64 {
        let n = 20_000;
        let (gap, v, vl) = inputs(n);
        let mut out = vec![0.0; n];
        run_kernel::<M>(&Coefs::Uniform(M::coef(p)), 0, &gap, &v, &vl, &mut out);
        let mut worst = 0.0f64;
        for k in 0..n {
            let want = M::accel(p, gap[k], v[k], vl[k]);
            let e = (out[k] - want).abs() / (f64::EPSILON * scale(gap[k], v[k], vl[k]));
            worst = worst.max(e);
        }
        worst
    }

    /// The documented tolerances of docs/engine.md ("Kernels"): the fast kernels give the
    /// formulas' accelerations to within a few ulp of the terms they add.
    #[test]
    fn kernels_match_the_formulas() {
        let p = OvFtlParams::default();
        let ov = |p: &OvFtlParams, g: f64, v: f64, vl: f64| {
            let s = g.max(0.01);
            p.alpha_per_s * (p.vm_mps + v) + p.beta_m2_per_s * (vl - v).abs() / (s * s)
        };
        let e = kernel_error::<OvFtl>(&p, |g, v, vl| ov(&p, g, v, vl));
        assert!(e <= 8.0, "ov-ftl: {e} ulp");
        let p = OvmParams::default();
        let e = kernel_error::<Ovm>(&p, |_, v, _| p.alpha_per_s * (p.vm_mps + v));
        assert!(e <= 8.0, "ovm: {e} ulp");
        for delta in [4.0, 3.0, 1.5] {
            let p = IdmParams {
                delta,
                ..IdmParams::default()
            };
            let idm = |g: f64, v: f64, vl: f64| {
                let s = g.max(0.01);
                let s_star = p.s0_m
                    + (v * p.t_headway_s
                        + v * (v - vl) / (2.0 * (p.a_max_mps2 * p.b_comf_mps2).sqrt()))
                    .max(0.0);
                p.a_max_mps2 * (1.0 + (v / p.v0_mps).powf(delta) + (s_star / s).powi(2))
            };
            let e = kernel_error::<Idm>(&p, idm);
            assert!(e <= 16.0, "idm delta {delta}: {e} ulp");
        }
        let p = OvFtlDelayedParams::default();
        let e = kernel_error::<OvFtlDelayed>(&p, |g, v, vl| ov(&p.ov_ftl, g, v, vl));
        assert!(e <= 8.0, "ov-ftl-delayed (nominal law): {e} ulp");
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

    /// The models with human randomness draw by vehicle id: vehicle 3's accelerations are
    /// the same whether vehicle 2 is on the road or not (same inputs).
    #[test]
    fn a_drivers_draws_do_not_depend_on_the_others() {
        fn accels<M: CarFollowing>(p: M::Params, ids: &[u32]) -> Vec<f64> {
            let n = ids.len();
            let members: Vec<usize> = (0..n).collect();
            let mut g = ModelGroup::<M>::new(members, vec![p; n], 0.05, stream(1, 7));
            let mut out = Vec::new();
            for k in 0..400u64 {
                let (gap, v, vl) = (vec![12.0; n], vec![6.0; n], vec![6.2; n]);
                let inputs = DriverInputs {
                    t_s: k as f64 * 0.05,
                    dt_s: 0.05,
                    gap_m: &gap,
                    v_mps: &v,
                    v_lead_mps: &vl,
                    ids,
                    step: k,
                    key: crate::random::counter_rng::key_of(5),
                };
                let mut a = vec![f64::NAN; n];
                g.accelerate(&inputs, &mut a);
                out.push(*a.last().unwrap()); // the vehicle with the last id
            }
            out
        }
        fn check<M: CarFollowing>(p: M::Params) {
            let with = accels::<M>(p, &[1, 2, 3]);
            assert_eq!(with, accels::<M>(p, &[1, 3]), "{}", M::NAME);
            assert_ne!(with, accels::<M>(p, &[1, 4]), "{}", M::NAME);
        }
        check::<IdmActionPoints>(IdmActionPointsParams::default());
        check::<Idm2d>(Idm2dParams::default());
        check::<Hdm>(HdmParams::default());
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
        let hdm = HumanModelSpec::from_name("hdm").unwrap();
        let names = hdm.param_names();
        assert!(
            names.contains(&"idm.s0_m".to_string()) && names.contains(&"reaction_s".to_string())
        );
        assert!(!names.contains(&"anticipation".to_string()), "{names:?}");
        let h = hdm.with_params(&[("reaction_s".into(), 0.8)]).unwrap();
        assert_eq!(h.reaction_s(), 0.8);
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
