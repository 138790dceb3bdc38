//! A film of a run: the viewer's ring seen from above, drawn frame by frame
//! as PNGs (`frame-00000.png`, ...), and an MP4 of them where Debian's
//! `ffmpeg` is on the PATH (like the paper's supplementary movie).
//!
//! Each frame shows the ring, every car as a rectangle of its length
//! coloured by speed (red stopped, yellow, green fast: the figures' scale),
//! the AV outlined in its colour, and the clock, the instantaneous velocity
//! std and the mean speed.

use crate::figures::{RgbImage, AV_COLOR};
use crate::{font, ReportError, Result};
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use stopgo_core::analysis::panel::Panel;
use stopgo_core::vehicle::Role;

/// Frame size, px (square).
pub const FRAME_PX: u32 = 600;

/// How a film is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilmOptions {
    /// Frames per second of the film.
    pub fps: f64,
    /// Seconds of the run per second of film.
    pub speed: f64,
}

impl Default for FilmOptions {
    fn default() -> Self {
        FilmOptions {
            fps: 30.0,
            speed: 4.0,
        }
    }
}

/// The run's times the frames show: from the first sample, every
/// `speed / fps` s up to the last.
pub fn frame_times_s(p: &Panel, o: &FilmOptions) -> Result<Vec<f64>> {
    if !(o.fps.is_finite() && o.fps > 0.0 && o.speed.is_finite() && o.speed > 0.0) {
        return Err(ReportError::Invalid(format!(
            "film: fps and speed must be positive, got {} and {}",
            o.fps, o.speed
        )));
    }
    let (t0, t1) = match (p.times_s.first(), p.times_s.last()) {
        (Some(a), Some(b)) => (*a, *b),
        _ => {
            return Err(ReportError::Invalid(
                "film: the trajectory has no samples".into(),
            ))
        }
    };
    let step = o.speed / o.fps;
    let n = ((t1 - t0) / step + 1e-9).floor() as usize + 1;
    Ok((0..n).map(|k| t0 + k as f64 * step).collect())
}

/// The sample at or before `t`.
fn sample_at(times: &[f64], t: f64) -> usize {
    times.partition_point(|x| *x <= t + 1e-9).saturating_sub(1)
}

/// Draws the ring at sample `j`.
pub fn draw_frame(
    p: &Panel,
    lengths_m: &[f64],
    inst_std_mps: &[f64],
    title: &str,
    j: usize,
) -> Result<RgbImage> {
    font::ensure_registered();
    let ring = p
        .ring_length_m
        .ok_or_else(|| ReportError::Invalid("film: needs the ring's length".into()))?;
    let v_max = p
        .velocity_mps
        .iter()
        .flatten()
        .copied()
        .filter(|v| v.is_finite())
        .fold(1.0f64, f64::max);
    let s = FRAME_PX;
    let mut pixels = vec![255u8; (s * s * 3) as usize];
    let err = |e: String| ReportError::Figure {
        figure: "film".into(),
        message: e,
    };
    {
        let root = font::TextFix {
            inner: BitMapBackend::with_buffer(&mut pixels, (s, s)),
            mode: font::TextMode::Raster,
            scale: 1,
        }
        .into_drawing_area();
        let (cx, cy, r) = (s as f64 / 2.0, s as f64 / 2.0 + 20.0, s as f64 * 0.38);
        let px_per_m = r / (ring / (2.0 * std::f64::consts::PI));
        let lane = 3.6 * px_per_m;
        let car_w = 1.9 * px_per_m;
        let pt = |x: f64, y: f64| (x.round() as i32, y.round() as i32);
        root.draw(&Circle::new(
            pt(cx, cy),
            r as i32,
            RGBColor(200, 200, 200).stroke_width(lane.round() as u32),
        ))
        .map_err(|e| err(e.to_string()))?;
        let t = p.times_s[j];
        let mut sum = (0.0, 0usize);
        for i in 0..p.n_vehicles() {
            let (pos, v) = (p.position_m[i][j], p.velocity_mps[i][j]);
            if v.is_finite() {
                sum = (sum.0 + v, sum.1 + 1);
            }
            if !pos.is_finite() {
                continue;
            }
            let len = lengths_m.get(i).copied().unwrap_or(4.5);
            let ang = 2.0 * std::f64::consts::PI * (pos - len / 2.0) / ring;
            let (x, y) = (cx + r * ang.cos(), cy - r * ang.sin());
            let (tx, ty) = (-ang.sin(), -ang.cos());
            let (nx, ny) = (ang.cos(), -ang.sin());
            let (hl, hw) = (len * px_per_m / 2.0, car_w / 2.0);
            let corners = |grow: f64| {
                [(1.0, 1.0), (1.0, -1.0), (-1.0, -1.0), (-1.0, 1.0)]
                    .iter()
                    .map(|(a, b)| {
                        pt(
                            x + a * (hl + grow) * tx + b * (hw + grow) * nx,
                            y + a * (hl + grow) * ty + b * (hw + grow) * ny,
                        )
                    })
                    .collect::<Vec<_>>()
            };
            let av = p.roles[i] == Role::Av;
            if av {
                root.draw(&Polygon::new(corners(3.0), AV_COLOR.filled()))
                    .map_err(|e| err(e.to_string()))?;
            }
            let color = if v.is_finite() {
                crate::figures::speed_color(v / v_max)
            } else {
                RGBColor(153, 153, 153)
            };
            root.draw(&Polygon::new(corners(0.0), color.filled()))
                .map_err(|e| err(e.to_string()))?;
        }
        let style = crate::figures::text(15.0);
        let std_now = inst_std_mps.get(j).copied().unwrap_or(f64::NAN);
        for (k, line) in [
            title.to_string(),
            format!("t = {t:.1} s"),
            format!(
                "velocity std {} m/s, mean speed {} m/s",
                fmt2(std_now),
                fmt2(if sum.1 > 0 {
                    sum.0 / sum.1 as f64
                } else {
                    f64::NAN
                })
            ),
        ]
        .iter()
        .enumerate()
        {
            root.draw(&Text::new(
                line.clone(),
                (10, 10 + 20 * k as i32),
                style.clone(),
            ))
            .map_err(|e| err(e.to_string()))?;
        }
        root.present().map_err(|e| err(e.to_string()))?;
    }
    Ok(RgbImage {
        width: s,
        height: s,
        pixels,
    })
}

fn fmt2(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.2}")
    } else {
        "-".into()
    }
}

/// Writes `DIR/frame-NNNNN.png` for every frame ([`frame_times_s`]); returns the paths.
pub fn write_frames(
    p: &Panel,
    lengths_m: &[f64],
    inst_std_mps: &[f64],
    title: &str,
    dir: &Path,
    o: &FilmOptions,
    mut progress: impl FnMut(usize, usize),
) -> Result<Vec<PathBuf>> {
    crate::folder::create_folder(dir)?;
    let times = frame_times_s(p, o)?;
    let mut out = Vec::with_capacity(times.len());
    for (k, t) in times.iter().enumerate() {
        progress(k, times.len());
        let img = draw_frame(p, lengths_m, inst_std_mps, title, sample_at(&p.times_s, *t))?;
        let png = img.to_png()?;
        let path = dir.join(format!("frame-{k:05}.png"));
        std::fs::write(&path, png)
            .map_err(|e| ReportError::Invalid(format!("{}: cannot write: {e}", path.display())))?;
        out.push(path);
    }
    Ok(out)
}

/// Encodes `DIR/frame-%05d.png` as `DIR/ring.mp4` (H.264, yuv420p) with
/// `ffmpeg` where it is on the PATH; Ok(None) where it is not.
pub fn encode_mp4(dir: &Path, fps: f64) -> Result<Option<PathBuf>> {
    let out = dir.join("ring.mp4");
    let status = std::process::Command::new("ffmpeg")
        .args(["-y", "-loglevel", "error", "-framerate"])
        .arg(format!("{fps}"))
        .arg("-i")
        .arg(dir.join("frame-%05d.png"))
        .args(["-pix_fmt", "yuv420p"])
        .arg(&out)
        .stdin(std::process::Stdio::null())
        .status();
    match status {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(ReportError::Invalid(format!("ffmpeg: {e}"))),
        Ok(s) if s.success() => Ok(Some(out)),
        Ok(s) => Err(ReportError::Invalid(format!(
            "ffmpeg failed ({s}) making {}",
            out.display()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panel() -> Panel {
        Panel {
            times_s: vec![0.0, 0.5, 1.0, 1.5, 2.0],
            ids: vec![1, 2],
            roles: vec![Role::Human, Role::Av],
            velocity_mps: vec![vec![0.0; 5], vec![8.0; 5]],
            accel_mps2: vec![vec![0.0; 5], vec![0.0; 5]],
            fuel_l_per_h: vec![vec![f64::NAN; 5], vec![f64::NAN; 5]],
            position_m: vec![vec![10.0; 5], vec![100.0, 104.0, 108.0, 112.0, 116.0]],
            ring_length_m: Some(260.0),
            open_road_m: None,
            derived_velocity: 0,
            derived_accel: 0,
        }
    }

    #[test]
    fn frames_step_by_speed_over_fps() {
        let p = panel();
        let t = frame_times_s(
            &p,
            &FilmOptions {
                fps: 2.0,
                speed: 1.0,
            },
        )
        .unwrap();
        assert_eq!(t, vec![0.0, 0.5, 1.0, 1.5, 2.0]);
        let t = frame_times_s(
            &p,
            &FilmOptions {
                fps: 1.0,
                speed: 1.5,
            },
        )
        .unwrap();
        assert_eq!(t, vec![0.0, 1.5]);
        assert!(frame_times_s(
            &p,
            &FilmOptions {
                fps: 0.0,
                speed: 1.0
            }
        )
        .is_err());
        assert_eq!(sample_at(&p.times_s, 1.2), 2);
    }

    #[test]
    fn a_frame_shows_the_stopped_car_red_and_the_av_outlined() {
        let p = panel();
        let img = draw_frame(&p, &[4.5, 4.5], &[0.1; 5], "x", 0).unwrap();
        let count = |c: [u8; 3]| img.pixels.chunks(3).filter(|x| *x == c).count();
        // The stopped car in the scale's red, the AV's outline in the AV colour.
        assert!(count([178, 24, 43]) > 20);
        assert!(count([AV_COLOR.0, AV_COLOR.1, AV_COLOR.2]) > 20);
    }
}
