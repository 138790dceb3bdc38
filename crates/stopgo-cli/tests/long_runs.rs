//! A run's memory does not grow with its length, under the paper's braking rule too.
//!
//! `ring-human-22` scaled to 50,000 vehicles on twice its length forms no wave, so
//! under `braking_tau_from = "waves-or-onset"` (its own) the braking threshold's
//! source is never settled before the end: an onset could come at any frame. The
//! online metrics then keep every deceleration peak until the end, in memory up to a
//! fixed budget and in a temporary file beyond it (docs/engine.md, "Memory and
//! limits"). Runs of 10 s and 40 s, each in its own child process, must peak within an
//! eighth of each other, and a megabyte (before the file, the long one held about 45 MB more).
#![cfg(unix)]

mod common;

use std::io::Read;
use std::process::{Command, Stdio};

/// Runs `stopgo args` with `TMPDIR=tmp`; returns its stdout and its peak
/// resident set size in bytes (from `wait4`'s rusage, this child's alone).
// The child is reaped by `wait4`, not `Child::wait` (which gives no rusage).
#[allow(clippy::zombie_processes)]
fn run_measured(args: &[&str], tmp: &std::path::Path) -> (String, u64) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_stopgo"))
        .args(args)
        .env("TMPDIR", tmp)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("runs");
    let (mut out, mut err) = (String::new(), String::new());
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let mut status = 0;
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: waits for our own child, writing into a status and a struct we own.
    let pid = unsafe { libc::wait4(child.id() as libc::pid_t, &mut status, 0, &mut ru) };
    assert_eq!(pid, child.id() as libc::pid_t, "wait4");
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "{args:?}: status {status}: {err}"
    );
    (out, ru.ru_maxrss as u64 * 1024) // kilobytes on Linux
}

#[test]
fn a_long_run_without_waves_peaks_as_high_as_a_short_one() {
    let dir = tempfile::tempdir().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let base = common::ok(&["scenario", "show", "ring-human-22"]);
    // 22 vehicles on 260 m: 50,000 on twice 50,000 / 22 * 260 m.
    let text = base
        .replace("name = \"ring-human-22\"", "name = \"ring-human-50k\"")
        .replace("count = 22\n", "count = 50000\n")
        .replace("fleet = \"paper\"\n", "length_m = 4.5\n")
        .replace("length_m = 260.0\n", "length_m = 1181818.18\n");
    for needle in [
        "count = 50000",
        "length_m = 1181818.18",
        "braking_tau_from = \"waves-or-onset\"",
    ] {
        assert!(text.contains(needle), "{needle}: {text}");
    }
    let path = common::write(dir.path(), "ring-human-50k.toml", &text);
    let mut peaks = Vec::new();
    for duration in ["10", "40"] {
        let (out, peak) = run_measured(&["run", &path, "--duration", duration], tmp.path());
        assert!(out.contains("vehicles:          50000 (0 AV)"), "{out}");
        assert!(out.contains("wave onset:        no wave"), "{out}");
        eprintln!(
            "{duration} s: peak resident memory {:.1} MB",
            peak as f64 / 1e6
        );
        peaks.push(peak);
    }
    // The file's name is gone as soon as it is made, and the file with the run.
    let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().collect();
    assert!(left.is_empty(), "left in TMPDIR: {left:?}");
    // What still grows is the peak trackers' stacks (each signal's backward
    // records, with the log of the length): 35 MB then 38.5 MB when measured;
    // before the file the 40 s run took about 80 MB.
    let (short, long) = (peaks[0], peaks[1]);
    assert!(
        long <= short + short / 8 + 1_000_000,
        "the 40 s run peaks at {long} bytes, the 10 s one at {short}"
    );
}
