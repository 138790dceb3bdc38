//! A report folder: the interval tables (Markdown, CSV, JSON), every figure
//! (PNG and SVG), the ring viewer, the trajectory and the scenario, with an
//! index.html that puts the simulated tables and figures beside the paper's
//! numbers. The index links only to files that were written.

use crate::figures::{self, FigureInput, FigureKind};
use crate::tables::{self, html_escape};
use crate::{viewer, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use stopgo_core::analysis::metrics::Analysis;
use stopgo_core::analysis::panel::Panel;
use stopgo_core::study::{Prepared, SimRun, Summary};
use stopgo_core::{Scenario, Trajectory};

/// What a report is made of.
#[derive(Debug, Clone)]
pub struct ReportInput<'a> {
    /// Title, e.g. "experiment-a (seed 1)".
    pub title: String,
    /// The scenario that produced the run, where there is one.
    pub scenario: Option<&'a Scenario>,
    /// The trajectory.
    pub trajectory: &'a Trajectory,
    /// Its panel (fuel filled where needed).
    pub panel: &'a Panel,
    /// Its analysis.
    pub analysis: &'a Analysis,
    /// Its summary.
    pub summary: &'a Summary,
    /// Wave threshold in m/s.
    pub wave_threshold_mps: f64,
    /// Number of collisions in a simulated run.
    pub collisions: Option<usize>,
    /// Also write the trajectory as trajectory.parquet.
    pub write_trajectory: bool,
    /// Factor the PNGs are drawn larger by (`--scale`, [`figures::DEFAULT_SCALE`]).
    pub scale: u32,
}

impl<'a> ReportInput<'a> {
    /// The report of a simulated run of `sc`, titled with the scenario and seed,
    /// at the paper's wave threshold.
    pub fn for_run(
        sc: &'a Scenario,
        run: &'a SimRun,
        prepared: &'a Prepared,
        write_trajectory: bool,
    ) -> Self {
        ReportInput {
            title: format!("{} (seed {})", sc.name, sc.seed),
            scenario: Some(sc),
            trajectory: &run.trajectory,
            panel: &prepared.panel,
            analysis: &prepared.analysis,
            summary: &prepared.summary,
            wave_threshold_mps: stopgo_core::analysis::metrics::WAVE_THRESHOLD_MPS,
            collisions: Some(run.outcome.collisions.len()),
            write_trajectory,
            scale: figures::DEFAULT_SCALE,
        }
    }
}

/// Names of the files of a report, relative to its folder.
pub const INDEX: &str = "index.html";
/// The viewer's file name.
pub const VIEWER: &str = "ring.html";
/// The metric definitions' file name, a copy of docs/metrics.md.
pub const METRICS_DOC: &str = "metrics.md";
const METRICS_MD: &str = include_str!("../../../docs/metrics.md");

/// Creates `dir` and its parents where missing; the error names the folder.
pub fn create_folder(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| stopgo_io::IoError::File {
        path: dir.display().to_string(),
        message: format!("cannot create the folder: {e}"),
    })?;
    Ok(())
}

/// Writes the report into `dir` (created if missing); `progress` hears the
/// name of each file as it is about to be written. Returns the files written.
///
/// The files go to a temporary folder beside `dir` (removed on failure and on
/// SIGINT/SIGTERM), renamed to `dir` once complete: an interrupted report never
/// leaves a half-written folder under its name, and a folder already there is
/// replaced only by a complete one.
pub fn write_report_folder(
    dir: &Path,
    r: &ReportInput,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Vec<PathBuf>> {
    check_report_folder(dir)?;
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        create_folder(parent)?;
    }
    let tmp = TempFolder::create(dir)?;
    let names = write_report_files(&tmp.path, r, progress)?;
    tmp.commit(dir)?;
    Ok(names.iter().map(|n| dir.join(n)).collect())
}

/// Checks, before any work, that a report folder can be written at `dir`: it is
/// not a file, and its nearest existing ancestor is a folder one can write in.
pub fn check_report_folder(dir: &Path) -> Result<()> {
    let fail = |m: String| stopgo_io::IoError::File {
        path: dir.display().to_string(),
        message: m,
    };
    if dir.exists() && !dir.is_dir() {
        return Err(fail("cannot write the report: it is a file, not a folder".into()).into());
    }
    let mut up = dir.parent();
    while let Some(p) = up {
        let p = if p.as_os_str().is_empty() {
            Path::new(".")
        } else {
            p
        };
        if p.exists() {
            if !p.is_dir() {
                return Err(fail(format!(
                    "cannot write the report: {} is a file",
                    p.display()
                ))
                .into());
            }
            let probe = p.join(format!(".stopgo-probe-{}", std::process::id()));
            std::fs::create_dir(&probe)
                .and_then(|()| std::fs::remove_dir(&probe))
                .map_err(|e| fail(format!("cannot write the report in {}: {e}", p.display())))?;
            return Ok(());
        }
        up = p.parent();
    }
    Ok(())
}

/// A folder being written beside its final name; removed unless committed.
struct TempFolder {
    path: PathBuf,
    committed: bool,
}

impl TempFolder {
    fn create(dir: &Path) -> Result<Self> {
        let name = dir
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "report".into());
        // A killed report's folder (its process gone) is removed; this process's own
        // name is reused.
        stopgo_io::cleanup::remove_dead_leftovers(dir);
        let path = dir.with_file_name(stopgo_io::cleanup::temp_name(
            &name,
            std::process::id(),
            None,
        ));
        let _ = std::fs::remove_dir_all(&path);
        create_folder(&path)?;
        stopgo_io::cleanup::register(&path);
        Ok(Self {
            path,
            committed: false,
        })
    }

    /// Renames the folder to `dir` (a folder already at `dir` is moved aside first
    /// and removed after).
    fn commit(mut self, dir: &Path) -> Result<()> {
        let fail = |e: std::io::Error| stopgo_io::IoError::File {
            path: dir.display().to_string(),
            message: format!("cannot write the report: {e}"),
        };
        let old = dir.with_file_name(format!(
            ".{}.old-{}",
            dir.file_name()
                .map(|n| n.to_string_lossy())
                .unwrap_or_default(),
            std::process::id()
        ));
        let had = dir.exists();
        if had {
            std::fs::rename(dir, &old).map_err(fail)?;
        }
        if let Err(e) = std::fs::rename(&self.path, dir) {
            if had {
                let _ = std::fs::rename(&old, dir);
            }
            return Err(fail(e).into());
        }
        self.committed = true;
        stopgo_io::cleanup::unregister(&self.path);
        if had {
            let _ = std::fs::remove_dir_all(&old);
        }
        Ok(())
    }
}

impl Drop for TempFolder {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.path);
            stopgo_io::cleanup::unregister(&self.path);
        }
    }
}

/// Writes the report's files into `dir` (which exists); returns their names.
fn write_report_files(
    dir: &Path,
    r: &ReportInput,
    progress: &mut dyn FnMut(&str, usize, usize),
) -> Result<Vec<String>> {
    let mut written: Vec<String> = Vec::new();
    let mut input = FigureInput::for_run(
        &r.title,
        r.panel,
        r.analysis,
        r.scenario,
        r.wave_threshold_mps,
    );
    input.av_path = figures::av_regions_path(r.trajectory, r.panel);
    input.av_series = figures::av_series(r.trajectory);
    // Several lanes side by side: the space-time diagram per lane.
    input.lanes = Some(r.panel.lanes_of(r.trajectory));
    let kinds: Vec<FigureKind> = FigureKind::ALL
        .into_iter()
        .filter(|k| k.applies(&input))
        .collect();
    // tables, each figure, the viewer, the index and "done", plus the optional files.
    let steps =
        4 + kinds.len() + usize::from(r.write_trajectory) + usize::from(r.scenario.is_some());
    let mut step = 0;
    let put = |name: &str, bytes: &[u8], written: &mut Vec<String>| -> Result<()> {
        stopgo_io::write_atomically(&dir.join(name), |w| w.write_all(bytes))?;
        written.push(name.to_string());
        Ok(())
    };
    let mut tick = |name: &str| {
        step += 1;
        progress(name, step, steps);
    };
    let paper_exp = r.scenario.and_then(|s| s.paper_experiment.as_deref());

    tick("tables");
    let md = match r.scenario {
        Some(sc) => tables::run_report(sc, r.analysis),
        None => tables::interval_table(r.analysis),
    };
    put("tables.md", md.as_bytes(), &mut written)?;
    put(
        "intervals.csv",
        tables::interval_csv(r.analysis).as_bytes(),
        &mut written,
    )?;
    put(
        "analysis.json",
        tables::report_json(r.analysis, r.summary, r.scenario, r.collisions).as_bytes(),
        &mut written,
    )?;
    put(METRICS_DOC, METRICS_MD.as_bytes(), &mut written)?;
    for &kind in &kinds {
        tick(kind.name());
        for path in figures::write_figure(kind, &input, dir, r.scale)? {
            written.extend(path.file_name().map(|n| n.to_string_lossy().into_owned()));
        }
    }
    tick(VIEWER);
    let lengths = viewer::vehicle_lengths_m(r.panel, r.trajectory);
    let marks = viewer::ViewerMarks::of_run(r.analysis, r.scenario, r.trajectory, r.panel);
    let html = viewer::viewer_html(
        r.panel,
        &lengths,
        &r.analysis.inst_std_mps,
        &r.title,
        r.wave_threshold_mps,
        &marks,
    )?;
    put(VIEWER, html.as_bytes(), &mut written)?;
    if r.write_trajectory {
        tick("trajectory.parquet");
        stopgo_io::write_trajectory(r.trajectory, &dir.join("trajectory.parquet"))?;
        written.push("trajectory.parquet".into());
    }
    if let Some(sc) = r.scenario {
        tick("scenario.toml");
        put("scenario.toml", sc.to_toml().as_bytes(), &mut written)?;
    }
    tick(INDEX);
    let index = index_html(r, paper_exp, &written);
    put(INDEX, index.as_bytes(), &mut written)?;
    tick("done");
    Ok(written)
}

/// The index page; `files` are the files written so far (the only ones it links).
fn index_html(r: &ReportInput, paper_exp: Option<&str>, files: &[String]) -> String {
    let has = |n: &str| files.iter().any(|f| f == n);
    let mut s = String::new();
    s += "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n";
    s += &format!("<title>{}</title>\n", html_escape(&r.title));
    s += "<style>body{font-family:\"DejaVu Sans\",Verdana,Arial,sans-serif;margin:24px;max-width:1300px;color:#111}\
table.metrics{border-collapse:collapse;margin:8px 0 16px 0;font-size:14px}\
table.metrics th,table.metrics td{border:1px solid #bbb;padding:3px 7px;text-align:right}\
table.metrics td:first-child{text-align:left}td.paper,th.paper{background:#eee}\
figure{margin:16px 0}figure img{max-width:100%;border:1px solid #ddd}figcaption{font-size:14px;color:#333}\
</style>\n</head>\n<body>\n";
    s += &format!("<h1>{}</h1>\n", html_escape(&r.title));
    if let Some(sc) = r.scenario {
        s += &format!("<p>{}</p>\n", html_escape(&sc.description));
    }
    s += "<ul>\n";
    for l in r.summary.lines() {
        s += &format!("<li>{}</li>\n", html_escape(l.trim()));
    }
    if let Some(c) = r.collisions {
        s += &format!("<li>collisions: {c}</li>\n");
    }
    s += &format!(
        "<li>braking threshold tau: {} m/s<sup>2</sup></li>\n</ul>\n",
        tables::f(r.analysis.tau_mps2, 3)
    );
    if has(VIEWER) {
        match viewer::ViewerRoad::of_panel(r.panel) {
            Ok(viewer::ViewerRoad::Open(_)) => s += &format!("<p><a href=\"{VIEWER}\">Road viewer</a>: the run animated along the open road, under a window that follows the traffic.</p>\n"),
            _ => s += &format!("<p><a href=\"{VIEWER}\">Ring viewer</a>: the run animated, seen from above (paper figure 2).</p>\n"),
        }
    }
    match paper_exp {
        Some(e) => s += &format!("<h2>Intervals: simulated beside the paper's Experiment {}</h2>\n<p>Grey columns: the paper's Table {}.</p>\n", html_escape(e), paper_table_number(e)),
        None => s += "<h2>Intervals</h2>\n",
    }
    if let (Some(e), Some(ws)) = (
        paper_exp,
        r.analysis
            .intervals
            .iter()
            .find(|m| stopgo_core::analysis::metrics::is_waves_label(&m.label)),
    ) {
        if let Some((pw, _)) = stopgo_core::analysis::paper::waves_and_best(e) {
            s += &format!(
                "<p>The simulated {} starts at the detected wave onset ({:.1} s); the paper's at its first strong wave ({:.0} s). The spans differ, so each row gives both.</p>\n",
                html_escape(&ws.label),
                ws.start_s,
                pw.start_s
            );
        }
    }
    s += &tables::interval_html(r.analysis, paper_exp);
    if let Some(c) = tables::comparison_html(r.analysis, paper_exp) {
        s += "<h2>Waves interval (WS) against the best controlled interval (CA), as in Table 5</h2>\n";
        s += &c;
    }
    s += "<h2>Figures</h2>\n";
    for kind in FigureKind::ALL {
        let (png, svg) = (
            format!("{}.png", kind.name()),
            format!("{}.svg", kind.name()),
        );
        if !has(&png) {
            continue;
        }
        s += &format!(
            "<figure><img src=\"{png}\" alt=\"{}\"><figcaption>{}",
            kind.name(),
            html_escape(kind.caption())
        );
        if has(&svg) {
            s += &format!(" <a href=\"{svg}\">SVG</a>");
        }
        s += "</figcaption></figure>\n";
    }
    s += "<h2>Files</h2>\n<ul>\n";
    for (name, what) in [
        ("tables.md", "interval tables (Markdown)"),
        ("intervals.csv", "interval metrics (CSV)"),
        ("analysis.json", "analysis (JSON)"),
        (
            "trajectory.parquet",
            "trajectory in the data set's columns (Parquet)",
        ),
        ("scenario.toml", "the scenario, every parameter written out"),
        (METRICS_DOC, "how each metric is defined"),
    ] {
        if has(name) {
            s += &format!("<li><a href=\"{name}\">{name}</a>: {what}</li>\n");
        }
    }
    s += "</ul>\n<p>Made by stopgo.";
    if has(METRICS_DOC) {
        s += &format!(" Metric definitions: <a href=\"{METRICS_DOC}\">{METRICS_DOC}</a>.");
    }
    s += "</p>\n</body>\n</html>\n";
    s
}

/// The number of the paper's table of an experiment (A: 2, B: 3, C: 4).
pub(crate) fn paper_table_number(exp: &str) -> &'static str {
    match exp.to_ascii_uppercase().as_str() {
        "A" => "2",
        "B" => "3",
        "C" => "4",
        _ => "?",
    }
}
