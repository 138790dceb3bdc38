"""The Gymnasium environments: Gymnasium's own checks, the vector form against
SyncVectorEnv, and the FollowerStopper baseline damping the wave."""

import gymnasium as gym
import numpy as np
import pytest
import stopgo
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import SyncVectorEnv
from stopgo.env import RingEnv, RingVectorEnv

SMALL = dict(warmup_s=20.0, horizon_s=30.0)


@pytest.mark.parametrize(
    "kw",
    [
        {},
        {"action_mode": "accel", "reward": "accel", "history": 3},
        {"observe_all_speeds": True, "vehicles": (18, 22), "reward": {"speed": 1.0, "fuel": 0.01}},
        {"n_avs": 3, "ideal_actuation": False},
    ],
)
def test_the_env_passes_gymnasiums_checks(kw):
    env = RingEnv(**SMALL, **kw)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert 220.0 <= info["ring_length_m"] <= 270.0


def test_gym_make_registers_the_env():
    env = gym.make("stopgo/Ring-v0", **SMALL)
    obs, _ = env.reset(seed=1)
    obs2, r, term, trunc, info = env.step(env.action_space.sample())
    assert obs2.shape == (3,) and np.isfinite(r) and not term


def test_same_seed_same_episode_and_episodes_end():
    a, b = RingEnv(**SMALL), RingEnv(**SMALL)
    oa, ia = a.reset(seed=11)
    ob, ib = b.reset(seed=11)
    np.testing.assert_array_equal(oa, ob)
    assert ia == ib
    steps = 0
    while True:
        x = a.step(np.array([6.0]))
        y = b.step(np.array([6.0]))
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1:4] == y[1:4]
        steps += 1
        if x[2] or x[3]:
            break
    assert x[3] and steps == 300, "a safe AV at 6 m/s reaches the horizon"
    with pytest.raises(stopgo.StopgoError, match="reset"):
        a.step(np.array([6.0]))
    assert a.reset()[1]["ring_length_m"] != ia["ring_length_m"]


def test_the_vector_env_is_the_sync_vector_env_of_ring_envs():
    n = 4
    kw = dict(warmup_s=5.0, horizon_s=3.0)
    v = RingVectorEnv(n, threads=2, **kw)
    s = SyncVectorEnv(
        [lambda: RingEnv(**kw) for _ in range(n)], autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP
    )
    assert v.observation_space == s.observation_space and v.action_space == s.action_space
    ov, _ = v.reset(seed=5)
    os_, _ = s.reset(seed=5)
    np.testing.assert_array_equal(ov, os_)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(75):  # several episodes of 30 steps: autoreset included
        act = rng.uniform(0.0, 12.0, size=(n, 1))
        xv = v.step(act)
        xs = s.step(act)
        for k in range(4):
            np.testing.assert_array_equal(xv[k], xs[k], err_msg=f"item {k}")
        ends += int(xv[3].sum())
        assert v.observation_space.contains(xv[0])
    assert ends == 2 * n


def test_make_vec_uses_the_batched_form():
    v = gym.make_vec("stopgo/Ring-v0", num_envs=3, vectorization_mode="vector_entry_point", **SMALL)
    obs, _ = v.reset(seed=0)
    assert obs.shape == (3, 3)
    obs, r, te, tr, _ = v.step(v.action_space.sample())
    assert r.shape == (3,) and te.dtype == np.bool_


def _episode_std(env, policy, seed):
    obs, _ = env.reset(seed=seed)
    speeds = []
    policy.reset()
    done = False
    while not done:
        obs, r, term, trunc, _ = env.step(np.array([policy(obs)]))
        speeds.append(env.speeds_mps())
        done = term or trunc
    s = np.array(speeds)[len(speeds) // 2 :]
    return s.std(ddof=1)


def test_the_follower_stopper_baseline_damps_the_wave():
    kw = dict(warmup_s=100.0, horizon_s=300.0, ring_length_m=(260.0, 260.0), ideal_actuation=False)
    env = RingEnv(**kw)
    fs = np.mean([_episode_std(env, stopgo.FollowerStopperPolicy(6.5), s) for s in (1, 2)])
    # All human: the same ring, protocol and time window with no AV.
    human = []
    for seed in (1, 2):
        r = stopgo.run("ring-human-22", seed=seed, duration_s=400.0, step_s=0.1, output_hz=10.0)
        human.append(r["speed_mps"][-1500:].std(ddof=1))
    assert fs < 0.75 * np.mean(human), (fs, human)
    pi = _episode_std(env, stopgo.PiSaturationPolicy(), 1)
    assert pi < np.mean(human), (pi, human)


def test_bad_settings_are_refused():
    with pytest.raises(stopgo.StopgoError, match="n_avs"):
        RingEnv(n_avs=30)
    with pytest.raises(ValueError, match="action_mode"):
        RingEnv(action_mode="brake")
    with pytest.raises(ValueError, match="reward"):
        RingEnv(reward="comfort")
    with pytest.raises(stopgo.StopgoError, match="ring_length_m"):
        RingEnv(ring_length_m=(270.0, 220.0))
    env = RingEnv(**SMALL)
    env.reset(seed=0)
    with pytest.raises(stopgo.StopgoError, match="finite"):
        env.step(np.array([np.nan]))


def test_rgb_array_render_draws_the_ring():
    env = RingEnv(render_mode="rgb_array", **SMALL)
    env.reset(seed=2)
    img = env.render()
    assert img.shape == (256, 256, 3) and img.dtype == np.uint8
    blue = np.all(img == (30, 60, 220), axis=-1)
    assert blue.any(), "the AV is drawn"
    coloured = (img[..., 2] == 0) & (img[..., 0] + img[..., 1].astype(int) > 0)
    assert coloured.sum() > 21 * 9, "every human car is drawn"
    assert RingEnv(**SMALL).render() is None
    with pytest.raises(ValueError, match="render_mode"):
        RingEnv(render_mode="human")


def test_gymnasiums_vector_wrappers_take_the_vector_env():
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    v = RecordEpisodeStatistics(RingVectorEnv(3, warmup_s=5.0, horizon_s=2.0))
    v.reset(seed=0)
    episodes = 0
    for _ in range(45):
        _, _, te, tr, info = v.step(np.full((3, 1), 6.0))
        if "episode" in info:
            episodes += int(info["_episode"].sum())
    assert episodes >= 6


def test_settings_that_cannot_mean_what_they_say_are_refused():
    with pytest.raises(stopgo.StopgoError, match="ideal_actuation"):
        RingEnv(action_mode="accel", ideal_actuation=False)
    with pytest.raises(stopgo.StopgoError, match="fuel model"):
        RingEnv(reward="fuel", overrides={"fuel": {"kind": "none"}})


def test_observations_are_sensed_by_default_and_true_on_request():
    kw = dict(SMALL, overrides={"av.sensing.gap_noise_m": 0.5})
    sensed, true = RingEnv(**kw), RingEnv(**kw, observe="true")
    again = RingEnv(**kw)
    for env in (sensed, true, again):
        env.reset(seed=5)
    differ = 0
    for _ in range(50):
        s, t, a = (e.step(np.array([6.0]))[0] for e in (sensed, true, again))
        assert s[0] == t[0]  # the AV's own speed is exact
        np.testing.assert_array_equal(s, a)  # the same seed, the same noise
        differ += abs(s[1] - t[1]) > 1e-6
    assert differ > 40
    # An ideal sensor gives the true state; "true" is the state's gap.
    ideal = RingEnv(**SMALL, overrides={"av.sensing.ideal": True})
    plain = RingEnv(**SMALL, observe="true")
    np.testing.assert_array_equal(ideal.reset(seed=2)[0], plain.reset(seed=2)[0])
    for _ in range(20):
        np.testing.assert_array_equal(
            ideal.step(np.array([6.0]))[0], plain.step(np.array([6.0]))[0]
        )
    with pytest.raises(ValueError, match="observe"):
        RingEnv(**SMALL, observe="exact")
