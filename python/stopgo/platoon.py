"""``stopgo/Platoon-v0``: an AV and N human drivers behind a recorded leader.

The setup of the field's RL controllers (one AV and 5 IDM followers behind a
leader replayed from recorded drives, 0.1 s steps, IDM v0 45 m/s, T 1 s,
a 1.3, b 2, s0 2, acceleration noise 0.3, accelerations clipped to
[-3, 1.5] m/s^2). Each episode draws a series from a folder of ``t_s, v_mps``
CSV files and a start time in it. Every step is one call into the Rust engine
(``PlatoonCore``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ._stopgo import PlatoonBatch, PlatoonCore

#: The shipped leader series: speeds of ring-road drivers of ``stopgo run ring-human-22``
#: (python/stopgo/series/README.md says how each was made).
DEFAULT_SERIES_DIR = Path(__file__).resolve().parent / "series"

#: The field's IDM followers: v0_mps, t_headway_s, a_max_mps2, b_comf_mps2, s0_m.
FIELD_IDM = {"v0_mps": 45.0, "t_headway_s": 1.0, "a_max_mps2": 1.3, "b_comf_mps2": 2.0, "s0_m": 2.0}


def series_files(series_dir: str | os.PathLike) -> list[str]:
    """The ``*.csv`` files of ``series_dir``, sorted by name (a ValueError if none)."""
    d = Path(series_dir)
    if not d.is_dir():
        raise ValueError(f"series_dir: {d} is not a folder")
    files = sorted(str(p) for p in d.glob("*.csv") if p.is_file())
    if not files:
        raise ValueError(f"series_dir: {d} has no *.csv files (give files of t_s, v_mps)")
    return files


#: What ``av_controller`` can be: the learner's actions (``"rl"``), the AV as one more human
#: driver (``"human"``), or one of stopgo's laws by name (the baselines), as Merge-v0's.
AV_CONTROLLERS = ("rl", "human", "follower-stopper", "pi-saturation", "trained-human")


def _idm(idm: Mapping[str, float] | None) -> tuple:
    p = dict(FIELD_IDM)
    if idm is not None:
        unknown = set(idm) - set(FIELD_IDM)
        if unknown:
            raise ValueError(
                f"idm: unknown parameter(s) {sorted(unknown)} (use {', '.join(FIELD_IDM)})"
            )
        p.update({k: float(v) for k, v in idm.items()})
    return tuple(p[k] for k in FIELD_IDM)


def _build(opts: dict):
    """A PlatoonCore of PlatoonEnv's keywords, its series files and its spaces."""
    series_dir, series = opts["series_dir"], opts["series"]
    n_humans, horizon_s, step_s = opts["n_humans"], opts["horizon_s"], opts["step_s"]
    action_mode, a_min_mps2 = opts["action_mode"], opts["a_min_mps2"]
    a_max_mps2, v_max_mps, idm = opts["a_max_mps2"], opts["v_max_mps"], opts["idm"]
    noise_mps2, energy = opts["noise_mps2"], opts["energy"]
    reward_energy, reward_gap = opts["reward_energy"], opts["reward_gap"]
    gap_min_m, gap_max_m = opts["gap_min_m"], opts["gap_max_m"]
    collision_penalty, observe = opts["collision_penalty"], opts["observe"]
    normalize, safe_speed = opts["normalize"], opts["safe_speed"]
    av_controller, av_u_mps = opts["av_controller"], opts["av_u_mps"]
    if av_controller not in AV_CONTROLLERS:
        raise ValueError(
            f"av_controller: `{av_controller}` is not one of {', '.join(AV_CONTROLLERS)}"
        )
    if series is not None and series_dir is not None:
        raise ValueError("give series_dir or series (a list of files), not both")
    if series is not None:
        files = [str(p) for p in series]
        if not files:
            raise ValueError("series: the list of files is empty")
    else:
        files = series_files(DEFAULT_SERIES_DIR if series_dir is None else series_dir)
    if isinstance(n_humans, bool) or not isinstance(n_humans, (int, np.integer)) or n_humans < 0:
        raise ValueError(f"n_humans must be an integer >= 0, got {n_humans!r}")
    core = PlatoonCore(
        files,
        n_humans=int(n_humans),
        horizon_s=float(horizon_s),
        step_s=float(step_s),
        action_mode=action_mode,
        a_min_mps2=float(a_min_mps2),
        a_max_mps2=float(a_max_mps2),
        v_max_mps=float(v_max_mps),
        idm=_idm(idm),
        noise_mps2=float(noise_mps2),
        energy=energy,
        reward_energy=float(reward_energy),
        reward_gap=float(reward_gap),
        gap_min_m=float(gap_min_m),
        gap_max_m=float(gap_max_m),
        collision_penalty=float(collision_penalty),
        observe=observe,
        normalize=bool(normalize),
        safe_speed=bool(safe_speed),
        av_controller=str(av_controller),
        av_u_mps=None if av_u_mps is None else float(av_u_mps),
    )
    obs_space = spaces.Box(-np.inf, np.inf, shape=(3,), dtype=np.float64)
    if action_mode in ("accel", "acceleration"):
        act_space = spaces.Box(float(a_min_mps2), float(a_max_mps2), shape=(1,), dtype=np.float64)
    else:
        act_space = spaces.Box(0.0, float(v_max_mps), shape=(1,), dtype=np.float64)
    return core, files, obs_space, act_space


class PlatoonEnv(gym.Env):
    """A platoon behind a recorded leader (``gym.make("stopgo/Platoon-v0")``).

    Road: an open road; the leader (first vehicle) replays a recorded speed
    series, exactly at every step; the AV follows it; ``n_humans`` IDM drivers
    (the field's parameters, ``idm=`` to change them) with white acceleration
    noise of std ``noise_mps2`` per step follow the AV. All start at the
    drivers' equilibrium gaps for the leader's speed at the episode's start.

    Observation: ``[v_av_mps, gap_m, v_lead_mps]`` as the AV senses them
    (``observe="sensed"``: the gap through the scenario's AV gap sensor, 30 Hz
    with a 0.3 s least-squares window, the leader's speed as the AV's speed plus
    the sensor's dv) or the true state (``observe="true"``); with
    ``normalize=True`` the speeds are divided by 30 m/s and the gap by 100 m.

    Action: the AV's acceleration in m/s^2 in ``[a_min_mps2, a_max_mps2]``
    (default ``[-3, 1.5]``), or with ``action_mode="velocity"`` its commanded
    speed in ``[0, v_max_mps]``. With ``safe_speed`` (default) the command is
    capped at Krauss's safe speed for the true gap (the gap-based failsafe).

    Reward per step: ``-reward_energy * E - reward_gap * P``, where ``E`` is the
    mean fuel rate (l/h, VT-Micro) of the AV and its followers
    (``energy="fuel"``) or their mean squared acceleration (``energy="accel"``),
    and ``P`` the metres by which the AV's true gap is outside
    ``[gap_min_m, gap_max_m]``. A collision ends the episode (terminated) with
    ``-collision_penalty``.

    Episode: ``horizon_s`` (300 s) of ``step_s`` (0.1 s) steps, or the series'
    length if shorter (truncated); the start in the series is drawn uniformly
    (on the step grid) so that the whole horizon is covered.

    ``av_controller``: ``"rl"`` (default: the actions drive the AV), ``"human"`` (the AV
    is one more of the IDM drivers, with their noise), or one of stopgo's laws
    (``"follower-stopper"``, ``"pi-saturation"``, ``"trained-human"``) with set point
    ``av_u_mps`` (by default the mean speed of the episode's whole series); with any but
    ``"rl"`` the actions are ignored: the baselines.
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        *,
        series_dir: str | os.PathLike | None = None,
        series: Sequence[str | os.PathLike] | None = None,
        n_humans: int = 5,
        horizon_s: float = 300.0,
        step_s: float = 0.1,
        action_mode: str = "accel",
        a_min_mps2: float = -3.0,
        a_max_mps2: float = 1.5,
        v_max_mps: float = 40.0,
        idm: Mapping[str, float] | None = None,
        noise_mps2: float = 0.3,
        energy: str = "fuel",
        reward_energy: float = 1.0,
        reward_gap: float = 0.1,
        gap_min_m: float = 5.0,
        gap_max_m: float = 100.0,
        collision_penalty: float = 100.0,
        observe: str = "sensed",
        normalize: bool = False,
        safe_speed: bool = True,
        av_controller: str = "rl",
        av_u_mps: float | None = None,
        render_mode: str | None = None,
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode: `{render_mode}`: PlatoonEnv draws nothing (give None)")
        opts = {k: v for k, v in locals().items() if k not in ("self", "render_mode", "__class__")}
        self._core, self.series, self.observation_space, self.action_space = _build(opts)
        self.n_humans = int(n_humans)
        self.step_s = float(step_s)
        self.render_mode = render_mode
        self._started = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None and not self._started:
            seed = int(self.np_random.integers(2**63))
        obs = self._core.reset(seed)
        self._started = True
        path, start_s, steps = self._core.episode_info()
        return obs, {"series": path, "start_s": start_s, "horizon_steps": steps}

    def step(self, action):
        a = float(np.asarray(action, dtype=np.float64).reshape(-1)[0])
        obs, reward, terminated, truncated = self._core.step(a)
        return obs, reward, terminated, truncated, {}

    def speeds_mps(self) -> np.ndarray:
        """Every vehicle's speed now, m/s, upstream first: the humans, the AV, the leader."""
        return self._core.speeds_mps()

    def true_state(self) -> tuple[float, float, float]:
        """The AV's true ``(v_av_mps, gap_m, v_lead_mps)`` now."""
        return self._core.true_state()

    def time_s(self) -> float:
        """Simulation time now, s: the leader's speed is the series' at ``start_s + time_s()``
        (``start_s`` from ``reset``'s info). A reset takes one step (the AV's engaging
        step, holding its speed), so the first observation is at one step."""
        return self._core.time_s()


_DEFAULTS = {
    k: p.default
    for k, p in __import__("inspect").signature(PlatoonEnv.__init__).parameters.items()
    if k not in ("self", "render_mode")
}


class PlatoonVectorEnv(VectorEnv):
    """``num_envs`` platoons stepped in one call into Rust, without a Python loop
    (``gym.make_vec("stopgo/Platoon-v0", num_envs=64)``, or directly).

    Takes :class:`PlatoonEnv`'s keywords and ``threads`` (worker threads of a vector step,
    capped at the platoons and the cores; default 1). Autoreset is Gymnasium's next-step mode, as
    ``Ring-v0``'s vector form: the step after an episode ends resets that platoon (its
    action ignored), returning its first observation with reward 0 and the reset's info.
    Platoon ``k`` of ``reset(seed=s)`` is seeded ``s + k``, as
    :class:`gymnasium.vector.SyncVectorEnv` seeds its environments, and gives the same
    episodes as a ``PlatoonEnv`` reset with that seed; later episodes follow each
    platoon's own stream, as a ``PlatoonEnv``'s ``reset()`` without a seed does.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(
        self, num_envs: int = 1, *, threads: int = 1, render_mode: str | None = None, **kwargs
    ):
        if render_mode is not None:
            raise ValueError("PlatoonVectorEnv draws nothing")
        unknown = set(kwargs) - set(_DEFAULTS)
        if unknown:
            raise TypeError(f"unknown keyword(s) {sorted(unknown)}")
        opts = {**_DEFAULTS, **kwargs}
        core, self.series, single_obs, single_act = _build(opts)
        self._batch = PlatoonBatch(int(num_envs), core, threads=int(threads))
        self.num_envs = int(num_envs)
        self.single_observation_space, self.single_action_space = single_obs, single_act
        self.observation_space = batch_space(single_obs, self.num_envs)
        self.action_space = batch_space(single_act, self.num_envs)
        self.render_mode = None

    def _reset_info(self, infos: dict, k: int) -> dict:
        path, start_s, steps = self._batch.episode_info(k)
        return self._add_info(
            infos, {"series": path, "start_s": start_s, "horizon_steps": steps}, k
        )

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
        infos: dict = {}
        for k in range(self.num_envs):
            infos = self._reset_info(infos, k)
        return obs, infos

    def step(self, actions):
        a = np.ascontiguousarray(actions, dtype=np.float64).reshape(self.num_envs)
        obs, rewards, terminated, truncated, reset = self._batch.step_all(a)
        infos: dict = {}
        if reset.any():
            for k in np.flatnonzero(reset):
                infos = self._reset_info(infos, int(k))
        return obs, rewards, terminated, truncated, infos

    def speeds_mps(self, k: int) -> np.ndarray:
        """Platoon ``k``'s speeds now, m/s, upstream first: the humans, the AV, the leader."""
        return self._batch.speeds_mps(k)
