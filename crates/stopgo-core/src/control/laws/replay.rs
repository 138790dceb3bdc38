//! Running a control law over a recorded time series, outside any simulation:
//! what the law would have commanded, sample by sample.

use super::{AvInput, ControllerSpec};

/// One sample of a recorded time series.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplaySample {
    /// Time in s (strictly increasing over the series).
    pub t_s: f64,
    /// Gap to the leader in m.
    pub gap_m: f64,
    /// The AV's own speed in m/s.
    pub v_av_mps: f64,
    /// The leader's speed in m/s.
    pub v_lead_mps: f64,
    /// Desired speed U in m/s, where the recording has one.
    pub u_mps: Option<f64>,
}

/// Why a series cannot be replayed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplayError {
    /// The series is empty.
    #[error("no samples")]
    Empty,
    /// A time that is not after the previous one.
    #[error("sample {index}: t_s {t_s} does not increase")]
    NotIncreasing {
        /// Index of the sample, from 0.
        index: usize,
        /// Its time in s.
        t_s: f64,
    },
    /// The law needs a desired speed and a sample has none.
    #[error("law `{law}` needs a desired speed U in every sample")]
    NeedsDesiredSpeed {
        /// The law's name.
        law: &'static str,
    },
    /// The `external` law takes its commands from outside: there is nothing to replay.
    #[error("law `external` takes its commands from outside and cannot be replayed")]
    External,
    /// A time beyond [`MAX_REPLAY_TIME_S`] in magnitude (or not finite).
    #[error("sample {index}: t_s {} s is not a time (at most {MAX_REPLAY_TIME_S:e} s in magnitude)", crate::error::show_number(*.t_s))]
    TimeOutOfRange {
        /// Index of the sample, from 0.
        index: usize,
        /// Its time in s.
        t_s: f64,
    },
    /// A step between two samples under [`MIN_REPLAY_STEP_S`].
    #[error("sample {index}: t_s {} s is under {MIN_REPLAY_STEP_S:e} s after the one before", crate::error::show_number(*.t_s))]
    StepTooShort {
        /// Index of the sample, from 0.
        index: usize,
        /// Its time in s.
        t_s: f64,
    },
    /// The series' median time step, the law's control period, outside
    /// [[`MIN_REPLAY_PERIOD_S`], [`MAX_REPLAY_PERIOD_S`]].
    #[error("the median time step (the law's control period) is {} s: it must be from {MIN_REPLAY_PERIOD_S} to {MAX_REPLAY_PERIOD_S} s", crate::error::show_number(*.dt_s))]
    ControlPeriod {
        /// The median step in s.
        dt_s: f64,
    },
}

/// Largest magnitude of a replayed time, s (as for a recorded trajectory's
/// timestamps: Unix times in seconds fit, with steps of a microsecond still
/// representable).
pub const MAX_REPLAY_TIME_S: f64 = 1e10;
/// Shortest step between two samples, s.
pub const MIN_REPLAY_STEP_S: f64 = 1e-6;
/// Shortest control period (median step) a law is replayed at, s: 1 kHz, faster
/// than any sensor of the field experiments (PI with saturation's 38 s window then
/// holds 38,000 speeds).
pub const MIN_REPLAY_PERIOD_S: f64 = 1e-3;
/// Longest control period (median step) a law is replayed at, s: the longest step
/// a scenario may take (`step_s`), the laws tick every step.
pub const MAX_REPLAY_PERIOD_S: f64 = 1.0;

/// Checks the times of a series: each finite and within [`MAX_REPLAY_TIME_S`],
/// increasing by at least [`MIN_REPLAY_STEP_S`], and a median step (the law's
/// control period; 0.05 s for one sample) within [[`MIN_REPLAY_PERIOD_S`],
/// [`MAX_REPLAY_PERIOD_S`]]. Steps apart from the median may be longer (a
/// recording's dropouts): the law sees each as it is.
pub fn check_times(samples: &[ReplaySample]) -> Result<(), ReplayError> {
    for (k, s) in samples.iter().enumerate() {
        if !s.t_s.is_finite() || s.t_s.abs() > MAX_REPLAY_TIME_S {
            return Err(ReplayError::TimeOutOfRange {
                index: k,
                t_s: s.t_s,
            });
        }
        if k > 0 {
            let prev = samples[k - 1].t_s;
            if s.t_s <= prev {
                return Err(ReplayError::NotIncreasing {
                    index: k,
                    t_s: s.t_s,
                });
            }
            if s.t_s - prev < MIN_REPLAY_STEP_S {
                return Err(ReplayError::StepTooShort {
                    index: k,
                    t_s: s.t_s,
                });
            }
        }
    }
    let dt_s = median_dt_s(samples);
    if !(MIN_REPLAY_PERIOD_S..=MAX_REPLAY_PERIOD_S).contains(&dt_s) {
        return Err(ReplayError::ControlPeriod { dt_s });
    }
    Ok(())
}

/// Names of the laws [`replay`] runs (every registered law but `external`), for messages.
pub fn replay_law_names() -> String {
    super::CONTROLLER_NAMES
        .iter()
        .filter(|n| **n != <super::External as super::ControlLaw>::NAME)
        .copied()
        .collect::<Vec<_>>()
        .join(", ")
}

/// The law of that name with default parameters, if it can be replayed
/// (every law but `external`).
pub fn replay_law(name: &str) -> Option<ControllerSpec> {
    ControllerSpec::from_name(name).filter(|s| !matches!(s, ControllerSpec::External(_)))
}

/// The median time step of a series, the control period of the replayed law
/// (0.05 s for a single sample).
pub fn median_dt_s(samples: &[ReplaySample]) -> f64 {
    let mut dts: Vec<f64> = samples.windows(2).map(|w| w[1].t_s - w[0].t_s).collect();
    dts.sort_by(f64::total_cmp);
    dts.get(dts.len() / 2).copied().unwrap_or(0.05)
}

/// The velocity (m/s, never negative) a fresh instance of `spec` commands at
/// each sample. The law ticks at the series' median time step, is activated at
/// the first sample, and sees the velocity difference `v_lead - v_AV`. The times
/// must pass [`check_times`].
pub fn replay(spec: &ControllerSpec, samples: &[ReplaySample]) -> Result<Vec<f64>, ReplayError> {
    if matches!(spec, ControllerSpec::External(_)) {
        return Err(ReplayError::External);
    }
    if samples.is_empty() {
        return Err(ReplayError::Empty);
    }
    check_times(samples)?;
    let dt = median_dt_s(samples);
    let mut c = spec.build(dt);
    if c.needs_desired_speed() && samples.iter().any(|s| s.u_mps.is_none()) {
        return Err(ReplayError::NeedsDesiredSpeed { law: spec.name() });
    }
    let mut out = Vec::with_capacity(samples.len());
    for (k, s) in samples.iter().enumerate() {
        let input = AvInput {
            t_s: s.t_s,
            dt_s: if k == 0 {
                dt
            } else {
                s.t_s - samples[k - 1].t_s
            },
            v_av_mps: s.v_av_mps,
            gap_m: s.gap_m,
            dv_mps: s.v_lead_mps - s.v_av_mps,
            v_lead_mps: s.v_lead_mps,
            u_mps: s.u_mps,
        };
        if k == 0 {
            c.activate(&input, &[]);
        }
        out.push(c.command(&input).max(0.0));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::laws::FollowerStopperParams;

    fn series(n: usize, u: Option<f64>) -> Vec<ReplaySample> {
        (0..n)
            .map(|k| {
                let t_s = k as f64 * 0.1;
                ReplaySample {
                    t_s,
                    gap_m: 20.0 - 0.5 * t_s,
                    v_av_mps: 6.0,
                    v_lead_mps: 5.5,
                    u_mps: u,
                }
            })
            .collect()
    }

    #[test]
    fn follower_stopper_replays_equation_2_sample_by_sample() {
        let s = series(5, Some(7.0));
        let v = replay(&replay_law("follower-stopper").unwrap(), &s).unwrap();
        let p = FollowerStopperParams::default();
        assert_eq!(v.len(), 5);
        for (x, s) in v.iter().zip(&s) {
            let want = p.command(7.0, s.gap_m, s.v_lead_mps - s.v_av_mps, s.v_lead_mps);
            assert_eq!(*x, want.max(0.0));
        }
        // A short gap stops the AV: never a negative command.
        let mut close = s.clone();
        close[0].gap_m = 1.0;
        assert_eq!(
            replay(&replay_law("follower-stopper").unwrap(), &close).unwrap()[0],
            0.0
        );
    }

    #[test]
    fn stateful_laws_replay_deterministically() {
        // PI with saturation needs no U; the trained human runs FollowerStopper's strategy.
        for (law, u) in [("pi-saturation", None), ("trained-human", Some(7.0))] {
            let s = series(50, u);
            let spec = replay_law(law).unwrap();
            let a = replay(&spec, &s).unwrap();
            assert_eq!(a, replay(&spec, &s).unwrap(), "{law}");
            assert!(a.iter().all(|v| v.is_finite() && *v >= 0.0), "{law}: {a:?}");
        }
    }

    #[test]
    fn absurd_times_and_control_periods_are_refused() {
        let fs = replay_law("pi-saturation").unwrap();
        let two = |t1: f64| {
            let mut s = series(2, None);
            s[1].t_s = t1;
            replay(&fs, &s)
        };
        assert_eq!(
            two(1e300),
            Err(ReplayError::TimeOutOfRange {
                index: 1,
                t_s: 1e300
            })
        );
        assert_eq!(
            two(1e300).unwrap_err().to_string(),
            "sample 1: t_s 1e300 s is not a time (at most 1e10 s in magnitude)"
        );
        assert_eq!(
            two(1000.0),
            Err(ReplayError::ControlPeriod { dt_s: 1000.0 })
        );
        // A step of 1 ns would make PI's 38 s window 38e9 speeds long.
        assert_eq!(
            two(1e-9),
            Err(ReplayError::StepTooShort {
                index: 1,
                t_s: 1e-9
            })
        );
        assert_eq!(two(1e-4), Err(ReplayError::ControlPeriod { dt_s: 1e-4 }));
        let mut s = series(3, None);
        s[0].t_s = f64::NAN;
        assert!(matches!(
            replay(&fs, &s),
            Err(ReplayError::TimeOutOfRange { index: 0, .. })
        ));
        // The bounds themselves, and a dropout away from the median, replay.
        assert!(two(1.0).is_ok() && two(1e-3).is_ok());
        let mut s = series(5, None);
        s[4].t_s = 1e9;
        assert!(replay(&fs, &s).is_ok());
        assert!(replay(&fs, &series(1, None)).is_ok());
    }

    #[test]
    fn median_dt_ignores_an_odd_step() {
        let mut s = series(5, None);
        s[4].t_s = 10.0;
        assert!((median_dt_s(&s) - 0.1).abs() < 1e-12);
        assert_eq!(median_dt_s(&s[..1]), 0.05);
    }

    #[test]
    fn bad_series_and_laws_are_refused() {
        let fs = replay_law("follower-stopper").unwrap();
        assert_eq!(replay(&fs, &[]), Err(ReplayError::Empty));
        assert_eq!(
            replay(&fs, &series(3, None)),
            Err(ReplayError::NeedsDesiredSpeed {
                law: "follower-stopper"
            })
        );
        let mut s = series(3, Some(7.0));
        s[2].t_s = s[1].t_s;
        assert_eq!(
            replay(&fs, &s),
            Err(ReplayError::NotIncreasing {
                index: 2,
                t_s: s[1].t_s
            })
        );
        assert!(replay_law("external").is_none() && replay_law("magic").is_none());
        assert_eq!(
            replay(
                &ControllerSpec::External(Default::default()),
                &series(2, None)
            ),
            Err(ReplayError::External)
        );
    }
}
