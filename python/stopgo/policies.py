"""Baseline policies for the ring environment and for ``stopgo.run(controller=...)``:
the paper's FollowerStopper and PI with saturation, run by stopgo's own laws."""

from __future__ import annotations

from typing import Any

import numpy as np

from ._stopgo import Controller


class Policy:
    """A policy maps an AV's observation ``[v_av_mps, gap_m, dv_mps, ...]`` to
    a commanded velocity in m/s. Subclass and implement :meth:`__call__`."""

    def __call__(self, obs: np.ndarray) -> float:  # pragma: no cover - interface
        raise NotImplementedError

    def reset(self) -> None:
        """Forgets any state (called at the start of an episode)."""


class _LawPolicy(Policy):
    def __init__(self, kind: str, u_mps: float | None, control_dt_s: float, params: dict):
        self._law = Controller(kind, control_dt_s=control_dt_s, params=params or None)
        self.u_mps = u_mps

    def __call__(self, obs: Any) -> float:
        o = np.asarray(obs, dtype=float).reshape(-1)
        v, gap, dv = float(o[0]), float(o[1]), float(o[2])
        return self._law.command(v, gap, v + dv, self.u_mps)

    def reset(self) -> None:
        self._law.reset()

    @property
    def params(self) -> dict:
        """The law's parameters, as a scenario's ``controller`` table."""
        return self._law.params


class FollowerStopperPolicy(_LawPolicy):
    """FollowerStopper (equations 1-2 of the paper) with set point ``u_mps``.

    ``control_dt_s`` must equal the environment's (or scenario's) step.
    Extra keywords are the law's parameters (``dx0_m``, ``d_mps2``)."""

    def __init__(self, u_mps: float = 7.0, *, control_dt_s: float = 0.1, **params: Any):
        super().__init__("follower-stopper", u_mps, control_dt_s, params)


class PiSaturationPolicy(_LawPolicy):
    """PI with saturation (equation 3 of the paper): it estimates its own set
    point from its speed history. Extra keywords are the law's parameters."""

    def __init__(self, *, control_dt_s: float = 0.1, **params: Any):
        super().__init__("pi-saturation", None, control_dt_s, params)
