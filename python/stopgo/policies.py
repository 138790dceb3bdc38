"""Baseline policies for the ring environment and for ``stopgo.run(controller=...)``:
the paper's FollowerStopper and PI with saturation, run by stopgo's own laws."""

from __future__ import annotations

from typing import Any

import numpy as np

from ._stopgo import Controller

#: The control step of a baseline policy used in the environment (its default ``step_s``), s.
DEFAULT_CONTROL_DT_S = 0.1


class Policy:
    """A policy maps an AV's observation ``[v_av_mps, gap_m, dv_mps, ...]`` to
    a commanded velocity in m/s. Subclass and implement :meth:`__call__`."""

    def __call__(self, obs: np.ndarray) -> float:  # pragma: no cover - interface
        raise NotImplementedError

    def reset(self) -> None:
        """Forgets any state (called at the start of an episode and of ``stopgo.run``)."""


class _LawPolicy(Policy):
    def __init__(self, kind: str, u_mps: float | None, control_dt_s: float | None, params: dict):
        self._kind, self._params = kind, dict(params)
        self._dt = control_dt_s
        self.u_mps = u_mps
        self._law = self._build(control_dt_s or DEFAULT_CONTROL_DT_S)

    def _build(self, dt: float) -> Controller:
        return Controller(self._kind, control_dt_s=dt, params=self._params or None)

    def __call__(self, obs: Any) -> float:
        o = np.asarray(obs, dtype=float).reshape(-1)
        v, gap, dv = float(o[0]), float(o[1]), float(o[2])
        return self._law.command(v, gap, v + dv, self.u_mps)

    def reset(self) -> None:
        self._law.reset()

    def prepare(self, step_s: float) -> None:
        """Starts afresh, ticking every ``step_s`` unless ``control_dt_s`` was given
        (``stopgo.run(controller=...)`` calls it with the scenario's step)."""
        self._law = self._build(self._dt or step_s)

    @property
    def params(self) -> dict:
        """The law's parameters, as a scenario's ``controller`` table."""
        return self._law.params


class FollowerStopperPolicy(_LawPolicy):
    """FollowerStopper (equations 1-2 of the paper) with set point ``u_mps``.

    ``control_dt_s`` is the interval between calls: the environment's step (default
    0.1 s); ``stopgo.run(controller=...)`` sets the scenario's step unless it is
    given. Extra keywords are the law's parameters (``dx0_m``, ``d_mps2``)."""

    def __init__(self, u_mps: float = 7.0, *, control_dt_s: float | None = None, **params: Any):
        super().__init__("follower-stopper", u_mps, control_dt_s, params)


class PiSaturationPolicy(_LawPolicy):
    """PI with saturation (equation 3 of the paper): it estimates its own set
    point from its speed history. ``control_dt_s`` as for
    :class:`FollowerStopperPolicy`. Extra keywords are the law's parameters."""

    def __init__(self, *, control_dt_s: float | None = None, **params: Any):
        super().__init__("pi-saturation", None, control_dt_s, params)
