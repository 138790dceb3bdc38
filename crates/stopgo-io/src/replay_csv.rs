//! The CSV files of `stopgo control replay`: a recorded series in
//! (`t_s`, `gap_m`, `v_av_mps`, `v_lead_mps`[, `u_mps`]) columns in, the same
//! rows with the commanded velocity `v_cmd_mps` appended out.

use crate::{write_atomically, IoError, Result};
use std::path::Path;
use stopgo_core::control::laws::replay::{
    check_times, MAX_REPLAY_PERIOD_S, MAX_REPLAY_TIME_S, MIN_REPLAY_PERIOD_S, MIN_REPLAY_STEP_S,
};
use stopgo_core::control::laws::{replay, ControllerSpec, ReplayError, ReplaySample};

/// The columns a replay input must have.
pub const REPLAY_COLUMNS: [&str; 4] = ["t_s", "gap_m", "v_av_mps", "v_lead_mps"];

/// Largest speed (and set point) a replay input may hold, m/s.
pub const MAX_REPLAY_SPEED_MPS: f64 = 100.0;

/// A replay input as read: every column and cell kept for the output, and the samples.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayTable {
    /// The header, as written.
    pub headers: Vec<String>,
    /// Every row's cells, as written.
    pub records: Vec<Vec<String>>,
    /// The samples, one per row; `u_mps` is set where the file has the column.
    pub samples: Vec<ReplaySample>,
}

/// Reads a replay input. Errors name the file, the line and the column: a
/// missing required column, a cell that is not a number (required cells must
/// be finite), a file without rows, a negative gap, speed or set point (or one
/// above [`MAX_REPLAY_SPEED_MPS`]), times that fail
/// [`stopgo_core::control::laws::replay::check_times`] (beyond 1e10 s, not
/// increasing by 1 µs, a median step outside 1 ms to 1 s).
pub fn read_replay_csv(path: &Path) -> Result<ReplayTable> {
    let mut rd =
        csv::Reader::from_path(path).map_err(|e| IoError::at(path, format!("cannot read: {e}")))?;
    let headers = rd
        .headers()
        .map_err(|e| IoError::at(path, format!("cannot read the header: {e}")))?
        .clone();
    let idx = |n: &str| headers.iter().position(|h| h.trim() == n);
    let mut cols = [0; 4];
    for (c, n) in cols.iter_mut().zip(REPLAY_COLUMNS) {
        *c = idx(n).ok_or_else(|| IoError::at(path, format!("missing required column `{n}`")))?;
    }
    let u_col = idx("u_mps");
    let mut records = Vec::new();
    let mut samples: Vec<ReplaySample> = Vec::new();
    for (k, rec) in rd.records().enumerate() {
        let line = k + 2;
        let rec = rec.map_err(|e| IoError::at(path, format!("line {line}: {e}")))?;
        let mut v = [0.0; 4];
        for (x, &c) in v.iter_mut().zip(&cols) {
            let cell = rec.get(c).unwrap_or("");
            *x = cell
                .trim()
                .parse()
                .ok()
                .filter(|x: &f64| x.is_finite())
                .ok_or_else(|| {
                    IoError::at(
                        path,
                        format!(
                            "line {line}, column `{}`: `{cell}` is not a number",
                            headers.get(c).unwrap_or("?")
                        ),
                    )
                })?;
        }
        let u_mps = match u_col {
            Some(c) => Some(
                rec.get(c)
                    .unwrap_or("")
                    .trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| {
                        IoError::at(path, format!("line {line}, column `u_mps`: not a number"))
                    })?,
            ),
            None => None,
        };
        // Physically possible values only: gaps and speeds are never negative.
        let names = ["gap_m", "v_av_mps", "v_lead_mps"];
        for (name, x) in names
            .iter()
            .zip(&v[1..])
            .chain(u_mps.iter().map(|u| (&"u_mps", u)))
        {
            let max = if *name == "gap_m" {
                1e6
            } else {
                MAX_REPLAY_SPEED_MPS
            };
            let unit = if *name == "gap_m" { "m" } else { "m/s" };
            if !(0.0..=max).contains(x) {
                return Err(IoError::at(
                    path,
                    format!(
                        "line {line}, column `{name}`: must be in [0, {max}] {unit}, got {}",
                        stopgo_core::error::show_number(*x)
                    ),
                ));
            }
        }
        samples.push(ReplaySample {
            t_s: v[0],
            gap_m: v[1],
            v_av_mps: v[2],
            v_lead_mps: v[3],
            u_mps,
        });
        records.push(rec.iter().map(str::to_string).collect());
    }
    if samples.is_empty() {
        return Err(IoError::at(path, "no rows"));
    }
    check_times(&samples).map_err(|e| {
        let line = |k: usize| k + 2;
        let n = stopgo_core::error::show_number;
        IoError::at(
            path,
            match e {
                ReplayError::NotIncreasing { index, t_s } => {
                    format!("line {}: t_s {t_s} does not increase", line(index))
                }
                ReplayError::TimeOutOfRange { index, t_s } => format!(
                    "line {}, column `t_s`: {} s is not a time (at most {MAX_REPLAY_TIME_S:e} s in magnitude)",
                    line(index),
                    n(t_s)
                ),
                ReplayError::StepTooShort { index, t_s } => format!(
                    "line {}, column `t_s`: {} s is under {MIN_REPLAY_STEP_S:e} s after the time before",
                    line(index),
                    n(t_s)
                ),
                ReplayError::ControlPeriod { dt_s } => format!(
                    "column `t_s`: the median time step, the law's control period, is {} s: it must be from {MIN_REPLAY_PERIOD_S} to {MAX_REPLAY_PERIOD_S} s",
                    n(dt_s)
                ),
                e => e.to_string(),
            },
        )
    })?;
    Ok(ReplayTable {
        headers: headers.iter().map(str::to_string).collect(),
        records,
        samples,
    })
}

/// Writes the table's rows with `v_cmd_mps` (one per row) appended.
pub fn write_replay_csv(path: &Path, table: &ReplayTable, v_cmd_mps: &[f64]) -> Result<()> {
    write_atomically(path, |w| {
        let mut cw = csv::Writer::from_writer(w);
        let mut h: Vec<&str> = table.headers.iter().map(String::as_str).collect();
        h.push("v_cmd_mps");
        cw.write_record(&h)?;
        for (rec, vc) in table.records.iter().zip(v_cmd_mps) {
            let mut r: Vec<String> = rec.clone();
            r.push(format!("{vc}"));
            cw.write_record(&r)?;
        }
        cw.flush()
    })
}

/// Replays `spec` over the series in `input` and writes the result to `out`;
/// returns the number of rows. Errors name the input file (a law that needs
/// a desired speed asks for the `u_mps` column) or the output file.
pub fn replay_csv(spec: &ControllerSpec, input: &Path, out: &Path) -> Result<usize> {
    crate::check_output_path(out)?;
    let table = read_replay_csv(input)?;
    let v = replay(spec, &table.samples).map_err(|e| match e {
        ReplayError::NeedsDesiredSpeed { law } => IoError::at(
            input,
            format!("law `{law}` needs a desired speed: add a `u_mps` column"),
        ),
        ReplayError::Empty => IoError::at(input, "no rows"),
        e => IoError::at(input, e.to_string()),
    })?;
    write_replay_csv(out, &table, &v)?;
    Ok(v.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(law: &str) -> ControllerSpec {
        stopgo_core::control::laws::replay::replay_law(law).unwrap()
    }

    #[test]
    fn replays_keep_every_input_column_and_add_the_command() {
        let d = tempfile::tempdir().unwrap();
        let input = d.path().join("in.csv");
        std::fs::write(
            &input,
            "t_s,note,gap_m,v_av_mps,v_lead_mps,u_mps\n0,a,20,6,5.5,7\n0.05,\"b,c\",19.9,6,5.5,7\n",
        )
        .unwrap();
        let out = d.path().join("out.csv");
        assert_eq!(
            replay_csv(&spec("follower-stopper"), &input, &out).unwrap(),
            2
        );
        let text = std::fs::read_to_string(&out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(
            lines[0],
            "t_s,note,gap_m,v_av_mps,v_lead_mps,u_mps,v_cmd_mps"
        );
        assert!(lines[1].starts_with("0,a,20,6,5.5,7,"), "{text}");
        assert!(lines[2].starts_with("0.05,\"b,c\",19.9,"), "{text}");
        let t = read_replay_csv(&input).unwrap();
        assert_eq!(t.samples[1].gap_m, 19.9);
        assert_eq!(t.samples[1].u_mps, Some(7.0));
        assert_eq!(t.records[1][1], "b,c");
    }

    #[test]
    fn errors_name_the_file_line_and_column() {
        let d = tempfile::tempdir().unwrap();
        let err = |name: &str, body: &str, law: &str| {
            let p = d.path().join(name);
            std::fs::write(&p, body).unwrap();
            let e = replay_csv(&spec(law), &p, &d.path().join("o.csv")).unwrap_err();
            let msg = e.to_string();
            let prefix = format!("{}: ", p.display());
            assert!(msg.starts_with(&prefix), "{msg}");
            msg[prefix.len()..].to_string()
        };
        let h = "t_s,gap_m,v_av_mps,v_lead_mps";
        assert_eq!(
            err("nou.csv", &format!("{h}\n0,10,5,5\n"), "follower-stopper"),
            "law `follower-stopper` needs a desired speed: add a `u_mps` column"
        );
        assert_eq!(
            err("empty.csv", &format!("{h}\n"), "pi-saturation"),
            "no rows"
        );
        assert_eq!(
            err("col.csv", "t_s,gap_m,v_lead_mps\n0,1,2\n", "pi-saturation"),
            "missing required column `v_av_mps`"
        );
        assert_eq!(
            err(
                "nan.csv",
                &format!("{h}\n0,10,5,5\n1,10,nan,5\n"),
                "pi-saturation"
            ),
            "line 3, column `v_av_mps`: `nan` is not a number"
        );
        assert_eq!(
            err(
                "u.csv",
                &format!("{h},u_mps\n0,10,5,5,x\n"),
                "follower-stopper"
            ),
            "line 2, column `u_mps`: not a number"
        );
        assert_eq!(
            err(
                "back.csv",
                &format!("{h}\n0,10,5,5\n0,10,5,5\n"),
                "pi-saturation"
            ),
            "line 3: t_s 0 does not increase"
        );
        assert_eq!(
            err(
                "huge.csv",
                &format!("{h}\n0,10,5,5\n1e300,10,5,5\n"),
                "pi-saturation"
            ),
            "line 3, column `t_s`: 1e300 s is not a time (at most 1e10 s in magnitude)"
        );
        assert_eq!(
            err(
                "slow.csv",
                &format!("{h}\n0,10,5,5\n10,10,5,5\n20,10,5,5\n"),
                "pi-saturation"
            ),
            "column `t_s`: the median time step, the law's control period, is 10 s: it must be from 0.001 to 1 s"
        );
        assert_eq!(
            err(
                "ns.csv",
                &format!("{h}\n0,10,5,5\n0.000000001,10,5,5\n"),
                "pi-saturation"
            ),
            "line 3, column `t_s`: 1e-9 s is under 1e-6 s after the time before"
        );
        let e = replay_csv(
            &spec("pi-saturation"),
            &d.path().join("missing.csv"),
            &d.path().join("o.csv"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("missing.csv: cannot read: "), "{e}");
    }
}
