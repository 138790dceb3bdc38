//! Loop-detector files: one row per detector and aggregation period, written as the
//! run goes ([`DetectorWriter`], a [`DetectorSink`]) and read back ([`read_detectors`]).
//!
//! The columns are [`DetectorRow::COLUMNS`]: `detector, position_m, period_start_s,
//! period_end_s, count, flow_veh_per_h, time_mean_speed_mps, space_mean_speed_mps,
//! occupancy, complete`. A speed without a crossing is empty (Parquet: null); `complete`
//! is `false` on the run's last, partial period only. A road of several lanes side by
//! side adds a last column, `lane` ([`DetectorRow::LANE_COLUMN`]): the row's lane, empty
//! (Parquet: null) for the all-lanes row; a file of a one-lane road has no such column,
//! byte for byte the file it was before lanes.

use crate::{format_of, Format, IoError, PendingFile, Result};
use arrow_array::{
    Array, ArrayRef, BooleanArray, Float64Array, RecordBatch, UInt32Array, UInt64Array,
};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use stopgo_core::observe::detectors::{DetectorRow, DetectorSink};
use stopgo_core::StopgoError;

/// Rows a Parquet detector file buffers before it writes them as one row group.
const GROUP_ROWS: usize = 4096;

/// The open file; the header (CSV) or the schema (Parquet) is written with the first
/// rows (or at the end), when the sink knows whether the file has the `lane` column
/// ([`DetectorSink::lanes`]). The CSV's flag: whether its header is written.
enum Out {
    Csv(Box<csv::Writer<BufWriter<File>>>, bool),
    Parquet(ParquetOut, Vec<DetectorRow>),
}

/// A Parquet file before its first row group (the file) and after (its writer).
enum ParquetOut {
    Waiting(File),
    Writing(Box<ArrowWriter<File>>),
}

impl ParquetOut {
    /// The writer, created with the schema of `rows` where it is still waiting.
    fn writer(&mut self, lanes: bool) -> std::result::Result<&mut ArrowWriter<File>, String> {
        if let ParquetOut::Waiting(f) = self {
            let f = f.try_clone().map_err(|e| e.to_string())?;
            let props = WriterProperties::builder()
                .set_compression(Compression::SNAPPY)
                .build();
            let w =
                ArrowWriter::try_new(f, schema(lanes), Some(props)).map_err(|e| e.to_string())?;
            *self = ParquetOut::Writing(Box::new(w));
        }
        match self {
            ParquetOut::Writing(w) => Ok(w),
            ParquetOut::Waiting(_) => unreachable!(),
        }
    }
}

/// Writes detector rows as periods close, CSV or Parquet by the extension, to a
/// temporary file beside the target renamed at [`DetectorSink::finish`]; dropped
/// before that (the run failed), it removes the temporary file, as
/// [`crate::TrajectoryWriter`] does.
///
/// ```
/// use stopgo_core::observe::detectors::LoopDetectors;
/// use stopgo_core::scenario::detectors::DetectorsSpec;
/// use stopgo_core::{Scenario, Sim};
/// use stopgo_io::DetectorWriter;
///
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("det.csv");
/// let mut sc = Scenario::built_in("ring-human-22").unwrap();
/// sc.duration_s = 60.0;
/// let spec = DetectorsSpec { positions_m: vec![100.0], period_s: 30.0 };
/// let mut det = LoopDetectors::new(&spec, DetectorWriter::create(&path).unwrap()).unwrap();
/// Sim::new(&sc).unwrap().run(&mut [&mut det], &mut |_| {}).unwrap();
/// assert_eq!(det.sink().rows_written(), 2);
/// assert_eq!(stopgo_io::read_detectors(&path).unwrap().len(), 2);
/// ```
pub struct DetectorWriter {
    path: PathBuf,
    rows: u64,
    out: Option<Out>,
    /// Whether the file has the `lane` column (a road of several lanes).
    lanes: bool,
    /// Dropped after `out`, removing the temporary file unless committed.
    pending: Option<PendingFile>,
}

fn schema(lanes: bool) -> Arc<Schema> {
    let mut fields: Vec<Field> = DetectorRow::COLUMNS
        .iter()
        .map(|&name| {
            let (ty, nullable) = match name {
                "detector" => (DataType::UInt32, false),
                "count" => (DataType::UInt64, false),
                "complete" => (DataType::Boolean, false),
                "time_mean_speed_mps" | "space_mean_speed_mps" => (DataType::Float64, true),
                _ => (DataType::Float64, false),
            };
            Field::new(name, ty, nullable)
        })
        .collect();
    if lanes {
        fields.push(Field::new(DetectorRow::LANE_COLUMN, DataType::UInt32, true));
    }
    Arc::new(Schema::new(fields))
}

fn batch(rows: &[DetectorRow], lanes: bool) -> std::result::Result<RecordBatch, String> {
    let f = |g: fn(&DetectorRow) -> f64| {
        Arc::new(Float64Array::from_iter_values(rows.iter().map(g))) as ArrayRef
    };
    let opt = |g: fn(&DetectorRow) -> f64| {
        Arc::new(Float64Array::from_iter(rows.iter().map(|r| {
            let x = g(r);
            (!x.is_nan()).then_some(x)
        }))) as ArrayRef
    };
    let mut cols: Vec<ArrayRef> = vec![
        Arc::new(UInt32Array::from_iter_values(
            rows.iter().map(|r| r.detector as u32),
        )),
        f(|r| r.position_m),
        f(|r| r.period_start_s),
        f(|r| r.period_end_s),
        Arc::new(UInt64Array::from_iter_values(rows.iter().map(|r| r.count))),
        f(|r| r.flow_veh_per_h),
        opt(|r| r.time_mean_speed_mps),
        opt(|r| r.space_mean_speed_mps),
        f(|r| r.occupancy),
        Arc::new(BooleanArray::from(
            rows.iter().map(|r| r.complete).collect::<Vec<_>>(),
        )),
    ];
    if lanes {
        cols.push(Arc::new(UInt32Array::from_iter(
            rows.iter().map(|r| r.lane.map(u32::from)),
        )));
    }
    RecordBatch::try_new(schema(lanes), cols).map_err(|e| e.to_string())
}

/// The CSV header: [`DetectorRow::COLUMNS`], then `lane` on a road of several lanes.
fn write_header(
    w: &mut csv::Writer<BufWriter<File>>,
    lanes: bool,
) -> std::result::Result<(), String> {
    let mut h: Vec<&str> = DetectorRow::COLUMNS.to_vec();
    if lanes {
        h.push(DetectorRow::LANE_COLUMN);
    }
    w.write_record(h).map_err(|e| e.to_string())
}

/// A number as the trajectory files write it; empty for NaN.
fn cell(x: f64) -> String {
    if x.is_nan() {
        String::new()
    } else {
        format!("{x}")
    }
}

impl DetectorWriter {
    /// A writer to `path` (`.csv` or `.parquet`). Fails at once, naming the file, when
    /// the extension is unknown, the folder does not exist or the temporary file cannot
    /// be created there (killed writers' leftovers beside it are removed first).
    pub fn create(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let format = format_of(path)?;
        let (pending, f) = PendingFile::create(path)?;
        let out = match format {
            Format::Csv => Out::Csv(Box::new(csv::Writer::from_writer(BufWriter::new(f))), false),
            Format::Parquet => Out::Parquet(ParquetOut::Waiting(f), Vec::new()),
        };
        Ok(Self {
            path: path.to_path_buf(),
            rows: 0,
            out: Some(out),
            lanes: false,
            pending: Some(pending),
        })
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Rows written so far.
    pub fn rows_written(&self) -> u64 {
        self.rows
    }

    fn error(&self, m: impl std::fmt::Display) -> StopgoError {
        StopgoError::Invalid(format!("{}: cannot write: {m}", self.path.display()))
    }

    fn write(&mut self, r: &DetectorRow) -> std::result::Result<(), String> {
        match self.out.as_mut() {
            None => Err("the file is closed".into()),
            Some(Out::Csv(w, header)) => {
                let lanes = self.lanes;
                if !*header {
                    write_header(w, lanes)?;
                    *header = true;
                }
                let mut rec = vec![
                    r.detector.to_string(),
                    cell(r.position_m),
                    cell(r.period_start_s),
                    cell(r.period_end_s),
                    r.count.to_string(),
                    cell(r.flow_veh_per_h),
                    cell(r.time_mean_speed_mps),
                    cell(r.space_mean_speed_mps),
                    cell(r.occupancy),
                    r.complete.to_string(),
                ];
                if lanes {
                    rec.push(r.lane.map(|l| l.to_string()).unwrap_or_default());
                }
                w.write_record(rec).map_err(|e| e.to_string())
            }
            Some(Out::Parquet(w, group)) => {
                group.push(*r);
                if group.len() >= GROUP_ROWS {
                    let b = batch(group, self.lanes)?;
                    let w = w.writer(self.lanes)?;
                    group.clear();
                    w.write(&b).map_err(|e| e.to_string())?;
                    w.flush().map_err(|e| e.to_string())?;
                }
                Ok(())
            }
        }
    }

    fn commit(&mut self) -> std::result::Result<(), String> {
        let (Some(out), Some(pending)) = (self.out.take(), self.pending.take()) else {
            return Err("the file is closed".into());
        };
        let f = match out {
            Out::Csv(mut w, header) => {
                if !header {
                    write_header(&mut w, self.lanes)?;
                }
                w.into_inner()
                    .map_err(|e| e.into_error().to_string())?
                    .into_inner()
                    .map_err(|e| e.into_error().to_string())?
            }
            Out::Parquet(mut w, group) => {
                let b = batch(&group, self.lanes)?;
                let writer = w.writer(self.lanes)?;
                if !group.is_empty() {
                    writer.write(&b).map_err(|e| e.to_string())?;
                }
                match w {
                    ParquetOut::Writing(w) => w.into_inner().map_err(|e| e.to_string())?,
                    ParquetOut::Waiting(_) => unreachable!(),
                }
            }
        };
        pending.commit(f).map_err(|e| match e {
            IoError::File { message, .. } => message,
        })
    }
}

impl DetectorSink for DetectorWriter {
    fn lanes(&mut self, several: bool) -> stopgo_core::Result<()> {
        if self.rows > 0 {
            return Err(self.error("told of the road's lanes after its first row"));
        }
        self.lanes = several;
        Ok(())
    }

    fn row(&mut self, row: &DetectorRow) -> stopgo_core::Result<()> {
        if let Err(e) = self.write(row) {
            self.out = None;
            self.pending = None;
            return Err(self.error(e));
        }
        self.rows += 1;
        Ok(())
    }

    fn finish(&mut self) -> stopgo_core::Result<()> {
        self.commit().map_err(|e| self.error(e))
    }
}

impl Drop for DetectorWriter {
    fn drop(&mut self) {
        // Close the file before its temporary name is removed.
        self.out = None;
        self.pending = None;
    }
}

/// Reads a detector file written by [`DetectorWriter`] (CSV or Parquet).
pub fn read_detectors(path: &Path) -> Result<Vec<DetectorRow>> {
    let format = format_of(path)?;
    if !path.is_file() {
        return Err(IoError::at(path, "no such file"));
    }
    match format {
        Format::Csv => read_csv(path),
        Format::Parquet => read_parquet(path),
    }
}

fn read_csv(path: &Path) -> Result<Vec<DetectorRow>> {
    let mut rd =
        csv::Reader::from_path(path).map_err(|e| IoError::at(path, format!("cannot read: {e}")))?;
    let headers = rd
        .headers()
        .map_err(|e| IoError::at(path, format!("cannot read the header: {e}")))?
        .clone();
    let mut idx = [0usize; 10];
    for (k, name) in DetectorRow::COLUMNS.iter().enumerate() {
        idx[k] = headers
            .iter()
            .position(|h| h.trim() == *name)
            .ok_or_else(|| IoError::at(path, format!("missing column `{name}`")))?;
    }
    let lane_idx = headers
        .iter()
        .position(|h| h.trim() == DetectorRow::LANE_COLUMN);
    let mut out = Vec::new();
    for (n, rec) in rd.records().enumerate() {
        let line = n + 2;
        let rec = rec.map_err(|e| IoError::at(path, format!("line {line}: {e}")))?;
        let get = |k: usize| rec.get(idx[k]).unwrap_or("").trim();
        let bad = |k: usize| {
            IoError::at(
                path,
                format!(
                    "line {line}, column `{}`: `{}` is not valid",
                    DetectorRow::COLUMNS[k],
                    get(k)
                ),
            )
        };
        let num = |k: usize| -> Result<f64> { crate::parse_num(get(k)).ok_or_else(|| bad(k)) };
        out.push(DetectorRow {
            detector: get(0).parse().map_err(|_| bad(0))?,
            position_m: num(1)?,
            period_start_s: num(2)?,
            period_end_s: num(3)?,
            count: get(4).parse().map_err(|_| bad(4))?,
            flow_veh_per_h: num(5)?,
            time_mean_speed_mps: num(6)?,
            space_mean_speed_mps: num(7)?,
            occupancy: num(8)?,
            complete: get(9).parse().map_err(|_| bad(9))?,
            lane: match lane_idx.map(|k| rec.get(k).unwrap_or("").trim()) {
                None | Some("") => None,
                Some(l) => Some(l.parse().map_err(|_| {
                    IoError::at(
                        path,
                        format!("line {line}, column `lane`: `{l}` is not a lane"),
                    )
                })?),
            },
        });
    }
    Ok(out)
}

fn read_parquet(path: &Path) -> Result<Vec<DetectorRow>> {
    let f = File::open(path).map_err(|e| IoError::at(path, format!("cannot read: {e}")))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(f)
        .and_then(|b| b.build())
        .map_err(|e| IoError::at(path, format!("not a readable Parquet file: {e}")))?;
    let mut out = Vec::new();
    for b in reader {
        let b = b.map_err(|e| IoError::at(path, format!("cannot read: {e}")))?;
        let col = |name: &str| {
            b.column_by_name(name)
                .cloned()
                .ok_or_else(|| IoError::at(path, format!("missing column `{name}`")))
        };
        let wrong = |name: &str| IoError::at(path, format!("column `{name}`: unexpected type"));
        let f64s = |name: &str| -> Result<Vec<f64>> {
            let c = col(name)?;
            let a = c
                .as_any()
                .downcast_ref::<Float64Array>()
                .ok_or_else(|| wrong(name))?;
            Ok((0..a.len())
                .map(|i| if a.is_null(i) { f64::NAN } else { a.value(i) })
                .collect())
        };
        let det = col("detector")?;
        let det = det
            .as_any()
            .downcast_ref::<UInt32Array>()
            .ok_or_else(|| wrong("detector"))?;
        let count = col("count")?;
        let count = count
            .as_any()
            .downcast_ref::<UInt64Array>()
            .ok_or_else(|| wrong("count"))?;
        let complete = col("complete")?;
        let complete = complete
            .as_any()
            .downcast_ref::<BooleanArray>()
            .ok_or_else(|| wrong("complete"))?;
        let lane = match b.column_by_name(DetectorRow::LANE_COLUMN) {
            Some(c) => {
                let a = c
                    .as_any()
                    .downcast_ref::<UInt32Array>()
                    .ok_or_else(|| wrong(DetectorRow::LANE_COLUMN))?;
                (0..a.len())
                    .map(|i| (!a.is_null(i)).then(|| a.value(i) as u16))
                    .collect()
            }
            None => vec![None; b.num_rows()],
        };
        let (pos, a, e, q, vt, vs, occ) = (
            f64s("position_m")?,
            f64s("period_start_s")?,
            f64s("period_end_s")?,
            f64s("flow_veh_per_h")?,
            f64s("time_mean_speed_mps")?,
            f64s("space_mean_speed_mps")?,
            f64s("occupancy")?,
        );
        for i in 0..b.num_rows() {
            out.push(DetectorRow {
                detector: det.value(i) as usize,
                position_m: pos[i],
                period_start_s: a[i],
                period_end_s: e[i],
                count: count.value(i),
                flow_veh_per_h: q[i],
                time_mean_speed_mps: vt[i],
                space_mean_speed_mps: vs[i],
                occupancy: occ[i],
                complete: complete.value(i),
                lane: lane[i],
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows() -> Vec<DetectorRow> {
        (0..3)
            .map(|k| DetectorRow {
                detector: k,
                position_m: 10.0 * k as f64,
                period_start_s: 0.0,
                period_end_s: 60.0,
                count: k as u64,
                flow_veh_per_h: 60.0 * k as f64,
                time_mean_speed_mps: if k == 0 { f64::NAN } else { 7.25 },
                space_mean_speed_mps: if k == 0 { f64::NAN } else { 7.0 },
                occupancy: 0.125,
                complete: k != 2,
                lane: None,
            })
            .collect()
    }

    #[test]
    fn csv_and_parquet_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["d.csv", "d.parquet"] {
            let p = dir.path().join(name);
            let mut w = DetectorWriter::create(&p).unwrap();
            for r in rows() {
                w.row(&r).unwrap();
            }
            assert!(!p.exists(), "renamed only at the end");
            w.finish().unwrap();
            let back = read_detectors(&p).unwrap();
            assert_eq!(back.len(), 3);
            for (a, b) in rows().iter().zip(&back) {
                assert_eq!(a.detector, b.detector);
                assert_eq!(a.count, b.count);
                assert_eq!(a.complete, b.complete);
                assert_eq!(a.flow_veh_per_h, b.flow_veh_per_h);
                assert_eq!(
                    a.time_mean_speed_mps.is_nan(),
                    b.time_mean_speed_mps.is_nan()
                );
            }
        }
        // A writer dropped unfinished leaves nothing.
        let p = dir.path().join("gone.csv");
        let mut w = DetectorWriter::create(&p).unwrap();
        w.row(&rows()[0]).unwrap();
        drop(w);
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left.len(), 2, "{left:?}");
    }

    #[test]
    fn the_lane_column_is_written_on_several_lanes_only() {
        let dir = tempfile::tempdir().unwrap();
        let with_lanes: Vec<DetectorRow> = rows()
            .into_iter()
            .enumerate()
            .map(|(k, r)| DetectorRow {
                lane: k.checked_sub(1).map(|l| l as u16),
                ..r
            })
            .collect();
        for name in ["l.csv", "l.parquet"] {
            let p = dir.path().join(name);
            let mut w = DetectorWriter::create(&p).unwrap();
            w.lanes(true).unwrap();
            for r in &with_lanes {
                w.row(r).unwrap();
            }
            w.finish().unwrap();
            let back = read_detectors(&p).unwrap();
            let lanes: Vec<_> = back.iter().map(|r| r.lane).collect();
            assert_eq!(lanes, vec![None, Some(0), Some(1)], "{name}");
        }
        let csv = std::fs::read_to_string(dir.path().join("l.csv")).unwrap();
        let mut lines = csv.lines();
        assert!(lines.next().unwrap().ends_with(",complete,lane"));
        assert!(lines.next().unwrap().ends_with(",true,"));
        assert!(lines.next().unwrap().ends_with(",true,0"));
        // One lane: the header of before, also for a file without rows.
        let p = dir.path().join("empty.csv");
        let mut w = DetectorWriter::create(&p).unwrap();
        w.lanes(false).unwrap();
        w.finish().unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            format!("{}\n", DetectorRow::COLUMNS.join(","))
        );
    }
}
