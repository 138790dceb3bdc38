//! Parquet trajectories (Arrow record batches, snappy-compressed).

use crate::{role_or_human, IoError, Result, REQUIRED_COLUMNS};
use arrow_array::{
    Array, ArrayRef, Float32Array, Float64Array, Int32Array, Int64Array, RecordBatch, StringArray,
    UInt32Array,
};
use arrow_schema::{Field, Schema};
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
    let any = a.as_any();
    let out: Vec<f64> = if let Some(x) = any.downcast_ref::<Float64Array>() {
        (0..x.len())
            .map(|i| if x.is_null(i) { f64::NAN } else { x.value(i) })
            .collect()
    } else if let Some(x) = any.downcast_ref::<Float32Array>() {
        (0..x.len())
            .map(|i| {
                if x.is_null(i) {
                    f64::NAN
                } else {
                    x.value(i) as f64
                }
            })
            .collect()
    } else if let Some(x) = any.downcast_ref::<Int64Array>() {
        (0..x.len())
            .map(|i| {
                if x.is_null(i) {
                    f64::NAN
                } else {
                    x.value(i) as f64
                }
            })
            .collect()
    } else if let Some(x) = any.downcast_ref::<Int32Array>() {
        (0..x.len())
            .map(|i| {
                if x.is_null(i) {
                    f64::NAN
                } else {
                    x.value(i) as f64
                }
            })
            .collect()
    } else if let Some(x) = any.downcast_ref::<UInt32Array>() {
        (0..x.len())
            .map(|i| {
                if x.is_null(i) {
                    f64::NAN
                } else {
                    x.value(i) as f64
                }
            })
            .collect()
    } else if let Some(x) = any.downcast_ref::<StringArray>() {
        let mut v = Vec::with_capacity(x.len());
        for i in 0..x.len() {
            v.push(if x.is_null(i) {
                f64::NAN
            } else {
                crate::parse_num(x.value(i)).ok_or_else(|| {
                    IoError::at(
                        path,
                        format!(
                            "row {}, column `{name}`: `{}` is not a number",
                            i + 1,
                            x.value(i)
                        ),
                    )
                })?
            });
        }
        v
    } else {
        return Err(IoError::at(
            path,
            format!(
                "column `{name}` has type {}, expected numbers",
                a.data_type()
            ),
        ));
    };
    Ok(out)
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
