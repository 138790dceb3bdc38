//! Runs and analyses of scenarios: the building blocks of the CLI's `run`,
//! `report` and of parallel seed studies.

use crate::error::Result;
use crate::metrics::{
    analyze, instantaneous_stats, scenario_interval_starts, wave_onset, Analysis, AnalyzeOptions,
    IntervalStart,
};
use crate::panel::Panel;
use crate::{RunOutcome, Scenario, Sim, Trajectory};

/// A finished simulated run.
#[derive(Debug, Clone)]
pub struct SimRun {
    /// Its trajectory.
    pub trajectory: Trajectory,
    /// Its outcome.
    pub outcome: RunOutcome,
}

/// Runs a scenario to the end, recording the trajectory.
pub fn simulate(sc: &Scenario, progress: &mut dyn FnMut(f64)) -> Result<SimRun> {
    let mut sim = Sim::new(sc)?;
    let mut tr = Trajectory::new(
        &format!("{}-seed{}", sc.name, sc.seed),
        Some(sc.road.length_m()),
    );
    let outcome = sim.run(Some(&mut tr), progress)?;
    Ok(SimRun {
        trajectory: tr,
        outcome,
    })
}

/// The interval starts of a scenario's run: its own intervals, else derived
/// from its labelled events and the detected wave onset. Intervals that
/// start after the data end (a run shortened with `--duration`) are left out.
pub fn run_interval_starts(
    sc: &Scenario,
    panel: &Panel,
    opts: &AnalyzeOptions,
) -> Vec<IntervalStart> {
    let t_end = panel.times_s.last().copied().unwrap_or(0.0);
    let mut starts = all_run_interval_starts(sc, panel, opts);
    let first = starts.first().cloned();
    starts.retain(|s| s.start_s < t_end);
    if starts.is_empty() {
        starts.extend(first);
    }
    starts
}

fn all_run_interval_starts(
    sc: &Scenario,
    panel: &Panel,
    opts: &AnalyzeOptions,
) -> Vec<IntervalStart> {
    if !sc.intervals.is_empty() {
        return sc
            .intervals
            .iter()
            .map(|i| IntervalStart {
                label: i.label.clone(),
                start_s: i.start_s,
            })
            .collect();
    }
    let (_, std) = instantaneous_stats(panel);
    let onset = wave_onset(&panel.times_s, &std, opts.wave_threshold_mps);
    let labelled: Vec<(String, f64)> = sc
        .interval_starts()
        .into_iter()
        .map(|i| (i.label, i.start_s))
        .collect();
    scenario_interval_starts(&labelled, onset)
}

/// Analyses a run of `sc` over the scenario's intervals.
pub fn analyze_run(sc: &Scenario, tr: &Trajectory, opts: &AnalyzeOptions) -> Result<Analysis> {
    let panel = Panel::from_trajectory(tr, &sc.name, Some(sc.road.length_m()))?;
    let starts = run_interval_starts(sc, &panel, opts);
    analyze(&panel, &starts, opts)
}

/// A trajectory made ready for metrics, tables and figures.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The aligned panel (fuel filled where asked).
    pub panel: Panel,
    /// The analysis over the intervals.
    pub analysis: Analysis,
    /// The short summary.
    pub summary: Summary,
    /// How many fuel samples the fill model supplied.
    pub filled_fuel_samples: usize,
}

/// Where the intervals of [`prepare`] come from.
#[derive(Debug, Clone, Copy)]
pub enum Intervals<'a> {
    /// Given starts.
    Given(&'a [IntervalStart]),
    /// The scenario's intervals or events, with the detected onset.
    Scenario(&'a Scenario),
    /// "Exp. start" and the detected onset as "Waves start".
    Detected,
}

/// Aligns a trajectory (simulated or recorded), fills missing fuel samples
/// from `fill` (recorded values are kept), and analyses it over `intervals`.
/// `source` names the data in errors; `ring_length_m` overrides the file's.
pub fn prepare(
    tr: &Trajectory,
    source: &str,
    ring_length_m: Option<f64>,
    fill: Option<&dyn crate::fuel::FuelModel>,
    intervals: Intervals,
    opts: &AnalyzeOptions,
) -> Result<Prepared> {
    let mut panel = Panel::from_trajectory(tr, source, ring_length_m)?;
    let filled = fill.map(|m| panel.fill_missing_fuel(m)).unwrap_or(0);
    let summary = Summary::of(&panel, opts.wave_threshold_mps);
    let starts = match intervals {
        Intervals::Given(s) => s.to_vec(),
        Intervals::Scenario(sc) => run_interval_starts(sc, &panel, opts),
        Intervals::Detected => scenario_interval_starts(&[], summary.onset_s),
    };
    let analysis = analyze(&panel, &starts, opts)
        .map_err(|e| crate::StopgoError::Invalid(format!("{source}: {e}")))?;
    Ok(Prepared {
        panel,
        analysis,
        summary,
        filled_fuel_samples: filled,
    })
}

/// The short summary `stopgo run` prints and `stopgo analyze` repeats.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Number of vehicles.
    pub vehicles: usize,
    /// Number of AVs.
    pub avs: usize,
    /// Time span of the data in s.
    pub duration_s: f64,
    /// Mean speed over all vehicles and samples, m/s.
    pub mean_speed_mps: f64,
    /// Largest instantaneous velocity std, m/s.
    pub max_inst_std_mps: f64,
    /// Wave onset (first inst. std above the threshold), s.
    pub onset_s: Option<f64>,
}

impl Summary {
    /// Summarises a panel with the wave threshold `threshold_mps`.
    pub fn of(p: &Panel, threshold_mps: f64) -> Summary {
        let (_, std) = instantaneous_stats(p);
        let (mut n, mut s) = (0usize, 0.0);
        for v in p.velocity_mps.iter().flatten() {
            if v.is_finite() {
                n += 1;
                s += v;
            }
        }
        Summary {
            vehicles: p.n_vehicles(),
            avs: p
                .roles
                .iter()
                .filter(|r| **r == crate::trajectory::Role::Av)
                .count(),
            duration_s: p.times_s.last().copied().unwrap_or(0.0)
                - p.times_s.first().copied().unwrap_or(0.0),
            mean_speed_mps: if n > 0 { s / n as f64 } else { f64::NAN },
            max_inst_std_mps: std
                .iter()
                .copied()
                .filter(|x| x.is_finite())
                .fold(0.0, f64::max),
            onset_s: wave_onset(&p.times_s, &std, threshold_mps),
        }
    }

    /// The summary lines.
    pub fn lines(&self) -> Vec<String> {
        vec![
            format!("vehicles:          {} ({} AV)", self.vehicles, self.avs),
            format!("duration:          {:.2} s", self.duration_s),
            format!("mean speed:        {:.3} m/s", self.mean_speed_mps),
            format!("max inst. std:     {:.3} m/s", self.max_inst_std_mps),
            match self.onset_s {
                Some(t) => format!("wave onset:        {t:.2} s"),
                None => "wave onset:        no wave".to_string(),
            },
        ]
    }
}
