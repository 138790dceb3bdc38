//! PI with saturation's own figure (section 3.2, equation 3): the target
//! velocity `U + v_catch min(max((dx - g_l)/(g_u - g_l), 0), 1)` against the
//! gap, computed by the controller's parameters themselves
//! ([`PiSaturationParams::target_velocity`]), with g_l and g_u marked.

use super::{
    framed_chart, legend_row, nice_top, titled_with_legend, DrawResult, FigureInput, Frame, Swatch,
    AV_COLOR, DEFAULT_REGIONS_U_MPS, INTERVAL_PURPLE, PLOT_LEFT_PX,
};
use crate::figures::regions::short_num;
use plotters::coord::Shift;
use plotters::prelude::*;
use stopgo_core::control::laws::PiSaturationParams;

/// The U the figure is drawn for: the mean velocity of the run's controlled
/// intervals (PI's U is the AV's own average speed), else 7 m/s.
pub(crate) fn drawn_u_mps(input: &FigureInput) -> f64 {
    let Some(a) = input.analysis else {
        return DEFAULT_REGIONS_U_MPS;
    };
    let v: Vec<f64> = a
        .intervals
        .iter()
        .filter(|m| {
            let l = m.label.to_ascii_lowercase();
            (l.starts_with("autonomy") || l.starts_with("control")) && m.mean_velocity_mps > 0.0
        })
        .map(|m| m.mean_velocity_mps)
        .collect();
    if v.is_empty() {
        DEFAULT_REGIONS_U_MPS
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Gap range drawn, m.
pub(crate) fn gap_max_m(p: &PiSaturationParams) -> f64 {
    (p.g_upper_m * 1.4).max(p.g_lower_m + 10.0)
}

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput,
) -> DrawResult {
    let p = input.pi_params();
    let u = drawn_u_mps(input);
    let x1 = gap_max_m(&p);
    let y1 = nice_top((u + p.v_catch_mps) * 1.25);
    let (strip, area) = titled_with_legend(
        root,
        &format!(
            "PI with saturation: target velocity against the gap at U = {} m/s",
            short_num(u)
        ),
        true,
    )?;
    let mut chart = framed_chart(
        &area,
        None,
        (0.0, x1),
        (0.0, y1),
        &Frame {
            x_desc: "Gap Δx (m)",
            y_desc: "Velocity (m/s)",
            x_fmt: Some(&|x| format!("{x:.0}")),
            y_fmt: Some(&|y| format!("{y:.1}")),
            x_ticks: true,
            x_label_area_px: 50,
        },
    )?;
    // The target is linear in the gap between its breaks: evaluate it there
    // (and at a few points between, so a law that were not linear would show).
    let mut gaps: Vec<f64> = (0..=40).map(|i| x1 * i as f64 / 40.0).collect();
    gaps.extend([p.g_lower_m, p.g_upper_m]);
    gaps.retain(|g| (0.0..=x1).contains(g));
    gaps.sort_by(f64::total_cmp);
    let pts: Vec<(f64, f64)> = gaps
        .into_iter()
        .map(|gap| (gap, p.target_velocity(u, gap)))
        .collect();
    chart.draw_series(LineSeries::new(pts, AV_COLOR.stroke_width(3)))?;
    chart.draw_series(DashedLineSeries::new(
        vec![(0.0, u), (x1, u)],
        6,
        6,
        BLACK.stroke_width(1),
    ))?;
    for (g, name) in [(p.g_lower_m, "g_l"), (p.g_upper_m, "g_u")] {
        chart.draw_series(DashedLineSeries::new(
            vec![(g, 0.0), (g, y1)],
            8,
            5,
            INTERVAL_PURPLE.stroke_width(2),
        ))?;
        chart.draw_series(std::iter::once(Text::new(
            format!(" {name} = {} m", short_num(g)),
            (g, y1 * 0.08),
            super::text(15.0).color(&INTERVAL_PURPLE),
        )))?;
    }
    chart.draw_series(std::iter::once(Text::new(
        format!(
            "v_catch = {} m/s above U once Δx ≥ g_u",
            short_num(p.v_catch_mps)
        ),
        (p.g_upper_m + 0.02 * x1, u + p.v_catch_mps + 0.05 * y1),
        super::text(15.0),
    )))?;
    legend_row(
        &strip,
        &[
            (
                "target velocity U + v_catch·clamp((Δx − g_l)/(g_u − g_l), 0, 1)".to_string(),
                Swatch::Line(AV_COLOR, 3),
            ),
            (format!("U = {} m/s", short_num(u)), Swatch::Dashed(BLACK)),
            ("g_l, g_u".to_string(), Swatch::Dashed(INTERVAL_PURPLE)),
        ],
        PLOT_LEFT_PX,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_curve_is_the_controllers_target_velocity() {
        let p = PiSaturationParams::default();
        assert!(gap_max_m(&p) > p.g_upper_m);
        let input = FigureInput {
            av_controller: super::super::AvController::PiSaturation(p),
            ..FigureInput::regions_only(Default::default(), 7.0)
        };
        let svg = super::super::render_svg(super::super::FigureKind::Pi, &input).unwrap();
        assert!(svg.contains(" g_l = 7 m</text>") && svg.contains(" g_u = 30 m</text>"));
        assert!(svg.contains("at U = 7 m/s</text>"));
    }
}
