//! `stopgo study capacity-drop` (docs/studies.md, section 6): one seed of the calibrated
//! lane drop gives a row with a breakdown, a pre-queue maximum above the discharge, and the
//! drop those two give; a detector the scenario lacks is refused before anything runs.

mod common;

use common::{fails_with, stopgo, text};

fn examples() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples")
}

#[test]
fn one_seed_of_the_calibrated_lane_drop_has_a_drop() {
    let sc = examples().join("lane-drop-calibrated.toml");
    let o = stopgo(&[
        "study",
        "capacity-drop",
        &sc.display().to_string(),
        "--upstream",
        "3",
        "--downstream",
        "5",
        "--queue-speed",
        "24",
        "--skip",
        "300",
    ]);
    let (out, err) = text(&o);
    assert!(o.status.success(), "{err}");
    let mut lines = out.lines();
    assert_eq!(
        lines.next().unwrap(),
        "seed,upstream_m,downstream_m,breakdown_s,pre_queue_max_veh_per_h,pre_queue_max_at_s,discharge_veh_per_h,discharge_periods,drop_percent,discharge_all_veh_per_h,discharge_all_periods,drop_all_percent"
    );
    let row: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(row.len(), 12, "{row:?}");
    assert_eq!(&row[..3], ["1", "7500", "8500"]);
    let f = |k: usize| row[k].parse::<f64>().unwrap();
    assert!(
        f(3) > 0.0 && f(5) + 300.0 <= f(3),
        "the window ends by the breakdown"
    );
    let (pre, all, drop_all) = (f(4), f(9), f(11));
    assert!(pre > all, "seed 1 has a drop: {pre} > {all}");
    assert!((drop_all - 100.0 * (1.0 - all / pre)).abs() < 0.01);
    assert!(err.contains("capacity drop:"), "{err}");
}

#[test]
fn a_missing_detector_or_no_seed_is_refused() {
    fails_with(
        &[
            "study",
            "capacity-drop",
            "lane-drop",
            "--upstream",
            "9",
            "--downstream",
            "3",
        ],
        &["no upstream detector 9", "detectors 0 to 4"],
    );
    fails_with(
        &[
            "study",
            "capacity-drop",
            "lane-drop",
            "--upstream",
            "2",
            "--downstream",
            "3",
            "--seeds",
            "0",
        ],
        &["--seeds must be at least 1"],
    );
}
