//! End to end: `stopgo view` writes a page that headless Chromium opens and
//! animates. The test talks to Chromium over the DevTools protocol on a pipe
//! (`--remote-debugging-pipe`: fd 3 in, fd 4 out, messages ended by NUL), so
//! it needs no web server and no WebSocket client.
//!
//! Chromium comes from Debian's `chromium` package, which scripts/test.sh installs where
//! it is missing (scripts/install-test-deps.sh). Without it the test fails, unless
//! STOPGO_SKIP_BROWSER_TESTS=1 is set.
#![cfg(unix)]

mod common;

use common::ok;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Write};
use std::os::unix::io::AsRawFd;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The driver evaluated in the page.
const DRIVER: &str = include_str!("browser/drive_viewer.js");

fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("STOPGO_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists())
}

/// A browser driven over the DevTools protocol.
struct Browser {
    child: Child,
    to_browser: std::io::PipeWriter,
    from_browser: BufReader<std::io::PipeReader>,
    next_id: u64,
    /// Events received while waiting for replies.
    events: Vec<Value>,
    done: Arc<AtomicBool>,
}

impl Browser {
    fn launch(exe: &Path, profile: &Path) -> Browser {
        let (cmd_r, cmd_w) = std::io::pipe().expect("pipe");
        let (res_r, res_w) = std::io::pipe().expect("pipe");
        let (in_fd, out_fd) = (cmd_r.as_raw_fd(), res_w.as_raw_fd());
        let mut c = Command::new(exe);
        c.args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-quic",
            "--remote-debugging-pipe",
            "--window-size=1280,900",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("about:blank")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null());
        // SAFETY: only async-signal-safe calls (fcntl, dup2) between fork and exec.
        unsafe {
            c.pre_exec(move || {
                // Move both ends above 4 first, so neither dup2 clobbers the other.
                let a = libc::fcntl(in_fd, libc::F_DUPFD, 10);
                let b = libc::fcntl(out_fd, libc::F_DUPFD, 10);
                if a < 0 || b < 0 || libc::dup2(a, 3) < 0 || libc::dup2(b, 4) < 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = c.spawn().expect("chromium starts");
        drop((cmd_r, res_w));
        // A watchdog: a hung browser is killed, which ends every read with EOF.
        let done = Arc::new(AtomicBool::new(false));
        let (pid, flag) = (child.id(), done.clone());
        std::thread::spawn(move || {
            let start = Instant::now();
            while start.elapsed() < Duration::from_secs(90) {
                if flag.load(Ordering::Relaxed) {
                    return;
                }
                std::thread::sleep(Duration::from_millis(100));
            }
            // SAFETY: kill(2) on the browser's pid.
            unsafe {
                libc::kill(pid as i32, libc::SIGKILL);
            }
        });
        Browser {
            child,
            to_browser: cmd_w,
            from_browser: BufReader::new(res_r),
            next_id: 1,
            events: Vec::new(),
            done,
        }
    }

    /// Sends a command and waits for its reply; events that arrive meanwhile are kept.
    fn call(&mut self, session: Option<&str>, method: &str, params: Value) -> Value {
        let id = self.next_id;
        self.next_id += 1;
        let mut msg = json!({"id": id, "method": method, "params": params});
        if let Some(s) = session {
            msg["sessionId"] = json!(s);
        }
        let mut bytes = msg.to_string().into_bytes();
        bytes.push(0);
        self.to_browser
            .write_all(&bytes)
            .expect("write to chromium");
        loop {
            let mut buf = Vec::new();
            let n = self
                .from_browser
                .read_until(0, &mut buf)
                .expect("read from chromium");
            assert!(
                n > 0,
                "chromium closed the pipe (crashed or timed out) during {method}"
            );
            buf.pop();
            let v: Value = serde_json::from_slice(&buf).expect("DevTools JSON");
            if v["id"] == json!(id) {
                assert!(v.get("error").is_none(), "{method}: {v}");
                return v["result"].clone();
            }
            self.events.push(v);
        }
    }

    /// Evaluates an expression in the page (awaiting a promise) and returns its value.
    fn eval(&mut self, session: &str, expr: &str) -> Value {
        let r = self.call(
            Some(session),
            "Runtime.evaluate",
            json!({"expression": expr, "awaitPromise": true, "returnByValue": true}),
        );
        assert!(r.get("exceptionDetails").is_none(), "{expr}: {r}");
        r["result"]["value"].clone()
    }

    /// Navigates to the viewer at `url` and waits until its script has set up.
    fn open_viewer(&mut self, session: &str, url: &str) {
        self.call(Some(session), "Page.navigate", json!({ "url": url }));
        let start = Instant::now();
        let ready = "document.readyState === 'complete' && !!window.stopgoViewer";
        while self.eval(session, ready) != json!(true) {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "the viewer did not load: {:?}",
                self.errors()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Script errors reported by the page: exceptions, console.error and error log entries.
    fn errors(&self) -> Vec<String> {
        self.events
            .iter()
            .filter_map(|e| {
                let p = &e["params"];
                match e["method"].as_str()? {
                    "Runtime.exceptionThrown" => Some(p["exceptionDetails"].to_string()),
                    "Runtime.consoleAPICalled" if p["type"] == "error" => {
                        Some(p["args"].to_string())
                    }
                    "Log.entryAdded" if p["entry"]["level"] == "error" => {
                        Some(p["entry"]["text"].to_string())
                    }
                    _ => None,
                }
            })
            .collect()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Chromium, or None where the tests are to be skipped (panics where it is missing and not skipped).
fn chromium_or_skip() -> Option<PathBuf> {
    let exe = chromium();
    if exe.is_none() {
        if std::env::var_os("STOPGO_SKIP_BROWSER_TESTS").is_some() {
            eprintln!("skipped: no chromium and STOPGO_SKIP_BROWSER_TESTS is set");
            return None;
        }
        panic!("no chromium (install Debian's `chromium`, set STOPGO_CHROMIUM, or set STOPGO_SKIP_BROWSER_TESTS=1)");
    }
    exe
}

/// A browser with a fresh profile under `dir`, attached to a blank page: the browser and the session.
fn attached_browser(exe: &Path, dir: &Path) -> (Browser, String) {
    let profile = dir.join("profile");
    std::fs::create_dir_all(&profile).unwrap();
    let mut b = Browser::launch(exe, &profile);
    let target = b.call(None, "Target.createTarget", json!({"url": "about:blank"}));
    let target_id = target["targetId"].as_str().expect("targetId").to_string();
    let attached = b.call(
        None,
        "Target.attachToTarget",
        json!({"targetId": target_id, "flatten": true}),
    );
    let s = attached["sessionId"]
        .as_str()
        .expect("sessionId")
        .to_string();
    for m in ["Runtime.enable", "Log.enable", "Page.enable"] {
        b.call(Some(&s), m, json!({}));
    }
    (b, s)
}

#[test]
fn viewer_animates_in_headless_chromium() {
    let Some(exe) = chromium_or_skip() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    // The size the issue asks to stay smooth: 22 cars, 10 minutes at 30 Hz.
    let traj = dir.path().join("ring.parquet");
    let page = dir.path().join("ring.html");
    ok(&[
        "run",
        "ring-human-22",
        "--duration",
        "600",
        "--out",
        traj.to_str().unwrap(),
    ]);
    ok(&[
        "view",
        traj.to_str().unwrap(),
        "--out",
        page.to_str().unwrap(),
    ]);
    let (mut b, s) = attached_browser(&exe, dir.path());
    let url = format!("file://{}", page.display());
    b.open_viewer(&s, &url);
    let out = b.eval(&s, DRIVER);
    eprintln!("viewer in chromium: {out}");
    let num = |k: &str| {
        out[k]
            .as_f64()
            .unwrap_or_else(|| panic!("{k} missing: {out}"))
    };
    assert_eq!(num("vehicles"), 22.0);
    // No AV in an all-human run: no note about one.
    assert_eq!(out["av_note"], json!(""), "{out}");
    assert_eq!(num("frames"), 18001.0, "600 s at 30 Hz");
    // Cars moved while playing (they start at rest and pull away).
    assert!(num("t_after_play") > 1.0, "time did not advance: {out}");
    assert!(
        num("moved_while_playing") >= 20.0,
        "cars did not move: {out}"
    );
    assert!(
        num("frames_drawn") > 10.0,
        "the animation did not run: {out}"
    );
    assert_eq!(out["paused"], json!(true));
    // The slider seeks: the frame, the clock and the cars follow it.
    assert_eq!(num("frame_after_slider"), num("slider_target"));
    assert!((num("t_after_slider") - 300.0).abs() < 0.05, "{out}");
    assert!(
        out["clock_after_slider"]
            .as_str()
            .unwrap()
            .starts_with("t = 300.0 s"),
        "{out}"
    );
    assert!(num("moved_by_slider") >= 20.0, "{out}");
    // The speed control: 1 s of playing at 16x covers well over 1 s.
    assert!(num("advance_at_16x_s") > 4.0, "{out}");
    // A link can open the page at a moment and a speed.
    b.call(Some(&s), "Page.navigate", json!({"url": "about:blank"}));
    b.open_viewer(&s, &format!("{url}#t=100&speed=16"));
    let at = b.eval(
        &s,
        "[window.stopgoViewer.time(), document.getElementById('speed').value, window.stopgoViewer.playing()]",
    );
    assert_eq!(at, json!([100, "16", false]), "{at}");
    let errors = b.errors();
    assert!(errors.is_empty(), "script errors: {errors:?}");
    // The error capture itself works: a thrown error is seen.
    b.eval(
        &s,
        "setTimeout(() => { throw new Error('stopgo probe'); }, 0); true",
    );
    std::thread::sleep(Duration::from_millis(300));
    b.eval(&s, "1");
    let errors = b.errors();
    assert!(
        errors.len() == 1 && errors[0].contains("stopgo probe"),
        "{errors:?}"
    );
}

/// The driver of the marks test, evaluated in the page.
const MARKS_DRIVER: &str = include_str!("browser/check_marks.js");

#[test]
fn viewer_marks_intervals_and_reads_out_the_controller_in_headless_chromium() {
    let Some(exe) = chromium_or_skip() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("a.parquet");
    let page = dir.path().join("a.html");
    ok(&[
        "run",
        "experiment-a",
        "--duration",
        "300",
        "--out",
        traj.to_str().unwrap(),
    ]);
    ok(&[
        "view",
        traj.to_str().unwrap(),
        "--scenario",
        "experiment-a",
        "--out",
        page.to_str().unwrap(),
    ]);
    // What the page should mark: the analysis's interval starts, from a
    // report of the same run (same scenario, seed and duration).
    let report = dir.path().join("report");
    ok(&[
        "report",
        "experiment-a",
        "--duration",
        "300",
        "--out",
        report.to_str().unwrap(),
    ]);
    let analysis: Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("analysis.json")).unwrap())
            .unwrap();
    let starts: Vec<f64> = analysis["intervals"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["start_s"].as_f64().unwrap())
        .collect();
    assert!(starts.len() >= 3, "{analysis}");
    let (mut b, s) = attached_browser(&exe, dir.path());
    b.open_viewer(&s, &format!("file://{}", page.display()));
    let out = b.eval(&s, MARKS_DRIVER);
    eprintln!("marks in chromium: {out}");
    // Every interval start is drawn on the trace and under the slider, in purple.
    let marked: Vec<f64> = out["trace_marks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["kind"] == "interval")
        .map(|m| m["t"].as_f64().unwrap())
        .collect();
    assert_eq!(marked.len(), starts.len(), "{out}");
    for (m, s0) in marked.iter().zip(&starts) {
        assert!((m - s0).abs() < 1e-3, "mark {m} for start {s0}");
    }
    assert_eq!(out["slider_interval_marks"], json!(starts.len()), "{out}");
    // The canvas itself shows them: purple pixels at each interval start after 0.
    let purple = out["purple_columns"].as_array().unwrap();
    assert_eq!(purple.len(), starts.len() - 1, "{out}");
    assert!(purple.iter().all(|p| p == &json!(true)), "{out}");
    // The onset is marked where the analysis found it.
    let onset = analysis["onset_s"].as_f64().unwrap();
    assert!(
        (out["onset_mark_t"].as_f64().unwrap() - onset).abs() < 1e-3,
        "{out}"
    );
    // The scenario's first event (FollowerStopper at 126 s) is marked.
    assert!(
        out["events"]
            .as_array()
            .unwrap()
            .iter()
            .any(|e| e["t"].as_f64() == Some(126.0) && e["label"] == "Autonomy 6.50m/s"),
        "{out}"
    );
    // The readout follows the time: human driving before 126 s, FollowerStopper with its set point after.
    let before = out["readout_100"].as_array().unwrap();
    assert!(
        before[0]
            .as_str()
            .unwrap()
            .starts_with("interval: Waves start"),
        "{out}"
    );
    assert!(before[1].as_str().unwrap().contains(": human"), "{out}");
    let after = out["readout_200"].as_array().unwrap();
    assert!(
        after[0]
            .as_str()
            .unwrap()
            .starts_with("interval: Autonomy 6.50m/s"),
        "{out}"
    );
    let av = after[1].as_str().unwrap();
    assert!(
        av.contains("follower-stopper") && av.contains("set point U = 6.50 m/s"),
        "{av}"
    );
    // The command, from the file's v_cmd column.
    assert!(av.contains(", command v_cmd = "), "{av}");
    // Round ticks: steps of 1, 2, 2.5 or 5 times a power of ten, every tick a multiple of its step.
    for axis in ["x", "y"] {
        let step = out["ticks"][format!("{axis}_step")].as_f64().unwrap();
        let mant = step / 10f64.powf(step.log10().floor());
        assert!(
            [1.0, 2.0, 2.5, 5.0].iter().any(|m| (m - mant).abs() < 1e-9),
            "{axis} step {step}"
        );
        for t in out["ticks"][axis].as_array().unwrap() {
            let t = t.as_f64().unwrap();
            assert!(
                ((t / step) - (t / step).round()).abs() < 1e-6,
                "{axis} tick {t}"
            );
        }
    }
    assert_eq!(out["av_color"], json!("#0040ff"));
    // "0 m" is written outside the road, beyond where any car (AV outline included) reaches.
    let l = &out["layout"];
    let (road, car, zero) = (
        l["road_outer_px"].as_f64().unwrap(),
        l["car_outer_px"].as_f64().unwrap(),
        l["zero_label_offset_px"].as_f64().unwrap(),
    );
    assert!(zero > road && zero > car, "{l}");
    assert!(
        out["av_note"].as_str().unwrap().contains("AV is outlined"),
        "{out}"
    );
    // A click on the AV reads it out; zoom keeps the clicked car under the pointer.
    let picked = out["picked"].as_str().unwrap();
    assert!(
        picked.contains("(AV)")
            && picked.contains("gap")
            && picked.contains("controller follower-stopper"),
        "{picked}"
    );
    assert!(out["zoom"].as_f64().unwrap() > 1.0, "{out}");
    assert_eq!(out["picked_after_zoom"], out["av_id"], "{out}");
    let errors = b.errors();
    assert!(errors.is_empty(), "script errors: {errors:?}");
}

#[test]
fn viewer_interval_labels_never_overlap_in_headless_chromium() {
    let Some(exe) = chromium_or_skip() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let traj = dir.path().join("a.parquet");
    let page = dir.path().join("a.html");
    // The whole of Experiment A: eight intervals, "Autonomy 7.50m/s" (292 s) and
    // "Autonomy 8.00m/s" (347 s) close together on a 480 px trace.
    ok(&["run", "experiment-a", "--out", traj.to_str().unwrap()]);
    ok(&[
        "view",
        traj.to_str().unwrap(),
        "--scenario",
        "experiment-a",
        "--out",
        page.to_str().unwrap(),
    ]);
    let (mut b, s) = attached_browser(&exe, dir.path());
    b.open_viewer(&s, &format!("file://{}", page.display()));
    let out = b.eval(
        &s,
        "({ labels: window.stopgoViewer.traceLabels(), width: document.getElementById('trace').width, \
           title: document.title, tooltip: document.getElementById('trace').title })",
    );
    eprintln!("trace labels in chromium: {out}");
    let labels = out["labels"].as_array().unwrap();
    assert!(labels.len() >= 8, "{out}");
    let width = out["width"].as_f64().unwrap();
    let drawn: Vec<&Value> = labels
        .iter()
        .filter(|l| l["drawn"] == json!(true))
        .collect();
    let f = |l: &Value, k: &str| l[k].as_f64().unwrap();
    for (i, a) in drawn.iter().enumerate() {
        assert!(
            f(a, "x") >= 0.0 && f(a, "x") + f(a, "w") <= width + 0.5,
            "outside: {a}"
        );
        assert!(f(a, "w") > 10.0, "a measured width: {a}");
        for b in &drawn[..i] {
            let apart_x = f(a, "x") >= f(b, "x") + f(b, "w") || f(b, "x") >= f(a, "x") + f(a, "w");
            let apart_y = f(a, "top") >= f(b, "bottom") || f(b, "top") >= f(a, "bottom");
            assert!(apart_x || apart_y, "labels overlap: {a} and {b}");
        }
    }
    // Both close set points are labelled, and every interval is in the trace's tooltip.
    for label in ["Autonomy 7.50m/s", "Autonomy 8.00m/s"] {
        assert!(
            drawn.iter().any(|l| l["label"] == json!(label)),
            "{label}: {out}"
        );
    }
    let tooltip = out["tooltip"].as_str().unwrap();
    for l in labels {
        assert!(tooltip.contains(l["label"].as_str().unwrap()), "{tooltip}");
    }
    // The page is titled by the run's scenario, seed and the paper's experiment.
    assert_eq!(
        out["title"],
        json!("experiment-a, seed 1 (the paper's Experiment A)"),
        "{out}"
    );
    let errors = b.errors();
    assert!(errors.is_empty(), "script errors: {errors:?}");
}

/// The driver of the open-road test, evaluated in the page.
const OPEN_ROAD_DRIVER: &str = include_str!("browser/drive_open_road.js");

/// A short open road: 2 km fed at 1,800 veh/h, a 15 m/s zone at 1,000-1,200 m and two
/// detectors, 150 s: vehicles enter all along, the first leave after about 80 s.
const SHORT_OPEN_ROAD: &str = r#"
name = "short-open-road"
description = "2 km of open road, 1,800 veh/h entering, a zone and two detectors, 150 s"
seed = 1
duration_s = 150.0
step_s = 0.1
output_hz = 10.0

[road]
kind = "open"
length_m = 2000.0

[vehicles]
count = 0
length_m = 4.5

[human.model]
kind = "idm"
v0_mps = 30.0
t_headway_s = 1.0
a_max_mps2 = 1.0
b_comf_mps2 = 1.5
delta = 4.0
s0_m = 2.0

[noise]
kind = "none"

[inflow]
demand_veh_per_h = 1800.0
arrivals = "regular"
length_m = 4.5

[detectors]
positions_m = [500.0, 1500.0]
period_s = 30.0

[[zones]]
start_m = 1000.0
end_m = 1200.0
speed_limit_mps = 15.0
"#;

/// The number after `name:` in `stopgo run`'s summary.
fn summary_count(summary: &str, name: &str) -> f64 {
    summary
        .lines()
        .find_map(|l| l.strip_prefix(name))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no `{name}` in {summary}"))
}

#[test]
fn viewer_draws_an_open_road_that_scrolls_in_headless_chromium() {
    let Some(exe) = chromium_or_skip() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let sc = common::write(dir.path(), "short.toml", SHORT_OPEN_ROAD);
    let traj = dir.path().join("short.csv");
    let page = dir.path().join("short.html");
    let summary = ok(&["run", &sc, "--out", traj.to_str().unwrap()]);
    ok(&[
        "view",
        traj.to_str().unwrap(),
        "--scenario",
        &sc,
        "--out",
        page.to_str().unwrap(),
    ]);
    let (mut b, s) = attached_browser(&exe, dir.path());
    b.open_viewer(&s, &format!("file://{}", page.display()));
    let out = b.eval(&s, OPEN_ROAD_DRIVER);
    eprintln!("open road in chromium: {out}");
    let f = |v: &Value| {
        v.as_f64()
            .unwrap_or_else(|| panic!("not a number: {v} in {out}"))
    };
    // The straight road is drawn, not the ring.
    assert_eq!(out["road"]["kind"], json!("open"), "{out}");
    assert_eq!(f(&out["road"]["length_m"]), 2000.0);
    assert_eq!(out["ring_hidden"], json!(true));
    assert!(f(&out["road_width_px"]) > 1000.0, "{out}");
    assert_eq!(f(&out["frames"]), 1501.0, "150 s at 10 Hz");
    // Vehicles enter and leave: the count on the road rises from the first vehicle,
    // vehicles leave after the first 80 s, and every count adds up.
    let samples = out["samples"].as_array().unwrap();
    let on: Vec<f64> = samples.iter().map(|x| f(&x["on_road"])).collect();
    assert!(on[0] <= 1.0, "{on:?}");
    let max_on = on.iter().copied().fold(0.0, f64::max);
    assert!(max_on >= 20.0, "{on:?}");
    let start = on[0];
    for x in samples {
        let (n, e, l) = (f(&x["on_road"]), f(&x["entered"]), f(&x["left"]));
        assert_eq!(n, start + e - l, "{x}");
        // What the page draws is what is on the road: every vehicle there has a
        // position, none of the others has one.
        assert_eq!(f(&x["present"]), n, "{x}");
        let (drawn, inside) = (f(&x["drawn"]), f(&x["in_window"]));
        assert!(
            inside <= drawn && drawn <= inside + 4.0 && drawn <= n,
            "{x}"
        );
        if f(&x["t"]) >= 10.0 {
            assert!(drawn >= 1.0, "{x}");
        }
        let text = x["counts_text"].as_str().unwrap();
        assert!(
            text.starts_with(&format!("on the road: {n} vehicle"))
                && text.contains(&format!("{drawn} in the window"))
                && text.ends_with(&format!("{e} entered and {l} left")),
            "{text}"
        );
    }
    let drawn: std::collections::BTreeSet<i64> =
        samples.iter().map(|x| f(&x["drawn"]) as i64).collect();
    assert!(drawn.len() >= 3, "the drawn count never changes: {drawn:?}");
    let lefts: Vec<f64> = samples.iter().map(|x| f(&x["left"])).collect();
    assert_eq!(lefts[0], 0.0);
    assert!(lefts[10] == 0.0 && lefts[30] >= 10.0, "{lefts:?}");
    // At the end the page's counts are the run's.
    let last = samples.last().unwrap();
    assert_eq!(f(&last["on_road"]), summary_count(&summary, "on the road:"));
    assert_eq!(f(&last["left"]), summary_count(&summary, "left:"));
    assert_eq!(
        f(&last["entered"]) + start,
        summary_count(&summary, "entered:")
    );
    // The drawn cars are there in colour; a vehicle that has left is not drawn.
    let px = out["car_pixels"].as_array().unwrap();
    assert!(
        px.len() as f64 == f(&out["drawn_at_80"]) && px.len() >= 5,
        "{out}"
    );
    for p in px {
        let c: Vec<f64> = p.as_array().unwrap().iter().map(f).collect();
        assert!(
            c != [200.0, 200.0, 200.0] && c != [255.0, 255.0, 255.0],
            "no car at a drawn car's place: {c:?}"
        );
    }
    assert_eq!(out["first_id_at_end_x"], json!(null), "{out}");
    // Playing moves the cars and the traffic camera's window.
    assert!(f(&out["t_after_play"]) > 22.0, "{out}");
    assert!(f(&out["frames_drawn_playing"]) > 10.0, "{out}");
    assert!(f(&out["moved_while_playing"]) >= 5.0, "{out}");
    assert!(f(&out["window_moved_playing_m"]) > 5.0, "{out}");
    // A click picks a car; the camera then follows it: it stays in the window's middle
    // while the window scrolls down the road.
    let id = f(&out["follow_id"]);
    let picked = out["picked_text"].as_str().unwrap();
    assert!(
        picked.starts_with(&format!("vehicle {id}: speed")) && picked.contains(", at "),
        "{picked}"
    );
    let follow = out["follow"].as_array().unwrap();
    let centre = f(&out["canvas_centre_px"]);
    for x in follow {
        assert_eq!(x["mode"], json!("vehicle"), "{x}");
        assert_eq!(f(&x["picked"]), id, "{x}");
        assert!((f(&x["x_px"]) - centre).abs() < 3.0, "not followed: {x}");
    }
    let scrolled = f(&follow[4]["lo"]) - f(&follow[0]["lo"]);
    assert!(scrolled > 200.0, "the window did not scroll: {follow:?}");
    // The wheel zooms; a drag scrolls and leaves the camera where it is put.
    assert!((f(&out["zoom_ratio"]) - 0.512).abs() < 1e-6, "{out}");
    let d = &out["after_drag"];
    assert_eq!(d["mode"], json!("fixed"));
    assert!((f(&d["moved_m"]) - f(&d["expected_m"])).abs() < 0.5, "{d}");
    // The whole road with its ends, the zone and the detectors of the scenario.
    let w = &out["whole"];
    assert!(f(&w["lo"]) < 0.0 && f(&w["hi"]) > 2000.0, "{w}");
    let marks = out["marks"].as_array().unwrap();
    let at = |kind: &str| -> Vec<f64> {
        marks
            .iter()
            .filter(|m| m["kind"] == kind)
            .map(|m| f(&m["x_m"]))
            .collect()
    };
    assert_eq!(at("detector"), vec![500.0, 1500.0], "{marks:?}");
    assert_eq!(at("zone"), vec![1000.0], "{marks:?}");
    assert_eq!(at("start"), vec![0.0]);
    assert_eq!(at("end"), vec![2000.0]);
    let z: Vec<f64> = out["zone_pixel"]
        .as_array()
        .unwrap()
        .iter()
        .map(f)
        .collect();
    assert!(
        z[0] > z[1] + 15.0 && z[1] > z[2] + 15.0,
        "the zone is not shaded: {z:?}"
    );
    // The position scale's ticks are round and on the road.
    let step = f(&w["tick_step"]);
    let ticks: Vec<f64> = w["ticks"].as_array().unwrap().iter().map(f).collect();
    assert_eq!(step, 500.0, "{w}");
    assert_eq!(ticks, vec![0.0, 500.0, 1000.0, 1500.0, 2000.0], "{w}");
    // No NaN or infinity given to a canvas or written on the page.
    assert_eq!(out["nan_text"], json!(0), "{out}");
    assert_eq!(out["bad_draws"], json!([]), "{out}");
    let errors = b.errors();
    assert!(errors.is_empty(), "script errors: {errors:?}");
}

/// The lanes driver, evaluated in the page after `window.stopgoLanesAt` is set.
const LANES_DRIVER: &str = include_str!("browser/check_lanes.js");

#[test]
fn viewer_draws_vehicles_in_their_lanes_on_rings_and_open_roads_in_headless_chromium() {
    let Some(exe) = chromium_or_skip() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (mut b, s) = attached_browser(&exe, dir.path());
    let mut page_of = |name: &str, secs: &str, at: Value| {
        let traj = dir.path().join(format!("{name}.csv"));
        let page = dir.path().join(format!("{name}.html"));
        ok(&[
            "run",
            name,
            "--duration",
            secs,
            "--out",
            traj.to_str().unwrap(),
        ]);
        ok(&[
            "view",
            traj.to_str().unwrap(),
            "--scenario",
            name,
            "--out",
            page.to_str().unwrap(),
        ]);
        b.call(Some(&s), "Page.navigate", json!({"url": "about:blank"}));
        b.open_viewer(&s, &format!("file://{}", page.display()));
        b.eval(&s, &format!("window.stopgoLanesAt = {at}; true"));
        let out = b.eval(&s, LANES_DRIVER);
        eprintln!("{name} in chromium: {out}");
        let errors = b.errors();
        assert!(errors.is_empty(), "{name}: script errors: {errors:?}");
        out
    };
    let per_lane = |out: &Value| -> Vec<u64> {
        out["lanes"]["drawn_per_lane"]
            .as_array()
            .unwrap_or_else(|| panic!("{out}"))
            .iter()
            .map(|x| x.as_u64().unwrap())
            .collect()
    };
    // ring-2lane: 22 vehicles a lane on two concentric lanes, lane 0 outside.
    let ring = page_of("ring-2lane", "60", json!({"t_s": 30}));
    assert_eq!(ring["lanes"]["n_lanes"], json!(2), "{ring}");
    assert_eq!(per_lane(&ring), vec![22, 22], "{ring}");
    let radii: Vec<f64> = ring["radii"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(radii.len(), 44);
    let (lo, hi) = radii
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &r| (a.min(r), b.max(r)));
    assert!(hi - lo > 10.0, "two lanes a lane's width apart: {radii:?}");
    assert!(
        ring["stats"].as_str().unwrap().contains("2 lanes"),
        "{ring}"
    );
    // lane-drop at 350 s, the whole road in the window: vehicles on all three lanes,
    // the left lane's end at 8 km marked, and merges so far.
    let drop = page_of("lane-drop", "400", json!({"t_s": 350, "window_m": 11000}));
    assert_eq!(drop["lanes"]["n_lanes"], json!(3), "{drop}");
    let n = per_lane(&drop);
    assert!(n.len() == 3 && n.iter().all(|&k| k > 0), "{drop}");
    assert_eq!(n.iter().sum::<u64>(), drop["drawn"].as_u64().unwrap());
    assert!(
        drop["lanes"]["changes_so_far"].as_u64().unwrap() > 0,
        "{drop}"
    );
    let ends: Vec<&Value> = drop["marks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["kind"] == json!("lane_end"))
        .collect();
    assert_eq!(ends.len(), 1, "{drop}");
    assert_eq!(ends[0]["lane"], json!(2));
    assert_eq!(ends[0]["x_m"].as_f64(), Some(8000.0));
}
