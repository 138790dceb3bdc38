//! End to end on a real Slurm: a sweep split into a 4-task array job and merged by a
//! dependent job gives the same bytes as the sweep run here in one shard.
//!
//! The cluster is the single-node one of `examples/slurm/local-cluster.sh` (munged,
//! slurmctld and slurmd of Debian's `slurm-wlm` and `munge` packages, started as root into
//! a temporary state folder on free ports, stopped at the end); the jobs are submitted with
//! `examples/slurm/submit.sh --wait`. Without `sbatch` and `slurmctld` on PATH, or when not
//! root, the test prints a note and passes, unless STOPGO_REQUIRE_SLURM=1 (as scripts/test.sh
//! sets when it runs as root), where that is a failure. STOPGO_SKIP_SLURM_TEST=1 skips it
//! always. STOPGO_SLURM_STATE_DIR names a state folder to use instead of a
//! temporary one; a cluster already up there is reused and left running.
#![cfg(unix)]

use std::fmt::Write as _;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The spec: 2 values × 3 seeds of 30 s on the 22-car ring, a few seconds of work in all.
const SPEC: &str = r#"scenario = "ring-human-22"
seeds = [1, 2, 3]

[set]
duration_s = 30.0

[grid]
"human.model.vm_mps" = [9.0, 10.5]
"#;

/// Array tasks (shards) of the Slurm run.
const TASKS: usize = 4;

fn examples_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/slurm")
}

fn on_path(name: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|paths| {
        std::env::split_paths(&paths).any(|d| {
            let p = d.join(name);
            p.is_file()
                && std::fs::metadata(&p).is_ok_and(|m| {
                    use std::os::unix::fs::PermissionsExt;
                    m.permissions().mode() & 0o111 != 0
                })
        })
    })
}

/// Why the test cannot run here, if it cannot.
fn missing_slurm() -> Option<String> {
    let mut why = Vec::new();
    for exe in ["sbatch", "slurmctld"] {
        if !on_path(exe) {
            why.push(format!("`{exe}` is not on PATH"));
        }
    }
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        why.push("not running as root".to_string());
    }
    (!why.is_empty()).then(|| why.join(", "))
}

/// What a command did.
struct Ran {
    status: Option<i32>,
    timed_out: bool,
    stdout: String,
    stderr: String,
}

impl Ran {
    fn ok(&self) -> bool {
        !self.timed_out && self.status == Some(0)
    }
    fn describe(&self, what: &str) -> String {
        let end = if self.timed_out {
            "timed out".to_string()
        } else {
            format!("exit status {:?}", self.status)
        };
        format!(
            "{what}: {end}\n--- stdout\n{}\n--- stderr\n{}",
            self.stdout, self.stderr
        )
    }
}

/// Runs `cmd` in its own process group with no inherited Slurm job variables, killing the
/// whole group after `limit`. Output goes to files, so a chatty child never blocks.
fn run(mut cmd: Command, slurm_conf: Option<&Path>, limit: Duration) -> Ran {
    for (k, _) in std::env::vars_os() {
        let k = k.to_string_lossy().to_string();
        if k.starts_with("SLURM_") || k.starts_with("SBATCH_") || k.starts_with("SALLOC_") {
            cmd.env_remove(&k);
        }
    }
    if let Some(conf) = slurm_conf {
        cmd.env("SLURM_CONF", conf);
    }
    let out = tempfile::tempfile().expect("temp file");
    let err = tempfile::tempfile().expect("temp file");
    cmd.stdin(Stdio::null())
        .stdout(out.try_clone().unwrap())
        .stderr(err.try_clone().unwrap())
        .process_group(0);
    let mut child = cmd.spawn().unwrap_or_else(|e| panic!("spawn {cmd:?}: {e}"));
    let start = Instant::now();
    let (status, timed_out) = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break (s.code(), false);
        }
        if start.elapsed() > limit {
            // SAFETY: signals the child's own process group (its pid is the group id).
            unsafe { libc::kill(-(child.id() as i32), libc::SIGKILL) };
            let _ = child.wait();
            break (None, true);
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let read = |mut f: std::fs::File| {
        use std::io::{Read, Seek};
        let mut s = String::new();
        f.rewind().unwrap();
        let _ = f.read_to_string(&mut s);
        s
    };
    Ran {
        status,
        timed_out,
        stdout: read(out),
        stderr: read(err),
    }
}

fn script(name: &str) -> Command {
    Command::new(examples_dir().join(name))
}

/// The last `n` lines of a file, or a note that it is missing.
fn tail(path: &Path, n: usize) -> String {
    match std::fs::read_to_string(path) {
        Ok(s) => {
            let lines: Vec<&str> = s.lines().collect();
            lines[lines.len().saturating_sub(n)..].join("\n")
        }
        Err(e) => format!("({e})"),
    }
}

/// The local cluster; stopped on drop (panics included) if this test started it.
struct Cluster {
    state: PathBuf,
    started_here: bool,
    _temp: Option<tempfile::TempDir>,
}

impl Cluster {
    fn conf(&self) -> PathBuf {
        self.state.join("slurm.conf")
    }

    fn start() -> Cluster {
        let (state, temp) = match std::env::var_os("STOPGO_SLURM_STATE_DIR") {
            Some(d) => (PathBuf::from(d), None),
            None => {
                let t = tempfile::Builder::new()
                    .prefix("stopgo-slurm-")
                    .tempdir_in("/tmp") // short: the munge socket's path must fit in 108 bytes
                    .expect("temp dir");
                (t.path().to_path_buf(), Some(t))
            }
        };
        let mut status = script("local-cluster.sh");
        status.arg("status").arg(&state);
        if run(status, None, Duration::from_secs(30)).ok() {
            eprintln!(
                "slurm: reusing the cluster already up in {}",
                state.display()
            );
            return Cluster {
                state,
                started_here: false,
                _temp: temp,
            };
        }
        let mut start = script("local-cluster.sh");
        start.arg("start").arg(&state);
        if temp.is_some() {
            // Free ports, so neither another Slurm on this machine nor a second run clashes.
            // Both held at once, so they differ; freed before the daemons bind them.
            let bind = || std::net::TcpListener::bind("127.0.0.1:0").expect("a free port");
            let (a, b) = (bind(), bind());
            let port = |l: &std::net::TcpListener| l.local_addr().unwrap().port().to_string();
            start.env("LOCAL_SLURM_CTLD_PORT", port(&a));
            start.env("LOCAL_SLURM_SLURMD_PORT", port(&b));
        }
        start.env("LOCAL_SLURM_TIMEOUT", "60");
        // Stop on drop even if the start half-failed.
        let cluster = Cluster {
            state,
            started_here: true,
            _temp: temp,
        };
        let r = run(start, None, Duration::from_secs(120));
        assert!(r.ok(), "{}", r.describe("local-cluster.sh start"));
        eprint!("{}", r.stdout);
        cluster
    }

    /// The daemons' logs and the job logs in `outdir`, for a failure message.
    fn diagnostics(&self, outdir: &Path) -> String {
        let mut s = String::new();
        for log in ["slurmctld.log", "slurmd.log", "munge/munged.log"] {
            let _ = write!(
                s,
                "\n----- {log} (last lines)\n{}",
                tail(&self.state.join(log), 40)
            );
        }
        let mut logs: Vec<PathBuf> = std::fs::read_dir(outdir)
            .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
            .unwrap_or_default();
        logs.retain(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("slurm-") && n.ends_with(".out"))
        });
        logs.sort();
        for p in logs {
            let _ = write!(s, "\n----- {}\n{}", p.display(), tail(&p, 40));
        }
        // One line per job, the fields that say what became of it.
        let mut q = Command::new("scontrol");
        q.args(["-o", "show", "job"]);
        let r = run(q, Some(&self.conf()), Duration::from_secs(20));
        let _ = write!(s, "\n----- jobs (scontrol -o show job)\n{}", r.stderr);
        for job in r.stdout.lines() {
            let fields: Vec<&str> = job
                .split_whitespace()
                .filter(|f| {
                    [
                        "JobId=",
                        "ArrayTaskId=",
                        "JobName=",
                        "JobState=",
                        "Reason=",
                        "ExitCode=",
                    ]
                    .iter()
                    .any(|k| f.starts_with(k))
                })
                .collect();
            let _ = writeln!(s, "{}", fields.join(" "));
        }
        s
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        if self.started_here {
            let mut stop = script("local-cluster.sh");
            stop.arg("stop").arg(&self.state);
            let r = run(stop, None, Duration::from_secs(60));
            if !r.ok() {
                eprintln!("{}", r.describe("local-cluster.sh stop"));
            }
        }
    }
}

/// Where `a` and `b` first differ, for a failure message.
fn first_difference(a: &[u8], b: &[u8]) -> String {
    let (a, b) = (String::from_utf8_lossy(a), String::from_utf8_lossy(b));
    let (la, lb): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
    for i in 0..la.len().max(lb.len()) {
        if la.get(i) != lb.get(i) {
            return format!(
                "line {}: local {:?}, merged {:?} ({} and {} lines)",
                i + 1,
                la.get(i),
                lb.get(i),
                la.len(),
                lb.len()
            );
        }
    }
    "same lines, different line endings".to_string()
}

#[test]
fn slurm_array_and_merge_give_the_local_sweep_bytes() {
    if std::env::var("STOPGO_SKIP_SLURM_TEST").as_deref() == Ok("1") {
        eprintln!("note: slurm test skipped: STOPGO_SKIP_SLURM_TEST=1");
        return;
    }
    if let Some(why) = missing_slurm() {
        if std::env::var("STOPGO_REQUIRE_SLURM").as_deref() == Ok("1") {
            panic!("STOPGO_REQUIRE_SLURM=1 but Slurm cannot run here: {why}");
        }
        eprintln!(
            "note: slurm test skipped: {why} (install Debian's slurm-wlm and munge, run as root, \
             or set STOPGO_REQUIRE_SLURM=1 to make this a failure)"
        );
        return;
    }

    let work = tempfile::Builder::new()
        .prefix("stopgo-sweep-")
        .tempdir()
        .expect("temp dir");
    let dir = work.path();
    let spec = dir.join("sweep.toml");
    std::fs::write(&spec, SPEC).unwrap();
    let local = dir.join("local.csv");
    let outdir = dir.join("shards");
    let merged = dir.join("merged.csv");
    let stopgo = env!("CARGO_BIN_EXE_stopgo");

    // The reference: the whole sweep in one shard, here.
    let mut here = Command::new(stopgo);
    here.arg("sweep")
        .arg(&spec)
        .arg("--threads")
        .arg("2")
        .arg("--out")
        .arg(&local)
        .current_dir(dir);
    let r = run(here, None, Duration::from_secs(120));
    assert!(r.ok(), "{}", r.describe("stopgo sweep (local)"));
    let want = std::fs::read(&local).expect("local.csv");
    assert!(
        want.iter().filter(|&&b| b == b'\n').count() > 1,
        "local.csv holds no runs:\n{}",
        String::from_utf8_lossy(&want)
    );

    let cluster = Cluster::start();
    let mut submit = script("submit.sh");
    submit
        .arg("--wait")
        .arg(&spec)
        .arg(&outdir)
        .arg(&merged)
        .arg(TASKS.to_string())
        .env("STOPGO", stopgo)
        .current_dir(dir);
    let r = run(submit, Some(&cluster.conf()), Duration::from_secs(240));
    eprint!("{}", r.stdout);
    assert!(
        r.ok(),
        "{}\n{}",
        r.describe("submit.sh --wait"),
        cluster.diagnostics(&outdir)
    );
    for i in 1..=TASKS {
        let shard = outdir.join(format!("shard-{i}.csv"));
        assert!(
            shard.is_file(),
            "no {}{}",
            shard.display(),
            cluster.diagnostics(&outdir)
        );
    }
    let got = std::fs::read(&merged).unwrap_or_else(|e| {
        panic!(
            "{}: {e}\n{}",
            merged.display(),
            cluster.diagnostics(&outdir)
        )
    });
    assert!(
        got == want,
        "the merged file differs from the local one: {}\n{}",
        first_difference(&want, &got),
        cluster.diagnostics(&outdir)
    );
    eprintln!(
        "slurm: {TASKS} array tasks merged into {} bytes, identical to the local run",
        got.len()
    );
}
