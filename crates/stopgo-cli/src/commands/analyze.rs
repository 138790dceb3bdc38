//! `stopgo analyze`: the paper's metrics on a trajectory file, simulated or recorded.

use super::{one_of, read_prepared, OutFormat};
use anyhow::Result;
use std::path::PathBuf;
use stopgo_core::analysis::metrics::{AnalyzeOptions, FuelAveraging, IntervalList};
use stopgo_core::study::TrajectoryContext;
use stopgo_core::vehicle::fuel::FillModel;
use stopgo_report::tables;

/// The arguments of this command.
#[derive(clap::Args)]
pub struct Args {
    /// Trajectory file (.csv or .parquet) in the Arizona data set's schema.
    traj: PathBuf,
    /// Ring circumference in m (default: the file's, else 260).
    #[arg(long)]
    ring_length_m: Option<f64>,
    /// Interval starts, e.g. "Exp. start=0,Waves start=79,Autonomy=126".
    #[arg(long, value_parser = clap::value_parser!(IntervalList))]
    intervals: Option<IntervalList>,
    /// End of the last interval in s (default: end of the data).
    #[arg(long)]
    end_s: Option<f64>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = OutFormat::Markdown)]
    format: OutFormat,
    /// Wave threshold on the instantaneous velocity std, m/s.
    #[arg(long, default_value_t = 2.5)]
    wave_threshold_mps: f64,
    /// Fuel averaging: total fuel over total distance, or the paper's per-sample mean.
    #[arg(long, default_value = "total", value_parser = one_of::<FuelAveraging>(&FuelAveraging::NAMES))]
    fuel_averaging: FuelAveraging,
    /// Model that fills samples without obd_fuel_rate (recorded values are kept).
    #[arg(long, default_value = "vt-micro", value_parser = one_of::<FillModel>(&FillModel::NAMES))]
    fuel_model: FillModel,
}

/// Runs this command.
pub fn run(a: Args) -> Result<()> {
    let opts = AnalyzeOptions {
        fuel: a.fuel_averaging,
        ..super::analysis_options(a.wave_threshold_mps, a.end_s)?
    };
    let ctx = TrajectoryContext {
        ring_length_m: a.ring_length_m,
        intervals: a.intervals.as_ref().map(|l| l.0.as_slice()),
        scenario: None,
        fill: a.fuel_model,
    };
    let (tr, p) = read_prepared(&a.traj, &ctx, &opts, &[])?;
    if a.ring_length_m.is_none() && tr.ring_length_m.is_none() && !tr.open_road {
        // The ring's length sets the throughput and the wave speed: say it was assumed.
        eprintln!(
            "stopgo: note: {} has no ring_length; assuming the paper's {} m ring (--ring-length-m sets it)",
            a.traj.display(),
            stopgo_core::study::DEFAULT_RING_LENGTH_M
        );
    }
    match a.format {
        OutFormat::Markdown => {
            print!(
                "{}",
                tables::analysis_markdown(&a.traj.display().to_string(), &p)
            )
        }
        OutFormat::Csv => print!("{}", tables::interval_csv(&p.analysis)),
        OutFormat::Json => println!("{}", tables::analysis_json(&p.analysis, &p.summary)),
    }
    Ok(())
}
