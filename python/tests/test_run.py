"""stopgo.run, stopgo.analyze and stopgo.Sim against the CLI and themselves."""

import math

import numpy as np
import pandas as pd
import pytest
import stopgo
from conftest import cli


def test_run_gives_the_cli_trajectories(stopgo_bin, tmp_path):
    out = tmp_path / "t.csv"
    cli(stopgo_bin, "run", "ring-human-22", "--seed", "3", "--duration", "40", "--out", str(out))
    r = stopgo.run("ring-human-22", seed=3, duration_s=40.0)
    f = pd.read_csv(out)
    n = len(r["vehicle_id"])
    assert r["speed_mps"].shape == (len(r["t_s"]), n)
    ids = list(r["vehicle_id"])
    for name, key in [
        ("cam_velocity", "speed_mps"),
        ("cam_distance", "distance_m"),
        ("cam_acceleration", "accel_mps2"),
    ]:
        wide = f.pivot(index="timestamp", columns="veh_id", values=name)[ids].to_numpy()
        np.testing.assert_array_equal(wide, r[key], err_msg=key)
    np.testing.assert_array_equal(np.sort(f["timestamp"].unique()), r["t_s"])


def test_arrays_are_handed_over_without_a_copy():
    r = stopgo.run("ring-human-22", duration_s=10.0)
    a = r["speed_mps"]
    assert not a.flags["OWNDATA"] and a.base is not None
    assert a.flags["C_CONTIGUOUS"] and a.dtype == np.float64


def test_metrics_equal_analyze_of_the_same_arrays_and_the_cli(stopgo_bin, tmp_path):
    r = stopgo.run("experiment-a", seed=2, duration_s=200.0)
    labels = [i["label"] for i in r["intervals"]]
    assert labels[0] == "Exp. start" and "Autonomy 6.50m/s" in labels
    starts = [(i["label"], i["start_s"]) for i in r["intervals"]]
    a = stopgo.analyze(r, intervals=starts)
    for x, y in zip(r["intervals"], a["intervals"]):
        for k in (
            "mean_velocity_mps",
            "velocity_std_mps",
            "fuel_l_per_100km",
            "throughput_veh_per_h",
        ):
            assert math.isclose(x[k], y[k], rel_tol=1e-9), (k, x[k], y[k])
        assert math.isclose(
            x["braking_events_per_veh_km"], y["braking_events_per_veh_km"], rel_tol=1e-9
        )
    out = tmp_path / "a.csv"
    cli(stopgo_bin, "run", "experiment-a", "--seed", "2", "--duration", "200", "--out", str(out))
    b = stopgo.analyze(out, intervals=dict(starts))
    assert math.isclose(
        b["intervals"][1]["velocity_std_mps"], r["intervals"][1]["velocity_std_mps"], rel_tol=1e-9
    )


def test_scenarios_come_as_names_files_dicts_and_overrides(tmp_path):
    toml = stopgo.scenario_toml("ring-human-22", duration_s=20.0, human__model__vm_mps=9.5)
    assert "vm_mps = 9.5" in toml and "duration_s = 20.0" in toml
    p = tmp_path / "s.toml"
    p.write_text(toml)
    a = stopgo.run(p, seed=1, record=False)
    import tomllib

    d = tomllib.loads(toml)
    b = stopgo.run(d, seed=1, record=False)
    assert a["intervals"] == b["intervals"]
    assert "speed_mps" not in a
    c = stopgo.run(
        "ring-human-22",
        seed=1,
        overrides={"duration_s": 20.0, "human.model.vm_mps": 9.5},
        record=False,
    )
    assert c["intervals"] == a["intervals"]


@pytest.mark.parametrize(
    "call, needle",
    [
        (lambda: stopgo.run("no-such"), "unknown scenario `no-such`"),
        (lambda: stopgo.run("ring-human-22", duration_s=-1.0), "duration_s"),
        (
            lambda: stopgo.run("ring-human-22", overrides={"human.model.vmax": 1.0}),
            "unknown field `vmax`",
        ),
        (lambda: stopgo.run("experiment-a", overrides={"events.9.u_mps": 1.0}), "out of range"),
        (lambda: stopgo.run("ring-human-22", output_hz=7.0), "output_hz"),
        (lambda: stopgo.analyze("/nonexistent.csv"), "/nonexistent.csv"),
        (lambda: stopgo.analyze({"t_s": np.zeros(3)}), "`vehicle_id` is missing"),
        (lambda: stopgo.analyze("/x.csv", wave_threshold_mps=0.0), "wave_threshold_mps"),
    ],
)
def test_errors_are_stopgo_errors_with_one_line(call, needle):
    with pytest.raises(stopgo.StopgoError) as e:
        call()
    msg = str(e.value)
    assert needle in msg and "\n" not in msg, msg


def test_a_python_policy_drives_the_av_through_the_protocol():
    calls = []

    def policy(obs):
        calls.append(obs.copy())
        return 7.0

    r = stopgo.run("experiment-a", seed=1, duration_s=200.0, controller=policy)
    assert len(calls) > 1000 and calls[0].shape == (3,)
    assert r["controller_names"].count("external") == 1
    fs = stopgo.run(
        "experiment-a",
        seed=1,
        duration_s=300.0,
        controller=stopgo.FollowerStopperPolicy(7.0, control_dt_s=0.05),
        observe="true",
    )
    built_in = stopgo.run("experiment-a", seed=1, duration_s=300.0)
    by = {i["label"]: i for i in fs["intervals"]}
    bi = {i["label"]: i for i in built_in["intervals"]}
    # The same law on true rather than sensed inputs damps as the built-in does.
    assert by["Autonomy 7.00m/s"]["velocity_std_mps"] < 0.5 * bi["Waves start"]["velocity_std_mps"]

    def bad(obs):
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        stopgo.run("experiment-a", duration_s=200.0, controller=bad)


def test_sim_steps_with_views_commands_and_observers():
    import tomllib

    d = tomllib.loads(stopgo.scenario_toml("experiment-a", duration_s=60.0))
    d["events"] = [{"t_s": 10.0, "vehicle": 21, "controller": {"kind": "external"}}]
    s = stopgo.Sim(d, seed=4)
    v = s.speeds_mps
    assert not v.flags.writeable
    frames = []
    s.add_observer(lambda f: frames.append((f["t_s"], f["speed_mps"].mean())), every=30)
    s.step(100)
    assert s.time_s == pytest.approx(5.0) and v.max() > 0.0
    before = v.copy()
    s.step()
    assert not np.array_equal(before, v), "the view follows the engine"
    av = s.av_ids[0]
    with pytest.raises(stopgo.StopgoError, match="not under the external controller"):
        s.set_command(av, 3.0)
    s.step(101)
    assert s.controller_of(av) == "external"
    while not s.finished:
        s.set_command(av, 3.0)
        s.step()
    i = list(s.vehicle_ids).index(av)
    assert s.speeds_mps[i] == pytest.approx(3.0, abs=0.3)
    assert frames[0][0] == 0.0 and len(frames) == 61
    a = s.analysis()
    assert a["intervals"] and a["summary"]["avs"] == 1
    with pytest.raises(stopgo.StopgoError, match="metrics=False"):
        stopgo.Sim("ring-human-22", metrics=False).analysis()


def test_policies_start_afresh_and_bad_commands_are_errors():
    pi = stopgo.PiSaturationPolicy()
    a = stopgo.run("experiment-c", seed=1, duration_s=250.0, controller=pi, record=False)
    b = stopgo.run("experiment-c", seed=1, duration_s=250.0, controller=pi, record=False)
    assert a["intervals"] == b["intervals"], "a reused policy gives the same run"
    with pytest.raises(stopgo.StopgoError, match=r"policy gave NaN for vehicle 21 at t = "):
        stopgo.run("experiment-a", duration_s=200.0, controller=lambda o: float("nan"))
    assert stopgo.Controller("follower-stopper").params["kind"] == "follower-stopper"
    assert isinstance(stopgo.Controller("pi-saturation").params["window_s"], float)


def test_numpy_values_and_array_lengths():
    r = stopgo.run(
        "ring-human-22",
        duration_s=10.0,
        av__ideal_actuation=np.True_,
        noise__sigma_mps2=np.float64(0.2),
    )
    assert "ideal_actuation = true" in stopgo.scenario_toml(
        "ring-human-22", av__ideal_actuation=np.True_
    )
    bad = dict(r)
    bad["length_m"] = r["length_m"][:3]
    with pytest.raises(stopgo.StopgoError, match="`length_m` has 3 values for 22 vehicles"):
        stopgo.analyze(bad)


def test_analyze_gives_the_wave_speed_of_intervals_with_waves(stopgo_bin, tmp_path):
    out = tmp_path / "sug.csv"
    cli(stopgo_bin, "run", "sugiyama", "--duration", "300", "--out", str(out))
    a = stopgo.analyze(out)
    rows = {i["label"]: i for i in a["intervals"]}
    assert rows["Exp. start"]["wave_speed_mps"] is None
    c = rows["Waves start"]["wave_speed_mps"]
    assert -20.0 < c < -2.0, c
    # The metrics of a run are computed online, without wave speeds.
    r = stopgo.run("sugiyama", duration_s=100.0, record=False)
    assert "wave_speed_mps" not in r["intervals"][0]


def test_threads_give_the_same_bits_and_bad_counts_are_errors():
    a = stopgo.run("experiment-a", seed=2, duration_s=60.0)
    b = stopgo.run("experiment-a", seed=2, duration_s=60.0, threads=3)
    np.testing.assert_array_equal(a["speed_mps"], b["speed_mps"])
    np.testing.assert_array_equal(a["gap_m"], b["gap_m"])
    big = {"vehicles.count": 3000, "road.length_m": 35454.5, "duration_s": 5.0}
    one = stopgo.Sim("ring-large", overrides=big, metrics=False)
    two = stopgo.Sim("ring-large", overrides=big, metrics=False, threads=2)
    one.run()
    two.run()
    np.testing.assert_array_equal(one.speeds_mps, two.speeds_mps)
    for bad in [0, -1, 5000]:
        with pytest.raises(stopgo.StopgoError, match="threads"):
            stopgo.run("ring-human-22", duration_s=1.0, threads=bad)
