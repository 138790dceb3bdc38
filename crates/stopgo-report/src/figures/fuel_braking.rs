//! Fuel rate and braking events over time: above, the fleet's mean fuel rate
//! (l/h) and the AV's; below, every braking event (a deceleration peak above
//! the analysis's tau, the metric's own count, docs/metrics.md) as a mark in
//! its vehicle's row, the AV's in its colour; interval starts marked.

use super::{
    draw_interval_marks, framed_chart, legend_row, nice_top, stride, time_range,
    titled_with_legend, DrawResult, FigureInput, FigureKind, Frame, Swatch, AV_COLOR, AV_RED,
    PLOT_LEFT_PX,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use stopgo_core::analysis::metrics::peak_indices;
use stopgo_core::analysis::panel::Panel;
use stopgo_core::vehicle::Role;

/// Red of the humans' braking marks.
const BRAKE_RED: RGBColor = AV_RED;

/// Each braking event of the run: (vehicle index, time s), every vehicle's
/// deceleration peaks higher and more prominent than `tau_mps2`, as the
/// braking metric counts them over the whole run.
pub(crate) fn braking_events(p: &Panel, tau_mps2: f64) -> Vec<(usize, f64)> {
    let mut out = Vec::new();
    if !tau_mps2.is_finite() {
        return out;
    }
    for (i, a) in p.accel_mps2.iter().enumerate() {
        let decel: Vec<f64> = a.iter().map(|x| -x).collect();
        for j in peak_indices(&decel, tau_mps2, tau_mps2) {
            out.push((i, p.times_s[j]));
        }
    }
    out
}

/// The mean over vehicles of the fuel rate at each sample, l/h (NaN where none has one).
pub(crate) fn mean_fuel_rate(p: &Panel) -> Vec<f64> {
    (0..p.times_s.len())
        .map(|j| {
            let (mut s, mut n) = (0.0, 0usize);
            for f in &p.fuel_l_per_h {
                if f[j].is_finite() {
                    s += f[j];
                    n += 1;
                }
            }
            if n > 0 {
                s / n as f64
            } else {
                f64::NAN
            }
        })
        .collect()
}

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput,
) -> DrawResult {
    let (p, a) = input.panel_and_analysis(FigureKind::FuelBraking)?;
    let (t0, t1) = time_range(p);
    let av = p.roles.iter().position(|r| *r == Role::Av);
    let (strip, area) = titled_with_legend(
        root,
        &format!("{}: fuel rate and braking events over time", input.title),
        true,
    )?;
    let (top, bottom) = area.split_vertically(area.dim_in_pixel().1 * 11 / 20);
    let mean = mean_fuel_rate(p);
    let av_fuel: Option<&Vec<f64>> = av.map(|i| &p.fuel_l_per_h[i]);
    let f_max = super::finite_max(mean.iter().chain(av_fuel.into_iter().flatten()), 1.0);
    let y1 = nice_top(f_max * 1.05);
    let mut chart = framed_chart(
        &top,
        None,
        (t0, t1),
        (0.0, y1),
        &Frame {
            x_desc: "",
            y_desc: "Fuel rate (l/h)",
            x_fmt: Some(&|x| format!("{x:.0}")),
            y_fmt: Some(&|y| format!("{y:.1}")),
            x_ticks: true,
            x_label_area_px: 30,
        },
    )?;
    draw_interval_marks(&mut chart, a, (t0, t1), (0.0, y1))?;
    let step = stride(p.times_s.len(), 3000);
    for seg in super::segments(&p.times_s, &mean, step, |_, _| false) {
        chart.draw_series(LineSeries::new(seg, BLACK.stroke_width(2)))?;
    }
    if let Some(f) = av_fuel {
        for seg in super::segments(&p.times_s, f, step, |_, _| false) {
            chart.draw_series(LineSeries::new(seg, AV_COLOR.mix(0.8).stroke_width(1)))?;
        }
    }
    let n = p.n_vehicles().max(1);
    let mut events = framed_chart(
        &bottom,
        None,
        (t0, t1),
        (-0.5, n as f64 - 0.5),
        &Frame {
            x_desc: "Time (s)",
            y_desc: "Vehicle (row)",
            x_fmt: Some(&|x| format!("{x:.0}")),
            y_fmt: Some(&|y| {
                if y.fract().abs() < 1e-9 && *y >= 0.0 {
                    format!("{}", *y as usize + 1)
                } else {
                    String::new()
                }
            }),
            x_ticks: true,
            x_label_area_px: 50,
        },
    )?;
    draw_interval_marks(&mut events, a, (t0, t1), (-0.5, n as f64 - 0.5))?;
    let list = braking_events(p, a.tau_mps2);
    for &(i, t) in &list {
        let c = if Some(i) == av { AV_COLOR } else { BRAKE_RED };
        let y = i as f64;
        events.draw_series(std::iter::once(PathElement::new(
            vec![(t, y - 0.4), (t, y + 0.4)],
            c.stroke_width(2),
        )))?;
    }
    let mut legend = vec![(
        "mean fuel rate over vehicles".to_string(),
        Swatch::Line(BLACK, 2),
    )];
    if av.is_some() {
        legend.push((
            "the AV's fuel rate and braking".to_string(),
            Swatch::Line(AV_COLOR, 2),
        ));
    }
    legend.push((
        format!(
            "braking event (deceleration peak above tau = {:.2} m/s²), {} in all",
            a.tau_mps2,
            list.len()
        ),
        Swatch::Tick(BRAKE_RED),
    ));
    legend.extend(super::interval_legend(a));
    legend_row(&strip, &legend, PLOT_LEFT_PX)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panel() -> Panel {
        Panel {
            times_s: (0..7).map(|j| j as f64).collect(),
            ids: vec![1, 2],
            roles: vec![Role::Human, Role::Av],
            velocity_mps: vec![vec![5.0; 7], vec![5.0; 7]],
            accel_mps2: vec![
                vec![0.0, -2.0, 0.0, -3.0, 0.0, 0.0, 0.0],
                vec![0.0, 0.0, 0.0, 0.0, -0.5, 0.0, 0.0],
            ],
            fuel_l_per_h: vec![vec![1.0, 2.0, f64::NAN, 1.0, 1.0, 1.0, 1.0], vec![3.0; 7]],
            position_m: vec![vec![0.0; 7], vec![10.0; 7]],
            ring_length_m: Some(260.0),
            open_road_m: None,
            derived_velocity: 0,
            derived_accel: 0,
        }
    }

    #[test]
    fn braking_events_are_the_metrics_peaks() {
        let p = panel();
        assert_eq!(braking_events(&p, 1.0), vec![(0, 1.0), (0, 3.0)]);
        assert!(braking_events(&p, f64::NAN).is_empty());
        let m = mean_fuel_rate(&p);
        assert_eq!(m[0], 2.0);
        assert_eq!(m[2], 3.0, "a NaN sample is left out of the mean");
    }
}
