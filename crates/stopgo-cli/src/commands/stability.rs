//! `stopgo stability`: the linear stability of uniform flow on a ring (docs/models.md).

use anyhow::{anyhow, bail, Result};
use clap::ValueEnum;
use stopgo_core::analysis::stability::{model_stability, RingGeometry};
use stopgo_core::behaviour::car_following::{HumanModelSpec, HUMAN_MODEL_NAMES};
use stopgo_core::Scenario;
use stopgo_report::stability::{stability_json, stability_text};

/// How the result is printed.
#[derive(Clone, Copy, ValueEnum)]
pub enum Format {
    Text,
    Json,
}

/// The arguments of this command.
#[derive(clap::Args)]
pub struct Args {
    /// Human driver model, by its scenario name (default: the scenario's, else ov-ftl).
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(HUMAN_MODEL_NAMES.iter().copied()))]
    model: Option<String>,
    /// A model parameter as the scenario names it, e.g. `alpha_per_s=0.8` or
    /// `ov_ftl.beta_m2_per_s=30` (repeatable).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    params: Vec<String>,
    /// Take the human model (and, unless given, the ring) from this scenario
    /// (built-in name or TOML file).
    #[arg(long)]
    scenario: Option<String>,
    /// Ring circumference in m (default: the scenario's).
    #[arg(long, allow_negative_numbers = true)]
    ring_length_m: Option<f64>,
    /// Number of vehicles (default: the scenario's).
    #[arg(long)]
    vehicles: Option<usize>,
    /// Vehicle length in m (default: the scenario's mean, else 4.5).
    #[arg(long, allow_negative_numbers = true)]
    vehicle_length_m: Option<f64>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    format: Format,
}

/// Runs this command.
pub fn run(a: Args) -> Result<()> {
    let params = a
        .params
        .iter()
        .map(|s| super::parse_param(s))
        .collect::<Result<Vec<_>>>()?;
    let sc = a.scenario.as_deref().map(Scenario::load).transpose()?;
    let base = match (&a.model, &sc) {
        (Some(name), Some(sc)) if sc.human.model.name() == name => sc.human.model,
        (Some(name), _) => HumanModelSpec::from_name(name)
            .ok_or_else(|| anyhow!("--model: unknown model `{name}`"))?,
        (None, Some(sc)) => sc.human.model,
        (None, None) => HumanModelSpec::default(),
    };
    let spec = base
        .with_params(&params)
        .map_err(|e| anyhow!("--param {e}"))?;
    let ring_length_m = match (a.ring_length_m, &sc) {
        (Some(l), _) => l,
        (None, Some(sc)) => sc.road.length_m(),
        (None, None) => bail!("--ring-length-m: required without --scenario"),
    };
    let vehicles = match (a.vehicles, &sc) {
        (Some(n), _) => n,
        (None, Some(sc)) => sc.vehicles.count,
        (None, None) => bail!("--vehicles: required without --scenario"),
    };
    let vehicle_length_m = match (a.vehicle_length_m, &sc) {
        (Some(l), _) => l,
        (None, Some(sc)) => {
            let l = sc.lengths_m();
            l.iter().sum::<f64>() / l.len().max(1) as f64
        }
        (None, None) => 4.5,
    };
    for (flag, x) in [
        ("--ring-length-m", ring_length_m),
        ("--vehicle-length-m", vehicle_length_m),
    ] {
        if !(x.is_finite() && x > 0.0) {
            bail!("{flag}: must be a positive number of m, got {x}");
        }
    }
    let ring = RingGeometry {
        ring_length_m,
        vehicles,
        vehicle_length_m,
    };
    if let (Some(sc), Some(name)) = (&sc, &a.scenario) {
        let mut left_out = Vec::new();
        if !sc.human.groups.is_empty() {
            left_out.push("its [[human.groups]]");
        }
        if sc.human.heterogeneity > 0.0 {
            left_out.push("its heterogeneity");
        }
        if !left_out.is_empty() {
            eprintln!(
                "note: --scenario {name}: {} left out; stability is for identical drivers of [human.model]",
                left_out.join(" and ")
            );
        }
    }
    let r = model_stability(&spec, ring).map_err(|e| {
        let from = a
            .scenario
            .as_deref()
            .map(|n| format!(" (from --scenario {n})"))
            .unwrap_or_default();
        let ring = stopgo_core::error::show_number(ring_length_m);
        anyhow!("the ring of {ring} m with {vehicles} vehicles{from}: {e}")
    })?;
    match a.format {
        Format::Text => print!("{}", stability_text(&r)),
        Format::Json => println!("{}", stability_json(&r)),
    }
    Ok(())
}
