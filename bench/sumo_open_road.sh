#!/usr/bin/env bash
# SUMO against stopgo on the same one-lane open road, one core each, in one invocation
# (BENCHMARKS.md, "Open road: SUMO side by side").
#   bench/sumo_open_road.sh [L1 L2 DEMAND END STEP]      defaults: 5000 5000 1800 3600 0.1
# Builds the road in SUMO with ../shared/bench/sumo/make_road.py (one lane of L1 + L2 metres,
# DEMAND veh/h of IDM cars, v0 = 30 m/s, T = 1 s, a = 1 m/s^2, b = 1.5 m/s^2, s0 = 2 m, length
# 5 m, no noise, regular arrivals inserted at the largest safe speed, free outflow, induction loops
# 1 km before L1, 30 m before L1 and 1 km after L1 with 60 s periods; END seconds at a STEP-second
# step) and the same road as a stopgo scenario, then
#   - compares them over the periods after the road has filled (from WARM s, default 600: the
#     first vehicle, at 30 m/s on an empty road, leaves a 10 km road at 333 s, so a vehicle that
#     enters from 600 s drives behind vehicles all the way, and the last loop has seen vehicles
#     since 200 s): the flow at each loop (vehicles whose front crossed it, per 60 s
#     period; SUMO's nVehEntered) and the mean travel time, entry to exit, of the vehicles that
#     entered from WARM s and left by END; a table of both sides' numbers, and exit status 1
#     unless both agree within 2 %;
#   - times, pinned to CPU 0 (taskset), REPEATS times each (default 3): SUMO (`sumo -c`, with
#     its loops, tripinfo and per-step summary), stopgo's engine (the `throughput` example of
#     stopgo-core: no observer, no output) and `stopgo run` end to end (its summary and online
#     metrics at every step, no file), printing each one's minimum and median, ending with
#     `ratio: R` (the engine's vehicle updates per second over SUMO's, medians, as in
#     bench/sumo_vs_stopgo.sh). Vehicle updates are the sum over steps of the vehicles on the
#     road: SUMO's from its summary (`running` per step), stopgo's from its trajectory (rows).
# Alignment of the two: SUMO's departPos="base" puts a vehicle's front at its length plus 0.1 m
# (POSITION_EPS; tripinfo's departPos is 5.10), stopgo's inflow at its length (rear at 0); SUMO's
# vehicle arrives when its front passes the end of its last lane (arrivalPos "max"), stopgo's
# leaves when its front passes the road's end. So stopgo's road is SUMO's route length (its lanes
# and the junction's internal lane, read from the net) less 0.1 m, and each loop sits 0.1 m
# before SUMO's position along the route: both cover 9,995.0 m front to front. Travel time is
# SUMO tripinfo's duration (arrival - depart) and stopgo's exit step minus entry step.
# Until `stopgo run --detectors` lands, stopgo's flows and travel times come from its trajectory
# file (`--out`, every step), in stopgo_measures below; switching is a change to that function
# only (it writes the same small JSON from the detectors' file and the summary).
# Needs Debian's `sumo` and `sumo-tools` (apt-get install -y sumo sumo-tools); .ci/run does not.
set -euo pipefail
cd "$(dirname "$0")/.."
L1="${1:-5000}"
L2="${2:-5000}"
DEMAND="${3:-1800}"
END="${4:-3600}"
STEP="${5:-0.1}"
REPEATS="${REPEATS:-3}"
WARM="${WARM:-600}"
MAKE_ROAD="${MAKE_ROAD:-../shared/bench/sumo/make_road.py}"
export SUMO_HOME="${SUMO_HOME:-/usr/share/sumo}"

if ! command -v sumo >/dev/null 2>&1 || ! command -v netconvert >/dev/null 2>&1; then
  echo "sumo_open_road: SUMO is missing (sumo and netconvert not on PATH): apt-get install -y sumo sumo-tools; nothing was measured" >&2
  exit 1
fi
if [ ! -f "$MAKE_ROAD" ]; then
  echo "sumo_open_road: $MAKE_ROAD not found (set MAKE_ROAD to shared/bench/sumo/make_road.py)" >&2
  exit 1
fi
PIN=""
if command -v taskset >/dev/null 2>&1; then PIN="taskset -c 0"; fi

cargo build --release -q -p stopgo
cargo build --release -q -p stopgo-core --example throughput
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
python3 "$MAKE_ROAD" "$tmp/sumo" 1 1 "$L1" "$L2" "$DEMAND" "$END" "$STEP"
cfg="$tmp/sumo/road.sumocfg"
# The same model in both: every vehicle's desired speed 30 m/s (speedDev="0"; SUMO's default
# draws one per vehicle) and the ballistic update (in make_road.py's cfg; SUMO's default is
# Euler). make_road.py writes speedDev="0" already; add it where a version does not.
grep -q 'speedDev=' "$tmp/sumo/rou.xml" || sed -i 's/<vType id="idm" /<vType id="idm" speedDev="0" /' "$tmp/sumo/rou.xml"
grep -q 'step-method.ballistic value="true"' "$cfg"
SUMO_OPTS=(--no-step-log true --precision 6 --tripinfo-output "$tmp/trip.xml" --summary-output "$tmp/summary.xml")

# The same road as a stopgo scenario: SUMO's route length less 0.1 m, the loops 0.1 m before
# SUMO's positions along the route (above), the IDM of make_road.py, regular arrivals
# (vehsPerHour), insertion with SUMO's minGap.
python3 - "$tmp/sumo/net.xml" "$tmp/sumo/add.xml" "$DEMAND" "$END" "$STEP" "$tmp/loops.txt" >"$tmp/road.toml" <<'PY'
import sys
import xml.etree.ElementTree as ET

net, add, demand, end, step = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5])
loops_txt = open(sys.argv[6], "w")
lanes = {}
for edge in ET.parse(net).getroot().findall("edge"):
    for lane in edge.findall("lane"):
        lanes[lane.get("id")] = float(lane.get("length"))
route = ["up_0", [k for k in lanes if k.startswith(":b_")][0], "down_0"]
offset, at = {}, 0.0
for lane in route:
    offset[lane], at = at, at + lanes[lane]
eps = 0.1  # SUMO's POSITION_EPS: departPos "base" is the vehicle's length plus this
loops = [(d.get("id"), offset[d.get("lane")] + float(d.get("pos")) - eps)
         for d in ET.parse(add).getroot().findall("inductionLoop")]
for name, x in loops:
    print(name, repr(x), file=loops_txt)
loops_txt.close()
print(f"""name = "sumo-peer-road"
description = "SUMO peer open road: one lane of {at - eps} m, {demand} veh/h of IDM cars, SUMO's loops"
seed = 1
duration_s = {end}
step_s = {step}
output_hz = {1.0 / step}

[road]
kind = "open"
length_m = {at - eps!r}

[vehicles]
count = 0
length_m = 5.0

[human.model]
kind = "idm"
v0_mps = 30.0
t_headway_s = 1.0
a_max_mps2 = 1.0
b_comf_mps2 = 1.5
delta = 4.0
s0_m = 2.0

[noise]
kind = "none"

[fuel]
kind = "none"

[inflow]
demand_veh_per_h = {demand!r}
arrivals = "regular"
length_m = 5.0
min_gap_m = 2.0

[detectors]
positions_m = [{", ".join(repr(x) for _, x in loops)}]
period_s = 60.0
""")
PY

# stopgo's measures, as one small JSON file ($tmp/stopgo.json): per loop (in [detectors]'
# order) the count of fronts crossing it per period, the vehicle updates, and per vehicle its
# entry and exit step. Today from the trajectory file of every step; with `stopgo run
# --detectors OUT.csv` the counts come from OUT.csv (and the window's travel times still need
# entries and exits per vehicle, which RoadCounts' mean over all trips does not give).
stopgo_measures() {
  target/release/stopgo run "$tmp/road.toml" --out "$tmp/traj.csv" >/dev/null
  python3 - "$tmp/traj.csv" "$tmp/loops.txt" "$STEP" "$END" >"$tmp/stopgo.json" <<'PY'
import csv, json, sys

path, loops_txt, step, end = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
loops = [(n, float(x)) for n, x in (line.split() for line in open(loops_txt))]
prev, first, last, counts, rows = {}, {}, {}, {n: {} for n, _ in loops}, 0
with open(path, newline="") as f:
    r = csv.reader(f)
    h = next(r)
    iv, it, ix = h.index("veh_id"), h.index("timestamp"), h.index("cam_distance")
    for row in r:
        rows += 1
        v, t, x = int(row[iv]), float(row[it]), float(row[ix])
        p = prev.get(v)
        if p is None:
            first[v] = t
        else:
            for n, pos in loops:
                if p[1] < pos <= x:  # the front crossed the loop in this step
                    tc = p[0] + (t - p[0]) * (pos - p[1]) / (x - p[1])
                    k = int(tc // 60.0)
                    counts[n][k] = counts[n].get(k, 0) + 1
        prev[v] = (t, x)
        last[v] = t
# A vehicle leaves in the step after its last row (it is removed once its front passes the end);
# one whose last row is at the end is still on the road.
trips = [[first[v], last[v] + step] for v in first if last[v] < end - step / 2]
json.dump({"updates": rows, "counts": counts, "trips": trips}, sys.stdout)
PY
  rm -f "$tmp/traj.csv"
}

now() { date +%s.%N; }
sumo_s=()
stopgo_s=()
run_s=()
for _ in $(seq "$REPEATS"); do
  t0="$(now)"
  $PIN sumo -c "$cfg" "${SUMO_OPTS[@]}" >/dev/null
  t1="$(now)"
  sumo_s+=("$(python3 -c "print($t1 - $t0)")")

  out="$($PIN target/release/examples/throughput "$tmp/road.toml")"
  stopgo_s+=("$(sed -n 's/.* vehicle updates in \([0-9.]*\) s.*/\1/p' <<<"$out")")

  t0="$(now)"
  $PIN target/release/stopgo run "$tmp/road.toml" >/dev/null
  t1="$(now)"
  run_s+=("$(python3 -c "print($t1 - $t0)")")
done
stopgo_measures

python3 - "$tmp" "$WARM" "$END" "${sumo_s[*]}" "${stopgo_s[*]}" "${run_s[*]}" <<'EOF'
import json, statistics, sys
import xml.etree.ElementTree as ET

tmp, warm, end = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
times = [[float(x) for x in a.split()] for a in sys.argv[4:7]]
sg = json.load(open(f"{tmp}/stopgo.json"))
sg["counts"] = {n: {int(k): c for k, c in ks.items()} for n, ks in sg["counts"].items()}
loops = [line.split()[0] for line in open(f"{tmp}/loops.txt")]
first_k, last_k = int(warm // 60), int(end // 60) - 1  # the whole periods from WARM s to END s
periods = last_k - first_k + 1

sumo_counts = {n: {} for n in loops}
for iv in ET.parse(f"{tmp}/sumo/loops.xml").getroot().findall("interval"):
    sumo_counts[iv.get("id")][int(float(iv.get("begin")) // 60)] = int(iv.get("nVehEntered"))
steps = ET.parse(f"{tmp}/summary.xml").getroot().findall("step")
sumo_updates = sum(int(s.get("running")) for s in steps)
sumo_trips = [(float(t.get("depart")), float(t.get("duration")))
              for t in ET.parse(f"{tmp}/trip.xml").getroot().findall("tripinfo")]
sg_trips = [(a, b - a) for a, b in sg["trips"]]

def flow(counts):  # veh/h over the window's periods
    return sum(counts.get(k, 0) for k in range(first_k, last_k + 1)) * 3600.0 / (periods * 60.0)

def travel(trips):  # the vehicles that entered from WARM s (and left by the end)
    tt = [d for t, d in trips if t >= warm - 1e-9]
    return statistics.fmean(tt), len(tt)

rows, ok = [], True
for n in loops:
    s, g = flow(sumo_counts[n]), flow(sg["counts"].get(n, {}))
    per = [(sumo_counts[n].get(k, 0), sg["counts"].get(n, {}).get(k, 0)) for k in range(first_k, last_k + 1)]
    worst = max(abs(a - b) for a, b in per)
    rows.append((f"flow at {n} (veh/h)", s, g, f"periods differ by at most {worst} vehicle(s)"))
    ok &= abs(g - s) <= 0.02 * s
(ts, ns), (tg, ng) = travel(sumo_trips), travel(sg_trips)
rows.append(("mean travel time (s)", ts, tg, f"{ns} / {ng} trips entered from {warm:g} s"))
ok &= abs(tg - ts) <= 0.02 * ts
ta = statistics.fmean(d for _, d in sumo_trips), statistics.fmean(d for _, d in sg_trips)
rows.append(("mean travel time, all trips (s)", ta[0], ta[1], f"{len(sumo_trips)} / {len(sg_trips)} trips"))
print(f"open road: {periods} periods of 60 s from {first_k * 60} s to {(last_k + 1) * 60} s")
print("| | SUMO | stopgo | difference | |")
print("|---|---|---|---|---|")
for name, s, g, note in rows:
    print(f"| {name} | {s:.3f} | {g:.3f} | {100 * (g - s) / s:+.3f} % | {note} |")

updates = {"SUMO": sumo_updates, "stopgo": sg["updates"]}
print(f"vehicle updates: SUMO {sumo_updates:.6g} (sum of running over {len(steps)} steps), "
      f"stopgo {sg['updates']:.6g} (trajectory rows)")
names = [("SUMO", "SUMO"), ("stopgo engine", "stopgo"), ("stopgo run", "stopgo")]
rate = [lambda s, u=updates[k]: u / s / 1e6 for _, k in names]
for (name, _), r, ts in zip(names, rate, times):
    print(f"{name}: wall min {min(ts):.3f} s, median {statistics.median(ts):.3f} s over {len(ts)} "
          f"repeats; {r(min(ts)):.3f} M vehicle updates/s at the minimum, "
          f"{r(statistics.median(ts)):.3f} at the median")
sumo, eng, run = (r(statistics.median(ts)) for r, ts in zip(rate, times))
print(f"stopgo run: {run:.2f} M vehicle updates/s, {run / sumo:.0f} times SUMO (medians)")
print(f"SUMO: {sumo:.3f} M vehicle updates/s")
print(f"stopgo: {eng:.2f} M vehicle updates/s")
print(f"ratio: {eng / sumo:.0f}")
if not ok:
    print("sumo_open_road: SUMO and stopgo DISAGREE (a loop's flow or the mean travel time beyond 2 %):"
          " the figures above are not of the same work", file=sys.stderr)
    sys.exit(1)
EOF
