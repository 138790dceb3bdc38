//! Roads: the geometry the engine moves vehicles on.
//!
//! A road is a closed ring (its end wraps to its start) or an open road (its end is a
//! free outflow, its start takes the scenario's inflow), of one lane or of several side
//! by side (`road.lanes`, [`multilane`]). The engine asks the road for each vehicle's
//! leader and gap, so the ring and the open road are one engine. On one lane, vehicles
//! are kept in driving order, index 0 the one furthest upstream; on several, each lane
//! keeps its vehicles' indices in driving order ([`multilane::LaneOrders`]).
//! A one-lane road may be cut into a chain of named lanes ([`lanes`]), each with its end.

pub mod lanes;
pub mod multilane;

use serde::{Deserialize, Serialize};

/// A road type.
///
/// Read and written through [`RoadToml`], a plain table, so a bad value is
/// reported at its own field (`road.length_m`), not at `road`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(from = "RoadToml", into = "RoadToml")]
pub enum Road {
    /// A closed ring of circumference `length_m` (the paper: 260 m, one lane).
    Ring {
        /// Circumference at the lane centre in metres.
        length_m: f64,
        /// Lanes side by side (1 to [`MAX_LANES`]; lane 0 the rightmost).
        lanes: u32,
    },
    /// A single-lane straight road of `length_m`: vehicles enter at 0 (the scenario's
    /// `[inflow]`) and leave when their front passes `length_m` (free outflow). The
    /// first vehicle has no leader: it sees a free road (an infinite gap, a leader at
    /// its own speed).
    Open {
        /// Length of the lane in metres.
        length_m: f64,
        /// Lanes side by side (1 to [`MAX_LANES`]; lane 0 the rightmost).
        lanes: u32,
    },
}

/// The most lanes a road may have side by side.
pub const MAX_LANES: u32 = 16;

/// The kinds of road (`road.kind`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RoadKind {
    /// A single-lane closed ring.
    Ring,
    /// A single-lane straight road with a free outflow at its end.
    Open,
}

/// The `[road]` table as written in a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoadToml {
    /// The kind of road.
    pub kind: RoadKind,
    /// Circumference (ring) or length (open road) at the lane centre in metres.
    pub length_m: f64,
    /// Lanes side by side (default 1; checked to be 1 to [`MAX_LANES`] at validation).
    #[serde(default = "one_lane", skip_serializing_if = "is_one_lane")]
    pub lanes: i64,
}

fn one_lane() -> i64 {
    1
}
fn is_one_lane(n: &i64) -> bool {
    *n == 1
}

impl From<RoadToml> for Road {
    fn from(r: RoadToml) -> Self {
        // Out of range stays out of range (validation names it): below 1 as 0.
        let lanes = r.lanes.clamp(0, u32::MAX as i64) as u32;
        match r.kind {
            RoadKind::Ring => Road::Ring {
                length_m: r.length_m,
                lanes,
            },
            RoadKind::Open => Road::Open {
                length_m: r.length_m,
                lanes,
            },
        }
    }
}

impl From<Road> for RoadToml {
    fn from(r: Road) -> Self {
        match r {
            Road::Ring { length_m, lanes } => RoadToml {
                kind: RoadKind::Ring,
                length_m,
                lanes: lanes as i64,
            },
            Road::Open { length_m, lanes } => RoadToml {
                kind: RoadKind::Open,
                length_m,
                lanes: lanes as i64,
            },
        }
    }
}

impl Default for Road {
    fn default() -> Self {
        Road::ring(260.0)
    }
}

impl Road {
    /// A one-lane ring of circumference `length_m`.
    pub fn ring(length_m: f64) -> Road {
        Road::Ring { length_m, lanes: 1 }
    }

    /// A one-lane open road of `length_m`.
    pub fn open(length_m: f64) -> Road {
        Road::Open { length_m, lanes: 1 }
    }

    /// The same road with `lanes` lanes side by side.
    pub fn with_lanes(self, lanes: u32) -> Road {
        match self {
            Road::Ring { length_m, .. } => Road::Ring { length_m, lanes },
            Road::Open { length_m, .. } => Road::Open { length_m, lanes },
        }
    }

    /// Lanes side by side.
    pub fn lanes(&self) -> u32 {
        match *self {
            Road::Ring { lanes, .. } | Road::Open { lanes, .. } => lanes,
        }
    }

    /// True for a road of more than one lane side by side.
    pub fn is_multilane(&self) -> bool {
        self.lanes() > 1
    }

    /// Length of the road in metres.
    pub fn length_m(&self) -> f64 {
        match *self {
            Road::Ring { length_m, .. } | Road::Open { length_m, .. } => length_m,
        }
    }

    /// True for a ring (the end wraps to the start).
    pub fn is_ring(&self) -> bool {
        matches!(self, Road::Ring { .. })
    }

    /// What the last vehicle's leader is offset by, m: the ring's length (its leader is
    /// vehicle 0, a lap ahead), or infinity on an open road (no leader: a free road).
    #[inline]
    pub fn seam_m(&self) -> f64 {
        match *self {
            Road::Ring { length_m, .. } => length_m,
            Road::Open { .. } => f64::INFINITY,
        }
    }

    /// Index of vehicle `i`'s leader, for vehicles indexed in driving order.
    #[inline]
    pub fn leader_of(&self, i: usize, n: usize) -> Option<usize> {
        match self {
            Road::Ring { .. } => Some(if i + 1 == n { 0 } else { i + 1 }),
            Road::Open { .. } => (i + 1 < n).then_some(i + 1),
        }
    }

    /// Index of vehicle `i`'s follower, for vehicles indexed in driving order.
    #[inline]
    pub fn follower_of(&self, i: usize, n: usize) -> Option<usize> {
        match self {
            Road::Ring { .. } => Some(if i == 0 { n - 1 } else { i - 1 }),
            Road::Open { .. } => i.checked_sub(1),
        }
    }

    /// Bumper-to-bumper gap in front of every vehicle, and its leader's speed.
    ///
    /// `x_m` are positions (front bumper, unwrapped distance along the road)
    /// in driving order: `x[0] < x[1] < ... < x[n-1] < x[0] + L` on a ring.
    #[inline]
    pub fn compute_gaps(
        &self,
        x_m: &[f64],
        v_mps: &[f64],
        length_m: &[f64],
        gap_m: &mut [f64],
        v_lead_mps: &mut [f64],
    ) {
        let n = x_m.len();
        if n == 0 {
            return;
        }
        for i in 0..n - 1 {
            gap_m[i] = x_m[i + 1] - x_m[i] - length_m[i + 1];
            v_lead_mps[i] = v_mps[i + 1];
        }
        match *self {
            Road::Ring { length_m: ring, .. } => {
                gap_m[n - 1] = x_m[0] + ring - x_m[n - 1] - length_m[0];
                v_lead_mps[n - 1] = v_mps[0];
            }
            Road::Open { .. } => {
                gap_m[n - 1] = f64::INFINITY;
                v_lead_mps[n - 1] = v_mps[n - 1];
            }
        }
    }

    /// Position `x_m` folded onto the road, in `[0, L)` on a ring (as it is on an open road).
    pub fn wrap(&self, x_m: f64) -> f64 {
        match *self {
            Road::Ring { length_m, .. } => x_m.rem_euclid(length_m),
            Road::Open { .. } => x_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ring_gaps_wrap_around() {
        let road = Road::ring(100.0);
        let x = [0.0, 30.0, 60.0];
        let v = [1.0, 2.0, 3.0];
        let len = [5.0, 4.0, 3.0];
        let mut g = [0.0; 3];
        let mut vl = [0.0; 3];
        road.compute_gaps(&x, &v, &len, &mut g, &mut vl);
        assert_eq!(g, [26.0, 27.0, 35.0]);
        assert_eq!(vl, [2.0, 3.0, 1.0]);
        assert_eq!(road.leader_of(2, 3), Some(0));
        assert_eq!(road.follower_of(0, 3), Some(2));
        assert_eq!(road.wrap(250.0), 50.0);
    }

    #[test]
    fn the_open_roads_first_vehicle_sees_a_free_road() {
        let road = Road::open(100.0);
        let x = [0.0, 30.0, 60.0];
        let v = [1.0, 2.0, 3.0];
        let len = [5.0, 4.0, 3.0];
        let mut g = [0.0; 3];
        let mut vl = [0.0; 3];
        road.compute_gaps(&x, &v, &len, &mut g, &mut vl);
        assert_eq!(g, [26.0, 27.0, f64::INFINITY]);
        assert_eq!(vl, [2.0, 3.0, 3.0]);
        assert_eq!(road.leader_of(2, 3), None);
        assert_eq!(road.leader_of(1, 3), Some(2));
        assert_eq!(road.follower_of(0, 3), None);
        assert_eq!(road.wrap(250.0), 250.0);
        assert!(!road.is_ring() && Road::default().is_ring());
    }
}
