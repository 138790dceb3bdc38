"""Policies in runs and sweeps: callables (one AV a call or batched), ONNX models through
onnxruntime, observations through the AV's sensor or the true state, accelerations."""

import multiprocessing
import pickle
import sys
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

import numpy as np
import pytest
import stopgo
from stopgo.policies import OnnxPolicy, batched

onnx = pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")
from onnx import TensorProto, helper  # noqa: E402

# A linear law v_cmd = ((A v + B gap) + C dv) + D, in float32, in this order of operations.
A, B, C, D = np.float32(0.55), np.float32(0.25), np.float32(0.6), np.float32(0.3)


def linear_model(path, in_shape=("batch", 3), out_shape=("batch", 1)):
    """The law as an ONNX model of elementwise operations (Split, Mul, Add): each is one
    IEEE float32 operation, so numpy's float32 arithmetic gives the same bits."""
    consts = [
        helper.make_tensor(n, TensorProto.FLOAT, [], [float(x)])
        for n, x in zip("abcd", (A, B, C, D))
    ]
    split = helper.make_tensor("split", TensorProto.INT64, [3], [1, 1, 1])
    nodes = [
        helper.make_node("Split", ["obs", "split"], ["v", "g", "dv"], axis=1),
        helper.make_node("Mul", ["v", "a"], ["t1"]),
        helper.make_node("Mul", ["g", "b"], ["t2"]),
        helper.make_node("Add", ["t1", "t2"], ["t3"]),
        helper.make_node("Mul", ["dv", "c"], ["t4"]),
        helper.make_node("Add", ["t3", "t4"], ["t5"]),
        helper.make_node("Add", ["t5", "d"], ["v_cmd"]),
    ]
    graph = helper.make_graph(
        nodes,
        "linear-law",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, list(in_shape))],
        [helper.make_tensor_value_info("v_cmd", TensorProto.FLOAT, list(out_shape))],
        initializer=[*consts, split],
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def law(obs):
    """The same law in numpy float32: rows of obs in, (k, 1) commands out."""
    o = np.asarray(obs, dtype=np.float32).reshape(-1, 3)
    v, g, dv = o[:, 0:1], o[:, 1:2], o[:, 2:3]
    return ((v * A + g * B) + dv * C) + D


def shape_model(path, op, in_shape, out_shape):
    """A model of one operation (``ReduceSum`` over the rows, or ``Identity``) for shapes."""
    if op == "ReduceSum":
        axes = [helper.make_tensor("axes", TensorProto.INT64, [1], [1])]
        node = helper.make_node("ReduceSum", ["obs", "axes"], ["y"], keepdims=1)
    else:
        axes, node = [], helper.make_node("Identity", ["obs"], ["y"])
    graph = helper.make_graph(
        [node],
        "shapes",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, list(in_shape))],
        [helper.make_tensor_value_info("y", TensorProto.FLOAT, list(out_shape))],
        initializer=axes,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    model.ir_version = 8
    onnx.save(model, str(path))
    return path


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    return linear_model(tmp_path_factory.mktemp("onnx") / "law.onnx")


SHORT = {
    "experiment-a": {"duration_s": 200.0},
    # An open road of 4 lanes whose AVs arrive (2 % of the inflow) and leave.
    "i24-like": {"duration_s": 90.0},
}


@pytest.mark.parametrize("name", list(SHORT))
def test_the_onnx_path_equals_the_same_policy_called_from_python(model, name):
    kw = SHORT[name]
    via_onnx = stopgo.run(name, seed=1, controller=model, **kw)
    via_batch = stopgo.run(name, seed=1, controller=batched(law), **kw)
    one_by_one = stopgo.run(name, seed=1, controller=lambda o: float(law(o)[0, 0]), **kw)
    assert "external" in via_onnx["controller_names"]
    for k in ("speed_mps", "gap_m", "position_m"):
        np.testing.assert_array_equal(via_onnx[k], via_batch[k])
        np.testing.assert_array_equal(via_onnx[k], one_by_one[k])
    assert via_onnx["intervals"] == via_batch["intervals"] == one_by_one["intervals"]
    # A session and a path are the same policy.
    import onnxruntime

    sess = onnxruntime.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    via_sess = stopgo.run(name, seed=1, controller=sess, record=False, **kw)
    assert via_sess["intervals"] == via_onnx["intervals"]


def test_batched_calls_give_every_av_of_a_step_at_once(model):
    shapes = []

    @batched
    def policy(obs):
        shapes.append(obs.shape)
        return law(obs)[:, 0]

    stopgo.run("i24-like", seed=1, duration_s=90.0, controller=policy, record=False)
    ks = {s[0] for s in shapes}
    assert all(s[1] == 3 for s in shapes) and max(ks) > 1, ks

    # A batched object with state is started afresh at each run.
    class Counter:
        def __init__(self):
            self.calls, self.starts = 0, []

        def reset(self):
            self.starts.append(self.calls)

        def __call__(self, obs):
            self.calls += 1
            return law(obs)

    c = Counter()
    for _ in range(2):
        stopgo.run("i24-like", seed=1, duration_s=60.0, controller=batched(c), record=False)
    assert len(c.starts) == 2 and c.starts[0] == 0 and c.starts[1] > 0
    p = OnnxPolicy(model)
    assert p(np.array([6.0, 10.0, 0.5])) == pytest.approx(float(law([6.0, 10.0, 0.5])[0, 0]))


def observations(observe, **kw):
    seen = []

    def policy(obs):
        seen.append(obs.copy())
        return 7.0

    stopgo.run("experiment-a", seed=2, controller=policy, observe=observe, record=False, **kw)
    return np.array(seen)


def true_state(**kw):
    """The AV's true state before each step, from a Sim stepped by hand (the AV's event
    switching it to the external law): speed, the gap to its leader from the distances
    (the engine's formula on a ring), leader speed - speed."""
    import tomllib

    d = tomllib.loads(stopgo.scenario_toml("experiment-a", **kw))
    for e in d["events"]:
        if "controller" in e:
            e["controller"] = {"kind": "external"}
    s = stopgo.Sim(d, seed=2)
    av = s.av_ids[0]
    out = []
    while not s.finished:
        if s.controller_of(av) == "external":
            i = list(s.vehicle_ids).index(av)
            x, n = s.distances_m, len(s.vehicle_ids)
            j = (i + 1) % n
            gap = (
                x[j] - x[i] - s.lengths_m[j]
                if j > i
                else x[j] + s.ring_length_m - x[i] - s.lengths_m[j]
            )
            v = s.speeds_mps[i]
            out.append([v, gap, s.speeds_mps[j] - v])
            s.set_command(av, 7.0)
        s.step()
    return np.array(out)


def test_observations_are_sensed_by_default_and_true_on_request():
    kw = {"duration_s": 150.0, "av__sensing__gap_noise_m": 0.5}
    sensed, true = observations("sensed", **kw), observations("true", **kw)
    assert sensed.shape == true.shape and len(sensed) > 300
    # The true state is the engine's now, as a Sim stepped by hand shows it.
    np.testing.assert_array_equal(true, true_state(**kw))
    # Through the sensor: the AV's own speed, a noisy but smoothed gap, dv its slope.
    np.testing.assert_array_equal(sensed[:, 0], true[:, 0])
    err = sensed[:, 1] - true[:, 1]
    assert 0.05 < err.std() < 0.5 and abs(err.mean()) < 0.1
    assert np.abs(sensed[:, 2] - true[:, 2]).max() > 0.3
    assert sensed.tolist() == observations("sensed", **kw).tolist(), "the noise is the seed's"
    # An ideal sensor reads the true state; without noise it still smooths dv.
    ideal = {"duration_s": 150.0, "av__sensing__ideal": True}
    np.testing.assert_array_equal(observations("sensed", **ideal), observations("true", **ideal))
    quiet = observations("sensed", duration_s=150.0)
    assert np.abs(quiet[:, 1] - observations("true", duration_s=150.0)[:, 1]).max() < 0.5
    with pytest.raises(stopgo.StopgoError, match="observe: `exact` is not sensed or true"):
        observations("exact", duration_s=10.0)


@pytest.mark.parametrize("seed", [2, 3])
def test_a_policy_on_sensed_observations_sees_what_the_built_in_law_sees(seed):
    """FollowerStopper as a policy on the AV's sensor reads gives the built-in law's run
    (within the one step the external law holds the AV's speed when it takes over); on the
    true state it does not."""
    kw = {
        "seed": seed,
        "duration_s": 300.0,
        "record": False,
        "overrides": {"events.0.u_mps": 7.0, "events.2.u_mps": 7.0},
    }
    built_in = stopgo.run("experiment-a", **kw)
    fs = stopgo.FollowerStopperPolicy(7.0, control_dt_s=0.05)
    sensed = stopgo.run("experiment-a", controller=fs, **kw)
    true = stopgo.run("experiment-a", controller=fs, observe="true", **kw)
    for b, s in zip(built_in["intervals"], sensed["intervals"]):
        assert s["velocity_std_mps"] == pytest.approx(b["velocity_std_mps"], rel=0.01)
        assert s["mean_velocity_mps"] == pytest.approx(b["mean_velocity_mps"], rel=0.001)
    assert any(
        abs(t["velocity_std_mps"] - b["velocity_std_mps"]) > 0.05
        for b, t in zip(built_in["intervals"], true["intervals"])
    )


def test_accelerations_are_commanded_as_the_speed_at_the_next_tick():
    a = stopgo.run(
        "experiment-a", seed=1, duration_s=150.0, controller=lambda o: 0.0, action="accel"
    )
    v = stopgo.run(
        "experiment-a",
        seed=1,
        duration_s=150.0,
        controller=lambda o: float(o[0]),
        action="velocity",
    )
    np.testing.assert_array_equal(a["speed_mps"], v["speed_mps"])
    with pytest.raises(stopgo.StopgoError, match="action: `jerk` is not velocity or accel"):
        stopgo.run("experiment-a", duration_s=10.0, controller=lambda o: 0.0, action="jerk")


SPEC = {
    "scenario": "experiment-a",
    "seeds": [1, 2],
    "set": {"duration_s": 160.0, "events.0.t_s": 60.0},
    "grid": {"av.sensing.gap_noise_m": [0.0, 0.4]},
}


def test_a_policy_in_a_sweep_gives_the_metrics_of_run_with_the_same_seed(model):
    df = stopgo.sweep(SPEC, controller=model)
    assert len(df["run"].unique()) == 4
    for (seed, noise), rows in df.groupby(["seed", "av.sensing.gap_noise_m"]):
        r = stopgo.run(
            "experiment-a",
            seed=int(seed),
            controller=model,
            record=False,
            overrides={"duration_s": 160.0, "events.0.t_s": 60.0, "av.sensing.gap_noise_m": noise},
        )
        assert list(rows["interval"]) == [i["label"] for i in r["intervals"]]
        for (_, row), i in zip(rows.iterrows(), r["intervals"]):
            for k in ("mean_velocity_mps", "velocity_std_mps", "fuel_l_per_100km"):
                assert row[k] == pytest.approx(i[k], rel=1e-12, abs=1e-12), k
    # The sensor's noise reaches the policy's runs; the true state does not have it.
    true = stopgo.sweep(SPEC, controller=model, observe="true", output="csv")
    assert true != stopgo.sweep(SPEC, controller=model, output="csv")
    # Shards on an executor's workers, merged: the same rows (threads, and processes that
    # get the policy pickled, as the model's bytes).
    here = stopgo.sweep(SPEC, controller=model, output="csv")
    with ThreadPoolExecutor(2) as ex:
        assert stopgo.sweep(SPEC, controller=model, executor=ex, shards=3, output="csv") == here
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as ex:
        assert stopgo.sweep(SPEC, controller=model, executor=ex, shards=2, output="csv") == here


def test_an_onnx_policy_from_a_file_pickles(model):
    p = pickle.loads(pickle.dumps(OnnxPolicy(model)))
    x = np.array([[6.0, 10.0, 0.5], [3.0, 7.0, -1.0]])
    np.testing.assert_array_equal(p(x), law(x)[:, 0])
    import onnxruntime

    sess = onnxruntime.InferenceSession(str(model), providers=["CPUExecutionProvider"])
    with pytest.raises(TypeError, match="build it from the .onnx file"):
        pickle.dumps(OnnxPolicy(sess))


def test_bad_models_and_a_missing_onnxruntime_are_clear_errors(model, tmp_path, monkeypatch):
    bad_in = shape_model(tmp_path / "in.onnx", "ReduceSum", ("batch", 4), ("batch", 1))
    with pytest.raises(stopgo.StopgoError, match=r"input `obs` has shape \(batch, 4\): it must be"):
        stopgo.run("experiment-a", duration_s=10.0, controller=bad_in)
    bad_out = shape_model(tmp_path / "out.onnx", "Identity", ("batch", 3), ("batch", 3))
    with pytest.raises(stopgo.StopgoError, match=r"output `y` has shape \(batch, 3\)"):
        stopgo.run("experiment-a", duration_s=10.0, controller=bad_out)
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(b"not a model")
    with pytest.raises(stopgo.StopgoError, match="junk.onnx: not a model onnxruntime can load"):
        stopgo.run("experiment-a", duration_s=10.0, controller=junk)
    with pytest.raises(stopgo.StopgoError, match="missing.onnx: cannot read"):
        stopgo.run("experiment-a", duration_s=10.0, controller=tmp_path / "missing.onnx")
    with pytest.raises(stopgo.StopgoError, match=r"`law.pt` is not an .onnx file"):
        stopgo.run("experiment-a", duration_s=10.0, controller="law.pt")
    with pytest.raises(stopgo.StopgoError, match="an object of type `int` is not callable"):
        stopgo.run("experiment-a", duration_s=10.0, controller=3)
    with pytest.raises(stopgo.StopgoError, match=r"must return 1 commands .* got shape \[2\]"):
        stopgo.run("experiment-a", duration_s=200.0, controller=batched(lambda o: [1.0, 2.0]))
    monkeypatch.setitem(sys.modules, "onnxruntime", None)
    with pytest.raises(stopgo.StopgoError, match="needs onnxruntime: pip install onnxruntime") as e:
        stopgo.run("experiment-a", duration_s=10.0, controller=model)
    assert "\n" not in str(e.value)


SCENARIOS = {
    "experiment-a": {"duration_s": 200.0},
    "experiment-b": {"duration_s": 200.0},
    "experiment-c": {"duration_s": 300.0},
    "i24-like": {"duration_s": 90.0},
    # A one-lane open road whose inflow brings AVs.
    "open-road": {
        "duration_s": 120.0,
        "inflow.av_share": 0.2,
        "inflow.av_controller": {"kind": "follower-stopper"},
        "inflow.av_u_mps": 20.0,
    },
}


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_any_scenario_with_avs_runs_under_a_policy(model, name):
    r = stopgo.run(name, seed=1, controller=model, overrides=SCENARIOS[name])
    ext = r["controller_names"].index("external")
    assert (r["controller"] == ext).any(), "the policy drives some AV"
    assert r["collisions"] == 0 and r["intervals"]
