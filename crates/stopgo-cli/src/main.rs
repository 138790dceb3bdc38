//! `stopgo`: the command-line front end. All logic lives in the libraries;
//! this file parses arguments, calls them and prints.

use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;
use stopgo_core::controllers::{
    AvInput, ControlLaw, ControllerSpec, External, FollowerStopper, FollowerStopperParams,
    CONTROLLER_NAMES,
};
use stopgo_core::fuel::{Circles, CirclesClass, FuelModel, VtMicro};
use stopgo_core::lowlevel::{step_response, LowLevelSpec, Mode, PlantSpec};
use stopgo_core::metrics::{AnalyzeOptions, FuelAveraging, IntervalStart};
use stopgo_core::scenario::BUILT_INS;
use stopgo_core::study::{prepare, simulate, Intervals, Prepared, SimRun};
use stopgo_core::{Scenario, Trajectory};
use stopgo_report::figures::{self, FigureInput, FigureKind};
use stopgo_report::ReportInput;

use stopgo_report::tables as report;

#[derive(Parser)]
#[command(
    name = "stopgo",
    version,
    about = "Simulate, control and analyse stop-and-go traffic waves (Stern et al. 2018)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario (built-in name or TOML file) and print its summary.
    Run {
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
    },
    /// Run a scenario and write a report folder: tables, every figure, the viewer, index.html.
    Report {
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
    },
    /// Run a scenario over many seeds in parallel; print the interval table as mean ± sd.
    Study {
        /// Built-in scenario name (e.g. experiment-a) or a TOML file.
        scenario: String,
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
    },
    /// Draw the paper's figures (PNG and SVG) from a trajectory file.
    Plot {
        /// Trajectory file (.csv or .parquet); not needed for --kind regions.
        traj: Option<PathBuf>,
        /// Which figure.
        #[arg(long, value_enum, default_value_t = PlotKind::All)]
        kind: PlotKind,
        /// Output folder (created if missing).
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        data: DataArgs,
        /// FollowerStopper's boundary intercepts dx0_1,dx0_2,dx0_3 in m (regions figure).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        fs_dx0_m: Option<Vec<f64>>,
        /// FollowerStopper's deceleration rates d_1,d_2,d_3 in m/s^2 (regions figure).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        fs_d_mps2: Option<Vec<f64>>,
        /// Desired velocity U the regions figure is shaded for, m/s.
        #[arg(long, allow_hyphen_values = true)]
        u_mps: Option<f64>,
    },
    /// Write a self-contained HTML page that animates the ring seen from above.
    View {
        /// Trajectory file (.csv or .parquet).
        traj: PathBuf,
        /// The page to write (.html).
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        data: DataArgs,
    },
    /// List or show built-in scenarios.
    Scenario {
        #[command(subcommand)]
        action: ScenarioCmd,
    },
    /// Use the AV controllers outside a simulation.
    Control {
        #[command(subcommand)]
        action: ControlCmd,
    },
    /// Compute the paper's metrics on a trajectory file (simulated or recorded).
    Analyze {
        /// Trajectory file (.csv or .parquet) in the Arizona data set's schema.
        traj: PathBuf,
        /// Ring circumference in m (default: the file's, else 260).
        #[arg(long)]
        ring_length_m: Option<f64>,
        /// Interval starts, e.g. "Exp. start=0,Waves start=79,Autonomy=126".
        #[arg(long)]
        intervals: Option<String>,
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
        #[arg(long, value_enum, default_value_t = FuelMode::Total)]
        fuel_averaging: FuelMode,
        /// Model that fills samples without obd_fuel_rate (recorded values are kept).
        #[arg(long, value_enum, default_value_t = FillModel::VtMicro)]
        fuel_model: FillModel,
    },
}

/// How a trajectory file is read and cut into intervals (plot, view).
#[derive(Args)]
struct DataArgs {
    /// Ring circumference in m (default: the file's, else 260).
    #[arg(long)]
    ring_length_m: Option<f64>,
    /// The scenario the file came from (built-in name or TOML): its intervals,
    /// the paper's numbers and FollowerStopper's parameters.
    #[arg(long)]
    scenario: Option<String>,
    /// Interval starts, e.g. "Exp. start=0,Waves start=79,Autonomy=126".
    #[arg(long)]
    intervals: Option<String>,
    /// Title of the figures (default: the file name).
    #[arg(long)]
    title: Option<String>,
    /// Mark these vehicle ids as the AV (for recorded files without a role column).
    #[arg(long = "av", value_delimiter = ',')]
    av_ids: Vec<u32>,
    /// Wave threshold on the instantaneous velocity std, m/s.
    #[arg(long, default_value_t = 2.5)]
    wave_threshold_mps: f64,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PlotKind {
    Trajectories,
    Velocity,
    Std,
    Regions,
    Intervals,
    All,
}

#[derive(Subcommand)]
enum ScenarioCmd {
    /// List the built-in scenarios.
    List,
    /// Print a scenario as a TOML file to start from, every parameter written out.
    Show {
        /// Built-in name or TOML file.
        name: String,
    },
}

#[derive(Subcommand)]
enum ControlCmd {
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
        /// Law: any controller kind but external (an unknown name lists them).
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

#[derive(Clone, Copy, ValueEnum)]
enum OutFormat {
    Markdown,
    Csv,
    Json,
}

#[derive(Clone, Copy, ValueEnum)]
enum FillModel {
    VtMicro,
    CirclesSedan,
    CirclesSuv,
    CirclesPickup,
    None,
}

#[derive(Clone, Copy, ValueEnum)]
enum FuelMode {
    Total,
    PerSample,
}

fn main() {
    let cli = Cli::parse();
    if let Err(e) = dispatch(cli) {
        let msg = format!("{e:#}").replace('\n', " ");
        eprintln!("stopgo: error: {msg}");
        std::process::exit(2);
    }
}

fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run {
            scenario,
            out,
            seed,
            duration,
            report,
            plots,
        } => cmd_run(
            &scenario,
            out.as_deref(),
            seed,
            duration,
            report,
            plots.as_deref(),
        ),
        Command::Report {
            scenario,
            out,
            seed,
            duration,
            trajectory,
        } => cmd_report(&scenario, &out, seed, duration, trajectory),
        Command::Study {
            scenario,
            seeds,
            first_seed,
            duration,
            threads,
            format,
        } => cmd_study(&scenario, seeds, first_seed, duration, threads, format),
        Command::Plot {
            traj,
            kind,
            out,
            data,
            fs_dx0_m,
            fs_d_mps2,
            u_mps,
        } => cmd_plot(
            traj.as_deref(),
            kind,
            &out,
            &data,
            fs_dx0_m.as_deref(),
            fs_d_mps2.as_deref(),
            u_mps,
        ),
        Command::View { traj, out, data } => cmd_view(&traj, &out, &data),
        Command::Scenario {
            action: ScenarioCmd::List,
        } => {
            for b in BUILT_INS {
                let s = Scenario::built_in(b.name)?;
                println!("{:<16} {}", b.name, s.description);
            }
            Ok(())
        }
        Command::Scenario {
            action: ScenarioCmd::Show { name },
        } => {
            let s = load_scenario(&name)?;
            print!("{}", s.to_toml());
            Ok(())
        }
        Command::Control { action } => match action {
            ControlCmd::Eval {
                law,
                gap_m,
                dv_mps,
                v_lead_mps,
                u_mps,
            } => {
                if law != FollowerStopper::NAME {
                    bail!("control eval: law `{law}` is stateful or unknown; eval takes {} (use `control replay` for the others)", FollowerStopper::NAME);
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
                if u_mps < 0.0 {
                    bail!("control eval: --u-mps must be >= 0, got {u_mps}");
                }
                println!(
                    "{}",
                    FollowerStopperParams::default().command(u_mps, gap_m, dv_mps, v_lead_mps)
                );
                Ok(())
            }
            ControlCmd::Replay { law, input, out } => cmd_replay(&law, &input, &out),
            ControlCmd::StepResponse => {
                let (spec, plant) = (LowLevelSpec::default(), PlantSpec::default());
                println!("| mode | step | rise time (s) | overshoot (%) | settling time (s) | paper rise / overshoot / settling |");
                println!("|---|---|---|---|---|---|");
                for (name, mode, step, paper) in [
                    ("h1 (accelerate)", Mode::Accelerate, 1.0, "1.6 / 5 / 5.52"),
                    ("h2 (brake)", Mode::Brake, -1.0, "0.8 / 11 / 1.94"),
                ] {
                    let f = step_response(spec, plant, mode, 7.0, step);
                    println!(
                        "| {name} | {step:+.0} m/s | {:.2} | {:.1} | {:.2} | {paper} |",
                        f.rise_s, f.overshoot_pct, f.settling_s
                    );
                }
                println!("\ngains: h1 kp {} ki {} kd {}; h2 kp {} ki {} kd {}; plant lag {} s (throttle), {} s (brake)", spec.h1.kp, spec.h1.ki, spec.h1.kd, spec.h2.kp, spec.h2.ki, spec.h2.kd, plant.lag_s, plant.brake_lag_s);
                Ok(())
            }
        },
        Command::Analyze {
            traj,
            ring_length_m,
            intervals,
            end_s,
            format,
            wave_threshold_mps,
            fuel_averaging,
            fuel_model,
        } => cmd_analyze(
            &traj,
            ring_length_m,
            intervals.as_deref(),
            end_s,
            format,
            wave_threshold_mps,
            fuel_averaging,
            fuel_model,
        ),
    }
}

/// A built-in scenario by name, or a TOML file.
fn load_scenario(name: &str) -> Result<Scenario> {
    if BUILT_INS.iter().any(|b| b.name == name) {
        return Ok(Scenario::built_in(name)?);
    }
    let p = Path::new(name);
    if p.extension().is_some_and(|e| e == "toml") || p.exists() {
        let text = std::fs::read_to_string(p).map_err(|e| anyhow!("{name}: cannot read: {e}"))?;
        return Ok(Scenario::from_toml_str(&text, name)?);
    }
    Ok(Scenario::built_in(name)?)
}

/// Loads a scenario and applies the seed and duration overrides.
fn scenario_with(name: &str, seed: Option<u64>, duration: Option<f64>) -> Result<Scenario> {
    let mut sc = load_scenario(name)?;
    if let Some(s) = seed {
        sc.seed = s;
    }
    if let Some(d) = duration {
        sc.duration_s = d;
    }
    sc.validate(name)?;
    Ok(sc)
}

/// A progress bar of `total` steps drawn with `template`.
fn bar(total: u64, template: &str) -> indicatif::ProgressBar {
    let b = indicatif::ProgressBar::new(total);
    b.set_style(
        indicatif::ProgressStyle::with_template(template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    b
}

/// A progress bar on a terminal, shown only for work that takes over a second.
struct Progress {
    start: Instant,
    terminal: bool,
    bar: Option<indicatif::ProgressBar>,
    template: &'static str,
}

impl Progress {
    fn new(template: &'static str) -> Self {
        Progress {
            start: Instant::now(),
            terminal: std::io::stderr().is_terminal(),
            bar: None,
            template,
        }
    }

    /// Reports `done` of `total`, with a message.
    fn set(&mut self, done: u64, total: u64, msg: &str) {
        if self.terminal && self.bar.is_none() && self.start.elapsed().as_secs_f64() > 1.0 {
            self.bar = Some(bar(total, self.template));
        }
        if let Some(b) = &self.bar {
            b.set_length(total);
            b.set_position(done);
            b.set_message(msg.to_string());
        }
    }

    fn finish(self) {
        if let Some(b) = self.bar {
            b.finish_and_clear();
        }
    }
}

/// Simulates a scenario with a progress bar on a terminal.
fn simulate_with_progress(sc: &Scenario) -> Result<SimRun> {
    let mut p = Progress::new("{bar:40} {percent:>3}% simulated, eta {eta}");
    let run = simulate(sc, &mut |f: f64| p.set((f * 1000.0) as u64, 1000, ""))?;
    p.finish();
    Ok(run)
}

/// Prepares a simulated run of `sc` for tables and figures.
fn prepare_run(sc: &Scenario, run: &SimRun) -> Result<Prepared> {
    let opts = AnalyzeOptions::default();
    Ok(prepare(
        &run.trajectory,
        &sc.name,
        Some(sc.road.length_m()),
        None,
        Intervals::Scenario(sc),
        &opts,
    )?)
}

fn write_report(
    dir: &Path,
    sc: &Scenario,
    run: &SimRun,
    prepared: &Prepared,
    with_trajectory: bool,
) -> Result<Vec<PathBuf>> {
    let input = ReportInput {
        title: format!("{} (seed {})", sc.name, sc.seed),
        scenario: Some(sc),
        trajectory: &run.trajectory,
        panel: &prepared.panel,
        analysis: &prepared.analysis,
        summary: &prepared.summary,
        wave_threshold_mps: stopgo_core::metrics::WAVE_THRESHOLD_MPS,
        collisions: Some(run.outcome.collisions.len()),
        write_trajectory: with_trajectory,
    };
    let mut p = Progress::new("{bar:40} {pos}/{len} writing {msg}");
    let files = stopgo_report::write_report_folder(dir, &input, &mut |name, k, n| {
        p.set(k as u64, n as u64, name)
    })?;
    p.finish();
    Ok(files)
}

fn cmd_run(
    name: &str,
    out: Option<&Path>,
    seed: Option<u64>,
    duration: Option<f64>,
    report: bool,
    plots: Option<&Path>,
) -> Result<()> {
    let sc = scenario_with(name, seed, duration)?;
    if let Some(o) = out {
        stopgo_io::format_of(o)?;
    }
    let run = simulate_with_progress(&sc)?;
    let prepared = prepare_run(&sc, &run)?;
    println!("scenario:          {} (seed {})", sc.name, sc.seed);
    for l in prepared.summary.lines() {
        println!("{l}");
    }
    println!("collisions:        {}", run.outcome.collisions.len());
    for c in run.outcome.collisions.iter().take(5) {
        println!(
            "  t = {:.2} s: vehicle {} ran into vehicle {}",
            c.t_s, c.follower_id, c.leader_id
        );
    }
    if let Some(o) = out {
        stopgo_io::write_trajectory(&run.trajectory, o)?;
        println!(
            "trajectory:        {} ({} rows)",
            o.display(),
            run.trajectory.len()
        );
    }
    if let Some(dir) = plots {
        let files = write_report(dir, &sc, &run, &prepared, false)?;
        println!(
            "report:            {} ({} files)",
            dir.join(stopgo_report::folder::INDEX).display(),
            files.len()
        );
    }
    if report {
        println!();
        print!("{}", report::run_report(&sc, &prepared.analysis));
    }
    Ok(())
}

fn cmd_report(
    name: &str,
    dir: &Path,
    seed: Option<u64>,
    duration: Option<f64>,
    with_trajectory: bool,
) -> Result<()> {
    let sc = scenario_with(name, seed, duration)?;
    let run = simulate_with_progress(&sc)?;
    let prepared = prepare_run(&sc, &run)?;
    let files = write_report(dir, &sc, &run, &prepared, with_trajectory)?;
    println!(
        "{}: {} files for {} (seed {})",
        dir.join(stopgo_report::folder::INDEX).display(),
        files.len(),
        sc.name,
        sc.seed
    );
    Ok(())
}

fn cmd_study(
    name: &str,
    seeds: u64,
    first_seed: u64,
    duration: Option<f64>,
    threads: Option<usize>,
    format: OutFormat,
) -> Result<()> {
    use rayon::prelude::*;
    if seeds == 0 {
        bail!("--seeds must be at least 1");
    }
    let last = first_seed
        .checked_add(seeds - 1)
        .ok_or_else(|| anyhow!("--first-seed {first_seed} + --seeds {seeds} overflows"))?;
    if threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let sc = scenario_with(name, None, duration)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .map_err(|e| anyhow!("--threads: {e}"))?;
    let bar = std::io::stderr()
        .is_terminal()
        .then(|| bar(seeds, "{bar:40} {pos}/{len} seeds, eta {eta}"));
    let opts = AnalyzeOptions::default();
    let results: Vec<_> = pool.install(|| {
        (first_seed..=last)
            .into_par_iter()
            .map(|seed| {
                let r = stopgo_core::study::run_seed(&sc, seed, &opts);
                if let Some(b) = &bar {
                    b.inc(1);
                }
                r
            })
            .collect()
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let results = results
        .into_iter()
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let analyses: Vec<_> = results.iter().map(|r| &r.analysis).collect();
    let rows = stopgo_core::study::mean_intervals(&analyses);
    let seed_list: Vec<u64> = results.iter().map(|r| r.seed).collect();
    let onsets: Vec<Option<f64>> = results.iter().map(|r| r.analysis.onset_s).collect();
    let collisions: usize = results.iter().map(|r| r.collisions).sum();
    match format {
        OutFormat::Markdown => {
            println!("# {}: {seeds} seeds ({first_seed}-{last})\n", sc.name);
            let first_event = sc
                .events
                .iter()
                .map(|e| e.t_s)
                .fold(f64::INFINITY, f64::min);
            let before = onsets
                .iter()
                .filter(|o| o.is_some_and(|t| t < first_event))
                .count();
            let found: Vec<f64> = onsets.iter().flatten().copied().collect();
            let onset = stopgo_core::study::MeanSd::of(&found);
            if first_event.is_finite() {
                println!(
                    "- waves before the first event ({first_event} s): {before} of {seeds} seeds"
                );
            }
            if found.is_empty() {
                println!("- wave onset: no wave in any seed");
            } else {
                println!(
                    "- wave onset: {:.1} s mean, {:.1} s sd, in {} of {seeds} seeds",
                    onset.mean,
                    if onset.sd.is_finite() { onset.sd } else { 0.0 },
                    found.len()
                );
            }
            println!("- collisions: {collisions}\n");
            print!(
                "{}",
                report::study_table(&rows, sc.paper_experiment.as_deref())
            );
            if let Some(c) = report::comparison_table(&report::study_analysis(&rows)) {
                println!("\nOf the means:\n");
                print!("{c}");
            }
        }
        OutFormat::Csv => print!("{}", report::study_csv(&rows)),
        OutFormat::Json => println!(
            "{}",
            report::study_json(&rows, &seed_list, &onsets, collisions)
        ),
    }
    Ok(())
}

fn parse_intervals(s: &str) -> Result<Vec<IntervalStart>> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (label, t) = part
            .rsplit_once('=')
            .ok_or_else(|| anyhow!("--intervals: `{part}` is not LABEL=START_S"))?;
        let start_s: f64 = t.trim().parse().map_err(|_| {
            anyhow!(
                "--intervals: start `{}` of `{}` is not a number",
                t.trim(),
                label.trim()
            )
        })?;
        if !start_s.is_finite() || start_s < 0.0 {
            bail!("--intervals: start of `{}` must be >= 0", label.trim());
        }
        out.push(IntervalStart {
            label: label.trim().to_string(),
            start_s,
        });
    }
    if out.is_empty() {
        bail!("--intervals: no interval given");
    }
    Ok(out)
}

fn check_ring(ring: Option<f64>) -> Result<()> {
    if let Some(l) = ring {
        if !(l.is_finite() && l > 0.0) {
            bail!("--ring-length-m must be positive, got {l}");
        }
    }
    Ok(())
}

fn fill_model(fill: FillModel) -> Option<Box<dyn FuelModel>> {
    match fill {
        FillModel::VtMicro => Some(Box::new(VtMicro::default())),
        FillModel::CirclesSedan => Some(Box::new(Circles::new(CirclesClass::MidsizeSedan))),
        FillModel::CirclesSuv => Some(Box::new(Circles::new(CirclesClass::MidsizeSuv))),
        FillModel::CirclesPickup => Some(Box::new(Circles::new(CirclesClass::Pickup))),
        FillModel::None => None,
    }
}

/// Reads a trajectory file and prepares it: the ring length from the option,
/// the file or 260 m; intervals from `--intervals`, the scenario, or detected.
#[allow(clippy::too_many_arguments)]
fn prepare_file(
    traj: &Path,
    ring: Option<f64>,
    intervals: Option<&str>,
    scenario: Option<&Scenario>,
    fill: FillModel,
    opts: &AnalyzeOptions,
    av_ids: &[u32],
) -> Result<(Trajectory, Prepared)> {
    check_ring(ring)?;
    let given = intervals.map(parse_intervals).transpose()?;
    let mut tr = stopgo_io::read_trajectory(traj)?;
    let src = traj.display().to_string();
    for id in av_ids {
        if !tr.veh_id.contains(id) {
            bail!("--av: {src} has no vehicle {id}");
        }
    }
    for (role, id) in tr.role.iter_mut().zip(&tr.veh_id) {
        if av_ids.contains(id) {
            *role = stopgo_core::trajectory::Role::Av;
        }
    }
    let ring = ring
        .or(tr.ring_length_m)
        .or(scenario.map(|s| s.road.length_m()))
        .or(Some(260.0));
    let how = match (&given, scenario) {
        (Some(g), _) => Intervals::Given(g),
        (None, Some(sc)) => Intervals::Scenario(sc),
        (None, None) => Intervals::Detected,
    };
    let model = fill_model(fill);
    let p = prepare(&tr, &src, ring, model.as_deref(), how, opts)?;
    Ok((tr, p))
}

#[allow(clippy::too_many_arguments)]
fn cmd_analyze(
    traj: &Path,
    ring: Option<f64>,
    intervals: Option<&str>,
    end_s: Option<f64>,
    format: OutFormat,
    threshold: f64,
    fuel: FuelMode,
    fill: FillModel,
) -> Result<()> {
    let opts = AnalyzeOptions {
        wave_threshold_mps: threshold,
        end_s,
        fuel: match fuel {
            FuelMode::Total => FuelAveraging::TotalOverDistance,
            FuelMode::PerSample => FuelAveraging::PerSample,
        },
    };
    let (_, prepared) = prepare_file(traj, ring, intervals, None, fill, &opts, &[])?;
    let Prepared {
        panel,
        analysis: a,
        summary,
        filled_fuel_samples: filled,
    } = prepared;
    let src = traj.display().to_string();
    match format {
        OutFormat::Markdown => {
            println!("# {src}\n");
            for l in summary.lines() {
                println!("- {l}");
            }
            println!(
                "- braking threshold tau: {:.3} m/s^2 (from `{}`, {:.2}-{:.2} s)",
                a.tau_mps2, a.tau_interval.0, a.tau_interval.1, a.tau_interval.2
            );
            if filled > 0 {
                println!("- fuel samples filled by the model: {filled}");
            }
            if panel.derived_velocity + panel.derived_accel > 0 {
                println!(
                    "- derived from cam_distance: {} velocity and {} acceleration samples",
                    panel.derived_velocity, panel.derived_accel
                );
            }
            println!();
            print!("{}", report::interval_table(&a));
            if let Some(c) = report::comparison_table(&a) {
                println!();
                print!("{c}");
            }
        }
        OutFormat::Csv => print!("{}", report::interval_csv(&a)),
        OutFormat::Json => println!("{}", report::analysis_json(&a, &summary)),
    }
    Ok(())
}

/// FollowerStopper's parameters from the options over a base set; the error names the option.
fn follower_stopper_from(
    base: FollowerStopperParams,
    dx0: Option<&[f64]>,
    d: Option<&[f64]>,
) -> Result<FollowerStopperParams> {
    let mut p = base;
    let three = |name: &str, v: &[f64]| -> Result<[f64; 3]> {
        <[f64; 3]>::try_from(v).map_err(|_| {
            anyhow!(
                "{name}: give three comma-separated numbers, got {}",
                v.len()
            )
        })
    };
    if let Some(v) = dx0 {
        p.dx0_m = three("--fs-dx0-m", v)?;
    }
    if let Some(v) = d {
        p.d_mps2 = three("--fs-d-mps2", v)?;
    }
    p.validate().map_err(|(field, msg)| {
        let opt = if field == "dx0_m" {
            "--fs-dx0-m"
        } else {
            "--fs-d-mps2"
        };
        anyhow!("{opt}: {msg}")
    })?;
    Ok(p)
}

fn check_threshold(t: f64) -> Result<()> {
    if !(t.is_finite() && t > 0.0) {
        bail!("--wave-threshold-mps must be positive, got {t}");
    }
    Ok(())
}

fn cmd_plot(
    traj: Option<&Path>,
    kind: PlotKind,
    out: &Path,
    data: &DataArgs,
    dx0: Option<&[f64]>,
    d: Option<&[f64]>,
    u_mps: Option<f64>,
) -> Result<()> {
    check_threshold(data.wave_threshold_mps)?;
    if let Some(u) = u_mps {
        if !(u.is_finite() && u > 0.0) {
            bail!("--u-mps must be positive, got {u}");
        }
    }
    let kinds: Vec<FigureKind> = match kind {
        PlotKind::Trajectories => vec![FigureKind::Trajectories],
        PlotKind::Velocity => vec![FigureKind::Velocity],
        PlotKind::Std => vec![FigureKind::Std],
        PlotKind::Regions => vec![FigureKind::Regions],
        PlotKind::Intervals => vec![FigureKind::Intervals],
        PlotKind::All => FigureKind::ALL.to_vec(),
    };
    let sc = data.scenario.as_deref().map(load_scenario).transpose()?;
    let (base_fs, sc_u) = sc
        .as_ref()
        .map(figures::follower_stopper_of)
        .unwrap_or_default();
    let fs = follower_stopper_from(base_fs, dx0, d)?;
    let u = u_mps.or(sc_u).unwrap_or(figures::DEFAULT_REGIONS_U_MPS);
    let opts = AnalyzeOptions {
        wave_threshold_mps: data.wave_threshold_mps,
        ..AnalyzeOptions::default()
    };
    let prepared = match traj {
        Some(t) => Some(
            prepare_file(
                t,
                data.ring_length_m,
                data.intervals.as_deref(),
                sc.as_ref(),
                FillModel::VtMicro,
                &opts,
                &data.av_ids,
            )?
            .1,
        ),
        None if kinds.iter().any(FigureKind::needs_trajectory) => {
            let name = kind.to_possible_value().map(|v| v.get_name().to_string());
            bail!(
                "plot: --kind {} needs a trajectory file (only --kind regions draws without one)",
                name.unwrap_or_default()
            )
        }
        None => None,
    };
    let title = data
        .title
        .clone()
        .or_else(|| traj.map(file_title))
        .unwrap_or_else(|| "FollowerStopper".into());
    let mut input = match &prepared {
        Some(p) => FigureInput::for_run(
            &title,
            &p.panel,
            &p.analysis,
            sc.as_ref(),
            data.wave_threshold_mps,
        ),
        None => FigureInput::regions_only(fs, u),
    };
    input.follower_stopper = fs;
    input.regions_u_mps = u;
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow!("{}: cannot create the folder: {e}", out.display()))?;
    let mut p = Progress::new("{bar:40} {pos}/{len} drawing {msg}");
    for (k, kind) in kinds.iter().enumerate() {
        p.set(k as u64, kinds.len() as u64, kind.name());
        let [png, svg] = figures::write_figure(*kind, &input, out)?;
        println!("{}\n{}", png.display(), svg.display());
    }
    p.finish();
    Ok(())
}

/// A title from a file name.
fn file_title(p: &Path) -> String {
    p.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

fn cmd_view(traj: &Path, out: &Path, data: &DataArgs) -> Result<()> {
    check_threshold(data.wave_threshold_mps)?;
    let sc = data.scenario.as_deref().map(load_scenario).transpose()?;
    let opts = AnalyzeOptions {
        wave_threshold_mps: data.wave_threshold_mps,
        ..AnalyzeOptions::default()
    };
    let (tr, prepared) = prepare_file(
        traj,
        data.ring_length_m,
        data.intervals.as_deref(),
        sc.as_ref(),
        FillModel::None,
        &opts,
        &data.av_ids,
    )?;
    let title = data.title.clone().unwrap_or_else(|| file_title(traj));
    let lengths = stopgo_report::viewer::vehicle_lengths_m(&prepared.panel, &tr);
    let html = stopgo_report::viewer::viewer_html(
        &prepared.panel,
        &lengths,
        &prepared.analysis.inst_std_mps,
        &title,
        data.wave_threshold_mps,
    )
    .map_err(|e| anyhow!("{}: {e}", traj.display()))?;
    stopgo_io::write_atomically(out, |w| std::io::Write::write_all(w, html.as_bytes()))?;
    println!(
        "{}: {} vehicles, {} frames",
        out.display(),
        prepared.panel.n_vehicles(),
        prepared.panel.times_s.len()
    );
    Ok(())
}

fn cmd_replay(law: &str, input: &Path, out: &Path) -> Result<()> {
    let replayable = |name: &str| name != External::NAME;
    let spec = ControllerSpec::from_name(law)
        .filter(|s| replayable(s.name()))
        .ok_or_else(|| {
            let known: Vec<&str> = CONTROLLER_NAMES
                .iter()
                .copied()
                .filter(|n| replayable(n))
                .collect();
            anyhow!(
                "control replay: unknown law `{law}` (known: {})",
                known.join(", ")
            )
        })?;
    let src = input.display().to_string();
    let mut rd = csv_reader(input)?;
    let headers = rd
        .headers()
        .with_context(|| format!("{src}: cannot read the header"))?
        .clone();
    let idx = |n: &str| headers.iter().position(|h| h.trim() == n);
    let mut cols = Vec::new();
    for n in ["t_s", "gap_m", "v_av_mps", "v_lead_mps"] {
        cols.push(idx(n).ok_or_else(|| anyhow!("{src}: missing required column `{n}`"))?);
    }
    let u_col = idx("u_mps");
    let mut rows: Vec<(csv::StringRecord, [f64; 4], Option<f64>)> = Vec::new();
    for (k, rec) in rd.records().enumerate() {
        let rec = rec.with_context(|| format!("{src}: line {}", k + 2))?;
        let mut v = [0.0; 4];
        for (j, &c) in cols.iter().enumerate() {
            let cell = rec.get(c).unwrap_or("");
            v[j] = cell
                .trim()
                .parse()
                .ok()
                .filter(|x: &f64| x.is_finite())
                .ok_or_else(|| {
                    anyhow!(
                        "{src}: line {}, column `{}`: `{cell}` is not a number",
                        k + 2,
                        headers.get(c).unwrap_or("?")
                    )
                })?;
        }
        let u = match u_col {
            Some(c) => Some(
                rec.get(c)
                    .unwrap_or("")
                    .trim()
                    .parse::<f64>()
                    .map_err(|_| anyhow!("{src}: line {}, column `u_mps`: not a number", k + 2))?,
            ),
            None => None,
        };
        if let Some((_, prev, _)) = rows.last() {
            if v[0] <= prev[0] {
                bail!("{src}: line {}: t_s {} does not increase", k + 2, v[0]);
            }
        }
        rows.push((rec, v, u));
    }
    if rows.is_empty() {
        bail!("{src}: no rows");
    }
    let mut dts: Vec<f64> = rows.windows(2).map(|w| w[1].1[0] - w[0].1[0]).collect();
    dts.sort_by(f64::total_cmp);
    let dt = dts.get(dts.len() / 2).copied().unwrap_or(0.05);
    let mut c = spec.build(dt);
    if c.needs_desired_speed() && u_col.is_none() {
        bail!("{src}: law `{law}` needs a desired speed: add a `u_mps` column");
    }
    let mut out_rows = Vec::with_capacity(rows.len());
    for (k, (rec, v, u)) in rows.iter().enumerate() {
        let input = AvInput {
            t_s: v[0],
            dt_s: if k == 0 { dt } else { v[0] - rows[k - 1].1[0] },
            v_av_mps: v[2],
            gap_m: v[1],
            dv_mps: v[3] - v[2],
            v_lead_mps: v[3],
            u_mps: *u,
        };
        if k == 0 {
            c.activate(&input, &[]);
        }
        out_rows.push((rec.clone(), c.command(&input).max(0.0)));
    }
    stopgo_io::write_atomically(out, |w| {
        let mut cw = csv::Writer::from_writer(w);
        let mut h: Vec<&str> = headers.iter().collect();
        h.push("v_cmd_mps");
        cw.write_record(&h)?;
        for (rec, vc) in &out_rows {
            let mut r: Vec<String> = rec.iter().map(str::to_string).collect();
            r.push(format!("{vc}"));
            cw.write_record(&r)?;
        }
        cw.flush()
    })?;
    println!("{}: {} rows, law {law}", out.display(), out_rows.len());
    Ok(())
}

fn csv_reader(p: &Path) -> Result<csv::Reader<std::fs::File>> {
    csv::Reader::from_path(p).map_err(|e| anyhow!("{}: cannot read: {e}", p.display()))
}
