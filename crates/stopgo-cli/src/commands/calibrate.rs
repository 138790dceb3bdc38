//! `stopgo calibrate`: fits a human-driver model to recorded trajectories (docs/calibration.md).

use anyhow::{anyhow, Result};
use std::path::PathBuf;
use stopgo_calibrate::{calibrate, driver_records, param_values, to_toml, FitSetup};
use stopgo_core::behaviour::car_following::{HumanModelSpec, HUMAN_MODEL_NAMES};
use stopgo_core::Scenario;

/// The arguments of this command.
#[derive(clap::Args)]
pub struct Args {
    /// Trajectory file (.csv or .parquet) in the data set's schema: veh_id, timestamp,
    /// speed, leader_id and the gap to the leader.
    traj: PathBuf,
    /// Human driver model to fit, by its scenario name.
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(HUMAN_MODEL_NAMES.iter().copied()))]
    model: String,
    /// Vehicles to fit: `all` (every human) or ids, e.g. `2,3,5`.
    #[arg(long, default_value = "all")]
    vehicles: String,
    /// Start from this scenario's human model (built-in name or TOML; same model kind).
    #[arg(long)]
    scenario: Option<String>,
    /// A starting value, e.g. `alpha_per_s=0.8` (repeatable).
    #[arg(long = "param", value_name = "NAME=VALUE")]
    params: Vec<String>,
    /// Hold a parameter at its starting value (repeatable), e.g. `v0_mps`.
    #[arg(long = "fix", value_name = "NAME")]
    fixed: Vec<String>,
    /// Fit a parameter that is held by default (IDM's `delta`).
    #[arg(long = "free", value_name = "NAME")]
    freed: Vec<String>,
    /// Write the fitted parameters as a TOML fragment for a scenario.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs this command.
pub fn run(a: Args) -> Result<()> {
    let ids: Option<Vec<u32>> = match a.vehicles.trim() {
        "all" => None,
        list => Some(
            list.split(',')
                .map(|s| {
                    s.trim()
                        .parse::<u32>()
                        .map_err(|_| anyhow!("--vehicles: `{s}` is not a vehicle id (or `all`)"))
                })
                .collect::<Result<_>>()?,
        ),
    };
    let params = a
        .params
        .iter()
        .map(|s| super::parse_param(s))
        .collect::<Result<Vec<_>>>()?;
    let mut start = HumanModelSpec::from_name(&a.model)
        .ok_or_else(|| anyhow!("--model: unknown model `{}`", a.model))?;
    if let Some(name) = &a.scenario {
        let sc = Scenario::load(name)?;
        if sc.human.model.name() != a.model {
            return Err(anyhow!(
                "--scenario: {name} drives humans with {}, not {}",
                sc.human.model.name(),
                a.model
            ));
        }
        start = sc.human.model;
    }
    let start = start
        .with_params(&params)
        .map_err(|e| anyhow!("--param {e}"))?;
    let mut fixed = a.fixed.clone();
    if matches!(start, HumanModelSpec::Idm(_)) && !fixed.iter().any(|n| n == "delta") {
        // IDM's exponent is a convention (4), not a driver trait.
        fixed.push("delta".into());
    }
    if let Some(name) = a.freed.iter().find(|n| a.fixed.contains(n)) {
        return Err(anyhow!("--free {name}: also given to --fix"));
    }
    for name in &a.freed {
        if !start.param_names().contains(name) {
            return Err(anyhow!(
                "--free: `{name}` is not a parameter of {} (it has {})",
                a.model,
                start.param_names().join(", ")
            ));
        }
        fixed.retain(|n| n != name);
    }
    let setup = FitSetup::new(start, fixed)?;
    if setup.free().is_empty() {
        return Err(anyhow!(
            "--fix: every parameter of {} is held, nothing is left to fit",
            a.model
        ));
    }
    if let Some(out) = &a.out {
        let dir = out.parent().filter(|d| !d.as_os_str().is_empty());
        if dir.is_some_and(|d| !d.is_dir()) || out.is_dir() {
            return Err(anyhow!(
                "--out {}: not a file in an existing folder",
                out.display()
            ));
        }
    }
    let tr = stopgo_io::read_trajectory(&a.traj)?;
    let src = a.traj.display().to_string();
    let recs = driver_records(&tr, ids.as_deref(), &src)?;
    let c = calibrate(&setup, &recs)?;
    println!(
        "fitted {} to {} vehicles of {src} (free: {}; fixed: {})",
        a.model,
        recs.len(),
        setup.free().join(", "),
        if setup.fixed.is_empty() {
            "none".to_string()
        } else {
            setup.fixed.join(", ")
        }
    );
    println!("| vehicle | samples | gap rmse (m) | speed rmse (m/s) | cost | parameters |");
    println!("|---|---|---|---|---|---|");
    let names = setup.free();
    let show = |spec: &HumanModelSpec| -> String {
        let v = param_values(spec, &names);
        names
            .iter()
            .zip(v)
            .map(|(n, x)| format!("{n} = {x:.4}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    for f in &c.per_vehicle {
        println!(
            "| {} | {} | {:.4} | {:.4} | {:.5} | {} |",
            f.ids[0],
            f.samples,
            f.error.gap_rmse_m,
            f.error.speed_rmse_mps,
            f.error.cost,
            show(&f.spec)
        );
    }
    println!(
        "| pooled | {} | {:.4} | {:.4} | {:.5} | {} |",
        c.pooled.samples,
        c.pooled.error.gap_rmse_m,
        c.pooled.error.speed_rmse_mps,
        c.pooled.error.cost,
        show(&c.pooled.spec)
    );
    if let Some(out) = &a.out {
        let text = to_toml(&c, &src)?;
        stopgo_io::write_atomically(out, |w| std::io::Write::write_all(w, text.as_bytes()))?;
        println!("wrote {}", out.display());
    }
    Ok(())
}
