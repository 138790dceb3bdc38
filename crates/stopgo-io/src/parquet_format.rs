//! Parquet trajectories (Arrow record batches, snappy-compressed).

use crate::{role_or_human, IoError, Result, REQUIRED_COLUMNS};
use arrow_array::{Array, ArrayRef, Float64Array, RecordBatch, StringArray, UInt32Array};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use stopgo_core::trajectory::{Row, Trajectory, COLUMNS};

/// The trajectory as one record batch.
pub fn to_batch(tr: &Trajectory) -> std::result::Result<RecordBatch, String> {
    let f64s = |v: &Vec<f64>| {
        Arc::new(Float64Array::from(
            v.iter()
                .map(|x| (!x.is_nan()).then_some(*x))
                .collect::<Vec<_>>(),
        )) as ArrayRef
    };
    let ids = |v: &Vec<Option<u32>>| Arc::new(UInt32Array::from(v.clone())) as ArrayRef;
    let n = tr.len();
    let cols: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from(vec![tr.exp_id.as_str(); n])),
        Arc::new(UInt32Array::from(tr.veh_id.clone())),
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
        Arc::new(StringArray::from(
            tr.role.iter().map(|r| r.as_str()).collect::<Vec<_>>(),
        )),
        Arc::new(StringArray::from(
            tr.controller
                .iter()
                .map(|&c| tr.controller_names[c as usize].as_str())
                .collect::<Vec<_>>(),
        )),
        f64s(&tr.position_m),
        Arc::new(Float64Array::from(vec![tr.ring_length_m; n])),
    ];
    let fields: Vec<Field> = COLUMNS
        .iter()
        .zip(&cols)
        .map(|(name, c)| {
            Field::new(
                *name,
                c.data_type().clone(),
                !matches!(*name, "veh_id" | "exp_id" | "role" | "controller"),
            )
        })
        .collect();
    RecordBatch::try_new(Arc::new(Schema::new(fields)), cols).map_err(|e| e.to_string())
}

/// Writes one batch as Parquet.
pub fn write(batch: &RecordBatch, w: &mut (impl Write + Send)) -> std::io::Result<()> {
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .build();
    let mut aw =
        ArrowWriter::try_new(w, batch.schema(), Some(props)).map_err(std::io::Error::other)?;
    aw.write(batch).map_err(std::io::Error::other)?;
    aw.close().map_err(std::io::Error::other)?;
    Ok(())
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

/// Reads a Parquet trajectory.
pub fn read(path: &Path) -> Result<Trajectory> {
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
        let (exp, role, ctrl) = (text("exp_id"), text("role"), text("controller"));
        let to_id = |x: f64| (x.is_finite() && x >= 0.0).then_some(x as u32);
        for k in 0..n {
            if first {
                tr.exp_id = exp[k].clone();
                tr.ring_length_m = ring[k].is_finite().then_some(ring[k]);
                first = false;
            }
            let v = to_id(veh[k])
                .ok_or_else(|| IoError::at(path, format!("row {}: veh_id is missing", k + 1)))?;
            let controller = if ctrl[k].is_empty() {
                0
            } else {
                tr.intern_controller(&ctrl[k])
            };
            tr.push(&Row {
                veh_id: v,
                length_m: len[k],
                timestamp_s: ts[k],
                distance_m: dist[k],
                velocity_mps: vel[k],
                acceleration_mps2: acc[k],
                leader_id: to_id(lid[k]),
                leader_gap_m: lgap[k],
                follower_id: to_id(fid[k]),
                follower_gap_m: fgap[k],
                fuel_rate_l_per_h: fuel[k],
                role: role_or_human(&role[k]),
                controller,
                position_m: pos[k],
            });
        }
    }
    Ok(tr)
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow_array::{Float32Array, Int32Array, Int64Array};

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
