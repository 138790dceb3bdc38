#!/usr/bin/env python3
"""Steps per second of ``stopgo/Platoon-v0``: the single environment through ``gym.make``
(its wrappers included) and the vector form's environment-steps per second
(``gym.make_vec("stopgo/Platoon-v0", num_envs=N)``, one call into Rust per vector step),
all on one core.

The default environment: the AV and 5 IDM drivers behind a leader replayed from the shipped
series, 300 s episodes of 0.1 s steps, the sensed observation, the fuel and gap reward.
Actions are drawn before timing, uniform over [-3, 1.5] m/s^2. Single env: episodes are reset
inside the timed loop; vector env: autoreset (next step), so resets are included. Each
variant: a warm-up, then ``--repeats`` timed runs of about ``--steps`` environment steps;
min and median.

    taskset -c 0 python bench/platoon_vector_env.py [--steps 300000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np
import stopgo  # noqa: F401  (registers stopgo/Platoon-v0)


def single_rate(env, actions, steps: int) -> float:
    env.reset(seed=0)
    n = len(actions)
    t = time.perf_counter()
    for k in range(steps):
        _, _, terminated, truncated, _ = env.step(actions[k % n])
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - t)


def vector_rate(env, actions, steps: int) -> float:
    env.reset(seed=0)
    n = len(actions)
    calls = max(1, steps // env.num_envs)
    t = time.perf_counter()
    for k in range(calls):
        env.step(actions[k % n])
    return calls * env.num_envs / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300_000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--num-envs", type=int, nargs="+", default=[1, 16, 256, 1024])
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    env = gym.make("stopgo/Platoon-v0")
    acts = [np.array([a]) for a in rng.uniform(-3.0, 1.5, size=10_000)]
    single_rate(env, acts, 1000)
    r = [single_rate(env, acts, args.steps) for _ in range(args.repeats)]
    print(
        f'gym.make("stopgo/Platoon-v0"): min {min(r):,.0f}  median {statistics.median(r):,.0f} steps/s'
    )
    for n in args.num_envs:
        v = gym.make_vec("stopgo/Platoon-v0", num_envs=n)
        acts = [rng.uniform(-3.0, 1.5, size=(n, 1)) for _ in range(64)]
        vector_rate(v, acts, 10 * n)
        r = [vector_rate(v, acts, args.steps) for _ in range(args.repeats)]
        print(
            f'gym.make_vec("stopgo/Platoon-v0", num_envs={n}): min {min(r):,.0f}  '
            f"median {statistics.median(r):,.0f} env-steps/s"
        )


if __name__ == "__main__":
    main()
