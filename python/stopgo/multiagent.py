"""One agent per AV: a PettingZoo ``ParallelEnv`` over any scenario with AVs.

>>> from stopgo import multiagent
>>> env = multiagent.parallel_env()                      # ring-large's setup, 220 vehicles, 10 AVs
>>> env = multiagent.parallel_env("open-road", overrides={"inflow.av_share": 0.1})
>>> obs, infos = env.reset(seed=0)                       # {"av_22": array([v, gap, v_lead]), ...}
>>> actions = {a: env.action_space(a).sample() for a in env.agents}
>>> obs, rewards, terminations, truncations, infos = env.step(actions)

The agents are the AVs on the road, named ``av_<id>`` by their vehicle id. On a ring
they are there for the whole episode; on an open road an arriving AV (``inflow.av_share``)
joins ``agents`` in the step it enters (its first observation in that step's dicts) and
leaves it in the step its front passes the road's end (``terminations`` True, with its last
observation). ``possible_agents`` lists every AV id an episode can have: on an open road an
upper bound (every id that can arrive within the horizon, most of them human drivers).

Every joint step is one call into Rust (``stopgo.MultiAgentCore``), which returns numpy
arrays over all agents; this module only turns them into PettingZoo's dicts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec, parallel_to_aec_wrapper

from ._stopgo import MultiAgentCore
from .env import _weights

__all__ = ["MultiAgentEnv", "env", "parallel_env", "raw_env"]

_NAN = math.nan


class MultiAgentEnv(ParallelEnv):
    """Every AV of a scenario as an agent (``stopgo.multiagent.parallel_env(...)``).

    Scenario: ``scenario`` is a built-in name, a TOML path or a dict, with ``overrides``
    (dotted paths, as ``stopgo.run``'s); default: ``ring-large`` (the paper's density,
    OV-FTL drivers with noise, one FollowerStopper AV per 22) resized to 220 vehicles on
    2,600 m, so 10 AVs. ``vehicles=N`` resizes a ring at its density. The scenario must have
    AVs: events that put vehicles under a controller, or an open road's ``inflow.av_share``.
    Through ``warmup_s`` (default 75 s on a ring, 0 on an open road, where arriving AVs
    allow none) the AVs drive as the scenario says; then every AV takes the agents'
    commands (the scenario's later events are dropped). Episodes last ``horizon_s``
    (300 s) of ``step_s`` (the scenario's step) steps, then every agent is truncated.

    Action (per agent, a ``Box`` of shape ``(1,)``): the AV's commanded velocity in m/s,
    ``[0, v_max_mps]`` (``action_mode="velocity"``, as ``Ring-v0``), or its acceleration in
    ``[-a_max_mps2, a_max_mps2]`` (``"accel"``, with ideal actuation). With ``safe_speed``
    (default) the command is capped at Krauss's safe speed for the gap, as in ``Ring-v0``.
    An agent left out of the actions (or given NaN) keeps its last command.

    Observation (per agent, a ``Box`` of 3 float64): ``[v_mps, gap_m, v_lead_mps]``, the
    AV's speed, gap and leader's speed (SI units as ``Ring-v0``'s; ``normalize=True``
    divides speeds by 30 m/s and the gap by 100 m as ``Platoon-v0`` does). With
    ``observe="sensed"`` (default) the gap and leader speed are what the AV measures, as in
    ``Platoon-v0``: each agent's own gap sensor of the scenario's ``[av.sensing]``
    (``rate_hz``, at most once a step; ``window_s`` of least-squares smoothing, whose slope
    is the dv added to the AV's speed; ``gap_noise_m``; ``ideal``), its noise drawn from
    the AV's own sensor stream of the episode's seed; the speed is exact. An AV with no
    leader offers its sensor 250 m (a radar's range) at its own speed. ``observe="true"``:
    the true gap and leader speed (with no leader ``max_gap_m`` and the AV's own speed).
    Gaps are capped at ``max_gap_m`` (200 m).

    Reward (``reward`` as ``Ring-v0``'s: ``"speed"``, ``"accel"``, ``"fuel"`` or weights):
    with ``reward_scope="global"`` (default) every agent gets the same reward, the weighted
    mean over all vehicles on the road of speed, minus squared acceleration and minus fuel
    rate (l/h); with ``"local"`` each agent gets its own AV's terms. A collision ends the
    episode: every agent terminated with ``-collision_penalty``. An AV that leaves the road
    gets the shared reward (``global``) or 0 (``local``) in its last step.

    ``av_controller`` (after the warm-up): ``"rl"`` (default: the actions drive the AVs),
    ``"human"`` (the AVs return to the humans' model; not with arriving AVs), or one of
    stopgo's laws (``"follower-stopper"``, ``"pi-saturation"``, ``"trained-human"``) with
    set point ``av_u_mps`` (by default, on a ring, the observer's: the mean speed over the
    AV's previous lap). With any but ``"rl"`` the actions are ignored: the baselines, as
    ``Merge-v0``'s ``av_controller``.
    """

    metadata = {"name": "stopgo_multiagent_v0", "render_modes": [], "is_parallelizable": True}

    def __init__(
        self,
        scenario: Any = None,
        *,
        overrides: Mapping[str, Any] | None = None,
        vehicles: int | None = None,
        warmup_s: float | None = None,
        horizon_s: float = 300.0,
        step_s: float | None = None,
        action_mode: str = "velocity",
        v_max_mps: float = 30.0,
        a_max_mps2: float = 3.0,
        normalize: bool = False,
        max_gap_m: float = 200.0,
        reward: str | Mapping[str, float] = "speed",
        reward_scope: str = "global",
        collision_penalty: float = 100.0,
        ideal_actuation: bool = True,
        safe_speed: bool = True,
        threads: int = 1,
        av_controller: str = "rl",
        av_u_mps: float | None = None,
        observe: str = "sensed",
        render_mode: str | None = None,
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode: `{render_mode}`: this environment draws nothing")
        if vehicles is not None and (
            isinstance(vehicles, bool) or not isinstance(vehicles, (int, np.integer))
        ):
            raise ValueError(f"vehicles must be a whole number, got {vehicles!r}")
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)):
            raise ValueError(f"threads must be a whole number, got {threads!r}")
        if vehicles is not None and vehicles < 2:
            raise ValueError(f"vehicles must be at least 2, got {vehicles}")
        if threads < 1:
            raise ValueError(f"threads must be a whole number from 1 to 1024, got {threads}")
        w = _weights(reward)
        self._core = MultiAgentCore(
            scenario,
            overrides=overrides,
            vehicles=None if vehicles is None else int(vehicles),
            warmup_s=None if warmup_s is None else float(warmup_s),
            horizon_s=float(horizon_s),
            step_s=None if step_s is None else float(step_s),
            action_mode=action_mode,
            v_max_mps=float(v_max_mps),
            a_max_mps2=float(a_max_mps2),
            normalize=bool(normalize),
            max_gap_m=float(max_gap_m),
            reward_speed=w["speed"],
            reward_accel=w["accel"],
            reward_fuel=w["fuel"],
            reward_scope=reward_scope,
            collision_penalty=float(collision_penalty),
            ideal_actuation=bool(ideal_actuation),
            safe_speed=bool(safe_speed),
            threads=int(threads),
            av_controller=str(av_controller),
            av_u_mps=None if av_u_mps is None else float(av_u_mps),
            observe=str(observe),
        )
        self.render_mode = render_mode
        ids = self._core.possible_ids().tolist()
        self.possible_agents = [f"av_{i}" for i in ids]
        self._names = dict(zip(ids, self.possible_agents))
        self._possible = set(self.possible_agents)
        high = np.array(self._core.obs_high, dtype=np.float64)
        self._obs_space = spaces.Box(0.0, high, shape=(3,), dtype=np.float64)
        if action_mode == "velocity":
            self._act_space = spaces.Box(0.0, float(v_max_mps), shape=(1,), dtype=np.float64)
        else:
            self._act_space = spaces.Box(
                -float(a_max_mps2), float(a_max_mps2), shape=(1,), dtype=np.float64
            )
        self.observation_spaces = dict.fromkeys(self.possible_agents, self._obs_space)
        self.action_spaces = dict.fromkeys(self.possible_agents, self._act_space)
        self._shared = reward_scope == "global"  # one reward for all: every row the same
        self._set_agents([])
        self._started = False

    # One space object for every agent (PettingZoo asks for the same object each call).
    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_space

    def _name(self, i: int) -> str:
        n = self._names.get(i)
        if n is None:  # beyond possible_agents' bound (Poisson arrivals far in the tail)
            n = self._names[i] = f"av_{i}"
            self.possible_agents.append(n)
            self._possible.add(n)
            self.observation_spaces[n] = self._obs_space
            self.action_spaces[n] = self._act_space
        return n

    def reset(self, seed: int | None = None, options: dict | None = None):
        """Starts an episode from ``seed`` (every random stream follows from it), or without
        one from the last episode's stream (the first: from fresh entropy)."""
        if seed is None and not self._started:
            seed = int(np.random.default_rng().integers(2**63))
        ids, obs = self._core.reset(None if seed is None else int(seed))
        self._started = True
        names = [self._name(i) for i in ids.tolist()]
        self._set_agents(names)
        return dict(zip(names, obs)), {a: {} for a in names}

    def _set_agents(self, names: list[str]) -> None:
        self.agents = names
        self._live = set(names)
        self._false = dict.fromkeys(names, False)

    def _actions(self, actions: Mapping[str, Any]) -> np.ndarray:
        agents = self.agents
        n = len(agents)
        try:
            vals = [actions[a] for a in agents]
            complete = len(actions) == n
        except KeyError:
            vals = [actions.get(a, _NAN) for a in agents]
            complete = False
        if not complete:
            extra = actions.keys() - self._live
            if extra:
                raise ValueError(
                    f"actions: {', '.join(sorted(map(str, extra))[:3])} not among the live agents"
                )
        if not n:
            return np.empty(0, dtype=np.float64)
        try:
            return np.asarray(vals, dtype=np.float64).reshape(n, -1)[:, 0]
        except (TypeError, ValueError):
            return np.array(
                [np.asarray(v, dtype=np.float64).reshape(-1)[0] for v in vals], np.float64
            )

    def step(self, actions: Mapping[str, Any]):
        if not self._started:
            raise ValueError("the environment is not reset: call reset()")
        agents = self.agents
        ids, obs, rew, term, trunc, changed = self._core.step(self._actions(actions))
        ended = changed or bool(term.any()) or bool(trunc.any())
        names = [self._name(i) for i in ids.tolist()] if ended else agents
        observations = dict(zip(names, obs))
        if self._shared and len(rew):
            rewards = dict.fromkeys(names, float(rew[0]))
        else:
            rewards = dict(zip(names, rew.tolist()))
        if ended:
            terminations = dict(zip(names, term.tolist()))
            truncations = dict(zip(names, trunc.tolist()))
            live = ~(term | trunc)
            self._set_agents([n for n, k in zip(names, live.tolist()) if k])
        else:
            terminations = self._false.copy()
            truncations = self._false.copy()
        return observations, rewards, terminations, truncations, {a: {} for a in names}

    def render(self) -> None:
        return None

    def close(self) -> None:
        pass

    def speeds_mps(self) -> np.ndarray:
        """Every vehicle's speed now, m/s (a copy), in the engine's order."""
        return self._core.speeds_mps()

    def time_s(self) -> float:
        """Simulated time now, s (the warm-up included)."""
        return self._core.time_s()


def parallel_env(scenario: Any = None, **options: Any) -> MultiAgentEnv:
    """The ``ParallelEnv`` of ``scenario`` (see :class:`MultiAgentEnv` for the options)."""
    return MultiAgentEnv(scenario, **options)


def raw_env(scenario: Any = None, **options: Any):
    """The AEC form (PettingZoo's ``parallel_to_aec_wrapper``), without wrappers."""
    return parallel_to_aec_wrapper(parallel_env(scenario, **options))


def env(scenario: Any = None, **options: Any):
    """The AEC form with PettingZoo's order-enforcing wrapper (``parallel_to_aec``)."""
    return parallel_to_aec(parallel_env(scenario, **options))
