//! Several lanes side by side (`road.lanes` > 1): lane drops (`[[lane_drops]]`), the
//! lane-changing models (`[lane_change]`, `av.lane_change`), and where the vehicles on
//! the road at the start are placed (docs/roads.md).

use super::{Scenario, StartKind};
use crate::behaviour::lane_change::LaneChangeSpec;
use crate::network::MAX_LANES;
use serde::{Deserialize, Serialize};

/// A lane that ends (`[[lane_drops]]`): its vehicles must change to the lane beside it
/// before `at_m`, where it stops as a wall (a stopped obstacle its drivers see ahead).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaneDropSpec {
    /// The lane that ends (0 the rightmost), the outermost of the lanes there.
    pub lane: i64,
    /// Where it ends, m from the road's start.
    pub at_m: f64,
    /// How far before its end its drivers must leave it (mandatory changes), m.
    #[serde(default = "default_merge_zone_m")]
    pub merge_zone_m: f64,
}

fn default_merge_zone_m() -> f64 {
    300.0
}

/// An on-ramp (`[[on_ramps]]`): an acceleration lane beside the road from `at_m` to
/// `at_m + length_m`, fed by a demand of its own; its drivers must change onto the road
/// before it ends (mandatory changes along all of it), where it stops as a wall.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OnRampSpec {
    /// The acceleration lane (0 the rightmost; the outermost lane), one of `road.lanes`.
    #[serde(default)]
    pub lane: i64,
    /// Where it starts, m from the road's start (its vehicles enter here).
    pub at_m: f64,
    /// Its length, m.
    pub length_m: f64,
    /// Its demand, veh/h (arrivals as the road's `[inflow]`: regular or Poisson, the same
    /// vehicles).
    pub demand_veh_per_h: f64,
    /// The share of its arrivals that are AVs, in [0, 1] (None: `inflow.av_share`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub av_share: Option<f64>,
    /// The most speed its vehicles enter with, m/s (None: `inflow.depart_speed_mps`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depart_speed_mps: Option<f64>,
}

/// An off-ramp (`[[off_ramps]]`): a share of the arriving vehicles is bound for it; they
/// make for its lane in the `warning_m` before it (mandatory changes) and leave the road
/// where their front passes `at_m` on that lane (one that misses it drives on).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OffRampSpec {
    /// The lane it leaves from (0 the rightmost; the outermost lane there).
    #[serde(default)]
    pub lane: i64,
    /// Where it leaves, m from the road's start.
    pub at_m: f64,
    /// The share of the arriving vehicles bound for it, in [0, 1].
    pub share: f64,
    /// How far before it its vehicles must make for its lane, m.
    #[serde(default = "default_warning_m")]
    pub warning_m: f64,
}

fn default_warning_m() -> f64 {
    1000.0
}

/// Where each lane starts, m (0: at the road's start; an on-ramp's lane at the ramp).
pub fn lane_starts_m(lanes: usize, ramps: &[OnRampSpec]) -> Vec<f64> {
    let mut starts = vec![0.0; lanes];
    for r in ramps {
        if let Some(s) = starts.get_mut(r.lane.max(0) as usize) {
            *s = r.at_m;
        }
    }
    starts
}

type FieldError = (String, String);

/// Lane `lane` is one of a road's `lanes` (the error at `field` otherwise).
fn lane_exists(field: &str, lane: i64, lanes: usize) -> Result<(), FieldError> {
    if (0..lanes as i64).contains(&lane) {
        return Ok(());
    }
    Err((
        field.to_string(),
        format!(
            "lane {lane} does not exist: the road has {lanes} lane{} (0 to {})",
            if lanes == 1 { "" } else { "s" },
            lanes.saturating_sub(1)
        ),
    ))
}

/// Where each lane ends, m (infinity: it goes on), for a road of `lanes` lanes.
pub fn lane_ends_m(lanes: usize, drops: &[LaneDropSpec], ramps: &[OnRampSpec]) -> Vec<f64> {
    let mut ends = vec![f64::INFINITY; lanes];
    let all = drops
        .iter()
        .map(|d| (d.lane, d.at_m))
        .chain(ramps.iter().map(|r| (r.lane, r.at_m + r.length_m)));
    for (lane, at) in all {
        if let Some(e) = ends.get_mut(lane.max(0) as usize) {
            *e = e.min(at);
        }
    }
    ends
}

/// Checks the road's lane count and everything that depends on it.
pub fn validate(sc: &Scenario) -> Result<(), FieldError> {
    let err = |f: &str, m: String| Err((f.to_string(), m));
    let lanes = sc.road.lanes();
    if !(1..=MAX_LANES).contains(&lanes) {
        return err(
            "road.lanes",
            format!("must be 1 to {MAX_LANES}, got {lanes}"),
        );
    }
    let groups = sc
        .human
        .groups
        .iter()
        .enumerate()
        .map(|(k, g)| (format!("human.groups[{k}].lane_change"), &g.lane_change));
    let all = [
        ("lane_change".to_string(), &sc.lane_change),
        ("av.lane_change".to_string(), &sc.av.lane_change),
    ]
    .into_iter()
    .chain(groups);
    for (at, lc) in all {
        if let Some(lc) = lc {
            lc.validate().map_err(|(f, m)| {
                (
                    format!("{at}.{f}"),
                    format!(
                        "{m} (model {}, known models: {})",
                        lc.name(),
                        LaneChangeSpec::names_joined()
                    ),
                )
            })?;
        }
    }
    let length = sc.road.length_m();
    let mut open = vec![true; lanes as usize];
    let mut drops: Vec<(usize, &LaneDropSpec)> = sc.lane_drops.iter().enumerate().collect();
    drops.sort_by(|a, b| a.1.at_m.total_cmp(&b.1.at_m));
    for (k, d) in drops {
        let f = |name: &str| format!("lane_drops[{k}].{name}");
        if sc.road.is_ring() {
            return err(
                &f("lane"),
                "a lane drop ends a lane of an open road (road.kind = \"open\"); a ring's lanes go round".into(),
            );
        }
        lane_exists(&f("lane"), d.lane, lanes as usize)?;
        if !(d.at_m.is_finite() && d.at_m > 0.0 && d.at_m < length) {
            return err(
                &f("at_m"),
                format!(
                    "must be on the road (above 0 and below road.length_m = {} m), got {}",
                    crate::error::show_number(length),
                    d.at_m
                ),
            );
        }
        if !(d.merge_zone_m.is_finite() && d.merge_zone_m > 0.0) {
            return err(
                &f("merge_zone_m"),
                format!("must be a finite number above 0, got {}", d.merge_zone_m),
            );
        }
        let l = d.lane as usize;
        if !open[l] {
            return err(&f("lane"), format!("lane {l} has ended already"));
        }
        let first = open.iter().position(|&o| o);
        let last = open.iter().rposition(|&o| o);
        if first == last {
            return err(
                &f("lane"),
                format!("lane {l} is the last lane left there: a road needs one lane"),
            );
        }
        if Some(l) != first && Some(l) != last {
            return err(
                &f("lane"),
                format!(
                    "lane {l} is between others there: only the outermost lane ({} or {}) can end",
                    first.unwrap_or(0),
                    last.unwrap_or(0)
                ),
            );
        }
        open[l] = false;
    }
    for (k, r) in sc.on_ramps.iter().enumerate() {
        let f = |name: &str| format!("on_ramps[{k}].{name}");
        if sc.road.is_ring() {
            return err(
                &f("at_m"),
                "an on-ramp joins an open road (road.kind = \"open\"); a ring has no ramps".into(),
            );
        }
        if lanes < 2 {
            return err(
                "road.lanes",
                format!("an on-ramp is a lane beside the road: give road.lanes of at least 2 (the ramp's lane and the road's), got {lanes}"),
            );
        }
        lane_exists(&f("lane"), r.lane, lanes as usize)?;
        if r.lane != 0 && r.lane != lanes as i64 - 1 {
            return err(
                &f("lane"),
                format!(
                    "an on-ramp's lane is an outermost one (0 or {}), got {}",
                    lanes - 1,
                    r.lane
                ),
            );
        }
        if sc.lane_drops.iter().any(|d| d.lane == r.lane)
            || sc.on_ramps[..k].iter().any(|o| o.lane == r.lane)
        {
            return err(
                &f("lane"),
                format!("lane {} already ends at another drop or ramp", r.lane),
            );
        }
        if !(r.length_m.is_finite() && r.length_m > 0.0) {
            return err(
                &f("length_m"),
                format!("must be a finite number above 0, got {}", r.length_m),
            );
        }
        if !(r.at_m.is_finite() && r.at_m > 0.0 && r.at_m + r.length_m < length) {
            return err(
                &f("at_m"),
                format!(
                    "the ramp ({} to {} m) must lie on the road (above 0 and below road.length_m = {} m)",
                    r.at_m,
                    r.at_m + r.length_m,
                    crate::error::show_number(length)
                ),
            );
        }
        if !(r.demand_veh_per_h.is_finite() && r.demand_veh_per_h >= 0.0) {
            return err(
                &f("demand_veh_per_h"),
                format!(
                    "must be a finite number at least 0, got {}",
                    r.demand_veh_per_h
                ),
            );
        }
        if let Some(a) = r.av_share {
            if !(a.is_finite() && (0.0..=1.0).contains(&a)) {
                return err(&f("av_share"), format!("must be in [0, 1], got {a}"));
            }
            if a > 0.0
                && sc
                    .inflow
                    .as_ref()
                    .is_some_and(|i| i.av_controller.is_none())
            {
                return err(
                    &f("av_share"),
                    "its AVs take inflow.av_controller: give it (e.g. { kind = \"follower-stopper\" })".into(),
                );
            }
        }
        if let Some(v) = r.depart_speed_mps {
            if !(v.is_finite() && v >= 0.0) {
                return err(
                    &f("depart_speed_mps"),
                    format!("must be finite and >= 0 m/s, got {v}"),
                );
            }
        }
        if sc.inflow.is_none() {
            return err(
                &f("demand_veh_per_h"),
                "an on-ramp's vehicles are the road's arrivals: give [inflow] (its vehicles and arrivals)".into(),
            );
        }
        if lane_ends_m(lanes as usize, &sc.lane_drops, &[])
            .iter()
            .filter(|e| e.is_infinite())
            .count()
            < 2
        {
            return err(
                &f("lane"),
                "the road needs a lane that goes on beside the ramp".into(),
            );
        }
    }
    let mut share_sum = 0.0;
    for (k, r) in sc.off_ramps.iter().enumerate() {
        let f = |name: &str| format!("off_ramps[{k}].{name}");
        if sc.road.is_ring() {
            return err(
                &f("at_m"),
                "an off-ramp leaves an open road (road.kind = \"open\"); a ring has no ramps"
                    .into(),
            );
        }
        if !(r.share.is_finite() && (0.0..=1.0).contains(&r.share)) {
            return err(&f("share"), format!("must be in [0, 1], got {}", r.share));
        }
        share_sum += r.share;
        if share_sum > 1.0 + 1e-12 {
            return err(
                &f("share"),
                format!("the off-ramps' shares add up to {share_sum}, more than 1"),
            );
        }
        lane_exists(&f("lane"), r.lane, lanes as usize)?;
        if !(r.at_m.is_finite() && r.at_m > 0.0 && r.at_m < length) {
            return err(
                &f("at_m"),
                format!(
                    "must be on the road (above 0 and below road.length_m = {} m), got {}",
                    crate::error::show_number(length),
                    r.at_m
                ),
            );
        }
        if !(r.warning_m.is_finite() && r.warning_m > 0.0) {
            return err(
                &f("warning_m"),
                format!("must be a finite number above 0, got {}", r.warning_m),
            );
        }
        let ends = lane_ends_m(lanes as usize, &sc.lane_drops, &sc.on_ramps);
        let starts = lane_starts_m(lanes as usize, &sc.on_ramps);
        let l = r.lane as usize;
        if ends[l] <= r.at_m || starts[l] > 0.0 {
            return err(
                &f("lane"),
                format!("lane {l} is not there all the way to the off-ramp at {} m (it ends, or is an on-ramp's)", r.at_m),
            );
        }
        if sc.inflow.is_none() {
            return err(
                &f("share"),
                "an off-ramp's vehicles are the road's arrivals: give [inflow]".into(),
            );
        }
    }
    if lanes == 1 {
        if let Some(i) = sc
            .vehicles
            .lanes
            .as_ref()
            .and_then(|l| l.iter().position(|&l| l != 0))
        {
            return err(
                &format!("vehicles.lanes[{i}]"),
                "the road has one lane (lane 0): give road.lanes".into(),
            );
        }
        return Ok(());
    }
    if sc.leader.is_some() {
        return err(
            "leader",
            "a recorded leader leads a one-lane road (give road.lanes = 1)".into(),
        );
    }
    if !sc.lanes.is_empty() {
        return err(
            "lanes",
            "a chain of named lanes ([[lanes]]) is for a one-lane road (give road.lanes = 1)"
                .into(),
        );
    }
    let v = &sc.vehicles;
    if v.perturbation_m != 0.0 {
        return err(
            "vehicles.perturbation_m",
            "moves vehicle 1 on a one-lane road; on several lanes give start = \"explicit\"".into(),
        );
    }
    if v.start == StartKind::Platoon {
        return err(
            "vehicles.start",
            "a platoon starts behind a recorded leader on a one-lane road".into(),
        );
    }
    let lengths = sc.lengths_m();
    let (lane_of, x) = start_lanes(sc)?;
    // Each lane's vehicles must have room: gaps above 0 along each lane.
    let ring = sc.road.is_ring().then_some(length);
    for l in 0..lanes as usize {
        let mut on: Vec<usize> = (0..v.count).filter(|&i| lane_of[i] as usize == l).collect();
        on.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
        for (k, &i) in on.iter().enumerate() {
            let next = match (on.get(k + 1), ring) {
                (Some(&j), _) => Some((j, x[j])),
                (None, Some(r)) if on.len() > 1 => Some((on[0], x[on[0]] + r)),
                _ => None,
            };
            if let Some((j, xj)) = next {
                let gap = xj - x[i] - lengths[j];
                if gap <= 0.0 {
                    let field = if v.start == StartKind::Explicit {
                        format!("vehicles.positions_m[{i}]")
                    } else {
                        "road.length_m".to_string()
                    };
                    return err(
                        &field,
                        format!(
                            "vehicle {} overlaps vehicle {} ahead of it on lane {l} (gap {gap:.3} m)",
                            i + 1,
                            j + 1
                        ),
                    );
                }
            }
        }
        if let Some(&i) = on.last() {
            let end = lane_ends_m(lanes as usize, &sc.lane_drops, &sc.on_ramps)[l];
            if x[i] >= end {
                return err(
                    &format!("vehicles.positions_m[{i}]"),
                    format!(
                        "vehicle {} starts beyond the end of lane {l} ({end} m)",
                        i + 1
                    ),
                );
            }
        }
    }
    Ok(())
}

/// Each start vehicle's lane and front position on a road of several lanes: as given
/// (`start = "explicit"`, `vehicles.lanes`), or spread evenly, vehicle `i` on the `i`-th
/// lane (cyclically) of those that go on to the road's end, each lane's vehicles equally
/// spaced over the road, the lanes staggered.
pub fn start_lanes(sc: &Scenario) -> Result<(Vec<u8>, Vec<f64>), FieldError> {
    let v = &sc.vehicles;
    let n = v.count;
    let lanes = sc.road.lanes() as usize;
    let length = sc.road.length_m();
    if v.start == StartKind::Explicit {
        let Some(lane_of) = &v.lanes else {
            return Err((
                "vehicles.lanes".into(),
                format!("required with start = \"explicit\" on {lanes} lanes: a lane per vehicle"),
            ));
        };
        if lane_of.len() != n {
            return Err((
                "vehicles.lanes".into(),
                format!("has {} entries for {n} vehicles", lane_of.len()),
            ));
        }
        for (i, &l) in lane_of.iter().enumerate() {
            lane_exists(&format!("vehicles.lanes[{i}]"), l as i64, lanes)?;
        }
        let s = v.speeds_mps.as_deref().unwrap_or_default();
        if s.len() != n {
            return Err((
                "vehicles.speeds_mps".into(),
                format!(
                    "required with start = \"explicit\": has {} entries for {n} vehicles",
                    s.len()
                ),
            ));
        }
        if let Some(i) = s.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
            return Err((
                format!("vehicles.speeds_mps[{i}]"),
                format!("must be >= 0, got {}", s[i]),
            ));
        }
        let x = v.positions_m.clone().unwrap_or_default();
        if x.len() != n {
            return Err((
                "vehicles.positions_m".into(),
                format!("has {} entries for {n} vehicles", x.len()),
            ));
        }
        if let Some(i) = x
            .iter()
            .position(|p| !(p.is_finite() && (0.0..length).contains(p)))
        {
            return Err((
                format!("vehicles.positions_m[{i}]"),
                format!(
                    "{} m is off the road (0 to {} m)",
                    x[i],
                    crate::error::show_number(length)
                ),
            ));
        }
        return Ok((lane_of.iter().map(|&l| l as u8).collect(), x));
    }
    if v.lanes.is_some() {
        return Err((
            "vehicles.lanes".into(),
            "needs start = \"explicit\" (with positions_m and speeds_mps)".into(),
        ));
    }
    let ends = lane_ends_m(lanes, &sc.lane_drops, &sc.on_ramps);
    let through: Vec<usize> = (0..lanes).filter(|&l| ends[l].is_infinite()).collect();
    let k = through.len().max(1);
    let mut lane_of = vec![0u8; n];
    let mut x = vec![0.0; n];
    for i in 0..n {
        let slot = i % k;
        let m = n / k + usize::from(slot < n % k);
        let spacing = length / m as f64;
        lane_of[i] = through.get(slot).copied().unwrap_or(0) as u8;
        x[i] = (i / k) as f64 * spacing + slot as f64 * spacing / k as f64;
    }
    Ok((lane_of, x))
}
