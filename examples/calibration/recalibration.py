#!/usr/bin/env python3
"""The recalibration study of docs/calibration.md, from stopgo's CLI alone (stdlib only).

For each human calibration (`default`: the built-in scenarios; or a folder holding
sugiyama.toml and experiment-{a,b,c}.toml) it prints, as markdown:
- on `sugiyama` (seeds 1-3): the wave speed that `stopgo analyze` measures in the waves interval,
  the largest instantaneous velocity std, the onset, the hardest human deceleration, the share
  of human samples below -4 m/s^2 and collisions;
- on experiments A, B and C (`stopgo study FILE --seeds 10`): the waves interval's std and
  braking against the paper's, the best controlled interval's std, braking and fuel as fractions
  of the waves interval's, seeds with waves before control, collisions, A's 8.00/7.00 m/s std
  ratio, the hardest human deceleration of seed 1, and whether every tolerance of the calibration
  holds (the checks of crates/stopgo-core/tests/control.rs).

    python3 examples/calibration/recalibration.py default examples/calibration/field-speed
"""

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile

PAPER = {"A": (3.31, 8.58, 126.0), "B": (2.36, 9.50, 112.0), "C": (3.85, 9.66, 218.0)}


def sh(args):
    r = subprocess.run(args, capture_output=True, text=True)
    if r.returncode != 0:
        lines = (r.stderr or r.stdout).strip().splitlines()
        raise RuntimeError(lines[-1] if lines else f"exit {r.returncode}")
    return r.stdout


def scenario(cal, name):
    return name if cal == "default" else os.path.join(cal, f"{name}.toml")


def human_decel(path):
    """The hardest human deceleration (m/s^2, negative) and the share of human samples below -4."""
    lo, n, hard = 0.0, 0, 0
    with open(path) as f:
        for row in csv.DictReader(f):
            if row.get("role", "human") != "human":
                continue
            a = float(row["cam_acceleration"])
            n += 1
            lo = min(lo, a)
            hard += a < -4.0
    return lo, 100.0 * hard / max(n, 1)


def ring_run(stopgo, scen, seed, traj):
    """One run of a ring scenario written to traj: (seed, wave speed km/h of the last waves
    interval or None, max inst. std, onset, hardest human decel, % of human samples < -4,
    collisions)."""
    out = sh([stopgo, "run", scen, "--seed", str(seed), "--out", traj])
    collisions = int(out.split("collisions:")[1].split()[0])
    a = json.loads(sh([stopgo, "analyze", traj, "--format", "json"]))
    speeds = [i["wave_speed_mps"] for i in a["intervals"] if i.get("wave_speed_mps") is not None]
    lo, hard = human_decel(traj)
    return (
        seed,
        speeds[-1] * 3.6 if speeds else None,
        a["max_inst_std_mps"],
        a["onset_s"],
        lo,
        hard,
        collisions,
    )


def sugiyama(stopgo, cal, seeds, tmp):
    traj = os.path.join(tmp, "sugiyama.csv")
    return [ring_run(stopgo, scenario(cal, "sugiyama"), seed, traj) for seed in seeds]


def experiment(stopgo, cal, exp, tmp):
    name = f"experiment-{exp.lower()}"
    d = json.loads(sh([stopgo, "study", scenario(cal, name), "--seeds", "10", "--format", "json"]))
    iv = d["intervals"]
    m = lambda i, k: i[k]["mean"]  # noqa: E731
    ws = next(i for i in iv if i["label"].startswith("Waves"))
    best = min(
        (i for i in iv if i["label"].startswith(("Autonomy", "Control"))),
        key=lambda i: m(i, "velocity_std_mps"),
    )
    p_std, p_brake, control_s = PAPER[exp]
    before = sum(1 for o in d["onsets_s"] if o is not None and o < control_s)
    r = {
        "ws_std": m(ws, "velocity_std_mps"),
        "std_vs_paper": m(ws, "velocity_std_mps") / p_std - 1.0,
        "ws_brake": m(ws, "braking_events_per_veh_km"),
        "brake_x": m(ws, "braking_events_per_veh_km") / p_brake,
        "best_std": m(best, "velocity_std_mps") / m(ws, "velocity_std_mps"),
        "best_brake": m(best, "braking_events_per_veh_km")
        / max(m(ws, "braking_events_per_veh_km"), 1e-12),
        "best_fuel": m(best, "fuel_l_per_100km") / m(ws, "fuel_l_per_100km"),
        "before": before,
        "collisions": d["collisions"],
        "ratio_8_7": None,
    }
    if exp == "A":
        s = {i["label"]: m(i, "velocity_std_mps") for i in iv}
        r["ratio_8_7"] = s["Autonomy 8.00m/s"] / s["Autonomy 7.00m/s"]
    traj = os.path.join(tmp, f"{name}.csv")
    sh([stopgo, "run", scenario(cal, name), "--seed", "1", "--out", traj])
    r["decel"] = human_decel(traj)[0]
    r["ok"] = (
        abs(r["std_vs_paper"]) <= 0.25
        and 0.5 <= r["brake_x"] <= 2.0
        and r["best_std"] < 0.5
        and r["best_brake"] < 0.26
        and r["best_fuel"] < 0.78
        and before >= 9
        and r["collisions"] == 0
        and (r["ratio_8_7"] is None or r["ratio_8_7"] > 3.0)
    )
    return r


def f(x, spec):
    return "-" if x is None else format(x, spec)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("calibrations", nargs="+", help="`default` or folders with the four scenarios")
    ap.add_argument("--stopgo", default=os.environ.get("STOPGO_BIN", "target/release/stopgo"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        print(
            "| calibration | seed | wave speed km/h | max inst. std m/s | onset s | hardest human decel m/s^2 | human samples < -4 m/s^2 | collisions |"
        )
        print("|---|---|---|---|---|---|---|---|")
        for cal in args.calibrations:
            for seed, c, std, onset, lo, hard, col in sugiyama(args.stopgo, cal, (1, 2, 3), tmp):
                print(
                    f"| {cal} | {seed} | {f(c, '.1f')} | {std:.2f} | {f(onset, '.1f')} | {lo:.2f} | {hard:.1f} % | {col} |"
                )
        print()
        print(
            "| calibration | exp. | WS std (vs paper) | WS braking (x paper) | best/WS std, braking, fuel | waves before control | A 8.00/7.00 std | hardest human decel (seed 1) | collisions | tolerances |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|")
        for cal in args.calibrations:
            for exp in "ABC":
                try:
                    r = experiment(args.stopgo, cal, exp, tmp)
                except RuntimeError as e:
                    print(f"| {cal} | {exp} | {e} | | | | | | | fail |")
                    continue
                print(
                    f"| {cal} | {exp} | {r['ws_std']:.2f} ({100 * r['std_vs_paper']:+.0f} %) | "
                    f"{r['ws_brake']:.1f} ({r['brake_x']:.2f}x) | {r['best_std']:.2f}, {r['best_brake']:.2f}, "
                    f"{r['best_fuel']:.2f} | {r['before']}/10 | {f(r['ratio_8_7'], '.2f')} | {r['decel']:.2f} | "
                    f"{r['collisions']} | {'hold' if r['ok'] else 'fail'} |"
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
