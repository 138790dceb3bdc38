//! `stopgo report`: simulate a scenario and write its report folder.

use crate::progress;
use anyhow::Result;
use std::path::PathBuf;
use stopgo_core::analysis::metrics::AnalyzeOptions;
use stopgo_core::study::prepare_run;
use stopgo_core::Scenario;
use stopgo_report::ReportInput;

/// The arguments of this command.
#[derive(clap::Args)]
pub struct Args {
    /// Built-in scenario name (e.g. experiment-a) or a TOML file.
    scenario: String,
    /// The folder to write (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Seed of every random stream (overrides the scenario's).
    #[arg(long)]
    seed: Option<u64>,
    /// Simulated time in s (overrides the scenario's).
    #[arg(long, allow_hyphen_values = true)]
    duration: Option<f64>,
    /// Also write the trajectory (trajectory.parquet, about 20 MB for a paper experiment).
    #[arg(long)]
    trajectory: bool,
    /// Draw the PNGs this many times larger (1 to 6; 2 or 3 for print). SVGs are vector.
    #[arg(long, default_value_t = stopgo_report::figures::DEFAULT_SCALE)]
    scale: u32,
}

/// Runs this command.
pub fn run(a: Args) -> Result<()> {
    stopgo_report::figures::check_scale(a.scale)?;
    let sc = Scenario::load(&a.scenario)?.with_overrides(a.seed, a.duration, &a.scenario)?;
    stopgo_core::study::check_in_memory(&sc, "report")?;
    stopgo_report::folder::check_report_folder(&a.out)?;
    let run = progress::simulate(&sc)?;
    let prepared = prepare_run(&sc, &run, &AnalyzeOptions::default())?;
    let mut input = ReportInput::for_run(&sc, &run, &prepared, a.trajectory);
    input.scale = a.scale;
    let files = progress::write_report(&a.out, &input)?;
    println!(
        "{}: {} files for {} (seed {})",
        a.out.join(stopgo_report::folder::INDEX).display(),
        files.len(),
        sc.name,
        sc.seed
    );
    Ok(())
}
