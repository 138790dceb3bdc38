//! Writes the Parquet cases of the malformed-input corpus (`tests/bad_inputs/traj/`):
//! `cargo run --release -p stopgo-io --example bad_parquet -- tests/bad_inputs/traj`.
//! Each file is three vehicles over ten frames with one thing wrong, in a column
//! type a recorded data set may really use (ids as floats or signed integers).

use arrow_array::{ArrayRef, Float64Array, Int64Array, RecordBatch, StringArray};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use std::path::Path;
use std::sync::Arc;

/// Ids of the good file: three vehicles, ten frames 0.1 s apart.
fn frames() -> (Vec<f64>, Vec<f64>) {
    let mut ids = Vec::new();
    let mut ts = Vec::new();
    for k in 0..10 {
        for i in 1..=3 {
            ids.push(i as f64);
            ts.push(k as f64 / 10.0);
        }
    }
    (ids, ts)
}

fn write(dir: &Path, name: &str, veh_id: ArrayRef, ts: Vec<f64>, v: Vec<f64>, ring: f64) {
    let n = ts.len();
    let fields = vec![
        Field::new("exp_id", DataType::Utf8, false),
        Field::new("veh_id", veh_id.data_type().clone(), true),
        Field::new("timestamp", DataType::Float64, true),
        Field::new("cam_velocity", DataType::Float64, true),
        Field::new("length", DataType::Float64, true),
        Field::new("ring_length", DataType::Float64, true),
    ];
    let cols: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from_iter_values(std::iter::repeat_n("bad", n))),
        veh_id,
        Arc::new(Float64Array::from(ts)),
        Arc::new(Float64Array::from(v)),
        Arc::new(Float64Array::from(vec![4.5; n])),
        Arc::new(Float64Array::from(vec![ring; n])),
    ];
    let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), cols).expect("batch");
    let f = std::fs::File::create(dir.join(name)).expect("create");
    let mut w = ArrowWriter::try_new(f, batch.schema(), None).expect("writer");
    w.write(&batch).expect("write");
    w.close().expect("close");
}

fn main() {
    let dir = std::env::args().nth(1).expect("usage: bad_parquet FOLDER");
    let dir = Path::new(&dir);
    let (ids, ts) = frames();
    let speeds = vec![6.0; ts.len()];
    let floats = |ids: Vec<f64>| Arc::new(Float64Array::from(ids)) as ArrayRef;
    let ints = |ids: Vec<f64>| {
        Arc::new(Int64Array::from_iter_values(ids.iter().map(|&x| x as i64))) as ArrayRef
    };
    let with = |k: usize, x: f64| {
        let mut v = ids.clone();
        v[k] = x;
        v
    };
    write(
        dir,
        "ok.parquet",
        ints(ids.clone()),
        ts.clone(),
        speeds.clone(),
        260.0,
    );
    write(
        dir,
        "veh-id-fraction.parquet",
        floats(with(4, 1.5)),
        ts.clone(),
        speeds.clone(),
        260.0,
    );
    write(
        dir,
        "veh-id-huge.parquet",
        ints(with(4, 5e9)),
        ts.clone(),
        speeds.clone(),
        260.0,
    );
    write(
        dir,
        "veh-id-negative.parquet",
        ints(with(4, -1.0)),
        ts.clone(),
        speeds.clone(),
        260.0,
    );
    let mut dup = ts.clone();
    dup[3] = dup[0]; // vehicle 1's second timestamp repeats its first
    write(
        dir,
        "timestamps-duplicated.parquet",
        ints(ids.clone()),
        dup,
        speeds.clone(),
        260.0,
    );
    let mut neg = speeds.clone();
    neg[7] = -2.0;
    write(
        dir,
        "speed-negative.parquet",
        ints(ids.clone()),
        ts.clone(),
        neg,
        260.0,
    );
    write(
        dir,
        "ring-length-negative.parquet",
        ints(ids.clone()),
        ts.clone(),
        speeds.clone(),
        -260.0,
    );
    write(
        dir,
        "one-timestamp.parquet",
        ints(ids[..3].to_vec()),
        ts[..3].to_vec(),
        speeds[..3].to_vec(),
        260.0,
    );
}
