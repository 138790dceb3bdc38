//! Lanes side by side (`road.lanes` > 1): each lane keeps the indices of its vehicles in
//! driving order, as SUMO's `MSLane` keeps its vehicles, and each vehicle's leader and
//! follower are found on its own lane and on the lanes beside it.
//!
//! The engine's arrays stay indexed by vehicle (a vehicle keeps its index while it drives,
//! whatever lane it is on); only these orders know who is behind whom. On a ring a lane's
//! order is by position folded onto `[0, L)`, so a vehicle that has overtaken many times on
//! another lane (its unwrapped position laps ahead) still slots in where it is.

/// No vehicle (an index where there is none).
pub const NONE: u32 = u32::MAX;

/// Each lane's vehicles in driving order, and each vehicle's lane, leader and follower.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneOrders {
    /// Per lane, vehicle indices from the furthest upstream to the front (by folded position
    /// on a ring).
    order: Vec<Vec<u32>>,
    /// Per lane, the positions (folded on a ring) of `order`'s vehicles as of the last
    /// [`LaneOrders::resort`], increasing.
    keys: Vec<Vec<f64>>,
    /// Per vehicle, its position folded onto the ring as of the last resort (its position
    /// on an open road), m.
    folded: Vec<f64>,
    /// Per vehicle, its lane (0 the rightmost).
    lane: Vec<u8>,
    /// Per vehicle, its leader on its own lane as of the last [`LaneOrders::sense`]
    /// ([`NONE`]: a free road ahead; on a ring a vehicle alone on its lane leads itself).
    leader: Vec<u32>,
    /// Per vehicle, its follower on its own lane as of the last sense ([`NONE`]: none).
    follower: Vec<u32>,
    /// The ring's circumference (None on an open road).
    ring_m: Option<f64>,
}

/// A vehicle's neighbours on a lane at a position: the nearest ahead and the nearest
/// behind (at the same position: behind).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Neighbours {
    /// The nearest vehicle ahead ([`NONE`]: none).
    pub leader: u32,
    /// The nearest vehicle behind ([`NONE`]: none).
    pub follower: u32,
}

impl LaneOrders {
    /// The orders of `lanes` lanes with vehicle `i` on lane `lane_of[i]` at `x_m[i]` (a ring
    /// of circumference `ring_m`, or an open road with None).
    pub fn new(lanes: usize, ring_m: Option<f64>, lane_of: Vec<u8>, x_m: &[f64]) -> LaneOrders {
        let mut o = LaneOrders {
            order: vec![Vec::new(); lanes],
            keys: vec![Vec::new(); lanes],
            leader: vec![NONE; lane_of.len()],
            follower: vec![NONE; lane_of.len()],
            folded: vec![0.0; lane_of.len()],
            lane: lane_of,
            ring_m,
        };
        for (i, &l) in o.lane.iter().enumerate() {
            o.order[l as usize].push(i as u32);
            o.keys[l as usize].push(0.0);
        }
        o.resort(x_m);
        o
    }

    /// The ring's circumference, m (None: an open road).
    pub fn ring_m(&self) -> Option<f64> {
        self.ring_m
    }

    /// Number of lanes.
    pub fn lanes(&self) -> usize {
        self.order.len()
    }

    /// Vehicle `i`'s lane.
    #[inline]
    pub fn lane_of(&self, i: usize) -> usize {
        self.lane[i] as usize
    }

    /// Every vehicle's lane, by index.
    pub fn lane_column(&self) -> &[u8] {
        &self.lane
    }

    /// Lane `l`'s vehicles from the furthest upstream to the front.
    pub fn order(&self, l: usize) -> &[u32] {
        &self.order[l]
    }

    /// Lane `l`'s positions (folded on a ring) of [`LaneOrders::order`]'s vehicles, as of
    /// the last sense.
    pub fn keys(&self, l: usize) -> &[f64] {
        &self.keys[l]
    }

    /// The neighbours on lane `l` of a position whose first vehicle ahead on `l` is the
    /// `k`-th of its order (`k` = the number at or behind; around the ring where there is one).
    #[inline]
    pub fn neighbours_at(&self, l: usize, k: usize) -> Neighbours {
        let ord = &self.order[l];
        let m = ord.len();
        if m == 0 {
            return Neighbours {
                leader: NONE,
                follower: NONE,
            };
        }
        match self.ring_m {
            Some(_) => Neighbours {
                leader: ord[k % m],
                follower: ord[(k + m - 1) % m],
            },
            None => Neighbours {
                leader: ord.get(k).copied().unwrap_or(NONE),
                follower: if k > 0 { ord[k - 1] } else { NONE },
            },
        }
    }

    /// Vehicle `i`'s leader on its own lane as of the last sense.
    #[inline]
    pub fn leader(&self, i: usize) -> Option<usize> {
        Some(self.leader[i])
            .filter(|&j| j != NONE)
            .map(|j| j as usize)
    }

    /// Vehicle `i`'s follower on its own lane as of the last sense.
    #[inline]
    pub fn follower(&self, i: usize) -> Option<usize> {
        Some(self.follower[i])
            .filter(|&j| j != NONE)
            .map(|j| j as usize)
    }

    /// Every vehicle's leader index ([`NONE`]: none).
    pub fn leader_column(&self) -> &[u32] {
        &self.leader
    }

    /// Every vehicle's follower index ([`NONE`]: none).
    pub fn follower_column(&self) -> &[u32] {
        &self.follower
    }

    /// The position lanes are ordered by: folded onto `[0, L)` on a ring.
    #[inline]
    pub fn key(&self, x_m: f64) -> f64 {
        fold(self.ring_m, x_m)
    }

    /// The bumper-to-bumper gap from vehicle `follow` to vehicle `lead` of length
    /// `len_lead_m` at their positions as of the last resort (around the ring ahead; a
    /// vehicle alone on a ring's lane leads itself), m: [`LaneOrders::gap_m`] without folding.
    #[inline]
    pub fn gap_between(&self, follow: usize, lead: usize, len_lead_m: f64) -> f64 {
        match self.ring_m {
            Some(l) if follow == lead => l - len_lead_m,
            Some(l) => ahead_on_ring(l, self.folded[follow], self.folded[lead]) - len_lead_m,
            None => self.folded[lead] - self.folded[follow] - len_lead_m,
        }
    }

    /// Vehicle `i`'s position as of the last resort, folded onto the ring, m.
    #[inline]
    pub fn folded_m(&self, i: usize) -> f64 {
        self.folded[i]
    }

    /// The bumper-to-bumper gap from a front bumper at `x_follow_m` to a leader whose
    /// front is at `x_lead_m` and whose length is `len_lead_m` (around the ring where
    /// there is one; a vehicle that is its own leader has the ring less its length).
    #[inline]
    pub fn gap_m(&self, x_follow_m: f64, x_lead_m: f64, len_lead_m: f64, same: bool) -> f64 {
        match self.ring_m {
            Some(l) if same => l - len_lead_m,
            Some(l) => {
                ahead_on_ring(l, fold(Some(l), x_follow_m), fold(Some(l), x_lead_m)) - len_lead_m
            }
            None => x_lead_m - x_follow_m - len_lead_m,
        }
    }

    /// Restores each lane's driving order after the vehicles moved (insertion sort: a lane
    /// is out of order only where a vehicle crossed a ring's seam or a collision let one
    /// pass another).
    pub fn resort(&mut self, x_m: &[f64]) {
        let ring = self.ring_m;
        for (ord, keys) in self.order.iter_mut().zip(&mut self.keys) {
            for (k, &i) in keys.iter_mut().zip(ord.iter()) {
                *k = fold(ring, x_m[i as usize]);
                self.folded[i as usize] = *k;
            }
            for k in 1..ord.len() {
                let (v, kv) = (ord[k], keys[k]);
                if keys[k - 1] <= kv {
                    continue;
                }
                let mut j = k;
                while j > 0 && keys[j - 1] > kv {
                    ord[j] = ord[j - 1];
                    keys[j] = keys[j - 1];
                    j -= 1;
                }
                ord[j] = v;
                keys[j] = kv;
            }
        }
    }

    /// Every vehicle's gap to its leader on its own lane and the leader's speed (a free
    /// road at an open road's front: an infinite gap and the vehicle's own speed); sets
    /// the leaders and followers.
    pub fn sense(
        &mut self,
        x_m: &[f64],
        v_mps: &[f64],
        length_m: &[f64],
        gap_m: &mut [f64],
        v_lead_mps: &mut [f64],
    ) {
        self.resort(x_m);
        let ring = self.ring_m;
        for (ord, keys) in self.order.iter().zip(&self.keys) {
            let m = ord.len();
            for k in 0..m {
                let i = ord[k] as usize;
                let next = if k + 1 < m {
                    Some(k + 1)
                } else if ring.is_some() {
                    Some(0)
                } else {
                    None
                };
                let prev = if k > 0 {
                    Some(ord[k - 1])
                } else if ring.is_some() {
                    Some(ord[m - 1])
                } else {
                    None
                };
                self.follower[i] = prev.unwrap_or(NONE);
                match next {
                    Some(kj) => {
                        let j = ord[kj] as usize;
                        self.leader[i] = j as u32;
                        gap_m[i] = match ring {
                            Some(l) if j == i => l - length_m[j],
                            Some(l) => ahead_on_ring(l, keys[k], keys[kj]) - length_m[j],
                            None => x_m[j] - x_m[i] - length_m[j],
                        };
                        v_lead_mps[i] = v_mps[j];
                    }
                    None => {
                        self.leader[i] = NONE;
                        gap_m[i] = f64::INFINITY;
                        v_lead_mps[i] = v_mps[i];
                    }
                }
            }
        }
    }

    /// The neighbours on lane `l` of a vehicle (not on it) at `x_m`: the first ahead and
    /// the last at or behind; around the ring where there is one.
    pub fn neighbours(&self, l: usize, x_m: f64) -> Neighbours {
        let ord = &self.order[l];
        if ord.is_empty() {
            return Neighbours {
                leader: NONE,
                follower: NONE,
            };
        }
        let p = self.key(x_m);
        self.neighbours_at(l, self.keys[l].partition_point(|&q| q <= p))
    }

    /// Vehicle `i`, at `x_m`, moves from its lane onto lane `to`.
    pub fn change_lane(&mut self, i: usize, to: usize, positions_m: &[f64]) {
        let from = self.lane[i] as usize;
        if let Some(k) = self.order[from].iter().position(|&j| j as usize == i) {
            self.order[from].remove(k);
            self.keys[from].remove(k);
        }
        self.insert_sorted(to, i as u32, self.key(positions_m[i]));
        self.lane[i] = to as u8;
    }

    /// Vehicle `i` at key `p` into lane `l`'s order.
    fn insert_sorted(&mut self, l: usize, i: u32, p: f64) {
        let k = self.keys[l].partition_point(|&q| q <= p);
        self.order[l].insert(k, i);
        self.keys[l].insert(k, p);
    }

    /// A vehicle enters at index `at` on lane `lane` at `x_m` (`positions_m` already holds
    /// it at `at`): every index from `at` on moves up by one.
    pub fn insert_vehicle(&mut self, at: usize, lane: usize, positions_m: &[f64]) {
        let at32 = at as u32;
        for ord in &mut self.order {
            for j in ord.iter_mut() {
                if *j >= at32 {
                    *j += 1;
                }
            }
        }
        for col in [&mut self.leader, &mut self.follower] {
            for j in col.iter_mut() {
                if *j != NONE && *j >= at32 {
                    *j += 1;
                }
            }
        }
        self.lane.insert(at, lane as u8);
        self.folded.insert(at, self.key(positions_m[at]));
        self.leader.insert(at, NONE);
        self.follower.insert(at, NONE);
        self.insert_sorted(lane, at32, self.key(positions_m[at]));
    }

    /// The vehicle at index `at` leaves: every index after it moves down by one.
    pub fn remove_vehicle(&mut self, at: usize) {
        let at32 = at as u32;
        let l = self.lane[at] as usize;
        if let Some(k) = self.order[l].iter().position(|&j| j == at32) {
            self.order[l].remove(k);
            self.keys[l].remove(k);
        }
        for ord in &mut self.order {
            for j in ord.iter_mut() {
                if *j > at32 {
                    *j -= 1;
                }
            }
        }
        self.lane.remove(at);
        self.folded.remove(at);
        self.leader.remove(at);
        self.follower.remove(at);
        for col in [&mut self.leader, &mut self.follower] {
            for j in col.iter_mut() {
                if *j == at32 {
                    *j = NONE;
                } else if *j != NONE && *j > at32 {
                    *j -= 1;
                }
            }
        }
    }
}

/// Position `x_m` folded onto `[0, L)` on a ring of `ring_m` (unchanged on an open road).
#[inline]
pub fn fold(ring_m: Option<f64>, x_m: f64) -> f64 {
    match ring_m {
        Some(l) => {
            // floor(x / l) by truncation (inline, where `f64::floor` is a libm call on the
            // baseline x86-64 target): the same value for every finite position.
            let q = x_m / l;
            let t = q as i64 as f64;
            let y = x_m - l * if t > q { t - 1.0 } else { t };
            if y >= l {
                y - l
            } else if y < 0.0 {
                y + l
            } else {
                y
            }
        }
        None => x_m,
    }
}

/// How far ahead folded position `to` is of folded position `from` on a ring of `l`, in [0, L).
#[inline]
fn ahead_on_ring(l: f64, from: f64, to: f64) -> f64 {
    let d = to - from;
    if d < 0.0 {
        d + l
    } else {
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_lane_senses_its_own_leader() {
        // Lane 0: vehicles 0 (x 0) and 2 (x 50); lane 1: vehicle 1 (x 20), 3 (x 60).
        let x = [0.0, 20.0, 50.0, 60.0];
        let v = [1.0, 2.0, 3.0, 4.0];
        let len = [5.0; 4];
        let mut o = LaneOrders::new(2, None, vec![0, 1, 0, 1], &x);
        let (mut g, mut vl) = ([0.0; 4], [0.0; 4]);
        o.sense(&x, &v, &len, &mut g, &mut vl);
        assert_eq!(g, [45.0, 35.0, f64::INFINITY, f64::INFINITY]);
        assert_eq!(vl, [3.0, 4.0, 3.0, 4.0]);
        assert_eq!(o.leader(0), Some(2));
        assert_eq!(o.follower(3), Some(1));
        assert_eq!(o.follower(0), None);
        let n = o.neighbours(1, 30.0);
        assert_eq!((n.leader, n.follower), (3, 1));
        let n = o.neighbours(1, 70.0);
        assert_eq!((n.leader, n.follower), (NONE, 3));
    }

    #[test]
    fn a_ring_lane_wraps_and_a_lone_vehicle_leads_itself() {
        let ring = 100.0;
        // Vehicle 1 has lapped: 230 folds to 30.
        let x = [10.0, 230.0, 80.0, 50.0];
        let v = [1.0, 2.0, 3.0, 4.0];
        let len = [4.0; 4];
        let mut o = LaneOrders::new(2, Some(ring), vec![0, 0, 0, 1], &x);
        assert_eq!(o.order(0), &[0, 1, 2]);
        let (mut g, mut vl) = ([0.0; 4], [0.0; 4]);
        o.sense(&x, &v, &len, &mut g, &mut vl);
        assert_eq!(g, [16.0, 46.0, 26.0, 96.0]);
        assert_eq!(vl, [2.0, 3.0, 1.0, 4.0]);
        let n = o.neighbours(0, 95.0);
        assert_eq!((n.leader, n.follower), (0, 2));
        // Vehicle 3 changes onto lane 0 between 1 (30) and 2 (80).
        o.change_lane(3, 0, &x);
        assert_eq!(o.order(0), &[0, 1, 3, 2]);
        assert!(o.order(1).is_empty());
        assert_eq!(o.lane_of(3), 0);
    }

    #[test]
    fn entering_and_leaving_shift_the_indices() {
        let mut x = vec![10.0, 20.0, 30.0];
        let mut o = LaneOrders::new(2, None, vec![0, 1, 0], &x);
        x.insert(0, 0.0);
        o.insert_vehicle(0, 1, &x);
        assert_eq!(o.order(0), &[1, 3]);
        assert_eq!(o.order(1), &[0, 2]);
        o.remove_vehicle(3);
        x.remove(3);
        assert_eq!(o.order(0), &[1]);
        assert_eq!(o.lane_column(), &[1, 0, 1]);
        // Out of order after a move: resorted.
        x[2] = 5.0;
        o.resort(&x);
        assert_eq!(o.order(1), &[0, 2]);
        x[0] = 6.0;
        o.resort(&x);
        assert_eq!(o.order(1), &[2, 0]);
    }
}
