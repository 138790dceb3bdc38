//! `stopgo plot`: the paper's figures (PNG and SVG) from a trajectory file,
//! FollowerStopper's regions alone, or (`--kind sweep`) a metric against a
//! swept parameter from a sweep file, or (`--kind fundamental`) flow against density
//! from a detector file.

use super::{file_title, one_of, read_prepared_within, DataArgs};
use crate::progress::Progress;
use anyhow::{anyhow, bail, Result};
use std::path::PathBuf;
use stopgo_core::control::laws::FollowerStopperParams;
use stopgo_core::study::sweep::Sweep;
use stopgo_core::vehicle::fuel::FillModel;
use stopgo_io::sweep::SweepTable;
use stopgo_report::figures::fundamental::FundamentalFigure;
use stopgo_report::figures::sweep::SweepFigure;
use stopgo_report::figures::{self, FigureInput, FigureKind, FigureSelection};
use stopgo_report::folder::create_folder;
use stopgo_report::seed_stats::{sweep_stats, QueryField, SweepQuery};

/// The arguments of this command.
#[derive(clap::Args)]
pub struct Args {
    /// Trajectory file (.csv or .parquet); not needed for --kind regions. For
    /// --kind sweep, the file `stopgo sweep` wrote; for --kind fundamental, the
    /// detector file `stopgo run --detectors` wrote.
    traj: Option<PathBuf>,
    /// Which figure.
    #[arg(long, default_value = "all", value_parser = one_of::<FigureSelection>(&FigureSelection::NAMES))]
    kind: FigureSelection,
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
    /// --kind sweep: the numeric parameter column on x (its dotted path).
    #[arg(long)]
    x: Option<String>,
    /// --kind sweep: the metric column on y, e.g. velocity_std_mps.
    #[arg(long)]
    y: Option<String>,
    /// --kind sweep: the interval label whose rows are drawn (LABEL#2: the
    /// label's second interval in a run); default: the file's only interval.
    #[arg(long)]
    interval: Option<String>,
    /// --kind sweep: the spec the file was run from: its zipped parameters are
    /// one axis, its [labels] name the axes and legend, its [axes] can be --x.
    #[arg(long)]
    spec: Option<PathBuf>,
    /// --kind sweep: the x axis's title (default: the spec's label, else the column's name).
    #[arg(long)]
    x_label: Option<String>,
    /// --kind sweep: the y axis's title (default: the spec's label, else the column's name).
    #[arg(long)]
    y_label: Option<String>,
    /// Draw the PNGs this many times larger (1 to 6; 2 or 3 for print). SVGs are vector.
    #[arg(long, default_value_t = figures::DEFAULT_SCALE)]
    scale: u32,
    /// FROM,TO in m: only the rows whose position is in this window (a stretch of a long
    /// open road); the space-time diagram's position axis is the window.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    positions_m: Option<Vec<f64>>,
    /// The space-time diagram of this lane only (0 the rightmost). Without it, a
    /// trajectory of several lanes side by side draws one panel per lane.
    #[arg(long)]
    lane: Option<u16>,
}

/// The first of `flags` given.
fn first_given(flags: &[(&'static str, bool)]) -> Option<&'static str> {
    flags
        .iter()
        .find(|(_, given)| *given)
        .map(|(flag, _)| *flag)
}

/// The first option given that only `--kind sweep` reads.
fn sweep_option(a: &Args) -> Option<&'static str> {
    first_given(&[
        ("--x", a.x.is_some()),
        ("--y", a.y.is_some()),
        ("--interval", a.interval.is_some()),
        ("--spec", a.spec.is_some()),
        ("--x-label", a.x_label.is_some()),
        ("--y-label", a.y_label.is_some()),
    ])
}

/// The first option given that only the figures of a trajectory read.
fn trajectory_option(a: &Args) -> Option<&'static str> {
    first_given(&[
        ("--scenario", a.data.scenario.is_some()),
        ("--intervals", a.data.intervals.is_some()),
        ("--ring-length-m", a.data.ring_length_m.is_some()),
        ("--av", !a.data.av_ids.is_empty()),
        ("--fs-dx0-m", a.fs_dx0_m.is_some()),
        ("--fs-d-mps2", a.fs_d_mps2.is_some()),
        ("--u-mps", a.u_mps.is_some()),
        ("--positions-m", a.positions_m.is_some()),
        ("--lane", a.lane.is_some()),
    ])
}

/// `--kind sweep`: the metric against the parameter, mean ± sd over the seeds.
fn plot_sweep(a: &Args) -> Result<()> {
    if let Some(flag) = trajectory_option(a) {
        bail!("plot --kind sweep: {flag} is for the figures of a trajectory");
    }
    let Some(file) = &a.traj else {
        bail!("plot --kind sweep needs a sweep file (one `stopgo sweep` wrote)");
    };
    for (flag, label) in [("--x-label", &a.x_label), ("--y-label", &a.y_label)] {
        if label.as_deref().is_some_and(|l| l.trim().is_empty()) {
            bail!("plot --kind sweep: {flag} is empty");
        }
    }
    let table = SweepTable::read(file).map_err(|e| anyhow!("--kind sweep: {e}"))?;
    let spec = a
        .spec
        .as_deref()
        .map(Sweep::load)
        .transpose()
        .map_err(|e| anyhow!("--spec: {e}"))?;
    let query = SweepQuery {
        x: a.x.as_deref(),
        y: a.y.as_deref(),
        interval: a.interval.as_deref(),
        spec: spec.as_ref(),
    };
    let stats = sweep_stats(&table, &query).map_err(|e| match (e.field, &a.spec) {
        (QueryField::Spec, Some(s)) => {
            anyhow!("{}: --spec {}: {e}", file.display(), s.display())
        }
        _ => anyhow!("{}: --{}: {e}", file.display(), e.field.name()),
    })?;
    let title = a.data.title.clone().unwrap_or_else(|| file_title(file));
    let spec_label =
        |key: Option<&str>| -> Option<String> { Some(spec.as_ref()?.label(key?)?.to_string()) };
    let x_label = a.x_label.clone().or_else(|| spec_label(a.x.as_deref()));
    let y_label = a.y_label.clone().or_else(|| spec_label(a.y.as_deref()));
    let fig = SweepFigure::of_sweep(&title, stats, a.interval.is_some())
        .with_labels(x_label.as_deref(), y_label.as_deref());
    create_folder(&a.out)?;
    let [png, svg] = fig.write_scaled(&a.out, a.scale)?;
    println!("{}\n{}", png.display(), svg.display());
    Ok(())
}

/// `--kind fundamental`: flow against density from a detector file, per lane and over
/// every lane, capacity and the densest period marked.
fn plot_fundamental(a: &Args) -> Result<()> {
    if let Some(flag) = trajectory_option(a).or_else(|| sweep_option(a)) {
        bail!("plot --kind fundamental: {flag} is not for a detector file");
    }
    let Some(file) = &a.traj else {
        bail!("plot --kind fundamental needs a detector file (one `stopgo run --detectors` wrote)");
    };
    let rows = stopgo_io::read_detectors(file).map_err(|e| {
        anyhow!("--kind fundamental: {e} (it takes a detector file, one `stopgo run --detectors` wrote)")
    })?;
    let title = a.data.title.clone().unwrap_or_else(|| file_title(file));
    let fig = FundamentalFigure::of_rows(&title, &rows)
        .map_err(|e| anyhow!("{}: {e}", file.display()))?;
    create_folder(&a.out)?;
    let [png, svg] = fig.write_scaled(&a.out, a.scale)?;
    println!("{}\n{}", png.display(), svg.display());
    Ok(())
}

/// Three numbers of a comma-separated option, where given.
fn three(option: &str, v: Option<&[f64]>) -> Result<Option<[f64; 3]>> {
    v.map(|v| {
        <[f64; 3]>::try_from(v).map_err(|_| {
            anyhow!(
                "{option}: give three comma-separated numbers, got {}",
                v.len()
            )
        })
    })
    .transpose()
}

/// `--positions-m FROM,TO`, where given: two finite numbers, FROM below TO.
fn positions_window(v: Option<&[f64]>) -> Result<Option<(f64, f64)>> {
    let Some(v) = v else { return Ok(None) };
    let [from, to] = <[f64; 2]>::try_from(v).map_err(|_| {
        anyhow!(
            "--positions-m: give two comma-separated numbers FROM,TO in m, got {}",
            v.len()
        )
    })?;
    if !(from.is_finite() && to.is_finite() && from < to) {
        bail!("--positions-m: FROM must be below TO, both finite, got {from},{to}");
    }
    Ok(Some((from, to)))
}

/// FollowerStopper's parameters: `base` with `--fs-dx0-m` and `--fs-d-mps2`; the error names the option.
fn follower_stopper(base: FollowerStopperParams, a: &Args) -> Result<FollowerStopperParams> {
    let dx0 = three("--fs-dx0-m", a.fs_dx0_m.as_deref())?;
    let d = three("--fs-d-mps2", a.fs_d_mps2.as_deref())?;
    base.with_overrides(dx0, d).map_err(|(field, msg)| {
        let option = if field == "dx0_m" {
            "--fs-dx0-m"
        } else {
            "--fs-d-mps2"
        };
        anyhow!("{option}: {msg}")
    })
}

/// The trajectory file's name, for errors.
fn tr_name(a: &Args) -> String {
    a.traj
        .as_deref()
        .map(|t| t.display().to_string())
        .unwrap_or_default()
}

/// Runs this command.
pub fn run(a: Args) -> Result<()> {
    figures::check_scale(a.scale)?;
    if a.kind == FigureSelection::Sweep {
        return plot_sweep(&a);
    }
    if a.kind == FigureSelection::Fundamental {
        return plot_fundamental(&a);
    }
    if let Some(flag) = sweep_option(&a) {
        bail!("plot: {flag} is for --kind sweep, not --kind {}", a.kind);
    }
    let opts = a.data.options()?;
    if let Some(u) = a.u_mps {
        if !(u.is_finite() && u > 0.0) {
            bail!("--u-mps must be positive, got {u}");
        }
    }
    let kinds = a.kind.kinds();
    let sc = a.data.load_scenario()?;
    let (base_fs, sc_u) = sc
        .as_ref()
        .map(figures::follower_stopper_of)
        .unwrap_or_default();
    let fs = follower_stopper(base_fs, &a)?;
    let u = a.u_mps.or(sc_u).unwrap_or(figures::DEFAULT_REGIONS_U_MPS);
    let window = positions_window(a.positions_m.as_deref())?;
    if a.lane.is_some() && a.traj.is_none() {
        bail!("plot: --lane is for the space-time diagram of a trajectory file");
    }
    if window.is_some() && a.traj.is_none() {
        bail!("plot: --positions-m is for the figures of a trajectory file");
    }
    let prepared = match &a.traj {
        Some(t) => {
            let ctx = a.data.context(sc.as_ref(), FillModel::VtMicro);
            let read = read_prepared_within(t, &ctx, &opts, &a.data.av_ids, window);
            if read.is_err() && SweepTable::read(t).is_ok() {
                bail!(
                    "plot --kind {}: {} is a sweep file, not a trajectory; draw it with --kind sweep --x PARAM --y METRIC",
                    a.kind,
                    t.display()
                );
            }
            Some(read?)
        }
        None if kinds.iter().any(FigureKind::needs_trajectory) => bail!(
            "plot: --kind {} needs a trajectory file (only --kind regions draws without one)",
            a.kind.name()
        ),
        None => None,
    };
    let title = a
        .data
        .title
        .clone()
        .or_else(|| a.traj.as_deref().map(file_title))
        .unwrap_or_else(|| "FollowerStopper".into());
    let mut input = match &prepared {
        Some((tr, p)) => {
            let mut input = FigureInput::for_run(
                &title,
                &p.panel,
                &p.analysis,
                sc.as_ref(),
                a.data.wave_threshold_mps,
            );
            input.av_path = figures::av_regions_path(tr, &p.panel);
            input.av_series = figures::av_series(tr);
            input.position_window_m = window;
            let lanes = p.panel.lanes_of(tr);
            if let Some(k) = a.lane {
                if !lanes.lanes.contains(&k) {
                    bail!(
                        "--lane {k}: {} has no row in lane {k} (its lanes: {})",
                        tr_name(&a),
                        lanes
                            .lanes
                            .iter()
                            .map(|l| l.to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    );
                }
            }
            input.lanes = Some(lanes);
            input.lane = a.lane;
            input
        }
        None => FigureInput::regions_only(fs, u),
    };
    input.follower_stopper = fs;
    input.regions_u_mps = u;
    if let Some(sc) = &sc {
        input.av_controller = figures::AvController::of_scenario(sc);
    }
    // `all`: the figures of this run (a controller's own figure only for its
    // runs); a figure asked by name is drawn as asked.
    let kinds: Vec<FigureKind> = match a.kind {
        FigureSelection::All => kinds.into_iter().filter(|k| k.applies(&input)).collect(),
        _ => kinds,
    };
    create_folder(&a.out)?;
    let mut p = Progress::new("{bar:40} {pos}/{len} drawing {msg}");
    for (k, kind) in kinds.iter().enumerate() {
        p.set(k as u64, kinds.len() as u64, kind.name());
        let [png, svg] = figures::write_figure(*kind, &input, &a.out, a.scale)?;
        println!("{}\n{}", png.display(), svg.display());
    }
    p.finish();
    Ok(())
}
