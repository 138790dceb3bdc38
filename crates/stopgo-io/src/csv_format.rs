//! CSV trajectories.

use crate::{lane_of, parse_id, parse_num, role_or_human, IoError, Result, REQUIRED_COLUMNS};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::io::Write;
use std::path::Path;
use stopgo_core::observe::trajectory::{Row, Trajectory, COLUMNS};

/// Appends a number as the data set writes it ("nan" for missing).
fn num(out: &mut String, x: f64) {
    if x.is_nan() {
        out.push_str("nan");
    } else {
        let _ = write!(out, "{x}");
    }
}

/// Appends an id ("nan" for none).
fn id(out: &mut String, x: Option<u32>) {
    match x {
        Some(v) => {
            let _ = write!(out, "{v}");
        }
        None => out.push_str("nan"),
    }
}

/// Writes CSV rows one at a time: the header first, then each row as it comes.
pub(crate) struct CsvRows<W: Write> {
    w: csv::Writer<W>,
    exp_id: String,
    ring: String,
    cell: String,
}

impl<W: Write> CsvRows<W> {
    /// Starts a file on `w` with the header row.
    pub(crate) fn new(w: W) -> std::io::Result<Self> {
        let mut w = csv::Writer::from_writer(w);
        w.write_record(COLUMNS)?;
        Ok(Self {
            w,
            exp_id: String::new(),
            ring: String::new(),
            cell: String::new(),
        })
    }

    /// Sets the columns that are the same on every row.
    pub(crate) fn begin(&mut self, exp_id: &str, ring_length_m: Option<f64>) {
        self.exp_id = exp_id.to_string();
        self.ring.clear();
        // Empty without a ring (an open road), as the other missing stopgo columns.
        if let Some(l) = ring_length_m {
            num(&mut self.ring, l);
        }
    }

    fn field(&mut self, fill: impl FnOnce(&mut String)) -> std::io::Result<()> {
        self.cell.clear();
        fill(&mut self.cell);
        self.w.write_field(self.cell.as_bytes())?;
        Ok(())
    }

    /// Writes one row in `lane`; `controller` is the name of its controller.
    pub(crate) fn push(&mut self, r: &Row, controller: &str, lane: u16) -> std::io::Result<()> {
        self.w.write_field(self.exp_id.as_bytes())?;
        self.field(|s| id(s, Some(r.veh_id)))?;
        for x in [
            r.length_m,
            r.timestamp_s,
            r.distance_m,
            r.velocity_mps,
            r.acceleration_mps2,
        ] {
            self.field(|s| num(s, x))?;
        }
        self.field(|s| id(s, r.leader_id))?;
        self.field(|s| num(s, r.leader_gap_m))?;
        self.field(|s| id(s, r.follower_id))?;
        self.field(|s| num(s, r.follower_gap_m))?;
        self.field(|s| num(s, r.fuel_rate_l_per_h))?;
        self.w.write_field(r.role.as_str())?;
        self.w.write_field(controller)?;
        self.field(|s| num(s, r.position_m))?;
        self.w.write_field(self.ring.as_bytes())?;
        // The controller's command and set point: empty where there is none (humans).
        for x in [r.v_cmd_mps, r.u_mps] {
            self.field(|s| {
                if !x.is_nan() {
                    num(s, x)
                }
            })?;
        }
        self.field(|s| {
            let _ = write!(s, "{lane}");
        })?;
        self.w.write_record(None::<&[u8]>)?;
        Ok(())
    }

    /// Flushes the rows and hands back the underlying writer.
    pub(crate) fn into_inner(self) -> std::io::Result<W> {
        self.w.into_inner().map_err(|e| e.into_error())
    }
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
            tr.ring_length_m = (!ring.is_nan()).then_some(ring);
            tr.open_road = tr.ring_length_m.is_none() && col.contains_key("lane");
            first = false;
        }
        let veh = ident("veh_id")?
            .ok_or_else(|| IoError::at(path, format!("line {line}, column `veh_id`: missing")))?;
        let lane = match get("lane").trim() {
            "" => 0,
            c => lane_of(c).ok_or_else(|| {
                IoError::at(
                    path,
                    format!("line {line}, column `lane`: `{c}` is not a lane (a whole number 0 to 65535)"),
                )
            })?,
        };
        let controller = match get("controller") {
            "" => 0,
            c => tr.intern_controller(c),
        };
        tr.push_in_lane(
            &Row {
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
                v_cmd_mps: number("v_cmd")?,
                u_mps: number("u")?,
            },
            lane,
        );
    }
    Ok(tr)
}
