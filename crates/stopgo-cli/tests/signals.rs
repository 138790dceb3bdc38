//! Interrupted runs: SIGINT and SIGTERM remove the temporary file being written
//! and exit with status 130 and one line; a run killed with SIGKILL leaves it, and
//! the next run to the same output removes it; a closed stdout (`| head`) is not a panic.

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The files in `dir`.
fn files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect()
}

/// A long `stopgo run` to `out` in `dir`, once its temporary file is there (it is writing).
fn writing_run(dir: &std::path::Path, out: &std::path::Path, stderr: Stdio) -> std::process::Child {
    let mut child = Command::new(env!("CARGO_BIN_EXE_stopgo"))
        .args(["run", "ring-human-22", "--duration", "200000", "--out"])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .unwrap();
    let start = Instant::now();
    while files(dir).is_empty() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no temporary file"
        );
        assert!(child.try_wait().unwrap().is_none(), "the run ended early");
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

fn interrupted_run_leaves_nothing(signal: i32) {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("t.csv");
    let mut child = writing_run(d.path(), &out, Stdio::piped());
    std::thread::sleep(Duration::from_millis(200));
    // SAFETY: signalling a child this test started.
    unsafe { libc::kill(child.id() as i32, signal) };
    let status = child.wait().unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert_eq!(status.code(), Some(130), "signal {signal}: {err}");
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].starts_with("stopgo: interrupted") && lines[0].contains("1 temporary file"),
        "{err}"
    );
    assert!(files(d.path()).is_empty(), "left {:?}", files(d.path()));
}

#[test]
fn sigint_removes_the_temporary_file() {
    interrupted_run_leaves_nothing(libc::SIGINT);
}

#[test]
fn sigterm_removes_the_temporary_file() {
    interrupted_run_leaves_nothing(libc::SIGTERM);
}

#[test]
fn a_closed_stdout_ends_quietly() {
    // A scenario whose TOML (about 100 kB) is more than a pipe holds, so the
    // printing is still going on when the reader goes away.
    let d = tempfile::tempdir().unwrap();
    let n = 20_000;
    let big = d.path().join("big.toml");
    std::fs::write(
        &big,
        format!(
            "name = \"big\"\nduration_s = 10.0\nstep_s = 0.05\noutput_hz = 10.0\nseed = 1\n\n\
             [road]\nkind = \"ring\"\nlength_m = {}\n\n[vehicles]\ncount = {n}\nlengths_m = [{}]\n",
            n * 12,
            vec!["4.5"; n].join(", ")
        ),
    )
    .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_stopgo"))
        .args(["scenario", "show"])
        .arg(&big)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Read one byte and close the pipe, as `| head -c1` does.
    let mut stdout = child.stdout.take().unwrap();
    let mut one = [0u8; 1];
    stdout.read_exact(&mut one).unwrap();
    drop(stdout);
    let status = child.wait().unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.trim().is_empty(), "{err}");
    // SIGPIPE ends it, as it ends `cat` (no panic, no error line).
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(status.signal(), Some(libc::SIGPIPE), "{status:?}: {err}");
}

#[test]
fn an_interrupted_sweep_keeps_its_journal_and_resumes_to_the_same_bytes() {
    let d = tempfile::tempdir().unwrap();
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/studies/set-point.toml");
    let sweep = |out: &Path| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_stopgo"));
        c.arg("sweep")
            .arg(&spec)
            .arg("--out")
            .arg(out)
            .args(["--shard", "1/10", "--threads", "1"]);
        c
    };
    let out = d.path().join("cut.csv");
    let mut child = sweep(&out).stderr(Stdio::piped()).spawn().unwrap();
    let journal = d.path().join("cut.csv.partial");
    let start = Instant::now();
    while std::fs::metadata(&journal).map_or(0, |m| m.len()) == 0 {
        assert!(start.elapsed() < Duration::from_secs(60), "no journal");
        std::thread::sleep(Duration::from_millis(10));
    }
    // SAFETY: signalling a child this test started.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let status = child.wait().unwrap();
    if status.code() == Some(130) {
        assert!(journal.is_file() && !out.exists(), "{:?}", files(d.path()));
    } // (else it had finished: the resume below is then a no-op)
    assert!(sweep(&out).status().unwrap().success());
    let whole = d.path().join("whole.csv");
    assert!(sweep(&whole).status().unwrap().success());
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&whole).unwrap());
}

#[test]
fn a_killed_runs_temporary_file_is_removed_by_the_next_run_to_the_same_output() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("t.csv");
    let mut child = writing_run(d.path(), &out, Stdio::null());
    child.kill().unwrap(); // SIGKILL: nothing is removed
    child.wait().unwrap();
    let left = files(d.path());
    assert!(
        left.len() == 1 && left[0].starts_with(&format!(".t.csv.tmp-{}-", child.id())),
        "{left:?}"
    );
    // A leftover of a live process (this test's) must stay.
    let live = format!(".t.csv.tmp-{}-0", std::process::id());
    std::fs::write(d.path().join(&live), "x").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_stopgo"))
        .args(["run", "ring-human-22", "--duration", "2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut left = files(d.path());
    left.sort();
    assert_eq!(left, [live, "t.csv".to_string()]);
}
