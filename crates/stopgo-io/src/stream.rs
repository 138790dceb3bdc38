//! Streaming trajectory files: an observer that writes rows as frames arrive.

use crate::csv_format::CsvRows;
use crate::parquet_format::ParquetRows;
use crate::{format_of, Format, IoError, PendingFile, Result};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use stopgo_core::observe::trajectory::Row;
use stopgo_core::observe::{Frame, Observer, RunInfo, TrajectoryRecorder};
use stopgo_core::{RunOutcome, StopgoError};

/// Rows per Parquet row group: the rows a [`TrajectoryWriter`] holds in
/// memory before it encodes them and writes them out.
pub const ROW_GROUP_ROWS: usize = 65_536;

/// Where the rows go.
enum Sink {
    Csv(Box<CsvRows<BufWriter<File>>>),
    Parquet(Box<ParquetRows<File>>),
}

impl Sink {
    fn begin(&mut self, exp_id: &str, ring_length_m: Option<f64>) {
        match self {
            Sink::Csv(w) => w.begin(exp_id, ring_length_m),
            Sink::Parquet(w) => w.begin(exp_id, ring_length_m),
        }
    }

    fn push(&mut self, r: &Row, controller: &str, lane: u16) -> std::io::Result<()> {
        match self {
            Sink::Csv(w) => w.push(r, controller, lane),
            Sink::Parquet(w) => w.push(r, controller, lane),
        }
    }

    fn into_file(self) -> std::io::Result<File> {
        match self {
            Sink::Csv(w) => w.into_inner()?.into_inner().map_err(|e| e.into_error()),
            Sink::Parquet(w) => w.into_inner(),
        }
    }
}

/// Writes a trajectory file as a run goes: an [`Observer`] that turns each
/// frame into rows and writes them at once, CSV through a buffer, Parquet in
/// row groups of [`ROW_GROUP_ROWS`] rows. Memory stays O(vehicles + row group),
/// whatever the run's length.
///
/// The rows go to a temporary file in the target folder; `finish` (or
/// [`TrajectoryWriter::close`]) syncs it and renames it to the final name. A
/// writer dropped before that (the run failed) removes its temporary file, so
/// a failure never leaves a file, whole or partial, under either name.
///
/// The file is byte for byte the one [`crate::write_trajectory`] writes for
/// the same rows (a [`TrajectoryRecorder`] watching the same run).
///
/// ```
/// use stopgo_core::{Scenario, Sim};
/// use stopgo_io::TrajectoryWriter;
///
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("run.parquet");
/// let mut sc = Scenario::built_in("ring-human-22").unwrap();
/// sc.duration_s = 10.0;
/// // Fails here, before the run, when the folder does not exist.
/// let mut out = TrajectoryWriter::create(&path).unwrap().every(3); // 30 Hz -> 10 Hz
/// Sim::new(&sc).unwrap().run(&mut [&mut out], &mut |_| {}).unwrap();
/// assert_eq!(out.rows_written(), 22 * 101);
/// assert_eq!(stopgo_io::read_trajectory(&path).unwrap().len(), 22 * 101);
/// ```
pub struct TrajectoryWriter {
    path: PathBuf,
    every: u64,
    started: bool,
    rows: u64,
    /// None once closed (or after a failed write).
    sink: Option<Sink>,
    /// Dropped after `sink` (field order), removing the temporary file unless committed.
    pending: Option<PendingFile>,
    /// The road's lanes when it has several (the `lane` of each row; set by the run).
    lanes: Option<stopgo_core::network::lanes::LaneChain>,
}

impl TrajectoryWriter {
    /// A writer to `path`, in the format of its extension (`.csv`, `.parquet`).
    ///
    /// Fails at once, naming the file, when the extension is unknown, the
    /// folder does not exist or the temporary file cannot be created there.
    pub fn create(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        if path.is_dir() {
            return Err(IoError::at(path, "cannot write: it is a folder"));
        }
        let format = format_of(path)?;
        let (pending, f) = PendingFile::create(path)?;
        let sink = match format {
            Format::Csv => CsvRows::new(BufWriter::new(f)).map(|w| Sink::Csv(Box::new(w))),
            Format::Parquet => {
                ParquetRows::new(f, ROW_GROUP_ROWS).map(|w| Sink::Parquet(Box::new(w)))
            }
        }
        .map_err(|e| IoError::at(path, format!("cannot write: {e}")))?;
        Ok(Self {
            path: path.to_path_buf(),
            every: 1,
            started: false,
            rows: 0,
            sink: Some(sink),
            pending: Some(pending),
            lanes: None,
        })
    }

    /// Keeps only every `k`-th frame (those with `frame.index % k == 0`, the
    /// first included) and the run's last frame, for an output rate lower than
    /// the scenario's; 0 is 1.
    pub fn every(mut self, k: u64) -> Self {
        self.every = k.max(1);
        self
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Rows written so far.
    pub fn rows_written(&self) -> u64 {
        self.rows
    }

    fn error(&self, message: impl Into<String>) -> IoError {
        IoError::at(&self.path, message)
    }

    /// Starts the table: the run's `exp_id` and ring length (None on an open road:
    /// the column is empty), the same on every row. Called once, before the first row (an observer's `start` does it).
    pub fn begin(&mut self, exp_id: &str, ring_length_m: Option<f64>) -> Result<()> {
        if self.started {
            return Err(self.error("cannot write: a writer takes one run"));
        }
        let sink = self.sink_mut()?;
        sink.begin(exp_id, ring_length_m);
        self.started = true;
        Ok(())
    }

    fn sink_mut(&mut self) -> Result<&mut Sink> {
        match self.sink.as_mut() {
            Some(s) => Ok(s),
            None => Err(IoError::at(&self.path, "cannot write: the file is closed")),
        }
    }

    /// Writes one row in lane 0; `controller` is the name of its active controller.
    pub fn push(&mut self, row: &Row, controller: &str) -> Result<()> {
        self.push_in_lane(row, controller, 0)
    }

    /// Writes one row in `lane`; `controller` is the name of its active controller.
    pub fn push_in_lane(&mut self, row: &Row, controller: &str, lane: u16) -> Result<()> {
        if !self.started {
            return Err(self.error("cannot write: rows before the run started"));
        }
        let written = self.sink_mut()?.push(row, controller, lane);
        if let Err(e) = written {
            self.abandon();
            return Err(self.error(format!("cannot write: {e}")));
        }
        self.rows += 1;
        Ok(())
    }

    /// Writes the rows of one frame (whatever [`TrajectoryWriter::every`] says), each in
    /// its lane: side by side on a road of several lanes (0 the rightmost), else the
    /// `[[lanes]]` lane at its position (lane 0 on a road without them).
    pub fn push_frame(&mut self, frame: &Frame) -> Result<()> {
        for i in 0..frame.len() {
            let r = frame.row(i);
            let lane = match (&frame.lanes, &self.lanes) {
                (Some(l), _) => l.lane[i] as u16,
                (None, Some(chain)) => chain.lane_at(r.position_m),
                (None, None) => 0,
            };
            self.push_in_lane(&r, frame.controller_names[r.controller as usize], lane)?;
        }
        Ok(())
    }

    /// Finishes the file (footer, sync) and gives it its final name.
    pub fn close(mut self) -> Result<()> {
        self.commit()
    }

    fn commit(&mut self) -> Result<()> {
        let (Some(sink), Some(pending)) = (self.sink.take(), self.pending.take()) else {
            return Err(self.error("cannot write: the file is closed"));
        };
        let f = sink
            .into_file()
            .map_err(|e| self.error(format!("cannot write: {e}")))?;
        pending.commit(f)
    }

    /// Drops the file: the temporary is removed.
    fn abandon(&mut self) {
        self.sink = None;
        self.pending = None;
    }
}

impl Drop for TrajectoryWriter {
    fn drop(&mut self) {
        // Close the file before removing its temporary name.
        self.abandon();
    }
}

/// The file's error as the core's: one line naming the file.
fn to_core(e: IoError) -> StopgoError {
    StopgoError::Invalid(e.to_string().replace('\n', " "))
}

impl Observer for TrajectoryWriter {
    fn start(&mut self, info: &RunInfo) -> stopgo_core::Result<()> {
        // The table a recorder of the same run holds: same exp_id, same ring.
        let mut rec = TrajectoryRecorder::new();
        rec.start(info)?;
        let t = rec.into_trajectory();
        self.lanes = (info.lanes.lanes.len() > 1).then(|| info.lanes.clone());
        self.begin(&t.exp_id, t.ring_length_m).map_err(to_core)
    }

    fn observe(&mut self, frame: &Frame) -> stopgo_core::Result<()> {
        if !(frame.index.is_multiple_of(self.every) || frame.last) {
            return Ok(());
        }
        self.push_frame(frame).map_err(to_core)
    }

    fn finish(&mut self, _outcome: &RunOutcome) -> stopgo_core::Result<()> {
        self.commit().map_err(to_core)
    }
}
