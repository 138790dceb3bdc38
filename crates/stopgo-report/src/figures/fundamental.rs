//! The fundamental diagram from loop detectors: flow against density, one point per
//! detector and period, over every lane and (on a road of several lanes) per lane,
//! with each series' capacity (its greatest flow) and its densest period marked.
//!
//! **Density** is the hydrodynamic relation `k = q / v_s`, the period's flow over its
//! space-mean speed (the harmonic mean of the crossing speeds; Treiber & Kesting 2013,
//! ch. 3), in veh/km: over every lane the road's density, per lane the lane's. Periods
//! in which nobody crossed have no speed and so no density, and are left out: a jam
//! standing still over a detector for a whole period is not in the picture, so the
//! densest period drawn is a lower bound of the jam density. The run's last, partial
//! period is left out too where complete periods exist.

use super::{framed_chart, nice_top, text, DrawResult, Drawing, Frame, SERIES_COLORS};
use crate::{ReportError, Result};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use stopgo_core::observe::detectors::DetectorRow;

/// Size of the figure, px.
const SIZE_PX: (u32, u32) = (1100, 800);

/// One series of the diagram: every lane, or one lane.
#[derive(Debug, Clone, PartialEq)]
pub struct FdSeries {
    /// The lane (None: every lane).
    pub lane: Option<u16>,
    /// (density veh/km, flow veh/h) of each detector and period with a crossing.
    pub points: Vec<(f64, f64)>,
}

impl FdSeries {
    /// The capacity: the point of greatest flow (None without points).
    pub fn capacity(&self) -> Option<(f64, f64)> {
        self.points
            .iter()
            .copied()
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }

    /// The densest period's density, veh/km (None without points).
    pub fn densest_veh_per_km(&self) -> Option<f64> {
        self.points
            .iter()
            .map(|p| p.0)
            .max_by(|a, b| a.total_cmp(b))
    }

    /// The series' name in the legend.
    pub fn name(&self) -> String {
        match self.lane {
            Some(k) => format!("lane {k}"),
            None => "all lanes".to_string(),
        }
    }
}

/// The density of a row, veh/km: `q / v_s` (NaN without a crossing).
pub fn density_veh_per_km(r: &DetectorRow) -> f64 {
    let v = r.space_mean_speed_mps;
    if r.count > 0 && v.is_finite() && v > 0.0 {
        r.flow_veh_per_h / (3.6 * v)
    } else {
        f64::NAN
    }
}

/// The fundamental diagram of a detector file's rows.
#[derive(Debug, Clone, PartialEq)]
pub struct FundamentalFigure {
    /// Title prefix, e.g. the file's name.
    pub title: String,
    /// Every lane first, then each lane in order (only every lane on one lane).
    pub series: Vec<FdSeries>,
}

impl FundamentalFigure {
    /// The diagram of `rows` (a detector file's). An error where no row has a crossing.
    pub fn of_rows(title: &str, rows: &[DetectorRow]) -> Result<FundamentalFigure> {
        let any_complete = rows.iter().any(|r| r.complete);
        let mut lanes: Vec<Option<u16>> = rows.iter().map(|r| r.lane).collect();
        lanes.sort_unstable();
        lanes.dedup();
        let series: Vec<FdSeries> = lanes
            .into_iter()
            .map(|lane| FdSeries {
                lane,
                points: rows
                    .iter()
                    .filter(|r| r.lane == lane && (r.complete || !any_complete))
                    .map(|r| (density_veh_per_km(r), r.flow_veh_per_h))
                    .filter(|(k, q)| k.is_finite() && q.is_finite())
                    .collect(),
            })
            .collect();
        if series.iter().all(|s| s.points.is_empty()) {
            return Err(ReportError::Invalid(
                "the fundamental diagram needs a period in which a vehicle crossed a detector \
                 (a density is the flow over the space-mean speed); this file has none"
                    .into(),
            ));
        }
        Ok(FundamentalFigure {
            title: title.to_string(),
            series,
        })
    }

    /// Writes `DIR/fundamental.png` (`scale` times its size) and `DIR/fundamental.svg`.
    pub fn write_scaled(&self, dir: &Path, scale: u32) -> Result<[PathBuf; 2]> {
        super::write_drawing(self, dir, scale)
    }

    /// Each series' colour: every lane black, the lanes the figures' colours in order.
    fn color(&self, s: &FdSeries) -> RGBColor {
        match s.lane {
            None => BLACK,
            Some(k) => SERIES_COLORS[k as usize % (SERIES_COLORS.len() - 1)],
        }
    }
}

impl Drawing for FundamentalFigure {
    fn stem(&self) -> String {
        "fundamental".into()
    }

    fn size_px(&self) -> (u32, u32) {
        SIZE_PX
    }

    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        let all = self.series.iter().flat_map(|s| &s.points);
        let k_max = nice_top(all.clone().map(|p| p.0).fold(0.0, f64::max) * 1.05);
        let q_max = nice_top(all.map(|p| p.1).fold(0.0, f64::max) * 1.08);
        let area = root.titled(
            &format!(
                "{}: fundamental diagram from the loop detectors",
                self.title
            ),
            text(24.0),
        )?;
        let area = area.titled(
            "density = flow / space-mean speed; one point per detector and period; \
             triangle: capacity (greatest flow); dashed: densest period",
            text(15.0),
        )?;
        let mut chart = framed_chart(
            &area,
            None,
            (0.0, k_max),
            (0.0, q_max),
            &Frame {
                x_desc: "Density (veh/km)",
                y_desc: "Flow (veh/h)",
                x_fmt: Some(&|x| format!("{x:.0}")),
                y_fmt: Some(&|y| format!("{y:.0}")),
                x_ticks: true,
                x_label_area_px: 50,
            },
        )?;
        // The lanes first, every lane on top.
        for s in self.series.iter().rev() {
            let c = self.color(s);
            let size = if s.lane.is_none() { 4 } else { 3 };
            let label = match (s.capacity(), s.densest_veh_per_km()) {
                (Some((kc, qc)), Some(kj)) => format!(
                    "{}: capacity {qc:.0} veh/h at {kc:.1} veh/km, densest {kj:.1} veh/km",
                    s.name()
                ),
                _ => format!("{}: no crossing", s.name()),
            };
            chart
                .draw_series(
                    s.points
                        .iter()
                        .map(|&p| Circle::new(p, size, c.mix(0.75).filled())),
                )?
                .label(label)
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
            if let Some(kj) = s.densest_veh_per_km() {
                chart.draw_series(DashedLineSeries::new(
                    vec![(kj, 0.0), (kj, q_max)],
                    6,
                    4,
                    c.stroke_width(1),
                ))?;
            }
            if let Some(cap) = s.capacity() {
                chart.draw_series(std::iter::once(TriangleMarker::new(cap, 9, c.filled())))?;
                chart.draw_series(std::iter::once(Text::new(
                    format!(" {:.0}", cap.1),
                    (cap.0, cap.1),
                    text(13.0).color(&c),
                )))?;
            }
        }
        // Upper left: no flow is that high at so low a density.
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(text(14.0))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(lane: Option<u16>, count: u64, v: f64, complete: bool) -> DetectorRow {
        DetectorRow {
            detector: 0,
            position_m: 100.0,
            period_start_s: 0.0,
            period_end_s: 60.0,
            count,
            flow_veh_per_h: count as f64 * 60.0,
            time_mean_speed_mps: v,
            space_mean_speed_mps: v,
            occupancy: 0.1,
            complete,
            lane,
        }
    }

    #[test]
    fn density_is_flow_over_space_mean_speed() {
        // 1800 veh/h at 10 m/s (36 km/h): 50 veh/km.
        assert!((density_veh_per_km(&row(None, 30, 10.0, true)) - 50.0).abs() < 1e-12);
        assert!(density_veh_per_km(&row(None, 0, f64::NAN, true)).is_nan());
    }

    #[test]
    fn series_per_lane_with_capacity_and_densest_period() {
        let rows = [
            row(None, 40, 10.0, true),
            row(Some(0), 25, 5.0, true),
            row(Some(1), 15, 20.0, true),
            row(None, 60, 20.0, true),
            row(Some(0), 0, f64::NAN, true),
            row(None, 90, 30.0, false),
        ];
        let f = FundamentalFigure::of_rows("t", &rows).unwrap();
        let lanes: Vec<_> = f.series.iter().map(|s| s.lane).collect();
        assert_eq!(lanes, vec![None, Some(0), Some(1)]);
        let all = &f.series[0];
        // The partial period is left out; 3600 veh/h at 20 m/s is the capacity.
        assert_eq!(all.points.len(), 2);
        assert_eq!(all.capacity(), Some((3600.0 / 72.0, 3600.0)));
        assert!((all.densest_veh_per_km().unwrap() - 2400.0 / 36.0).abs() < 1e-9);
        assert_eq!(f.series[1].points.len(), 1, "no density without a crossing");
        let svg = super::super::svg_of(&f).unwrap();
        assert!(svg.contains("all lanes: capacity 3600 veh/h"), "{svg}");
        assert!(svg.contains("lane 1: capacity 900 veh/h"));
        assert!(FundamentalFigure::of_rows("t", &[row(None, 0, f64::NAN, true)]).is_err());
    }
}
