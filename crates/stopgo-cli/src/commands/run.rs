//! `stopgo run`: simulate a scenario and print its summary, its metrics computed
//! while it runs; optionally stream the trajectory to a file, write a report
//! folder, print the interval table and the engine's stage timings.

use crate::progress;
use anyhow::Result;
use std::path::PathBuf;
use stopgo_core::analysis::metrics::AnalyzeOptions;
use stopgo_core::observe::detectors::LoopDetectors;
use stopgo_core::observe::{Observer, TrajectoryRecorder};
use stopgo_core::study::{prepare_run, SimRun};
use stopgo_core::Scenario;
use stopgo_io::{DetectorWriter, TrajectoryWriter};
use stopgo_report::{tables, ReportInput};

/// The arguments of this command.
#[derive(clap::Args)]
pub struct Args {
    /// Built-in scenario name (see `stopgo scenario list`) or a TOML file.
    scenario: String,
    /// Write the trajectory here (.csv or .parquet), row by row as the run goes.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Rate of the written file in Hz: the scenario's output rate divided by a whole
    /// number (the run's last frame is always written).
    #[arg(long, allow_hyphen_values = true, requires = "out")]
    output_hz: Option<f64>,
    /// Write the scenario's loop detectors' rows here (.csv or .parquet), one per detector
    /// and period as each period closes (the scenario needs a `[detectors]` section).
    #[arg(long)]
    detectors: Option<PathBuf>,
    /// Seed of every random stream (overrides the scenario's).
    #[arg(long)]
    seed: Option<u64>,
    /// Simulated time in s (overrides the scenario's).
    #[arg(long, allow_hyphen_values = true)]
    duration: Option<f64>,
    /// Print the interval table (with the paper's numbers for the built-in experiments).
    #[arg(long)]
    report: bool,
    /// Also write a report folder here: tables, figures, viewer, index.html (keeps the
    /// whole trajectory in memory).
    #[arg(long)]
    plots: Option<PathBuf>,
    /// Print the wall time of each engine stage.
    #[arg(long)]
    timings: bool,
    /// Threads that step this one run's vehicles (the result is the same bits for any
    /// count; it pays on large rings of human drivers; models with memory use one).
    #[arg(long, default_value_t = 1, allow_hyphen_values = true)]
    threads: i64,
}

/// Runs this command.
pub fn run(a: Args) -> Result<()> {
    if !(1..=1024).contains(&a.threads) {
        anyhow::bail!(
            "--threads: must be a whole number from 1 to 1024, got {}",
            a.threads
        );
    }
    let sc = Scenario::load(&a.scenario)?.with_overrides(a.seed, a.duration, &a.scenario)?;
    let every = a
        .output_hz
        .map(|hz| sc.decimation(hz, "--output-hz"))
        .transpose()?;
    // Output paths are checked (and the temporary file created) before the run.
    let mut writer = a
        .out
        .as_ref()
        .map(|o| TrajectoryWriter::create(o).map(|w| w.every(every.unwrap_or(1))))
        .transpose()?;
    let mut detectors = match (&sc.detectors, &a.detectors) {
        (None, Some(_)) => anyhow::bail!(
            "--detectors: {} has no [detectors] section (add one with positions_m and period_s: docs/metrics.md, Detectors)",
            a.scenario
        ),
        (None, None) => None,
        (Some(spec), path) => {
            let file = path.as_ref().map(DetectorWriter::create).transpose()?;
            Some(LoopDetectors::new(spec, file)?)
        }
    };
    if let Some(dir) = &a.plots {
        stopgo_core::study::check_in_memory(&sc, "--plots")?;
        stopgo_report::folder::check_report_folder(dir)?;
    }
    let mut recorder = a.plots.as_ref().map(|_| TrajectoryRecorder::new());
    let mut extra: Vec<&mut dyn Observer> = Vec::new();
    if let Some(w) = writer.as_mut() {
        extra.push(w);
    }
    if let Some(r) = recorder.as_mut() {
        extra.push(r);
    }
    if let Some(d) = detectors.as_mut() {
        extra.push(d);
    }
    let opts = AnalyzeOptions::default();
    let threads = stopgo_core::threads::for_vehicles(a.threads as usize, sc.vehicles.count);
    let (one, many) = (
        format!("block of {} vehicles", stopgo_core::engine::pass::BLOCK),
        format!("blocks of {} vehicles", stopgo_core::engine::pass::BLOCK),
    );
    super::note_threads(&threads, (&one, &many));
    let engine = stopgo_core::study::EngineSettings {
        timings: a.timings,
        threads: threads.used,
    };
    let run = progress::simulate_online(&sc, &opts, &mut extra, engine)?;
    drop(extra);
    print!("{}", tables::run_summary(&sc, &run.outcome, &run.summary));
    if !sc.road.is_ring() {
        print!("{}", tables::open_road_summary(&run.outcome.road));
    }
    if sc.road.is_multilane() {
        print!("{}", tables::lane_change_summary(&run.outcome.road));
    }
    if let Some(d) = &detectors {
        print!("{}", tables::detectors_summary(d.totals()));
        if let (Some(o), Some(w)) = (&a.detectors, d.sink().as_ref()) {
            println!(
                "detectors:         {} ({} rows)",
                o.display(),
                w.rows_written()
            );
        }
    }
    if let (Some(o), Some(w)) = (&a.out, &writer) {
        println!(
            "trajectory:        {} ({} rows)",
            o.display(),
            w.rows_written()
        );
    }
    if let (Some(dir), Some(rec)) = (&a.plots, recorder) {
        let sim_run = SimRun {
            trajectory: rec.into_trajectory(),
            outcome: run.outcome.clone(),
        };
        let prepared = prepare_run(&sc, &sim_run, &opts)?;
        let files =
            progress::write_report(dir, &ReportInput::for_run(&sc, &sim_run, &prepared, false))?;
        println!(
            "report:            {} ({} files)",
            dir.join(stopgo_report::folder::INDEX).display(),
            files.len()
        );
    }
    if a.report {
        println!();
        print!("{}", tables::run_report(&sc, &run.analysis));
    }
    if let Some(t) = &run.timings {
        println!();
        print!("{}", tables::timings_markdown(t, sc.vehicles.count));
    }
    Ok(())
}
