//! FollowerStopper's regions in the gap / velocity-difference plane (paper
//! figure 3), drawn by evaluating the controller itself: every cell is shaded
//! by the command of [`FollowerStopperParams::command`] (at v_AV = U, so the
//! lead velocity is U + dv) and the boundaries are
//! [`FollowerStopperParams::boundaries`] (equation 1).

use super::{anchored, text, DrawResult, FigureInput, AV_COLOR};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use stopgo_core::analysis::panel::Panel;
use stopgo_core::control::laws::FollowerStopperParams;
use stopgo_core::observe::trajectory::{Role, Trajectory};

/// Velocity-difference range drawn, m/s.
const DV_RANGE_MPS: (f64, f64) = (-7.0, 3.0);
/// Cells across (velocity difference).
const COLUMNS: usize = 200;
/// Cells up (gap).
const ROWS: usize = 240;
/// Shading levels of v_cmd / U.
const LEVELS: f64 = 24.0;

/// Height of the colour bar's title, px from the top.
const BAR_TITLE_Y_PX: i32 = 40;
/// Top of the colour bar, px from the top (its top tick label is centred there).
const BAR_TOP_PX: u32 = 75;

/// A number in a title: at most two decimals, trailing zeros dropped (6.25856 gives 6.26).
pub(crate) fn short_num(x: f64) -> String {
    let s = format!("{x:.2}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// Red (stop) through yellow to green (v_cmd = U).
pub(crate) fn go_color(frac: f64) -> RGBColor {
    let stops = [
        (0.0, (178.0, 24.0, 43.0)),
        (0.5, (250.0, 215.0, 110.0)),
        (1.0, (26.0, 150.0, 80.0)),
    ];
    let f = frac.clamp(0.0, 1.0);
    let k = if f <= 0.5 { 0 } else { 1 };
    let (f0, c0) = stops[k];
    let (f1, c1) = stops[k + 1];
    let u = (f - f0) / (f1 - f0);
    let mix = |a: f64, b: f64| (a + (b - a) * u).round() as u8;
    RGBColor(mix(c0.0, c1.0), mix(c0.1, c1.1), mix(c0.2, c1.2))
}

/// The AV's actual (Δv, Δx) while FollowerStopper (or a trained human
/// running it) drives it: Δv = v_lead − v_AV from the panel's velocities, Δx
/// the trajectory's leader gap; one run of points per stretch of control
/// (samples without a gap or a leader's velocity break a run).
pub fn av_regions_path(tr: &Trajectory, p: &Panel) -> Vec<Vec<(f64, f64)>> {
    let names: Vec<bool> = tr
        .controller_names
        .iter()
        .map(|n| n == "follower-stopper" || n == "trained-human")
        .collect();
    let index_of = |id: u32| p.ids.iter().position(|x| *x == id);
    let time_index = |t: f64| {
        let j = p.times_s.partition_point(|x| *x < t - 1e-6);
        (j < p.times_s.len() && (p.times_s[j] - t).abs() <= 1e-6).then_some(j)
    };
    let mut rows: Vec<usize> = (0..tr.len()).filter(|&k| tr.role[k] == Role::Av).collect();
    rows.sort_by(|a, b| {
        (tr.veh_id[*a], tr.timestamp_s[*a])
            .partial_cmp(&(tr.veh_id[*b], tr.timestamp_s[*b]))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut out = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let mut last_id = None;
    for k in rows {
        let on = names
            .get(tr.controller[k] as usize)
            .copied()
            .unwrap_or(false);
        let point = on
            .then(|| {
                let j = time_index(tr.timestamp_s[k])?;
                let lead = index_of(tr.leader_id[k]?)?;
                let dv = p.velocity_mps[lead][j] - tr.velocity_mps[k];
                let dx = tr.leader_gap_m[k];
                (dv.is_finite() && dx.is_finite()).then_some((dv, dx))
            })
            .flatten();
        if last_id != Some(tr.veh_id[k]) || point.is_none() {
            if cur.len() > 1 {
                out.push(std::mem::take(&mut cur));
            } else {
                cur.clear();
            }
        }
        last_id = Some(tr.veh_id[k]);
        if let Some(q) = point {
            cur.push(q);
        }
    }
    if cur.len() > 1 {
        out.push(cur);
    }
    out
}

/// Gap range drawn for `params`, m.
fn gap_max_m(params: &FollowerStopperParams) -> f64 {
    let top = params.boundaries(DV_RANGE_MPS.0)[2];
    (top * 1.15).max(2.0 * params.dx0_m[2])
}

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput,
) -> DrawResult {
    let fs = input.follower_stopper;
    let u = input.regions_u_mps.max(0.1);
    let (w, _) = root.dim_in_pixel();
    let (plot_area, bar_area) = root.split_horizontally(w.saturating_sub(150));
    let (x0, x1) = DV_RANGE_MPS;
    let y1 = gap_max_m(&fs);
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(
            format!(
                "FollowerStopper regions, shaded by v_cmd at v_AV = U = {} m/s",
                short_num(u)
            ),
            text(21.0),
        )
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d(x0..x1, 0.0..y1)?;
    // Shading: per column, runs of cells of the same level become one rectangle.
    let (dx, dy) = ((x1 - x0) / COLUMNS as f64, y1 / ROWS as f64);
    let mut rects = Vec::new();
    for c in 0..COLUMNS {
        let dv = x0 + (c as f64 + 0.5) * dx;
        let level = |r: usize| {
            let gap = (r as f64 + 0.5) * dy;
            (fs.command(u, gap, dv, u + dv) / u * LEVELS).round()
        };
        let mut r0 = 0;
        while r0 < ROWS {
            let l = level(r0);
            let mut r1 = r0 + 1;
            while r1 < ROWS && level(r1) == l {
                r1 += 1;
            }
            rects.push(Rectangle::new(
                [
                    (x0 + c as f64 * dx, r0 as f64 * dy),
                    (x0 + (c + 1) as f64 * dx, r1 as f64 * dy),
                ],
                go_color(l / LEVELS).filled(),
            ));
            r0 = r1;
        }
    }
    chart.draw_series(rects)?;
    chart
        .configure_mesh()
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .x_desc("Velocity difference Δv = v_lead − v_AV (m/s)")
        .y_desc("Gap Δx (m)")
        .axis_desc_style(text(18.0))
        .label_style(text(15.0))
        .light_line_style(WHITE.mix(0.0))
        .bold_line_style(BLACK.mix(0.15))
        .draw()?;
    let n = 300;
    for k in 0..3 {
        let pts: Vec<(f64, f64)> = (0..=n)
            .map(|i| {
                let dv = x0 + (x1 - x0) * i as f64 / n as f64;
                (dv, fs.boundaries(dv)[k])
            })
            .filter(|(_, g)| *g <= y1)
            .collect();
        chart.draw_series(LineSeries::new(pts, BLACK.stroke_width(2)))?;
        let x_lab = x0 + 0.06 * (x1 - x0);
        chart.draw_series(std::iter::once(Text::new(
            format!("Δx{}", k + 1),
            (x_lab, fs.boundaries(x_lab)[k] + 0.035 * y1),
            text(16.0),
        )))?;
    }
    // The AV's own path through the regions while FollowerStopper drives.
    let n_path: usize = input.av_path.iter().map(Vec::len).sum();
    if n_path > 0 {
        let step = super::stride(n_path, 6000);
        for run in &input.av_path {
            let pts: Vec<(f64, f64)> = run.iter().step_by(step).copied().collect();
            for seg in super::segments(
                &pts.iter().map(|q| q.0).collect::<Vec<_>>(),
                &pts.iter()
                    .map(|q| {
                        if q.0 >= x0 && q.0 <= x1 && q.1 <= y1 {
                            q.1
                        } else {
                            f64::NAN
                        }
                    })
                    .collect::<Vec<_>>(),
                1,
                |_, _| false,
            ) {
                chart.draw_series(LineSeries::new(seg, AV_COLOR.mix(0.7).stroke_width(1)))?;
            }
        }
        chart.draw_series(std::iter::once(Text::new(
            format!("blue: the AV's actual (Δv, Δx) under FollowerStopper, {n_path} samples"),
            (x0 + 0.45 * (x1 - x0), y1 * (0.93 - 0.045 * 6.0)),
            text(15.0).color(&AV_COLOR),
        )))?;
    }
    let xa = x0 + 0.25 * (x1 - x0);
    chart.draw_series(std::iter::once(Text::new(
        "stop: v_cmd = 0",
        (xa, 0.45 * fs.boundaries(xa)[0]),
        anchored(16.0, HPos::Center, VPos::Center),
    )))?;
    let key = [
        &format!(
            "dx0 = [{}, {}, {}] m, d = [{}, {}, {}] m/s²",
            fs.dx0_m[0], fs.dx0_m[1], fs.dx0_m[2], fs.d_mps2[0], fs.d_mps2[1], fs.d_mps2[2]
        ),
        "stop: Δx ≤ Δx1, v_cmd = 0",
        "adaptation 1: Δx1 < Δx ≤ Δx2, v_cmd from 0 to v",
        "adaptation 2: Δx2 < Δx ≤ Δx3, v_cmd from v to U",
        "safe: Δx > Δx3, v_cmd = U",
        "where v = min(max(v_lead, 0), U)  (equation 2)",
    ];
    for (k, line) in key.iter().enumerate() {
        chart.draw_series(std::iter::once(Text::new(
            line.to_string(),
            (x0 + 0.45 * (x1 - x0), y1 * (0.93 - 0.045 * k as f64)),
            text(15.0),
        )))?;
    }
    // Colour bar, its title well above its top tick label.
    let (bw, _) = bar_area.dim_in_pixel();
    bar_area.draw(&Text::new(
        "v_cmd (m/s)",
        (bw as i32 / 2, BAR_TITLE_Y_PX),
        anchored(15.0, HPos::Center, VPos::Center),
    ))?;
    speed_colour_bar(&bar_area, BAR_TOP_PX, u, 1)
}

/// A vertical colour bar of [`go_color`] from 0 (red) to `top` (green) in `area`, its
/// ticks with `decimals` decimals, its top `margin_top_px` below the area's.
pub(crate) fn speed_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    margin_top_px: u32,
    top: f64,
    decimals: usize,
) -> DrawResult {
    let mut bar = ChartBuilder::on(area)
        .margin_top(margin_top_px)
        .margin_bottom(65)
        .margin_right(10)
        .y_label_area_size(45)
        .build_cartesian_2d(0.0..1.0, 0.0..top)?;
    bar.configure_mesh()
        .y_label_formatter(&|y| format!("{y:.decimals$}"))
        .disable_x_mesh()
        .disable_x_axis()
        .label_style(text(14.0))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    let steps = 60;
    bar.draw_series((0..steps).map(|i| {
        let (a, b) = (i as f64 / steps as f64, (i + 1) as f64 / steps as f64);
        Rectangle::new([(0.0, a * top), (1.0, b * top)], go_color(a).filled())
    }))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_map_runs_from_red_to_green() {
        assert_eq!(go_color(0.0), RGBColor(178, 24, 43));
        assert_eq!(go_color(1.0), RGBColor(26, 150, 80));
        assert_eq!(go_color(0.5), RGBColor(250, 215, 110));
        assert_eq!(go_color(-1.0), go_color(0.0));
    }

    #[test]
    fn titles_round_the_set_point() {
        assert_eq!(short_num(6.25856), "6.26");
        assert_eq!(short_num(7.0), "7");
        assert_eq!(short_num(7.5), "7.5");
        let input =
            super::super::FigureInput::regions_only(FollowerStopperParams::default(), 6.25856);
        let svg = super::super::render_svg(super::super::FigureKind::Regions, &input).unwrap();
        assert!(svg.contains("v_AV = U = 6.26 m/s</text>"), "title");
        assert!(!svg.contains("6.25856"));
    }

    #[test]
    fn gap_range_covers_the_outer_boundary() {
        let p = FollowerStopperParams::default();
        assert!(gap_max_m(&p) > p.boundaries(DV_RANGE_MPS.0)[2]);
    }
}
