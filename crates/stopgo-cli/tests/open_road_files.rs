//! An open road's trajectory file read back: analysed and drawn as an open road, not as
//! the paper's 260 m ring.

mod common;

use common::{stopgo, text};

#[test]
fn an_open_roads_file_is_analysed_and_drawn_as_an_open_road() {
    let d = tempfile::tempdir().unwrap();
    for ext in ["csv", "parquet"] {
        let t = d.path().join(format!("t.{ext}"));
        let t = t.to_str().unwrap();
        let o = stopgo(&["run", "open-road", "--duration", "300", "--out", t]);
        assert!(o.status.success(), "{}", text(&o).1);
        let o = stopgo(&["analyze", t, "--format", "json"]);
        let (out, err) = text(&o);
        assert!(o.status.success(), "{err}");
        assert!(!err.contains("assuming"), "{err}");
        // Throughput is the vehicles leaving per hour, not a ring's n / L times the speed.
        assert!(out.contains("throughput"), "{out}");
        let dir = d.path().join(format!("plots-{ext}"));
        let o = stopgo(&[
            "plot",
            t,
            "--kind",
            "spacetime",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o).1);
        let svg = std::fs::read_to_string(dir.join("spacetime.svg")).unwrap();
        assert!(svg.contains("Position along the road"));
        assert!(
            svg.contains("10000") || svg.contains("9000"),
            "the road's length on the axis"
        );
    }
    // A ring's file keeps its ring.
    let t = d.path().join("ring.csv");
    let t = t.to_str().unwrap();
    assert!(
        stopgo(&["run", "ring-human-22", "--duration", "20", "--out", t])
            .status
            .success()
    );
    let dir = d.path().join("ring-plots");
    assert!(stopgo(&[
        "plot",
        t,
        "--kind",
        "spacetime",
        "--out",
        dir.to_str().unwrap()
    ])
    .status
    .success());
    let svg = std::fs::read_to_string(dir.join("spacetime.svg")).unwrap();
    assert!(svg.contains("Position on the ring"));
}
