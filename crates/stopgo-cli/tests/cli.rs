//! The CLI as a user drives it.

mod common;

use common::{fails_with, ok, stopgo, text, write};
use std::path::Path;

const GOOD: &str = "name = \"t\"\nduration_s = 20\n[vehicles]\ncount = 10\nlength_m = 4.5\n";

#[test]
fn readme_quick_start_runs() {
    let o = stopgo(&["run", "experiment-a"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    for k in [
        "vehicles:",
        "21 (1 AV)",
        "mean speed:",
        "max inst. std:",
        "wave onset:",
        "collisions:        0",
    ] {
        assert!(out.contains(k), "{k} missing in {out}");
    }
}

#[test]
fn bad_scenarios_give_one_line_errors_naming_file_and_field() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let f = write(dir, "unknown.toml", &format!("{GOOD}bogus = 3\n"));
    fails_with(&["run", &f], &["unknown.toml", "bogus"]);
    let f = write(dir, "neg.toml", "name = \"t\"\nduration_s = 20\n[vehicles]\ncount = 10\nlengths_m = [4.5, 4.5, 4.5, 4.5, 4.5, 4.5, 4.5, 4.5, 4.5, -1.0]\n");
    fails_with(
        &["run", &f],
        &["neg.toml", "vehicles.lengths_m[9]", "positive"],
    );
    let f = write(
        dir,
        "zero.toml",
        "name = \"t\"\nduration_s = 20\n[vehicles]\ncount = 10\nlength_m = 0\n",
    );
    fails_with(&["run", &f], &["zero.toml", "vehicles.length_m"]);
    let f = write(
        dir,
        "short.toml",
        &format!("{GOOD}[road]\nkind = \"ring\"\nlength_m = 40\n"),
    );
    fails_with(&["run", &f], &["short.toml", "road.length_m", "too short"]);
    let f = write(
        dir,
        "model.toml",
        &format!("{GOOD}[human.model]\nkind = \"krauss\"\n"),
    );
    fails_with(&["run", &f], &["model.toml", "krauss"]);
    let f = write(
        dir,
        "param.toml",
        &format!("{GOOD}[human.model]\nkind = \"idm\"\nv9 = 3\n"),
    );
    fails_with(&["run", &f], &["param.toml", "v9"]);
    let f = write(
        dir,
        "badval.toml",
        &format!("{GOOD}[human.model]\nkind = \"idm\"\nv0_mps = -3\n"),
    );
    fails_with(&["run", &f], &["badval.toml", "human.model.v0_mps"]);
    let f = write(dir, "malformed.toml", "name = \"t\nduration_s = = 3\n");
    fails_with(&["run", &f], &["malformed.toml", "line"]);
    let f = write(dir, "ok.toml", GOOD);
    fails_with(
        &["run", &f, "--out", "/nonexistent-dir/x.csv"],
        &["/nonexistent-dir/x.csv", "does not exist"],
    );
    fails_with(
        &["run", &f, "--out", &dir.join("x.txt").display().to_string()],
        &["x.txt", ".csv or .parquet"],
    );
    fails_with(
        &["run", "no-such-scenario"],
        &["no-such-scenario", "unknown scenario"],
    );
    fails_with(&["run", &f, "--duration", "-5"], &["duration_s"]);
}

#[test]
fn same_seed_same_bytes_and_files_read_back() {
    let d = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        d.path().join("a.csv"),
        d.path().join("b.csv"),
        d.path().join("c.csv"),
    );
    for (p, seed) in [(&a, "3"), (&b, "3"), (&c, "4")] {
        let o = stopgo(&[
            "run",
            "ring-human-21",
            "--duration",
            "60",
            "--seed",
            seed,
            "--out",
            &p.display().to_string(),
        ]);
        assert!(o.status.success(), "{}", text(&o).1);
    }
    let (ba, bb, bc) = (
        std::fs::read(&a).unwrap(),
        std::fs::read(&b).unwrap(),
        std::fs::read(&c).unwrap(),
    );
    assert_eq!(ba, bb);
    assert_ne!(ba, bc);
    let pq = d.path().join("a.parquet");
    assert!(stopgo(&[
        "run",
        "ring-human-21",
        "--duration",
        "60",
        "--seed",
        "3",
        "--out",
        &pq.display().to_string()
    ])
    .status
    .success());
    let from_csv = stopgo_io::read_trajectory(&a).unwrap();
    let from_pq = stopgo_io::read_trajectory(&pq).unwrap();
    assert_eq!(from_csv.len(), 21 * (60 * 30 + 1));
    assert_eq!(from_csv.velocity_mps, from_pq.velocity_mps);
    assert_eq!(from_csv.distance_m, from_pq.distance_m);
    assert_eq!(from_csv.leader_id, from_pq.leader_id);
    assert!(from_csv.fuel_rate_l_per_h.iter().all(|f| f.is_finite()));
    // No temporary file is left behind.
    assert!(std::fs::read_dir(d.path()).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .starts_with('.')));
}

fn summary_value<'a>(out: &'a str, key: &str) -> &'a str {
    out.lines()
        .find(|l| l.trim_start_matches("- ").starts_with(key))
        .map(|l| l.split(':').nth(1).unwrap().trim())
        .unwrap_or("")
}

#[test]
fn analyze_agrees_with_the_run_summary() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("run.parquet").display().to_string();
    let run = stopgo(&["run", "experiment-c", "--out", &p]);
    let (rout, rerr) = text(&run);
    assert!(run.status.success(), "{rerr}");
    let an = stopgo(&["analyze", &p]);
    let (aout, aerr) = text(&an);
    assert!(an.status.success(), "{aerr}");
    for key in ["mean speed", "max inst. std", "wave onset", "vehicles"] {
        assert_eq!(
            summary_value(&rout, key),
            summary_value(&aout, key),
            "{key}\n{rout}\n{aout}"
        );
        assert!(!summary_value(&rout, key).is_empty());
    }
    let js = stopgo(&[
        "analyze",
        &p,
        "--format",
        "json",
        "--intervals",
        "Exp. start=0,Waves start=60,Autonomy=218",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&js.stdout).unwrap();
    assert_eq!(v["intervals"].as_array().unwrap().len(), 3);
    assert_eq!(v["intervals"][2]["label"], "Autonomy");
    assert!(v["onset_s"].is_number());
}

/// A file in the data set's schema: nan rows, a vehicle with missing samples,
/// a wrapped cam_distance and no velocity for one vehicle.
fn recorded_file(dir: &Path) -> String {
    let mut s = String::from("exp_id,veh_id,length,height,make,year,model,timestamp,cam_distance,cam_velocity,cam_acceleration,leader_id,cam_leader_gap,follower_id,cam_follower_gap,obd_velocity,obd_fuel_rate\n");
    let l = 100.0;
    for k in 0..=300 {
        let t = k as f64 / 30.0;
        for id in 1..=4u32 {
            // Vehicle 1 oscillates; 2-4 cruise at 5 m/s.
            let (x0, v) = (
                25.0 * id as f64,
                if id == 1 { 5.0 + (t * 0.8).sin() } else { 5.0 },
            );
            let x = if id == 1 {
                x0 + 5.0 * t - ((t * 0.8).cos() - 1.0) / 0.8
            } else {
                x0 + 5.0 * t
            };
            if id == 3 && (100..130).contains(&k) {
                continue; // vehicle 3 missing samples
            }
            let a = if id == 1 { 0.8 * (t * 0.8).cos() } else { 0.0 };
            let vel = if id == 4 {
                "nan".to_string()
            } else {
                format!("{v}")
            };
            let fuel = if k % 50 == 0 {
                "nan".to_string()
            } else {
                "1.8".to_string()
            };
            let dist = if id == 2 { x % l } else { x };
            s += &format!("G,{id},4.5,1.5,Chevrolet,2014,Malibu,{t},{dist},{vel},{a},{},20.5,{},20.5,{v},{fuel}\n", id % 4 + 1, (id + 2) % 4 + 1);
        }
    }
    s += "G,2,4.5,1.5,Chevrolet,2014,Malibu,10.5,nan,nan,nan,nan,nan,nan,nan,nan,nan\n";
    write(dir, "recorded.csv", &s)
}

#[test]
fn analyze_recorded_data_in_three_formats() {
    let d = tempfile::tempdir().unwrap();
    let f = recorded_file(d.path());
    let md = stopgo(&[
        "analyze",
        &f,
        "--ring-length-m",
        "100",
        "--intervals",
        "Exp. start=0,Later=5",
    ]);
    let (out, err) = text(&md);
    assert!(md.status.success(), "{err}");
    // The ring's length was given: nothing assumed.
    assert!(!err.contains("assuming"), "{err}");
    assert!(
        out.contains("| Interval | Time (s) | Velocity st. dev. (m/s)"),
        "{out}"
    );
    // A recorded file without ring_length and no --ring-length-m: the 260 m ring is assumed,
    // and said so on stderr (stdout is the table alone).
    let assumed = stopgo(&["analyze", &f]);
    let (out2, err2) = text(&assumed);
    assert!(assumed.status.success(), "{err2}");
    assert!(
        err2.contains("has no ring_length; assuming the paper's 260 m ring"),
        "{err2}"
    );
    assert!(!out2.contains("assuming"), "{out2}");
    assert!(
        out.contains("| Exp. start | 0.0 |")
            && out.contains("| Later | 5.0 |")
            && out.contains("| Exp. end |"),
        "{out}"
    );
    assert!(out.contains("derived from cam_distance"), "{out}");
    // The nan fuel rows are filled by VT-Micro by default, and left out with --fuel-model none.
    assert!(out.contains("fuel samples filled by the model"), "{out}");
    let none = stopgo(&[
        "analyze",
        &f,
        "--ring-length-m",
        "100",
        "--fuel-model",
        "none",
    ]);
    assert!(!text(&none).0.contains("filled by the model"));
    let csv = stopgo(&[
        "analyze",
        &f,
        "--ring-length-m",
        "100",
        "--intervals",
        "Exp. start=0,Later=5",
        "--format",
        "csv",
    ]);
    let c = String::from_utf8_lossy(&csv.stdout).to_string();
    assert!(
        c.starts_with("label,start_s,end_s,mean_velocity_mps"),
        "{c}"
    );
    assert_eq!(c.lines().count(), 3);
    let js = stopgo(&[
        "analyze",
        &f,
        "--ring-length-m",
        "100",
        "--intervals",
        "Exp. start=0,Later=5",
        "--format",
        "json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&js.stdout).unwrap();
    let iv = &v["intervals"][0];
    // Mean speed: vehicles 2-4 at 5 m/s, vehicle 1 at 5 + sin: close to 5.
    let mean = iv["mean_velocity_mps"].as_f64().unwrap();
    assert!((mean - 5.0).abs() < 0.3, "{mean}");
    // Throughput: n / L * mean * 3600 with L = 100 m and 4 vehicles.
    assert!(
        (iv["throughput_veh_per_h"].as_f64().unwrap() - 4.0 / 100.0 * mean * 3600.0).abs() < 1e-6
    );
    // Fuel: 1.8 l/h at about 5 m/s is 10 l/100 km.
    assert!(
        (iv["fuel_l_per_100km"].as_f64().unwrap() - 10.0).abs() < 0.5,
        "{iv}"
    );
    for key in [
        "label",
        "start_s",
        "end_s",
        "velocity_std_mps",
        "braking_events_per_veh_km",
    ] {
        assert!(!iv[key].is_null(), "{key}");
    }
    assert!(v["onset_s"].is_null());
    assert!(v["tau_mps2"].is_number());
}

#[test]
fn analyze_bad_inputs() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path();
    let f = write(dir, "nocol.csv", "veh_id,cam_velocity\n1,3\n");
    fails_with(&["analyze", &f], &["nocol.csv", "timestamp"]);
    let f = write(
        dir,
        "text.csv",
        "veh_id,timestamp,cam_velocity\n1,0,3\n2,0,abc\n",
    );
    fails_with(
        &["analyze", &f],
        &["text.csv", "line 3", "cam_velocity", "abc"],
    );
    let f = write(
        dir,
        "back.csv",
        "veh_id,timestamp,cam_velocity\n1,0,3\n2,0,3\n1,1,3\n2,1,3\n1,0.5,3\n",
    );
    fails_with(&["analyze", &f], &["back.csv", "line 6", "out of order"]);
    let f = write(
        dir,
        "one.csv",
        "veh_id,timestamp,cam_velocity\n1,0,3\n1,1,3\n",
    );
    fails_with(&["analyze", &f], &["one.csv", "at least 2 vehicles"]);
    let f = write(
        dir,
        "ok.csv",
        "veh_id,timestamp,cam_velocity\n1,0,3\n2,0,3\n1,1,3\n2,1,3\n",
    );
    fails_with(
        &["analyze", &f, "--intervals", "A=0,B=50"],
        &["ok.csv", "interval `B`", "no samples"],
    );
    fails_with(
        &["analyze", &f, "--intervals", "A"],
        &["--intervals", "LABEL=START_S"],
    );
    fails_with(
        &["analyze", &dir.join("none.csv").display().to_string()],
        &["none.csv", "no such file"],
    );
}

#[test]
fn scenario_list_and_show() {
    let o = stopgo(&["scenario", "list"]);
    let out = text(&o).0;
    for n in [
        "ring-human-21",
        "ring-human-22",
        "sugiyama",
        "experiment-a",
        "experiment-b",
        "experiment-c",
    ] {
        assert!(out.contains(n), "{n}");
    }
    let d = tempfile::tempdir().unwrap();
    let shown = stopgo(&["scenario", "show", "experiment-a"]);
    let toml = text(&shown).0;
    for k in [
        "t_s = 126.0",
        "u_mps = 6.5",
        "t_s = 463.0",
        "duration_s = 567.0",
        "kind = \"follower-stopper\"",
        "dx0_m",
        "count = 21",
    ] {
        assert!(toml.contains(k), "{k} missing in\n{toml}");
    }
    // What show prints runs as a file.
    let f = write(d.path(), "a.toml", &toml);
    assert!(stopgo(&["run", &f, "--duration", "30"]).status.success());
}

#[test]
fn control_commands() {
    let o = stopgo(&[
        "control",
        "eval",
        "follower-stopper",
        "--gap-m",
        "12.375",
        "--dv-mps",
        "-3",
        "--v-lead-mps",
        "4",
        "--u-mps",
        "7",
    ]);
    assert_eq!(text(&o).0.trim(), "5.5");
    let o = stopgo(&["control", "step-response"]);
    let out = text(&o).0;
    assert!(
        out.contains("h1 (accelerate)") && out.contains("h2 (brake)"),
        "{out}"
    );
    let d = tempfile::tempdir().unwrap();
    let mut body = String::from("t_s,gap_m,v_av_mps,v_lead_mps,u_mps\n");
    for k in 0..200 {
        let t = k as f64 * 0.05;
        body += &format!("{t},{},6,{},7\n", 20.0 - 0.5 * t, 5.5);
    }
    let f = write(d.path(), "rec.csv", &body);
    for law in ["follower-stopper", "pi-saturation", "trained-human"] {
        let out = d.path().join(format!("{law}.csv"));
        let o = stopgo(&[
            "control",
            "replay",
            law,
            &f,
            "--out",
            &out.display().to_string(),
        ]);
        assert!(o.status.success(), "{law}: {}", text(&o).1);
        let res = std::fs::read_to_string(&out).unwrap();
        assert!(res.lines().next().unwrap().ends_with(",v_cmd_mps"));
        assert_eq!(res.lines().count(), 201);
    }
    let f2 = write(
        d.path(),
        "nou.csv",
        "t_s,gap_m,v_av_mps,v_lead_mps\n0,10,5,5\n",
    );
    fails_with(
        &[
            "control",
            "replay",
            "follower-stopper",
            &f2,
            "--out",
            &d.path().join("o.csv").display().to_string(),
        ],
        &["nou.csv", "u_mps"],
    );
    fails_with(
        &["control", "replay", "magic", &f2, "--out", "o.csv"],
        &["magic"],
    );
}

#[test]
fn report_prints_the_papers_numbers_beside() {
    let o = stopgo(&["run", "experiment-a", "--report"]);
    let out = text(&o).0;
    assert!(
        out.contains("| Autonomy 7.50m/s | 292.0 | 292 |")
            && out.contains("| 3.31 |")
            && out.contains("Table 5 layout"),
        "{out}"
    );
}

/// Runs and expects success; gives stdout and the `stopgo: note:` lines of stderr.
fn ok_with_notes(args: &[&str]) -> (String, Vec<String>) {
    let o = stopgo(args);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{args:?}: {err}");
    let notes = err
        .lines()
        .filter(|l| l.starts_with("stopgo: note:"))
        .map(String::from)
        .collect();
    (out, notes)
}

#[test]
fn thread_counts_beyond_what_the_work_and_machine_use_are_capped_with_a_note() {
    // 3000 threads for 2 runs: 2 at most, whatever the machine (never thousands of
    // stacks, which under a memory limit failed or aborted), the same result.
    let study = |threads: &str| {
        ok_with_notes(&[
            "study",
            "ring-human-22",
            "--duration",
            "5",
            "--seeds",
            "2",
            "--format",
            "csv",
            "--threads",
            threads,
        ])
    };
    let (two, notes) = study("2");
    assert!(notes.is_empty(), "{notes:?}");
    let (many, notes) = study("3000");
    assert_eq!(two, many);
    assert_eq!(notes.len(), 1, "{notes:?}");
    assert!(
        notes[0].starts_with("stopgo: note: --threads 3000: ") && notes[0].contains(" (2 runs, "),
        "{notes:?}"
    );
    // One run's steps: 22 vehicles are one block of 512, so one thread.
    let (one, notes) = ok_with_notes(&["run", "ring-human-22", "--duration", "2"]);
    assert!(notes.is_empty(), "{notes:?}");
    let (eight, notes) =
        ok_with_notes(&["run", "ring-human-22", "--duration", "2", "--threads", "8"]);
    assert_eq!(one, eight);
    assert_eq!(notes.len(), 1, "{notes:?}");
    assert!(
        notes[0].starts_with("stopgo: note: --threads 8: 1 used (1 block of 512 vehicles, "),
        "{notes:?}"
    );
    // A sweep of 4 runs.
    let d = tempfile::tempdir().unwrap();
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/bad_inputs/sweep/ok.toml");
    let out = |n: &str| d.path().join(n).to_str().unwrap().to_string();
    let (_, notes) = ok_with_notes(&[
        "sweep",
        spec.to_str().unwrap(),
        "--out",
        &out("a.csv"),
        "--threads",
        "1",
    ]);
    assert!(notes.is_empty(), "{notes:?}");
    let (_, notes) = ok_with_notes(&[
        "sweep",
        spec.to_str().unwrap(),
        "--out",
        &out("b.csv"),
        "--threads",
        "3000",
    ]);
    assert_eq!(notes.len(), 1, "{notes:?}");
    assert!(
        notes[0].contains("--threads 3000: ") && notes[0].contains(" (4 runs, "),
        "{notes:?}"
    );
    assert_eq!(
        std::fs::read(out("a.csv")).unwrap(),
        std::fs::read(out("b.csv")).unwrap()
    );
}

#[test]
fn study_runs_seeds_in_parallel_with_the_same_result_as_one_thread() {
    let args = |threads: &str| {
        vec![
            "study",
            "experiment-a",
            "--seeds",
            "4",
            "--first-seed",
            "3",
            "--duration",
            "200",
            "--format",
            "json",
            "--threads",
        ]
        .into_iter()
        .chain(std::iter::once(threads))
        .map(String::from)
        .collect::<Vec<_>>()
    };
    let run = |threads: &str| {
        let a = args(threads);
        let refs: Vec<&str> = a.iter().map(String::as_str).collect();
        let o = stopgo(&refs);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{err}");
        out
    };
    let one = run("1");
    assert_eq!(one, run("3"), "threads must not change the result");
    let v: serde_json::Value = serde_json::from_str(&one).unwrap();
    assert_eq!(v["seeds"], serde_json::json!([3, 4, 5, 6]));
    let first = &v["intervals"][0];
    assert_eq!(first["label"], "Exp. start");
    assert_eq!(first["seeds"], 4);
    // The study's mean is the mean of the single runs: seed 3 alone, by `run`.
    let d = tempfile::tempdir().unwrap();
    let mut per_seed = Vec::new();
    for seed in ["3", "4", "5", "6"] {
        let p = d.path().join(format!("s{seed}.csv"));
        let o = stopgo(&[
            "run",
            "experiment-a",
            "--seed",
            seed,
            "--duration",
            "200",
            "--out",
            p.to_str().unwrap(),
        ]);
        assert!(o.status.success());
        let o = stopgo(&[
            "analyze",
            p.to_str().unwrap(),
            "--format",
            "json",
            "--intervals",
            "Exp. start=0,Autonomy 6.50m/s=126",
        ]);
        let a: serde_json::Value = serde_json::from_str(&text(&o).0).unwrap();
        per_seed.push(
            a["intervals"].as_array().unwrap().last().unwrap()["velocity_std_mps"]
                .as_f64()
                .unwrap(),
        );
    }
    let mean = per_seed.iter().sum::<f64>() / 4.0;
    let study = v["intervals"]
        .as_array()
        .unwrap()
        .iter()
        .find(|i| i["label"] == "Autonomy 6.50m/s")
        .unwrap()["velocity_std_mps"]["mean"]
        .as_f64()
        .unwrap();
    assert!(
        (study - mean).abs() < 1e-9,
        "{study} vs {mean} ({per_seed:?})"
    );
}

#[test]
fn study_prints_the_papers_numbers_and_refuses_bad_options() {
    let o = stopgo(&["study", "experiment-c", "--seeds", "2", "--duration", "260"]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    for k in [
        "# experiment-c: 2 seeds (1-2)",
        "| paper |",
        "| 3.85 |",
        "collisions: 0",
        "Table 5 layout",
    ] {
        assert!(out.contains(k), "`{k}` missing in {out}");
    }
    fails_with(&["study", "experiment-a", "--seeds", "0"], &["--seeds"]);
    fails_with(&["study", "experiment-a", "--threads", "0"], &["--threads"]);
    fails_with(&["study", "nope"], &["nope"]);
}

#[test]
fn runs_that_cannot_fit_in_memory_are_refused_before_they_start() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rep");
    common::fails_with(
        &["report", "ring-large", "--out", out.to_str().unwrap()],
        &["ring-large", "in memory", "--out FILE"],
    );
    assert!(!out.exists());
    common::fails_with(
        &["run", "ring-large", "--plots", out.to_str().unwrap()],
        &["--plots", "in memory"],
    );
    common::fails_with(
        &["run", "ring-human-22", "--out", "/no/such/dir/x.csv"],
        &["/no/such/dir/x.csv"],
    );
    common::fails_with(
        &["run", "ring-human-22", "--out", "x.csv", "--output-hz", "7"],
        &["--output-hz", "whole number"],
    );
    common::fails_with(
        &["run", "ring-human-22", "--duration", "1e12"],
        &["duration_s"],
    );
}

#[test]
fn soak_runs_its_cases_and_counts_failures() {
    // Cases 24 and 998 once ended in an AV collision (docs/reliability.md); now none does.
    for first in ["24", "998"] {
        let out = ok(&["soak", "--first", first, "--runs", "2", "--threads", "1"]);
        for line in [
            "AV collisions:     0",
            "errors:            0",
            "non-finite values: 0",
        ] {
            assert!(out.contains(line), "{out}");
        }
        assert!(!out.contains("FAILED"), "{out}");
    }
    let shown = ok(&["soak", "--first", "998", "--show"]);
    assert!(
        shown.contains("follower-stopper") && shown.contains("[road]"),
        "{shown}"
    );
    fails_with(&["soak", "--runs", "0"], &["--runs"]);
    fails_with(&["soak", "--threads", "0"], &["--threads"]);
}

/// An open road with an inflow and loop detectors (docs/metrics.md, Detectors).
const OPEN_ROAD: &str = r#"name = "open-test"
duration_s = 150.0
step_s = 0.1
output_hz = 10.0
[road]
kind = "open"
length_m = 2000.0
[vehicles]
count = 0
length_m = 5.0
[human.model]
kind = "idm"
[noise]
kind = "none"
[fuel]
kind = "none"
[inflow]
demand_veh_per_h = 1800
length_m = 5.0
[detectors]
positions_m = [500.0, 1500.0]
period_s = 60.0
"#;

#[test]
fn run_detectors_writes_the_rows_and_the_open_roads_summary() {
    let d = tempfile::tempdir().unwrap();
    let f = write(d.path(), "open.toml", OPEN_ROAD);
    for ext in ["csv", "parquet"] {
        let det = d.path().join(format!("det.{ext}"));
        let traj = d.path().join(format!("t.{ext}"));
        let out = ok(&[
            "run",
            &f,
            "--detectors",
            det.to_str().unwrap(),
            "--out",
            traj.to_str().unwrap(),
        ]);
        for k in [
            "entered:           ",
            "left:              ",
            "on the road:       ",
            "queued:            0 (longest 0)",
            "mean travel time:  ",
            "detector 0:        500 m, mean flow ",
            "detector 1:        1500 m, mean flow ",
            "detectors:         ",
        ] {
            assert!(out.contains(k), "{k} missing in {out}");
        }
        // Two full periods and the last half one, two detectors each.
        let rows = stopgo_io::read_detectors(&det).unwrap();
        assert_eq!(rows.len(), 6, "{rows:?}");
        assert!(out.contains(&format!("({} rows)", rows.len())), "{out}");
        assert_eq!(
            rows.iter().map(|r| r.complete).collect::<Vec<_>>(),
            [true, true, true, true, false, false]
        );
        let steady = rows
            .iter()
            .find(|r| r.detector == 0 && r.period_start_s == 60.0)
            .unwrap();
        assert_eq!(steady.count, 30, "{steady:?}"); // 1800 veh/h, regular arrivals
        assert_eq!(steady.flow_veh_per_h, 1800.0);
        // The summary's mean flow is the detector's count over the run.
        let total: u64 = rows
            .iter()
            .filter(|r| r.detector == 0)
            .map(|r| r.count)
            .sum();
        assert!(out.contains(&format!("({total} vehicles)")), "{out}");
        // The trajectory: a lane column, no ring length on an open road.
        let tr = stopgo_io::read_trajectory(&traj).unwrap();
        assert_eq!(tr.ring_length_m, None);
        assert!(!tr.lane.is_empty() && tr.lane.iter().all(|&l| l == 0));
        // Nothing left beside the files.
        let names: Vec<String> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with('.'))
            .collect();
        assert!(names.is_empty(), "{names:?}");
    }
    {
        let csv = std::fs::read_to_string(d.path().join("det.csv")).unwrap();
        assert!(csv.starts_with("detector,position_m,period_start_s,period_end_s,count,flow_veh_per_h,time_mean_speed_mps,space_mean_speed_mps,occupancy,complete\n"));
    }
    let head = std::fs::read_to_string(d.path().join("t.csv")).unwrap();
    let second = head.lines().nth(1).unwrap();
    assert!(
        second.ends_with(",,,,0"),
        "empty ring_length, v_cmd, u; lane 0: {second}"
    );
    // A ring without [detectors]: the flag is refused before the run, naming it.
    let det = d.path().join("x.csv");
    fails_with(
        &["run", "ring-human-22", "--detectors", det.to_str().unwrap()],
        &["--detectors", "ring-human-22", "[detectors]"],
    );
    assert!(!det.exists());
}
