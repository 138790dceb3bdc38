//! Fuzzing on stable Rust: proptest-driven byte mutation of a seed corpus, for
//! the scenario parser, the trajectory readers (CSV and Parquet), the interval
//! parser and the sweep spec. Each input is a seed file with 1-8 random
//! mutations (bytes flipped, inserted, deleted or duplicated; tokens such as
//! `nan`, `-1e308` or `[[events]]` spliced in). A parser must never panic, and
//! what it accepts must hold its promises (a scenario validates and reads back
//! the same, a trajectory's numbers are finite and in range, ...).
//!
//! In CI each target runs proptest's default 256 cases from a fixed seed. To fuzz
//! for longer (docs/reliability.md):
//! `STOPGO_FUZZ_SEED=$RANDOM PROPTEST_CASES=20000 cargo test --release -p stopgo-io --test fuzz`.
//! A failure is shrunk and saved in `fuzz.proptest-regressions` (replayed
//! first on every run); each finding fixed is also kept below as a named
//! `regression_*` test.

use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use stopgo_core::analysis::metrics::{AnalyzeOptions, IntervalList};
use stopgo_core::study::sweep::Sweep;
use stopgo_core::study::{prepare_trajectory, TrajectoryContext};
use stopgo_core::Scenario;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The files of `dir` (relative to the repository) whose name ends in one of `exts`.
fn files(dir: &str, exts: &[&str]) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(repo().join(dir))
        .unwrap_or_else(|e| panic!("{dir}: {e}"))
        .map(|e| e.unwrap().path())
        .filter(|p| {
            let n = p.file_name().unwrap().to_string_lossy();
            exts.iter().any(|x| n.ends_with(x))
        })
        .collect();
    out.sort();
    out
}

fn read_all(paths: &[PathBuf]) -> Vec<Vec<u8>> {
    paths.iter().map(|p| std::fs::read(p).unwrap()).collect()
}

/// Tokens a mutation splices in: the values and the syntax a parser must survive.
const TOKENS: &[&[u8]] = &[
    b"nan",
    b"inf",
    b"-inf",
    b"-1",
    b"0",
    b"-0",
    b"1e308",
    b"-1e308",
    b"1e-300",
    b"4294967296",
    b"18446744073709551616",
    b"1.5",
    b"\"",
    b"'",
    b"[",
    b"]",
    b"{",
    b"}",
    b"=",
    b",",
    b"\n",
    b"\r\n",
    b"\0",
    b"\xff\xfe",
    b"[[events]]\n",
    b"[[intervals]]\n",
    b"[road]\n",
    b"=,",
    b"A=",
    b"\"\"\"",
    b"#",
    b"true",
    b"1e7",
    b"e",
    b".",
    b"PAR1",
];

/// One edit of a byte string (positions are fractions of its length).
#[derive(Debug, Clone)]
enum Mutation {
    Flip(prop::sample::Index, u8),
    Insert(prop::sample::Index, Vec<u8>),
    Delete(prop::sample::Index, usize),
    Duplicate(prop::sample::Index, usize),
    Token(prop::sample::Index, prop::sample::Index, bool),
    Truncate(prop::sample::Index),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<prop::sample::Index>(), any::<u8>()).prop_map(|(i, b)| Mutation::Flip(i, b)),
        (
            any::<prop::sample::Index>(),
            prop::collection::vec(any::<u8>(), 1..8)
        )
            .prop_map(|(i, v)| Mutation::Insert(i, v)),
        (any::<prop::sample::Index>(), 1usize..64).prop_map(|(i, n)| Mutation::Delete(i, n)),
        (any::<prop::sample::Index>(), 1usize..256).prop_map(|(i, n)| Mutation::Duplicate(i, n)),
        (
            any::<prop::sample::Index>(),
            any::<prop::sample::Index>(),
            any::<bool>()
        )
            .prop_map(|(i, t, r)| Mutation::Token(i, t, r)),
        any::<prop::sample::Index>().prop_map(Mutation::Truncate),
    ]
}

/// Applies `edits` to `seed`.
fn mutate(seed: &[u8], edits: &[Mutation]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for m in edits {
        let at = |i: &prop::sample::Index, len: usize| if len == 0 { 0 } else { i.index(len + 1) };
        match m {
            Mutation::Flip(i, x) => {
                if !b.is_empty() {
                    let k = i.index(b.len());
                    b[k] ^= x | 1;
                }
            }
            Mutation::Insert(i, v) => {
                let k = at(i, b.len());
                b.splice(k..k, v.iter().copied());
            }
            Mutation::Delete(i, n) => {
                let k = at(i, b.len()).min(b.len());
                let end = (k + n).min(b.len());
                b.drain(k..end);
            }
            Mutation::Duplicate(i, n) => {
                let k = at(i, b.len()).min(b.len());
                let end = (k + n).min(b.len());
                let part: Vec<u8> = b[k..end].to_vec();
                b.splice(end..end, part);
            }
            Mutation::Token(i, t, replace) => {
                let tok = TOKENS[t.index(TOKENS.len())];
                let k = at(i, b.len()).min(b.len());
                // Replace the run of digits/letters at k (a value), or insert.
                let end = if *replace {
                    k + b[k..]
                        .iter()
                        .take_while(|c| c.is_ascii_alphanumeric() || **c == b'.' || **c == b'-')
                        .count()
                } else {
                    k
                };
                b.splice(k..end, tok.iter().copied());
            }
            Mutation::Truncate(i) => {
                let k = at(i, b.len()).min(b.len());
                b.truncate(k);
            }
        }
    }
    b
}

/// A seed index and 1-8 mutations.
fn input(seeds: usize) -> impl Strategy<Value = (usize, Vec<Mutation>)> {
    (0..seeds, prop::collection::vec(mutation(), 1..8))
}

// ------------------------------------------------------------------ the checks

/// Saves an input that panicked under `target/tmp/fuzz-findings/` (to be kept,
/// once fixed, as a `regression_*` test with its file under `tests/fuzz/findings/`).
fn keep_finding(bytes: &[u8], ext: &str) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-findings");
    let _ = std::fs::create_dir_all(&dir);
    let name = format!("{:016x}.{ext}", stopgo_core::study::sweep::fnv1a64(bytes));
    let _ = std::fs::write(dir.join(&name), bytes);
    eprintln!("fuzz finding kept: {}", dir.join(name).display());
}

/// A scenario file's bytes: loading never panics; what loads validates and
/// reads back from its own TOML as the same scenario.
fn check_scenario(bytes: &[u8]) -> Result<(), TestCaseError> {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("fuzz.toml");
    std::fs::write(&p, bytes).unwrap();
    if let Ok(sc) = Scenario::load(&p.display().to_string()) {
        prop_assert!(sc.validate("fuzz").is_ok());
        let back = Scenario::from_toml_str(&sc.to_toml(), "back");
        prop_assert!(back.is_ok(), "{:?}\n{}", back, sc.to_toml());
        prop_assert_eq!(back.unwrap(), sc);
    }
    Ok(())
}

/// A trajectory file's bytes (`ext` csv or parquet): reading never panics;
/// what reads holds finite times, possible speeds, and analyses without NaN
/// in its summary.
fn check_trajectory(bytes: &[u8], ext: &str) -> Result<(), TestCaseError> {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join(format!("fuzz.{ext}"));
    std::fs::write(&p, bytes).unwrap();
    let read = std::panic::catch_unwind(|| stopgo_io::read_trajectory(&p));
    let read = read.unwrap_or_else(|panic| {
        keep_finding(bytes, ext);
        std::panic::resume_unwind(panic)
    });
    if let Err(e) = &read {
        // The Parquet decoder panicked and the reader caught it: keep the input.
        if e.to_string().contains("the decoder failed") {
            keep_finding(bytes, ext);
        }
    }
    if let Ok(tr) = read {
        prop_assert!(tr.len() >= 2);
        for k in 0..tr.len() {
            let r = tr.row(k);
            prop_assert!(r.timestamp_s.is_finite());
            prop_assert!(r.velocity_mps.is_nan() || (0.0..=100.0).contains(&r.velocity_mps));
        }
        let ctx = TrajectoryContext::default();
        if let Ok(prep) = prepare_trajectory(&tr, "fuzz", &ctx, &AnalyzeOptions::default()) {
            for l in prep.summary.lines() {
                prop_assert!(!l.contains("NaN") && !l.contains("inf"), "{}", l);
            }
        }
    }
    Ok(())
}

/// An `--intervals` value: parsing never panics; what parses has labels and
/// finite starts >= 0 in increasing order.
fn check_intervals(text: &str) -> Result<(), TestCaseError> {
    if let Ok(list) = text.parse::<IntervalList>() {
        let starts = list.0;
        prop_assert!(!starts.is_empty());
        for w in starts.windows(2) {
            prop_assert!(w[0].start_s < w[1].start_s);
        }
        for s in &starts {
            prop_assert!(!s.label.trim().is_empty());
            prop_assert!(s.start_s.is_finite() && s.start_s >= 0.0);
        }
    }
    Ok(())
}

/// A sweep spec's text (scenarios found in `dir`): parsing never panics; what
/// parses has runs, and its first and last runs' scenarios build.
fn check_sweep(text: &str, dir: &Path) -> Result<(), TestCaseError> {
    if let Ok(s) = Sweep::from_toml_str(text, "fuzz", Some(dir)) {
        let n = s.runs();
        prop_assert!(n > 0);
        for run in [0, n - 1] {
            let sc = s.scenario(run);
            prop_assert!(sc.is_ok(), "run {}: {:?}", run, sc.err());
        }
    }
    Ok(())
}

// ------------------------------------------------------------------ seed corpora

/// The base scenarios of the shipped studies (groups, intervals, both laws).
fn study_bases() -> Vec<PathBuf> {
    files("examples/studies", &[".toml"])
        .into_iter()
        .filter(|p| {
            !std::fs::read_to_string(p)
                .unwrap()
                .lines()
                .any(|l| l.starts_with("scenario ="))
        })
        .collect()
}

/// The built-in scenarios, the seed scenarios, the studies' bases and the malformed ones.
fn scenario_seeds() -> &'static [Vec<u8>] {
    static S: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    S.get_or_init(|| {
        let mut v = read_all(&files("crates/stopgo-core/scenarios", &[".toml"]));
        v.extend(read_all(&files("tests/fuzz/scenarios", &[".toml"])));
        v.extend(read_all(&study_bases()));
        v.extend(read_all(&files("tests/bad_inputs/scenarios", &[".toml"])));
        v
    })
}

fn traj_seeds(ext: &str) -> Vec<Vec<u8>> {
    let x = format!(".{ext}");
    let mut v = read_all(&files("tests/fuzz/traj", &[&x]));
    v.extend(read_all(&files("tests/bad_inputs/traj", &[&x])));
    v
}

fn csv_seeds() -> &'static [Vec<u8>] {
    static S: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    S.get_or_init(|| traj_seeds("csv"))
}

fn parquet_seeds() -> &'static [Vec<u8>] {
    static S: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    S.get_or_init(|| traj_seeds("parquet"))
}

/// One `--intervals` value a line (a line starting `!` is a bad one).
fn interval_seeds() -> &'static [String] {
    static S: OnceLock<Vec<String>> = OnceLock::new();
    S.get_or_init(|| {
        std::fs::read_to_string(repo().join("tests/fuzz/intervals.txt"))
            .unwrap()
            .lines()
            .map(|l| l.strip_prefix('!').unwrap_or(l).to_string())
            .collect()
    })
}

/// Sweep specs and the folder their scenarios are in.
fn sweep_seeds() -> &'static [(Vec<u8>, PathBuf)] {
    static S: OnceLock<Vec<(Vec<u8>, PathBuf)>> = OnceLock::new();
    S.get_or_init(|| {
        let mut v: Vec<(Vec<u8>, PathBuf)> = Vec::new();
        for dir in ["examples/studies", "tests/bad_inputs/sweep"] {
            for p in files(dir, &[".toml"]) {
                let b = std::fs::read(&p).unwrap();
                let spec = String::from_utf8_lossy(&b)
                    .lines()
                    .any(|l| l.starts_with("scenario ="));
                if spec || dir.contains("bad") {
                    v.push((b, repo().join(dir)));
                }
            }
        }
        v
    })
}

// ------------------------------------------------------------------ the fuzz targets

/// The fuzzers' configuration: proptest's (its case count from `PROPTEST_CASES`,
/// 256 by default), with a fixed seed so CI runs the same inputs every time;
/// `STOPGO_FUZZ_SEED=N` explores others.
fn config() -> ProptestConfig {
    let seed = std::env::var("STOPGO_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(14);
    ProptestConfig {
        rng_seed: proptest::test_runner::RngSeed::Fixed(seed),
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn fuzz_scenario_parser((k, edits) in input(scenario_seeds().len())) {
        let seeds = scenario_seeds();
        check_scenario(&mutate(&seeds[k], &edits))?;
    }

    #[test]
    fn fuzz_csv_trajectory_reader((k, edits) in input(csv_seeds().len())) {
        let seeds = csv_seeds();
        check_trajectory(&mutate(&seeds[k], &edits), "csv")?;
    }

    #[test]
    fn fuzz_parquet_trajectory_reader((k, edits) in input(parquet_seeds().len())) {
        let seeds = parquet_seeds();
        check_trajectory(&mutate(&seeds[k], &edits), "parquet")?;
    }

    #[test]
    fn fuzz_interval_parser((k, edits) in input(interval_seeds().len())) {
        let seeds = interval_seeds();
        let b = mutate(seeds[k].as_bytes(), &edits);
        check_intervals(&String::from_utf8_lossy(&b))?;
    }

    #[test]
    fn fuzz_sweep_spec((k, edits) in input(sweep_seeds().len())) {
        let seeds = sweep_seeds();
        let (b, dir) = &seeds[k];
        check_sweep(&String::from_utf8_lossy(&mutate(b, &edits)), dir)?;
    }
}

// ------------------------------------------------------------------ the seeds themselves

#[test]
fn the_good_seeds_are_accepted() {
    // A corpus of only bad inputs would fuzz the error paths alone.
    for p in files("crates/stopgo-core/scenarios", &[".toml"])
        .into_iter()
        .chain(files("tests/fuzz/scenarios", &[".toml"]))
        .chain(study_bases())
    {
        Scenario::load(&p.display().to_string()).unwrap();
    }
    for p in files("tests/fuzz/traj", &[".csv", ".parquet"]) {
        stopgo_io::read_trajectory(&p).unwrap();
    }
    let text = std::fs::read_to_string(repo().join("tests/fuzz/intervals.txt")).unwrap();
    for l in text.lines().filter(|l| !l.starts_with('!')) {
        l.parse::<IntervalList>()
            .unwrap_or_else(|e| panic!("{l}: {e}"));
    }
    let specs = files("examples/studies", &[".toml"]);
    let spec = specs
        .iter()
        .find(|p| p.ends_with("set-point.toml"))
        .unwrap();
    Sweep::load(spec).unwrap();
}

// ------------------------------------------------------------------ findings, kept

/// Findings of `fuzz_parquet_trajectory_reader` (tests/fuzz/findings/): corrupt
/// Parquet files on which the parquet crate panicked (an index out of bounds in
/// its run-length decoder; an unwrap on a missing row-group field in its
/// metadata decoder). The reader now reports each as an unreadable file.
#[test]
fn regression_corrupt_parquet_is_an_error_not_a_panic() {
    let found = files("tests/fuzz/findings", &[".parquet"]);
    assert!(found.len() >= 2, "{found:?}");
    for p in found {
        let e = stopgo_io::read_trajectory(&p).expect_err("corrupt");
        let m = e.to_string();
        assert!(
            m.contains("not a readable Parquet file") && m.contains(&*p.display().to_string()),
            "{m}"
        );
    }
}
