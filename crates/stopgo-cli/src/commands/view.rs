//! `stopgo view`: a self-contained HTML page animating the ring seen from above.

use super::{file_title, read_prepared, DataArgs};
use anyhow::{anyhow, Result};
use std::path::PathBuf;
use stopgo_core::fuel::FillModel;
use stopgo_report::viewer;

/// The arguments of this command.
#[derive(clap::Args)]
pub struct Args {
    /// Trajectory file (.csv or .parquet).
    traj: PathBuf,
    /// The page to write (.html).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    data: DataArgs,
}

/// Runs this command.
pub fn run(a: Args) -> Result<()> {
    let opts = a.data.options()?;
    let sc = a.data.load_scenario()?;
    let ctx = a.data.context(sc.as_ref(), FillModel::None);
    let (tr, prepared) = read_prepared(&a.traj, &ctx, &opts, &a.data.av_ids)?;
    let title = a.data.title.clone().unwrap_or_else(|| file_title(&a.traj));
    let lengths = viewer::vehicle_lengths_m(&prepared.panel, &tr);
    let marks = viewer::ViewerMarks::of_run(&prepared.analysis, sc.as_ref(), &tr, &prepared.panel);
    let html = viewer::viewer_html(
        &prepared.panel,
        &lengths,
        &prepared.analysis.inst_std_mps,
        &title,
        a.data.wave_threshold_mps,
        &marks,
    )
    .map_err(|e| anyhow!("{}: {e}", a.traj.display()))?;
    stopgo_io::write_atomically(&a.out, |w| std::io::Write::write_all(w, html.as_bytes()))?;
    println!(
        "{}: {} vehicles, {} frames",
        a.out.display(),
        prepared.panel.n_vehicles(),
        prepared.panel.times_s.len()
    );
    Ok(())
}
