//! The malformed-input corpus (`tests/bad_inputs/`, one case a line of
//! `manifest.txt`): every case is refused with exit status 2 and one line
//! `stopgo: error: ...` naming the input (and its field or flag), without a
//! panic or an abort, and nothing is written (in the corpus folder or in the
//! case's empty output folder).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/bad_inputs")
}

/// One line of the manifest.
struct Case {
    name: String,
    needle: String,
    args: Vec<String>,
}

/// Splits at spaces; `"..."` keeps its spaces (and may be empty).
fn split_args(s: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let (mut quoted, mut any) = (false, false);
    for c in s.chars() {
        match c {
            '"' => {
                quoted = !quoted;
                any = true;
            }
            ' ' if !quoted => {
                if any || !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
                any = false;
            }
            _ => cur.push(c),
        }
    }
    if any || !cur.is_empty() {
        out.push(cur);
    }
    out
}

fn cases() -> Vec<Case> {
    let text = std::fs::read_to_string(corpus_dir().join("manifest.txt")).unwrap();
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| {
            let parts: Vec<&str> = l.splitn(3, " | ").collect();
            assert_eq!(parts.len(), 3, "manifest line `{l}`");
            Case {
                name: parts[0].trim().to_string(),
                needle: parts[1].trim().to_string(),
                args: split_args(parts[2].trim()),
            }
        })
        .collect()
}

/// Every file under `dir` (relative), with its length and modification time.
fn snapshot(dir: &Path) -> BTreeSet<(PathBuf, u64, std::time::SystemTime)> {
    let mut out = BTreeSet::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let e = e.unwrap();
            let p = e.path();
            let m = e.metadata().unwrap();
            if m.is_dir() {
                stack.push(p.clone());
            }
            let rel = p.strip_prefix(dir).unwrap().to_path_buf();
            out.insert((rel, m.len(), m.modified().unwrap()));
        }
    }
    out
}

/// Runs one case; `Err` says what is wrong with its answer.
fn check(case: &Case) -> Result<(), String> {
    let out = tempfile::tempdir().unwrap();
    let out_s = out.path().display().to_string();
    let args: Vec<String> = case
        .args
        .iter()
        .map(|a| a.replace("{out}", &out_s))
        .collect();
    let needles: Vec<String> = case
        .needle
        .split(" & ")
        .map(|n| n.replace("{out}", &out_s))
        .collect();
    let o = Command::new(env!("CARGO_BIN_EXE_stopgo"))
        .args(&args)
        .current_dir(corpus_dir())
        .env("STOPGO_THREADS", "1")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    let say = |m: &str| {
        format!(
            "{}: {m}: stopgo {}\n  stderr: {err}",
            case.name,
            args.join(" ")
        )
    };
    if o.status.code() != Some(2) {
        return Err(say(&format!("exit status {:?}, not 2", o.status.code())));
    }
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    if lines.len() != 1 {
        return Err(say(&format!("{} lines on stderr, not one", lines.len())));
    }
    if !lines[0].starts_with("stopgo: error: ") {
        return Err(say("the line does not start `stopgo: error: `"));
    }
    if err.contains("panicked") || err.contains("RUST_BACKTRACE") {
        return Err(say("a panic"));
    }
    for n in &needles {
        if !lines[0].contains(n.as_str()) {
            return Err(say(&format!("`{n}` is not named")));
        }
    }
    if !o.stdout.is_empty() {
        return Err(say(&format!(
            "printed to stdout: {}",
            String::from_utf8_lossy(&o.stdout)
        )));
    }
    let left: Vec<String> = std::fs::read_dir(out.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .collect();
    if !left.is_empty() {
        return Err(say(&format!("wrote {left:?} in the output folder")));
    }
    Ok(())
}

#[test]
fn every_bad_input_is_refused_with_one_line_naming_it() {
    let cases = cases();
    assert!(cases.len() >= 100, "only {} cases", cases.len());
    let names: BTreeSet<&str> = cases.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names.len(), cases.len(), "a case name is used twice");
    let before = snapshot(&corpus_dir());
    let failures: Vec<String> = cases.iter().filter_map(|c| check(c).err()).collect();
    let after = snapshot(&corpus_dir());
    assert!(
        failures.is_empty(),
        "{} of {} cases fail:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
    let changed: Vec<_> = after.symmetric_difference(&before).collect();
    assert!(changed.is_empty(), "the corpus folder changed: {changed:?}");
}

#[test]
fn every_corpus_file_is_a_case() {
    let used: String = cases()
        .iter()
        .map(|c| c.args.join(" "))
        .collect::<Vec<_>>()
        .join(" ");
    // Inputs the cases lean on without being malformed themselves.
    let helpers = [
        "traj/ok.csv",
        "traj/ok.parquet",
        "sweep/base.toml",
        "sweep/ok.toml",
        "manifest.txt",
        "make_corpus.py",
        "README.md",
    ];
    for (rel, _, _) in snapshot(&corpus_dir()) {
        let rel_s = rel.display().to_string();
        if corpus_dir().join(&rel).is_dir() || helpers.contains(&rel_s.as_str()) {
            continue;
        }
        // A leader series is named by a scenario file, not by the arguments: its case is
        // the scenario leader-NAME.toml (series/ok.csv is the good one they start from).
        if let Some(name) = rel_s
            .strip_prefix("series/")
            .and_then(|n| n.strip_suffix(".csv"))
        {
            assert!(
                name == "ok" || used.contains(&format!("scenarios/leader-{name}.toml")),
                "{rel_s} is in the corpus but no case uses it"
            );
            continue;
        }
        assert!(
            used.contains(&rel_s),
            "{rel_s} is in the corpus but no case uses it"
        );
    }
}

#[test]
fn the_good_inputs_the_cases_are_made_from_are_accepted() {
    // The flag cases run on traj/ok.csv and every scenario case is sweep/base.toml
    // with one change: both must be good, or the cases test nothing.
    let good: [&[&str]; 4] = [
        &["analyze", "traj/ok.csv"],
        &["analyze", "traj/ok.parquet"],
        &["run", "sweep/base.toml"],
        &["sweep", "show", "sweep/ok.toml"],
    ];
    for args in good {
        let o = Command::new(env!("CARGO_BIN_EXE_stopgo"))
            .args(args)
            .current_dir(corpus_dir())
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
}
