//! Figures, the viewer page and report folders, as a user makes them from the CLI.

mod common;

use common::{fails_with, ok};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// A 200 s run of Experiment A (the AV takes over at 126 s), as CSV.
fn experiment_a_run(dir: &Path) -> PathBuf {
    let p = dir.join("a.csv");
    ok(&[
        "run",
        "experiment-a",
        "--duration",
        "200",
        "--out",
        p.to_str().unwrap(),
    ]);
    p
}

struct Png {
    width: u32,
    height: u32,
    rgb: Vec<u8>,
}

fn png(p: &Path) -> Png {
    let img = image::open(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .to_rgb8();
    Png {
        width: img.width(),
        height: img.height(),
        rgb: img.into_raw(),
    }
}

impl Png {
    /// Variance of the grey level over all pixels.
    fn variance(&self) -> f64 {
        let g: Vec<f64> = self
            .rgb
            .chunks(3)
            .map(|c| (c[0] as f64 + c[1] as f64 + c[2] as f64) / 3.0)
            .collect();
        let m = g.iter().sum::<f64>() / g.len() as f64;
        g.iter().map(|x| (x - m).powi(2)).sum::<f64>() / g.len() as f64
    }

    /// Pixels of the AV's red.
    fn red_pixels(&self) -> usize {
        self.rgb
            .chunks(3)
            .filter(|c| c[0] > 190 && c[1] < 50 && c[2] < 50)
            .count()
    }
}

const SIZES: [(&str, u32, u32); 5] = [
    ("trajectories", 1200, 600),
    ("velocity", 1200, 600),
    ("std", 1200, 600),
    ("regions", 1000, 750),
    ("intervals", 1200, 1200),
];

#[test]
fn plot_all_writes_every_figure_as_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    let traj = experiment_a_run(dir.path());
    let out = dir.path().join("figs");
    let printed = ok(&[
        "plot",
        traj.to_str().unwrap(),
        "--kind",
        "all",
        "--out",
        out.to_str().unwrap(),
        "--scenario",
        "experiment-a",
    ]);
    for (name, w, h) in SIZES {
        let p = out.join(format!("{name}.png"));
        assert!(printed.contains(&p.display().to_string()), "{printed}");
        let img = png(&p);
        assert_eq!((img.width, img.height), (w, h), "{name}");
        assert!(
            img.variance() > 100.0,
            "{name} looks blank: {}",
            img.variance()
        );
        let svg = std::fs::read_to_string(out.join(format!("{name}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{name}"
        );
        // Text is drawn as the shipped font's outlines: the SVG needs no font.
        assert!(
            !svg.contains("<text"),
            "{name}: text left to the viewer's fonts"
        );
        assert!(
            svg.contains("<path aria-label=\""),
            "{name}: no text in the SVG"
        );
        assert!(svg.contains(&format!("width=\"{w}\"")), "{name}");
    }
    let svg = std::fs::read_to_string(out.join("velocity.svg")).unwrap();
    assert!(svg.contains("aria-label=\"Time (s)\""));
    assert!(svg.contains("aria-label=\"Velocity (m/s)\"") && svg.contains("rotate(-90)"));
    for name in ["trajectories", "velocity"] {
        let reds = png(&out.join(format!("{name}.png"))).red_pixels();
        assert!(
            reds > 500,
            "{name}: the AV's red is missing ({reds} pixels)"
        );
    }
}

#[test]
fn a_run_without_an_av_has_no_red_in_its_trajectories() {
    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("h.csv");
    ok(&[
        "run",
        "ring-human-22",
        "--duration",
        "60",
        "--out",
        traj.to_str().unwrap(),
    ]);
    let out = dir.path().join("figs");
    ok(&[
        "plot",
        traj.to_str().unwrap(),
        "--kind",
        "trajectories",
        "--out",
        out.to_str().unwrap(),
    ]);
    let img = png(&out.join("trajectories.png"));
    assert!(img.variance() > 100.0);
    assert_eq!(img.red_pixels(), 0);
    assert!(!out.join("velocity.png").exists(), "only the asked figure");
}

#[test]
fn regions_figure_follows_the_controller_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let draw = |sub: &str, extra: &[&str]| {
        let out = dir.path().join(sub);
        let mut args = vec!["plot", "--kind", "regions", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        ok(&args);
        png(&out.join("regions.png"))
    };
    let base = draw("base", &[]);
    let same = draw(
        "same",
        &["--fs-dx0-m", "4.5,5.25,6", "--fs-d-mps2", "1.5,1,0.5"],
    );
    assert_eq!(base.rgb, same.rgb, "the paper's defaults drawn twice");
    let wider = draw("wider", &["--fs-dx0-m", "4.5,5.25,9"]);
    let softer = draw("softer", &["--fs-d-mps2", "1.5,1,0.3"]);
    for (name, other) in [("dx0", &wider), ("d", &softer)] {
        let differing = base
            .rgb
            .chunks(3)
            .zip(other.rgb.chunks(3))
            .filter(|(a, b)| a != b)
            .count();
        assert!(
            differing > 2000,
            "changing {name} changed only {differing} pixels"
        );
    }
    // The shading is the controller's command: a larger third intercept widens
    // the adaptation band, so fewer pixels show the safe region's green.
    let green = |p: &Png| {
        p.rgb
            .chunks(3)
            .filter(|c| c[0] == 26 && c[1] == 150 && c[2] == 80)
            .count()
    };
    assert!(green(&wider) < green(&base));
}

#[test]
fn plot_errors_name_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o");
    let o = out.to_str().unwrap();
    fails_with(
        &["plot", "--kind", "velocity", "--out", o],
        &["needs a trajectory file"],
    );
    fails_with(
        &["plot", "--kind", "regions", "--out", o, "--fs-dx0-m", "4,5"],
        &["--fs-dx0-m", "three"],
    );
    fails_with(
        &[
            "plot",
            "--kind",
            "regions",
            "--out",
            o,
            "--fs-dx0-m",
            "6,5,4",
        ],
        &["--fs-dx0-m", "increasing"],
    );
    fails_with(
        &["plot", "--kind", "regions", "--out", o, "--u-mps", "-1"],
        &["--u-mps"],
    );
    fails_with(&["plot", "missing.csv", "--out", o], &["missing.csv"]);
    fails_with(
        &["view", "missing.parquet", "--out", "x.html"],
        &["missing.parquet"],
    );
}

/// The local files an HTML page links to (href and src), without anchors and URLs.
fn links(html: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for attr in ["href=\"", "src=\""] {
        let mut rest = html;
        while let Some(i) = rest.find(attr) {
            rest = &rest[i + attr.len()..];
            let end = rest.find('"').unwrap();
            let l = &rest[..end];
            if !l.starts_with('#') && !l.contains("://") {
                out.insert(l.to_string());
            }
        }
    }
    out
}

#[test]
fn report_folder_links_only_files_that_exist() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("report-a");
    let printed = ok(&["report", "experiment-a", "--out", out.to_str().unwrap()]);
    assert!(printed.contains("index.html"), "{printed}");
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    let l = links(&index);
    for must in [
        "ring.html",
        "tables.md",
        "intervals.csv",
        "analysis.json",
        "scenario.toml",
        "trajectories.png",
        "velocity.png",
        "std.png",
        "regions.png",
        "intervals.png",
        "intervals.svg",
    ] {
        assert!(l.contains(must), "index does not link {must}: {l:?}");
    }
    for f in &l {
        assert!(out.join(f).is_file(), "index links {f}, which is not there");
    }
    assert!(!l.contains("trajectory.parquet"), "not asked for");
    // The paper's numbers beside the simulated ones: Table 2's waves row and Table 5's layout.
    assert!(
        index.contains("class=\"paper\">3.31<"),
        "paper's waves std missing"
    );
    assert!(
        index.contains("paper (WS = Waves start"),
        "Table 5 row missing"
    );
    let md = std::fs::read_to_string(out.join("tables.md")).unwrap();
    assert!(md.contains("Autonomy 8.00m/s"));
    assert!(png(&out.join("velocity.png")).red_pixels() > 500);
}

#[test]
fn run_plots_writes_a_report_with_the_trajectory_when_asked() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let printed = ok(&[
        "run",
        "ring-human-21",
        "--duration",
        "60",
        "--plots",
        out.to_str().unwrap(),
    ]);
    assert!(printed.contains("report:"), "{printed}");
    let l = links(&std::fs::read_to_string(out.join("index.html")).unwrap());
    for f in &l {
        assert!(out.join(f).is_file(), "{f}");
    }
    assert!(l.contains("std.png"));
    let with = dir.path().join("t");
    ok(&[
        "report",
        "ring-human-21",
        "--duration",
        "30",
        "--trajectory",
        "--out",
        with.to_str().unwrap(),
    ]);
    let l = links(&std::fs::read_to_string(with.join("index.html")).unwrap());
    assert!(l.contains("trajectory.parquet"));
    assert!(with.join("trajectory.parquet").is_file());
}

#[test]
fn view_writes_one_self_contained_page() {
    let dir = tempfile::tempdir().unwrap();
    let traj = experiment_a_run(dir.path());
    let page = dir.path().join("ring.html");
    let printed = ok(&[
        "view",
        traj.to_str().unwrap(),
        "--out",
        page.to_str().unwrap(),
        "--title",
        "Experiment A, 200 s",
    ]);
    assert!(printed.contains("21 vehicles, 6001 frames"), "{printed}");
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(html.contains("Experiment A, 200 s"));
    assert!(!html.contains("__STOPGO_"));
    assert!(
        !html.contains("<script src") && !html.contains("<link"),
        "no external resources"
    );
    assert!(
        !html.contains("http://") && !html.contains("https://"),
        "no network"
    );
    assert!(links(&html).is_empty(), "{:?}", links(&html));
}

/// A recorded-style file: a simulated run cut down to the data set's own
/// columns (no role, no ring_position), so positions come from cam_distance.
fn recorded_style(dir: &Path) -> PathBuf {
    let sim = dir.join("sim.csv");
    ok(&[
        "run",
        "ring-human-22",
        "--duration",
        "90",
        "--out",
        sim.to_str().unwrap(),
    ]);
    // The data set's own columns come first in stopgo's files; the last four are stopgo's.
    let cols = &stopgo_core::trajectory::COLUMNS;
    let keep = &cols[..cols.len() - 4];
    assert_eq!(keep.last(), Some(&"obd_fuel_rate"));
    let mut rd = csv::Reader::from_path(&sim).unwrap();
    let h = rd.headers().unwrap().clone();
    let idx: Vec<usize> = keep
        .iter()
        .map(|k| h.iter().position(|c| c == *k).unwrap())
        .collect();
    let out = dir.join("recorded.csv");
    let mut w = csv::Writer::from_path(&out).unwrap();
    w.write_record(keep).unwrap();
    for r in rd.records() {
        let r = r.unwrap();
        w.write_record(idx.iter().map(|&i| &r[i])).unwrap();
    }
    w.flush().unwrap();
    out
}

#[test]
fn recorded_files_without_stopgo_columns_plot_and_view() {
    let dir = tempfile::tempdir().unwrap();
    let rec = recorded_style(dir.path());
    let figs = dir.path().join("figs");
    ok(&[
        "plot",
        rec.to_str().unwrap(),
        "--out",
        figs.to_str().unwrap(),
        "--ring-length-m",
        "260",
    ]);
    for (name, w, h) in SIZES {
        let img = png(&figs.join(format!("{name}.png")));
        assert_eq!((img.width, img.height), (w, h));
        assert!(img.variance() > 100.0, "{name}");
    }
    let page = dir.path().join("ring.html");
    let printed = ok(&[
        "view",
        rec.to_str().unwrap(),
        "--out",
        page.to_str().unwrap(),
        "--ring-length-m",
        "260",
    ]);
    assert!(printed.contains("22 vehicles, 2701 frames"), "{printed}");
    // The file has no role column: no red until a vehicle is named the AV.
    assert_eq!(png(&figs.join("trajectories.png")).red_pixels(), 0);
    let marked = dir.path().join("marked");
    ok(&[
        "plot",
        rec.to_str().unwrap(),
        "--kind",
        "trajectories",
        "--out",
        marked.to_str().unwrap(),
        "--av",
        "21",
    ]);
    assert!(png(&marked.join("trajectories.png")).red_pixels() > 500);
    fails_with(
        &[
            "view",
            rec.to_str().unwrap(),
            "--out",
            page.to_str().unwrap(),
            "--av",
            "99",
        ],
        &["--av", "no vehicle 99"],
    );
}
