//! The research commands: `stopgo stability`, the wave speed of `stopgo analyze`,
//! and `stopgo calibrate`.

mod common;

use common::{fails_with, ok};

fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_str(&ok(args)).expect("JSON")
}

#[test]
fn stability_prints_the_promised_json_keys() {
    let v = json(&[
        "stability",
        "--model",
        "ov-ftl",
        "--ring-length-m",
        "260",
        "--vehicles",
        "22",
        "--format",
        "json",
    ]);
    for k in [
        "equilibrium_speed_mps",
        "equilibrium_gap_m",
        "string_stability",
        "unstable",
        "max_growth_rate_per_s",
        "wave_speed_mps",
        "unstable_density_range_veh_per_km",
        "eigenvalues",
        "period_s",
    ] {
        assert!(v.get(k).is_some(), "{k} missing in {v}");
    }
    assert_eq!(v["unstable"], true);
    assert!((v["equilibrium_gap_m"].as_f64().unwrap() - (260.0 / 22.0 - 4.5)).abs() < 1e-9);
    assert!(v["wave_speed_mps"].as_f64().unwrap() < 0.0);
    let range = v["unstable_density_range_veh_per_km"].as_array().unwrap();
    let density = 22.0 / 0.26;
    assert!(range[0].as_f64().unwrap() < density && density < range[1].as_f64().unwrap());
    assert_eq!(v["eigenvalues"].as_array().unwrap().len(), 2 * 22 - 1);

    // A stable ring: Seibold and Pohlmann's tuning on 260 m (models.md), no unstable range
    // crossed, and the scenario's human model with parameters changed by name.
    let v = json(&[
        "stability",
        "--scenario",
        "ring-human-22",
        "--param",
        "alpha_per_s=0.5",
        "--param",
        "beta_m2_per_s=20",
        "--param",
        "vm_mps=9.722",
        "--param",
        "d0_m=2.23",
        "--param",
        "d_star=2",
        "--vehicle-length-m",
        "4.5",
        "--format",
        "json",
    ]);
    assert_eq!(v["unstable"], false);
    assert!(v["max_growth_rate_per_s"].as_f64().unwrap() < 0.0);
    assert_eq!(v["vehicles"], 22);
    assert_eq!(v["ring_length_m"], 260.0);

    // The reaction time of the delayed model enters the analysis.
    let d = json(&[
        "stability",
        "--model",
        "ov-ftl-delayed",
        "--param",
        "reaction_s=0.5",
        "--ring-length-m",
        "230",
        "--vehicles",
        "22",
        "--format",
        "json",
    ]);
    let u = json(&[
        "stability",
        "--model",
        "ov-ftl",
        "--ring-length-m",
        "230",
        "--vehicles",
        "22",
        "--format",
        "json",
    ]);
    assert_eq!(d["reaction_s"], 0.5);
    assert!(
        d["max_growth_rate_per_s"].as_f64().unwrap() > u["max_growth_rate_per_s"].as_f64().unwrap()
    );
    let text = ok(&["stability", "--scenario", "sugiyama"]);
    assert!(
        text.contains("UNSTABLE") && text.contains("wave speed"),
        "{text}"
    );
}

#[test]
fn stability_refuses_bad_input_on_one_line() {
    fails_with(
        &["stability", "--model", "ov-ftl", "--vehicles", "22"],
        &["--ring-length-m"],
    );
    fails_with(
        &[
            "stability",
            "--model",
            "ov-ftl",
            "--ring-length-m",
            "-260",
            "--vehicles",
            "22",
        ],
        &["--ring-length-m", "-260"],
    );
    fails_with(
        &[
            "stability",
            "--model",
            "idm",
            "--param",
            "alpha_per_s=1",
            "--ring-length-m",
            "260",
            "--vehicles",
            "22",
        ],
        &["--param", "alpha_per_s", "idm"],
    );
    fails_with(
        &["stability", "--param", "vm_mps", "--scenario", "sugiyama"],
        &["--param", "NAME=VALUE"],
    );
    fails_with(
        &[
            "stability",
            "--param",
            "vm_mps=fast",
            "--scenario",
            "sugiyama",
        ],
        &["--param", "vm_mps", "not a number"],
    );
    fails_with(
        &["stability", "--scenario", "sugiyama", "--vehicles", "60"],
        &["do not fit"],
    );
    fails_with(&["stability", "--scenario", "no-such"], &["no-such"]);
}

#[test]
fn analyze_reports_a_wave_speed_for_intervals_with_waves() {
    let d = tempfile::tempdir().unwrap();
    let traj = d.path().join("sug.csv");
    let t = traj.to_str().unwrap();
    ok(&["run", "sugiyama", "--out", t]);
    let v = json(&["analyze", t, "--format", "json"]);
    let rows = v["intervals"].as_array().unwrap();
    let waves = rows.iter().find(|r| r["label"] == "Waves start").unwrap();
    let c = waves["wave_speed_mps"].as_f64().expect("a wave speed");
    assert!((-20.0..-2.0).contains(&c), "{c}");
    // Before the onset the spread is under the threshold: no waves, no speed.
    let start = rows.iter().find(|r| r["label"] == "Exp. start").unwrap();
    assert!(start["wave_speed_mps"].is_null(), "{start}");
    let csv = ok(&["analyze", t, "--format", "csv"]);
    assert!(
        csv.lines().next().unwrap().ends_with(",wave_speed_mps"),
        "{csv}"
    );
    let md = ok(&["analyze", t]);
    assert!(
        md.contains("Wave speed") && md.contains("Waves start: -"),
        "{md}"
    );
}
