//! `stopgo control`: the AV controllers outside a simulation: one
//! FollowerStopper command, a law replayed over a recorded series, the
//! low-level controller's step responses.

use anyhow::{anyhow, bail, Result};
use clap::Subcommand;
use std::path::PathBuf;
use stopgo_core::control::laws::replay::{replay_law, replay_law_names};
use stopgo_core::control::laws::FollowerStopperParams;
use stopgo_core::control::low_level::{LowLevelSpec, PlantSpec};
use stopgo_report::tables;

/// The arguments of this command.
#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    action: Action,
}

#[derive(Subcommand)]
enum Action {
    /// Print the commanded velocity (m/s) of FollowerStopper for one input.
    Eval {
        /// Law: follower-stopper.
        law: String,
        /// Gap to the leader in m.
        #[arg(long, allow_hyphen_values = true)]
        gap_m: f64,
        /// Velocity difference v_lead - v_AV in m/s.
        #[arg(long, allow_hyphen_values = true)]
        dv_mps: f64,
        /// Lead vehicle speed in m/s.
        #[arg(long, allow_hyphen_values = true)]
        v_lead_mps: f64,
        /// Desired velocity U in m/s.
        #[arg(long, allow_hyphen_values = true)]
        u_mps: f64,
    },
    /// Run a law over a recorded time series (t_s, gap_m, v_av_mps, v_lead_mps[, u_mps]).
    Replay {
        /// Law: follower-stopper, pi-saturation, trained-human.
        law: String,
        /// Input CSV.
        input: PathBuf,
        /// Output CSV: the input columns plus v_cmd_mps.
        #[arg(long)]
        out: PathBuf,
    },
    /// Print the 1 m/s step-response figures of the low-level controller's two modes.
    StepResponse,
}

/// Runs this command.
pub fn run(a: Args) -> Result<()> {
    match a.action {
        Action::Eval {
            law,
            gap_m,
            dv_mps,
            v_lead_mps,
            u_mps,
        } => {
            if law != "follower-stopper" {
                bail!("control eval: law `{law}` is stateful or unknown; eval takes follower-stopper (use `control replay` for the others)");
            }
            for (n, x) in [
                ("--gap-m", gap_m),
                ("--dv-mps", dv_mps),
                ("--v-lead-mps", v_lead_mps),
                ("--u-mps", u_mps),
            ] {
                if !x.is_finite() {
                    bail!("control eval: {n} must be a finite number");
                }
            }
            // Physically possible inputs only: gaps and speeds are never negative.
            for (n, x, max, unit) in [
                ("--gap-m", gap_m, 1e6, "m"),
                ("--v-lead-mps", v_lead_mps, 100.0, "m/s"),
                ("--u-mps", u_mps, 100.0, "m/s"),
            ] {
                if !(0.0..=max).contains(&x) {
                    bail!("control eval: {n}: must be in [0, {max}] {unit}, got {x}");
                }
            }
            let v_av = v_lead_mps - dv_mps;
            if !(0.0..=100.0).contains(&v_av) {
                bail!("control eval: --dv-mps: the AV's speed v_lead - dv = {v_av} m/s must be in [0, 100] m/s");
            }
            println!(
                "{}",
                FollowerStopperParams::default().command(u_mps, gap_m, dv_mps, v_lead_mps)
            );
        }
        Action::Replay { law, input, out } => {
            let spec = replay_law(&law).ok_or_else(|| {
                anyhow!(
                    "control replay: unknown law `{law}` (known: {})",
                    replay_law_names()
                )
            })?;
            let rows = stopgo_io::replay_csv::replay_csv(&spec, &input, &out)?;
            println!("{}: {rows} rows, law {law}", out.display());
        }
        Action::StepResponse => print!(
            "{}",
            tables::step_response_markdown(LowLevelSpec::default(), PlantSpec::default())
        ),
    }
    Ok(())
}
