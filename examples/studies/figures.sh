#!/bin/sh
# Draws the figures of docs/studies.md from the result files in results/, one folder per
# study under docs/figures/studies/, with each study's spec (--spec: its zipped parameters
# are one axis, its [labels] name the axes and legends, its [axes] are derived x axes). Run from the repository root after `cargo build --release`:
#   sh examples/studies/figures.sh
set -eu
S=${STOPGO:-./target/release/stopgo}
R=examples/studies/results
F=docs/figures/studies
plot() { # study title x interval metric...
  study=$1 title=$2 x=$3 interval=$4; shift 4
  for y in "$@"; do
    "$S" plot "$R/$study.csv" --kind sweep --spec "examples/studies/$study.toml" \
      --x "$x" --y "$y" --interval "$interval" --title "$title" --out "$F/$study"
  done
}
plot set-point "set-point" events.0.u_mps Controlled velocity_std_mps fuel_l_per_100km braking_events_per_veh_km throughput_veh_per_h
plot set-point-stepped "set-point-stepped" events.1.u_mps Controlled velocity_std_mps fuel_l_per_100km throughput_veh_per_h
plot penetration "penetration" vehicles.count "Late control" velocity_std_mps fuel_l_per_100km
plot penetration "penetration" av_share "Late control" velocity_std_mps
plot penetration-k "penetration-k" groups.0.every "Late control" velocity_std_mps
plot penetration-k "penetration-k" av_share "Late control" velocity_std_mps
plot fundamental-diagram "fundamental-diagram" vehicles.count Steady throughput_veh_per_h mean_velocity_mps velocity_std_mps
plot fundamental-diagram-av "fundamental-diagram-av" vehicles.count Steady throughput_veh_per_h mean_velocity_mps velocity_std_mps collisions
plot fundamental-diagram-fs "fundamental-diagram-fs" vehicles.count Steady throughput_veh_per_h mean_velocity_mps velocity_std_mps
plot sensitivity-fs-dx0 "sensitivity-fs-dx0" events.0.u_mps Controlled velocity_std_mps
plot sensitivity-fs-d "sensitivity-fs-d" events.0.u_mps Controlled velocity_std_mps
plot sensitivity-pi-gl "PI g_l" events.0.controller.g_lower_m Controlled velocity_std_mps collisions
plot sensitivity-pi-gu "PI g_u" events.0.controller.g_upper_m Controlled velocity_std_mps collisions
plot sensitivity-pi-vcatch "PI v_catch" events.0.controller.v_catch_mps Controlled velocity_std_mps mean_velocity_mps collisions
plot sensitivity-pi-window "PI window" events.0.controller.window_s Controlled velocity_std_mps collisions
for lanes in 2 3; do
  plot multilane-penetration-fs-${lanes}lane "multilane-penetration-fs-${lanes}lane" av_share Controlled velocity_std_mps fuel_l_per_100km braking_events_per_veh_km throughput_veh_per_h cut_ins
  plot multilane-penetration-pi-${lanes}lane "multilane-penetration-pi-${lanes}lane" av_share Controlled velocity_std_mps throughput_veh_per_h cut_ins
  plot multilane-fs-gap-${lanes}lane "multilane-fs-gap-${lanes}lane" events.0.controller.dx0_m.1 Controlled velocity_std_mps throughput_veh_per_h cut_ins collisions
done
