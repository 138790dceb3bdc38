//! CSV trajectories.

use crate::{parse_id, parse_num, role_or_human, IoError, Result, REQUIRED_COLUMNS};
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;
use stopgo_core::trajectory::{Row, Trajectory, COLUMNS};

fn num(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else {
        format!("{x}")
    }
}

fn id(x: Option<u32>) -> String {
    x.map(|v| v.to_string()).unwrap_or_else(|| "nan".into())
}

/// Writes `tr` as CSV.
pub fn write(tr: &Trajectory, w: &mut impl Write) -> std::io::Result<()> {
    let mut cw = csv::Writer::from_writer(w);
    cw.write_record(COLUMNS)?;
    let ring = tr.ring_length_m.map(num).unwrap_or_else(|| "nan".into());
    for k in 0..tr.len() {
        let r = tr.row(k);
        cw.write_record([
            tr.exp_id.clone(),
            r.veh_id.to_string(),
            num(r.length_m),
            num(r.timestamp_s),
            num(r.distance_m),
            num(r.velocity_mps),
            num(r.acceleration_mps2),
            id(r.leader_id),
            num(r.leader_gap_m),
            id(r.follower_id),
            num(r.follower_gap_m),
            num(r.fuel_rate_l_per_h),
            r.role.as_str().to_string(),
            tr.controller_names[r.controller as usize].clone(),
            num(r.position_m),
            ring.clone(),
        ])?;
    }
    cw.flush()?;
    Ok(())
}

/// Reads a CSV trajectory in the data set's schema.
pub fn read(path: &Path) -> Result<Trajectory> {
    let mut rd = csv::ReaderBuilder::new()
        .flexible(false)
        .from_path(path)
        .map_err(|e| IoError::at(path, format!("cannot read: {e}")))?;
    let headers = rd
        .headers()
        .map_err(|e| IoError::at(path, format!("cannot read the header: {e}")))?
        .clone();
    let col: HashMap<String, usize> = headers
        .iter()
        .enumerate()
        .map(|(i, h)| (h.trim().to_string(), i))
        .collect();
    for req in REQUIRED_COLUMNS {
        if !col.contains_key(req) {
            return Err(IoError::at(
                path,
                format!("missing required column `{req}`"),
            ));
        }
    }
    if !col.contains_key("cam_velocity") && !col.contains_key("cam_distance") {
        return Err(IoError::at(
            path,
            "missing column: needs `cam_velocity` or `cam_distance`",
        ));
    }
    let mut tr = Trajectory::new("", None);
    let mut first = true;
    for (k, rec) in rd.records().enumerate() {
        let line = k + 2;
        let rec = rec.map_err(|e| IoError::at(path, format!("line {line}: {e}")))?;
        let get = |name: &str| col.get(name).and_then(|&i| rec.get(i)).unwrap_or("");
        let number = |name: &str| -> Result<f64> {
            parse_num(get(name)).ok_or_else(|| {
                IoError::at(
                    path,
                    format!(
                        "line {line}, column `{name}`: `{}` is not a number",
                        get(name)
                    ),
                )
            })
        };
        let ident = |name: &str| -> Result<Option<u32>> {
            parse_id(get(name)).ok_or_else(|| {
                IoError::at(
                    path,
                    format!(
                        "line {line}, column `{name}`: `{}` is not a vehicle id",
                        get(name)
                    ),
                )
            })
        };
        if first {
            tr.exp_id = get("exp_id").to_string();
            let ring = number("ring_length")?;
            tr.ring_length_m = ring.is_finite().then_some(ring);
            first = false;
        }
        let veh = ident("veh_id")?
            .ok_or_else(|| IoError::at(path, format!("line {line}, column `veh_id`: missing")))?;
        let controller = match get("controller") {
            "" => 0,
            c => tr.intern_controller(c),
        };
        tr.push(&Row {
            veh_id: veh,
            length_m: number("length")?,
            timestamp_s: number("timestamp")?,
            distance_m: number("cam_distance")?,
            velocity_mps: number("cam_velocity")?,
            acceleration_mps2: number("cam_acceleration")?,
            leader_id: ident("leader_id")?,
            leader_gap_m: number("cam_leader_gap")?,
            follower_id: ident("follower_id")?,
            follower_gap_m: number("cam_follower_gap")?,
            fuel_rate_l_per_h: number("obd_fuel_rate")?,
            role: role_or_human(get("role")),
            controller,
            position_m: number("ring_position")?,
        });
    }
    Ok(tr)
}
