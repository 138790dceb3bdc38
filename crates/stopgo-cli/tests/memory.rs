//! Memory grows with vehicles, not with vehicles × samples: a 200,000-vehicle, 60 s run
//! (12 million vehicle-samples at 10 Hz) stays under 300 MB of peak resident memory.
//! The run follows the paper's protocol on `ring-large`'s road: humans drive, the
//! "Waves start" interval fixes the braking threshold's source, and the AVs engage at 30 s.
//! This file holds one test only, so the child's peak is the only one the process sees.

mod common;

/// Peak resident set size of the waited-for children of this process, in bytes.
fn children_peak_rss_bytes() -> u64 {
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: getrusage writes into the struct we own.
    let rc = unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut ru) };
    assert_eq!(rc, 0);
    ru.ru_maxrss as u64 * 1024 // kilobytes on Linux
}

#[test]
fn a_200k_vehicle_minute_stays_under_300_mb() {
    let dir = tempfile::tempdir().unwrap();
    let base = common::ok(&["scenario", "show", "ring-large"]);
    let text = base
        .replace("count = 1000000", "count = 200000")
        .replace("length_m = 11818181.8", "length_m = 2363636.36")
        .replace("duration_s = 600.0", "duration_s = 60.0")
        .replace("name = \"ring-large\"", "name = \"ring-200k\"")
        .replace(
            "[[intervals]]\nlabel = \"Controlled\"\nstart_s = 0.0\n",
            "[[intervals]]\nlabel = \"Exp. start\"\nstart_s = 0.0\n\n[[intervals]]\nlabel = \"Waves start\"\nstart_s = 10.0\n\n[[intervals]]\nlabel = \"Autonomy 7.00m/s\"\nstart_s = 30.0\n",
        )
        .replace("[[events]]\nt_s = 0.0\n", "[[events]]\nt_s = 30.0\n");
    assert!(
        text.contains("label = \"Waves start\"") && text.contains("t_s = 30.0"),
        "{text}"
    );
    assert!(
        text.contains("count = 200000") && text.contains("duration_s = 60.0"),
        "{text}"
    );
    let path = common::write(dir.path(), "ring-200k.toml", &text);
    let csv = dir.path().join("out.csv");
    let out = common::ok(&[
        "run",
        &path,
        "--out",
        csv.to_str().unwrap(),
        "--output-hz",
        "0.1",
    ]);
    assert!(out.contains("vehicles:          200000 (9090 AV)"), "{out}");
    assert!(out.contains("collisions:        0"), "{out}");
    // The thinned file holds 7 frames (0, 10, ..., 60 s) of 200,000 rows, and a header.
    let rows = std::io::BufRead::lines(std::io::BufReader::new(std::fs::File::open(&csv).unwrap()))
        .count();
    assert_eq!(rows, 7 * 200_000 + 1);
    let peak = children_peak_rss_bytes();
    eprintln!(
        "peak resident memory of the children: {:.1} MB",
        peak as f64 / 1e6
    );
    assert!(peak < 300_000_000, "peak {peak} bytes");
}
