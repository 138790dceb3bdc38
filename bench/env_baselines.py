#!/usr/bin/env python3
"""Baselines of ``stopgo/Ring-v0``, ``stopgo/Platoon-v0`` and the PettingZoo env (``stopgo.multiagent``):
returns and traffic metrics over several seeds, as markdown tables (mean ± std over seeds).

Baselines (the environments' ``av_controller``; with any but ``"rl"`` the actions are ignored):

- zero accelerations (no control): ``av_controller="rl"``, every action 0 m/s^2 (the AV holds
  its speed, capped by the failsafe's safe speed);
- AV as a human: ``"human"`` (Platoon-v0: the AV is one more IDM driver with the followers'
  noise; the ring: the AVs return to the humans' model after the warm-up);
- FollowerStopper: ``"follower-stopper"`` (Platoon-v0: set point the mean speed of the episode's
  series; the ring: the observer's set point, the mean speed over the AV's previous lap);
- PI with saturation: ``"pi-saturation"``.

Ring-v0 has no ``av_controller``: its rows are Python policies (``stopgo.policies``) and
"holding its speed" (the command is the AV's own speed). Metrics per episode: the return (the environment's default reward; the ring's shared reward,
one agent's return), the speed std (m/s; all speed samples of the AV and its followers, or of
every vehicle on the ring, over the episode), the mean speed of the same samples, and the mean
fuel rate (l/h per vehicle, VT-Micro; a second environment of the same seed and a fuel-only
reward, stepped in lockstep: the reward does not change the dynamics).

    python bench/env_baselines.py [--seeds 5] [--platoon-horizon-s 300] [--ring-horizon-s 300]
"""

from __future__ import annotations

import argparse

import numpy as np
import stopgo
from stopgo import multiagent
from stopgo.env import RingEnv
from stopgo.platoon import PlatoonEnv

BASELINES = [
    ("zero accelerations (no control)", "rl"),
    ("AV as a human", "human"),
    ("FollowerStopper", "follower-stopper"),
    ("PI with saturation", "pi-saturation"),
]


def platoon_episode(av: str, seed: int, horizon_s: float) -> dict:
    env = PlatoonEnv(horizon_s=horizon_s, av_controller=av)
    fuel = PlatoonEnv(horizon_s=horizon_s, av_controller=av, reward_gap=0.0)
    env.reset(seed=seed)
    fuel.reset(seed=seed)
    ret, f, speeds, lead, crashed = 0.0, [], [], [], False
    zero = np.zeros(1)
    done = False
    while not done:
        _, r, term, trunc, _ = env.step(zero)
        _, rf, _, _, _ = fuel.step(zero)
        ret += r
        f.append(-rf)
        s = env.speeds_mps()
        speeds.append(s[:-1])
        lead.append(s[-1])
        done = term or trunc
        crashed |= term
    v = np.array(speeds)
    return {
        "return": ret,
        "speed std (m/s)": v.std(),
        "mean speed (m/s)": v.mean(),
        "fuel (l/h per vehicle)": float(np.mean(f)),
        "leader speed std (m/s)": float(np.std(lead)),
        "collisions": int(crashed),
    }


def ring_episode(av: str, seed: int, horizon_s: float) -> dict:
    kw = dict(horizon_s=horizon_s, av_controller=av)
    if av == "rl":
        kw["action_mode"] = "accel"
    env = multiagent.parallel_env(**kw)
    fuel = multiagent.parallel_env(reward="fuel", **kw)
    env.reset(seed=seed)
    fuel.reset(seed=seed)
    ret, f, speeds, crashed = 0.0, [], [], False
    first = env.agents[0]
    while env.agents:
        acts = {a: np.zeros(1) for a in env.agents}
        _, r, term, _, _ = env.step(acts)
        _, rf, _, _, _ = fuel.step(acts)
        ret += r[first]
        f.append(-rf[first])
        speeds.append(env._core.speeds_mps())
        crashed |= any(term.values())
    v = np.array(speeds)
    return {
        "return": ret,
        "speed std (m/s)": v.std(),
        "mean speed (m/s)": v.mean(),
        "fuel (l/h per vehicle)": float(np.mean(f)),
        "collisions": int(crashed),
    }


RING_BASELINES = [
    ("holding its speed (no control)", None),
    ("FollowerStopper (U 6.5 m/s)", lambda: stopgo.FollowerStopperPolicy(6.5)),
    ("PI with saturation", stopgo.PiSaturationPolicy),
]


def ring_v0_episode(make, seed: int, horizon_s: float) -> dict:
    env = RingEnv(horizon_s=horizon_s)
    fuel = RingEnv(horizon_s=horizon_s, reward="fuel")
    obs, info = env.reset(seed=seed)
    fuel.reset(seed=seed)
    policy = make() if make is not None else None
    if policy is not None:
        policy.reset()
    ret, f, speeds, crashed, done = 0.0, [], [], False, False
    while not done:
        a = np.array([policy(obs) if policy is not None else obs[0]])
        obs, r, term, trunc, _ = env.step(a)
        _, rf, _, _, _ = fuel.step(a)
        ret += r
        f.append(-rf / info["vehicles"])
        speeds.append(env.speeds_mps())
        done = term or trunc
        crashed |= term
    v = np.array(speeds)
    return {
        "return": ret,
        "speed std (m/s)": v.std(),
        "mean speed (m/s)": v.mean(),
        "fuel (l/h per vehicle)": float(np.mean(f)),
        "collisions": int(crashed),
    }


def table(title: str, episode, seeds: int, horizon_s: float, baselines=BASELINES) -> None:
    rows = []
    for name, av in baselines:
        eps = [episode(av, s, horizon_s) for s in range(seeds)]
        rows.append((name, eps))
    keys = list(rows[0][1][0])
    print(f"\n{title} ({seeds} seeds, mean ± std over seeds)\n")
    print("| baseline | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    for name, eps in rows:
        cells = []
        for k in keys:
            x = np.array([e[k] for e in eps], dtype=float)
            if k == "collisions":
                cells.append(f"{int(x.sum())}")
            else:
                cells.append(f"{x.mean():.2f} ± {x.std():.2f}")
        print(f"| {name} | " + " | ".join(cells) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--platoon-horizon-s", type=float, default=300.0)
    ap.add_argument("--ring-horizon-s", type=float, default=300.0)
    args = ap.parse_args()
    table(
        "stopgo/Ring-v0, defaults (22 vehicles, 220-270 m, 75 s warm-up, velocity actions)",
        ring_v0_episode,
        args.seeds,
        args.ring_horizon_s,
        RING_BASELINES,
    )
    table(
        "stopgo/Platoon-v0, defaults (AV + 5 IDM drivers behind the shipped series)",
        platoon_episode,
        args.seeds,
        args.platoon_horizon_s,
    )
    table(
        "stopgo.multiagent.parallel_env(), defaults (220 vehicles, 10 AVs, ring-large's setup)",
        ring_episode,
        args.seeds,
        args.ring_horizon_s,
    )


if __name__ == "__main__":
    main()
