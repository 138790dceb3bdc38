//! `stopgo study`: a scenario over many seeds in parallel, the intervals as
//! mean ± sd over the seeds; with `--plots`, one figure per metric. `stopgo study
//! platoon-growth`: a built-in study, the speed std along a platoon behind a leader at
//! constant speed, per model (the work in `stopgo_core::study::platoon_growth`); `stopgo
//! study capacity-drop`: the queue discharge rate at a bottleneck against the pre-queue
//! maximum flow (`stopgo_core::study::capacity_drop`).

use super::OutFormat;
use crate::progress;
use anyhow::{anyhow, bail, Result};
use std::path::PathBuf;
use stopgo_core::analysis::metrics::AnalyzeOptions;
use stopgo_core::study::run_study;
use stopgo_core::Scenario;
use stopgo_report::figures::sweep::write_study_figures;
use stopgo_report::seed_stats::STUDY_METRICS;
use stopgo_report::tables;

/// The arguments of this command.
#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    /// A built-in study instead of a scenario.
    #[command(subcommand)]
    built_in: Option<BuiltInStudy>,
    /// Built-in scenario name (e.g. experiment-a) or a TOML file.
    #[arg(required = true)]
    scenario: Option<String>,
    /// Number of seeds.
    #[arg(long, default_value_t = 10)]
    seeds: u64,
    /// The first seed; the study runs first-seed .. first-seed + seeds - 1.
    #[arg(long, default_value_t = 1)]
    first_seed: u64,
    /// Simulated time in s (overrides the scenario's).
    #[arg(long, allow_hyphen_values = true)]
    duration: Option<f64>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    threads: Option<usize>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = OutFormat::Markdown)]
    format: OutFormat,
    /// Also write study-METRIC.png and .svg here (created if missing): each
    /// metric's mean ± sd per interval.
    #[arg(long)]
    plots: Option<PathBuf>,
}

/// The built-in studies.
#[derive(clap::Subcommand)]
enum BuiltInStudy {
    /// The growth of oscillations along a platoon behind a leader at constant speed:
    /// each follower's speed std against its position, per model, over seeds
    /// (docs/models.md, "Oscillation growth along a platoon").
    PlatoonGrowth(super::platoon_growth::Args),
    /// The capacity drop at a bottleneck from a scenario's loop detectors: the queue
    /// discharge rate downstream against the pre-queue maximum flow, per seed
    /// (docs/studies.md, "Capacity drop").
    CapacityDrop(super::capacity_drop::Args),
}

/// Runs this command.
pub fn run(a: Args) -> Result<()> {
    match a.built_in {
        Some(BuiltInStudy::PlatoonGrowth(p)) => return super::platoon_growth::run(p),
        Some(BuiltInStudy::CapacityDrop(c)) => return super::capacity_drop::run(c),
        None => {}
    }
    let scenario = a.scenario.ok_or_else(|| {
        anyhow!("give a scenario (or a built-in study: platoon-growth, capacity-drop)")
    })?;
    if a.seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let (first, n) = (a.first_seed, a.seeds);
    let last = first
        .checked_add(n - 1)
        .ok_or_else(|| anyhow!("--first-seed {first} + --seeds {n} overflows"))?;
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let sc = Scenario::load(&scenario)?.with_overrides(None, a.duration, &scenario)?;
    super::note_threads(
        &stopgo_core::threads::capped(a.threads, usize::try_from(n).unwrap_or(usize::MAX)),
        ("run", "runs"),
    );
    let bar = progress::seeds_bar(n);
    let tick = || {
        if let Some(b) = &bar {
            b.inc(1);
        }
    };
    let result = run_study(
        &sc,
        first..=last,
        a.threads,
        &AnalyzeOptions::default(),
        &tick,
    );
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let r = result?;
    if let Some(dir) = &a.plots {
        write_study_figures(&sc.name, &r, sc.paper_experiment.as_deref(), dir)
            .map_err(|e| anyhow!("--plots: {e}"))?;
        eprintln!(
            "figures: {} (study-METRIC.png and .svg of {})",
            dir.display(),
            STUDY_METRICS.join(", ")
        );
    }
    match a.format {
        OutFormat::Markdown => print!("{}", tables::study_markdown(&r, &sc)),
        OutFormat::Csv => print!("{}", tables::study_csv(&r.intervals)),
        OutFormat::Json => println!(
            "{}",
            tables::study_json(&r.intervals, &r.seeds, &r.onsets, r.collisions)
        ),
    }
    Ok(())
}
