//! `stopgo plot`: the paper's figures (PNG and SVG) from a trajectory file,
//! or FollowerStopper's regions alone.

use super::{file_title, one_of, read_prepared, DataArgs};
use crate::progress::Progress;
use anyhow::{anyhow, bail, Result};
use std::path::PathBuf;
use stopgo_core::controllers::FollowerStopperParams;
use stopgo_core::fuel::FillModel;
use stopgo_report::figures::{self, FigureInput, FigureKind, FigureSelection};

/// The arguments of this command.
#[derive(clap::Args)]
pub struct Args {
    /// Trajectory file (.csv or .parquet); not needed for --kind regions.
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

/// Runs this command.
pub fn run(a: Args) -> Result<()> {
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
    let prepared = match &a.traj {
        Some(t) => {
            let ctx = a.data.context(sc.as_ref(), FillModel::VtMicro);
            Some(read_prepared(t, &ctx, &opts, &a.data.av_ids)?.1)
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
        Some(p) => FigureInput::for_run(
            &title,
            &p.panel,
            &p.analysis,
            sc.as_ref(),
            a.data.wave_threshold_mps,
        ),
        None => FigureInput::regions_only(fs, u),
    };
    input.follower_stopper = fs;
    input.regions_u_mps = u;
    std::fs::create_dir_all(&a.out)
        .map_err(|e| anyhow!("{}: cannot create the folder: {e}", a.out.display()))?;
    let mut p = Progress::new("{bar:40} {pos}/{len} drawing {msg}");
    for (k, kind) in kinds.iter().enumerate() {
        p.set(k as u64, kinds.len() as u64, kind.name());
        let [png, svg] = figures::write_figure(*kind, &input, &a.out)?;
        println!("{}\n{}", png.display(), svg.display());
    }
    p.finish();
    Ok(())
}
