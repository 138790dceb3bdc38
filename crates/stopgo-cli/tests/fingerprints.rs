//! Absolute fingerprints of the studies: `stopgo study experiment-a/b/c --seeds 10` on the
//! explicit scenario files of `crates/stopgo-core/tests/fingerprints` (every field written
//! out, so a change of a default cannot move them), against the CSV each printed at
//! e0eaeb4, before the road network. Every stored cell must come back as the same text;
//! a column added later is allowed, a stored one is never refreshed.

mod common;

use common::ok;
use std::path::Path;

fn repo() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `header -> cell` for each row of a CSV text.
fn rows(text: &str) -> Vec<Vec<(String, String)>> {
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(String::from)
        .collect();
    lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(String::from))
                .collect()
        })
        .collect()
}

#[test]
fn the_studies_of_experiments_a_b_c_give_their_stored_numbers() {
    for e in ["a", "b", "c"] {
        let file = repo().join(format!(
            "crates/stopgo-core/tests/fingerprints/experiment-{e}.toml"
        ));
        let out = ok(&[
            "study",
            file.to_str().unwrap(),
            "--seeds",
            "10",
            "--format",
            "csv",
        ]);
        let stored = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join(format!("tests/fingerprints/study-experiment-{e}.csv")),
        )
        .unwrap();
        let (now, then) = (rows(&out), rows(&stored));
        assert_eq!(now.len(), then.len(), "experiment {e}: rows\n{out}");
        assert!(
            then.iter().all(|r| r.len() > 10),
            "experiment {e}: stored file"
        );
        for (k, (n, t)) in now.iter().zip(&then).enumerate() {
            for (col, cell) in t {
                let got = n.iter().find(|(c, _)| c == col).map(|(_, v)| v);
                assert_eq!(
                    got,
                    Some(cell),
                    "experiment {e}, row {k}, column {col} moved from its stored value"
                );
            }
        }
    }
}
