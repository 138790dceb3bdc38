"""stopgo/Merge-v0: FLOW's merge benchmark on stopgo's engine."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import stopgo
from gymnasium.utils.env_checker import check_env
from stopgo.roads import BENCHMARKS, MergeEnv


def _rollout(env, seed, steps, action_seed=0):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out = [obs]
    rewards = []
    for _ in range(steps):
        a = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards), env.unwrapped.speeds_mps()


def test_registered_with_flows_defaults():
    assert "stopgo/Merge-v0" in gym.registry
    env = gym.make("stopgo/Merge-v0")
    obs, info = env.reset(seed=0)
    assert obs.shape == (25,) and obs.dtype == np.float32
    assert env.observation_space.shape == (25,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == (5,)
    assert env.action_space.low[0] == -1.5 and env.action_space.high[0] == 1.5
    core = env.unwrapped._core
    assert (core.horizon_steps, core.sim_step_s, core.sims_per_step) == (750, 0.5, 1)
    toml = env.unwrapped.scenario_toml()
    assert "demand_veh_per_h = 2000.0" in toml and "demand_veh_per_h = 100.0" in toml
    assert "av_share = 0.1" in toml
    for k in ("mean_speed_mps", "vehicles", "avs", "slotted", "left", "outflow_veh_per_h"):
        assert k in info


def test_check_env_default():
    check_env(gym.make("stopgo/Merge-v0").unwrapped, skip_render_check=True)


@pytest.mark.parametrize(
    "options",
    [
        {"benchmark": "merge1"},
        {"benchmark": "merge2", "sims_per_step": 2, "horizon_steps": 100},
        {"reward": "speed", "horizon_steps": 200},
        {"reward": {"speed": 1.0, "accel": 0.5, "fuel": 0.1}, "horizon_steps": 200},
        {"reward": "outflow", "safe_speed": False, "collision_penalty": 10.0},
        {"av_controller": "follower-stopper", "horizon_steps": 200},
        {"av_controller": "pi-saturation", "horizon_steps": 200},
        {"av_controller": "human", "av_share": 0.0, "num_rl": 2},
        {"overrides": {"inflow.demand_veh_per_h": 1800.0}, "horizon_steps": 200},
    ],
)
def test_check_env_options(options):
    check_env(MergeEnv(**options), skip_render_check=True)


def test_benchmarks_set_share_and_slots():
    for name in ("merge0", "merge1", "merge2"):
        env = gym.make("stopgo/Merge-v0", benchmark=name)
        n = BENCHMARKS[name]["num_rl"]
        assert env.action_space.shape == (n,) and env.observation_space.shape == (5 * n,)
        share = BENCHMARKS[name]["av_share"]
        assert f"av_share = {share}" in env.unwrapped.scenario_toml()


def test_same_seed_same_arrays_and_seeds_differ():
    env = gym.make("stopgo/Merge-v0", benchmark="merge2")
    a = _rollout(env, 7, 300)
    b = _rollout(env, 7, 300)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    c = _rollout(gym.make("stopgo/Merge-v0", benchmark="merge2"), 7, 300)
    for x, y in zip(a, c):
        np.testing.assert_array_equal(x, y)
    d = _rollout(env, 8, 300)
    assert not np.array_equal(a[0], d[0]) or not np.array_equal(a[1], d[1])


def test_episode_is_750_steps_and_traffic_flows():
    env = gym.make("stopgo/Merge-v0", av_controller="human")
    env.reset(seed=1)
    n, done = 0, False
    while not done:
        _, r, term, trunc, info = env.step(np.zeros(5, np.float32))
        assert 0.0 <= r <= 1.0
        n += 1
        done = term or trunc
    assert n == 750 and trunc and not term
    # 2,000 + 100 veh/h over 375 s: about 210 arrivals, most of them through.
    assert 180 <= info["left"] <= 220
    assert info["queued"] == 0
    with pytest.raises(ValueError, match="reset"):
        env.step(np.zeros(5, np.float32))


def test_desired_velocity_reward_is_flows_formula():
    # Without AVs the headway term is 0: the reward is FLOW's desired velocity alone.
    env = gym.make("stopgo/Merge-v0", av_share=0.0, target_velocity_mps=25.0)
    env.reset(seed=0)
    for _ in range(100):
        _, r, _, _, _ = env.step(np.zeros(5, np.float32))
        v = env.unwrapped.speeds_mps()
        max_cost = np.linalg.norm(np.full(len(v), 25.0))
        want = max(max_cost - np.linalg.norm(v - 25.0), 0.0) / (max_cost + np.finfo(np.float32).eps)
        assert r == pytest.approx(want, rel=1e-12, abs=1e-12)


def test_headway_penalty_lowers_the_reward():
    # A slotted AV closing on its leader (full acceleration) costs headway penalty. Without
    # the safe-speed cap: with it the AVs keep a time headway of 1 s or more on the highway
    # (the penalty came only from ramp AVs merging, and the ramp brings none since FLOW's
    # brings none).
    kw = {"benchmark": "merge2", "safe_speed": False}
    no_pen = gym.make("stopgo/Merge-v0", headway_weight=0.0, **kw)
    pen = gym.make("stopgo/Merge-v0", headway_weight=0.1, **kw)
    no_pen.reset(seed=3)
    pen.reset(seed=3)
    a = np.full(17, 1.5, np.float32)
    lower = 0
    for _ in range(300):
        r0 = no_pen.step(a)[1]
        r1 = pen.step(a)[1]
        assert r1 <= r0 + 1e-12
        lower += r1 < r0 - 1e-9
    assert lower > 0


def test_slots_fill_in_order_of_arrival_and_observations_pad_with_zeros():
    env = gym.make("stopgo/Merge-v0", benchmark="merge2", num_rl=3)
    obs, _ = env.reset(seed=2)
    seen = False
    for _ in range(400):
        obs, _, _, _, info = env.step(np.zeros(3, np.float32))
        slots = env.unwrapped.slot_ids()
        assert len(slots) == info["slotted"] == min(3, info["avs"])
        assert np.all(obs[5 * len(slots) :] == 0.0)
        for k in range(len(slots)):
            f = obs[5 * k : 5 * k + 5]
            assert 0.0 <= f[0] <= 2.0 and 0.0 <= f[2] <= 1.0 and 0.0 <= f[4] <= 1.0
        seen |= info["avs"] > 3
    assert seen  # more AVs than slots at some point: the rest drive as humans
    assert env.observation_space.contains(obs)


def test_actions_drive_the_slotted_avs():
    env = gym.make("stopgo/Merge-v0", benchmark="merge2")
    env.reset(seed=4)
    core = env.unwrapped
    checked = 0
    for _ in range(300):
        slots = core.slot_ids()
        veh = core.vehicles()
        ids, v = veh["id"], veh["speed_mps"]
        before = dict(zip(ids.tolist(), v.tolist()))
        a = np.where(np.arange(17) % 2 == 0, -1.5, 1.0).astype(np.float32)
        env.step(a)
        veh = core.vehicles()
        ids, v = veh["id"], veh["speed_mps"]
        after = dict(zip(ids.tolist(), v.tolist()))
        for k, i in enumerate(slots.tolist()):
            if i in after and before[i] > 1.0 and before[i] < 25.0:
                # ideal actuation over 0.5 s: exactly the action (the safe speed only lowers it)
                want = before[i] + 0.5 * float(a[k])
                assert after[i] <= want + 1e-9
                checked += after[i] == pytest.approx(want, abs=1e-9)
    assert checked > 100


def test_errors_are_one_line_value_errors():
    with pytest.raises(ValueError, match="benchmark"):
        gym.make("stopgo/Merge-v0", benchmark="bottleneck0")
    with pytest.raises(ValueError, match="av_controller"):
        gym.make("stopgo/Merge-v0", av_controller="krauss")
    with pytest.raises(ValueError, match="unknown option"):
        gym.make("stopgo/Merge-v0", lanes=2)
    with pytest.raises(ValueError, match="av_share"):
        gym.make("stopgo/Merge-v0", av_share=1.5)
    with pytest.raises(ValueError, match="reward"):
        gym.make("stopgo/Merge-v0", reward="bogus")
    with pytest.raises(stopgo.StopgoError, match="inflow"):
        gym.make("stopgo/Merge-v0", overrides={"inflow.demand_veh_per_h": -1.0})
    env = MergeEnv()
    with pytest.raises(ValueError, match="reset"):
        env.step(np.zeros(5, np.float32))
    env.reset(seed=0)
    with pytest.raises(stopgo.StopgoError, match="5 action"):
        env.step(np.zeros(4, np.float32))
    with pytest.raises(stopgo.StopgoError, match="finite"):
        env.step(np.full(5, np.nan, np.float32))


def test_baselines_run_without_collisions():
    for ctl in ("follower-stopper", "pi-saturation", "trained-human"):
        env = gym.make("stopgo/Merge-v0", benchmark="merge2", av_controller=ctl)
        env.reset(seed=1)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(np.zeros(17, np.float32))
            done = term or trunc
        assert trunc and not term, ctl


def test_an_episodes_scenario_runs_under_stopgo_run(tmp_path):
    # With a law for the AVs the episode's scenario is a complete stopgo scenario.
    env = gym.make("stopgo/Merge-v0", av_controller="follower-stopper")
    path = tmp_path / "merge.toml"
    path.write_text(env.unwrapped.scenario_toml())
    r = stopgo.run(str(path), seed=1, record=False)
    assert r["scenario"] == "flow-merge" and r["collisions"] == 0
    assert r["summary"]["avs"] > 0 and r["summary"]["mean_speed_mps"] > 15.0
