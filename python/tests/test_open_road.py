"""stopgo.run on an open road: vehicles that enter and leave, against the CLI's file."""

import numpy as np
import pandas as pd
import stopgo
from conftest import cli


def test_an_open_roads_arrays_hold_nan_where_a_vehicle_is_absent(stopgo_bin, tmp_path):
    out = tmp_path / "t.csv"
    cli(stopgo_bin, "run", "open-road", "--duration", "600", "--out", str(out))
    r = stopgo.run("open-road", duration_s=600.0)
    f = pd.read_csv(out)
    ids = list(r["vehicle_id"])
    # Column id - 1 is vehicle id; every vehicle that was ever on the road has one.
    assert ids == list(range(1, f["veh_id"].max() + 1))
    assert r["ring_length_m"] is None
    wide = f.pivot(index="timestamp", columns="veh_id", values="cam_velocity")
    wide = wide.reindex(columns=ids).to_numpy()
    np.testing.assert_array_equal(wide, r["speed_mps"])
    # A vehicle is absent before it enters and after it leaves.
    first = r["speed_mps"][:, 0]
    present = ~np.isnan(first)
    assert present[0] and not present.all()
    assert np.all(np.diff(present.astype(int)) <= 0)
    assert (r["controller"][~np.isnan(r["speed_mps"])] != 65535).all()
    assert (r["controller"][np.isnan(r["speed_mps"])] == 65535).all()


def test_an_open_roads_sim_arrays_are_copies_of_the_vehicles_on_the_road():
    s = stopgo.Sim("open-road")
    s.step(600)
    v = s.speeds_mps
    n = len(v)
    s.step(600)
    # The old array keeps its values (a copy: the engine's arrays grew meanwhile).
    assert len(v) == n and np.isfinite(v).all()
    assert len(s.speeds_mps) > n == len(v)
    assert len(s.vehicle_ids) == len(s.speeds_mps)
    assert np.isinf(s.gaps_m[-1]) and np.isfinite(s.gaps_m[:-1]).all()
