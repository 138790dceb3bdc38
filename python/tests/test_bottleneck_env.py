"""stopgo/Bottleneck-v0: FLOW's bottleneck benchmark on stopgo's engine."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import stopgo
from gymnasium.utils.env_checker import check_env
from stopgo.roads import BottleneckEnv


def _rollout(env, seed, steps, action_seed=0):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    out, rewards = [obs], []
    for _ in range(steps):
        a = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards), env.unwrapped.speeds_mps()


def test_registered_with_flows_road():
    assert "stopgo/Bottleneck-v0" in gym.registry
    env = gym.make("stopgo/Bottleneck-v0")
    obs, info = env.reset(seed=0)
    assert obs.shape == (100,) and obs.dtype == np.float32
    assert env.action_space.shape == (20,) and env.action_space.high[0] == 3.0
    core = env.unwrapped._core
    assert (core.horizon_steps, core.sim_step_s) == (1500, 0.5)
    # the 40 warm-up steps have run
    assert env.unwrapped.time_s() == pytest.approx(20.0)
    toml = env.unwrapped.scenario_toml()
    assert "length_m = 985.0" in toml and "lanes = 4" in toml
    assert "demand_veh_per_h = 2500.0" in toml and "v0_mps = 23.0" in toml
    for lane, at in ((3, 550.0), (0, 550.0), (1, 830.0)):
        assert f"lane = {lane}\nat_m = {at}" in toml


def test_lanes_narrow_to_two_and_then_one():
    env = gym.make("stopgo/Bottleneck-v0", av_controller="human")
    env.reset(seed=1)
    used = set()
    for _ in range(1500):
        env.step(np.zeros(20, np.float32))
        veh = env.unwrapped.vehicles()
        x, lane = veh["position_m"], veh["lane"]
        assert np.all(~np.isin(lane[x > 550.0], (0, 3)))
        assert np.all(lane[x > 830.0] == 2)
        used.update(lane.tolist())
    assert used == {0, 1, 2, 3}


def test_check_env_default():
    check_env(gym.make("stopgo/Bottleneck-v0").unwrapped, skip_render_check=True)


@pytest.mark.parametrize(
    "options",
    [
        {"benchmark": "bottleneck1", "horizon_steps": 300},
        {"reward": "desired-velocity", "horizon_steps": 300},
        {"reward": {"speed": 1.0, "fuel": 0.05}, "horizon_steps": 300},
        {"av_controller": "follower-stopper", "horizon_steps": 300},
        {"av_controller": "pi-saturation", "horizon_steps": 300, "warmup_steps": 0},
        {"overrides": {"inflow.demand_veh_per_h": 1500.0}, "num_rl": 4, "horizon_steps": 300},
    ],
)
def test_check_env_options(options):
    check_env(BottleneckEnv(**options), skip_render_check=True)


def test_same_seed_same_arrays():
    env = gym.make("stopgo/Bottleneck-v0", horizon_steps=400)
    a = _rollout(env, 5, 400)
    b = _rollout(gym.make("stopgo/Bottleneck-v0", horizon_steps=400), 5, 400)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    c = _rollout(env, 6, 400)
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_outflow_reward_is_the_windowed_outflow_over_2000():
    env = gym.make("stopgo/Bottleneck-v0", av_controller="human")
    env.reset(seed=2)
    total = 0.0
    for _ in range(600):
        _, r, _, _, info = env.step(np.zeros(20, np.float32))
        assert r == pytest.approx(info["outflow_veh_per_h"] / 2000.0)
        # whole vehicles over a 5 s window: multiples of 720 veh/h
        assert info["outflow_veh_per_h"] % 720.0 == pytest.approx(0.0, abs=1e-6)
        total += r
    assert total > 0.0 and info["left"] > 0


def test_uncontrolled_outflow_is_below_demand_and_one_lanes_capacity():
    env = gym.make("stopgo/Bottleneck-v0", av_share=0.0)
    env.reset(seed=1)
    done = False
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(20, np.float32))
        done = term or trunc
    outflow = info["left"] * 3600.0 / 750.0
    # the one lane's discharge, well below the 2,500 veh/h demand (docs/envs/bottleneck.md)
    assert 1500.0 < outflow < 2400.0


def test_errors():
    with pytest.raises(ValueError, match="benchmark"):
        gym.make("stopgo/Bottleneck-v0", benchmark="merge0")
    with pytest.raises(ValueError, match="num_rl"):
        gym.make("stopgo/Bottleneck-v0", num_rl=-1)
    with pytest.raises(stopgo.StopgoError, match="num_rl"):
        gym.make("stopgo/Bottleneck-v0", num_rl=0)
    with pytest.raises(stopgo.StopgoError, match="human.model"):
        gym.make("stopgo/Bottleneck-v0", overrides={"human.model": {"kind": "ov-ftl"}})
