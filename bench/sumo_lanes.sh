#!/usr/bin/env bash
# SUMO (LC2013) against stopgo (MOBIL) on the built-in lane-drop road, one core each
# (BENCHMARKS.md, "Lanes: SUMO side by side").
#   bench/sumo_lanes.sh [DEMAND END STEP]      defaults: 3000 1800 0.1
# The road is the built-in's (SCENARIO, default crates/stopgo-core/scenarios/lane-drop.toml: 10 km,
# 3 lanes narrowing to 2 at 8 km, the leftmost lane ending; its IDM, vehicle length and detectors).
# In SUMO: ../shared/bench/sumo/make_road.py's road (3 lanes for 8 km, 2 for 2 km, IDM cars of
# v0 30 m/s, T 1 s, a 1 m/s^2, b 1.5 m/s^2, s0 2 m, 5 m, sigma 0, speedDev 0, departLane "best",
# departSpeed "max", ballistic update; the script checks its vType against the scenario's model),
# its net rebuilt with a connection file so that the leftmost lane ends as in stopgo (netconvert's
# own guess ends the rightmost), LC2013 with its defaults, and induction loops on every lane at the
# scenario's detectors (60 s periods). In stopgo: the scenario with SUMO's geometry (the route's
# length, read from the net, less 0.1 m; the lane drop where SUMO's `up` lanes end, less 0.1 m; the
# same alignment as bench/sumo_open_road.sh: SUMO's front starts 0.1 m further on), 60 s periods,
# no fuel model, MOBIL with its defaults.
# Two demands, each a run of END s at STEP s on both sides:
#   - DEMAND (default 3,000 veh/h, below the two lanes' capacity: neither side queues): a table of
#     both sides' flows at each detector over the whole periods from WARM s (default 600) to END
#     (the sum over the lanes of the vehicles whose front crossed it: SUMO's nVehEntered), the mean
#     travel time of all complete trips (SUMO's tripinfo duration; stopgo's summary), the lane
#     changes (SUMO's --lanechange-output, by reason; stopgo's summary) and the queues at the
#     entrance; exit status 1 unless the flows before the drop and the mean travel time agree within
#     TOL % (default 10) and neither side queues;
#   - the built-in's demand (TIME_DEMAND, default the scenario's 4,500 veh/h): the same table for
#     information (not checked: the queue at the drop differs), then timings pinned to CPU 0
#     (taskset), REPEATS times each (default 3): SUMO (`sumo -c`, with its loops, tripinfo and
#     per-step summary, no lane-change output) and `stopgo run --threads 1` end to end (its summary,
#     online metrics and detectors, no file); each one's wall and CPU (user + sys) time, minimum and
#     median, vehicle updates (SUMO: `running` summed over its steps; stopgo: from `--timings`, the
#     stage total over its ns per vehicle-step), ending with `ratio: R`, SUMO's median wall time
#     over stopgo's.
# Needs Debian's `sumo` and `sumo-tools` (apt-get install -y sumo sumo-tools); .ci/run does not.
set -euo pipefail
cd "$(dirname "$0")/.."
DEMAND="${1:-3000}"
END="${2:-1800}"
STEP="${3:-0.1}"
SCENARIO="${SCENARIO:-crates/stopgo-core/scenarios/lane-drop.toml}"
TIME_DEMAND="${TIME_DEMAND:-$(python3 -c 'import sys, tomllib; print(tomllib.load(open(sys.argv[1], "rb"))["inflow"]["demand_veh_per_h"])' "$SCENARIO")}"
REPEATS="${REPEATS:-3}"
WARM="${WARM:-600}"
TOL="${TOL:-10}"
MAKE_ROAD="${MAKE_ROAD:-../shared/bench/sumo/make_road.py}"
# shellcheck source=bench/sumo_common.sh
. bench/sumo_common.sh
sumo_prelude sumo_lanes "$MAKE_ROAD" MAKE_ROAD make_road.py
if [ ! -x /usr/bin/time ]; then
  echo "sumo_lanes: /usr/bin/time is missing (apt-get install -y time): it gives the CPU times; nothing was measured" >&2
  exit 1
fi

cargo build --release -q -p stopgo
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

# SUMO's road for DEMAND veh/h in DIR: sumo_road DIR DEMAND. make_road.py's road of the
# scenario's lanes, drop and length; the net rebuilt so that lanes 0 .. n-2 of `up` continue
# into `down` and the leftmost ends; loops per lane at the scenario's detectors (0.1 m further
# along the route than stopgo's fronts); DIR/road.toml, the same road in stopgo.
sumo_road() {
  local dir="$1" demand="$2" at length lanes
  read -r lanes at length < <(python3 -c '
import sys, tomllib
s = tomllib.load(open(sys.argv[1], "rb"))
(d,) = s["lane_drops"]
n = s["road"]["lanes"]
assert d["lane"] == n - 1, "the script builds a drop of the leftmost lane"
print(n, d["at_m"], s["road"]["length_m"])' "$SCENARIO")
  python3 "$MAKE_ROAD" "$dir" "$lanes" "$((lanes - 1))" "$at" "$(python3 -c "print($length - $at)")" "$demand" "$END" "$STEP"
  python3 - "$SCENARIO" "$dir" "$demand" "$END" "$STEP" >"$dir/road.toml" <<'PY'
import subprocess, sys, tomllib
import xml.etree.ElementTree as ET

sc, d = tomllib.load(open(sys.argv[1], "rb")), sys.argv[2]
demand, end, step = float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5])
n = sc["road"]["lanes"]
vt = ET.parse(f"{d}/rou.xml").getroot().find("vType")
m = sc["human"]["model"]
assert m["kind"] == "idm", m["kind"]
want = {"maxSpeed": m["v0_mps"], "tau": m["t_headway_s"], "accel": m["a_max_mps2"],
        "decel": m["b_comf_mps2"], "delta": m["delta"], "minGap": m["s0_m"],
        "length": sc["vehicles"]["length_m"], "speedDev": 0, "sigma": 0}
for k, v in want.items():
    assert float(vt.get(k)) == float(v), f"make_road.py's {k} {vt.get(k)} is not the scenario's {v}"
assert sc.get("noise", {}).get("kind") == "none", "SUMO's IDM has no noise"
# The leftmost lane ends: lane k of `up` into lane k of `down`, for k below n - 1.
con = "".join(f'<connection from="up" to="down" fromLane="{k}" toLane="{k}"/>' for k in range(n - 1))
open(f"{d}/c.con.xml", "w").write(f"<connections>{con}</connections>")
subprocess.run(["netconvert", "-n", f"{d}/n.nod.xml", "-e", f"{d}/e.edg.xml", "-x", f"{d}/c.con.xml",
                "-o", f"{d}/net.xml", "--no-turnarounds"], check=True, stdout=subprocess.DEVNULL)
root = ET.parse(f"{d}/net.xml").getroot()
lanes = {l.get("id"): float(l.get("length")) for e in root.findall("edge") for l in e.findall("lane")}
cons = {(c.get("from"), c.get("fromLane")): c for c in root.findall("connection") if c.get("from") == "up"}
assert sorted(cons) == [("up", str(k)) for k in range(n - 1)], f"connections {sorted(cons)}"
up, via, down = lanes["up_0"], lanes[cons[("up", "0")].get("via")], lanes["down_0"]
route = up + via + down
eps = 0.1  # SUMO's POSITION_EPS: departPos "base" puts the front at the length plus this
loops = []
for k, x in enumerate(sc["detectors"]["positions_m"]):
    p = x + eps
    if p < up:
        edge, pos, count = "up", p, n
    elif p >= up + via:
        edge, pos, count = "down", p - up - via, n - 1
    else:
        raise SystemExit(f"detector {k} at {x} m falls on the junction")
    loops += [f'<inductionLoop id="d{k}_{i}" lane="{edge}_{i}" pos="{pos:.6f}" period="60" file="loops.xml"/>'
              for i in range(count)]
open(f"{d}/add.xml", "w").write(f"<additional>{''.join(loops)}</additional>")
positions = ", ".join(repr(float(x)) for x in sc["detectors"]["positions_m"])
print(f"""name = "sumo-peer-lanes"
description = "SUMO peer of lane-drop: {n} lanes narrowing to {n - 1} at {up - eps:.2f} m, {demand:g} veh/h"
seed = 1
duration_s = {end}
step_s = {step}
output_hz = 1.0

[road]
kind = "open"
length_m = {route - eps!r}
lanes = {n}

[[lane_drops]]
lane = {n - 1}
at_m = {up - eps!r}
merge_zone_m = {sc["lane_drops"][0].get("merge_zone_m", 300.0)!r}

[vehicles]
count = 0
length_m = {float(vt.get("length"))!r}

[human.model]
kind = "idm"
v0_mps = {float(vt.get("maxSpeed"))!r}
t_headway_s = {float(vt.get("tau"))!r}
a_max_mps2 = {float(vt.get("accel"))!r}
b_comf_mps2 = {float(vt.get("decel"))!r}
delta = {float(vt.get("delta"))!r}
s0_m = {float(vt.get("minGap"))!r}

[noise]
kind = "none"

[lane_change]
kind = "{sc["lane_change"]["kind"]}"

[fuel]
kind = "none"

[inflow]
demand_veh_per_h = {demand!r}
arrivals = "regular"
length_m = {float(vt.get("length"))!r}

[detectors]
positions_m = [{positions}]
period_s = 60.0""")
PY
}

# Both sides' runs for DEMAND veh/h: measure LABEL DIR DEMAND CHECK (CHECK 1: exit status 1
# on disagreement, as above).
measure() {
  local label="$1" dir="$2" demand="$3" check="$4"
  sumo_road "$dir" "$demand"
  sumo -c "$dir/road.sumocfg" --no-step-log true --tripinfo-output "$dir/trip.xml" \
    --lanechange-output "$dir/lc.xml" --duration-log.statistics true >"$dir/sumo.log" 2>&1
  target/release/stopgo run "$dir/road.toml" --threads 1 --detectors "$dir/det.csv" >"$dir/stopgo.txt"
  python3 - "$dir" "$label" "$WARM" "$END" "$TOL" "$check" <<'PY'
import csv, re, statistics, sys
import xml.etree.ElementTree as ET
from collections import Counter

d, label, warm, end, tol, check = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5]), sys.argv[6] == "1"
summary = open(f"{d}/stopgo.txt").read()
def field(name):
    return re.search(rf"^{name}:\s+(.*)$", summary, re.M).group(1)
first_k, last_k = int(warm // 60), int(end // 60) - 1
periods = last_k - first_k + 1
xs = [float(x) for x in re.search(r"positions_m = \[(.*)\]", open(f"{d}/road.toml").read()).group(1).split(",")]
drop = float(re.search(r"at_m = (.*)", open(f"{d}/road.toml").read()).group(1))
sumo = Counter()
for iv in ET.parse(f"{d}/loops.xml").getroot().findall("interval"):
    k = int(float(iv.get("begin")) // 60)
    if first_k <= k <= last_k:
        sumo[int(iv.get("id")[1:].split("_")[0])] += int(iv.get("nVehEntered"))
sg = Counter()
for r in csv.DictReader(open(f"{d}/det.csv")):
    k = int(float(r["period_start_s"]) // 60)
    # The detector's total rows (no lane); its per-lane rows beside them are not added again.
    if first_k <= k <= last_k and r["complete"] == "true" and not r.get("lane"):
        sg[int(r["detector"])] += int(r["count"])
trips = ET.parse(f"{d}/trip.xml").getroot().findall("tripinfo")
ts = statistics.fmean(float(t.get("duration")) for t in trips)
m = re.match(r"([0-9.]+) s \(([0-9]+) complete trips\)", field("mean travel time"))
tg, ng = float(m.group(1)), int(m.group(2))
delay = max(float(t.get("departDelay")) for t in trips)
log = open(f"{d}/sumo.log").read()
waiting = int(re.search(r"Waiting: (\d+)", log).group(1))
queued = field("queued")
lc = Counter(c.get("reason") for c in ET.parse(f"{d}/lc.xml").getroot().findall("change"))
rows, ok = [], True
def pct(s, g):
    return 100 * (g - s) / s
for k, x in enumerate(xs):
    s, g = sumo[k] * 60 / periods, sg[k] * 60 / periods
    where = "before" if x < drop else "after"
    rows.append((f"flow at {x:g} m, {where} the drop (veh/h)", s, g, ""))
    if x < drop:
        ok &= abs(g - s) <= tol / 100 * s
rows.append(("mean travel time, all complete trips (s)", ts, tg, f"{len(trips)} / {ng} trips"))
ok &= abs(tg - ts) <= tol / 100 * ts
changes = sum(lc.values())
rows.append(("lane changes", changes, int(field("lane changes").split()[0]),
             "SUMO's by reason: " + ", ".join(f"{r} {c}" for r, c in sorted(lc.items()))))
print(f"{label}: flows over {periods} periods of 60 s from {first_k * 60} s to {(last_k + 1) * 60} s, summed over the lanes")
print("| | SUMO (LC2013) | stopgo (MOBIL) | difference | |")
print("|---|---|---|---|---|")
for name, s, g, note in rows:
    print(f"| {name} | {s:.3f} | {g:.3f} | {pct(s, g):+.2f} % | {note} |")
print(f"entrance: SUMO {waiting} waiting at the end, largest depart delay {delay:.1f} s; stopgo queued {queued}")
noqueue = waiting == 0 and delay < 1.0 and queued.startswith("0 (longest 0)")
if check:
    if not noqueue:
        print(f"{label}: a side queues at the entrance: choose a lower demand", file=sys.stderr)
    if not ok:
        print(f"{label}: SUMO and stopgo DISAGREE beyond {tol:g} % (a flow before the drop or the mean travel time)", file=sys.stderr)
    sys.exit(0 if ok and noqueue else 1)
PY
}

agree=1
mkdir -p "$tmp/check" "$tmp/time"
measure "${DEMAND} veh/h (checked within ${TOL} %)" "$tmp/check" "$DEMAND" 1 || agree=0
measure "${TIME_DEMAND} veh/h (the built-in's demand; not checked)" "$tmp/time" "$TIME_DEMAND" 0

# Timings at TIME_DEMAND on CPU 0: wall, user and sys seconds per run.
sumo_t=()
stopgo_t=()
for _ in $(seq "$REPEATS"); do
  sumo_t+=("$(/usr/bin/time -f '%e,%U,%S' $PIN sumo -c "$tmp/time/road.sumocfg" --no-step-log true --precision 6 \
    --tripinfo-output "$tmp/time/trip2.xml" --summary-output "$tmp/time/summary.xml" 2>&1 >/dev/null | tail -1)")
  stopgo_t+=("$(/usr/bin/time -f '%e,%U,%S' $PIN target/release/stopgo run "$tmp/time/road.toml" --threads 1 \
    --detectors "$tmp/time/det2.csv" --timings 2>&1 >"$tmp/time/timings.txt" | tail -1)")
done
python3 - "$tmp/time" "${sumo_t[*]}" "${stopgo_t[*]}" <<'PY'
import re, statistics, sys
import xml.etree.ElementTree as ET

d = sys.argv[1]
runs = [[[float(x) for x in r.split(",")] for r in a.split()] for a in sys.argv[2:4]]
steps = ET.parse(f"{d}/summary.xml").getroot().findall("step")
sumo_updates = sum(int(s.get("running")) for s in steps)
total, ns = re.search(r"\| all \| ([0-9.]+) \| [0-9.]+ % \| ([0-9.]+) \|", open(f"{d}/timings.txt").read()).groups()
sg_updates = float(total) / (float(ns) * 1e-9)
print(f"vehicle updates: SUMO {sumo_updates:.6g} (sum of running over {len(steps)} steps), "
      f"stopgo {sg_updates:.4g} (its --timings: stage total over ns per vehicle-step)")
med = []
for name, rs, u in (("SUMO", runs[0], sumo_updates), ("stopgo run --threads 1", runs[1], sg_updates)):
    wall = [r[0] for r in rs]
    cpu = [r[1] + r[2] for r in rs]
    med.append((statistics.median(wall), statistics.median(cpu)))
    print(f"{name}: wall min {min(wall):.3f} s, median {med[-1][0]:.3f} s; CPU (user + sys) min {min(cpu):.3f} s, "
          f"median {med[-1][1]:.3f} s over {len(rs)} repeats; {u / med[-1][0] / 1e6:.3f} M vehicle updates/s (median wall)")
print(f"CPU-time ratio (medians): {med[0][1] / med[1][1]:.1f}")
print(f"ratio: {med[0][0] / med[1][0]:.1f}")
PY
if [ "$agree" = 0 ]; then
  echo "sumo_lanes: SUMO and stopgo DISAGREE at ${DEMAND} veh/h (see above)" >&2
  exit 1
fi
