#!/usr/bin/env python3
"""The 22-car ring as a reinforcement-learning environment, three ways, side by side:
environment steps per second of

1. SUMO through TraCI (as FLOW drives it): a `sumo` process on a socket;
2. SUMO in-process through libsumo (`import libsumo as traci`, the same API);
3. stopgo: `gymnasium.make("stopgo/Ring-v0")`, the bare `stopgo.env.RingEnv()`, and the
   vector form `stopgo.env.RingVectorEnv(1000, threads=T)`.

One SUMO environment step is what an RL environment's step does there:
`traci.simulationStep()`, every vehicle's speed (`traci.vehicle.getSpeed` for each id),
and the AV's commanded speed (`traci.vehicle.setSpeed` on one vehicle). The SUMO ring is
`shared/bench/sumo/make_ring.py`'s (IDM, 22 cars, 260 m, step 0.1 s); stopgo's is the
environment's default (22 OV-FTL drivers with noise, ring length drawn from 220-270 m per
episode, 75 s warm-up at each reset, 300 s episodes). Actions are drawn before timing:
uniform commands of 0-30 m/s (stopgo's action space), which crash stopgo's AV every few
seconds and so time mostly resets (each replays the warm-up); SUMO's setSpeed keeps a safe
gap and never crashes. Two detail lines put this in view: TraCI reading the speeds through
one subscription a step (how FLOW's kernel reads them), and stopgo with the AV commanded
to 0 m/s (an episode then lasts some 100-140 s instead of a few seconds, so resets are a
small share). The last lines give the medians:
TraCI, libsumo, gym.make, the vector env (best thread count), gym.make over libsumo.

Each variant is warmed up, then timed `--repeats` times; a timed repeat runs until it has
done `--steps` steps or `--max-seconds` seconds have passed, whichever comes first. The
SUMO variants run in child processes (one SUMO per process; Debian's `traci` under
$SUMO_HOME/tools and PyPI's libsumo cannot share one interpreter's `traci` module).
A missing sumo, traci or libsumo skips that variant with a message.

    python bench/ring_env_vs_sumo.py [--steps 20000] [--repeats 3] [--skip-sumo]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DEFAULT_MAKE_RING = REPO.parent / "shared" / "bench" / "sumo" / "make_ring.py"
VEHICLES = 22
STEP_S = 0.1


# --------------------------------------------------------------------------- timing


def time_repeats(step_chunk, chunk, steps, max_seconds, repeats, state=None):
    """Runs `step_chunk(chunk)` until `steps` steps are done or `max_seconds` have passed;
    `repeats` times. Returns [(steps_done, seconds, episode_ends), ...], the episode ends
    counted by `step_chunk` in `state["ends"]`."""
    state = state if state is not None else {"ends": 0}
    out = []
    for _ in range(repeats):
        done, ends0 = 0, state["ends"]
        t0 = time.perf_counter()
        while done < steps:
            n = min(chunk, steps - done)
            step_chunk(n)
            done += n
            if time.perf_counter() - t0 >= max_seconds:
                break
        out.append((done, time.perf_counter() - t0, state["ends"] - ends0))
    return out


# --------------------------------------------------------------------------- SUMO (child)


def sumo_worker(args) -> dict:
    """Runs in a child process: one SUMO variant, returns its timings as a dict."""
    import random

    if args.worker in ("traci", "traci-subscribe"):
        tools = Path(os.environ.get("SUMO_HOME", "/usr/share/sumo")) / "tools"
        if tools.is_dir():
            sys.path.insert(0, str(tools))  # Debian's traci, matching Debian's sumo
        try:
            import traci
        except ImportError as e:
            return {"skip": f"no traci module ({e}); install sumo-tools and set SUMO_HOME"}
        home_bin = Path(os.environ.get("SUMO_HOME", "/usr/share/sumo")) / "bin" / "sumo"
        binary = args.sumo_binary or (str(home_bin) if home_bin.is_file() else shutil.which("sumo"))
        if not binary:
            return {"skip": "no `sumo` binary on PATH (apt-get install sumo sumo-tools)"}
        cmd = [binary, "-c", args.sumocfg]
    else:
        try:
            import libsumo as traci
        except ImportError as e:
            return {"skip": f"no libsumo module ({e}); pip install eclipse-sumo libsumo"}
        cmd = ["sumo", "-c", args.sumocfg]

    traci.start(cmd)
    try:
        version = traci.getVersion()[1]
        traci.simulationStep()  # every vehicle departs at t = 0
        ids = list(traci.vehicle.getIDList())
        if len(ids) != VEHICLES:
            return {"error": f"expected {VEHICLES} vehicles in SUMO, found {len(ids)}"}
        av = ids[0]
        rng = random.Random(0)
        actions = [rng.uniform(0.0, 30.0) for _ in range(args.steps)]  # the AV's commands, m/s
        step, get_speed, set_speed = (
            traci.simulationStep,
            traci.vehicle.getSpeed,
            traci.vehicle.setSpeed,
        )
        cursor = [0]

        def run(n):
            k = cursor[0]
            for i in range(k, k + n):
                step()
                speeds = [get_speed(v) for v in ids]  # noqa: F841 (the observation)
                set_speed(av, actions[i % len(actions)])
            cursor[0] = k + n

        if args.worker == "traci-subscribe":
            # FLOW's own kernel reads vehicles through subscriptions: one round trip a step.
            var_speed = traci.constants.VAR_SPEED
            for v in ids:
                traci.vehicle.subscribe(v, [var_speed])
            get_all = traci.vehicle.getAllSubscriptionResults

            def run(n):
                k = cursor[0]
                for i in range(k, k + n):
                    step()
                    res = get_all()
                    speeds = [res[v][var_speed] for v in ids]  # noqa: F841
                    set_speed(av, actions[i % len(actions)])
                cursor[0] = k + n

        run(args.warmup)
        timings = time_repeats(run, 500, args.steps, args.max_seconds, args.repeats)
        sim_time = traci.simulation.getTime()
    finally:
        traci.close()
    return {
        "version": version,
        "module": str(Path(traci.__file__).parent),
        "timings": timings,
        "sim_time_s": sim_time,
    }


def run_sumo_variant(name, python, sumocfg, args, env):
    cmd = [
        python,
        str(Path(__file__).resolve()),
        "--worker",
        name,
        "--sumocfg",
        sumocfg,
        "--steps",
        str(args.steps),
        "--repeats",
        str(args.repeats),
        "--max-seconds",
        str(args.max_seconds),
        "--warmup",
        str(args.warmup),
    ]
    if args.sumo_binary:
        cmd += ["--sumo-binary", args.sumo_binary]
    try:
        p = subprocess.run(
            cmd,
            check=False,
            capture_output=True,
            text=True,
            env=env,
            timeout=args.warmup + args.repeats * (args.max_seconds + 120) + 120,
        )
    except subprocess.TimeoutExpired:
        return {"skip": "the SUMO child process timed out"}
    for line in reversed(p.stdout.splitlines()):
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT ") :])
    tail = (p.stderr or p.stdout).strip().splitlines()[-3:]
    return {"skip": f"child exited {p.returncode}: " + " | ".join(tail)}


def build_sumo_ring(args, tmp, env):
    make_ring = Path(args.make_ring)
    if not make_ring.is_file():
        return None, f"no {make_ring} (the SUMO peer ring's builder; pass --make-ring)"
    if not shutil.which("netconvert", path=env["PATH"]):
        return None, "no `netconvert` on PATH (apt-get install sumo, or pip install eclipse-sumo)"
    # SUMO stops at its end time: leave room for warm-up and every repeat at full length.
    end_s = (args.warmup + args.repeats * args.steps + 1000) * STEP_S
    p = subprocess.run(
        [
            sys.executable,
            str(make_ring),
            str(tmp),
            str(args.ring_length_m),
            str(VEHICLES),
            f"{end_s:.1f}",
            str(STEP_S),
        ],
        check=False,
        capture_output=True,
        text=True,
        env=env,
    )
    if p.returncode != 0:
        return None, f"make_ring.py failed: {p.stderr.strip().splitlines()[-1:]}"
    return p.stdout.strip().splitlines()[-1], None


# --------------------------------------------------------------------------- stopgo


def stopgo_single(env, args, hold_mps=None):
    """A single environment: actions sampled from its action space before timing (or all
    `hold_mps`), reset when an episode ends (a reset runs the 75 s warm-up)."""
    import numpy as np

    env.reset(seed=0)
    env.action_space.seed(0)
    if hold_mps is None:
        actions = [env.action_space.sample() for _ in range(args.steps)]
    else:
        actions = [np.full(env.action_space.shape, hold_mps)]
    state = {"i": 0, "ends": 0}

    def run(n):
        step, reset, k, m = env.step, env.reset, state["i"], len(actions)
        for i in range(k, k + n):
            _obs, _r, terminated, truncated, _info = step(actions[i % m])
            if terminated or truncated:
                state["ends"] += 1
                reset()
        state["i"] = k + n

    run(args.warmup)
    return time_repeats(run, 500, args.steps, args.max_seconds, args.repeats, state)


def stopgo_vector(env, args, hold_mps=None):
    """The vector env: a pool of sampled action batches (1000 actions each) drawn before
    timing (or all `hold_mps`); Gymnasium's next-step autoreset resets ended rings inside
    `step`."""
    import numpy as np

    env.reset(seed=0)
    env.action_space.seed(0)
    if hold_mps is None:
        pool = [env.action_space.sample() for _ in range(min(args.steps, 64))]
    else:
        pool = [np.full(env.action_space.shape, hold_mps)]
    state = {"i": 0, "ends": 0}

    def run(n):
        step, k = env.step, state["i"]
        for i in range(k, k + n):
            _obs, _r, terminated, truncated, _info = step(pool[i % len(pool)])
            state["ends"] += int((terminated | truncated).sum())
        state["i"] = k + n

    run(max(1, args.warmup // 50))
    return time_repeats(run, 1, args.steps, args.max_seconds, args.repeats, state)


# --------------------------------------------------------------------------- report


def rates(timings):
    r = sorted(t[0] / t[1] for t in timings)
    return r[0], statistics.median(r)


def describe(timings, ends=True):
    return ", ".join(
        f"{t[0]} steps in {t[1]:.2f} s" + (f", {t[2]} episode ends" if ends else "")
        for t in timings
    )


def main():
    ap = argparse.ArgumentParser(
        description="Steps per second of the 22-car ring as an RL environment: SUMO via TraCI, "
        "SUMO via libsumo, stopgo (gym.make, bare RingEnv, RingVectorEnv)."
    )
    ap.add_argument(
        "--steps", type=int, default=20000, help="steps per timed repeat (at most; default 20000)"
    )
    ap.add_argument("--repeats", type=int, default=3, help="timed repeats per variant (default 3)")
    ap.add_argument(
        "--max-seconds",
        type=float,
        default=5.0,
        help="a timed repeat also stops after this many seconds (default 5)",
    )
    ap.add_argument(
        "--warmup", type=int, default=1000, help="untimed warm-up steps (default 1000; vector: /50)"
    )
    ap.add_argument("--skip-sumo", action="store_true", help="time stopgo only")
    ap.add_argument(
        "--ring-length-m", type=float, default=260.0, help="the SUMO ring (default 260; FLOW: 230)"
    )
    ap.add_argument(
        "--vector-envs", type=int, default=1000, help="rings of the vector env (default 1000)"
    )
    ap.add_argument("--threads", default="1,2", help="vector env thread counts (default 1,2)")
    ap.add_argument(
        "--make-ring", default=str(DEFAULT_MAKE_RING), help="shared/bench/sumo/make_ring.py"
    )
    ap.add_argument(
        "--sumo-python",
        default=os.environ.get("SUMO_PYTHON", sys.executable),
        help="interpreter of the SUMO variants (default $SUMO_PYTHON or this one), "
        "e.g. a venv with libsumo",
    )
    ap.add_argument(
        "--sumo-binary", default=None, help="the sumo binary of the TraCI variant (default: PATH)"
    )
    ap.add_argument(
        "--worker", choices=["traci", "traci-subscribe", "libsumo"], help=argparse.SUPPRESS
    )
    ap.add_argument("--sumocfg", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.steps < 1 or args.repeats < 1:
        ap.error("--steps and --repeats must be at least 1")

    if args.worker:
        try:
            res = sumo_worker(args)
        except Exception as e:  # noqa: BLE001 (a SUMO that will not start is a skip)
            res = {"skip": f"{type(e).__name__}: {e}"}
        print("RESULT " + json.dumps(res), flush=True)
        return 0

    import gymnasium
    import stopgo
    import stopgo.env

    threads = [int(t) for t in args.threads.split(",") if t]
    print(
        f"ring env benchmark: {args.repeats} repeats of up to {args.steps} steps or "
        f"{args.max_seconds:g} s each, after {args.warmup} warm-up steps"
    )
    print(
        f"python {platform.python_version()}, stopgo {stopgo.__version__}, gymnasium {gymnasium.__version__}, "
        f"{os.cpu_count()} CPUs, load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    results = {}  # name -> (min, median) steps/s, or a skip reason

    def report(name, timings, note="", ends=True):
        lo, med = rates(timings)
        results[name] = (lo, med)
        print(
            f"  {name}: min {lo:,.0f}, median {med:,.0f} steps/s{note}  [{describe(timings, ends)}]",
            flush=True,
        )

    # ---- SUMO
    if args.skip_sumo:
        for name in ("TraCI", "libsumo"):
            results[name] = "skipped (--skip-sumo)"
        print("SUMO: skipped (--skip-sumo)")
    else:
        env = dict(os.environ)
        env.setdefault("SUMO_HOME", "/usr/share/sumo")
        # PyPI's eclipse-sumo puts netconvert beside the interpreter: a fallback after PATH's.
        env["PATH"] = os.pathsep.join([env.get("PATH", ""), str(Path(sys.executable).parent)])
        with tempfile.TemporaryDirectory(prefix="stopgo-sumo-ring-") as tmp:
            cfg, why = build_sumo_ring(args, tmp, env)
            print(
                f"SUMO ring: {VEHICLES} IDM vehicles, {args.ring_length_m:g} m, step {STEP_S} s"
                + (f" ({cfg})" if cfg else "")
            )
            variants = (
                ("TraCI", "traci"),
                ("TraCI, speeds by subscription", "traci-subscribe"),
                ("libsumo", "libsumo"),
            )
            for name, worker in variants:
                res = (
                    {"skip": why}
                    if why
                    else run_sumo_variant(worker, args.sumo_python, cfg, args, env)
                )
                if "timings" in res:
                    report(
                        name, res["timings"], f"  ({res['version']}, {res['module']})", ends=False
                    )
                else:
                    reason = res.get("skip") or res.get("error")
                    results[name] = f"skipped ({reason})"
                    print(f"  {name}: skipped: {reason}", flush=True)

    # ---- stopgo
    print("stopgo ring env: 22 vehicles, ring 220-270 m per episode, 1 AV, velocity actions")
    env = gymnasium.make("stopgo/Ring-v0")
    report("stopgo gym.make", stopgo_single(env, args))
    env.close()
    env = stopgo.env.RingEnv()
    report("stopgo RingEnv", stopgo_single(env, args))
    # The same with few collisions: sampled commands of up to 30 m/s crash the AV within a
    # few seconds, and every reset replays the 75 s warm-up; SUMO's setSpeed never crashes.
    # (Held at 5 m/s the AV still runs into waves; commanded to stop, an episode lasts
    # some 100-140 s before a collision ends it.)
    report("stopgo RingEnv, AV commanded 0 m/s", stopgo_single(env, args, hold_mps=0.0))
    n = args.vector_envs
    scale = n * VEHICLES / 1e6
    runs = [(t, None) for t in threads] + ([(max(threads), 0.0)] if threads else [])
    for t, hold in runs:
        venv = stopgo.env.RingVectorEnv(n, threads=t)
        timings = stopgo_vector(venv, args, hold_mps=hold)
        venv.close()
        lo, med = rates(timings)
        if hold is None:
            results[f"vector{t}"] = (lo * scale, med * scale)
        label = f"threads={t}" + (f", AVs commanded {hold:g} m/s" if hold is not None else "")
        print(
            f"  stopgo vector {n}x{VEHICLES} {label}: min {lo:,.1f}, median {med:,.1f} steps/s = "
            f"min {lo * scale:.2f}, median {med * scale:.2f} M vehicle-steps/s  [{describe(timings)}]",
            flush=True,
        )

    # ---- summary: the medians
    def fmt(name):
        r = results.get(name)
        return f"{r[1]:.0f} steps/s" if isinstance(r, tuple) else r

    best_t = max(threads, key=lambda t: results[f"vector{t}"][1]) if threads else None
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(
        f"summary (medians of {args.repeats}; vector: best of threads {args.threads}, threads={best_t}):"
    )
    print(f"TraCI: {fmt('TraCI')}")
    print(f"libsumo: {fmt('libsumo')}")
    print(f"stopgo gym.make: {fmt('stopgo gym.make')}")
    if best_t is not None:
        print(
            f"stopgo vector {n}x{VEHICLES}: {results[f'vector{best_t}'][1]:.2f} M vehicle-steps/s"
        )
    lib = results.get("libsumo")
    if isinstance(lib, tuple):
        print(f"ratio stopgo/libsumo: {results['stopgo gym.make'][1] / lib[1]:.2f}")
    else:
        print("ratio stopgo/libsumo: n/a (libsumo skipped)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
