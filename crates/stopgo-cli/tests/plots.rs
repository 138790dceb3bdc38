//! Figures, the viewer page and report folders, as a user makes them from the CLI.

mod common;

use common::{fails_with, ok, write};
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

    /// Pixels of exactly this colour.
    fn pixels_of(&self, rgb: [u8; 3]) -> usize {
        self.rgb.chunks(3).filter(|c| *c == rgb).count()
    }

    /// Pixels of the AV's colour (#0040ff, the viewer's too).
    fn av_pixels(&self) -> usize {
        self.rgb
            .chunks(3)
            .filter(|c| c[0] < 50 && c[1] < 110 && c[2] > 200)
            .count()
    }

    /// Share of the pixels in the rectangle (x0, y0)-(x1, y1) darker than `grey` in every channel.
    fn dark_share(&self, (x0, y0, x1, y1): (u32, u32, u32, u32), grey: u8) -> f64 {
        let mut dark = 0usize;
        for y in y0..y1 {
            for x in x0..x1 {
                let i = ((y * self.width + x) * 3) as usize;
                if self.rgb[i..i + 3].iter().all(|c| *c < grey) {
                    dark += 1;
                }
            }
        }
        dark as f64 / ((x1 - x0) * (y1 - y0)) as f64
    }
}

/// Each `<text>` of an SVG: its anchor point in the figure's pixels (the
/// translation plus x and y) and its text.
fn svg_texts(svg: &str) -> Vec<(f64, f64, String)> {
    svg.split("<text ")
        .skip(1)
        .map(|t| {
            let attr = |name: &str| -> f64 {
                t.split(&format!(" {name}=\""))
                    .nth(1)
                    .unwrap()
                    .split('"')
                    .next()
                    .unwrap()
                    .parse()
                    .unwrap()
            };
            let tr = t.split("translate(").nth(1).unwrap();
            let nums: Vec<f64> = tr
                .split([' ', ')'])
                .take(2)
                .map(|x| x.parse().unwrap())
                .collect();
            let body = t
                .split_once('>')
                .unwrap()
                .1
                .split("</text>")
                .next()
                .unwrap();
            (nums[0] + attr("x"), nums[1] + attr("y"), body.to_string())
        })
        .collect()
}

/// The points of each `<polyline>` of an SVG, with its stroke colour (#RRGGBB, upper case).
fn svg_polylines(svg: &str) -> Vec<(String, Vec<(f64, f64)>)> {
    svg.split("<polyline ")
        .skip(1)
        .map(|t| {
            let stroke = t
                .split("stroke=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap();
            let pts = t
                .split("points=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap();
            let pts = pts
                .split_whitespace()
                .map(|p| {
                    let (x, y) = p.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect();
            (stroke.to_ascii_uppercase(), pts)
        })
        .collect()
}

/// The y of the text `label` in an SVG.
fn text_y(svg: &str, label: &str) -> f64 {
    svg_texts(svg)
        .into_iter()
        .find(|t| t.2 == label)
        .unwrap_or_else(|| panic!("no text {label}"))
        .1
}

const SIZES: [(&str, u32, u32); 8] = [
    ("trajectories", 1200, 600),
    ("spacetime", 1200, 600),
    ("velocity", 1200, 600),
    ("std", 1200, 600),
    ("fuel-braking", 1200, 800),
    ("av-control", 1200, 750),
    ("regions", 1000, 750),
    ("intervals", 1200, 1300),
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
        // Text is real text in the shipped font, embedded: searchable, and it
        // needs no system font.
        assert!(svg.contains("<text "), "{name}: no text in the SVG");
        assert!(
            svg.contains(
                "@font-face{font-family:\"stopgo-dejavu-sans\";src:url(data:font/ttf;base64,"
            ),
            "{name}: the font is not embedded"
        );
        assert!(svg.contains(&format!("width=\"{w}\"")), "{name}");
    }
    let svg = std::fs::read_to_string(out.join("velocity.svg")).unwrap();
    assert!(svg.contains(">Time (s)</text>"));
    assert!(svg.contains(">Velocity (m/s)</text>") && svg.contains("rotate(-90)"));
    for name in ["trajectories", "velocity"] {
        let av = png(&out.join(format!("{name}.png"))).av_pixels();
        assert!(av > 500, "{name}: the AV's colour is missing ({av} pixels)");
    }
    assert!(
        !out.join("pi.png").exists(),
        "Experiment A runs FollowerStopper"
    );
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
    assert_eq!(img.av_pixels(), 0);
    assert!(!out.join("velocity.png").exists(), "only the asked figure");
    // All figures of an all-human run: no controller's figure.
    let all = dir.path().join("all");
    ok(&[
        "plot",
        traj.to_str().unwrap(),
        "--out",
        all.to_str().unwrap(),
        "--scenario",
        "ring-human-22",
    ]);
    assert!(all.join("std.png").exists());
    for own in ["regions", "pi", "av-control"] {
        assert!(
            !all.join(format!("{own}.png")).exists(),
            "{own} drawn for an all-human run"
        );
    }
    // Without a scenario the controller is unknown; without an AV there is none.
    let bare = dir.path().join("bare");
    ok(&[
        "plot",
        traj.to_str().unwrap(),
        "--out",
        bare.to_str().unwrap(),
    ]);
    assert!(!bare.join("regions.png").exists());
}

#[test]
fn experiment_c_reports_the_pi_figure_and_no_follower_stopper_figure() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c");
    ok(&[
        "report",
        "experiment-c",
        "--duration",
        "260",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(out.join("pi.png").is_file() && out.join("pi.svg").is_file());
    assert!(
        !out.join("regions.png").exists(),
        "FollowerStopper's figure in a PI run"
    );
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    let l = links(&index);
    assert!(l.contains("pi.png") && !l.contains("regions.png"), "{l:?}");
    // The PI figure is drawn from the controller's parameters: g_l and g_u marked.
    let svg = std::fs::read_to_string(out.join("pi.svg")).unwrap();
    assert!(svg.contains(" g_l = 7 m</text>") && svg.contains(" g_u = 30 m</text>"));
}

#[test]
fn legends_sit_above_the_data() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    ok(&["report", "experiment-a", "--out", out.to_str().unwrap()]);
    let read = |n: &str| std::fs::read_to_string(out.join(format!("{n}.svg"))).unwrap();
    // The highest point of the data (polylines of more than two points) lies
    // under the legend's text (SVG y grows downwards).
    for (fig, legend) in [
        ("std", "instantaneous std"),
        ("trajectories", "AV"),
        ("velocity", "interval mean"),
    ] {
        let svg = read(fig);
        let top = svg_polylines(&svg)
            .into_iter()
            .filter(|(_, p)| p.len() > 2)
            .flat_map(|(_, p)| p.into_iter().map(|q| q.1))
            .fold(f64::MAX, f64::min);
        let y = text_y(&svg, legend);
        assert!(y + 8.0 < top, "{fig}: legend at {y}, data up to {top}");
    }
    // Intervals: the legend above every bar label.
    let svg = read("intervals");
    let legend = text_y(&svg, "simulated");
    let lowest_label = svg_texts(&svg)
        .into_iter()
        .filter(|t| t.2.parse::<f64>().is_ok())
        .map(|t| t.1)
        .fold(f64::MAX, f64::min);
    assert!(
        legend + 8.0 < lowest_label,
        "legend {legend}, labels from {lowest_label}"
    );
}

#[test]
fn interval_starts_are_purple_dashed_lines_apart_from_the_grid() {
    let dir = tempfile::tempdir().unwrap();
    let traj = experiment_a_run(dir.path());
    let out = dir.path().join("f");
    ok(&[
        "plot",
        traj.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--scenario",
        "experiment-a",
        "--kind",
        "velocity",
    ]);
    let svg = std::fs::read_to_string(out.join("velocity.svg")).unwrap();
    // Exp. start at 0 (the axis), Waves start at the onset, Autonomy 6.50m/s at 126 s.
    let mut xs: Vec<f64> = svg_polylines(&svg)
        .into_iter()
        .filter(|(c, p)| c == "#8232AA" && p.len() == 2 && p[0].0 == p[1].0 && p[0].1 != p[1].1)
        .map(|(_, p)| p[0].0)
        .collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    assert_eq!(
        xs.len(),
        2,
        "one dashed line per interval start after 0: {xs:?}"
    );
    for label in [" Waves start", " Autonomy 6.50m/s"] {
        assert!(
            svg.contains(&format!(
                "fill=\"#8232AA\" fill-opacity=\"1\">{label}</text>"
            )),
            "{label}"
        );
    }
}

#[test]
fn small_faults_of_the_figures_and_files() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("b");
    ok(&["report", "experiment-b", "--out", out.to_str().unwrap()]);
    // The set point in the regions title, rounded.
    let regions = std::fs::read_to_string(out.join("regions.svg")).unwrap();
    assert!(regions.contains("U = 6.26 m/s</text>"), "regions title");
    // The colour bar's title clears its top tick label by more than a line.
    let title = text_y(&regions, "v_cmd (m/s)");
    let ticks = svg_texts(&regions)
        .into_iter()
        .filter(|t| t.0 > 850.0 && t.2.parse::<f64>().is_ok())
        .map(|t| t.1)
        .fold(f64::MAX, f64::min);
    assert!(
        ticks - title > 20.0,
        "bar title at {title}, top tick at {ticks}"
    );
    // The top of the std axis is labelled: some tick label is above the largest std.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("analysis.json")).unwrap()).unwrap();
    let max_std = json["max_inst_std_mps"].as_f64().unwrap();
    let std_svg = std::fs::read_to_string(out.join("std.svg")).unwrap();
    let top_tick = svg_texts(&std_svg)
        .into_iter()
        .filter(|t| t.2.contains('.'))
        .filter_map(|t| t.2.parse::<f64>().ok())
        .fold(0.0, f64::max);
    assert!(
        top_tick >= max_std,
        "top tick {top_tick} under the largest std {max_std}"
    );
    // analysis.json: the scenario, its seed, collisions and the paper's numbers.
    assert_eq!(json["scenario"], "experiment-b");
    assert_eq!(json["seed"], 1);
    assert_eq!(json["collisions"], 0);
    assert_eq!(
        json["paper_table5"]["percent"]["fuel_l_per_100km"],
        serde_json::json!(-22.1)
    );
    let waves = json["intervals"]
        .as_array()
        .unwrap()
        .iter()
        .find(|i| i["label"] == "Waves start")
        .unwrap();
    assert_eq!(waves["paper"]["start_s"], serde_json::json!(55.0));
    // The last interval ends where the run does, not 1 µs later.
    let last = json["intervals"]
        .as_array()
        .unwrap()
        .last()
        .unwrap()
        .clone();
    assert_eq!(last["end_s"], serde_json::json!(409.0), "{last}");
    let csv = std::fs::read_to_string(out.join("intervals.csv")).unwrap();
    assert!(csv.lines().last().unwrap().contains(",300,409,"), "{csv}");
    // The index links the metric definitions it names, and they are in the folder.
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(links(&index).contains("metrics.md"));
    assert!(std::fs::read_to_string(out.join("metrics.md"))
        .unwrap()
        .starts_with("# Metrics"));
    // Both spans of each interval, in the figure and the index.
    let iv = std::fs::read_to_string(out.join("intervals.svg")).unwrap();
    assert!(
        iv.contains("(paper 55-112 s)</text>"),
        "paper span in intervals.svg"
    );
    assert!(
        index.contains("<td class=\"paper\">55-112 s</td>"),
        "paper span in the index"
    );
    // The humans' lines stay grey: little of the plot is near black.
    let dark = png(&out.join("trajectories.png")).dark_share((100, 120, 1150, 520), 100);
    assert!(dark < 0.01, "{:.1} % of the plot near black", dark * 100.0);
}

#[test]
fn fuel_braking_marks_every_braking_event_in_its_vehicles_row() {
    let dir = tempfile::tempdir().unwrap();
    let traj = experiment_a_run(dir.path());
    let out = dir.path().join("fb");
    ok(&[
        "plot",
        traj.to_str().unwrap(),
        "--kind",
        "fuel-braking",
        "--scenario",
        "experiment-a",
        "--out",
        out.to_str().unwrap(),
    ]);
    let svg = std::fs::read_to_string(out.join("fuel-braking.svg")).unwrap();
    let legend = svg_texts(&svg)
        .into_iter()
        .map(|t| t.2)
        .find(|t| t.starts_with("braking event"))
        .expect("braking legend");
    let n: usize = legend
        .rsplit(", ")
        .next()
        .unwrap()
        .trim_end_matches(" in all")
        .parse()
        .unwrap();
    assert!(n > 20, "waves brake often: {legend}");
    // One short vertical mark per event: the humans' red, the AV's blue.
    let marks = |colour: &str| {
        svg_polylines(&svg)
            .into_iter()
            .filter(|(c, p)| c == colour && p.len() == 2 && p[0].0 == p[1].0)
            .count()
    };
    let (human, av) = (marks("#DC0000"), marks("#0040FF"));
    // (the legend's swatch is one more red mark)
    assert_eq!(
        human + av,
        n + 1,
        "{human} human and {av} AV marks for {n} events"
    );
    assert!(human > 0);
    // The mean fuel rate is drawn, and the AV's.
    assert!(svg.contains(">mean fuel rate over vehicles</text>"));
    assert!(svg_polylines(&svg)
        .iter()
        .any(|(c, p)| c == "#000000" && p.len() > 100));
}

#[test]
fn regions_show_the_avs_own_path_while_follower_stopper_drives() {
    let dir = tempfile::tempdir().unwrap();
    let traj = experiment_a_run(dir.path());
    // The samples the path is drawn from: the AV's rows under FollowerStopper with a gap.
    let mut rd = csv::Reader::from_path(&traj).unwrap();
    let h = rd.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let (role, ctrl, gap) = (col("role"), col("controller"), col("cam_leader_gap"));
    let mut want = 0usize;
    for r in rd.records() {
        let r = r.unwrap();
        if &r[role] == "av"
            && &r[ctrl] == "follower-stopper"
            && r[gap].parse::<f64>().is_ok_and(f64::is_finite)
        {
            want += 1;
        }
    }
    assert!(want > 1000, "FollowerStopper drives from 126 s: {want}");
    let out = dir.path().join("rg");
    ok(&[
        "plot",
        traj.to_str().unwrap(),
        "--kind",
        "regions",
        "--scenario",
        "experiment-a",
        "--out",
        out.to_str().unwrap(),
    ]);
    let svg = std::fs::read_to_string(out.join("regions.svg")).unwrap();
    assert!(
        svg.contains(&format!("under FollowerStopper, {want} samples</text>")),
        "{want} samples"
    );
    let path: Vec<(f64, f64)> = svg_polylines(&svg)
        .into_iter()
        .filter(|(c, _)| c == "#0040FF")
        .flat_map(|(_, p)| p)
        .collect();
    assert!(path.len() > 500, "{} points of the AV's path", path.len());
    // Without FollowerStopper (a recording without the controller column) there is no path.
    let human = dir.path().join("h.csv");
    ok(&[
        "run",
        "ring-human-22",
        "--duration",
        "30",
        "--out",
        human.to_str().unwrap(),
    ]);
    let out2 = dir.path().join("rh");
    ok(&[
        "plot",
        human.to_str().unwrap(),
        "--kind",
        "regions",
        "--out",
        out2.to_str().unwrap(),
    ]);
    let svg = std::fs::read_to_string(out2.join("regions.svg")).unwrap();
    assert!(!svg.contains("under FollowerStopper,"));
}

#[test]
fn av_control_draws_the_trajectorys_command_and_set_point() {
    let dir = tempfile::tempdir().unwrap();
    let traj = experiment_a_run(dir.path());
    // The file's v_cmd and u: the AV's under FollowerStopper (U = 6.5 m/s from 126 s), empty for humans.
    let mut rd = csv::Reader::from_path(&traj).unwrap();
    let h = rd.headers().unwrap().clone();
    let col = |n: &str| {
        h.iter()
            .position(|c| c == n)
            .unwrap_or_else(|| panic!("no column {n}"))
    };
    let (role, ctrl, t, vcmd, u) = (
        col("role"),
        col("controller"),
        col("timestamp"),
        col("v_cmd"),
        col("u"),
    );
    let mut commanded = 0;
    for r in rd.records() {
        let r = r.unwrap();
        if &r[role] == "human" || &r[ctrl] == "human" {
            assert!(r[vcmd].is_empty() && r[u].is_empty(), "{r:?}");
        } else {
            let time: f64 = r[t].parse().unwrap();
            assert!(time >= 126.0 - 1e-6, "{r:?}");
            assert!(r[vcmd].parse::<f64>().unwrap() >= 0.0);
            assert!((r[u].parse::<f64>().unwrap() - 6.5).abs() < 1e-9, "{r:?}");
            commanded += 1;
        }
    }
    assert!(commanded > 1000);
    let out = dir.path().join("av");
    ok(&[
        "plot",
        traj.to_str().unwrap(),
        "--kind",
        "av-control",
        "--scenario",
        "experiment-a",
        "--out",
        out.to_str().unwrap(),
    ]);
    let svg = std::fs::read_to_string(out.join("av-control.svg")).unwrap();
    let lines = svg_polylines(&svg);
    // Interval starts: 43.9 s (onset) and 126 s, in each panel.
    let mut marks: Vec<f64> = lines
        .iter()
        .filter(|(c, p)| c == "#8232AA" && p.len() == 2 && p[0].0 == p[1].0)
        .map(|(_, p)| p[0].0)
        .collect();
    marks.sort_by(f64::total_cmp);
    marks.dedup();
    assert_eq!(marks.len(), 2, "{marks:?}");
    // The command (orange) starts where FollowerStopper does: at the 126 s mark.
    let cmd: Vec<(f64, f64)> = lines
        .iter()
        .filter(|(c, p)| c == "#E68200" && p.len() > 2)
        .flat_map(|(_, p)| p.clone())
        .collect();
    assert!(cmd.len() > 100, "{} points of v_cmd", cmd.len());
    let first = cmd.iter().map(|p| p.0).fold(f64::MAX, f64::min);
    assert!(
        (first - marks[1]).abs() < 2.0,
        "v_cmd from x {first}, control from {}",
        marks[1]
    );
}

#[test]
fn view_frames_writes_a_film_of_the_ring() {
    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("a.csv");
    ok(&[
        "run",
        "experiment-a",
        "--duration",
        "20",
        "--out",
        traj.to_str().unwrap(),
    ]);
    let frames = dir.path().join("film");
    let printed = ok(&[
        "view",
        traj.to_str().unwrap(),
        "--out",
        dir.path().join("a.html").to_str().unwrap(),
        "--frames",
        frames.to_str().unwrap(),
        "--fps",
        "5",
        "--film-speed",
        "2",
    ]);
    // 20 s at 2 s of run per s of film, 5 frames a second: 50 frames and the first.
    let mut names: Vec<String> = std::fs::read_dir(&frames)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".png"))
        .collect();
    names.sort();
    assert_eq!(names.len(), 51, "{printed}");
    assert_eq!(names[0], "frame-00000.png");
    assert_eq!(names[50], "frame-00050.png");
    let first = png(&frames.join("frame-00000.png"));
    assert_eq!((first.width, first.height), (600, 600));
    assert!(first.av_pixels() > 20, "the AV outlined");
    // Cars move between frames.
    let last = png(&frames.join("frame-00050.png"));
    assert_ne!(first.rgb, last.rgb);
    let has_ffmpeg = std::process::Command::new("ffmpeg")
        .arg("-version")
        .output()
        .is_ok();
    assert_eq!(frames.join("ring.mp4").is_file(), has_ffmpeg, "{printed}");
    fails_with(
        &[
            "view",
            traj.to_str().unwrap(),
            "--out",
            dir.path().join("b.html").to_str().unwrap(),
            "--frames",
            frames.to_str().unwrap(),
            "--fps",
            "0",
        ],
        &["--fps"],
    );
}

#[test]
fn scale_draws_larger_pngs() {
    let dir = tempfile::tempdir().unwrap();
    let traj = experiment_a_run(dir.path());
    let out = dir.path().join("s");
    ok(&[
        "plot",
        traj.to_str().unwrap(),
        "--kind",
        "std",
        "--scale",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    let img = png(&out.join("std.png"));
    assert_eq!((img.width, img.height), (3600, 1800));
    assert!(img.variance() > 100.0);
    fails_with(
        &[
            "plot",
            traj.to_str().unwrap(),
            "--scale",
            "0",
            "--out",
            out.to_str().unwrap(),
        ],
        &["--scale"],
    );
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
        "spacetime.png",
        "metrics.md",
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
        index.contains("<td>paper (Table 5 as printed)</td><td>Waves start (79-126 s)</td><td>Autonomy 7.50m/s (292-347 s)</td><td>3.31</td><td>0.64</td><td>-80.8</td>"),
        "Table 5 row missing"
    );
    let md = std::fs::read_to_string(out.join("tables.md")).unwrap();
    assert!(md.contains("Autonomy 8.00m/s"));
    assert!(png(&out.join("velocity.png")).av_pixels() > 500);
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

#[test]
fn view_titles_the_page_with_the_runs_scenario_seed_and_experiment() {
    let dir = tempfile::tempdir().unwrap();
    let traj = experiment_a_run(dir.path());
    let page = dir.path().join("a.html");
    let title = |extra: &[&str]| -> String {
        let mut args = vec![
            "view",
            traj.to_str().unwrap(),
            "--out",
            page.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        ok(&args);
        let html = std::fs::read_to_string(&page).unwrap();
        let i = html.find("<title>").unwrap() + "<title>".len();
        html[i..i + html[i..].find("</title>").unwrap()].to_string()
    };
    // Not the file's stem ("a"): the exp_id's scenario (a built-in), its seed, the paper's experiment.
    assert_eq!(
        title(&[]),
        "experiment-a, seed 1 (the paper's Experiment A)"
    );
    assert!(title(&["--scenario", "experiment-a"]).starts_with("experiment-a, seed 1 (the paper"));
    assert_eq!(title(&["--title", "mine"]), "mine");
}

/// The float32 array `key` of a viewer page's data.
fn page_series(html: &str, key: &str) -> Vec<f32> {
    use base64::Engine as _;
    let tag = "id=\"stopgo-data\">";
    let start = html.find(tag).unwrap() + tag.len();
    let end = start + html[start..].find("</script>").unwrap();
    let v: serde_json::Value = serde_json::from_str(&html[start..end]).unwrap();
    base64::engine::general_purpose::STANDARD
        .decode(v[key].as_str().unwrap())
        .unwrap()
        .chunks(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

#[test]
fn view_derives_missing_velocities_from_distances_or_refuses_the_file() {
    // The corpus's good file with every cam_velocity empty: the speeds come from
    // cam_distance, as in `analyze`, and the page holds no NaN.
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/bad_inputs/traj/ok.csv"),
    )
    .unwrap();
    let mut lines = good.lines();
    let header = lines.next().unwrap();
    let col = header.split(',').position(|c| c == "cam_velocity").unwrap();
    let mut body = format!("{header}\n");
    for l in lines {
        let mut cells: Vec<&str> = l.split(',').collect();
        cells[col] = "";
        body.push_str(&cells.join(","));
        body.push('\n');
    }
    let traj = write(dir.path(), "no-velocity.csv", &body);
    let page = dir.path().join("ring.html");
    ok(&["view", &traj, "--out", page.to_str().unwrap()]);
    let html = std::fs::read_to_string(&page).unwrap();
    let v = page_series(&html, "velocity_mps");
    assert_eq!(v.len(), 30);
    assert!(v.iter().all(|x| (x - 6.0).abs() < 1e-3), "{v:?}");
    assert!(page_series(&html, "inst_std_mps")
        .iter()
        .all(|x| x.is_finite()));
    let analyzed = ok(&["analyze", &traj]);
    assert!(
        analyzed.contains("derived from cam_distance: 30 velocity"),
        "{analyzed}"
    );
    // Where no distance gives a speed either, both refuse the file, naming the column.
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/bad_inputs/traj");
    let none = corpus.join("no-derivable-speed.csv");
    let none = none.to_str().unwrap();
    let out = dir.path().join("none.html");
    fails_with(
        &["view", none, "--out", out.to_str().unwrap()],
        &["no-derivable-speed.csv", "cam_velocity"],
    );
    fails_with(
        &["analyze", none],
        &["no-derivable-speed.csv", "cam_velocity"],
    );
    assert!(!out.exists());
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
    // The data set's own columns come first in stopgo's files; the last seven are stopgo's.
    let cols = &stopgo_core::observe::trajectory::COLUMNS;
    let keep = &cols[..cols.len() - 7];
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
        if name == "regions" || name == "av-control" {
            // No AV in the file: no controller, so no controller's figure.
            assert!(!figs.join(format!("{name}.png")).exists(), "{name}");
            continue;
        }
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
    // The file has no role column: no AV colour until a vehicle is named the AV.
    assert_eq!(png(&figs.join("trajectories.png")).av_pixels(), 0);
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
    assert!(png(&marked.join("trajectories.png")).av_pixels() > 500);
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

/// The figures' first series colour (BAND_BLUE).
const SERIES_BLUE: [u8; 3] = [30, 80, 220];

/// The centres (cx, cy) of the SVG's markers in the first series colour.
fn markers(svg: &str) -> Vec<(f64, f64)> {
    stopgo_report::figures::sweep::svg_markers(svg, SERIES_BLUE)
}

/// Mean of `velocity_std_mps` per `human.model.vm_mps`, from a sweep CSV, by increasing vm.
fn std_means(csv_path: &Path) -> Vec<(f64, f64, usize)> {
    let mut rd = csv::Reader::from_path(csv_path).unwrap();
    let h = rd.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let (vm, sd) = (col("human.model.vm_mps"), col("velocity_std_mps"));
    let mut by: Vec<(f64, f64, usize)> = Vec::new();
    for r in rd.records() {
        let r = r.unwrap();
        let (x, y): (f64, f64) = (r[vm].parse().unwrap(), r[sd].parse().unwrap());
        match by.iter_mut().find(|p| p.0 == x) {
            Some(p) => {
                p.1 += y;
                p.2 += 1;
            }
            None => by.push((x, y, 1)),
        }
    }
    by.sort_by(|a, b| a.0.total_cmp(&b.0));
    by.into_iter()
        .map(|(x, s, n)| (x, s / n as f64, n))
        .collect()
}

#[test]
fn plot_sweep_draws_the_metric_against_the_parameter() {
    let dir = tempfile::tempdir().unwrap();
    let spec = write(
        dir.path(),
        "spec.toml",
        "scenario = \"ring-human-22\"\nseeds = [1, 2, 3]\n[set]\nduration_s = 30.0\n\
         [grid]\n\"human.model.vm_mps\" = [9.0, 10.0]\n",
    );
    let runs = dir.path().join("runs.csv");
    let runs_pq = dir.path().join("runs.parquet");
    for out in [&runs, &runs_pq] {
        ok(&[
            "sweep",
            &spec,
            "--threads",
            "2",
            "--out",
            out.to_str().unwrap(),
        ]);
    }
    let draw = |file: &Path, sub: &str, extra: &[&str]| {
        let out = dir.path().join(sub);
        let mut args = vec![
            "plot",
            file.to_str().unwrap(),
            "--kind",
            "sweep",
            "--x",
            "human.model.vm_mps",
            "--y",
            "velocity_std_mps",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        (ok(&args), out)
    };
    // 30 s form no waves: the only interval is "Exp. start", taken without --interval.
    let (printed, out) = draw(&runs, "figs", &[]);
    let stem = "sweep-velocity_std_mps-vs-human.model.vm_mps";
    let png_path = out.join(format!("{stem}.png"));
    assert!(
        printed.contains(&png_path.display().to_string()),
        "{printed}"
    );
    let img = png(&png_path);
    assert_eq!((img.width, img.height), (1000, 650));
    assert!(img.variance() > 100.0, "blank: {}", img.variance());
    assert!(
        img.pixels_of(SERIES_BLUE) > 300,
        "no line in the series colour"
    );
    let svg = std::fs::read_to_string(out.join(format!("{stem}.svg"))).unwrap();
    for t in [
        ">human.model.vm (m/s)</text>",
        ">velocity_std (m/s)</text>",
        "mean over 3 seeds",
        "interval Exp. start",
    ] {
        assert!(svg.contains(t), "{t} not in the SVG");
    }
    // One marker per x, left to right, the higher mean higher on the page.
    let means = std_means(&runs);
    assert_eq!(
        means.iter().map(|m| (m.0, m.2)).collect::<Vec<_>>(),
        [(9.0, 3), (10.0, 3)]
    );
    let m = markers(&svg);
    assert_eq!(m.len(), 2, "{m:?}");
    assert!(m[0].0 < m[1].0);
    assert_eq!(
        m[1].1 < m[0].1,
        means[1].1 > means[0].1,
        "{m:?} for {means:?}"
    );
    // The same rows from Parquet draw the same figure; naming the interval puts it in the name.
    let (_, out_pq) = draw(&runs_pq, "figs-pq", &["--interval", "Exp. start"]);
    let named = out_pq.join(format!("{stem}-exp-start.png"));
    assert_eq!(png(&named).rgb, img.rgb);
    assert!(out_pq.join(format!("{stem}-exp-start.svg")).is_file());
}

#[test]
fn plot_sweep_errors_name_the_file_the_option_and_the_choices() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("o");
    let o = o.to_str().unwrap();
    // A hand-written sweep file: a text parameter, and two intervals per run.
    let metrics = "0,10,6,1.5,20,3,1600,,0";
    let mut body = String::from(
        "run,seed,human.model.vm_mps,label,interval,start_s,end_s,mean_velocity_mps,\
         velocity_std_mps,fuel_l_per_100km,braking_events_per_veh_km,throughput_veh_per_h,\
         onset_s,collisions\n",
    );
    for (run, vm, label) in [(0, 9, "a"), (1, 10, "b")] {
        for interval in ["A", "B"] {
            body += &format!("{run},1,{vm},{label},{interval},{metrics}\n");
        }
    }
    let file = write(dir.path(), "runs.csv", &body);
    let sweep = |extra: &[&str], needles: &[&str]| {
        let mut args = vec!["plot", file.as_str(), "--kind", "sweep", "--out", o];
        args.extend_from_slice(extra);
        let mut needles = needles.to_vec();
        needles.push("runs.csv");
        fails_with(&args, &needles);
    };
    let y = ["--y", "velocity_std_mps", "--interval", "A"];
    sweep(
        &[&["--x", "bogus"], &y[..]].concat(),
        &[
            "--x",
            "unknown parameter `bogus`",
            "`human.model.vm_mps`, `label`",
        ],
    );
    sweep(
        &[&["--x", "label"], &y[..]].concat(),
        &["--x", "`label` is not numeric", "`human.model.vm_mps`"],
    );
    sweep(&y, &["--x", "name the parameter"]);
    sweep(
        &["--x", "human.model.vm_mps", "--y", "speed"],
        &["--y", "unknown metric `speed`", "`velocity_std_mps`"],
    );
    sweep(
        &["--x", "human.model.vm_mps", "--interval", "A"],
        &["--y", "name the metric"],
    );
    sweep(
        &["--x", "human.model.vm_mps", "--y", "velocity_std_mps"],
        &["--interval", "2 intervals", "`A`, `B`"],
    );
    sweep(
        &[
            "--x",
            "human.model.vm_mps",
            "--y",
            "velocity_std_mps",
            "--interval",
            "C",
        ],
        &["--interval", "no rows for interval `C`", "`A`, `B`"],
    );
    sweep(
        &[
            "--x",
            "human.model.vm_mps",
            "--y",
            "onset_s",
            "--interval",
            "A",
        ],
        &["--y", "no value"],
    );
    fails_with(
        &[
            "plot",
            file.as_str(),
            "--kind",
            "sweep",
            "--x",
            "human.model.vm_mps",
            "--y",
            "velocity_std_mps",
            "--scenario",
            "experiment-a",
            "--out",
            o,
        ],
        &["--kind sweep", "--scenario"],
    );
    fails_with(
        &[
            "plot", "--kind", "sweep", "--x", "a", "--y", "b", "--out", o,
        ],
        &["--kind sweep", "sweep file"],
    );
    // A sweep file is not a trajectory, nor a trajectory a sweep file.
    fails_with(
        &["plot", file.as_str(), "--kind", "std", "--out", o],
        &["runs.csv", "is a sweep file", "--kind sweep"],
    );
    let traj = dir.path().join("t.csv");
    ok(&[
        "run",
        "ring-human-22",
        "--duration",
        "5",
        "--out",
        traj.to_str().unwrap(),
    ]);
    fails_with(
        &[
            "plot",
            traj.to_str().unwrap(),
            "--kind",
            "sweep",
            "--x",
            "a",
            "--y",
            "b",
            "--out",
            o,
        ],
        &["--kind sweep", "t.csv", "not a sweep file"],
    );
    fails_with(
        &[
            "plot",
            traj.to_str().unwrap(),
            "--kind",
            "std",
            "--x",
            "a",
            "--out",
            o,
        ],
        &["--x", "--kind sweep"],
    );
}

#[test]
fn study_figures_put_the_papers_values_beside_the_means() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("figs");
    let printed = ok(&[
        "study",
        "experiment-a",
        "--seeds",
        "2",
        "--duration",
        "300",
        "--threads",
        "2",
        "--format",
        "json",
        "--plots",
        out.to_str().unwrap(),
    ]);
    let json: serde_json::Value = serde_json::from_str(&printed).unwrap();
    let labels: Vec<String> = json["intervals"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["label"].as_str().unwrap().to_string())
        .collect();
    // The paper's Table 2 values of these intervals, from the reference table.
    let table = stopgo_core::analysis::paper::table("A");
    let paper: Vec<f64> = labels
        .iter()
        .filter_map(|l| table.iter().find(|r| &r.interval == l))
        .map(|r| r.velocity_std_mps.unwrap())
        .collect();
    assert_eq!(
        paper.len(),
        labels.len(),
        "every interval up to 300 s is in Table 2"
    );
    let svg = std::fs::read_to_string(out.join("study-velocity_std_mps.svg")).unwrap();
    assert!(svg.contains(">paper (Table 2)</text>"));
    // One grey diamond per interval (and one in the legend), its centre on the paper's value.
    let centres: Vec<(f64, f64)> = svg
        .split("<polygon ")
        .skip(1)
        .filter(|p| p.contains("fill=\"#A5A5A5\""))
        .map(|p| {
            let pts: Vec<(f64, f64)> = p
                .split("points=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap()
                .split_whitespace()
                .map(|q| {
                    let (x, y) = q.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect();
            (pts[0].0, (pts[0].1 + pts[2].1) / 2.0)
        })
        .collect();
    assert_eq!(centres.len(), paper.len() + 1, "{centres:?}");
    let data = &centres[..paper.len()];
    // y is linear in the value: the line through the first two predicts the rest.
    let b = (data[1].1 - data[0].1) / (paper[1] - paper[0]);
    let a = data[0].1 - b * paper[0];
    assert!(b < 0.0, "larger values higher up");
    for (c, v) in data.iter().zip(&paper) {
        assert!((a + b * v - c.1).abs() < 1.5, "diamond at {} for {v}", c.1);
    }
    // mean velocity is not in the paper's tables: no diamonds there.
    let mv = std::fs::read_to_string(out.join("study-mean_velocity_mps.svg")).unwrap();
    assert!(!mv.contains("paper (Table"));
}

#[test]
fn study_plots_one_figure_per_metric_over_the_intervals() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("figs");
    let printed = ok(&[
        "study",
        "ring-human-22",
        "--seeds",
        "3",
        "--duration",
        "120",
        "--threads",
        "2",
        "--format",
        "json",
        "--plots",
        out.to_str().unwrap(),
    ]);
    // The table still prints as it is: the figures say nothing on stdout.
    let json: serde_json::Value = serde_json::from_str(&printed).unwrap();
    let intervals = json["intervals"]
        .as_array()
        .unwrap_or_else(|| panic!("{json}"));
    for metric in [
        "velocity_std_mps",
        "mean_velocity_mps",
        "fuel_l_per_100km",
        "braking_events_per_veh_km",
        "throughput_veh_per_h",
    ] {
        let img = png(&out.join(format!("study-{metric}.png")));
        assert_eq!((img.width, img.height), (1200, 650), "{metric}");
        assert!(img.variance() > 100.0, "{metric} looks blank");
        let svg = std::fs::read_to_string(out.join(format!("study-{metric}.svg"))).unwrap();
        assert!(svg.contains(">Interval (mean start)</text>"), "{metric}");
        assert!(svg.contains("over 3 seeds"), "{metric}");
        assert!(svg.contains("Exp. start (0 s)"), "{metric}");
        assert_eq!(
            markers(&svg).len(),
            intervals.len(),
            "{metric}: one marker per interval"
        );
    }
    let svg = std::fs::read_to_string(out.join("study-velocity_std_mps.svg")).unwrap();
    assert!(svg.contains(">velocity_std (m/s)</text>"));
}

/// The shipped penetration study: its spec and result file.
fn penetration() -> (String, String) {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/studies");
    (
        d.join("penetration.toml").display().to_string(),
        d.join("results/penetration.csv").display().to_string(),
    )
}

#[test]
fn plot_sweep_draws_zipped_parameters_as_one_axis_with_labels_and_a_derived_axis() {
    let dir = tempfile::tempdir().unwrap();
    let (spec, runs) = penetration();
    let out = dir.path().join("f");
    let o = out.to_str().unwrap();
    let draw = |extra: &[&str]| -> String {
        let mut args = vec![
            "plot",
            runs.as_str(),
            "--kind",
            "sweep",
            "--y",
            "velocity_std_mps",
            "--interval",
            "Late control",
            "--out",
            o,
        ];
        args.extend_from_slice(extra);
        let printed = ok(&args);
        let svg = printed.lines().find(|l| l.ends_with(".svg")).unwrap();
        std::fs::read_to_string(svg).unwrap()
    };
    // One line of five points over the zipped N, with the spec or without it (the zipped
    // columns go one to one with x); no second series colour, no legend.
    let red = [220, 0, 0];
    for extra in [
        &["--x", "vehicles.count"][..],
        &["--x", "vehicles.count", "--spec", &spec],
    ] {
        let svg = draw(extra);
        assert_eq!(markers(&svg).len(), 5, "{extra:?}");
        assert!(stopgo_report::figures::sweep::svg_markers(&svg, red).is_empty());
        assert!(
            !svg.contains("road.length_m = "),
            "{extra:?}: a legend of zipped columns"
        );
    }
    // The spec's labels name the axes; --x-label and --y-label win over them.
    let svg = draw(&["--x", "vehicles.count", "--spec", &spec]);
    assert!(svg.contains(">Vehicles on the ring (one AV)</text>"));
    assert!(svg.contains(">Velocity std (m/s)</text>"));
    let svg = draw(&[
        "--x",
        "vehicles.count",
        "--spec",
        &spec,
        "--x-label",
        "N",
        "--y-label",
        "Std",
    ]);
    assert!(svg.contains(">N</text>") && svg.contains(">Std</text>"));
    assert!(svg.contains(">penetration: Std against N</text>"));
    // The derived AV share (100 / N here): five points, by increasing share, the std falling.
    let svg = draw(&["--x", "av_share", "--spec", &spec]);
    assert!(svg.contains(">AV share (%)</text>"));
    assert!(out
        .join("sweep-velocity_std_mps-vs-av_share-late-control.png")
        .exists());
    let m = markers(&svg);
    assert_eq!(m.len(), 5);
    assert!(
        m.windows(2).all(|w| w[0].0 < w[1].0 && w[0].1 < w[1].1),
        "{m:?}"
    );
}

#[test]
fn plot_sweep_spec_and_label_errors_are_one_line_naming_the_option() {
    let dir = tempfile::tempdir().unwrap();
    let (spec, runs) = penetration();
    let o = dir.path().join("f");
    let o = o.to_str().unwrap();
    let other = spec.replace("penetration.toml", "penetration-k.toml");
    let base = [
        "plot",
        runs.as_str(),
        "--kind",
        "sweep",
        "--y",
        "velocity_std_mps",
        "--interval",
        "Late control",
        "--out",
        o,
    ];
    fn with<'a>(base: &[&'a str], extra: &[&'a str]) -> Vec<&'a str> {
        [base, extra].concat()
    }
    fails_with(
        &with(&base, &["--x", "vehicles.count", "--spec", &other]),
        &[
            "penetration.csv",
            "--spec",
            "penetration-k.toml",
            "not of this spec",
        ],
    );
    fails_with(
        &with(&base, &["--x", "av_share"]),
        &["--x", "unknown parameter `av_share`"],
    );
    fails_with(
        &with(&base, &["--x", "share", "--spec", &spec]),
        &["--x", "derived axes of the spec: `av_share`"],
    );
    fails_with(
        &with(&base, &["--x", "vehicles.count", "--x-label", " "]),
        &["--x-label is empty"],
    );
    fails_with(
        &with(
            &base,
            &["--x", "vehicles.count", "--spec", "/nonexistent/spec.toml"],
        ),
        &["--spec", "/nonexistent/spec.toml", "cannot read"],
    );
    let traj = experiment_a_run(dir.path());
    fails_with(
        &[
            "plot",
            &traj.display().to_string(),
            "--kind",
            "std",
            "--x-label",
            "t",
            "--out",
            o,
        ],
        &["--x-label is for --kind sweep"],
    );
}

/// A run of a built-in of several lanes, as CSV: `name` for `secs` s.
fn lanes_run(dir: &Path, name: &str, secs: &str) -> PathBuf {
    let p = dir.join(format!("{name}.csv"));
    ok(&[
        "run",
        name,
        "--duration",
        secs,
        "--out",
        p.to_str().unwrap(),
    ]);
    p
}

/// The `r` of every circle in an SVG.
fn circle_radii(svg: &str) -> Vec<String> {
    svg.match_indices("<circle ")
        .filter_map(|(i, _)| {
            let tail = &svg[i..];
            let r = tail.find(" r=\"")? + 4;
            Some(tail[r..r + tail[r..].find('"')?].to_string())
        })
        .collect()
}

#[test]
fn spacetime_draws_one_panel_per_lane_with_the_lane_changes_marked() {
    let dir = tempfile::tempdir().unwrap();
    // lane-drop: three lanes, the leftmost ending at 8 km; by 400 s the first vehicles
    // have reached the drop and merged.
    let traj = lanes_run(dir.path(), "lane-drop", "400");
    let out = dir.path().join("st");
    let t = traj.to_str().unwrap();
    ok(&[
        "plot",
        t,
        "--kind",
        "spacetime",
        "--out",
        out.to_str().unwrap(),
    ]);
    let img = png(&out.join("spacetime.png"));
    assert_eq!((img.width, img.height), (1200, 600 + 2 * 330));
    let svg = std::fs::read_to_string(out.join("spacetime.svg")).unwrap();
    let labels: Vec<String> = svg_texts(&svg).into_iter().map(|t| t.2).collect();
    for k in 0..3 {
        assert!(
            labels
                .iter()
                .any(|l| l == &format!("Lane {k}: position (m)")),
            "{labels:?}"
        );
    }
    // Beside the legend's two dots, marks of lane changes: filled (r 2) into a lane,
    // hollow (r 3) out of it, as many of each.
    let r = circle_radii(&svg);
    let into = r.iter().filter(|r| *r == "2").count();
    let out_of = r.iter().filter(|r| *r == "3").count();
    assert!(into > 0 && into == out_of, "{into} into, {out_of} out of");
    // --lane draws one lane, at the one-lane size.
    let one = dir.path().join("one");
    ok(&[
        "plot",
        t,
        "--kind",
        "spacetime",
        "--lane",
        "2",
        "--out",
        one.to_str().unwrap(),
    ]);
    let img = png(&one.join("spacetime.png"));
    assert_eq!((img.width, img.height), (1200, 600));
    let svg = std::fs::read_to_string(one.join("spacetime.svg")).unwrap();
    assert!(svg.contains("Lane 2: position (m)") && !svg.contains("Lane 1: position"));
    fails_with(
        &["plot", t, "--lane", "7", "--out", one.to_str().unwrap()],
        &["--lane 7", "no row in lane 7", "0, 1, 2"],
    );
    // A one-lane run draws one panel, as before.
    let a = experiment_a_run(dir.path());
    ok(&[
        "plot",
        a.to_str().unwrap(),
        "--kind",
        "spacetime",
        "--out",
        one.to_str().unwrap(),
    ]);
    let svg = std::fs::read_to_string(one.join("spacetime.svg")).unwrap();
    assert!(!svg.contains("Lane 0") && circle_radii(&svg).is_empty());
    // ring-2lane: two panels, the ring's positions.
    let ring = lanes_run(dir.path(), "ring-2lane", "60");
    ok(&[
        "plot",
        ring.to_str().unwrap(),
        "--kind",
        "spacetime",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(png(&out.join("spacetime.png")).height, 600 + 330);
    // A report folder of a run of several lanes draws it per lane too.
    let rep = dir.path().join("rep");
    ok(&[
        "report",
        "ring-2lane",
        "--duration",
        "30",
        "--out",
        rep.to_str().unwrap(),
    ]);
    assert_eq!(png(&rep.join("spacetime.png")).height, 600 + 330);
}

#[test]
fn fundamental_draws_flow_against_density_from_a_detector_file() {
    let dir = tempfile::tempdir().unwrap();
    let det = dir.path().join("det.csv");
    let out = dir.path().join("fd");
    ok(&[
        "run",
        "lane-drop",
        "--duration",
        "900",
        "--detectors",
        det.to_str().unwrap(),
    ]);
    // The file of several lanes has its `lane` column.
    let csv = std::fs::read_to_string(&det).unwrap();
    assert!(csv.lines().next().unwrap().ends_with(",complete,lane"));
    ok(&[
        "plot",
        det.to_str().unwrap(),
        "--kind",
        "fundamental",
        "--out",
        out.to_str().unwrap(),
    ]);
    let img = png(&out.join("fundamental.png"));
    assert_eq!((img.width, img.height), (1100, 800));
    assert!(img.variance() > 10.0);
    let svg = std::fs::read_to_string(out.join("fundamental.svg")).unwrap();
    let labels: Vec<String> = svg_texts(&svg).into_iter().map(|t| t.2).collect();
    for name in ["all lanes", "lane 0", "lane 1", "lane 2"] {
        assert!(
            labels
                .iter()
                .any(|l| l.starts_with(&format!("{name}: capacity "))),
            "{name}: {labels:?}"
        );
    }
    assert!(labels.iter().any(|l| l == "Density (veh/km)"));
    // A trajectory is not a detector file; trajectory options are refused.
    let traj = lanes_run(dir.path(), "ring-2lane", "30");
    fails_with(
        &[
            "plot",
            traj.to_str().unwrap(),
            "--kind",
            "fundamental",
            "--out",
            out.to_str().unwrap(),
        ],
        &["--kind fundamental", "detector file"],
    );
    fails_with(
        &[
            "plot",
            det.to_str().unwrap(),
            "--kind",
            "fundamental",
            "--lane",
            "1",
            "--out",
            out.to_str().unwrap(),
        ],
        &["--lane", "not for a detector file"],
    );
}
