//! Calibration of human-driver models to recorded ring trajectories (docs/calibration.md).
//!
//! Each driver is simulated behind its recorded leader: from the recorded gap and
//! speed at the start of each stretch of complete samples, the model's acceleration
//! is integrated as the engine does (ballistic steps, speed kept >= 0) while the
//! leader drives as recorded (trapezoidal); a reaction time acts on what the driver saw
//! that long ago, interpolated between samples. The cost of a parameter set is the
//! spacing error plus the speed error, each a root mean square over the samples
//! relative to the recorded mean (`rmse(gap) / mean(gap) + rmse(v) / mean(v)`); a
//! simulated collision costs [`COLLISION_COST`]. Nelder-Mead (argmin) minimises it
//! over the logarithms of the free parameters (all positive), from the model's
//! defaults, per vehicle and pooled over the chosen vehicles.
#![warn(missing_docs)]

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use rayon::prelude::*;
use std::collections::HashMap;
use stopgo_core::behaviour::car_following::HumanModelSpec;
use stopgo_core::observe::trajectory::{Role, Trajectory};
use thiserror::Error;

/// The cost of a parameter set under which the simulated driver hits its leader.
pub const COLLISION_COST: f64 = 1e3;
/// Shortest stretch of complete samples that is fitted, s.
pub const MIN_STRETCH_S: f64 = 10.0;

/// Every error of the calibration; each names the input concerned.
#[derive(Debug, Error)]
pub enum CalibrateError {
    /// The trajectory does not hold what a fit needs.
    #[error("{0}")]
    Data(String),
    /// A parameter name or value is wrong.
    #[error("{0}")]
    Param(String),
    /// The optimiser failed.
    #[error("optimiser: {0}")]
    Optimiser(String),
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, CalibrateError>;

/// One stretch of a driver's record behind one leader: complete samples at equal steps.
#[derive(Debug, Clone, PartialEq)]
pub struct Stretch {
    /// Sample step, s.
    pub dt_s: f64,
    /// Recorded bumper-to-bumper gap to the leader, m.
    pub gap_m: Vec<f64>,
    /// Recorded own speed, m/s.
    pub v_mps: Vec<f64>,
    /// Recorded leader speed, m/s.
    pub v_lead_mps: Vec<f64>,
}

/// A driver's record: its id, its leader's and its stretches.
#[derive(Debug, Clone, PartialEq)]
pub struct DriverRecord {
    /// Vehicle id.
    pub id: u32,
    /// The leader's id (the one it follows most).
    pub leader_id: u32,
    /// The stretches of complete samples.
    pub stretches: Vec<Stretch>,
}

impl DriverRecord {
    /// Samples in all stretches.
    pub fn samples(&self) -> usize {
        self.stretches.iter().map(|s| s.gap_m.len()).sum()
    }
}

/// Cuts a trajectory into driver records: for each human vehicle (or each of `ids`),
/// the samples with a finite gap, speed and leader speed behind its most frequent
/// leader, in stretches of equal steps of at least [`MIN_STRETCH_S`]. `source` names
/// the data in errors.
pub fn driver_records(
    tr: &Trajectory,
    ids: Option<&[u32]>,
    source: &str,
) -> Result<Vec<DriverRecord>> {
    let bad = |m: String| CalibrateError::Data(format!("{source}: {m}"));
    if tr.is_empty() {
        return Err(bad("no rows".into()));
    }
    let key = |t: f64| (t * 1e6).round() as i64;
    // Speed of every vehicle at every time.
    let mut speed: HashMap<(u32, i64), f64> = HashMap::with_capacity(tr.len());
    for k in 0..tr.len() {
        if tr.timestamp_s[k].is_finite() {
            speed.insert((tr.veh_id[k], key(tr.timestamp_s[k])), tr.velocity_mps[k]);
        }
    }
    let all = tr.vehicle_ids();
    let chosen: Vec<u32> = match ids {
        Some(list) => {
            if let Some(id) = list.iter().find(|id| !all.contains(id)) {
                return Err(bad(format!("--vehicles: no vehicle {id} in the file")));
            }
            if let Some((_, id)) = list
                .iter()
                .enumerate()
                .find(|(i, id)| list[..*i].contains(id))
            {
                return Err(bad(format!("--vehicles: vehicle {id} is listed twice")));
            }
            list.to_vec()
        }
        None => {
            let mut humans: Vec<u32> = all
                .iter()
                .copied()
                .filter(|id| !(0..tr.len()).any(|k| tr.veh_id[k] == *id && tr.role[k] == Role::Av))
                .collect();
            humans.sort_unstable();
            humans
        }
    };
    let mut out = Vec::new();
    for id in chosen {
        let rows: Vec<usize> = (0..tr.len()).filter(|&k| tr.veh_id[k] == id).collect();
        let mut counts: HashMap<u32, usize> = HashMap::new();
        for &k in &rows {
            if let Some(l) = tr.leader_id[k] {
                *counts.entry(l).or_default() += 1;
            }
        }
        let Some(leader) = counts
            .iter()
            .max_by_key(|(l, c)| (**c, std::cmp::Reverse(**l)))
            .map(|(l, _)| *l)
        else {
            continue;
        };
        // (t, gap, v, vl) of the complete samples behind that leader, in time order.
        let mut samples: Vec<(f64, f64, f64, f64)> = rows
            .iter()
            .filter(|&&k| tr.leader_id[k] == Some(leader))
            .filter_map(|&k| {
                let t = tr.timestamp_s[k];
                let vl = *speed.get(&(leader, key(t)))?;
                let s = (t, tr.leader_gap_m[k], tr.velocity_mps[k], vl);
                (s.0.is_finite() && s.1.is_finite() && s.2.is_finite() && s.3.is_finite())
                    .then_some(s)
            })
            .collect();
        samples.sort_by(|a, b| a.0.total_cmp(&b.0));
        // A recorded gap or speed that no driver can have is an error, not a sample to fit.
        if let Some(&(t, gap_m, v_mps, _)) = samples.iter().find(|x| x.1 <= 0.0 || x.2 < 0.0) {
            let (field, value) = if gap_m <= 0.0 {
                ("cam_leader_gap", gap_m)
            } else {
                ("cam_velocity", v_mps)
            };
            return Err(bad(format!(
                "vehicle {id} at t = {t} s: `{field}` is {value}; gaps must be positive and speeds not negative"
            )));
        }
        let stretches = stretches_of(&samples);
        if !stretches.is_empty() {
            out.push(DriverRecord {
                id,
                leader_id: leader,
                stretches,
            });
        }
    }
    if out.is_empty() {
        return Err(bad(format!(
            "no driver has {MIN_STRETCH_S} s of complete samples (veh_id, timestamp, speed, leader_id and its speed, and the gap to it)"
        )));
    }
    Ok(out)
}

/// Splits time-ordered samples where the step changes by more than 1 %.
fn stretches_of(samples: &[(f64, f64, f64, f64)]) -> Vec<Stretch> {
    let mut out = Vec::new();
    let mut start = 0;
    while start + 1 < samples.len() {
        let dt = samples[start + 1].0 - samples[start].0;
        let mut end = start + 1;
        while end + 1 < samples.len()
            && ((samples[end + 1].0 - samples[end].0) - dt).abs() <= 0.01 * dt
        {
            end += 1;
        }
        if dt > 0.0 && samples[end].0 - samples[start].0 >= MIN_STRETCH_S {
            let part = &samples[start..=end];
            out.push(Stretch {
                dt_s: (part[part.len() - 1].0 - part[0].0) / (part.len() - 1) as f64,
                gap_m: part.iter().map(|s| s.1).collect(),
                v_mps: part.iter().map(|s| s.2).collect(),
                v_lead_mps: part.iter().map(|s| s.3).collect(),
            });
        }
        start = end;
    }
    out
}

/// Spacing and speed errors of a fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitError {
    /// Root mean square spacing error, m.
    pub gap_rmse_m: f64,
    /// Root mean square speed error, m/s.
    pub speed_rmse_mps: f64,
    /// The cost minimised: `rmse(gap) / mean(gap) + rmse(v) / mean(v)`
    /// ([`COLLISION_COST`] if the simulated driver collides).
    pub cost: f64,
}

/// Sums of squared errors and of recorded values over the stretches.
#[derive(Default, Clone, Copy)]
struct Sums {
    n: f64,
    gap_se: f64,
    v_se: f64,
    gap: f64,
    v: f64,
    collided: bool,
}

impl Sums {
    fn add(&mut self, o: Sums) {
        self.n += o.n;
        self.gap_se += o.gap_se;
        self.v_se += o.v_se;
        self.gap += o.gap;
        self.v += o.v;
        self.collided |= o.collided;
    }

    fn error(&self) -> FitError {
        let gap_rmse_m = (self.gap_se / self.n).sqrt();
        let speed_rmse_mps = (self.v_se / self.n).sqrt();
        let rel = |e: f64, sum: f64| if sum > 0.0 { e / (sum / self.n) } else { e };
        let cost = if self.collided || !(gap_rmse_m.is_finite() && speed_rmse_mps.is_finite()) {
            COLLISION_COST
        } else {
            rel(gap_rmse_m, self.gap) + rel(speed_rmse_mps, self.v)
        };
        FitError {
            gap_rmse_m,
            speed_rmse_mps,
            cost,
        }
    }
}

/// Simulates `spec` behind the recorded leader over every stretch of `rec`.
fn replay(spec: &HumanModelSpec, rec: &DriverRecord) -> Sums {
    let mut sums = Sums::default();
    let mut seen: Vec<(f64, f64, f64)> = Vec::new();
    for st in &rec.stretches {
        let dt = st.dt_s;
        // A reaction time acts on what the driver saw that long ago (the oldest seen at a
        // stretch's start), interpolated between samples so that the cost is smooth in it
        // (the engine rounds it to whole steps of its own, shorter, step).
        let delay_steps = spec.reaction_s() / dt;
        let (whole, frac) = (delay_steps.floor() as usize, delay_steps.fract());
        seen.clear();
        let (mut s, mut v) = (st.gap_m[0], st.v_mps[0]);
        for k in 0..st.gap_m.len() {
            let e = Sums {
                n: 1.0,
                gap_se: (s - st.gap_m[k]).powi(2),
                v_se: (v - st.v_mps[k]).powi(2),
                gap: st.gap_m[k],
                v: st.v_mps[k],
                collided: s <= 0.0,
            };
            sums.add(e);
            if sums.collided {
                return sums;
            }
            if k + 1 == st.gap_m.len() {
                break;
            }
            seen.push((s, v, st.v_lead_mps[k]));
            let at = |back: usize| seen[seen.len().saturating_sub(1 + back)];
            let (near, far) = (at(whole), at(whole + 1));
            let mix = |x: f64, y: f64| if frac > 0.0 { x + frac * (y - x) } else { x };
            let a = spec.accel(mix(near.0, far.0), mix(near.1, far.1), mix(near.2, far.2));
            let lead_m = 0.5 * (st.v_lead_mps[k] + st.v_lead_mps[k + 1]) * dt;
            let vn = v + a * dt;
            let own_m = if vn >= 0.0 {
                v * dt + 0.5 * a * dt * dt
            } else {
                -v * v / (2.0 * a)
            };
            s += lead_m - own_m;
            v = vn.max(0.0);
        }
    }
    sums
}

/// The fit error of `spec` over the records.
pub fn fit_error(spec: &HumanModelSpec, recs: &[DriverRecord]) -> FitError {
    let mut sums = Sums::default();
    for r in recs {
        sums.add(replay(spec, r));
    }
    sums.error()
}

/// What is fitted: the model, its starting point and the parameters held fixed.
#[derive(Debug, Clone)]
pub struct FitSetup {
    /// The model with its starting parameters.
    pub start: HumanModelSpec,
    /// Parameters held at their starting values (names as `param_names` gives them).
    pub fixed: Vec<String>,
    /// Iterations of each Nelder-Mead run.
    pub max_iters: u64,
    /// Nelder-Mead runs, each from the best point of the previous one.
    pub restarts: usize,
}

impl FitSetup {
    /// Fits every parameter of `start` except `fixed`, with 3 runs of 2000 iterations.
    pub fn new(start: HumanModelSpec, fixed: Vec<String>) -> Result<Self> {
        let names = start.param_names();
        if let Some(f) = fixed.iter().find(|f| !names.contains(f)) {
            return Err(CalibrateError::Param(format!(
                "--fix: `{f}` is not a parameter of {} (it has {})",
                start.name(),
                names.join(", ")
            )));
        }
        Ok(Self {
            start,
            fixed,
            max_iters: 2000,
            restarts: 3,
        })
    }

    /// The free parameters, in order.
    pub fn free(&self) -> Vec<String> {
        self.start
            .param_names()
            .into_iter()
            .filter(|n| !self.fixed.contains(n))
            .collect()
    }
}

/// A fitted parameter set and its error.
#[derive(Debug, Clone, PartialEq)]
pub struct Fit {
    /// The fitted model.
    pub spec: HumanModelSpec,
    /// Its error over the records fitted.
    pub error: FitError,
    /// The vehicles fitted.
    pub ids: Vec<u32>,
    /// Samples fitted.
    pub samples: usize,
}

/// The parameter values of `spec` named `names` (NaN for a name it does not have).
pub fn param_values(spec: &HumanModelSpec, names: &[String]) -> Vec<f64> {
    let v = toml::Value::try_from(spec).unwrap_or(toml::Value::Boolean(false));
    names
        .iter()
        .map(|n| {
            n.split('.')
                .try_fold(&v, |at, k| at.get(k))
                .and_then(|x| x.as_float())
                .unwrap_or(f64::NAN)
        })
        .collect()
}

struct Problem<'a> {
    setup: &'a FitSetup,
    names: Vec<String>,
    recs: &'a [DriverRecord],
}

impl Problem<'_> {
    fn spec(&self, log_params: &[f64]) -> Option<HumanModelSpec> {
        let params: Vec<(String, f64)> = self
            .names
            .iter()
            .cloned()
            .zip(log_params.iter().map(|x| x.exp()))
            .collect();
        self.setup.start.with_params(&params).ok()
    }
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Vec<f64>) -> std::result::Result<f64, argmin::core::Error> {
        Ok(match self.spec(p) {
            Some(spec) => fit_error(&spec, self.recs).cost,
            None => COLLISION_COST * 10.0,
        })
    }
}

/// Fits `setup` to `recs` (pooled: one parameter set for all of them).
pub fn fit(setup: &FitSetup, recs: &[DriverRecord]) -> Result<Fit> {
    let names = setup.free();
    let start = param_values(&setup.start, &names);
    if let Some((n, x)) = names
        .iter()
        .zip(&start)
        .find(|(_, x)| !(x.is_finite() && **x > 0.0))
    {
        return Err(CalibrateError::Param(format!(
            "`{n}` starts at {x}: only positive parameters can be fitted (hold it with --fix)"
        )));
    }
    let problem = Problem {
        setup,
        names: names.clone(),
        recs,
    };
    let mut best: Vec<f64> = start.iter().map(|x| x.ln()).collect();
    if !names.is_empty() {
        for run in 0..setup.restarts.max(1) {
            let width = if run == 0 { 0.2 } else { 0.05 };
            let mut simplex = vec![best.clone()];
            for i in 0..best.len() {
                let mut p = best.clone();
                p[i] += width;
                simplex.push(p);
            }
            let solver = NelderMead::new(simplex)
                .with_sd_tolerance(1e-12)
                .map_err(|e| CalibrateError::Optimiser(e.to_string()))?;
            let res = Executor::new(
                Problem {
                    setup,
                    names: names.clone(),
                    recs,
                },
                solver,
            )
            .configure(|s| s.max_iters(setup.max_iters))
            .run()
            .map_err(|e| CalibrateError::Optimiser(e.to_string()))?;
            if let Some(p) = res.state().get_best_param() {
                best = p.clone();
            }
        }
    }
    let spec = problem
        .spec(&best)
        .ok_or_else(|| CalibrateError::Optimiser("the best point is not a valid model".into()))?;
    let error = fit_error(&spec, recs);
    if error.cost >= COLLISION_COST {
        let ids: Vec<String> = recs.iter().map(|r| r.id.to_string()).collect();
        return Err(CalibrateError::Data(format!(
            "vehicle {}: no fit found in which the simulated driver does not hit its recorded leader (start from other --param values, or check the record)",
            ids.join(", ")
        )));
    }
    Ok(Fit {
        error,
        spec,
        ids: recs.iter().map(|r| r.id).collect(),
        samples: recs.iter().map(DriverRecord::samples).sum(),
    })
}

/// A calibration: one fit per vehicle and one pooled over all of them.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    /// One fit per vehicle, in id order.
    pub per_vehicle: Vec<Fit>,
    /// One parameter set for every vehicle.
    pub pooled: Fit,
}

/// Fits every record alone (in parallel) and all of them pooled.
pub fn calibrate(setup: &FitSetup, recs: &[DriverRecord]) -> Result<Calibration> {
    let per_vehicle = recs
        .par_iter()
        .map(|r| fit(setup, std::slice::from_ref(r)))
        .collect::<Result<Vec<_>>>()?;
    let pooled = fit(setup, recs)?;
    Ok(Calibration {
        per_vehicle,
        pooled,
    })
}

/// The calibration as a TOML fragment a scenario can use: the pooled model as
/// `[human.model]` and each vehicle's fit as a `[[human.groups]]` of that id,
/// with the fit errors as comments.
pub fn to_toml(c: &Calibration, source: &str) -> Result<String> {
    let model = |spec: &HumanModelSpec| -> Result<String> {
        toml::to_string(spec).map_err(|e| CalibrateError::Optimiser(e.to_string()))
    };
    let err = |e: &FitError| {
        format!(
            "gap rmse {:.4} m, speed rmse {:.4} m/s, cost {:.6}",
            e.gap_rmse_m, e.speed_rmse_mps, e.cost
        )
    };
    let mut s = format!(
        "# stopgo calibrate {source}: pooled over vehicles {:?} ({} samples): {}\n",
        c.pooled.ids,
        c.pooled.samples,
        err(&c.pooled.error)
    );
    s += "# Paste into a scenario: [human.model] for every driver, or the [[human.groups]]\n";
    s += "# for one model per vehicle (ids are the file's veh_id).\n";
    s += "[human.model]\n";
    s += &model(&c.pooled.spec)?;
    for f in &c.per_vehicle {
        s += &format!(
            "\n# vehicle {} ({} samples): {}\n[[human.groups]]\nids = [{}]\n[human.groups.model]\n",
            f.ids[0],
            f.samples,
            err(&f.error),
            f.ids[0]
        );
        s += &model(&f.spec)?;
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use stopgo_core::behaviour::car_following::{OvFtlDelayedParams, OvFtlParams};

    fn record(spec: &HumanModelSpec, dt: f64) -> DriverRecord {
        // A leader that slows down and speeds up; the follower driven by `spec`.
        let n = (60.0 / dt) as usize;
        let vl: Vec<f64> = (0..n)
            .map(|k| 6.0 + 2.0 * (k as f64 * dt * 2.0 * std::f64::consts::PI / 20.0).sin())
            .collect();
        let (mut s, mut v) = (8.0, 6.0);
        let (mut gaps, mut vs) = (vec![], vec![]);
        let delay = (spec.reaction_s() / dt).round() as usize;
        for k in 0..n {
            gaps.push(s);
            vs.push(v);
            if k + 1 < n {
                let j = k.saturating_sub(delay);
                let a = spec.accel(gaps[j], vs[j], vl[j]);
                let vn = v + a * dt;
                s += 0.5 * (vl[k] + vl[k + 1]) * dt - (v * dt + 0.5 * a * dt * dt);
                v = vn;
            }
        }
        DriverRecord {
            id: 1,
            leader_id: 2,
            stretches: vec![Stretch {
                dt_s: dt,
                gap_m: gaps,
                v_mps: vs,
                v_lead_mps: vl,
            }],
        }
    }

    #[test]
    fn the_true_parameters_cost_nothing_and_others_cost_more() {
        let truth = HumanModelSpec::default();
        let rec = record(&truth, 0.1);
        assert!(fit_error(&truth, std::slice::from_ref(&rec)).cost < 1e-12);
        let other = HumanModelSpec::OvFtl(OvFtlParams {
            alpha_per_s: 0.7,
            ..OvFtlParams::default()
        });
        assert!(fit_error(&other, &[rec]).cost > 1e-3);
    }

    #[test]
    fn a_fit_from_elsewhere_finds_the_truth() {
        let truth = HumanModelSpec::OvFtl(OvFtlParams {
            alpha_per_s: 0.8,
            beta_m2_per_s: 25.0,
            ..OvFtlParams::default()
        });
        let rec = record(&truth, 0.1);
        let setup = FitSetup::new(
            HumanModelSpec::default(),
            vec!["vm_mps".into(), "d0_m".into(), "d_star".into()],
        )
        .unwrap();
        let f = fit(&setup, &[rec]).unwrap();
        let HumanModelSpec::OvFtl(p) = f.spec else {
            panic!()
        };
        assert!((p.alpha_per_s - 0.8).abs() < 1e-3, "{p:?}");
        assert!((p.beta_m2_per_s - 25.0).abs() < 1e-2, "{p:?}");
    }

    #[test]
    fn a_reaction_time_is_replayed_and_recovered() {
        let delayed = |reaction_s: f64| {
            HumanModelSpec::OvFtlDelayed(OvFtlDelayedParams {
                reaction_s,
                ..OvFtlDelayedParams::default()
            })
        };
        let rec = record(&delayed(0.3), 0.1);
        let recs = std::slice::from_ref(&rec);
        assert!(fit_error(&delayed(0.3), recs).cost < 1e-12);
        for other in [0.0, 0.1, 0.5] {
            assert!(fit_error(&delayed(other), recs).cost > 1e-3, "{other}");
        }
        let held: Vec<String> = delayed(0.3)
            .param_names()
            .into_iter()
            .filter(|n| n != "reaction_s")
            .collect();
        let setup = FitSetup::new(delayed(0.15), held).unwrap();
        let f = fit(&setup, recs).unwrap();
        assert!(
            (f.spec.reaction_s() - 0.3).abs() < 0.05 + 1e-9,
            "{}",
            f.spec.reaction_s()
        );
    }

    #[test]
    fn records_with_impossible_gaps_or_repeated_vehicles_are_refused() {
        let mut sc = stopgo_core::Scenario::built_in("ring-human-22").unwrap();
        sc.duration_s = 20.0;
        let mut tr = stopgo_core::study::simulate(&sc, &mut |_| {})
            .unwrap()
            .trajectory;
        let e = driver_records(&tr, Some(&[2, 3, 2]), "t.csv").unwrap_err();
        assert!(e.to_string().contains("vehicle 2 is listed twice"), "{e}");
        let k = (0..tr.len())
            .filter(|&k| tr.veh_id[k] == 3)
            .nth(50)
            .unwrap();
        tr.leader_gap_m[k] = -1.0;
        let e = driver_records(&tr, Some(&[3]), "t.csv").unwrap_err();
        assert!(
            e.to_string().contains("t.csv: vehicle 3 at t =")
                && e.to_string().contains("`cam_leader_gap` is -1"),
            "{e}"
        );
    }

    #[test]
    fn stretches_split_where_samples_are_missing() {
        let s: Vec<(f64, f64, f64, f64)> = (0..300)
            .filter(|k| !(150..160).contains(k))
            .map(|k| (k as f64 * 0.1, 8.0, 6.0, 6.0))
            .collect();
        let st = stretches_of(&s);
        assert_eq!(st.len(), 2);
        assert_eq!(st[0].gap_m.len(), 150);
        assert_eq!(st[1].gap_m.len(), 140);
        assert!((st[1].dt_s - 0.1).abs() < 1e-9);
        // Shorter than MIN_STRETCH_S: nothing.
        assert!(stretches_of(&s[..100]).is_empty());
    }

    #[test]
    fn unknown_fixed_parameters_are_named() {
        let e = FitSetup::new(HumanModelSpec::default(), vec!["alpha".into()]).unwrap_err();
        assert!(
            e.to_string()
                .contains("`alpha` is not a parameter of ov-ftl"),
            "{e}"
        );
    }
}
