//! Trajectories: per-vehicle samples over time, in the columns of the Arizona
//! ring data set (models.md), for simulated runs and recorded files alike.

pub use crate::vehicle::Role;

/// Column names, in file order (data set names, then stopgo's own; `lane` last, so the
/// columns before it keep their places).
pub const COLUMNS: [&str; 19] = [
    "exp_id",
    "veh_id",
    "length",
    "timestamp",
    "cam_distance",
    "cam_velocity",
    "cam_acceleration",
    "leader_id",
    "cam_leader_gap",
    "follower_id",
    "cam_follower_gap",
    "obd_fuel_rate",
    "role",
    "controller",
    "ring_position",
    "ring_length",
    "v_cmd",
    "u",
    "lane",
];

/// A trajectory table, column by column. Missing values are NaN / None.
/// Two tables are equal when every column holds the same bits (NaN equals NaN).
#[derive(Debug, Clone, Default)]
pub struct Trajectory {
    /// Experiment (run) identifier, one per table.
    pub exp_id: String,
    /// Ring circumference in m, where known (None on an open road).
    pub ring_length_m: Option<f64>,
    /// Vehicle id.
    pub veh_id: Vec<u32>,
    /// Vehicle length in m.
    pub length_m: Vec<f64>,
    /// Time in s.
    pub timestamp_s: Vec<f64>,
    /// Distance travelled from the ring's origin in m, unwrapped (cam_distance): vehicles start at
    /// different values, as in the data set.
    pub distance_m: Vec<f64>,
    /// Speed in m/s.
    pub velocity_mps: Vec<f64>,
    /// Acceleration in m/s^2.
    pub acceleration_mps2: Vec<f64>,
    /// Leader's id.
    pub leader_id: Vec<Option<u32>>,
    /// Bumper-to-bumper gap to the leader in m.
    pub leader_gap_m: Vec<f64>,
    /// Follower's id.
    pub follower_id: Vec<Option<u32>>,
    /// Bumper-to-bumper gap to the follower in m.
    pub follower_gap_m: Vec<f64>,
    /// Fuel rate in l/h (obd_fuel_rate).
    pub fuel_rate_l_per_h: Vec<f64>,
    /// Role of the vehicle.
    pub role: Vec<Role>,
    /// Index into `controller_names` of the active controller ("human" when manual).
    pub controller: Vec<u16>,
    /// Names of the controllers that appear.
    pub controller_names: Vec<String>,
    /// Position on the road in m, in [0, L) on a ring (NaN where unknown).
    pub position_m: Vec<f64>,
    /// The AV controller's commanded velocity in m/s (`v_cmd`; NaN for humans and manual driving).
    pub v_cmd_mps: Vec<f64>,
    /// The AV controller's set point U in m/s (`u`; NaN for humans, manual driving, or a law without one).
    pub u_mps: Vec<f64>,
    /// Lane of each row, 0 the one lane of stopgo's roads (`lane`; 0 where a file has none).
    pub lane: Vec<u16>,
    /// The data is of an open road: recorded on one, or a stopgo file with a `lane` column
    /// and no ring length (a file of the data set's schema alone is taken as a ring's).
    pub open_road: bool,
}

impl PartialEq for Trajectory {
    fn eq(&self, o: &Self) -> bool {
        let same = |a: &[f64], b: &[f64]| {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        };
        self.exp_id == o.exp_id
            && self.ring_length_m.map(f64::to_bits) == o.ring_length_m.map(f64::to_bits)
            && self.veh_id == o.veh_id
            && same(&self.length_m, &o.length_m)
            && same(&self.timestamp_s, &o.timestamp_s)
            && same(&self.distance_m, &o.distance_m)
            && same(&self.velocity_mps, &o.velocity_mps)
            && same(&self.acceleration_mps2, &o.acceleration_mps2)
            && self.leader_id == o.leader_id
            && same(&self.leader_gap_m, &o.leader_gap_m)
            && self.follower_id == o.follower_id
            && same(&self.follower_gap_m, &o.follower_gap_m)
            && same(&self.fuel_rate_l_per_h, &o.fuel_rate_l_per_h)
            && self.role == o.role
            && self.controller == o.controller
            && self.controller_names == o.controller_names
            && same(&self.position_m, &o.position_m)
            && same(&self.v_cmd_mps, &o.v_cmd_mps)
            && same(&self.u_mps, &o.u_mps)
            && self.lane == o.lane
    }
}

impl Trajectory {
    /// An empty table.
    pub fn new(exp_id: &str, ring_length_m: Option<f64>) -> Self {
        Self {
            exp_id: exp_id.to_string(),
            ring_length_m,
            controller_names: vec!["human".into()],
            ..Default::default()
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.veh_id.len()
    }

    /// True when there are no rows.
    pub fn is_empty(&self) -> bool {
        self.veh_id.is_empty()
    }

    /// Reserves room for `rows` more rows.
    pub fn reserve(&mut self, rows: usize) {
        self.veh_id.reserve(rows);
        self.length_m.reserve(rows);
        self.timestamp_s.reserve(rows);
        self.distance_m.reserve(rows);
        self.velocity_mps.reserve(rows);
        self.acceleration_mps2.reserve(rows);
        self.leader_id.reserve(rows);
        self.leader_gap_m.reserve(rows);
        self.follower_id.reserve(rows);
        self.follower_gap_m.reserve(rows);
        self.fuel_rate_l_per_h.reserve(rows);
        self.role.reserve(rows);
        self.controller.reserve(rows);
        self.position_m.reserve(rows);
        self.v_cmd_mps.reserve(rows);
        self.u_mps.reserve(rows);
        self.lane.reserve(rows);
    }

    /// The index of a controller name, added if new.
    pub fn intern_controller(&mut self, name: &str) -> u16 {
        if let Some(k) = self.controller_names.iter().position(|c| c == name) {
            return k as u16;
        }
        self.controller_names.push(name.to_string());
        (self.controller_names.len() - 1) as u16
    }

    /// Appends one row, in lane 0.
    pub fn push(&mut self, r: &Row) {
        self.push_in_lane(r, 0);
    }

    /// Appends one row in `lane`.
    pub fn push_in_lane(&mut self, r: &Row, lane: u16) {
        self.lane.push(lane);
        self.veh_id.push(r.veh_id);
        self.length_m.push(r.length_m);
        self.timestamp_s.push(r.timestamp_s);
        self.distance_m.push(r.distance_m);
        self.velocity_mps.push(r.velocity_mps);
        self.acceleration_mps2.push(r.acceleration_mps2);
        self.leader_id.push(r.leader_id);
        self.leader_gap_m.push(r.leader_gap_m);
        self.follower_id.push(r.follower_id);
        self.follower_gap_m.push(r.follower_gap_m);
        self.fuel_rate_l_per_h.push(r.fuel_rate_l_per_h);
        self.role.push(r.role);
        self.controller.push(r.controller);
        self.position_m.push(r.position_m);
        self.v_cmd_mps.push(r.v_cmd_mps);
        self.u_mps.push(r.u_mps);
    }

    /// The row at `k`.
    pub fn row(&self, k: usize) -> Row {
        Row {
            veh_id: self.veh_id[k],
            length_m: self.length_m[k],
            timestamp_s: self.timestamp_s[k],
            distance_m: self.distance_m[k],
            velocity_mps: self.velocity_mps[k],
            acceleration_mps2: self.acceleration_mps2[k],
            leader_id: self.leader_id[k],
            leader_gap_m: self.leader_gap_m[k],
            follower_id: self.follower_id[k],
            follower_gap_m: self.follower_gap_m[k],
            fuel_rate_l_per_h: self.fuel_rate_l_per_h[k],
            role: self.role[k],
            controller: self.controller[k],
            position_m: self.position_m[k],
            v_cmd_mps: self.v_cmd_mps[k],
            u_mps: self.u_mps[k],
        }
    }

    /// The lane of row `k` (0 where none was recorded).
    pub fn lane(&self, k: usize) -> u16 {
        self.lane.get(k).copied().unwrap_or(0)
    }

    /// The distinct vehicle ids, in order of first appearance.
    pub fn vehicle_ids(&self) -> Vec<u32> {
        let mut seen = std::collections::BTreeSet::new();
        let mut out = Vec::new();
        for &id in &self.veh_id {
            if seen.insert(id) {
                out.push(id);
            }
        }
        out
    }
}

/// One row of a trajectory.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// Vehicle id.
    pub veh_id: u32,
    /// Length in m.
    pub length_m: f64,
    /// Time in s.
    pub timestamp_s: f64,
    /// Distance from the ring's origin in m, unwrapped (cam_distance).
    pub distance_m: f64,
    /// Speed in m/s.
    pub velocity_mps: f64,
    /// Acceleration in m/s^2.
    pub acceleration_mps2: f64,
    /// Leader id.
    pub leader_id: Option<u32>,
    /// Gap to leader in m.
    pub leader_gap_m: f64,
    /// Follower id.
    pub follower_id: Option<u32>,
    /// Gap to follower in m.
    pub follower_gap_m: f64,
    /// Fuel rate in l/h.
    pub fuel_rate_l_per_h: f64,
    /// Role.
    pub role: Role,
    /// Controller index.
    pub controller: u16,
    /// Position on the road in m.
    pub position_m: f64,
    /// Commanded velocity of the AV's controller in m/s (NaN without one).
    pub v_cmd_mps: f64,
    /// Set point U of the AV's controller in m/s (NaN without one).
    pub u_mps: f64,
}
