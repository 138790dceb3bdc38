"""Gymnasium environments of the ring: ``stopgo/Ring-v0`` and its vector form.

One AV (or several, evenly spaced) on a ring of human drivers (the paper's
OV-FTL drivers with noise, by default). The humans drive alone through a
warm-up until waves form; then the agent commands the AV. Each episode draws
the ring's length and vehicle count (FLOW's "stabilizing the ring" draws the
length from 220-270 m). Every step is one call into the Rust engine.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ._stopgo import RingBatch

#: Reward presets: weights of (mean speed, mean squared acceleration, total fuel rate).
REWARDS = {
    "speed": {"speed": 1.0, "accel": 0.0, "fuel": 0.0},
    "accel": {"speed": 0.0, "accel": 1.0, "fuel": 0.0},
    "fuel": {"speed": 0.0, "accel": 0.0, "fuel": 1.0},
}


def _weights(reward: str | Mapping[str, float]) -> dict:
    if isinstance(reward, str):
        if reward not in REWARDS:
            raise ValueError(
                f"reward: `{reward}` is not one of {', '.join(REWARDS)} or a dict of weights"
            )
        return REWARDS[reward]
    unknown = set(reward) - {"speed", "accel", "fuel"}
    if unknown:
        raise ValueError(f"reward: unknown weight(s) {sorted(unknown)} (use speed, accel, fuel)")
    return {k: float(reward.get(k, 0.0)) for k in ("speed", "accel", "fuel")}


def _batch(num_rings: int, threads: int, kw: dict) -> RingBatch:
    w = _weights(kw.pop("reward", "speed"))
    return RingBatch(
        num_rings,
        scenario_=kw.pop("scenario", None),
        overrides=kw.pop("overrides", None),
        reward_speed=w["speed"],
        reward_accel=w["accel"],
        reward_fuel=w["fuel"],
        threads=threads,
        **kw,
    )


def _spaces(batch: RingBatch, action_mode: str, v_max_mps: float, a_max_mps2: float):
    n, d = batch.n_avs, batch.obs_dim
    obs_shape = (d,) if n == 1 else (n, d)
    obs = spaces.Box(-np.inf, np.inf, shape=obs_shape, dtype=np.float64)
    if action_mode == "velocity":
        act = spaces.Box(0.0, v_max_mps, shape=(n,), dtype=np.float64)
    else:
        act = spaces.Box(-a_max_mps2, a_max_mps2, shape=(n,), dtype=np.float64)
    return obs, act


def ring_image(positions_m, speeds_mps, length_m, av_index, size=256, v_max_mps=12.0):
    """A top view of the ring as an RGB array ``(size, size, 3)``: cars as squares
    coloured by speed (red stopped, yellow, green at ``v_max_mps``), AVs in blue."""
    img = np.full((size, size, 3), 255, dtype=np.uint8)
    c, r = (size - 1) / 2.0, size * 0.4
    t = np.linspace(0.0, 2.0 * np.pi, 4 * size, endpoint=False)
    img[np.round(c + r * np.sin(t)).astype(int), np.round(c + r * np.cos(t)).astype(int)] = 200
    ang = 2.0 * np.pi * np.asarray(positions_m) / length_m
    f = np.clip(np.asarray(speeds_mps) / v_max_mps, 0.0, 1.0)
    colours = np.stack(
        [255 * np.minimum(1.0, 2.0 - 2.0 * f), 255 * np.minimum(1.0, 2.0 * f), 0 * f], 1
    )
    h = max(2, size // 64)
    for k, (a, col) in enumerate(zip(ang, colours)):
        y, x = int(round(c + r * np.sin(a))), int(round(c + r * np.cos(a)))
        img[max(0, y - h) : y + h + 1, max(0, x - h) : x + h + 1] = (
            (30, 60, 220) if k in av_index else col.astype(np.uint8)
        )
    return img


class RingEnv(gym.Env):
    """The ring with AVs for reinforcement learning (``gym.make("stopgo/Ring-v0")``).

    Observation (per AV): ``history`` stacked ``[v_av_mps, gap_m, dv_mps]``
    (oldest first): with ``observe="sensed"`` (the default) the gap and dv through
    the AV's gap sensor (the scenario's ``av.sensing``: 30 Hz on the step grid, a
    least-squares window, noise if configured), with ``observe="true"`` the true
    state the step sensed; then, with ``observe_all_speeds``,
    every vehicle's speed (padded with zeros to the most vehicles). Shape
    ``(obs_dim,)`` with one AV, ``(n_avs, obs_dim)`` with several.

    Action (per AV): the commanded velocity in m/s (``action_mode="velocity"``)
    or the acceleration in m/s² (``"accel"``), clipped to the action space.

    Reward: ``"speed"`` (mean speed of all vehicles, m/s), ``"accel"`` (minus
    the mean squared acceleration), ``"fuel"`` (minus the total fuel rate, l/h),
    or a dict of weights ``{"speed": 1.0, "accel": 0.1}``; a collision ends the
    episode with ``-collision_penalty``.

    Other keywords: ``n_avs`` (1), ``warmup_s`` (75), ``horizon_s`` (300),
    ``ring_length_m`` ((220, 270), drawn per episode), ``vehicles`` ((22, 22)),
    ``step_s`` (0.1), ``scenario`` (the drivers' scenario, default
    ``ring-human-22``) and ``overrides``, ``v_max_mps`` (30), ``a_max_mps2``
    (3), ``ideal_actuation`` (True: the AV's speed follows its command with a
    0.5 s lag; False: the paper's low-level controller and plant), and
    ``safe_speed`` (True: the command is capped at Krauss's safe speed for the
    gap, as SUMO caps it by default; emergency braking below it acts either way).
    Stepping after an episode ended raises: call ``reset()``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        *,
        action_mode: str = "velocity",
        reward: str | Mapping[str, float] = "speed",
        n_avs: int = 1,
        history: int = 1,
        observe: str = "sensed",
        observe_all_speeds: bool = False,
        warmup_s: float = 75.0,
        horizon_s: float = 300.0,
        ring_length_m: tuple[float, float] = (220.0, 270.0),
        vehicles: tuple[int, int] = (22, 22),
        step_s: float = 0.1,
        scenario: Any = None,
        overrides: Mapping[str, Any] | None = None,
        v_max_mps: float = 30.0,
        a_max_mps2: float = 3.0,
        collision_penalty: float = 100.0,
        ideal_actuation: bool = True,
        safe_speed: bool = True,
        render_mode: str | None = None,
    ):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: `{render_mode}` is not None or rgb_array")
        self.render_mode = render_mode
        self._batch = _batch(
            1,
            1,
            dict(
                reward=reward,
                scenario=scenario,
                overrides=overrides,
                n_avs=n_avs,
                warmup_s=warmup_s,
                horizon_s=horizon_s,
                ring_length_m=tuple(ring_length_m),
                vehicles=tuple(vehicles),
                step_s=step_s,
                action_mode=action_mode,
                v_max_mps=v_max_mps,
                a_max_mps2=a_max_mps2,
                history=history,
                observe=observe,
                observe_all_speeds=observe_all_speeds,
                collision_penalty=collision_penalty,
                ideal_actuation=ideal_actuation,
                safe_speed=safe_speed,
            ),
        )
        self.n_avs = n_avs
        self.observation_space, self.action_space = _spaces(
            self._batch, action_mode, v_max_mps, a_max_mps2
        )
        self._shape = self.observation_space.shape
        self._multi = n_avs > 1
        self._started = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None and not self._started:
            seed = int(self.np_random.integers(2**63))
        obs = self._batch.reset(0, seed)
        self._started = True
        if self._multi:
            obs = obs.reshape(self._shape)
        length, n, avs = self._batch.episode_info(0)
        return obs, {"ring_length_m": length, "vehicles": n, "av_ids": avs}

    def step(self, action):
        if isinstance(action, np.ndarray):
            a = action.tolist() if action.ndim else [float(action)]
        elif isinstance(action, (list, tuple)):
            a = list(action)
        else:
            a = [float(action)]
        obs, reward, terminated, truncated = self._batch.step(0, a)
        if self._multi:
            obs = obs.reshape(self._shape)
        return obs, reward, terminated, truncated, {}

    def render(self):
        """With ``render_mode="rgb_array"``: the ring seen from above (:func:`ring_image`)."""
        if self.render_mode != "rgb_array":
            return None
        length, _, _ = self._batch.episode_info(0)
        av_index = set(self._batch.av_indices(0))
        return ring_image(self._batch.positions_m(0), self.speeds_mps(), length, av_index)

    def speeds_mps(self) -> np.ndarray:
        """Every vehicle's speed now, m/s (a copy): for logging and non-local baselines."""
        return self._batch.speeds_mps(0)


class RingVectorEnv(VectorEnv):
    """``num_envs`` rings stepped in one call into Rust, without a Python loop
    (``gym.make_vec("stopgo/Ring-v0", num_envs=1000, vectorization_mode="vector_entry_point")``).

    Takes :class:`RingEnv`'s keywords and ``threads`` (worker threads of a
    batch step). Autoreset is Gymnasium's next-step mode: the step after an
    episode ends resets that ring (its action ignored), returning its first
    observation with reward 0. Ring ``k`` of ``reset(seed=s)`` is seeded ``s + k``,
    as :class:`gymnasium.vector.SyncVectorEnv` seeds its environments, and gives
    the same episodes as a ``RingEnv`` reset with that seed.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self, num_envs: int = 1, *, threads: int = 1, render_mode: str | None = None, **kwargs: Any
    ):
        if render_mode is not None:
            raise ValueError("RingVectorEnv draws nothing")
        kw = dict(kwargs)
        action_mode = kw.get("action_mode", "velocity")
        v_max, a_max = kw.get("v_max_mps", 30.0), kw.get("a_max_mps2", 3.0)
        for k in ("ring_length_m", "vehicles"):
            if k in kw:
                kw[k] = tuple(kw[k])
        self._batch = _batch(num_envs, threads, kw)
        self.num_envs = num_envs
        self.n_avs = self._batch.n_avs
        self.single_observation_space, self.single_action_space = _spaces(
            self._batch, action_mode, v_max, a_max
        )
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._obs_shape = (num_envs,) + self.single_observation_space.shape
        self._started = False

    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        super().reset(seed=seed if isinstance(seed, int) or seed is None else None)
        if isinstance(seed, (list, tuple)):
            if len(seed) != self.num_envs:
                raise ValueError(f"give {self.num_envs} seeds, got {len(seed)}")
            obs = np.stack([self._batch.reset(k, s) for k, s in enumerate(seed)])
        else:
            if seed is None:
                seed = int(self.np_random.integers(2**62))
            obs = self._batch.reset_all(int(seed))
        self._started = True
        return obs.reshape(self._obs_shape), {}

    def step(self, actions):
        a = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, self.n_avs)
        obs, rewards, terminated, truncated, _returns = self._batch.step_all(a)
        return obs.reshape(self._obs_shape), rewards, terminated, truncated, {}
