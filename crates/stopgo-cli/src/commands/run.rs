//! `stopgo run`: simulate a scenario and print its summary; optionally write
//! the trajectory, a report folder and the interval table.

use crate::progress;
use anyhow::Result;
use std::path::PathBuf;
use stopgo_core::metrics::AnalyzeOptions;
use stopgo_core::study::prepare_run;
use stopgo_core::Scenario;
use stopgo_report::{tables, ReportInput};

#[derive(clap::Args)]
pub struct Args {
    /// Built-in scenario name (see `stopgo scenario list`) or a TOML file.
    scenario: String,
    /// Write the trajectory here (.csv or .parquet).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Seed of every random stream (overrides the scenario's).
    #[arg(long)]
    seed: Option<u64>,
    /// Simulated time in s (overrides the scenario's).
    #[arg(long, allow_hyphen_values = true)]
    duration: Option<f64>,
    /// Print the interval table (with the paper's numbers for the built-in experiments).
    #[arg(long)]
    report: bool,
    /// Also write a report folder here: tables, figures, viewer, index.html.
    #[arg(long)]
    plots: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    let sc = Scenario::load(&a.scenario)?.with_overrides(a.seed, a.duration, &a.scenario)?;
    if let Some(o) = &a.out {
        stopgo_io::format_of(o)?;
    }
    let run = progress::simulate(&sc)?;
    let prepared = prepare_run(&sc, &run, &AnalyzeOptions::default())?;
    print!("{}", tables::run_summary(&sc, &run, &prepared.summary));
    if let Some(o) = &a.out {
        stopgo_io::write_trajectory(&run.trajectory, o)?;
        println!(
            "trajectory:        {} ({} rows)",
            o.display(),
            run.trajectory.len()
        );
    }
    if let Some(dir) = &a.plots {
        let files =
            progress::write_report(dir, &ReportInput::for_run(&sc, &run, &prepared, false))?;
        println!(
            "report:            {} ({} files)",
            dir.join(stopgo_report::folder::INDEX).display(),
            files.len()
        );
    }
    if a.report {
        println!();
        print!("{}", tables::run_report(&sc, &prepared.analysis));
    }
    Ok(())
}
