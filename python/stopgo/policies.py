"""Policies for the ring environment and for ``stopgo.run(controller=...)`` and
``stopgo.sweep(controller=...)``: the paper's FollowerStopper and PI with saturation, run by
stopgo's own laws; a trained policy from an ONNX file (:class:`OnnxPolicy`, through
onnxruntime); :func:`batched` for a callable that takes all of a step's AVs at once."""

from __future__ import annotations

import os
from typing import Any, Callable

import numpy as np

from ._stopgo import Controller, StopgoError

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


def batched(f: Callable[[np.ndarray], Any]) -> Callable[[np.ndarray], Any]:
    """Marks ``f`` as a batched policy: ``stopgo.run`` and ``stopgo.sweep`` call it once a
    step with all the AVs it drives as a ``(k, 3)`` float64 array of rows
    ``[v_av_mps, gap_m, dv_mps]`` and take ``k`` commands back (shape ``(k,)`` or ``(k, 1)``).
    Usable as a decorator; the same as passing ``batched=True``. ``f``'s ``prepare(step_s)``
    or ``reset()``, where it has them, are called at the start of each run as for any policy."""
    return _Batched(f)


class _Batched:
    batched = True

    def __init__(self, f: Callable[[np.ndarray], Any]):
        self.__wrapped__ = f
        self.__doc__ = getattr(f, "__doc__", None)

    def __call__(self, obs: np.ndarray) -> Any:
        return self.__wrapped__(obs)

    def prepare(self, step_s: float) -> None:
        f = self.__wrapped__
        if hasattr(f, "prepare"):
            f.prepare(step_s)
        elif hasattr(f, "reset"):
            f.reset()


def _onnxruntime() -> Any:
    try:
        import onnxruntime
    except ImportError:
        raise StopgoError(
            "controller: an ONNX policy needs onnxruntime: pip install onnxruntime"
        ) from None
    return onnxruntime


def _is_session(x: Any) -> bool:
    return hasattr(x, "get_inputs") and hasattr(x, "run") and not callable(x)


class OnnxPolicy(Policy):
    """A trained policy in ONNX form, evaluated by onnxruntime (``pip install onnxruntime``).

    ``model`` is an ``.onnx`` file or an ``onnxruntime.InferenceSession``. The model takes
    one float32 input of shape ``(batch, 3)``, rows ``[v_av_mps, gap_m, dv_mps]`` (the batch
    dimension may be symbolic), and returns ``(batch, 1)`` (or ``(batch,)``): commanded
    velocities in m/s, or accelerations with ``stopgo.run(..., action="accel")``.
    ``input_name``/``output_name`` pick among several. It is batched: ``stopgo.run`` calls it
    once a step with every AV it drives; called with one row ``(3,)`` it returns a float.
    Built from a file it pickles (as the model's bytes), for executors' workers.
    """

    batched = True

    def __init__(
        self, model: Any, *, input_name: str | None = None, output_name: str | None = None
    ):
        self._bytes: bytes | None = None
        self._names = (input_name, output_name)
        if isinstance(model, (str, os.PathLike)):
            path = os.fspath(model)
            try:
                with open(path, "rb") as f:
                    self._bytes = f.read()
            except OSError as e:
                raise StopgoError(f"{path}: cannot read: {e.strerror or e}") from None
            session = self._session_of(self._bytes, path)
        elif isinstance(model, (bytes, bytearray)):
            self._bytes = bytes(model)
            session = self._session_of(self._bytes, "the ONNX model")
        elif _is_session(model):
            session = model
        else:
            raise StopgoError(
                f"controller: a {type(model).__name__} is not an ONNX model "
                "(give an .onnx file or an onnxruntime.InferenceSession)"
            )
        self._bind(session)

    @staticmethod
    def _session_of(data: bytes, name: str) -> Any:
        ort = _onnxruntime()
        try:
            return ort.InferenceSession(data, providers=["CPUExecutionProvider"])
        except Exception as e:
            msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
            raise StopgoError(f"{name}: not a model onnxruntime can load: {msg}") from None

    def _bind(self, session: Any) -> None:
        input_name, output_name = self._names
        ins, outs = session.get_inputs(), session.get_outputs()
        if len(ins) > 1 and input_name is None:
            raise StopgoError(
                f"ONNX policy: the model has {len(ins)} inputs "
                f"({', '.join(x.name for x in ins)}): it must take one, or give input_name"
            )
        i, o = _pick(ins, input_name, "input"), _pick(outs, output_name, "output")
        shape = list(i.shape)
        if len(shape) != 2 or (isinstance(shape[1], int) and shape[1] != 3):
            raise StopgoError(
                f"ONNX policy: input `{i.name}` has shape {_shape(shape)}: it must be "
                "(batch, 3), rows [v_av_mps, gap_m, dv_mps]"
            )
        if i.type != "tensor(float)":
            raise StopgoError(
                f"ONNX policy: input `{i.name}` is {i.type}: it must be tensor(float) (float32)"
            )
        oshape = list(o.shape)
        if not (
            len(oshape) == 1
            or (len(oshape) == 2 and (not isinstance(oshape[1], int) or oshape[1] == 1))
        ):
            raise StopgoError(
                f"ONNX policy: output `{o.name}` has shape {_shape(oshape)}: it must be "
                "(batch, 1), one command per row"
            )
        self._session, self._in, self._out = session, i.name, o.name

    def __call__(self, obs: Any) -> Any:
        x = np.asarray(obs, dtype=np.float32)
        single = x.ndim == 1
        x = np.ascontiguousarray(x.reshape(-1, 3))
        y = np.asarray(self._session.run([self._out], {self._in: x})[0])
        if y.size != len(x):
            raise StopgoError(
                f"ONNX policy: output `{self._out}` has shape {tuple(y.shape)} for an input "
                f"of shape {x.shape}: it must be ({len(x)}, 1)"
            )
        y = y.reshape(len(x))
        return float(y[0]) if single else y

    def __getstate__(self) -> dict:
        if self._bytes is None:
            raise TypeError(
                "an OnnxPolicy built from an InferenceSession does not pickle: build it from "
                "the .onnx file"
            )
        return {"bytes": self._bytes, "names": self._names}

    def __setstate__(self, state: dict) -> None:
        self._bytes, self._names = state["bytes"], state["names"]
        self._bind(self._session_of(self._bytes, "the ONNX model"))


def _pick(xs: Any, name: str | None, what: str) -> Any:
    if name is None:
        return xs[0]
    for x in xs:
        if x.name == name:
            return x
    raise StopgoError(
        f"ONNX policy: no {what} `{name}` (the model's: {', '.join(x.name for x in xs)})"
    )


def _shape(shape: list) -> str:
    return "(" + ", ".join(str(d) if d is not None else "?" for d in shape) + ")"


def as_policy(controller: Any, batched: bool | None = None) -> tuple[Any, bool]:
    """``(policy, batched)`` for a ``controller=`` argument: a callable as it is (batched
    where ``batched`` says, else where it has a true ``batched`` attribute); an ``.onnx``
    path or an ``onnxruntime.InferenceSession`` as an :class:`OnnxPolicy` (batched)."""
    if isinstance(controller, (str, os.PathLike)):
        path = os.fspath(controller)
        if not path.lower().endswith(".onnx"):
            raise StopgoError(
                f"controller: `{path}` is not an .onnx file (a policy is a callable, an .onnx "
                "file or an onnxruntime.InferenceSession)"
            )
        controller = OnnxPolicy(path)
    elif _is_session(controller):
        controller = OnnxPolicy(controller)
    if batched is None:
        batched = bool(getattr(controller, "batched", False))
    return controller, batched
