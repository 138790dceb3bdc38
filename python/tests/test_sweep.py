"""Sweeps from Python: locally, on a process pool and on a real Dask cluster,
each equal to the CLI's file."""

from concurrent.futures import ProcessPoolExecutor

import pandas as pd
import pytest
import stopgo
from conftest import cli

SPEC = """scenario = "experiment-a"
seeds = [1, 2, 3]
[set]
duration_s = 150.0
output_hz = 10.0
"events.0.t_s" = 60.0
[grid]
"events.0.u_mps" = { start = 6.0, stop = 8.0, step = 1.0 }
"""


@pytest.fixture(scope="module")
def cli_file(tmp_path_factory, stopgo_bin):
    d = tmp_path_factory.mktemp("sweep")
    spec = d / "spec.toml"
    spec.write_text(SPEC)
    out = d / "runs.csv"
    cli(stopgo_bin, "sweep", str(spec), "--out", str(out), "--threads", "2")
    return spec, out


def test_a_local_sweep_is_the_cli_file(cli_file):
    spec, out = cli_file
    assert stopgo.sweep(spec, output="csv") == out.read_text()
    df = stopgo.sweep(spec)
    pd.testing.assert_frame_equal(df, pd.read_csv(out))
    assert list(df.columns[:3]) == ["run", "seed", "events.0.u_mps"]
    plan = stopgo.sweep_plan(spec)
    assert plan["runs"] == 9 and plan["params"] == ["events.0.u_mps"]


def test_a_spec_as_text_or_dict_is_the_same_sweep(cli_file):
    spec, out = cli_file
    assert stopgo.sweep(SPEC, output="csv") == out.read_text()
    d = {
        "scenario": "experiment-a",
        "seeds": [1, 2, 3],
        "set": {"duration_s": 150.0, "output_hz": 10.0, "events.0.t_s": 60.0},
        "grid": {"events.0.u_mps": {"start": 6.0, "stop": 8.0, "step": 1.0}},
    }
    assert stopgo.sweep(d, output="csv") == out.read_text()


def test_a_process_pool_sweep_is_the_cli_file(cli_file):
    spec, out = cli_file
    with ProcessPoolExecutor(2) as ex:
        assert stopgo.sweep(spec, executor=ex, shards=4, output="csv") == out.read_text()


def test_a_dask_cluster_sweep_is_the_cli_file(cli_file):
    distributed = pytest.importorskip("distributed")
    spec, out = cli_file
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        ex = client.get_executor()
        df = stopgo.sweep(spec, executor=ex, shards=3)
        pids = set(client.run(lambda: __import__("os").getpid()).values())
    assert len(pids) == 2, "two worker processes"
    pd.testing.assert_frame_equal(df, pd.read_csv(out))


def test_bad_specs_raise_with_the_spec_and_parameter():
    with pytest.raises(stopgo.StopgoError, match=r"events\.9\.u_mps"):
        stopgo.sweep('scenario = "experiment-a"\nseeds = [1]\n[grid]\n"events.9.u_mps" = [7.0]\n')
    with pytest.raises(stopgo.StopgoError, match="cannot read"):
        stopgo.sweep("/nonexistent/spec.toml")
    with pytest.raises(ValueError, match="output"):
        stopgo.sweep(SPEC, output="excel")


def test_a_spec_path_with_an_equals_sign_and_numpy_values(tmp_path):
    import numpy as np

    d = tmp_path / "u=7"
    d.mkdir()
    spec = d / "spec.toml"
    spec.write_text('scenario = "ring-human-22"\nseeds = [1]\n[set]\nduration_s = 10.0\n')
    assert stopgo.sweep_plan(spec)["runs"] == 1
    assert stopgo.sweep_plan(str(spec))["runs"] == 1
    plan = stopgo.sweep_plan(
        {
            "scenario": "ring-human-22",
            "seeds": [1, 2],
            "grid": {"human.model.vm_mps": np.array([9.0, 10.0])},
        }
    )
    assert plan["runs"] == 4
    df = stopgo.sweep(
        {
            "scenario": "ring-human-22",
            "seeds": [1],
            "set": {"duration_s": 10.0},
            "grid": {"human.model.vm_mps": [9.0, 10.0]},
        }
    )
    assert df["human.model.vm_mps"].dtype == np.float64 and df["start_s"].dtype == np.float64
