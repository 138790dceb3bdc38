"""``stopgo/Merge-v0`` and ``stopgo/Bottleneck-v0``: FLOW's merge and bottleneck benchmarks.

FLOW (Vinitsky et al. 2018, "Benchmarks for reinforcement learning in mixed-autonomy
traffic", CoRL; flow-project/flow) trains AVs on a highway merge (merge0-2) and a two-stage
lane-drop bottleneck (bottleneck0-2). These environments put the same roads, observations
and rewards on stopgo's engine (docs/envs/merge.md, docs/envs/bottleneck.md):

>>> import gymnasium as gym, stopgo
>>> env = gym.make("stopgo/Merge-v0")                  # merge0: 10 % AVs, 5 slots
>>> env = gym.make("stopgo/Merge-v0", benchmark="merge2")
>>> env = gym.make("stopgo/Bottleneck-v0")
>>> obs, info = env.reset(seed=0)
>>> obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Every step is one call into Rust (``stopgo.RoadEnvCore``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ._stopgo import RoadEnvCore
from .env import _weights

__all__ = ["BENCHMARKS", "BottleneckEnv", "MergeEnv", "RoadEnv"]

#: FLOW's benchmarks (flow/benchmarks/merge0-2.py, bottleneck0-1.py): the AV share (their
#: ``RL_PENETRATION``, ``AV_FRAC``) and
#: the number of controlled slots (``num_rl``; for the bottleneck, stopgo's choice).
BENCHMARKS = {
    "merge0": {"av_share": 0.10, "num_rl": 5},
    "merge1": {"av_share": 0.25, "num_rl": 13},
    "merge2": {"av_share": 0.333, "num_rl": 17},
    "bottleneck0": {"av_share": 0.10, "num_rl": 20},
    "bottleneck1": {"av_share": 0.25, "num_rl": 40},
}

#: What ``av_controller`` can be: the learner's accelerations (``"rl"``), the AVs driving as
#: the humans' IDM (``"human"``), or one of stopgo's laws by name (the baselines).
AV_CONTROLLERS = ("rl", "human", "follower-stopper", "pi-saturation", "trained-human")

_INFO_KEYS = (
    "mean_speed_mps",
    "vehicles",
    "avs",
    "slotted",
    "left",
    "outflow_veh_per_h",
    "queued",
)


def _reward(reward: str | Mapping[str, float]) -> tuple[str, dict]:
    if isinstance(reward, str):
        if reward in ("desired-velocity", "outflow"):
            return reward, {"speed": 0.0, "accel": 0.0, "fuel": 0.0}
        if reward not in ("speed", "accel", "fuel"):
            raise ValueError(
                f"reward: `{reward}` is not desired-velocity, outflow, speed, accel, fuel "
                "or a dict of weights"
            )
    return "weights", _weights(reward)


class RoadEnv(gym.Env):
    """The shared Gymnasium front of :class:`MergeEnv` and :class:`BottleneckEnv`.

    Observation (``Box`` of ``5 * num_rl`` float32): per slot, FLOW's five features of its
    AV: its speed over the road's speed limit, the leader's speed minus its own over the
    limit, the headway over the road's length (the leader's rear, or the end of the AV's
    lane where that is nearer, as a stopped obstacle), its speed minus its follower's over
    the limit, and the follower's headway over the road's length; with no leader the
    limit and the road's length, with no follower 0 and the road's length; empty slots are
    zeros. Speeds are capped at twice the limit, headways at the road's length.

    Action (``Box`` of ``num_rl`` float32): each slotted AV's acceleration in
    ``[-max_decel, max_accel]`` m/s^2 (empty slots' are ignored). An AV takes a free slot in
    order of arrival and keeps it until it leaves; AVs without a slot drive as the humans
    (the scenario's IDM). With ``safe_speed`` (default) the command is capped at Krauss's
    safe speed (FLOW's ``obey_safe_speed``).

    Episode: ``warmup_steps`` (all AVs as humans), then ``horizon_steps`` steps of
    ``sims_per_step`` engine steps of 0.5 s (truncated); a collision ends it (terminated,
    reward ``-collision_penalty``, 0 by default as FLOW's).

    ``av_controller``: ``"rl"`` (default), ``"human"`` (every AV drives as the humans'
    IDM), or a law of stopgo's (``"follower-stopper"``, ``"pi-saturation"``,
    ``"trained-human"``, set point ``av_u_mps``, by default ``target_velocity_mps``), which
    drives every AV while the actions are ignored: the baselines. ``overrides`` change the scenario at dotted paths, as
    ``stopgo.run``'s (``{"inflow.demand_veh_per_h": 1800}``).

    ``info``: ``mean_speed_mps``, ``vehicles`` and ``avs`` on the road, ``slotted``,
    ``left`` (vehicles that left since the warm-up), ``outflow_veh_per_h`` (over the
    outflow window), ``queued`` (arrivals waiting to enter).
    """

    metadata = {"render_modes": []}
    _road = ""
    _defaults: dict[str, Any] = {}

    def __init__(self, *, benchmark: str | None = None, render_mode: str | None = None, **kw):
        if render_mode is not None:
            raise ValueError(f"render_mode: `{render_mode}`: this environment draws nothing")
        opts = dict(self._defaults)
        if benchmark is not None:
            if benchmark not in BENCHMARKS or not benchmark.startswith(self._road):
                names = ", ".join(b for b in BENCHMARKS if b.startswith(self._road))
                raise ValueError(f"benchmark: `{benchmark}` is not one of {names}")
            opts.update(BENCHMARKS[benchmark])
        unknown = set(kw) - set(opts)
        if unknown:
            raise ValueError(f"unknown option(s) {sorted(unknown)} (use {', '.join(sorted(opts))})")
        opts.update(kw)
        for k in ("num_rl", "horizon_steps", "sims_per_step", "warmup_steps"):
            v = opts[k]
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"{k} must be a whole number, got {v!r}")
        if opts["av_controller"] not in AV_CONTROLLERS:
            raise ValueError(
                f"av_controller: `{opts['av_controller']}` is not one of {', '.join(AV_CONTROLLERS)}"
            )
        kind, w = _reward(opts.pop("reward"))
        a_max, d_max = float(opts["max_accel"]), float(opts["max_decel"])
        u = opts.pop("av_u_mps")
        if u is None and opts["av_controller"] not in ("rl", "human"):
            u = opts["target_velocity_mps"]  # a law's set point: the reward's target
        self._core = RoadEnvCore(
            self._road,
            overrides=opts.pop("overrides"),
            av_share=float(opts.pop("av_share")),
            num_rl=int(opts.pop("num_rl")),
            horizon_steps=int(opts.pop("horizon_steps")),
            sims_per_step=int(opts.pop("sims_per_step")),
            warmup_steps=int(opts.pop("warmup_steps")),
            max_accel=float(opts.pop("max_accel")),
            max_decel=float(opts.pop("max_decel")),
            reward=kind,
            target_velocity_mps=float(opts.pop("target_velocity_mps")),
            headway_weight=float(opts.pop("headway_weight")),
            t_min_s=float(opts.pop("t_min_s")),
            outflow_window_s=float(opts.pop("outflow_window_s")),
            outflow_norm_veh_per_h=float(opts.pop("outflow_norm_veh_per_h")),
            reward_speed=w["speed"],
            reward_accel=w["accel"],
            reward_fuel=w["fuel"],
            collision_penalty=float(opts.pop("collision_penalty")),
            safe_speed=bool(opts.pop("safe_speed")),
            av_controller=str(opts.pop("av_controller")),
            av_u_mps=None if u is None else float(u),
        )
        self.render_mode = render_mode
        n = self._core.num_rl
        lo, hi = self._core.obs_bounds
        self.observation_space = spaces.Box(
            np.tile(np.array(lo, np.float32), n),
            np.tile(np.array(hi, np.float32), n),
            dtype=np.float32,
        )
        self.action_space = spaces.Box(-d_max, a_max, shape=(n,), dtype=np.float32)
        self._started = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Starts an episode from ``seed`` (every random stream follows from it)."""
        super().reset(seed=seed)
        if seed is None and not self._started:
            seed = int(self.np_random.integers(2**63))
        obs = self._core.reset(None if seed is None else int(seed))
        self._started = True
        return obs, self._info()

    def _info(self) -> dict:
        return dict(zip(_INFO_KEYS, self._core.traffic()))

    def step(self, action):
        if not self._started:
            raise ValueError("the environment is not reset: call reset()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        obs, reward, terminated, truncated = self._core.step(a)
        return obs, reward, terminated, truncated, self._info()

    def speeds_mps(self) -> np.ndarray:
        """Every vehicle's speed now, m/s (a copy), in the engine's order."""
        return self._core.speeds_mps()

    def time_s(self) -> float:
        """Simulated time now, s (the warm-up included)."""
        return self._core.time_s()

    def vehicles(self) -> dict[str, np.ndarray]:
        """The vehicles on the road now, in the engine's order: ``id``, ``position_m`` (the
        front, m from the road's start), ``speed_mps``, ``lane`` (0 the rightmost), ``is_av``."""
        keys = ("id", "position_m", "speed_mps", "lane", "is_av")
        return dict(zip(keys, self._core.vehicles()))

    def slot_ids(self) -> np.ndarray:
        """The vehicle ids of the AVs in the slots, in slot order."""
        return self._core.slot_ids()

    def scenario_toml(self) -> str:
        """The scenario the episodes run, as TOML (after the options and overrides)."""
        return self._core.scenario_toml()


_COMMON = {
    "overrides": None,
    "sims_per_step": 1,
    "collision_penalty": 0.0,
    "safe_speed": True,
    "av_controller": "rl",
    "av_u_mps": None,
    "headway_weight": 0.1,
    "t_min_s": 1.0,
    "outflow_window_s": 5.0,
    "outflow_norm_veh_per_h": 2000.0,
}


class MergeEnv(RoadEnv):
    """FLOW's merge (``gym.make("stopgo/Merge-v0")``; docs/envs/merge.md).

    Road: one highway lane of 700 m at 30 m/s fed at 2,000 veh/h, and an on-ramp fed at
    100 veh/h whose 200 m acceleration lane ends at 600 m (FLOW's merge node); IDM drivers
    at FLOW's parameters. ``benchmark`` picks merge0 (default: 10 % AVs, 5 slots), merge1
    (25 %, 13) or merge2 (33.3 %, 17); ``av_share`` and ``num_rl`` set them directly.

    Reward (``reward="desired-velocity"``, FLOW's ``WaveAttenuationMergePOEnv``):
    ``max(cost1 + headway_weight * cost2, 0)`` with ``cost1`` FLOW's desired velocity over
    every vehicle (target ``target_velocity_mps``, 20 m/s as merge0-2) and ``cost2`` the sum
    over the slotted AVs of ``min((h / v - t_min_s) / t_min_s, 0)``, h the headway; or
    stopgo's rewards: ``"speed"``, ``"accel"``, ``"fuel"`` or a dict of weights (the means
    over every vehicle on the road of speed, minus squared acceleration, minus fuel rate),
    or ``"outflow"``. Episode: 750 steps of 0.5 s (``horizon_steps``, ``sims_per_step``:
    FLOW's merge0-2 take 2 engine steps a step, ``sims_per_step=2``); accelerations within
    1.5 m/s^2 (``max_accel``, ``max_decel``). See :class:`RoadEnv` for the spaces.
    """

    _road = "merge"
    _defaults = {
        **_COMMON,
        **BENCHMARKS["merge0"],
        "horizon_steps": 750,
        "warmup_steps": 0,
        "max_accel": 1.5,
        "max_decel": 1.5,
        "reward": "desired-velocity",
        "target_velocity_mps": 20.0,
    }


class BottleneckEnv(RoadEnv):
    """FLOW's bottleneck (``gym.make("stopgo/Bottleneck-v0")``; docs/envs/bottleneck.md).

    Road: 985 m at 23 m/s, 4 lanes narrowing to 2 at 550 m and to 1 at 830 m, fed at
    2,500 veh/h; IDM drivers, MOBIL lane changes (the AVs' too). ``benchmark``:
    bottleneck0 (default: 10 % AVs) or bottleneck1 (25 %); ``num_rl`` slots (20 / 40).

    Reward (``reward="outflow"``, FLOW's bottleneck envs): the outflow at the road's end over
    the last ``outflow_window_s`` (5 s: FLOW's 10 steps of 0.5 s) in veh/h, over
    ``outflow_norm_veh_per_h`` (2,000); or ``"desired-velocity"`` (as the merge's, target
    ``target_velocity_mps``) or stopgo's weights. Episode: ``warmup_steps`` 40 (FLOW's),
    then 1,500 steps of 0.5 s (``horizon_steps``: FLOW's bottleneck0.py; its README says
    1,000); accelerations within 3 m/s^2 (FLOW's bottleneck ``max_accel``/``max_decel``).
    See :class:`RoadEnv` for the spaces.
    """

    _road = "bottleneck"
    _defaults = {
        **_COMMON,
        **BENCHMARKS["bottleneck0"],
        "horizon_steps": 1500,
        "warmup_steps": 40,
        "max_accel": 3.0,
        "max_decel": 3.0,
        "reward": "outflow",
        "target_velocity_mps": 20.0,
    }
