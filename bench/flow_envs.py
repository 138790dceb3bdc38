"""Baselines and step rate of ``stopgo/Merge-v0`` and ``stopgo/Bottleneck-v0``.

    python bench/flow_envs.py [--seeds 5] [--steps 200000]

For each environment (its defaults: merge0 and bottleneck0) and each baseline, runs one
episode per seed and prints a markdown table of the return (mean ± sd over seeds), the
mean speed (the time-mean of the mean over the vehicles on the road) and the outflow at
the road's end (vehicles that left, per hour: over the episode and over its second half).
The baselines: no AVs (``av_share=0``), the AVs driving as the humans (``av_controller=
"human"``), FollowerStopper and PI with saturation (stopgo's laws, set point 20 m/s), and
the learner's slots given zero accelerations (``rl``, the AVs holding their speed).
Then times ``gym.make("stopgo/Merge-v0")``'s step (zero actions, episodes reset as they
end) on this process's one core. docs/python.md and BENCHMARKS.md show its output.
"""

from __future__ import annotations

import argparse
import platform
import time

import gymnasium as gym
import numpy as np
import stopgo  # noqa: F401  (registers the environments)

BASELINES = {
    "no AVs": {"av_share": 0.0, "av_controller": "human"},
    "AVs as humans": {"av_controller": "human"},
    "FollowerStopper (U 20 m/s)": {"av_controller": "follower-stopper", "av_u_mps": 20.0},
    "PI with saturation": {"av_controller": "pi-saturation"},
    "zero accelerations": {"av_controller": "rl"},
}


def episode(env_id: str, seed: int, **kw) -> tuple[float, float, float, float, bool]:
    env = gym.make(env_id, **kw)
    env.reset(seed=seed)
    core = env.unwrapped
    zero = np.zeros(env.action_space.shape, np.float32)
    ret, speeds, lefts = 0.0, [], []
    done = term = False
    while not done:
        _, r, term, trunc, info = env.step(zero)
        ret += r
        speeds.append(info["mean_speed_mps"])
        lefts.append(info["left"])
        done = term or trunc
    dt = core._core.sim_step_s * core._core.sims_per_step
    n = len(lefts)
    out_all = lefts[-1] * 3600.0 / (n * dt)
    half = n // 2
    out_half = (lefts[-1] - lefts[half - 1]) * 3600.0 / ((n - half) * dt)
    return ret, float(np.mean(speeds)), out_all, out_half, term


def ms(x) -> str:
    x = np.asarray(x, dtype=float)
    return f"{x.mean():.1f} ± {x.std(ddof=1) if len(x) > 1 else 0.0:.1f}"


def table(env_id: str, seeds: list[int]) -> None:
    print(f"\n{env_id} (defaults), {len(seeds)} seeds ({seeds[0]}-{seeds[-1]})\n")
    print(
        "| baseline | return | mean speed (m/s) | outflow (veh/h) | outflow, 2nd half | collisions |"
    )
    print("|---|---|---|---|---|---|")
    for name, kw in BASELINES.items():
        rows = [episode(env_id, s, **kw) for s in seeds]
        r, v, o, h, c = zip(*rows)
        print(f"| {name} | {ms(r)} | {ms(v)} | {ms(o)} | {ms(h)} | {sum(c)} |")


def rate(env_id: str, steps: int, actions: str) -> list[float]:
    """Steps per second through ``gym.make(env_id)``, 3 repeats of ``steps`` steps after
    1,000 warm-up steps; ``actions``: ``"zero"`` or ``"random"`` (drawn in advance)."""
    env = gym.make(env_id)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    shape = env.action_space.shape
    if actions == "zero":
        pool = np.zeros((1024, *shape), np.float32)
    else:
        lo, hi = env.action_space.low, env.action_space.high
        pool = rng.uniform(lo, hi, size=(1024, *shape)).astype(np.float32)
    out = []
    for rep in range(4):
        n = 1000 if rep == 0 else steps
        t = time.perf_counter()
        for k in range(n):
            _, _, term, trunc, _ = env.step(pool[k & 1023])
            if term or trunc:
                env.reset()
        if rep:
            out.append(n / (time.perf_counter() - t))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--steps", type=int, default=200_000)
    p.add_argument("--rate-only", action="store_true", help="only the step rate")
    a = p.parse_args()
    seeds = list(range(1, a.seeds + 1))
    if not a.rate_only:
        for env_id in ("stopgo/Merge-v0", "stopgo/Bottleneck-v0"):
            table(env_id, seeds)
    print(f"\nstep rate ({platform.machine()}, one process, 3 repeats of {a.steps} steps):")
    print("| environment | actions | min | median |")
    print("|---|---|---|---|")
    for env_id in ("stopgo/Merge-v0", "stopgo/Bottleneck-v0"):
        for actions in ("zero", "random"):
            r = rate(env_id, a.steps, actions)
            print(f"| `{env_id}` | {actions} | {min(r):,.0f} | {np.median(r):,.0f} steps/s |")


if __name__ == "__main__":
    main()
