//! The subcommands, one module each: its clap arguments (`Args`) and its
//! `run`. What several commands share lives here: the output format, the
//! trajectory-file arguments and the checks of their values.

pub mod analyze;
pub mod calibrate;
pub mod capacity_drop;
pub mod control;
pub mod platoon_growth;
pub mod plot;
pub mod report;
pub mod run;
pub mod scenario;
pub mod soak;
pub mod stability;
pub mod study;
pub mod sweep;
pub mod view;

use anyhow::{anyhow, bail, Result};
use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::ValueEnum;
use std::path::Path;
use stopgo_core::analysis::metrics::{AnalyzeOptions, IntervalList};
use stopgo_core::study::{mark_avs, prepare_trajectory, Prepared, TrajectoryContext};
use stopgo_core::vehicle::fuel::FillModel;
use stopgo_core::{Scenario, Trajectory};

/// How tables are printed (analyze, study).
#[derive(Clone, Copy, ValueEnum)]
pub enum OutFormat {
    Markdown,
    Csv,
    Json,
}

/// A parser for a library type named by one of `names` (its `FromStr`
/// accepts exactly those): clap lists them in the help and in its errors.
pub fn one_of<T>(names: &'static [&'static str]) -> impl TypedValueParser<Value = T>
where
    T: std::str::FromStr + Clone + Send + Sync + 'static,
    T::Err: std::error::Error + Send + Sync + 'static,
{
    PossibleValuesParser::new(names.iter().copied()).try_map(|s| s.parse::<T>())
}

/// How a trajectory file is read and cut into intervals (plot, view).
#[derive(clap::Args)]
pub struct DataArgs {
    /// Ring circumference in m (default: the file's, else 260).
    #[arg(long)]
    pub ring_length_m: Option<f64>,
    /// The scenario the file came from (built-in name or TOML): its intervals,
    /// the paper's numbers and FollowerStopper's parameters.
    #[arg(long)]
    pub scenario: Option<String>,
    /// Interval starts, e.g. "Exp. start=0,Waves start=79,Autonomy=126".
    #[arg(long, value_parser = clap::value_parser!(IntervalList))]
    pub intervals: Option<IntervalList>,
    /// Title of the figures (default: the file name).
    #[arg(long)]
    pub title: Option<String>,
    /// Mark these vehicle ids as the AV (for recorded files without a role column).
    #[arg(long = "av", value_delimiter = ',')]
    pub av_ids: Vec<u32>,
    /// Wave threshold on the instantaneous velocity std, m/s.
    #[arg(long, default_value_t = 2.5)]
    pub wave_threshold_mps: f64,
}

impl DataArgs {
    /// The scenario of `--scenario`, where given.
    pub fn load_scenario(&self) -> Result<Option<Scenario>> {
        Ok(self.scenario.as_deref().map(Scenario::load).transpose()?)
    }

    /// The context of the file: these arguments, the scenario and a fill model.
    pub fn context<'a>(
        &'a self,
        scenario: Option<&'a Scenario>,
        fill: FillModel,
    ) -> TrajectoryContext<'a> {
        TrajectoryContext {
            ring_length_m: self.ring_length_m,
            intervals: self.intervals.as_ref().map(|l| l.0.as_slice()),
            scenario,
            fill,
        }
    }

    /// Analysis options with `--wave-threshold-mps`, checked.
    pub fn options(&self) -> Result<AnalyzeOptions> {
        analysis_options(self.wave_threshold_mps, None)
    }
}

/// Analysis options from the flags, checked (the one place the analysis flags are):
/// `--wave-threshold-mps` in (0, 50] m/s, `--end-s` finite and > 0.
pub fn analysis_options(wave_threshold_mps: f64, end_s: Option<f64>) -> Result<AnalyzeOptions> {
    let t = wave_threshold_mps;
    if !(t.is_finite() && t > 0.0 && t <= 50.0) {
        bail!("--wave-threshold-mps: must be in (0, 50] m/s, got {t}");
    }
    if let Some(e) = end_s {
        if !(e.is_finite() && e > 0.0) {
            bail!("--end-s: must be a time > 0 s, got {e}");
        }
    }
    Ok(AnalyzeOptions {
        wave_threshold_mps: t,
        end_s,
        ..AnalyzeOptions::default()
    })
}

/// Reads a trajectory file, marks `av_ids` as AVs and prepares it in `ctx`.
pub fn read_prepared(
    traj: &Path,
    ctx: &TrajectoryContext,
    opts: &AnalyzeOptions,
    av_ids: &[u32],
) -> Result<(Trajectory, Prepared)> {
    read_prepared_within(traj, ctx, opts, av_ids, None)
}

/// [`read_prepared`], keeping only the rows whose position is in `window` (from, to in m)
/// where given: a stretch of a long road (`stopgo plot --positions-m`).
pub fn read_prepared_within(
    traj: &Path,
    ctx: &TrajectoryContext,
    opts: &AnalyzeOptions,
    av_ids: &[u32],
    window: Option<(f64, f64)>,
) -> Result<(Trajectory, Prepared)> {
    if let Some(l) = ctx.ring_length_m {
        if !(l.is_finite() && l > 0.0) {
            bail!("--ring-length-m: must be a length > 0 m, got {l}");
        }
    }
    let mut tr = stopgo_io::read_trajectory(traj)?;
    let src = traj.display().to_string();
    if let Some(l) = ctx.ring_length_m {
        stopgo_io::check_ring_length(&tr, l)
            .map_err(|m| anyhow!("--ring-length-m: {m} (file {src})"))?;
    }
    mark_avs(&mut tr, av_ids).map_err(|id| anyhow!("--av: {src} has no vehicle {id}"))?;
    if let Some((from, to)) = window {
        tr = rows_within(&tr, from, to);
        if tr.is_empty() {
            bail!(
                "--positions-m {from},{to}: {src} has no row with a position from {from} to {to} m"
            );
        }
    }
    let p = prepare_trajectory(&tr, &src, ctx, opts)?;
    Ok((tr, p))
}

/// The rows of `tr` whose position is from `from` to `to` m (NaN positions dropped), in order.
pub fn rows_within(tr: &Trajectory, from: f64, to: f64) -> Trajectory {
    let mut out = Trajectory {
        exp_id: tr.exp_id.clone(),
        ring_length_m: tr.ring_length_m,
        controller_names: tr.controller_names.clone(),
        open_road: tr.open_road,
        ..Default::default()
    };
    for k in (0..tr.len()).filter(|&k| (from..=to).contains(&tr.position_m[k])) {
        out.push_in_lane(&tr.row(k), tr.lane(k));
    }
    out
}

/// A title from a file name.
pub fn file_title(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

/// Parses a model parameter flag `--param NAME=VALUE` (stability, calibrate).
pub fn parse_param(s: &str) -> Result<(String, f64)> {
    let (name, value) = s
        .split_once('=')
        .ok_or_else(|| anyhow!("--param `{s}`: expected NAME=VALUE"))?;
    let v: f64 = value
        .trim()
        .parse()
        .map_err(|_| anyhow!("--param `{name}`: `{value}` is not a number"))?;
    Ok((name.trim().to_string(), v))
}

/// Prints the one-line note `stopgo: note: --threads N: K used (...)` on stderr where
/// `t` is fewer threads than asked for (the results never depend on the count).
pub fn note_threads(t: &stopgo_core::threads::Threads, work: (&str, &str)) {
    if let Some(n) = t.note("--threads", work) {
        eprintln!("stopgo: note: {n}");
    }
}
