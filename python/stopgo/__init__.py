"""stopgo: simulate, control and analyse stop-and-go traffic waves.

A Python front end to stopgo's Rust engine (Stern et al. 2018): the paper's
ring experiments, their metrics, step-by-step simulation, a Gymnasium
environment for learning ring controllers (``stopgo/Ring-v0``) and one
for a platoon behind a recorded leader (``stopgo/Platoon-v0``), FLOW's merge and
bottleneck benchmarks (``stopgo/Merge-v0``, ``stopgo/Bottleneck-v0``), one agent per AV as a
PettingZoo ParallelEnv (``stopgo.multiagent.parallel_env``), and sweeps on
any ``concurrent.futures``-style executor (Dask, Ray, a process pool).

>>> import stopgo
>>> r = stopgo.run("experiment-a", seed=1)
>>> r["speed_mps"].shape            # (frames, vehicles)
>>> r["intervals"][0]["velocity_std_mps"]
"""

from __future__ import annotations

from . import _stopgo
from ._api import Sim, analyze, run, scenario_toml
from ._stopgo import (
    Controller,
    MultiAgentCore,
    PlatoonBatch,
    PlatoonCore,
    RingBatch,
    RoadEnvCore,
    StopgoError,
    built_in_scenarios,
)
from .policies import FollowerStopperPolicy, PiSaturationPolicy, Policy
from .sweep import sweep, sweep_plan

__version__ = _stopgo.__version__

__all__ = [
    "Controller",
    "FollowerStopperPolicy",
    "MultiAgentCore",
    "PiSaturationPolicy",
    "PlatoonBatch",
    "PlatoonCore",
    "Policy",
    "RingBatch",
    "RoadEnvCore",
    "Sim",
    "StopgoError",
    "analyze",
    "built_in_scenarios",
    "run",
    "scenario_toml",
    "sweep",
    "sweep_plan",
]


def _register() -> None:
    """Registers ``stopgo/Ring-v0`` and ``stopgo/Platoon-v0`` (each with its vector form),
    ``stopgo/Merge-v0`` and ``stopgo/Bottleneck-v0`` with Gymnasium."""
    try:
        import gymnasium
    except ImportError:  # pragma: no cover - gymnasium is a dependency
        return
    if "stopgo/Ring-v0" not in gymnasium.registry:
        gymnasium.register(
            id="stopgo/Ring-v0",
            entry_point="stopgo.env:RingEnv",
            vector_entry_point="stopgo.env:RingVectorEnv",
            max_episode_steps=None,
        )
    if "stopgo/Merge-v0" not in gymnasium.registry:
        gymnasium.register(id="stopgo/Merge-v0", entry_point="stopgo.roads:MergeEnv")
    if "stopgo/Bottleneck-v0" not in gymnasium.registry:
        gymnasium.register(id="stopgo/Bottleneck-v0", entry_point="stopgo.roads:BottleneckEnv")
    if "stopgo/Platoon-v0" not in gymnasium.registry:
        gymnasium.register(
            id="stopgo/Platoon-v0",
            entry_point="stopgo.platoon:PlatoonEnv",
            vector_entry_point="stopgo.platoon:PlatoonVectorEnv",
            max_episode_steps=None,
        )


_register()
