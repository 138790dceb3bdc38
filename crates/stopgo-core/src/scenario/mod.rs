//! Scenarios: everything that defines a run, as a TOML file.
//!
//! A run is a pure function of (scenario, seed). Built-in scenarios are TOML
//! files compiled into the library (`crates/stopgo-core/scenarios/`).

pub mod detectors;
pub mod inflow;
pub mod leader;
pub mod multilane;
pub mod platoon;
pub mod slowdowns;
pub mod zones;

use crate::behaviour::car_following::HumanModelSpec;
use crate::behaviour::lane_change::LaneChangeSpec;
use crate::behaviour::noise::NoiseSpec;
use crate::control::laws::{trained_human::MPS_PER_MPH, ControllerSpec};
use crate::control::low_level::{LowLevelSpec, PlantSpec};
use crate::control::sensing::SensingSpec;
use crate::error::{Result, StopgoError};
use crate::network::Road;
use crate::vehicle::fleet::PAPER_FLEET;
use crate::vehicle::fuel::FuelSpec;
use serde::{Deserialize, Serialize};

/// Vehicle length when none is given, m.
pub const DEFAULT_LENGTH_M: f64 = 4.5;

/// Default reaction time of the AV's safe-speed layer (`av.safe_reaction_s`), s.
pub const DEFAULT_SAFE_REACTION_S: f64 = 0.5;
/// Default standstill gap of the AV's safe-speed layer (`av.safe_gap_m`), m.
pub const DEFAULT_SAFE_GAP_M: f64 = 0.2;

/// Most steps a run may take (a step so small the run would never end is refused).
pub const MAX_STEPS: f64 = 1e9;
/// Most vehicle-steps a run may take: about a day of one core at 1 ns each.
pub const MAX_VEHICLE_STEPS: f64 = 1e14;
/// Most output frames a run may hand out (the online metrics keep a few numbers per
/// frame: 5e7 frames is under 2 GB, 19 days at 30 Hz).
pub const MAX_FRAMES: f64 = 5e7;

/// Where the braking threshold tau comes from (appendix: the waves interval).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TauFrom {
    /// The interval labelled as waves; without one, the detected onset to the next start;
    /// without an onset, the whole record (the default).
    #[default]
    WavesOrOnset,
    /// The interval labelled as waves; without one, the whole record (never the onset). A
    /// run that states this up front lets the online metrics bound tau from the start and
    /// keep few braking peaks (docs/metrics.md).
    WavesOrWholeRecord,
}

/// What the engine does when two vehicles collide.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CollisionPolicy {
    /// End the run with an error (the default).
    #[default]
    Stop,
    /// Record it, put the follower just behind its leader, and go on.
    Continue,
}

/// Where the vehicles start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum StartKind {
    /// Equal front-to-front spacing, at rest (the paper's start).
    #[default]
    UniformRest,
    /// Equal gaps, each vehicle at the model's equilibrium speed for that gap.
    UniformEquilibrium,
    /// `positions_m` and `speeds_mps` as given.
    Explicit,
    /// Behind a recorded leader (`[leader]`): every vehicle at the series' first speed,
    /// at its driver's equilibrium gap for that speed (at least 2 m), from the road's start.
    Platoon,
}

/// Which fleet provides the vehicles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fleet {
    /// The paper's fleet, vehicles 1..count (appendix table).
    Paper,
}

/// The vehicles on the road.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehiclesSpec {
    /// Number of vehicles.
    pub count: usize,
    /// Take lengths (and makes) from a fleet; otherwise `lengths_m` or `length_m`.
    pub fleet: Option<Fleet>,
    /// One length for every vehicle, in m (default 4.5 m when no fleet and no `lengths_m`).
    pub length_m: Option<f64>,
    /// A length per vehicle, in m.
    pub lengths_m: Option<Vec<f64>>,
    /// Start configuration.
    pub start: StartKind,
    /// Explicit front-bumper positions in m, increasing (with `start = "explicit"`).
    pub positions_m: Option<Vec<f64>>,
    /// Explicit speeds in m/s (with `start = "explicit"`).
    pub speeds_mps: Option<Vec<f64>>,
    /// Moves vehicle 1 forward by this many metres after placing (a perturbation).
    pub perturbation_m: f64,
    /// Explicit lanes, one per vehicle (with `start = "explicit"` on several lanes; 0 the
    /// rightmost).
    pub lanes: Option<Vec<u32>>,
}

impl Default for VehiclesSpec {
    fn default() -> Self {
        Self {
            count: 22,
            fleet: None,
            length_m: None,
            lengths_m: None,
            start: StartKind::UniformRest,
            positions_m: None,
            speeds_mps: None,
            perturbation_m: 0.0,
            lanes: None,
        }
    }
}

/// The human drivers.
///
/// Every vehicle follows `model`, except the members of `groups`, each of which
/// has a model (and, optionally, a heterogeneity) of its own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct HumanSpec {
    /// Car-following model and nominal parameters.
    pub model: HumanModelSpec,
    /// Relative spread of each driver's parameters around the nominal
    /// (factor 1 + spread N(0,1), truncated at 2 standard deviations).
    pub heterogeneity: f64,
    /// Lower bound on human acceleration in m/s^2 (braking limit), if any.
    pub min_accel_mps2: Option<f64>,
    /// Upper bound on human acceleration in m/s^2, if any.
    pub max_accel_mps2: Option<f64>,
    /// Groups of vehicles driven by other models (`[[human.groups]]`), disjoint.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub groups: Vec<HumanGroupSpec>,
}

/// Vehicles driven by a model of their own (`[[human.groups]]` with `[human.groups.model]`).
///
/// Exactly one of `ids` or `every` selects the members.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HumanGroupSpec {
    /// An explicit list of vehicle ids.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ids: Option<Vec<u32>>,
    /// Every k-th vehicle: ids `first`, `first + k`, ... .
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub every: Option<u32>,
    /// The first id with `every` (default: `every` itself, so the last of each k).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first: Option<u32>,
    /// Heterogeneity of this group (default: `human.heterogeneity`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub heterogeneity: Option<f64>,
    /// The group's model and nominal parameters.
    pub model: HumanModelSpec,
    /// The group's lane-changing model on several lanes (default: the scenario's
    /// `[lane_change]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lane_change: Option<LaneChangeSpec>,
}

/// Ids `first`, `first + k`, ... up to `n` (`first` defaults to `k`).
fn every_kth(k: u32, first: Option<u32>, n: u32) -> Vec<u32> {
    let first = first.unwrap_or(k).max(1);
    (first..=n).step_by(k.max(1) as usize).collect()
}

impl HumanGroupSpec {
    /// The member ids (increasing, without repeats) among vehicles 1..=`n`.
    pub fn member_ids(&self, n: u32) -> Vec<u32> {
        let mut ids = match (self.every, &self.ids) {
            (Some(k), _) => every_kth(k, self.first, n),
            (None, Some(list)) => list.clone(),
            (None, None) => Vec::new(),
        };
        ids.sort_unstable();
        ids.dedup();
        ids
    }
}

/// One model group of the human drivers ([`HumanSpec::memberships`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ModelMembers<'a> {
    /// 0 for the vehicles driven by `human.model`, k + 1 for `human.groups[k]`.
    pub number: usize,
    /// The model and its nominal parameters.
    pub model: &'a HumanModelSpec,
    /// The relative spread of the drivers' parameters.
    pub heterogeneity: f64,
    /// Vehicle indices (0-based, increasing).
    pub members: Vec<usize>,
}

/// A checked part of a scenario: the offending field's full path and what is wrong.
type FieldError = (String, String);

/// Checks a model's parameters, the field under `at` (`human.model`, ...).
fn validate_model(at: &str, model: &HumanModelSpec) -> std::result::Result<(), FieldError> {
    model.validate().map_err(|(f, m)| {
        (
            format!("{at}.{f}"),
            format!(
                "{m} (model {}, known models: {})",
                model.name(),
                HumanModelSpec::names_joined()
            ),
        )
    })
}

/// Checks a heterogeneity, the field `at`.
fn validate_heterogeneity(at: &str, h: f64) -> std::result::Result<(), FieldError> {
    if h.is_finite() && (0.0..0.5).contains(&h) {
        Ok(())
    } else {
        Err((at.to_string(), format!("must be in [0, 0.5), got {h}")))
    }
}

impl HumanSpec {
    /// Checks every value for `n` vehicles; the error names the field (`human.groups[1].ids`).
    pub fn validate(&self, n: usize) -> std::result::Result<(), FieldError> {
        validate_heterogeneity("human.heterogeneity", self.heterogeneity)?;
        validate_model("human.model", &self.model)?;
        if let Some(x) = self.min_accel_mps2 {
            if !(x.is_finite() && x < 0.0) {
                return Err((
                    "human.min_accel_mps2".into(),
                    format!("must be negative, got {x}"),
                ));
            }
        }
        if let Some(x) = self.max_accel_mps2 {
            if !(x.is_finite() && x > 0.0) {
                return Err((
                    "human.max_accel_mps2".into(),
                    format!("must be a positive number, got {x}"),
                ));
            }
        }
        let mut owner: Vec<Option<usize>> = vec![None; n];
        for (k, g) in self.groups.iter().enumerate() {
            let f = |name: &str| format!("human.groups[{k}].{name}");
            let selector =
                match (&g.ids, g.every) {
                    (Some(_), None) => "ids",
                    (None, Some(_)) => "every",
                    _ => return Err((
                        f("ids"),
                        "give exactly one of ids or every (a list of vehicle ids, or every k-th)"
                            .into(),
                    )),
                };
            if let Some(k) = g.every {
                if k == 0 || k as usize > n {
                    return Err((f("every"), format!("must be in 1..={n}, got {k}")));
                }
            }
            if let Some(first) = g.first {
                if g.every.is_none() {
                    return Err((f("first"), "only goes with every".into()));
                }
                if first == 0 || first as usize > n {
                    return Err((f("first"), format!("no vehicle {first} (ids are 1..{n})")));
                }
            }
            if let Some(list) = &g.ids {
                if list.is_empty() {
                    return Err((f("ids"), "must not be empty".into()));
                }
                if let Some(bad) = list.iter().find(|id| !(1..=n as u32).contains(id)) {
                    return Err((f("ids"), format!("no vehicle {bad} (ids are 1..{n})")));
                }
            }
            for id in g.member_ids(n as u32) {
                let slot = &mut owner[id as usize - 1];
                if let Some(other) = *slot {
                    return Err((
                        f(selector),
                        format!("vehicle {id} is also in human.groups[{other}]: groups must not overlap"),
                    ));
                }
                *slot = Some(k);
            }
            if let Some(h) = g.heterogeneity {
                validate_heterogeneity(&f("heterogeneity"), h)?;
            }
            validate_model(&f("model"), &g.model)?;
        }
        Ok(())
    }

    /// The model groups of `n` vehicles: first the vehicles in no `[[human.groups]]`,
    /// driven by `model` (left out when there are none), then each listed group.
    /// Their members are disjoint and cover `0..n`.
    pub fn memberships(&self, n: usize) -> Vec<ModelMembers<'_>> {
        let listed: Vec<Vec<usize>> = self
            .groups
            .iter()
            .map(|g| {
                g.member_ids(n as u32)
                    .into_iter()
                    .map(|id| id as usize - 1)
                    .filter(|&i| i < n)
                    .collect()
            })
            .collect();
        let mut taken = vec![false; n];
        for &i in listed.iter().flatten() {
            taken[i] = true;
        }
        let rest: Vec<usize> = (0..n).filter(|&i| !taken[i]).collect();
        let mut out = Vec::with_capacity(self.groups.len() + 1);
        if !rest.is_empty() {
            out.push(ModelMembers {
                number: 0,
                model: &self.model,
                heterogeneity: self.heterogeneity,
                members: rest,
            });
        }
        for (k, (g, members)) in self.groups.iter().zip(listed).enumerate() {
            out.push(ModelMembers {
                number: k + 1,
                model: &g.model,
                heterogeneity: g.heterogeneity.unwrap_or(self.heterogeneity),
                members,
            });
        }
        out
    }

    /// The driver groups of `n` vehicles stepping by `dt_s`: one per model group
    /// ([`HumanSpec::memberships`]), each driver's parameters perturbed by its group's
    /// heterogeneity. Group number j draws its heterogeneity from stream
    /// [`crate::random::HETEROGENEITY`] `+ j` and its model's chance from stream
    /// [`crate::random::MODEL_CHANCE`] `+ j` of `seed`, so a
    /// scenario with one model draws as before groups existed.
    /// AVs drive as humans while no controller is active, so they are members too.
    pub fn build_groups(
        &self,
        n: usize,
        seed: u64,
        dt_s: f64,
    ) -> Result<Vec<Box<dyn crate::behaviour::car_following::DriverGroup>>> {
        use rand::Rng;
        self.validate(n)
            .map_err(|(field, message)| StopgoError::ScenarioInvalid {
                source_name: "human drivers".into(),
                field,
                message,
            })?;
        let groups = self
            .memberships(n)
            .into_iter()
            .map(|g| {
                let (j, spread) = (g.number as u64, g.heterogeneity);
                let mut het_rng = crate::random::stream(seed, crate::random::HETEROGENEITY + j);
                let mut factor = move || {
                    if spread == 0.0 {
                        1.0
                    } else {
                        let z: f64 = het_rng.sample(rand_distr::StandardNormal);
                        1.0 + spread * z.clamp(-2.0, 2.0)
                    }
                };
                let rng = crate::random::stream(seed, crate::random::MODEL_CHANCE + j);
                g.model.build_group(g.members, &mut factor, dt_s, rng)
            })
            .collect();
        Ok(groups)
    }
}

/// How the AVs of a group are spread over the road.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Placement {
    /// As evenly spaced in driving order as the count allows.
    #[default]
    Even,
    /// Drawn at random without repetition (seeded from the scenario's seed).
    Random,
}

/// A named set of vehicles that events can address together (many AVs without listing each).
///
/// Exactly one of `every`, `share` or `ids` selects the members.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleGroupSpec {
    /// Name used by events (`group = "avs"`).
    pub name: String,
    /// Every k-th vehicle: ids `first`, `first + k`, ... .
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub every: Option<u32>,
    /// The first id with `every` (default: `every` itself, so the last of each k).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub first: Option<u32>,
    /// A share of all vehicles in (0, 1], rounded to the nearest count (at least one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub share: Option<f64>,
    /// How a `share` is spread.
    #[serde(default)]
    pub placement: Placement,
    /// An explicit list of ids.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ids: Option<Vec<u32>>,
}

/// The automated vehicles' hardware: sensing, low-level control, plant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AvSpec {
    /// Gap sensor.
    pub sensing: SensingSpec,
    /// Two-mode PID.
    pub lowlevel: LowLevelSpec,
    /// Vehicle plant.
    pub plant: PlantSpec,
    /// Ideal actuation: the speed follows the command with a 0.5 s first-order
    /// lag within the plant's limits (for tests and quick studies).
    pub ideal_actuation: bool,
    /// Automatic emergency braking below the velocity law: full brake while the
    /// time to collision (sensed gap over closing speed) is under this many
    /// seconds, with the vehicle's plant or with ideal actuation. 0 disables it.
    pub aeb_ttc_s: f64,
    /// Safe-speed layer under every law: the commanded velocity is capped at the
    /// highest speed from which the AV, reacting after this many seconds and then
    /// braking at its plant's full brake, stops at least `safe_gap_m` behind a leader
    /// that brakes as hard from its present speed (Gipps 1981). 0 disables it.
    pub safe_reaction_s: f64,
    /// The gap the safe-speed layer keeps when both have stopped, m.
    pub safe_gap_m: f64,
    /// The AVs' lane-changing model on several lanes (default "never": they keep their lane).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lane_change: Option<LaneChangeSpec>,
}

impl Default for AvSpec {
    fn default() -> Self {
        Self {
            sensing: SensingSpec::default(),
            lowlevel: LowLevelSpec::default(),
            plant: PlantSpec::default(),
            ideal_actuation: false,
            aeb_ttc_s: 1.5,
            safe_reaction_s: DEFAULT_SAFE_REACTION_S,
            safe_gap_m: DEFAULT_SAFE_GAP_M,
            lane_change: None,
        }
    }
}

/// Where a controller's desired speed U comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum USource {
    /// A fixed set point, changed by later events.
    Fixed,
    /// An external observer: the mean speed of all vehicles over the AV's previous lap.
    Observer,
}

/// One entry of the timeline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventSpec {
    /// When, in s.
    pub t_s: f64,
    /// Which vehicle (its id: fleet number, or 1..n); or give `group`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<u32>,
    /// Which group of vehicles (a `[[groups]]` name); or give `vehicle`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub group: Option<String>,
    /// Switch the vehicle to this controller.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<ControllerSpec>,
    /// Return the vehicle to human driving.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub human: bool,
    /// Set point U in m/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub u_mps: Option<f64>,
    /// Set point U in mph (as told to a human driver).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub u_mph: Option<f64>,
    /// Take U from a source instead of a fixed value.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub u_source: Option<USource>,
    /// Label of the interval this event starts, for reports.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<String>,
}

impl EventSpec {
    /// The set point of this event in m/s, if it sets one.
    pub fn set_point_mps(&self) -> Option<f64> {
        self.u_mps.or(self.u_mph.map(|m| m * MPS_PER_MPH))
    }
}

/// A labelled interval start, as in the paper's tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntervalSpec {
    /// Label, e.g. "Waves start".
    pub label: String,
    /// Start time in s.
    pub start_s: f64,
}

/// A complete scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// What it is.
    #[serde(default)]
    pub description: String,
    /// Seed of every random stream.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Simulated time in s.
    pub duration_s: f64,
    /// Integration step in s.
    #[serde(default = "default_step")]
    pub step_s: f64,
    /// Trajectory output rate in Hz (independent of the step).
    #[serde(default = "default_output_hz")]
    pub output_hz: f64,
    /// What a collision does.
    #[serde(default)]
    pub on_collision: CollisionPolicy,
    /// Where the braking threshold tau comes from when no interval is labelled as waves
    /// (`waves-or-onset`, the paper's rule, or `waves-or-whole-record`).
    #[serde(default)]
    pub braking_tau_from: TauFrom,
    /// The paper experiment this reproduces ("A", "B", "C"), for reports.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paper_experiment: Option<String>,
    /// Road.
    #[serde(default)]
    pub road: Road,
    /// Vehicles.
    #[serde(default)]
    pub vehicles: VehiclesSpec,
    /// Human drivers.
    #[serde(default)]
    pub human: HumanSpec,
    /// Human driver noise.
    #[serde(default)]
    pub noise: NoiseSpec,
    /// AV hardware.
    #[serde(default)]
    pub av: AvSpec,
    /// Fuel model that fills `obd_fuel_rate`.
    #[serde(default)]
    pub fuel: FuelSpec,
    /// Named vehicle groups that events can address (`group = NAME`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub groups: Vec<VehicleGroupSpec>,
    /// Labelled intervals for reports (default: derived from the events).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub intervals: Vec<IntervalSpec>,
    /// Timeline.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<EventSpec>,
    /// Vehicles arriving at an open road's start (`[inflow]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inflow: Option<inflow::InflowSpec>,
    /// Loop detectors along the road (`[detectors]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detectors: Option<detectors::DetectorsSpec>,
    /// An open road's first vehicle replays a recorded speed series (`[leader]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub leader: Option<leader::LeaderSpec>,
    /// Speed-limit zones along the road (`[[zones]]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub zones: Vec<zones::ZoneSpec>,
    /// The road as a chain of named lanes, each with its end (`[[lanes]]`; none: one lane).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lanes: Vec<crate::network::lanes::LaneSpec>,
    /// Moving bottlenecks: vehicles that drive slowly for a while (`[[slowdowns]]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub slowdowns: Vec<slowdowns::SlowdownSpec>,
    /// The human drivers' lane-changing model on several lanes (`[lane_change]`; default
    /// MOBIL with its defaults).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lane_change: Option<LaneChangeSpec>,
    /// Lanes that end (`[[lane_drops]]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lane_drops: Vec<multilane::LaneDropSpec>,
    /// On-ramps: acceleration lanes fed by demands of their own (`[[on_ramps]]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub on_ramps: Vec<multilane::OnRampSpec>,
    /// Off-ramps: a share of the arrivals leaves at each (`[[off_ramps]]`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub off_ramps: Vec<multilane::OffRampSpec>,
}

fn default_seed() -> u64 {
    1
}
fn default_step() -> f64 {
    0.05
}
fn default_output_hz() -> f64 {
    30.0
}

/// A built-in scenario: name, one-line description, TOML text.
pub struct BuiltIn {
    /// Name.
    pub name: &'static str,
    /// TOML text.
    pub toml: &'static str,
}

/// The built-in scenarios.
pub const BUILT_INS: &[BuiltIn] = &[
    BuiltIn {
        name: "ring-human-21",
        toml: include_str!("../../scenarios/ring-human-21.toml"),
    },
    BuiltIn {
        name: "ring-human-22",
        toml: include_str!("../../scenarios/ring-human-22.toml"),
    },
    BuiltIn {
        name: "sugiyama",
        toml: include_str!("../../scenarios/sugiyama.toml"),
    },
    BuiltIn {
        name: "experiment-a",
        toml: include_str!("../../scenarios/experiment-a.toml"),
    },
    BuiltIn {
        name: "experiment-b",
        toml: include_str!("../../scenarios/experiment-b.toml"),
    },
    BuiltIn {
        name: "experiment-c",
        toml: include_str!("../../scenarios/experiment-c.toml"),
    },
    BuiltIn {
        name: "ring-large",
        toml: include_str!("../../scenarios/ring-large.toml"),
    },
    BuiltIn {
        name: "open-road",
        toml: include_str!("../../scenarios/open-road.toml"),
    },
    BuiltIn {
        name: "open-road-large",
        toml: include_str!("../../scenarios/open-road-large.toml"),
    },
    BuiltIn {
        name: "work-zone",
        toml: include_str!("../../scenarios/work-zone.toml"),
    },
    BuiltIn {
        name: "moving-bottleneck",
        toml: include_str!("../../scenarios/moving-bottleneck.toml"),
    },
    BuiltIn {
        name: "platoon-replay",
        toml: include_str!("../../scenarios/platoon-replay.toml"),
    },
    BuiltIn {
        name: "ring-2lane",
        toml: include_str!("../../scenarios/ring-2lane.toml"),
    },
    BuiltIn {
        name: "ring-3lane",
        toml: include_str!("../../scenarios/ring-3lane.toml"),
    },
    BuiltIn {
        name: "lane-drop",
        toml: include_str!("../../scenarios/lane-drop.toml"),
    },
    BuiltIn {
        name: "on-ramp",
        toml: include_str!("../../scenarios/on-ramp.toml"),
    },
    BuiltIn {
        name: "i24-like",
        toml: include_str!("../../scenarios/i24-like.toml"),
    },
    BuiltIn {
        name: "flow-merge",
        toml: include_str!("../../scenarios/flow-merge.toml"),
    },
    BuiltIn {
        name: "flow-bottleneck",
        toml: include_str!("../../scenarios/flow-bottleneck.toml"),
    },
];

/// The longest time the AV sensor's sample window may span, s (see `av.sensing`).
pub const MAX_SENSOR_SPAN_S: f64 = 2.0;

impl Scenario {
    /// A built-in scenario by name.
    pub fn built_in(name: &str) -> Result<Scenario> {
        let b = BUILT_INS
            .iter()
            .find(|b| b.name == name)
            .ok_or_else(|| StopgoError::Unknown {
                what: "scenario",
                name: name.to_string(),
                known: BUILT_INS
                    .iter()
                    .map(|b| b.name)
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        Scenario::from_toml_str(b.toml, b.name)
    }

    /// Parses and validates a scenario; `source_name` names it in errors.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Scenario> {
        Scenario::from_toml_str_in(text, source_name, None)
    }

    /// [`Scenario::from_toml_str`] of a file in folder `dir`: paths the file names
    /// (`leader.series_path`) are relative to it.
    pub fn from_toml_str_in(
        text: &str,
        source_name: &str,
        dir: Option<&std::path::Path>,
    ) -> Result<Scenario> {
        let de = toml::Deserializer::parse(text)
            .map_err(|e| parse_error(text, source_name, &e, None))?;
        let mut sc: Scenario = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            parse_error(text, source_name, e.inner(), Some(path))
        })?;
        if let (Some(l), Some(dir)) = (sc.leader.as_mut(), dir) {
            l.resolve_path(dir);
        }
        sc.validate(source_name)?;
        sc.validate_timeline_ends(source_name)?;
        Ok(sc)
    }

    /// Checks that a scenario file's events and intervals start before its end (a
    /// shorter `--duration` given later cuts the timeline on purpose, so this is
    /// checked for the file only).
    pub fn validate_timeline_ends(&self, source: &str) -> Result<()> {
        let late = |field: String, t: f64| StopgoError::ScenarioInvalid {
            source_name: source.to_string(),
            field,
            message: format!(
                "{t} s is not before the end of the run (duration_s = {} s): it would never happen",
                self.duration_s
            ),
        };
        let starts = [
            (
                "events",
                "t_s",
                self.events.iter().map(|e| e.t_s).collect::<Vec<_>>(),
            ),
            (
                "slowdowns",
                "start_s",
                self.slowdowns.iter().map(|s| s.start_s).collect(),
            ),
            (
                "intervals",
                "start_s",
                self.intervals.iter().map(|iv| iv.start_s).collect(),
            ),
        ];
        for (section, field, times) in starts {
            if let Some((k, &t)) = times
                .iter()
                .enumerate()
                .find(|(_, &t)| t >= self.duration_s)
            {
                return Err(late(format!("{section}[{k}].{field}"), t));
            }
        }
        Ok(())
    }

    /// Removes the events, intervals and slowdowns that start at or after `duration_s` (a
    /// run shortened by an override never reaches them), so the scenario passes
    /// [`Scenario::validate_timeline_ends`] as a file; returns how many were removed.
    pub fn cut_timeline_at_end(&mut self) -> usize {
        let (n_events, n_intervals) = (self.events.len(), self.intervals.len());
        let end = self.duration_s;
        self.events.retain(|e| e.t_s < end);
        self.intervals.retain(|iv| iv.start_s < end);
        let n_slowdowns = self.slowdowns.len();
        self.slowdowns.retain(|sd| sd.start_s < end);
        n_events - self.events.len() + n_intervals - self.intervals.len() + n_slowdowns
            - self.slowdowns.len()
    }

    /// The scenario as TOML, every parameter written out.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# cannot serialise: {e}\n"))
    }

    /// Vehicle lengths in driving order.
    pub fn lengths_m(&self) -> Vec<f64> {
        let v = &self.vehicles;
        if let Some(l) = &v.lengths_m {
            return l.clone();
        }
        match v.fleet {
            Some(Fleet::Paper) => PAPER_FLEET
                .iter()
                .take(v.count)
                .map(|f| f.length_m)
                .collect(),
            None => vec![v.length_m.unwrap_or(DEFAULT_LENGTH_M); v.count],
        }
    }

    /// Vehicle ids in driving order (fleet numbers, or 1..n).
    pub fn vehicle_ids(&self) -> Vec<u32> {
        (1..=self.vehicles.count as u32).collect()
    }

    /// The ids of vehicles that some event puts under a controller.
    pub fn av_ids(&self) -> Vec<u32> {
        let mut ids: Vec<u32> = self
            .events
            .iter()
            .filter(|e| e.controller.is_some())
            .flat_map(|e| self.event_vehicles(e))
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    /// The members of group `name` (ids, increasing); empty for an unknown name.
    pub fn group_members(&self, name: &str) -> Vec<u32> {
        let n = self.vehicles.count as u32;
        let Some(g) = self.groups.iter().find(|g| g.name == name) else {
            return Vec::new();
        };
        let mut ids: Vec<u32> = if let Some(k) = g.every {
            every_kth(k, g.first, n)
        } else if let Some(share) = g.share {
            if n == 0 {
                return Vec::new();
            }
            let m = ((share * n as f64).round() as u32).clamp(1, n);
            match g.placement {
                // The j-th of m sits at the end of the j-th of m equal runs of vehicles.
                Placement::Even => (1..=m)
                    .map(|j| ((j as u64 * n as u64) / m as u64) as u32)
                    .collect(),
                Placement::Random => {
                    // One stream per group, so two random groups draw independently.
                    let k = self.groups.iter().position(|x| x.name == name).unwrap_or(0);
                    let mut rng =
                        crate::random::stream(self.seed, crate::random::GROUP_PLACEMENT + k as u64);
                    rand::seq::index::sample(&mut rng, n as usize, m as usize)
                        .into_iter()
                        .map(|i| i as u32 + 1)
                        .collect()
                }
            }
        } else {
            g.ids.clone().unwrap_or_default()
        };
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    /// The ids an event addresses: its vehicle, or its group's members.
    pub fn event_vehicles(&self, e: &EventSpec) -> Vec<u32> {
        self.target_vehicles(e.vehicle, e.group.as_deref())
    }

    /// The ids a slowdown holds back: its vehicle, or its group's members.
    pub fn slowdown_vehicles(&self, sd: &slowdowns::SlowdownSpec) -> Vec<u32> {
        self.target_vehicles(sd.vehicle, sd.group.as_deref())
    }

    /// The ids of a `vehicle` or `group` target (events, slowdowns).
    fn target_vehicles(&self, vehicle: Option<u32>, group: Option<&str>) -> Vec<u32> {
        match (vehicle, group) {
            (Some(v), _) => vec![v],
            (None, Some(g)) => self.group_members(g),
            (None, None) => Vec::new(),
        }
    }

    /// Checks a `vehicle` or `group` target (events, slowdowns): exactly one of them, the
    /// vehicle an id of the road's vehicles (or, with `arrivals`, any id from 1: a vehicle
    /// yet to arrive), the group a `[[groups]]` name. `Err((field, message))`.
    fn validate_target(
        &self,
        vehicle: Option<u32>,
        group: Option<&str>,
        arrivals: bool,
    ) -> std::result::Result<(), (&'static str, String)> {
        let n = self.vehicles.count;
        match (vehicle, group) {
            (Some(_), Some(_)) => Err(("group", "give vehicle or group, not both".into())),
            (None, None) => Err((
                "vehicle",
                "missing: give vehicle (an id) or group (a [[groups]] name)".into(),
            )),
            (Some(0), None) if arrivals => Err(("vehicle", "no vehicle 0 (ids start at 1)".into())),
            (Some(id), None) if !arrivals && !(1..=n as u32).contains(&id) => {
                Err(("vehicle", format!("no vehicle {id} (ids are 1..{n})")))
            }
            (None, Some(g)) if !self.groups.iter().any(|x| x.name == g) => {
                let known: Vec<&str> = self.groups.iter().map(|x| x.name.as_str()).collect();
                Err((
                    "group",
                    if known.is_empty() {
                        format!("no group `{g}`: the scenario defines no [[groups]]")
                    } else {
                        format!("no group `{g}` (groups: {})", known.join(", "))
                    },
                ))
            }
            _ => Ok(()),
        }
    }

    /// The longest own-speed history any of the scenario's laws reads on activation, s.
    pub fn speed_history_s(&self) -> f64 {
        self.events
            .iter()
            .filter_map(|e| e.controller.as_ref())
            .chain(self.inflow.iter().filter_map(|f| f.av_controller.as_ref()))
            .map(|c| c.history_s())
            .fold(0.0, f64::max)
    }

    /// How many of the run's output frames make one frame at `hz` (for a thinned file):
    /// `hz` must be the output rate divided by a whole number. The error names `flag`.
    pub fn decimation(&self, hz: f64, flag: &str) -> Result<u64> {
        let bad = |m: String| StopgoError::Invalid(format!("{flag}: {m}"));
        if !(hz.is_finite() && hz > 0.0) {
            return Err(bad(format!("must be a positive number, got {hz}")));
        }
        let k = self.output_hz / hz;
        let whole = k.round();
        if whole < 1.0 || (k - whole).abs() > 1e-9 * k {
            return Err(bad(format!(
                "{hz} Hz is not the scenario's output rate ({} Hz) divided by a whole number",
                self.output_hz
            )));
        }
        Ok(whole as u64)
    }

    /// The same ring at the same density with `n` vehicles (the road scaled to fit).
    pub fn set_vehicles_at_density(&mut self, n: usize) {
        let density = self.vehicles.count as f64 / self.road.length_m();
        self.vehicles.count = n;
        self.road = crate::network::Road::ring(n as f64 / density).with_lanes(self.road.lanes());
    }

    /// Number of output frames of the whole run (both ends included).
    pub fn total_frames(&self) -> u64 {
        let duration_s = self.total_steps() as f64 * self.step_s;
        (duration_s * self.output_hz + 1e-9).floor() as u64 + 1
    }

    /// Number of steps of the whole run.
    pub fn total_steps(&self) -> u64 {
        (self.duration_s / self.step_s).round().max(1.0) as u64
    }

    /// Labelled interval starts: the scenario's own, else one per labelled event.
    pub fn interval_starts(&self) -> Vec<IntervalSpec> {
        if !self.intervals.is_empty() {
            return self.intervals.clone();
        }
        self.events
            .iter()
            .filter_map(|e| {
                e.label.as_ref().map(|l| IntervalSpec {
                    label: l.clone(),
                    start_s: e.t_s,
                })
            })
            .collect()
    }

    /// Checks every value; the error names the field.
    pub fn validate(&self, source: &str) -> Result<()> {
        let err = |field: &str, message: String| StopgoError::ScenarioInvalid {
            source_name: source.to_string(),
            field: field.to_string(),
            message,
        };
        let pos = |field: &str, x: f64| -> Result<()> {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                Err(err(field, format!("must be a positive number, got {x}")))
            }
        };
        pos("duration_s", self.duration_s)?;
        pos("step_s", self.step_s)?;
        pos("output_hz", self.output_hz)?;
        if self.step_s > 1.0 {
            return Err(err(
                "step_s",
                format!("{} s is too coarse (at most 1 s)", self.step_s),
            ));
        }
        // Requests that could never finish are refused before anything runs.
        let steps = self.duration_s / self.step_s;
        if steps > MAX_STEPS {
            return Err(err(
                "duration_s",
                format!(
                    "{} s at step_s = {} s is {steps:.3e} steps (at most {MAX_STEPS:.0e}): shorten the run or lengthen the step",
                    self.duration_s, self.step_s
                ),
            ));
        }
        let vehicle_steps = steps * self.vehicles.count as f64;
        if vehicle_steps > MAX_VEHICLE_STEPS {
            return Err(err(
                "step_s",
                format!(
                    "{vehicle_steps:.3e} vehicle-steps ({} vehicles, {steps:.3e} steps) would take days (at most {MAX_VEHICLE_STEPS:.0e})",
                    self.vehicles.count
                ),
            ));
        }
        let frames = self.duration_s * self.output_hz;
        if frames > MAX_FRAMES {
            return Err(err(
                "output_hz",
                format!(
                    "{} Hz over {} s is {frames:.3e} output frames (at most {MAX_FRAMES:.0e}): lower output_hz or duration_s",
                    self.output_hz, self.duration_s
                ),
            ));
        }
        let ring = self.road.length_m();
        pos("road.length_m", ring)?;
        multilane::validate(self).map_err(|(f, m)| err(&f, m))?;
        let single_lane = !self.road.is_multilane();
        let v = &self.vehicles;
        match (self.road, &self.inflow) {
            (Road::Ring { .. }, Some(_)) => return Err(err(
                "inflow",
                "vehicles arrive only on an open road (road.kind = \"open\"); a ring has no start"
                    .into(),
            )),
            (Road::Ring { .. }, None) if v.count < 2 => {
                return Err(err(
                    "vehicles.count",
                    format!("needs at least 2 vehicles, got {}", v.count),
                ))
            }
            (Road::Open { .. }, None) if v.count < 2 => {
                return Err(err(
                    "vehicles.count",
                    format!(
                        "an open road without an [inflow] needs at least 2 vehicles, got {}",
                        v.count
                    ),
                ))
            }
            _ => {}
        }
        if v.start == StartKind::Platoon && self.leader.is_none() {
            return Err(err(
                "vehicles.start",
                "start = \"platoon\" places the vehicles behind a recorded leader: give [leader]"
                    .into(),
            ));
        }
        if v.count == 0 {
            if let Some(k) = self.groups.iter().position(|g| g.share.is_some()) {
                return Err(err(
                    &format!("groups[{k}].share"),
                    "a share of the vehicles on the road at the start: there are none (vehicles.count = 0); arriving AVs come from inflow.av_share".into(),
                ));
            }
        }
        // The recorded leader's first speed (its series read once, here).
        let mut leader_v0_mps = None;
        if let Some(l) = &self.leader {
            if matches!(self.noise, NoiseSpec::VelocityKick { .. }) {
                return Err(err(
                    "noise.kind",
                    "velocity-kick noise would move the recorded leader off its series: use ou-accel or white-accel with [leader]".into(),
                ));
            }
            if self.road.is_ring() {
                return Err(err(
                    "leader",
                    "a recorded leader leads an open road (road.kind = \"open\"); a ring has no first vehicle".into(),
                ));
            }
            if v.count < 1 {
                return Err(err(
                    "vehicles.count",
                    "a recorded leader needs a vehicle on the road at the start to drive it".into(),
                ));
            }
            let series = l.validate(self.duration_s).map_err(|(f, m)| err(&f, m))?;
            leader_v0_mps = Some(series.speed_at(l.start_s));
            let leader_id = v.count as u32;
            if self.av_ids().contains(&leader_id) {
                return Err(err(
                    "leader",
                    format!("vehicle {leader_id}, the first on the road, replays the record: no event may automate it"),
                ));
            }
        }
        crate::network::lanes::validate(&self.lanes, self.road.length_m(), self.road.is_ring())
            .map_err(|(f, m)| err(&f, m))?;
        zones::validate(&self.zones, self.road.length_m(), self.road.is_ring())
            .map_err(|(f, m)| err(&f, m))?;
        for (k, sd) in self.slowdowns.iter().enumerate() {
            let f = |name: &str| format!("slowdowns[{k}].{name}");
            sd.validate().map_err(|(n, m)| err(&f(&n), m))?;
            // On an open road with an inflow, later ids are vehicles yet to arrive.
            self.validate_target(sd.vehicle, sd.group.as_deref(), self.inflow.is_some())
                .map_err(|(n, m)| err(&f(n), m))?;
            if self.leader.is_some() && self.slowdown_vehicles(sd).contains(&(v.count as u32)) {
                return Err(err(
                    &f("vehicle"),
                    format!("vehicle {}, the first on the road, replays the record: it cannot be slowed", v.count),
                ));
            }
        }
        if !self.zones.is_empty() || !self.slowdowns.is_empty() {
            let models = std::iter::once(&self.human.model)
                .chain(self.human.groups.iter().map(|g| &g.model));
            if let Some(m) = models.into_iter().find(|m| !m.stateless()) {
                let what = if self.zones.is_empty() {
                    "slowdowns"
                } else {
                    "zones"
                };
                return Err(err(
                    what,
                    format!("speed-limit zones and slowdowns need drivers without memory: {} has memory or chance (a reaction time, action points, a wandering time gap; use ov-ftl, idm or ovm)", m.name()),
                ));
            }
        }
        if let Some(d) = &self.detectors {
            d.validate(self.road.length_m(), self.road.is_ring(), self.step_s)
                .map_err(|(field, m)| err(&field, m))?;
        }
        if let Some(f) = &self.inflow {
            f.validate().map_err(|(field, m)| err(&field, m))?;
            if let Some(c) = &f.av_controller {
                c.validate()
                    .map_err(|(f, m)| err(&format!("inflow.av_controller.{f}"), m))?;
            }
        }
        if !self.road.is_ring() {
            if let Some(k) = self
                .events
                .iter()
                .position(|e| e.u_source == Some(USource::Observer))
            {
                return Err(err(
                    &format!("events[{k}].u_source"),
                    "the observer's U is the mean speed over the AV's lap: it needs a ring".into(),
                ));
            }
        }
        if v.fleet == Some(Fleet::Paper) && v.lengths_m.is_none() && v.count > PAPER_FLEET.len() {
            return Err(err(
                "vehicles.count",
                format!(
                    "the paper fleet has {} vehicles, asked for {}",
                    PAPER_FLEET.len(),
                    v.count
                ),
            ));
        }
        let given = [
            v.fleet.is_some(),
            v.length_m.is_some(),
            v.lengths_m.is_some(),
        ]
        .iter()
        .filter(|g| **g)
        .count();
        if given > 1 {
            return Err(err(
                "vehicles",
                "give one of fleet, length_m or lengths_m".into(),
            ));
        }
        if let Some(l) = v.length_m {
            pos("vehicles.length_m", l)?;
        }
        if let Some(l) = &v.lengths_m {
            if l.len() != v.count {
                return Err(err(
                    "vehicles.lengths_m",
                    format!("has {} entries for {} vehicles", l.len(), v.count),
                ));
            }
            for (i, x) in l.iter().enumerate() {
                pos(&format!("vehicles.lengths_m[{i}]"), *x)?;
            }
        }
        let lengths = self.lengths_m();
        let total: f64 = lengths.iter().sum();
        if total >= ring * self.road.lanes() as f64 {
            return Err(err(
                "road.length_m",
                format!(
                    "{} of {} m is too short for {} vehicles of total length {total:.2} m",
                    if self.road.is_ring() { "ring" } else { "road" },
                    crate::error::show_number(ring),
                    v.count
                ),
            ));
        }
        if !v.perturbation_m.is_finite() {
            return Err(err("vehicles.perturbation_m", "must be finite".into()));
        }
        if let (StartKind::Platoon, Some(v0)) = (v.start, leader_v0_mps) {
            // The platoon starts on the road: its front inside the road's end.
            let groups = self.human.build_groups(v.count, self.seed, self.step_s)?;
            if let Some(&front) = platoon::positions_m(&groups, &lengths, v0).last() {
                if front >= ring {
                    return Err(err(
                        "road.length_m",
                        format!(
                            "{} m is too short for the platoon of {} at its start spacing (the equilibrium gaps at the leader's first {} m/s, at least {} m): it needs more than {} m",
                            crate::error::show_number(ring),
                            v.count,
                            crate::error::show_number(v0),
                            crate::error::show_number(platoon::MIN_GAP_M),
                            crate::error::show_number(front)
                        ),
                    ));
                }
            }
        }
        match v.start {
            // Several lanes: checked lane by lane (`multilane::validate`).
            _ if !single_lane => {}
            StartKind::Explicit => {
                let p = v.positions_m.as_ref().ok_or_else(|| {
                    err(
                        "vehicles.positions_m",
                        "required with start = \"explicit\"".into(),
                    )
                })?;
                let s = v.speeds_mps.as_ref().ok_or_else(|| {
                    err(
                        "vehicles.speeds_mps",
                        "required with start = \"explicit\"".into(),
                    )
                })?;
                if p.len() != v.count {
                    return Err(err(
                        "vehicles.positions_m",
                        format!("has {} entries for {} vehicles", p.len(), v.count),
                    ));
                }
                if s.len() != v.count {
                    return Err(err(
                        "vehicles.speeds_mps",
                        format!("has {} entries for {} vehicles", s.len(), v.count),
                    ));
                }
                for (i, x) in s.iter().enumerate() {
                    if !(x.is_finite() && *x >= 0.0) {
                        return Err(err(
                            &format!("vehicles.speeds_mps[{i}]"),
                            format!("must be >= 0, got {x}"),
                        ));
                    }
                }
                for i in 0..v.count {
                    let on_road = (0.0..ring).contains(&p[i]);
                    if !self.road.is_ring() && !on_road {
                        return Err(err(
                            &format!("vehicles.positions_m[{i}]"),
                            format!(
                                "{} m is off the road (0 to {} m)",
                                crate::error::show_number(p[i]),
                                crate::error::show_number(ring)
                            ),
                        ));
                    }
                    let next = if i + 1 < v.count {
                        p[i + 1]
                    } else if self.road.is_ring() {
                        p[0] + ring
                    } else {
                        // An open road's first vehicle has no leader.
                        f64::INFINITY
                    };
                    let gap = next - p[i] - lengths[(i + 1) % v.count];
                    if !(p[i].is_finite() && gap > 0.0) {
                        return Err(err(
                            &format!("vehicles.positions_m[{i}]"),
                            format!("vehicle {} overlaps its leader (gap {gap:.3} m); positions must increase with room for each car", i + 1),
                        ));
                    }
                }
            }
            _ => {
                if v.positions_m.is_some() || v.speeds_mps.is_some() {
                    return Err(err(
                        "vehicles.start",
                        "positions_m / speeds_mps need start = \"explicit\"".into(),
                    ));
                }
                let min_gap = lengths
                    .iter()
                    .enumerate()
                    .map(|(i, _)| ring / v.count as f64 - lengths[(i + 1) % v.count])
                    .fold(f64::INFINITY, f64::min);
                if v.start == StartKind::UniformRest && min_gap <= 0.0 {
                    return Err(err(
                        "road.length_m",
                        format!(
                            "uniform spacing leaves no room between vehicles (gap {min_gap:.2} m)"
                        ),
                    ));
                }
            }
        }
        if v.perturbation_m != 0.0 && v.count < 2 {
            return Err(err(
                "vehicles.perturbation_m",
                "moves vehicle 1 against its neighbours: needs at least 2 vehicles".into(),
            ));
        }
        if v.perturbation_m != 0.0 {
            // Vehicle 1 moves by the perturbation: it must keep room ahead and behind.
            let n = v.count;
            let (ahead, behind) = match v.start {
                StartKind::UniformRest => {
                    let spacing = ring / n as f64;
                    (spacing - lengths[1], spacing - lengths[0])
                }
                StartKind::UniformEquilibrium => {
                    let g = (ring - total) / n as f64;
                    (g, g)
                }
                StartKind::Explicit => {
                    let p = v.positions_m.as_deref().unwrap_or_default();
                    (
                        p[1] - p[0] - lengths[1],
                        p[0] + ring - p[n - 1] - lengths[0],
                    )
                }
                // Behind a leader at its equilibrium gap: the gap is known only when the
                // run is built; the perturbation must leave it.
                StartKind::Platoon => {
                    return Err(err(
                        "vehicles.perturbation_m",
                        "is not used with start = \"platoon\" (give 0)".into(),
                    ))
                }
            };
            let d = v.perturbation_m;
            if d >= ahead || -d >= behind {
                return Err(err(
                    "vehicles.perturbation_m",
                    format!(
                        "{d} m moves vehicle 1 into a neighbour: must be in ({:.3}, {ahead:.3}) m",
                        -behind
                    ),
                ));
            }
        }
        self.human.validate(v.count).map_err(|(f, m)| err(&f, m))?;
        self.noise
            .validate()
            .map_err(|(f, m)| err(&format!("noise.{f}"), m))?;
        self.av
            .sensing
            .validate()
            .map_err(|(f, m)| err(&format!("av.sensing.{f}"), m))?;
        // The sensor keeps round(window_s * rate_hz) samples and takes at most one a step:
        // at coarse steps its least-squares window reaches far back (at 0.5 s steps the
        // default's 9 samples span 4 s, and FollowerStopper on it collided).
        let has_avs = !self.av_ids().is_empty()
            || self.inflow.as_ref().is_some_and(|f| f.av_share > 0.0)
            || self
                .on_ramps
                .iter()
                .any(|r| r.av_share.is_some_and(|a| a > 0.0));
        let sn = &self.av.sensing;
        if has_avs && !sn.ideal {
            let samples = ((sn.window_s * sn.rate_hz).round() as usize).max(2);
            let span_s = (samples - 1) as f64 * (1.0 / sn.rate_hz).max(self.step_s);
            if span_s > MAX_SENSOR_SPAN_S {
                return Err(err(
                    "av.sensing.window_s",
                    format!(
                        "the AV sensor's {samples} samples (window_s x rate_hz, at most one a step) span {span_s:.2} s at step_s = {} s (at most {MAX_SENSOR_SPAN_S} s): shorten window_s, lower rate_hz, shorten the step, or set ideal = true",
                        self.step_s
                    ),
                ));
            }
        }
        self.av
            .lowlevel
            .validate()
            .map_err(|(f, m)| err(&format!("av.lowlevel.{f}"), m))?;
        self.av
            .plant
            .validate()
            .map_err(|(f, m)| err(&format!("av.plant.{f}"), m))?;
        self.fuel
            .validate()
            .map_err(|(f, m)| err(&format!("fuel.{f}"), m))?;
        for (field, x, unit) in [
            ("av.aeb_ttc_s", self.av.aeb_ttc_s, "s"),
            ("av.safe_reaction_s", self.av.safe_reaction_s, "s"),
            ("av.safe_gap_m", self.av.safe_gap_m, "m"),
        ] {
            if !(x.is_finite() && (0.0..=60.0).contains(&x)) {
                return Err(err(
                    field,
                    format!("must be in [0, 60] {unit} (0 turns it off), got {x}"),
                ));
            }
        }
        for (k, g) in self.groups.iter().enumerate() {
            let f = |name: &str| format!("groups[{k}].{name}");
            if g.name.trim().is_empty() {
                return Err(err(&f("name"), "must not be empty".into()));
            }
            if self.groups[..k].iter().any(|o| o.name == g.name) {
                return Err(err(&f("name"), format!("`{}` is defined twice", g.name)));
            }
            let chosen = [g.every.is_some(), g.share.is_some(), g.ids.is_some()]
                .iter()
                .filter(|c| **c)
                .count();
            if chosen != 1 {
                return Err(err(
                    &f("every"),
                    "give exactly one of every, share or ids".into(),
                ));
            }
            if let Some(k) = g.every {
                if k == 0 || k as usize > v.count {
                    return Err(err(
                        &f("every"),
                        format!("must be in 1..={}, got {k}", v.count),
                    ));
                }
            }
            if let Some(first) = g.first {
                if g.every.is_none() {
                    return Err(err(&f("first"), "only goes with every".into()));
                }
                if first == 0 || first as usize > v.count {
                    return Err(err(
                        &f("first"),
                        format!("no vehicle {first} (ids are 1..{})", v.count),
                    ));
                }
            }
            if g.placement != Placement::Even && g.share.is_none() {
                return Err(err(&f("placement"), "only goes with share".into()));
            }
            if let Some(sh) = g.share {
                if !(sh.is_finite() && sh > 0.0 && sh <= 1.0) {
                    return Err(err(&f("share"), format!("must be in (0, 1], got {sh}")));
                }
            }
            if let Some(list) = &g.ids {
                if list.is_empty() {
                    return Err(err(&f("ids"), "must not be empty".into()));
                }
                if let Some(bad) = list.iter().find(|id| !(1..=v.count as u32).contains(id)) {
                    return Err(err(
                        &f("ids"),
                        format!("no vehicle {bad} (ids are 1..{})", v.count),
                    ));
                }
            }
        }
        if let Some(p) = &self.paper_experiment {
            if !["A", "B", "C"].contains(&p.as_str()) {
                return Err(err(
                    "paper_experiment",
                    format!("unknown experiment `{p}` (the paper's are A, B, C)"),
                ));
            }
        }
        let mut last_t = f64::NEG_INFINITY;
        for (k, e) in self.events.iter().enumerate() {
            let f = |name: &str| format!("events[{k}].{name}");
            if !(e.t_s.is_finite() && e.t_s >= 0.0) {
                return Err(err(&f("t_s"), format!("must be >= 0, got {}", e.t_s)));
            }

            if e.t_s < last_t {
                return Err(err(
                    &f("t_s"),
                    format!(
                        "events must be in time order ({} s after {} s)",
                        e.t_s, last_t
                    ),
                ));
            }
            last_t = e.t_s;
            self.validate_target(e.vehicle, e.group.as_deref(), false)
                .map_err(|(n, m)| err(&f(n), m))?;
            if let Some(c) = &e.controller {
                c.validate().map_err(|(p, m)| {
                    err(
                        &f(&format!("controller.{p}")),
                        format!(
                            "{m} (controller {}, known: {})",
                            c.name(),
                            ControllerSpec::names_joined()
                        ),
                    )
                })?;
            }
            if e.human && e.controller.is_some() {
                return Err(err(
                    &f("human"),
                    "an event either switches to a controller or back to human, not both".into(),
                ));
            }
            if e.u_mps.is_some() && e.u_mph.is_some() {
                return Err(err(&f("u_mph"), "give u_mps or u_mph, not both".into()));
            }
            if let Some(u) = e.set_point_mps() {
                if !(u.is_finite() && u >= 0.0) {
                    return Err(err(&f("u_mps"), format!("must be >= 0, got {u}")));
                }
            }
            if e.controller.is_none()
                && !e.human
                && e.set_point_mps().is_none()
                && e.u_source.is_none()
                && e.label.is_none()
            {
                return Err(err(&f("controller"), "the event does nothing: give controller, human, u_mps, u_mph, u_source or label".into()));
            }
            // A set point, U source or return to human driving acts on AVs only.
            if e.controller.is_none()
                && (e.human || e.set_point_mps().is_some() || e.u_source.is_some())
            {
                let avs = self.av_ids();
                if let Some(id) = self
                    .event_vehicles(e)
                    .into_iter()
                    .find(|id| avs.binary_search(id).is_err())
                {
                    let field = if e.vehicle.is_some() {
                        "vehicle"
                    } else {
                        "group"
                    };
                    return Err(err(
                        &f(field),
                        format!("vehicle {id} is never put under a controller, so this event would do nothing to it (give it a `controller` event)"),
                    ));
                }
            }
        }
        let mut last_start = f64::NEG_INFINITY;
        for (k, iv) in self.intervals.iter().enumerate() {
            if !(iv.start_s.is_finite() && iv.start_s >= 0.0) {
                return Err(err(
                    &format!("intervals[{k}].start_s"),
                    format!("must be >= 0, got {}", iv.start_s),
                ));
            }
            if iv.start_s <= last_start {
                return Err(err(
                    &format!("intervals[{k}].start_s"),
                    format!(
                        "intervals must start in increasing order ({} s after {last_start} s)",
                        iv.start_s
                    ),
                ));
            }
            if iv.label.trim().is_empty() {
                return Err(err(
                    &format!("intervals[{k}].label"),
                    "must not be empty".into(),
                ));
            }
            last_start = iv.start_s;
        }
        Ok(())
    }
}

fn parse_error(text: &str, source: &str, e: &toml::de::Error, path: Option<String>) -> StopgoError {
    let position = e
        .span()
        .map(|s| {
            let before = &text[..s.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.len() - before.rfind('\n').map(|i| i + 1).unwrap_or(0) + 1;
            format!(" (line {line}, column {col})")
        })
        .unwrap_or_default();
    let message = e.message().trim().replace('\n', " ");
    let field = match path {
        Some(p) if p != "." && !p.is_empty() => format!("field `{p}`: "),
        _ => String::new(),
    };
    StopgoError::ScenarioParse {
        source_name: source.to_string(),
        message: format!("{field}{message}{position}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_built_in_parses_and_round_trips() {
        for b in BUILT_INS {
            let s = Scenario::built_in(b.name).unwrap();
            let again = Scenario::from_toml_str(&s.to_toml(), "again").unwrap();
            assert_eq!(s, again, "{}", b.name);
        }
    }

    #[test]
    fn errors_name_the_field() {
        let e = Scenario::from_toml_str(
            "name = \"x\"\nduration_s = 10\n[vehicles]\ncount = 3\nbogus = 1\n",
            "f.toml",
        )
        .unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("f.toml") && m.contains("bogus") && m.contains("line 5"),
            "{m}"
        );
        let e = Scenario::from_toml_str("name = \"x\"\nduration_s = -1\n", "f.toml").unwrap_err();
        assert!(e.to_string().contains("duration_s"), "{e}");
        let e = Scenario::from_toml_str(
            "name = \"x\"\nduration_s = 1\n[road]\nkind = \"ring\"\nlength_m = 50\n",
            "f.toml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("too short"), "{e}");
        let e = Scenario::from_toml_str(
            "name = \"x\"\nduration_s = 1\n[human.model]\nkind = \"krauss\"\n",
            "f.toml",
        )
        .unwrap_err();
        assert!(e.to_string().contains("krauss"), "{e}");
    }
}

impl Scenario {
    /// A built-in scenario by name, or a TOML file by path. A name that is
    /// neither a built-in nor an existing file, and does not end in `.toml`,
    /// is reported as an unknown scenario.
    pub fn load(name_or_path: &str) -> Result<Scenario> {
        if BUILT_INS.iter().any(|b| b.name == name_or_path) {
            return Scenario::built_in(name_or_path);
        }
        let p = std::path::Path::new(name_or_path);
        if p.is_dir() {
            return Err(StopgoError::Invalid(format!(
                "{name_or_path}: is a folder, not a scenario file"
            )));
        }
        if p.extension().is_some_and(|e| e == "toml") || p.exists() {
            let text = std::fs::read_to_string(p)
                .map_err(|e| StopgoError::Invalid(format!("{name_or_path}: cannot read: {e}")))?;
            return Scenario::from_toml_str_in(&text, name_or_path, p.parent());
        }
        Scenario::built_in(name_or_path)
    }

    /// The scenario with its seed and duration replaced where given, validated
    /// again; `source_name` names it in errors.
    pub fn with_overrides(
        mut self,
        seed: Option<u64>,
        duration_s: Option<f64>,
        source_name: &str,
    ) -> Result<Scenario> {
        if let Some(s) = seed {
            self.seed = s;
        }
        if let Some(d) = duration_s {
            self.duration_s = d;
        }
        self.validate(source_name).map_err(|e| match e {
            // The duration came from the caller (the CLI's `--duration`): say so.
            StopgoError::ScenarioInvalid {
                source_name,
                field,
                message,
            } if duration_s.is_some() && matches!(field.as_str(), "duration_s" | "output_hz") => {
                StopgoError::ScenarioInvalid {
                    source_name,
                    field,
                    message: format!("{message} (duration_s given by --duration)"),
                }
            }
            e => e,
        })?;
        Ok(self)
    }
}

#[cfg(test)]
mod load_tests {
    use super::*;

    #[test]
    fn load_takes_a_built_in_or_a_file() {
        assert_eq!(
            Scenario::load("sugiyama").unwrap(),
            Scenario::built_in("sugiyama").unwrap()
        );
        let d = tempfile::tempdir().unwrap();
        let mut sc = Scenario::built_in("ring-human-21").unwrap();
        sc.name = "from-file".into();
        let f = d.path().join("mine.toml");
        std::fs::write(&f, sc.to_toml()).unwrap();
        assert_eq!(Scenario::load(f.to_str().unwrap()).unwrap(), sc);
        // An existing file is read whatever its extension.
        let g = d.path().join("mine.scenario");
        std::fs::write(&g, sc.to_toml()).unwrap();
        assert_eq!(
            Scenario::load(g.to_str().unwrap()).unwrap().name,
            "from-file"
        );
    }

    #[test]
    fn load_errors_name_the_file_or_the_known_scenarios() {
        let d = tempfile::tempdir().unwrap();
        let missing = d.path().join("missing.toml");
        let m = missing.to_str().unwrap();
        let e = Scenario::load(m).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{m}: cannot read: ")), "{e}");
        let e = Scenario::load("no-such-scenario").unwrap_err();
        assert!(matches!(e, StopgoError::Unknown { .. }), "{e}");
        assert!(e.to_string().contains("experiment-a"), "{e}");
        let bad = d.path().join("bad.toml");
        std::fs::write(
            &bad,
            "name = \"x\"\nduration_s = 10\n[vehicles]\nbogus = 1\n",
        )
        .unwrap();
        let e = Scenario::load(bad.to_str().unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.toml") && e.contains("bogus"), "{e}");
    }

    #[test]
    fn overrides_replace_seed_and_duration_and_are_validated() {
        let sc = Scenario::load("ring-human-22").unwrap();
        let o = sc.clone().with_overrides(Some(9), Some(30.0), "x").unwrap();
        assert_eq!((o.seed, o.duration_s), (9, 30.0));
        assert_eq!(sc.clone().with_overrides(None, None, "x").unwrap(), sc);
        let e = sc.with_overrides(None, Some(-5.0), "x.toml").unwrap_err();
        assert!(e.to_string().contains("x.toml") && e.to_string().contains("duration_s"));
    }
}
