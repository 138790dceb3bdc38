//! The speed of stop-and-go waves from trajectories (docs/metrics.md, "Wave speed").
//!
//! A wave reaches each car a little after its leader: the lag that best aligns
//! the follower's speed series with its leader's (the first peak of their
//! cross-correlation, refined by a parabola) is the time the wave takes to pass
//! one headway `h` upstream. Over all pairs, `c = mean speed - mean h / mean lag`
//! is the wave's speed in the ground frame (negative: upstream).

use crate::analysis::panel::Panel;

/// Longest lag searched, s.
pub const MAX_LAG_S: f64 = 15.0;
/// Smallest correlation at the chosen lag for a pair to count.
pub const MIN_CORRELATION: f64 = 0.5;
/// Series are thinned to at least this spacing before correlating, s.
const MIN_SPACING_S: f64 = 0.1;

/// A wave speed and what it rests on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WaveSpeed {
    /// Ground-frame wave speed, m/s (negative: upstream).
    pub wave_speed_mps: f64,
    /// Mean lag between a leader's and its follower's speed series, s.
    pub mean_lag_s: f64,
    /// Mean front-to-front headway of the pairs used, m.
    pub mean_headway_m: f64,
    /// Leader-follower pairs used.
    pub pairs: usize,
}

/// Pearson correlation of `a[t]` and `b[t + lag]` over the samples where both are finite.
fn lagged_correlation(a: &[f64], b: &[f64], lag: usize) -> Option<f64> {
    let (mut n, mut sa, mut sb) = (0.0, 0.0, 0.0);
    for t in 0..a.len().saturating_sub(lag) {
        let (x, y) = (a[t], b[t + lag]);
        if x.is_finite() && y.is_finite() {
            n += 1.0;
            sa += x;
            sb += y;
        }
    }
    if n < 10.0 {
        return None;
    }
    let (ma, mb) = (sa / n, sb / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for t in 0..a.len().saturating_sub(lag) {
        let (x, y) = (a[t], b[t + lag]);
        if x.is_finite() && y.is_finite() {
            sab += (x - ma) * (y - mb);
            saa += (x - ma) * (x - ma);
            sbb += (y - mb) * (y - mb);
        }
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

/// The lag (in samples, fractional) by which `follower` trails `leader`: the first
/// peak of their correlation within 90 % of its maximum, refined by a parabola.
fn pair_lag(leader: &[f64], follower: &[f64], max_lag: usize) -> Option<f64> {
    let c: Vec<f64> = (0..=max_lag + 1)
        .map(|m| lagged_correlation(leader, follower, m).unwrap_or(f64::NAN))
        .collect();
    let best = c[..=max_lag]
        .iter()
        .copied()
        .filter(|x| x.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if best < MIN_CORRELATION {
        return None;
    }
    let m = (1..=max_lag).find(|&m| {
        c[m].is_finite()
            && c[m] >= 0.9 * best
            && c[m] >= c[m - 1]
            && c[m + 1].partial_cmp(&c[m]) != Some(std::cmp::Ordering::Greater)
    })?;
    let (y0, y1, y2) = (c[m - 1], c[m], c[m + 1]);
    let curv = y0 - 2.0 * y1 + y2;
    let shift = if y2.is_finite() && curv < 0.0 {
        (0.5 * (y0 - y2) / curv).clamp(-0.5, 0.5)
    } else {
        0.0
    };
    Some(m as f64 + shift)
}

/// The wave speed in `[start_s, end_s)` of a ring panel, or `None` where it cannot be
/// told: no ring length or positions, too few samples, or fewer than half of the
/// leader-follower pairs with a clear lag. Uneven sampling is resampled onto an even grid.
pub fn wave_speed(p: &Panel, start_s: f64, end_s: f64) -> Option<WaveSpeed> {
    let ring = p.ring_length_m.filter(|l| l.is_finite() && *l > 0.0)?;
    let r = p.range(start_s, end_s);
    if r.len() < 20 {
        return None;
    }
    let t = &p.times_s[r.clone()];
    let dt = (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64;
    if dt.is_nan() || dt <= 0.0 {
        return None;
    }
    let even = t
        .windows(2)
        .all(|w| ((w[1] - w[0]) - dt).abs() <= 0.01 * dt);
    let (speeds, positions, dt_thin): (Vec<Vec<f64>>, Vec<Vec<f64>>, f64) = if even {
        let thin = ((MIN_SPACING_S / dt).round() as usize).max(1);
        let pick = |s: &[f64]| -> Vec<f64> { s[r.clone()].iter().step_by(thin).copied().collect() };
        (
            p.velocity_mps.iter().map(|v| pick(v)).collect(),
            p.position_m.iter().map(|x| pick(x)).collect(),
            dt * thin as f64,
        )
    } else {
        // Jittered or missing frames: resample onto an even grid of the median step (at
        // least MIN_SPACING_S), speeds linearly between the samples around each grid time,
        // positions from the nearest one; nothing across a hole of more than 3 steps.
        let mut steps: Vec<f64> = t
            .windows(2)
            .map(|w| w[1] - w[0])
            .filter(|d| *d > 0.0)
            .collect();
        steps.sort_by(f64::total_cmp);
        let h = steps.get(steps.len() / 2)?.max(MIN_SPACING_S);
        let n_grid = ((t[t.len() - 1] - t[0]) / h).floor() as usize + 1;
        let grid: Vec<f64> = (0..n_grid).map(|j| t[0] + j as f64 * h).collect();
        let resample = |s: &[f64], interpolate: bool| -> Vec<f64> {
            let s = &s[r.clone()];
            grid.iter()
                .map(|&g| {
                    let i = t.partition_point(|&x| x < g - 1e-9);
                    if i < t.len() && (t[i] - g).abs() <= 1e-9 {
                        return s[i];
                    }
                    if i == 0 || i >= t.len() || t[i] - t[i - 1] > 3.0 * h {
                        return f64::NAN;
                    }
                    let (a, b) = (s[i - 1], s[i]);
                    let w = (g - t[i - 1]) / (t[i] - t[i - 1]);
                    if interpolate {
                        a + w * (b - a)
                    } else if w < 0.5 {
                        a
                    } else {
                        b
                    }
                })
                .collect()
        };
        (
            p.velocity_mps.iter().map(|v| resample(v, true)).collect(),
            p.position_m.iter().map(|x| resample(x, false)).collect(),
            h,
        )
    };
    let len = speeds[0].len();
    // Driving order at the sample where most positions are known.
    let known = |j: usize| positions.iter().filter(|x| x[j].is_finite()).count();
    let j0 = (0..len).max_by_key(|&j| known(j))?;
    let mut order: Vec<usize> = (0..p.n_vehicles())
        .filter(|&i| positions[i][j0].is_finite())
        .collect();
    if order.len() < 3 {
        return None;
    }
    order.sort_by(|&a, &b| positions[a][j0].total_cmp(&positions[b][j0]));
    let max_lag = ((MAX_LAG_S / dt_thin).round() as usize).min(len / 3).max(2);
    let (mut lags, mut heads, mut used) = (0.0, 0.0, 0usize);
    for k in 0..order.len() {
        let (follower, leader) = (order[k], order[(k + 1) % order.len()]);
        let (mut hs, mut hn) = (0.0, 0.0);
        for (&xl, &xf) in positions[leader].iter().zip(&positions[follower]) {
            if xl.is_finite() && xf.is_finite() {
                hs += (xl - xf).rem_euclid(ring);
                hn += 1.0;
            }
        }
        if hn == 0.0 {
            continue;
        }
        if let Some(lag) = pair_lag(&speeds[leader], &speeds[follower], max_lag) {
            lags += lag * dt_thin;
            heads += hs / hn;
            used += 1;
        }
    }
    if used < 2 || 2 * used < order.len() {
        return None;
    }
    let (mut vs, mut vn) = (0.0, 0.0);
    for v in &speeds {
        for x in v.iter().filter(|x| x.is_finite()) {
            vs += x;
            vn += 1.0;
        }
    }
    let (mean_lag_s, mean_headway_m) = (lags / used as f64, heads / used as f64);
    Some(WaveSpeed {
        wave_speed_mps: vs / vn - mean_headway_m / mean_lag_s,
        mean_lag_s,
        mean_headway_m,
        pairs: used,
    })
}

/// Whether `[start_s, end_s)` holds waves: the median instantaneous velocity std over
/// it reaches `threshold_mps`.
pub fn has_waves(
    times_s: &[f64],
    inst_std_mps: &[f64],
    start_s: f64,
    end_s: f64,
    threshold_mps: f64,
) -> bool {
    let mut s: Vec<f64> = times_s
        .iter()
        .zip(inst_std_mps)
        .filter(|(t, x)| **t >= start_s - 1e-9 && **t < end_s - 1e-9 && x.is_finite())
        .map(|(_, x)| *x)
        .collect();
    if s.is_empty() {
        return false;
    }
    s.sort_by(f64::total_cmp);
    s[s.len() / 2] >= threshold_mps
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::Role;
    use std::f64::consts::PI;

    /// A ring panel whose speed field is `v0 + amp sin(k (x - c t))` with `waves` crests
    /// on the ring, the cars carried along by it (midpoint steps of `dt`).
    fn travelling_wave(c_mps: f64, waves: f64, amp: f64, dt: f64) -> Panel {
        let (n, ring, v0, dur) = (22usize, 260.0, 6.0, 300.0);
        let k = 2.0 * PI * waves / ring;
        let field = |x: f64, t: f64| v0 + amp * (k * (x - c_mps * t)).sin();
        let steps = (dur / dt) as usize;
        let mut x: Vec<f64> = (0..n).map(|i| i as f64 * ring / n as f64).collect();
        let (mut vel, mut pos) = (vec![vec![]; n], vec![vec![]; n]);
        let mut times = Vec::new();
        for j in 0..=steps {
            let t = j as f64 * dt;
            times.push(t);
            for i in 0..n {
                vel[i].push(field(x[i], t));
                pos[i].push(x[i].rem_euclid(ring));
            }
            for xi in x.iter_mut() {
                let mid = *xi + 0.5 * dt * field(*xi, t);
                *xi += dt * field(mid, t + 0.5 * dt);
            }
        }
        let nan = vec![vec![f64::NAN; times.len()]; n];
        Panel {
            times_s: times,
            ids: (1..=n as u32).collect(),
            roles: vec![Role::Human; n],
            velocity_mps: vel,
            accel_mps2: nan.clone(),
            fuel_l_per_h: nan,
            position_m: pos,
            ring_length_m: Some(ring),
            open_road_m: None,
            derived_velocity: 0,
            derived_accel: 0,
        }
    }

    #[test]
    fn finds_the_speed_of_a_synthetic_travelling_wave() {
        for (c, waves, dt) in [
            (-5.6, 1.0, 0.1),
            (-3.0, 2.0, 1.0 / 30.0),
            (-11.7, 1.0, 0.05),
        ] {
            let p = travelling_wave(c, waves, 1.5, dt);
            let w = wave_speed(&p, 20.0, 300.0).expect("a wave");
            assert!(
                (w.wave_speed_mps - c).abs() <= 0.1 * c.abs(),
                "c {c}: measured {w:?}"
            );
            assert_eq!(w.pairs, 22);
            assert!((w.mean_headway_m - 260.0 / 22.0).abs() < 0.5, "{w:?}");
        }
    }

    #[test]
    fn jittered_and_missing_frames_give_the_same_speed() {
        let even = travelling_wave(-5.0, 2.0, 1.5, 1.0 / 30.0);
        let c_even = wave_speed(&even, 0.0, 301.0).unwrap().wave_speed_mps;
        // Every 7th frame dropped, and every other time 4 ms late.
        let mut p = even.clone();
        let keep: Vec<usize> = (0..p.times_s.len()).filter(|j| j % 7 != 3).collect();
        let take = |s: &Vec<f64>| keep.iter().map(|&j| s[j]).collect::<Vec<f64>>();
        p.times_s = keep
            .iter()
            .enumerate()
            .map(|(k, &j)| even.times_s[j] + if k % 2 == 1 { 0.004 } else { 0.0 })
            .collect();
        p.velocity_mps = even.velocity_mps.iter().map(take).collect();
        p.position_m = even.position_m.iter().map(take).collect();
        p.accel_mps2 = even.accel_mps2.iter().map(take).collect();
        p.fuel_l_per_h = even.fuel_l_per_h.iter().map(take).collect();
        let c = wave_speed(&p, 0.0, 301.0)
            .expect("resampled")
            .wave_speed_mps;
        assert!((c - c_even).abs() < 0.03 * c_even.abs(), "{c} vs {c_even}");
        assert!((c + 5.0).abs() < 0.5, "{c}");
    }

    #[test]
    fn no_speed_without_a_ring_or_with_a_flat_field() {
        let mut p = travelling_wave(-5.6, 1.0, 1.5, 0.1);
        p.ring_length_m = None;
        assert!(wave_speed(&p, 0.0, 300.0).is_none());
        let flat = travelling_wave(-5.6, 1.0, 0.0, 0.1);
        assert!(wave_speed(&flat, 0.0, 300.0).is_none());
        let p = travelling_wave(-5.6, 1.0, 1.5, 0.1);
        assert!(wave_speed(&p, 0.0, 1.0).is_none(), "too few samples");
    }

    #[test]
    fn waves_are_told_by_the_median_std() {
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        let s = [0.0, 3.0, 3.0, 3.0, 0.0];
        assert!(has_waves(&t, &s, 0.0, 5.0, 2.5));
        assert!(!has_waves(&t, &s, 0.0, 5.0, 3.5));
        assert!(!has_waves(&t, &s, 3.5, 5.0, 2.5));
        assert!(!has_waves(&t, &s, 10.0, 20.0, 0.0));
    }
}
