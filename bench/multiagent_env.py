"""Joint steps per second of ``stopgo.multiagent`` on ring-large's road with 1,000 AVs.

``ring-large`` (the paper's density, 11.8 m per vehicle, OV-FTL drivers with OU noise, one
FollowerStopper AV per 22) resized to 22,000 vehicles on 260 km: 1,000 AVs, every one an
agent. Two variants, each timed over ``--steps`` joint steps after a warm-up, ``--repeats``
times (min and median):

- ``parallel_env``: PettingZoo's ``env.step(actions)`` with a dict of actions (built in the
  loop from a row of actions drawn in advance) and the dicts it returns;
- ``MultiAgentCore``: the Rust core's ``step(actions)`` alone, arrays in and out.

Usage: ``python bench/multiagent_env.py [--vehicles 22000] [--steps 2000] [--repeats 3]``
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import numpy as np
from stopgo import multiagent


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--vehicles", type=int, default=22_000)
    p.add_argument("--steps", type=int, default=2_000)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--warmup-steps", type=int, default=200)
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args()

    total = args.warmup_steps + args.repeats * args.steps + 10
    env = multiagent.parallel_env(
        "ring-large",
        vehicles=args.vehicles,
        warmup_s=1.0,
        horizon_s=2 * total * 0.05,
        threads=args.threads,
    )
    n = len(env.possible_agents)
    rng = np.random.default_rng(0)
    # Commanded velocities around the ring's equilibrium speed (about 5 m/s here).
    acts = rng.uniform(3.0, 7.0, size=(args.steps, n))
    print(
        f"{args.vehicles} vehicles, {n} agents, step {env._core.step_s} s; "
        f"Python {platform.python_version()}, numpy {np.__version__}"
    )

    def run_env(k: int) -> None:
        agents = env.agents
        env.step(dict(zip(agents, acts[k % args.steps])))

    def run_core(k: int) -> None:
        env._core.step(acts[k % args.steps])

    for name, fn in [("parallel_env", run_env), ("MultiAgentCore", run_core)]:
        env.reset(seed=1)
        for k in range(args.warmup_steps):
            fn(k)
        rates = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            for k in range(args.steps):
                fn(k)
            rates.append(args.steps / (time.perf_counter() - t0))
        print(
            f"| {name} | {min(rates):,.0f} | {statistics.median(rates):,.0f} joint steps/s "
            f"| {statistics.median(rates) * n / 1e6:.2f} M agent-steps/s |"
        )


if __name__ == "__main__":
    main()
