//! Streaming writers: a run's streamed CSV and Parquet files are the in-memory
//! trajectory written out, byte for byte.

use parquet::file::reader::{FileReader, SerializedFileReader};
use std::path::Path;
use stopgo_core::observe::{FnObserver, Observer, TrajectoryRecorder};
use stopgo_core::{Scenario, Sim, StopgoError, Trajectory};
use stopgo_io::{read_trajectory, write_trajectory, TrajectoryWriter, ROW_GROUP_ROWS};

fn scenario(name: &str, duration_s: f64) -> Scenario {
    let mut sc = Scenario::built_in(name).unwrap();
    sc.duration_s = duration_s;
    sc
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn names_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    v.sort();
    v
}

fn row_groups(p: &Path) -> Vec<i64> {
    let r = SerializedFileReader::new(std::fs::File::open(p).unwrap()).unwrap();
    r.metadata()
        .row_groups()
        .iter()
        .map(|g| g.num_rows())
        .collect()
}

/// Equal row by row (NaN equals NaN; controllers compared by name).
fn same(a: &Trajectory, b: &Trajectory) {
    assert_eq!(a.len(), b.len());
    assert_eq!(a.exp_id, b.exp_id);
    assert_eq!(a.ring_length_m, b.ring_length_m);
    let eq = |x: &[f64], y: &[f64], what: &str| {
        for (k, (p, q)) in x.iter().zip(y).enumerate() {
            assert!(
                p == q || (p.is_nan() && q.is_nan()),
                "{what} row {k}: {p} vs {q}"
            );
        }
    };
    assert_eq!(a.veh_id, b.veh_id);
    eq(&a.length_m, &b.length_m, "length");
    eq(&a.timestamp_s, &b.timestamp_s, "timestamp");
    eq(&a.distance_m, &b.distance_m, "distance");
    eq(&a.velocity_mps, &b.velocity_mps, "velocity");
    eq(&a.acceleration_mps2, &b.acceleration_mps2, "acceleration");
    assert_eq!(a.leader_id, b.leader_id);
    eq(&a.leader_gap_m, &b.leader_gap_m, "leader gap");
    assert_eq!(a.follower_id, b.follower_id);
    eq(&a.follower_gap_m, &b.follower_gap_m, "follower gap");
    eq(&a.fuel_rate_l_per_h, &b.fuel_rate_l_per_h, "fuel");
    assert_eq!(a.role, b.role);
    eq(&a.position_m, &b.position_m, "position");
    let name = |t: &Trajectory, k: usize| t.controller_names[t.controller[k] as usize].clone();
    for k in 0..a.len() {
        assert_eq!(name(a, k), name(b, k), "controller row {k}");
    }
}

/// The rows of the frames with index % every == 0 (frames of `n` vehicles).
fn every_frame(tr: &Trajectory, n: usize, every: usize) -> Trajectory {
    let mut out = Trajectory::new(&tr.exp_id, tr.ring_length_m);
    for k in (0..tr.len()).filter(|k| (k / n).is_multiple_of(every)) {
        let mut r = tr.row(k);
        r.controller = out.intern_controller(&tr.controller_names[r.controller as usize]);
        out.push(&r);
    }
    out
}

#[test]
fn streamed_files_equal_the_recorded_trajectory_written_out() {
    let dir = tempfile::tempdir().unwrap();
    for (name, vehicles) in [("experiment-a", 21), ("ring-human-22", 22)] {
        // 150 s: the AV of Experiment A switches to FollowerStopper at 126 s.
        let sc = scenario(name, 150.0);
        let path = |tag: &str, ext: &str| dir.path().join(format!("{name}-{tag}.{ext}"));
        let mut rec = TrajectoryRecorder::new();
        let mut csv = TrajectoryWriter::create(path("stream", "csv")).unwrap();
        let mut pq = TrajectoryWriter::create(path("stream", "parquet")).unwrap();
        Sim::new(&sc)
            .unwrap()
            .run(&mut [&mut rec, &mut csv, &mut pq], &mut |_| {})
            .unwrap();
        let tr = rec.into_trajectory();
        let rows = vehicles * (150 * 30 + 1);
        assert_eq!(tr.len(), rows);
        assert!(rows > ROW_GROUP_ROWS, "more rows than one row group");
        assert_eq!(csv.rows_written(), rows as u64);
        assert_eq!(pq.rows_written(), rows as u64);
        if name == "experiment-a" {
            let used: std::collections::BTreeSet<&str> = tr
                .controller
                .iter()
                .map(|&c| tr.controller_names[c as usize].as_str())
                .collect();
            assert!(
                used.contains("human") && used.len() >= 2,
                "the AV changes controller mid-run: {used:?}"
            );
        }
        for ext in ["csv", "parquet"] {
            write_trajectory(&tr, &path("batch", ext)).unwrap();
            let (s, b) = (path("stream", ext), path("batch", ext));
            assert!(bytes(&s) == bytes(&b), "{name}.{ext}: streamed != batch");
            same(&read_trajectory(&s).unwrap(), &tr);
        }
        assert_eq!(
            row_groups(&path("stream", "parquet")),
            vec![ROW_GROUP_ROWS as i64, (rows - ROW_GROUP_ROWS) as i64]
        );
    }
    // Nothing but the final files.
    assert!(names_in(dir.path()).iter().all(|n| !n.starts_with('.')));
}

#[test]
fn every_3_equals_the_recorders_rows_at_those_frames() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario("experiment-a", 140.0);
    let mut all = TrajectoryRecorder::new();
    let mut third = TrajectoryRecorder::every(3);
    let mut csv = TrajectoryWriter::create(dir.path().join("s.csv"))
        .unwrap()
        .every(3);
    let mut pq = TrajectoryWriter::create(dir.path().join("s.parquet"))
        .unwrap()
        .every(3);
    Sim::new(&sc)
        .unwrap()
        .run(&mut [&mut all, &mut third, &mut csv, &mut pq], &mut |_| {})
        .unwrap();
    let filtered = every_frame(&all.trajectory, 21, 3);
    assert_eq!(filtered.len(), 21 * (140 * 10 + 1));
    same(&filtered, &third.trajectory);
    for ext in ["csv", "parquet"] {
        let b = dir.path().join(format!("b.{ext}"));
        write_trajectory(&filtered, &b).unwrap();
        let s = dir.path().join(format!("s.{ext}"));
        assert!(bytes(&s) == bytes(&b), "{ext}: every(3) != filtered rows");
        same(&read_trajectory(&s).unwrap(), &filtered);
    }
}

#[test]
fn a_failed_run_leaves_no_file_and_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario("ring-human-22", 150.0);
    let mut csv = TrajectoryWriter::create(dir.path().join("t.csv")).unwrap();
    let mut pq = TrajectoryWriter::create(dir.path().join("t.parquet")).unwrap();
    assert_eq!(names_in(dir.path()).len(), 2, "the temporaries exist");
    // Fails after a Parquet row group has gone to disk.
    let mut boom = FnObserver(|f: &stopgo_core::Frame| {
        if f.index == 3500 {
            Err(StopgoError::Invalid("boom".into()))
        } else {
            Ok(())
        }
    });
    let e = Sim::new(&sc)
        .unwrap()
        .run(&mut [&mut csv, &mut pq, &mut boom], &mut |_| {})
        .unwrap_err();
    assert_eq!(e, StopgoError::Invalid("boom".into()));
    assert!(pq.rows_written() > ROW_GROUP_ROWS as u64);
    drop((csv, pq));
    assert_eq!(names_in(dir.path()), Vec::<String>::new());

    // Dropped after a few frames, driven step by step.
    let sc = scenario("ring-human-22", 5.0);
    let mut sim = Sim::new(&sc).unwrap();
    let mut w = TrajectoryWriter::create(dir.path().join("u.parquet")).unwrap();
    w.start(&sim.run_info()).unwrap();
    for _ in 0..10 {
        sim.step(&mut [&mut w]).unwrap();
    }
    assert!(w.rows_written() > 0);
    drop(w);
    assert_eq!(names_in(dir.path()), Vec::<String>::new());
}

#[test]
fn a_bad_path_fails_before_the_run_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no-such-folder").join("t.csv");
    let e = TrajectoryWriter::create(&missing)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains(&missing.display().to_string()) && e.contains("does not exist"),
        "{e}"
    );
    let e = TrajectoryWriter::create(dir.path().join("t.txt"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("t.txt") && e.contains(".csv or .parquet"), "{e}");
    let folder = dir.path().join("d.csv");
    std::fs::create_dir(&folder).unwrap();
    let e = TrajectoryWriter::create(&folder).err().unwrap().to_string();
    assert!(e.contains("d.csv") && e.contains("folder"), "{e}");
    assert_eq!(names_in(dir.path()), vec!["d.csv".to_string()]);
}

#[test]
fn observer_errors_are_one_line_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.csv");
    let sc = scenario("ring-human-22", 1.0);
    let mut w = TrajectoryWriter::create(&p).unwrap();
    let outcome = Sim::new(&sc)
        .unwrap()
        .run(&mut [&mut w], &mut |_| {})
        .unwrap();
    assert_eq!(read_trajectory(&p).unwrap().len(), 22 * 31);
    // A second finish, or a second run, is refused.
    for e in [
        w.finish(&outcome).unwrap_err(),
        Sim::new(&sc)
            .unwrap()
            .run(&mut [&mut w], &mut |_| {})
            .unwrap_err(),
    ] {
        let StopgoError::Invalid(m) = e else {
            panic!("{e:?}")
        };
        assert!(
            m.contains(&p.display().to_string()) && !m.contains('\n'),
            "{m}"
        );
    }
}

#[test]
fn an_empty_table_is_written_alike_and_refused_on_reading() {
    // Written by either path the same bytes; read back, a file without rows is an
    // error (no metric can come of it: docs/reliability.md), not an empty trajectory.
    let dir = tempfile::tempdir().unwrap();
    for ext in ["csv", "parquet"] {
        let p = dir.path().join(format!("e.{ext}"));
        write_trajectory(&Trajectory::new("x", Some(260.0)), &p).unwrap();
        let e = read_trajectory(&p).unwrap_err().to_string();
        assert!(e.contains("no rows"), "{e}");
        let q = dir.path().join(format!("f.{ext}"));
        let mut w = TrajectoryWriter::create(&q).unwrap();
        w.begin("x", Some(260.0)).unwrap();
        w.close().unwrap();
        assert_eq!(bytes(&p), bytes(&q));
    }
}

#[test]
fn a_thinned_file_keeps_the_last_frame() {
    let dir = tempfile::tempdir().unwrap();
    let mut sc = stopgo_core::Scenario::built_in("ring-human-22").unwrap();
    sc.duration_s = 10.1; // frames at k/30 s up to 10.1 s: 304, the last at 10.1 s
    let path = dir.path().join("thin.csv");
    let mut w = stopgo_io::TrajectoryWriter::create(&path)
        .unwrap()
        .every(10);
    stopgo_core::Sim::new(&sc)
        .unwrap()
        .run(&mut [&mut w], &mut |_| {})
        .unwrap();
    let tr = stopgo_io::read_trajectory(&path).unwrap();
    let mut times: Vec<f64> = tr.timestamp_s.clone();
    times.dedup();
    assert_eq!(times.len(), 32, "frames 0, 10, ..., 300 and the last, 303");
    assert!((times[31] - 10.1).abs() < 1e-9, "{}", times[31]);
    assert!((times[30] - 10.0).abs() < 1e-9);
}
