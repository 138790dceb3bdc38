"""Sweeps from Python: a sweep spec (the CLI's ``stopgo sweep`` format) run
locally or as shards on any ``concurrent.futures``-style executor (a Dask
``Client.get_executor()``, a ``ProcessPoolExecutor``, a small Ray wrapper; see
docs/python.md), merged into exactly the CLI's rows."""

from __future__ import annotations

import io
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Union

from . import _stopgo
from .policies import as_policy

SpecLike = Union[str, "os.PathLike[str]", Mapping[str, Any]]


def _dump_toml(d: Mapping[str, Any]) -> str:
    """A spec dict as TOML (scalars, lists, and tables of those)."""

    def value(v: Any) -> str:
        if (
            hasattr(v, "item")
            and not isinstance(v, (list, tuple, Mapping))
            and getattr(v, "ndim", 1) == 0
        ):
            v = v.item()  # numpy scalars as Python ones
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (int, float)):
            return repr(v) if not isinstance(v, float) or v == v else "nan"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, Mapping):
            return "{ " + ", ".join(f"{key(k)} = {value(x)}" for k, x in v.items()) + " }"
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if hasattr(v, "tolist"):
            return value(v.tolist())
        raise TypeError(f"spec: cannot write a {type(v).__name__} as TOML")

    def key(k: str) -> str:
        return k if k.replace("_", "").replace("-", "").isalnum() else value(k)

    top = [
        f"{key(k)} = {value(v)}" for k, v in d.items() if not isinstance(v, Mapping) or k == "seeds"
    ]
    tables = [
        f"[{key(k)}]\n" + "\n".join(f"{key(p)} = {value(x)}" for p, x in v.items())
        for k, v in d.items()
        if isinstance(v, Mapping) and k != "seeds"
    ]
    return "\n".join(top + tables) + "\n"


def _spec(spec: SpecLike) -> tuple[str, str, str | None]:
    """(TOML text, name for errors, folder of relative scenario files)."""
    if isinstance(spec, Mapping):
        return _dump_toml(spec), "spec", os.getcwd()
    s = os.fspath(spec)
    p = Path(s)
    if not p.is_file() and ("\n" in s or "=" in s):
        return s, "spec", os.getcwd()
    if p.is_dir():
        raise _stopgo.StopgoError(f"{s}: is a folder, not a sweep spec")
    try:
        text = p.read_text()
    except OSError as e:
        raise _stopgo.StopgoError(f"{s}: cannot read: {e.strerror or e}") from None
    return text, s, str(p.parent.resolve())


def sweep_plan(spec: SpecLike) -> dict:
    """The plan of a spec: ``runs``, ``points``, ``seeds``, ``params``, ``scenario``."""
    text, source, folder = _spec(spec)
    return _stopgo.sweep_plan(text, source, folder)


def _run_shard(
    text: str,
    index: int,
    count: int,
    source: str,
    folder: str | None,
    threads: int,
    policy: dict | None = None,
) -> str:
    """One shard's rows as CSV text (what an executor's worker runs); ``policy`` holds
    the ``controller``, ``observe``, ``batched`` and ``action`` arguments of a policy."""
    return _stopgo.sweep_shard(
        text, index, count, source=source, dir=folder, threads=threads, **(policy or {})
    )


def sweep(
    spec: SpecLike,
    *,
    executor: Any = None,
    shards: int | None = None,
    threads: int | None = None,
    output: str = "pandas",
    controller: Any = None,
    observe: str = "sensed",
    action: str = "velocity",
    batched: bool | None = None,
) -> Any:
    """Runs a sweep spec and returns its rows, one per run and interval.

    ``spec`` is a spec file, its TOML text, or a dict shaped like it
    (``{"scenario": "ring-human-22", "seeds": [1, 2], "grid": {...}}``).
    Without ``executor`` the sweep runs here on ``threads`` threads (default:
    every core). With one (anything with ``submit(fn, *args) -> future``), it
    is cut into ``shards`` shards (default: 4 × the executor's workers where it
    says, else 16), each run by a worker on ``threads`` threads (default 1), and
    merged in run order: the rows are exactly those of
    ``stopgo sweep SPEC --out RUNS.csv``.

    ``output``: ``"pandas"`` (a DataFrame), ``"polars"``, or ``"csv"`` (the
    CSV text, byte for byte the CLI's file).

    ``controller`` (with ``observe``, ``action``, ``batched``, as for
    :func:`stopgo.run`): a policy (a callable, an ``.onnx`` file, an
    ``onnxruntime.InferenceSession``) drives the AVs of every run, which gives the
    same rows as :func:`stopgo.run` with that policy and the run's seed. Its runs go
    one after another in the calling thread, holding the interpreter lock (``threads``
    is not used); for parallel runs give a process-based ``executor``: each worker runs
    its shards with its own copy of the policy, which must pickle (an
    :class:`stopgo.policies.OnnxPolicy` built from a file does).
    """
    if output not in ("pandas", "polars", "csv"):
        raise ValueError(f"output: `{output}` is not pandas, polars or csv")
    if threads is not None and threads < 1:
        raise ValueError(f"threads must be at least 1, got {threads}")
    text, source, folder = _spec(spec)
    plan = _stopgo.sweep_plan(text, source, folder)
    policy = None
    if controller is not None:
        p, b = as_policy(controller, batched)
        policy = {"controller": p, "observe": observe, "batched": b, "action": action}
    if executor is None:
        n = threads or os.cpu_count() or 1
        csv = _run_shard(text, 1, 1, source, folder, n, policy)
    else:
        n = shards or _default_shards(executor)
        n = max(1, min(int(n), plan["runs"]))
        futures = [
            executor.submit(_run_shard, text, i, n, source, folder, threads or 1, policy)
            for i in range(1, n + 1)
        ]
        parts = [f.result() for f in futures]
        csv = _stopgo.sweep_merge(parts, text, source=source, dir=folder)
    if output == "csv":
        return csv
    if output == "polars":
        import polars

        return polars.read_csv(io.StringIO(csv))
    import pandas

    return pandas.read_csv(io.StringIO(csv))


def _default_shards(executor: Any) -> int:
    for attr in ("_max_workers", "max_workers"):
        w = getattr(executor, attr, None)
        if isinstance(w, int) and w > 0:
            return 4 * w
    client = getattr(executor, "_client", None)
    if client is not None:
        try:
            return 4 * max(1, sum(client.nthreads().values()))
        except Exception:  # pragma: no cover - a client without workers yet
            pass
    return 16
