"""Runs and analyses: thin wrappers that add keyword overrides to the bindings."""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any, Callable, Union

from . import _stopgo
from .policies import as_policy

ScenarioLike = Union[str, "os.PathLike[str]", Mapping[str, Any]]


def _overrides(overrides: Mapping[str, Any] | None, kwargs: Mapping[str, Any]) -> dict:
    out = dict(overrides or {})
    out.update(kwargs)
    return out


def run(
    scenario: ScenarioLike,
    seed: int | None = None,
    *,
    controller: Callable[[Any], Any] | str | os.PathLike[str] | Any | None = None,
    output_hz: float | None = None,
    record: bool = True,
    overrides: Mapping[str, Any] | None = None,
    threads: int = 1,
    observe: str = "sensed",
    action: str = "velocity",
    batched: bool | None = None,
    **kwargs: Any,
) -> dict:
    """Runs a scenario to the end; returns its trajectories and metrics.

    ``scenario`` is a built-in name (``stopgo.built_in_scenarios()``), a TOML
    path or a dict shaped like the TOML. Overrides are dotted paths into the
    scenario (``overrides={"events.0.u_mps": 7.0}``) or keywords with ``__``
    for the dots (``duration_s=120``, ``human__model__vm_mps=9.5``).

    ``controller``: a policy that drives every AV wherever the scenario switches
    one to a controller, through the same protocol and metrics: a callable
    ``policy(obs) -> v_cmd_mps`` called before every step for each AV it drives
    (``obs`` is ``[v_av_mps, gap_m, dv_mps]``, float64); with ``batched=True`` (or a
    callable with a true ``batched`` attribute, :func:`stopgo.policies.batched`)
    called once a step with all of them as a ``(k, 3)`` array, returning ``k``
    commands; or an ``.onnx`` file or ``onnxruntime.InferenceSession``
    (:class:`stopgo.policies.OnnxPolicy`: float32 ``(batch, 3)`` in, ``(batch, 1)``
    out, evaluated batched; needs ``pip install onnxruntime``).
    ``observe``: ``"sensed"`` (default) gives the gap and ``dv`` as the AV's gap
    sensor reads them (the scenario's ``[av.sensing]``: 30 Hz, its smoothing window,
    its noise, drawn from the AV's own sensor stream; no leader reads 250 m at the
    AV's own speed): what the scenario's own laws see; ``"true"`` the true gap and
    leader speed now (``inf`` gap without a leader). ``action``: the outputs are
    commanded velocities (``"velocity"``, m/s) or accelerations (``"accel"``, m/s²,
    commanded as ``v + a / av.lowlevel.rate_hz``, the speed at the next control tick).

    Returns a dict: ``t_s`` (frames,), ``vehicle_id`` (vehicles,), 2-D arrays
    (frames, vehicles) ``distance_m``, ``position_m``, ``speed_mps``,
    ``accel_mps2``, ``gap_m``, ``fuel_l_per_h``, ``controller`` (indices into
    ``controller_names``); ``role``, ``length_m``, ``ring_length_m``; the
    metrics ``intervals`` (list of dicts), ``onset_s``, ``tau_mps2``,
    ``summary``; and ``scenario``, ``seed``, ``steps``, ``collisions``.
    On an open road column ``id - 1`` is vehicle ``id``, NaN (``controller``:
    65535) where it is not on the road, and ``ring_length_m`` is None.
    The interpreter lock is released while it runs (unless ``controller`` is given).
    ``threads`` steps the one run's vehicles on that many threads (the result is the
    same bits for any count; it pays on large rings of human drivers).
    """
    policy, batched = as_policy(controller, batched) if controller is not None else (None, False)
    return _stopgo.run(
        scenario,
        seed,
        controller=policy,
        output_hz=output_hz,
        record=record,
        overrides=_overrides(overrides, kwargs),
        threads=threads,
        observe=observe,
        batched=batched,
        action=action,
    )


def analyze(
    source: str | os.PathLike[str] | Mapping[str, Any],
    *,
    intervals: Mapping[str, float] | list | None = None,
    ring_length_m: float | None = None,
    end_s: float | None = None,
    wave_threshold_mps: float = 2.5,
    fuel_averaging: str = "total",
    fuel_model: str = "vt-micro",
    av_ids: list | None = None,
) -> dict:
    """The paper's metrics of a trajectory file (.csv/.parquet, the Arizona
    data set's schema) or of arrays shaped as :func:`run` returns them.

    ``intervals`` is ``{label: start_s}`` or ``[(label, start_s), ...]``
    (default: "Exp. start" and the detected wave onset). Returns a dict with
    ``intervals``, ``onset_s``, ``tau_mps2`` and ``summary``.
    """
    return _stopgo.analyze(
        source,
        intervals=intervals,
        ring_length_m=ring_length_m,
        end_s=end_s,
        wave_threshold_mps=wave_threshold_mps,
        fuel_averaging=fuel_averaging,
        fuel_model=fuel_model,
        av_ids=av_ids,
    )


def scenario_toml(
    scenario: ScenarioLike, overrides: Mapping[str, Any] | None = None, **kwargs: Any
) -> str:
    """The complete TOML of a scenario with its overrides (what a run uses)."""
    return _stopgo.scenario_toml(scenario, _overrides(overrides, kwargs))


class Sim(_stopgo.Sim):
    """A simulation driven step by step: ``Sim(scenario, seed=None, *,
    metrics=True, overrides=None, threads=1, **kwargs)`` (overrides and threads as
    for :func:`run`).

    ``step(n=1)`` advances n steps, ``run()`` to the end; ``speeds_mps``,
    ``gaps_m``, ``accels_mps2``, ``distances_m``, ``leader_speeds_mps`` and
    ``lengths_m`` are read-only numpy views of the engine's memory (they change
    as it steps); ``positions_m`` is a copy. ``set_command(vehicle_id, v_cmd_mps)``
    commands an AV under the ``external`` controller; ``add_observer(f, every=1)``
    calls ``f(frame)`` at output ticks; ``analysis()`` gives the paper's metrics
    at the end (with ``metrics=True``).
    """

    def __new__(
        cls,
        scenario: ScenarioLike,
        seed: int | None = None,
        *,
        metrics: bool = True,
        overrides: Mapping[str, Any] | None = None,
        threads: int = 1,
        **kwargs: Any,
    ):
        return super().__new__(
            cls,
            scenario,
            seed,
            metrics=metrics,
            overrides=_overrides(overrides, kwargs),
            threads=threads,
        )
