import os
from collections.abc import Mapping, Sequence
from typing import Any, Callable, Literal

import numpy as np
import numpy.typing as npt
from typing_extensions import Self, TypeAlias

__version__: str

class StopgoError(ValueError): ...

ScenarioLike: TypeAlias = str | os.PathLike[str] | Mapping[str, Any]

def run(
    scenario_: ScenarioLike,
    seed: int | None = None,
    *,
    controller: Callable[[npt.NDArray[np.float64]], Any] | None = None,
    output_hz: float | None = None,
    record: bool = True,
    overrides: Mapping[str, Any] | None = None,
    threads: int = 1,
    observe: Literal["sensed", "true"] = "sensed",
    batched: bool = False,
    action: Literal["velocity", "accel"] = "velocity",
) -> dict[str, Any]: ...
def scenario_toml(scenario_: ScenarioLike, overrides: Mapping[str, Any] | None = None) -> str: ...
def built_in_scenarios() -> list[str]: ...
def analyze(
    source: str | os.PathLike[str] | Mapping[str, Any],
    *,
    intervals: Mapping[str, float] | Sequence[tuple[str, float]] | None = None,
    ring_length_m: float | None = None,
    end_s: float | None = None,
    wave_threshold_mps: float = 2.5,
    fuel_averaging: str = "total",
    fuel_model: str = "vt-micro",
    av_ids: Sequence[int] | None = None,
) -> dict[str, Any]: ...
def sweep_plan(text: str, source: str = "spec", dir: str | None = None) -> dict[str, Any]: ...
def sweep_shard(
    text: str,
    index: int,
    count: int,
    *,
    source: str = "spec",
    dir: str | None = None,
    threads: int = 1,
    controller: Callable[[npt.NDArray[np.float64]], Any] | None = None,
    observe: Literal["sensed", "true"] = "sensed",
    batched: bool = False,
    action: Literal["velocity", "accel"] = "velocity",
) -> str: ...
def sweep_merge(
    shards: Sequence[str], text: str, *, source: str = "spec", dir: str | None = None
) -> str: ...
def sweep_run(
    spec: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    threads: int | None = None,
    shard: tuple[int, int] | None = None,
) -> dict[str, Any]: ...

class Sim:
    def __new__(
        cls,
        scenario_: ScenarioLike,
        seed: int | None = None,
        *,
        metrics: bool = True,
        overrides: Mapping[str, Any] | None = None,
        threads: int = 1,
    ) -> Self: ...
    def step(self, n: int = 1) -> float: ...
    def run(self) -> float: ...
    def add_observer(self, f: Callable[[dict[str, Any]], Any], every: int = 1) -> None: ...
    def set_command(self, vehicle_id: int, v_cmd_mps: float) -> None: ...
    def controller_of(self, vehicle_id: int) -> str: ...
    def set_point(self, vehicle_id: int) -> float | None: ...
    def analysis(self) -> dict[str, Any]: ...
    def scenario_toml(self) -> str: ...
    @property
    def time_s(self) -> float: ...
    @property
    def step_s(self) -> float: ...
    @property
    def duration_s(self) -> float: ...
    @property
    def finished(self) -> bool: ...
    @property
    def steps(self) -> int: ...
    @property
    def ring_length_m(self) -> float: ...
    @property
    def collisions(self) -> int: ...
    @property
    def vehicle_ids(self) -> npt.NDArray[np.uint32]: ...
    @property
    def av_ids(self) -> list[int]: ...
    @property
    def lengths_m(self) -> npt.NDArray[np.float64]: ...
    @property
    def distances_m(self) -> npt.NDArray[np.float64]: ...
    @property
    def positions_m(self) -> npt.NDArray[np.float64]: ...
    @property
    def speeds_mps(self) -> npt.NDArray[np.float64]: ...
    @property
    def accels_mps2(self) -> npt.NDArray[np.float64]: ...
    @property
    def gaps_m(self) -> npt.NDArray[np.float64]: ...
    @property
    def leader_speeds_mps(self) -> npt.NDArray[np.float64]: ...

class Controller:
    def __new__(
        cls, kind: str, *, control_dt_s: float = 0.05, params: Mapping[str, Any] | None = None
    ) -> Self: ...
    def command(
        self, v_av_mps: float, gap_m: float, v_lead_mps: float, u_mps: float | None = None
    ) -> float: ...
    def reset(self) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def params(self) -> dict[str, Any]: ...

class RingBatch:
    def __new__(
        cls,
        num_rings: int = 1,
        *,
        scenario_: ScenarioLike | None = None,
        overrides: Mapping[str, Any] | None = None,
        n_avs: int = 1,
        warmup_s: float = 75.0,
        horizon_s: float = 300.0,
        ring_length_m: tuple[float, float] = (220.0, 270.0),
        vehicles: tuple[int, int] = (22, 22),
        step_s: float = 0.1,
        action_mode: str = "velocity",
        v_max_mps: float = 30.0,
        a_max_mps2: float = 3.0,
        history: int = 1,
        observe: str = "sensed",
        observe_all_speeds: bool = False,
        reward_speed: float = 1.0,
        reward_accel: float = 0.0,
        reward_fuel: float = 0.0,
        collision_penalty: float = 100.0,
        ideal_actuation: bool = True,
        safe_speed: bool = True,
        threads: int = 1,
    ) -> Self: ...
    @property
    def num_rings(self) -> int: ...
    @property
    def n_avs(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def threads(self) -> int: ...
    def reset(self, ring: int, seed: int | None = None) -> npt.NDArray[np.float64]: ...
    def reset_all(self, seed: int) -> npt.NDArray[np.float64]: ...
    def step(
        self, ring: int, actions: Sequence[float]
    ) -> tuple[npt.NDArray[np.float64], float, bool, bool]: ...
    def step_all(
        self, actions: npt.NDArray[np.float64]
    ) -> tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        npt.NDArray[np.float64],
    ]: ...
    def speeds_mps(self, ring: int) -> npt.NDArray[np.float64]: ...
    def positions_m(self, ring: int) -> npt.NDArray[np.float64]: ...
    def av_indices(self, ring: int) -> list[int]: ...
    def episode_info(self, ring: int) -> tuple[float, int, list[int]]: ...

class PlatoonCore:
    def __new__(
        cls,
        series_paths: Sequence[str],
        *,
        n_humans: int = 5,
        horizon_s: float = 300.0,
        step_s: float = 0.1,
        action_mode: str = "accel",
        a_min_mps2: float = -3.0,
        a_max_mps2: float = 1.5,
        v_max_mps: float = 40.0,
        idm: tuple[float, float, float, float, float] = (45.0, 1.0, 1.3, 2.0, 2.0),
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
    ) -> Self: ...
    @property
    def obs_dim(self) -> int: ...
    def reset(self, seed: int | None = None) -> npt.NDArray[np.float64]: ...
    def step(self, action: float) -> tuple[npt.NDArray[np.float64], float, bool, bool]: ...
    def speeds_mps(self) -> npt.NDArray[np.float64]: ...
    def true_state(self) -> tuple[float, float, float]: ...
    def time_s(self) -> float: ...
    def episode_info(self) -> tuple[str, float, int]: ...

class PlatoonBatch:
    def __new__(cls, num_envs: int, like: PlatoonCore, *, threads: int = 1) -> Self: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def threads(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    def reset(self, k: int, seed: int | None = None) -> npt.NDArray[np.float64]: ...
    def reset_all(self, seed: int) -> npt.NDArray[np.float64]: ...
    def step_all(
        self, actions: npt.NDArray[np.float64]
    ) -> tuple[
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
    ]: ...
    def speeds_mps(self, k: int) -> npt.NDArray[np.float64]: ...
    def episode_info(self, k: int) -> tuple[str, float, int]: ...

class MultiAgentCore:
    def __new__(
        cls,
        scenario_: ScenarioLike | None = None,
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
        reward_speed: float = 1.0,
        reward_accel: float = 0.0,
        reward_fuel: float = 0.0,
        reward_scope: str = "global",
        collision_penalty: float = 100.0,
        ideal_actuation: bool = True,
        safe_speed: bool = True,
        threads: int = 1,
        av_controller: str = "rl",
        av_u_mps: float | None = None,
        observe: str = "sensed",
    ) -> Self: ...
    @property
    def is_ring(self) -> bool: ...
    @property
    def horizon_steps(self) -> int: ...
    @property
    def step_s(self) -> float: ...
    @property
    def obs_high(self) -> tuple[float, float, float]: ...
    @property
    def scenario_name(self) -> str: ...
    def possible_ids(self) -> npt.NDArray[np.uint32]: ...
    def reset(
        self, seed: int | None = None
    ) -> tuple[npt.NDArray[np.uint32], npt.NDArray[np.float64]]: ...
    def step(
        self, actions: npt.NDArray[np.float64]
    ) -> tuple[
        npt.NDArray[np.uint32],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.bool_],
        npt.NDArray[np.bool_],
        bool,
    ]: ...
    def agent_ids(self) -> npt.NDArray[np.uint32]: ...
    def speeds_mps(self) -> npt.NDArray[np.float64]: ...
    def lanes(self) -> npt.NDArray[np.uint8]: ...
    def positions_m(self) -> npt.NDArray[np.float64]: ...
    def vehicle_ids(self) -> npt.NDArray[np.uint32]: ...
    def lengths_m(self) -> npt.NDArray[np.float64]: ...
    def lane_changes(self) -> list[tuple[float, int, int, int]]: ...
    def time_s(self) -> float: ...
    def episode_steps(self) -> int: ...
    def vehicles(self) -> int: ...

class RoadEnvCore:
    def __new__(
        cls,
        road: str,
        *,
        overrides: Mapping[str, Any] | None = None,
        av_share: float = 0.1,
        num_rl: int = 5,
        horizon_steps: int = 750,
        sims_per_step: int = 1,
        warmup_steps: int = 0,
        max_accel: float = 1.5,
        max_decel: float = 1.5,
        reward: str = "desired-velocity",
        target_velocity_mps: float = 20.0,
        headway_weight: float = 0.1,
        t_min_s: float = 1.0,
        outflow_window_s: float = 5.0,
        outflow_norm_veh_per_h: float = 2000.0,
        reward_speed: float = 1.0,
        reward_accel: float = 0.0,
        reward_fuel: float = 0.0,
        collision_penalty: float = 0.0,
        safe_speed: bool = True,
        av_controller: str = "rl",
        av_u_mps: float | None = None,
    ) -> Self: ...
    @property
    def obs_bounds(self) -> tuple[list[float], list[float]]: ...
    @property
    def num_rl(self) -> int: ...
    @property
    def horizon_steps(self) -> int: ...
    @property
    def sim_step_s(self) -> float: ...
    @property
    def sims_per_step(self) -> int: ...
    def reset(self, seed: int | None = None) -> npt.NDArray[np.float32]: ...
    def step(
        self, actions: npt.NDArray[np.float64]
    ) -> tuple[npt.NDArray[np.float32], float, bool, bool]: ...
    def traffic(self) -> tuple[float, int, int, int, int, float, int]: ...
    def slot_ids(self) -> npt.NDArray[np.uint32]: ...
    def speeds_mps(self) -> npt.NDArray[np.float64]: ...
    def vehicles(
        self,
    ) -> tuple[
        npt.NDArray[np.uint32],
        npt.NDArray[np.float64],
        npt.NDArray[np.float64],
        npt.NDArray[np.uint8],
        npt.NDArray[np.bool_],
    ]: ...
    def time_s(self) -> float: ...
    def episode_steps(self) -> int: ...
    def scenario_toml(self) -> str: ...
