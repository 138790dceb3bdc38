//! Parquet trajectories (Arrow record batches, snappy-compressed).

use crate::{role_or_human, IoError, Result, REQUIRED_COLUMNS};
use arrow_array::{
    Array, ArrayRef, Float64Array, RecordBatch, StringArray, UInt16Array, UInt32Array,
};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use stopgo_core::observe::trajectory::{Row, Trajectory, COLUMNS};

/// The schema written: the data set's columns, then stopgo's own.
pub(crate) fn schema() -> Arc<Schema> {
    let fields: Vec<Field> = COLUMNS
        .iter()
        .map(|&name| {
            let ty = match name {
                "exp_id" | "role" | "controller" => DataType::Utf8,
                "veh_id" | "leader_id" | "follower_id" => DataType::UInt32,
                "lane" => DataType::UInt16,
                _ => DataType::Float64,
            };
            Field::new(
                name,
                ty,
                !matches!(name, "veh_id" | "exp_id" | "role" | "controller" | "lane"),
            )
        })
        .collect();
    Arc::new(Schema::new(fields))
}

/// The rows of `tr` as one record batch (NaN is written as null).
pub(crate) fn to_batch(tr: &Trajectory) -> std::result::Result<RecordBatch, String> {
    let f64s = |v: &[f64]| {
        Arc::new(Float64Array::from_iter(
            v.iter().map(|x| (!x.is_nan()).then_some(*x)),
        )) as ArrayRef
    };
    let ids = |v: &[Option<u32>]| Arc::new(UInt32Array::from_iter(v.iter().copied())) as ArrayRef;
    let n = tr.len();
    let cols: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from_iter_values(std::iter::repeat_n(
            tr.exp_id.as_str(),
            n,
        ))),
        Arc::new(UInt32Array::from_iter_values(tr.veh_id.iter().copied())),
        f64s(&tr.length_m),
        f64s(&tr.timestamp_s),
        f64s(&tr.distance_m),
        f64s(&tr.velocity_mps),
        f64s(&tr.acceleration_mps2),
        ids(&tr.leader_id),
        f64s(&tr.leader_gap_m),
        ids(&tr.follower_id),
        f64s(&tr.follower_gap_m),
        f64s(&tr.fuel_rate_l_per_h),
        Arc::new(StringArray::from_iter_values(
            tr.role.iter().map(|r| r.as_str()),
        )),
        Arc::new(StringArray::from_iter_values(
            tr.controller
                .iter()
                .map(|&c| tr.controller_names[c as usize].as_str()),
        )),
        f64s(&tr.position_m),
        Arc::new(Float64Array::from_iter(std::iter::repeat_n(
            tr.ring_length_m,
            n,
        ))),
        f64s(&tr.v_cmd_mps),
        f64s(&tr.u_mps),
        Arc::new(UInt16Array::from_iter_values((0..n).map(|k| tr.lane(k)))),
    ];
    RecordBatch::try_new(schema(), cols).map_err(|e| e.to_string())
}

/// Writes Parquet row groups as rows come: rows are buffered until there are
/// `group_rows` of them, then encoded and written as one row group.
pub(crate) struct ParquetRows<W: Write + Send> {
    w: ArrowWriter<W>,
    /// The rows of the row group in progress (with the run's exp_id and ring).
    group: Trajectory,
    group_rows: usize,
}

impl<W: Write + Send> ParquetRows<W> {
    /// Starts a file on `w` with row groups of `group_rows` rows.
    pub(crate) fn new(w: W, group_rows: usize) -> std::io::Result<Self> {
        let group_rows = group_rows.max(1);
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_max_row_group_size(group_rows)
            .build();
        let w = ArrowWriter::try_new(w, schema(), Some(props)).map_err(std::io::Error::other)?;
        Ok(Self {
            w,
            group: Trajectory::new("", None),
            group_rows,
        })
    }

    /// Sets the columns that are the same on every row.
    pub(crate) fn begin(&mut self, exp_id: &str, ring_length_m: Option<f64>) {
        self.group.exp_id = exp_id.to_string();
        self.group.ring_length_m = ring_length_m;
    }

    /// Adds one row in `lane`; `controller` is the name of its controller.
    pub(crate) fn push(&mut self, r: &Row, controller: &str, lane: u16) -> std::io::Result<()> {
        let c = self.group.intern_controller(controller);
        self.group.push_in_lane(
            &Row {
                controller: c,
                ..*r
            },
            lane,
        );
        if self.group.len() >= self.group_rows {
            self.flush_group()?;
        }
        Ok(())
    }

    /// Encodes and writes the rows buffered so far as one row group.
    fn flush_group(&mut self) -> std::io::Result<()> {
        if self.group.is_empty() {
            return Ok(());
        }
        let batch = to_batch(&self.group).map_err(std::io::Error::other)?;
        self.w.write(&batch).map_err(std::io::Error::other)?;
        self.w.flush().map_err(std::io::Error::other)?;
        let mut next = Trajectory::new(&self.group.exp_id, self.group.ring_length_m);
        next.controller_names = std::mem::take(&mut self.group.controller_names);
        self.group = next;
        Ok(())
    }

    /// Writes the last row group and the footer, and hands back the underlying writer.
    pub(crate) fn into_inner(mut self) -> std::io::Result<W> {
        self.flush_group()?;
        self.w.into_inner().map_err(std::io::Error::other)
    }
}

fn as_f64(path: &Path, name: &str, a: &dyn Array) -> Result<Vec<f64>> {
    // Text columns (the data set's CSVs converted as they are) hold "nan" and numbers.
    if let Some(x) = a.as_any().downcast_ref::<StringArray>() {
        return (0..x.len())
            .map(|i| {
                if x.is_null(i) {
                    return Ok(f64::NAN);
                }
                crate::parse_num(x.value(i)).ok_or_else(|| {
                    IoError::at(
                        path,
                        format!(
                            "row {}, column `{name}`: `{}` is not a number",
                            i + 1,
                            x.value(i)
                        ),
                    )
                })
            })
            .collect();
    }
    if !a.data_type().is_numeric() {
        return Err(IoError::at(
            path,
            format!(
                "column `{name}` has type {}, expected numbers",
                a.data_type()
            ),
        ));
    }
    let cast = arrow_cast::cast(a, &DataType::Float64)
        .map_err(|e| IoError::at(path, format!("column `{name}`: {e}")))?;
    let x = cast
        .as_any()
        .downcast_ref::<Float64Array>()
        .ok_or_else(|| IoError::at(path, format!("column `{name}`: cast to f64 failed")))?;
    Ok((0..x.len())
        .map(|i| if x.is_null(i) { f64::NAN } else { x.value(i) })
        .collect())
}

fn as_str(a: &dyn Array) -> Vec<String> {
    match a.as_any().downcast_ref::<StringArray>() {
        Some(x) => (0..x.len())
            .map(|i| {
                if x.is_null(i) {
                    String::new()
                } else {
                    x.value(i).to_string()
                }
            })
            .collect(),
        None => vec![String::new(); a.len()],
    }
}

/// Reads a Parquet trajectory. The Parquet decoder can panic on a corrupt file
/// (an index out of bounds in its run-length decoder, found by fuzzing): that is
/// caught and reported as an unreadable file, without the panic's message.
pub fn read(path: &Path) -> Result<Trajectory> {
    match quiet_catch(|| read_unguarded(path)) {
        Ok(r) => r,
        Err(why) => Err(IoError::at(
            path,
            format!("not a readable Parquet file: corrupt data (the decoder failed: {why})"),
        )),
    }
}

thread_local! {
    /// Set while this thread runs code whose panics are caught and reported.
    static QUIET: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Runs `f`, turning a panic into `Err(its message)`; the panic hook stays silent
/// for panics on this thread meanwhile (the hook installed before is kept for all others).
fn quiet_catch<T>(f: impl FnOnce() -> T) -> std::result::Result<T, String> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if !QUIET.with(|q| q.get()) {
                previous(info);
            }
        }));
    });
    QUIET.with(|q| q.set(true));
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    QUIET.with(|q| q.set(false));
    r.map_err(|p| {
        p.downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "a panic".into())
    })
}

fn read_unguarded(path: &Path) -> Result<Trajectory> {
    let f =
        std::fs::File::open(path).map_err(|e| IoError::at(path, format!("cannot read: {e}")))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(f)
        .and_then(|b| b.build())
        .map_err(|e| IoError::at(path, format!("not a readable Parquet file: {e}")))?;
    let mut tr = Trajectory::new("", None);
    let mut first = true;
    for batch in reader {
        let batch = batch.map_err(|e| IoError::at(path, format!("cannot read: {e}")))?;
        let schema = batch.schema();
        for req in REQUIRED_COLUMNS {
            if schema.index_of(req).is_err() {
                return Err(IoError::at(
                    path,
                    format!("missing required column `{req}`"),
                ));
            }
        }
        let n = batch.num_rows();
        let num = |name: &str| -> Result<Vec<f64>> {
            match schema.index_of(name) {
                Ok(i) => as_f64(path, name, batch.column(i).as_ref()),
                Err(_) => Ok(vec![f64::NAN; n]),
            }
        };
        let text = |name: &str| -> Vec<String> {
            match schema.index_of(name) {
                Ok(i) => as_str(batch.column(i).as_ref()),
                Err(_) => vec![String::new(); n],
            }
        };
        let (veh, len, ts, dist, vel, acc) = (
            num("veh_id")?,
            num("length")?,
            num("timestamp")?,
            num("cam_distance")?,
            num("cam_velocity")?,
            num("cam_acceleration")?,
        );
        let (lid, lgap, fid, fgap, fuel, pos, ring) = (
            num("leader_id")?,
            num("cam_leader_gap")?,
            num("follower_id")?,
            num("cam_follower_gap")?,
            num("obd_fuel_rate")?,
            num("ring_position")?,
            num("ring_length")?,
        );
        let (vcmd, u, lane) = (num("v_cmd")?, num("u")?, num("lane")?);
        let (exp, role, ctrl) = (text("exp_id"), text("role"), text("controller"));
        let row0 = tr.len();
        let to_id = |k: usize, name: &str, x: f64| -> Result<Option<u32>> {
            if x.is_nan() {
                return Ok(None);
            }
            if x >= 0.0 && x.fract() == 0.0 && x <= u32::MAX as f64 {
                Ok(Some(x as u32))
            } else {
                Err(IoError::at(
                    path,
                    format!(
                        "row {}, column `{name}`: `{x}` is not a vehicle id (a whole number 0 to {})",
                        row0 + k + 1,
                        u32::MAX
                    ),
                ))
            }
        };
        for k in 0..n {
            if first {
                tr.exp_id = exp[k].clone();
                tr.ring_length_m = (!ring[k].is_nan()).then_some(ring[k]);
                tr.open_road = tr.ring_length_m.is_none() && schema.index_of("lane").is_ok();
                first = false;
            }
            let v = to_id(k, "veh_id", veh[k])?.ok_or_else(|| {
                IoError::at(
                    path,
                    format!("row {}, column `veh_id`: missing", row0 + k + 1),
                )
            })?;
            let controller = if ctrl[k].is_empty() {
                0
            } else {
                tr.intern_controller(&ctrl[k])
            };
            // Absent (an older file) or null: lane 0.
            let ln = lane[k];
            let ln = if ln.is_nan() {
                0
            } else if ln >= 0.0 && ln.fract() == 0.0 && ln <= u16::MAX as f64 {
                ln as u16
            } else {
                return Err(IoError::at(
                    path,
                    format!(
                        "row {}, column `lane`: `{ln}` is not a lane (a whole number 0 to 65535)",
                        row0 + k + 1
                    ),
                ));
            };
            tr.push_in_lane(
                &Row {
                    veh_id: v,
                    length_m: len[k],
                    timestamp_s: ts[k],
                    distance_m: dist[k],
                    velocity_mps: vel[k],
                    acceleration_mps2: acc[k],
                    leader_id: to_id(k, "leader_id", lid[k])?,
                    leader_gap_m: lgap[k],
                    follower_id: to_id(k, "follower_id", fid[k])?,
                    follower_gap_m: fgap[k],
                    fuel_rate_l_per_h: fuel[k],
                    role: role_or_human(&role[k]),
                    controller,
                    position_m: pos[k],
                    v_cmd_mps: vcmd[k],
                    u_mps: u[k],
                },
                ln,
            );
        }
    }
    Ok(tr)
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow_array::{Float32Array, Int32Array, Int64Array};

    /// Writes one batch as Parquet.
    fn write(batch: &RecordBatch, w: &mut (impl Write + Send)) -> std::io::Result<()> {
        let mut aw =
            ArrowWriter::try_new(w, batch.schema(), None).map_err(std::io::Error::other)?;
        aw.write(batch).map_err(std::io::Error::other)?;
        aw.close().map_err(std::io::Error::other)?;
        Ok(())
    }

    fn file_with(dir: &Path, cols: Vec<(&str, ArrayRef)>) -> std::path::PathBuf {
        let fields: Vec<Field> = cols
            .iter()
            .map(|(n, c)| Field::new(*n, c.data_type().clone(), true))
            .collect();
        let batch = RecordBatch::try_new(
            Arc::new(Schema::new(fields)),
            cols.into_iter().map(|(_, c)| c).collect(),
        )
        .unwrap();
        let p = dir.join("t.parquet");
        let mut f = std::fs::File::create(&p).unwrap();
        write(&batch, &mut f).unwrap();
        p
    }

    #[test]
    fn numbers_of_any_width_and_text_columns_read_as_f64() {
        let dir = tempfile::tempdir().unwrap();
        let p = file_with(
            dir.path(),
            vec![
                ("veh_id", Arc::new(Int64Array::from(vec![1, 2])) as ArrayRef),
                ("timestamp", Arc::new(Float32Array::from(vec![0.5, 0.5]))),
                ("length", Arc::new(Int32Array::from(vec![Some(5), None]))),
                (
                    "cam_velocity",
                    Arc::new(StringArray::from(vec!["7.25", "nan"])),
                ),
            ],
        );
        let tr = read(&p).unwrap();
        assert_eq!(tr.veh_id, vec![1, 2]);
        assert_eq!(tr.timestamp_s, vec![0.5, 0.5]);
        assert_eq!(tr.length_m[0], 5.0);
        assert!(tr.length_m[1].is_nan(), "null becomes NaN");
        assert_eq!(tr.velocity_mps[0], 7.25);
        assert!(tr.velocity_mps[1].is_nan());
    }

    #[test]
    fn bad_columns_name_the_column() {
        let dir = tempfile::tempdir().unwrap();
        let p = file_with(
            dir.path(),
            vec![
                ("veh_id", Arc::new(Int64Array::from(vec![1])) as ArrayRef),
                ("timestamp", Arc::new(StringArray::from(vec!["soon"]))),
            ],
        );
        let e = read(&p).unwrap_err().to_string();
        assert!(
            e.contains("column `timestamp`") && e.contains("soon"),
            "{e}"
        );
        let p = file_with(
            dir.path(),
            vec![
                ("veh_id", Arc::new(Int64Array::from(vec![1])) as ArrayRef),
                (
                    "timestamp",
                    Arc::new(arrow_array::BooleanArray::from(vec![true])),
                ),
            ],
        );
        let e = read(&p).unwrap_err().to_string();
        assert!(e.contains("`timestamp` has type Boolean"), "{e}");
    }
}
