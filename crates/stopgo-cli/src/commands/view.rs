//! `stopgo view`: a self-contained HTML page animating the ring seen from above, or an
//! open road drawn straight under a window that scrolls with the traffic.

use super::{file_title, read_prepared, DataArgs};
use crate::progress::Progress;
use anyhow::{anyhow, bail, Result};
use std::path::PathBuf;
use stopgo_core::vehicle::fuel::FillModel;
use stopgo_report::{film, viewer};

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
    /// Also write the ring as a film: DIR/frame-00000.png, ... (and DIR/ring.mp4 where ffmpeg is installed).
    #[arg(long)]
    frames: Option<PathBuf>,
    /// Frames per second of the film.
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Seconds of the run per second of film.
    #[arg(long, default_value_t = 4.0)]
    film_speed: f64,
}

/// Runs this command.
pub fn run(a: Args) -> Result<()> {
    let opts = a.data.options()?;
    let sc = a.data.load_scenario()?;
    let ctx = a.data.context(sc.as_ref(), FillModel::None);
    let (tr, prepared) = read_prepared(&a.traj, &ctx, &opts, &a.data.av_ids)?;
    if a.frames.is_some() {
        if let viewer::ViewerRoad::Open(_) = viewer::ViewerRoad::of_panel(&prepared.panel)
            .map_err(|e| anyhow!("{}: {e}", a.traj.display()))?
        {
            bail!(
                "--frames: the film draws a ring, and {} is an open road's (the page draws it)",
                a.traj.display()
            );
        }
    }
    // The title: --title, else the run's scenario, seed and paper experiment (from
    // --scenario, or the built-in the file's exp_id names), else the file's name.
    let named = sc.clone().or_else(|| {
        let name = tr
            .exp_id
            .rsplit_once("-seed")
            .map_or(tr.exp_id.as_str(), |(n, _)| n);
        stopgo_core::scenario::BUILT_INS
            .iter()
            .any(|b| b.name == name)
            .then(|| stopgo_core::scenario::Scenario::built_in(name).ok())
            .flatten()
    });
    let title = a.data.title.clone().unwrap_or_else(|| {
        viewer::page_title(
            &tr.exp_id,
            named.as_ref().map(|s| s.name.as_str()),
            named.as_ref().and_then(|s| s.paper_experiment.as_deref()),
        )
        .unwrap_or_else(|| file_title(&a.traj))
    });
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
    if let Some(dir) = &a.frames {
        let o = film::FilmOptions {
            fps: a.fps,
            speed: a.film_speed,
        };
        film::frame_times_s(&prepared.panel, &o).map_err(|e| anyhow!("--fps/--film-speed: {e}"))?;
        let mut p = Progress::new("{bar:40} {pos}/{len} film frames");
        let written = film::write_frames(
            &prepared.panel,
            &lengths,
            &prepared.analysis.inst_std_mps,
            &title,
            dir,
            &o,
            |k, n| p.set(k as u64, n as u64, ""),
        )
        .map_err(|e| anyhow!("--frames {}: {e}", dir.display()))?;
        p.finish();
        println!("{}: {} PNG frames", dir.display(), written.len());
        match film::encode_mp4(dir, a.fps)
            .map_err(|e| anyhow!("--frames {}: {e}", dir.display()))?
        {
            Some(mp4) => println!("{}", mp4.display()),
            None => {
                println!("no ffmpeg on the PATH: frames only (apt-get install ffmpeg for an MP4)")
            }
        }
    }
    Ok(())
}
