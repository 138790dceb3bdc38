//! Trajectory files in the Arizona ring data set's schema: CSV and Parquet.
//!
//! [`TrajectoryWriter`] is an observer that writes a run's rows as its frames
//! arrive (CSV through a buffer, Parquet in row groups of [`ROW_GROUP_ROWS`]),
//! in memory independent of the run's length; [`write_trajectory`] writes a
//! whole in-memory trajectory through the same writer, so both give the same
//! bytes for the same rows.
//!
//! Writers go through a temporary file in the target folder and rename it at
//! the end, so a failure never leaves a half-written file under the final name.
//! Readers accept the data set's files as they are: "nan" for missing values,
//! optional columns absent, vehicles with missing samples.
#![warn(missing_docs)]

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use stopgo_core::error::show_number as num;
use stopgo_core::observe::trajectory::{Role, Trajectory, COLUMNS};
use thiserror::Error;

pub mod cleanup;
mod csv_format;
mod detectors;
mod parquet_format;
pub mod replay_csv;
mod stream;
pub mod sweep;

pub use detectors::{read_detectors, DetectorWriter};
pub use stream::{TrajectoryWriter, ROW_GROUP_ROWS};

/// An I/O error, naming the file.
#[derive(Debug, Error)]
pub enum IoError {
    /// The file could not be read or written.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
}

impl IoError {
    pub(crate) fn at(path: &Path, message: impl Into<String>) -> Self {
        IoError::File {
            path: path.display().to_string(),
            message: message.into(),
        }
    }
}

/// Result alias.
pub type Result<T> = std::result::Result<T, IoError>;

/// File formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Comma-separated values.
    Csv,
    /// Apache Parquet.
    Parquet,
}

/// The format of a path by its extension.
pub fn format_of(path: &Path) -> Result<Format> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("csv") => Ok(Format::Csv),
        Some("parquet") | Some("pq") => Ok(Format::Parquet),
        _ => Err(IoError::at(path, "unknown file type: use .csv or .parquet")),
    }
}

/// A temporary name beside `path`, unique within this process and carrying its id
/// ([`cleanup::temp_name`]), so that a later writer can tell a dead process's leftover.
fn temp_path(path: &Path) -> PathBuf {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "out".into());
    let k = NEXT.fetch_add(1, Ordering::Relaxed);
    path.with_file_name(cleanup::temp_name(&name, std::process::id(), Some(k)))
}

/// A file being written under a temporary name in its target folder: `commit`
/// syncs it and renames it to the final name; dropped uncommitted, the
/// temporary file is removed.
pub(crate) struct PendingFile {
    path: PathBuf,
    tmp: PathBuf,
    committed: bool,
}

impl PendingFile {
    /// Checks that `path`'s folder exists, removes the temporary files that killed
    /// writers of `path` left there ([`cleanup::remove_dead_leftovers`]) and creates
    /// the temporary file.
    pub(crate) fn create(path: &Path) -> Result<(Self, File)> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            if !dir.is_dir() {
                return Err(IoError::at(
                    path,
                    format!("cannot write: folder {} does not exist", dir.display()),
                ));
            }
        }
        if path.is_dir() {
            return Err(IoError::at(path, "cannot write: it is a folder"));
        }
        cleanup::remove_dead_leftovers(path);
        let tmp = temp_path(path);
        let f = File::create(&tmp).map_err(|e| IoError::at(path, format!("cannot write: {e}")))?;
        cleanup::register(&tmp);
        let pending = Self {
            path: path.to_path_buf(),
            tmp,
            committed: false,
        };
        Ok((pending, f))
    }

    /// Syncs `f` (the temporary file, fully written) and gives it the final name.
    pub(crate) fn commit(mut self, f: File) -> Result<()> {
        let result = f.sync_all().and_then(|()| {
            drop(f);
            std::fs::rename(&self.tmp, &self.path)
        });
        result.map_err(|e| IoError::at(&self.path, format!("cannot write: {e}")))?;
        self.committed = true;
        cleanup::unregister(&self.tmp);
        Ok(())
    }
}

impl Drop for PendingFile {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_file(&self.tmp);
            cleanup::unregister(&self.tmp);
        }
    }
}

/// Checks, before any work, that `path` can be written: its folder exists, it is
/// not a folder, and a file can be created beside it (the probe is removed).
pub fn check_output_path(path: &Path) -> Result<()> {
    PendingFile::create(path).map(drop)
}

/// Writes `write` to `path` through a temporary file and a rename.
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<()> {
    let (pending, f) = PendingFile::create(path)?;
    let mut w = BufWriter::new(f);
    let written = write(&mut w)
        .and_then(|()| w.flush())
        .and_then(|()| w.into_inner().map_err(|e| e.into_error()));
    match written {
        Ok(f) => pending.commit(f),
        Err(e) => Err(IoError::at(path, format!("cannot write: {e}"))),
    }
}

/// Writes a trajectory; the format follows the extension. The file is the
/// one a [`TrajectoryWriter`] streams for the same rows, byte for byte.
pub fn write_trajectory(tr: &Trajectory, path: &Path) -> Result<()> {
    let mut w = TrajectoryWriter::create(path)?;
    w.begin(&tr.exp_id, tr.ring_length_m)?;
    for k in 0..tr.len() {
        let r = tr.row(k);
        w.push_in_lane(&r, &tr.controller_names[r.controller as usize], tr.lane(k))?;
    }
    w.close()
}

/// Reads a trajectory; the format follows the extension.
pub fn read_trajectory(path: &Path) -> Result<Trajectory> {
    if path.is_dir() {
        return Err(IoError::at(path, "is a folder, not a trajectory file"));
    }
    let fmt = format_of(path)?;
    if !path.is_file() {
        return Err(IoError::at(path, "no such file"));
    }
    let tr = match fmt {
        Format::Csv => csv_format::read(path)?,
        Format::Parquet => parquet_format::read(path)?,
    };
    check_recorded(&tr, path, fmt)?;
    Ok(tr)
}

/// Largest magnitude of a timestamp, s (Unix times in seconds fit; the analysis keys
/// frames by whole microseconds).
pub const MAX_TIMESTAMP_S: f64 = 1e10;
/// Largest speed a recorded row may hold, m/s.
pub const MAX_SPEED_MPS: f64 = 100.0;
/// Largest magnitude of a recorded acceleration, m/s^2.
pub const MAX_ACCEL_MPS2: f64 = 100.0;
/// Largest ring a file may name, m.
pub const MAX_RING_LENGTH_M: f64 = 1e9;

/// Checks a trajectory as read, row by row (the rules of docs/reliability.md):
/// every timestamp present, finite and within [`MAX_TIMESTAMP_S`]; each vehicle's
/// timestamps strictly increasing in file order (a repeat or a step back is an
/// error, never merged or sorted); distinct timestamps at least 1 µs apart; at
/// least two of them; speeds in [0, [`MAX_SPEED_MPS`]], accelerations within
/// [`MAX_ACCEL_MPS2`], lengths in (0, 50] m, fuel rates >= 0, every other number
/// finite (missing values stay NaN); a usable speed (a velocity or a distance)
/// somewhere; a ring length in (0, [`MAX_RING_LENGTH_M`]] m with room for the vehicles.
pub fn check_recorded(tr: &Trajectory, path: &Path, fmt: Format) -> Result<()> {
    let at = |k: usize| match fmt {
        Format::Csv => format!("line {}", k + 2),
        Format::Parquet => format!("row {}", k + 1),
    };
    let bad = |k: usize, col: &str, msg: String| {
        IoError::at(path, format!("{}, column `{col}`: {msg}", at(k)))
    };
    if tr.is_empty() {
        return Err(IoError::at(path, "no rows: the file holds a header only"));
    }
    let mut last: std::collections::HashMap<u32, (f64, usize)> = Default::default();
    let mut usable_speed = false;
    for k in 0..tr.len() {
        let r = tr.row(k);
        let t = r.timestamp_s;
        if t.is_nan() {
            return Err(bad(k, "timestamp", "missing".into()));
        }
        if t.abs() > MAX_TIMESTAMP_S {
            return Err(bad(
                k,
                "timestamp",
                format!(
                    "{} s is not a time (at most {MAX_TIMESTAMP_S:e} s in magnitude)",
                    num(t)
                ),
            ));
        }
        if let Some(&(t0, k0)) = last.get(&r.veh_id) {
            if t == t0 {
                return Err(bad(
                    k,
                    "timestamp",
                    format!(
                        "vehicle {} has timestamp {t} s twice ({} and {})",
                        r.veh_id,
                        at(k0),
                        at(k)
                    ),
                ));
            }
            if t < t0 {
                return Err(bad(k, "timestamp", format!("vehicle {}'s timestamps are out of order ({t} s after {t0} s at {}): sort the file by time", r.veh_id, at(k0))));
            }
        }
        last.insert(r.veh_id, (t, k));
        let v = r.velocity_mps;
        if !v.is_nan() && !(0.0..=MAX_SPEED_MPS).contains(&v) {
            return Err(bad(
                k,
                "cam_velocity",
                format!(
                    "{} m/s is not a possible speed (0 to {MAX_SPEED_MPS} m/s)",
                    num(v)
                ),
            ));
        }
        let a = r.acceleration_mps2;
        if a.abs() > MAX_ACCEL_MPS2 {
            return Err(bad(k, "cam_acceleration", format!("{} m/s^2 is not a possible acceleration (at most {MAX_ACCEL_MPS2} m/s^2 in magnitude)", num(a))));
        }
        let l = r.length_m;
        if !l.is_nan() && (l <= 0.0 || l > 50.0) {
            return Err(bad(
                k,
                "length",
                format!("{} m is not a vehicle length (0 to 50 m)", num(l)),
            ));
        }
        let f = r.fuel_rate_l_per_h;
        if f.is_infinite() || f < 0.0 {
            return Err(bad(
                k,
                "obd_fuel_rate",
                format!("must be >= 0 l/h, got {}", num(f)),
            ));
        }
        for (col, x) in [
            ("cam_distance", r.distance_m),
            ("cam_leader_gap", r.leader_gap_m),
            ("cam_follower_gap", r.follower_gap_m),
            ("ring_position", r.position_m),
        ] {
            if x.is_infinite() || x.abs() > 1e15 {
                return Err(bad(k, col, format!("{} m is not a distance", num(x))));
            }
        }
        usable_speed |= v.is_finite() || r.distance_m.is_finite();
    }
    if !usable_speed {
        return Err(IoError::at(
            path,
            "no usable speed: cam_velocity and cam_distance are missing in every row",
        ));
    }
    let mut times: Vec<f64> = tr.timestamp_s.clone();
    times.sort_by(f64::total_cmp);
    times.dedup();
    if times.len() < 2 {
        return Err(IoError::at(
            path,
            format!(
                "column `timestamp`: one time only ({} s): the metrics need at least two",
                times[0]
            ),
        ));
    }
    if let Some(w) = times.windows(2).find(|w| w[1] - w[0] < 1e-6) {
        return Err(IoError::at(path, format!("column `timestamp`: {} s and {} s are under 1 µs apart (the analysis keys frames by microseconds)", w[0], w[1])));
    }
    if let Some(ring) = tr.ring_length_m {
        check_ring_length(tr, ring)
            .map_err(|m| IoError::at(path, format!("{}, column `ring_length`: {m}", at(0))))?;
    }
    Ok(())
}

/// Checks that a ring of `ring_m` can hold the vehicles of `tr`: in (0,
/// [`MAX_RING_LENGTH_M`]] m and longer than their total length. `Err` says why.
pub fn check_ring_length(tr: &Trajectory, ring_m: f64) -> std::result::Result<(), String> {
    let mut lengths: std::collections::BTreeMap<u32, f64> = Default::default();
    for (id, l) in tr.veh_id.iter().zip(&tr.length_m) {
        if l.is_finite() {
            lengths.entry(*id).or_insert(*l);
        }
    }
    let total: f64 = lengths.values().sum();
    if ring_m > 0.0 && ring_m <= MAX_RING_LENGTH_M && ring_m > total {
        Ok(())
    } else {
        Err(format!("{} m is not a ring for these {} vehicles (in (0, {MAX_RING_LENGTH_M:e}] m and longer than their total length {total:.2} m)", num(ring_m), lengths.len()))
    }
}

/// The columns a file must have.
pub const REQUIRED_COLUMNS: [&str; 2] = ["veh_id", "timestamp"];

/// Parses a cell as a number; empty, "nan" and "NA" are NaN.
pub(crate) fn parse_num(s: &str) -> Option<f64> {
    let t = s.trim();
    if t.is_empty()
        || t.eq_ignore_ascii_case("nan")
        || t.eq_ignore_ascii_case("na")
        || t.eq_ignore_ascii_case("null")
    {
        return Some(f64::NAN);
    }
    t.parse::<f64>().ok()
}

/// Parses a lane cell (a whole number 0 to 65535); "nan" and empty are lane 0.
pub(crate) fn lane_of(s: &str) -> Option<u16> {
    let x = parse_num(s)?;
    if x.is_nan() {
        return Some(0);
    }
    (x >= 0.0 && x.fract() == 0.0 && x <= u16::MAX as f64).then_some(x as u16)
}

/// Parses an id cell; missing gives None.
pub(crate) fn parse_id(s: &str) -> Option<Option<u32>> {
    let x = parse_num(s)?;
    if x.is_nan() {
        return Some(None);
    }
    if x >= 0.0 && x.fract() == 0.0 && x <= u32::MAX as f64 {
        Some(Some(x as u32))
    } else {
        None
    }
}

pub(crate) fn role_or_human(s: &str) -> Role {
    Role::parse(s).unwrap_or(Role::Human)
}

/// The column order written (re-exported for tests).
pub fn columns() -> &'static [&'static str] {
    &COLUMNS
}

#[cfg(test)]
mod tests {
    use super::*;
    use stopgo_core::observe::trajectory::Row;

    fn sample() -> Trajectory {
        let mut t = Trajectory::new("test", Some(260.0));
        let av = t.intern_controller("follower-stopper");
        for k in 0..5 {
            for id in 1..=3u32 {
                t.push_in_lane(
                    &Row {
                        veh_id: id,
                        length_m: 4.5 + id as f64 * 0.1,
                        timestamp_s: k as f64 / 30.0,
                        distance_m: 0.1 * k as f64 + 1.0 / 3.0,
                        velocity_mps: 6.0 + 0.1 * id as f64,
                        acceleration_mps2: -0.25,
                        leader_id: Some(id % 3 + 1),
                        leader_gap_m: 7.123456789,
                        follower_id: if id == 1 { None } else { Some(id - 1) },
                        follower_gap_m: f64::NAN,
                        fuel_rate_l_per_h: if k == 2 { f64::NAN } else { 1.5 },
                        role: if id == 3 { Role::Av } else { Role::Human },
                        controller: if id == 3 { av } else { 0 },
                        position_m: 12.5,
                        v_cmd_mps: if id == 3 { 6.25 } else { f64::NAN },
                        u_mps: if id == 3 { 7.0 } else { f64::NAN },
                    },
                    (id % 2) as u16,
                );
            }
        }
        t
    }

    fn same(a: &Trajectory, b: &Trajectory) {
        assert_eq!(a.len(), b.len());
        assert_eq!(a.exp_id, b.exp_id);
        assert_eq!(a.ring_length_m, b.ring_length_m);
        assert_eq!(a.lane, b.lane);
        for k in 0..a.len() {
            let (x, y) = (a.row(k), b.row(k));
            assert_eq!(x.veh_id, y.veh_id);
            for (p, q) in [
                (x.length_m, y.length_m),
                (x.timestamp_s, y.timestamp_s),
                (x.distance_m, y.distance_m),
                (x.velocity_mps, y.velocity_mps),
                (x.acceleration_mps2, y.acceleration_mps2),
                (x.leader_gap_m, y.leader_gap_m),
                (x.follower_gap_m, y.follower_gap_m),
                (x.fuel_rate_l_per_h, y.fuel_rate_l_per_h),
                (x.position_m, y.position_m),
            ] {
                assert!(p == q || (p.is_nan() && q.is_nan()), "row {k}: {p} vs {q}");
            }
            assert_eq!(x.leader_id, y.leader_id);
            assert_eq!(x.follower_id, y.follower_id);
            assert_eq!(x.role, y.role);
            assert_eq!(
                a.controller_names[x.controller as usize],
                b.controller_names[y.controller as usize]
            );
        }
    }

    #[test]
    fn csv_and_parquet_round_trip_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let t = sample();
        for name in ["t.csv", "t.parquet"] {
            let p = dir.path().join(name);
            write_trajectory(&t, &p).unwrap();
            same(&t, &read_trajectory(&p).unwrap());
        }
    }

    #[test]
    fn open_road_files_have_no_ring_length_and_old_files_lane_0() {
        let dir = tempfile::tempdir().unwrap();
        let mut t = sample();
        t.ring_length_m = None;
        for name in ["t.csv", "t.parquet"] {
            let p = dir.path().join(name);
            write_trajectory(&t, &p).unwrap();
            let back = read_trajectory(&p).unwrap();
            assert_eq!(back.ring_length_m, None);
            same(&t, &back);
        }
        let csv = std::fs::read_to_string(dir.path().join("t.csv")).unwrap();
        let mut lines = csv.lines();
        assert!(lines.next().unwrap().ends_with(",ring_length,v_cmd,u,lane"));
        // ring_position 12.5, then an empty ring_length.
        assert!(lines.next().unwrap().contains(",12.5,,"), "{csv}");
        // A file without the lane column (before it existed): lane 0 everywhere.
        let old: String = csv
            .lines()
            .map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n")
            .collect();
        let p = dir.path().join("old.csv");
        std::fs::write(&p, old).unwrap();
        assert!(read_trajectory(&p).unwrap().lane.iter().all(|&l| l == 0));
        std::fs::write(&p, csv.replacen(",1\n", ",1.5\n", 1)).unwrap();
        let e = read_trajectory(&p).unwrap_err().to_string();
        assert!(e.contains("column `lane`"), "{e}");
    }

    #[test]
    fn failed_write_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("missing").join("t.csv");
        assert!(write_trajectory(&sample(), &p).is_err());
        let p = dir.path().join("t.csv");
        let r = write_atomically(&p, |_| Err(std::io::Error::other("boom")));
        assert!(r.is_err());
        assert!(!p.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
