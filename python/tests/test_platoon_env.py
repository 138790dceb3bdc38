"""stopgo/Platoon-v0: an AV and N humans behind a recorded leader."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import stopgo
from gymnasium.utils.env_checker import check_env
from stopgo import FollowerStopperPolicy
from stopgo.platoon import DEFAULT_SERIES_DIR, PlatoonEnv, series_files


def _series(path):
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return data[:, 0], data[:, 1]


def test_registered_and_default_series():
    assert "stopgo/Platoon-v0" in gym.registry
    files = series_files(DEFAULT_SERIES_DIR)
    assert len(files) >= 1 and any(f.endswith("ring-wave.csv") for f in files)
    env = gym.make("stopgo/Platoon-v0")
    obs, info = env.reset(seed=0)
    assert obs.shape == (3,) and info["series"] in files
    assert env.action_space.low[0] == -3.0 and env.action_space.high[0] == 1.5
    assert info["horizon_steps"] == 3000
    assert env.unwrapped.speeds_mps().shape == (7,)


def test_check_env_default():
    check_env(gym.make("stopgo/Platoon-v0").unwrapped, skip_render_check=True)


def test_check_env_options():
    env = PlatoonEnv(
        n_humans=3,
        horizon_s=60.0,
        action_mode="velocity",
        observe="true",
        normalize=True,
        energy="accel",
        reward_energy=0.5,
        reward_gap=1.0,
        gap_min_m=3.0,
        gap_max_m=60.0,
        noise_mps2=0.0,
        idm={"v0_mps": 30.0},
        safe_speed=False,
    )
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=1)
    v, gap, vl = env.true_state()
    assert np.allclose(obs, [v / 30.0, gap / 100.0, vl / 30.0])


def test_leader_replays_the_series_at_every_step():
    env = gym.make("stopgo/Platoon-v0", horizon_s=120.0)
    for seed in (0, 1, 2):
        _, info = env.reset(seed=seed)
        t, v = _series(info["series"])
        u = env.unwrapped
        steps = 0
        done = False
        while not done:
            lead = u.speeds_mps()[-1]
            want = np.interp(info["start_s"] + u.time_s(), t, v)
            assert lead == pytest.approx(want, abs=1e-9), (seed, steps)
            _, _, te, tr, _ = env.step(np.array([0.3]))
            done = te or tr
            steps += 1
        assert steps == info["horizon_steps"] == 1200 and tr and not te


def test_starts_are_drawn_and_cover_the_horizon():
    env = PlatoonEnv(horizon_s=100.0)
    starts = set()
    for seed in range(20):
        _, info = env.reset(seed=seed)
        t, _ = _series(info["series"])
        assert t[0] <= info["start_s"] <= t[-1] - 100.0
        starts.add((info["series"], info["start_s"]))
    assert len(starts) == 20
    assert len({s for s, _ in starts}) > 1


def _rollout(env, seed, n=500):
    obs, info = env.reset(seed=seed)
    out = [obs]
    rewards = []
    rng = np.random.default_rng(7)
    for _ in range(n):
        obs, r, te, tr, _ = env.step(rng.uniform(-3.0, 1.5, size=1))
        out.append(obs)
        rewards.append(r)
        if te or tr:
            break
    return info, np.array(out), np.array(rewards), env.unwrapped.speeds_mps()


def test_deterministic_with_a_seed():
    a = _rollout(gym.make("stopgo/Platoon-v0"), 11)
    b = _rollout(gym.make("stopgo/Platoon-v0"), 11)
    assert a[0] == b[0]
    for x, y in zip(a[1:], b[1:]):
        np.testing.assert_array_equal(x, y)
    c = _rollout(gym.make("stopgo/Platoon-v0"), 12)
    assert not np.array_equal(a[3], c[3])


def test_sensed_gap_is_not_the_true_gap_but_close():
    env = PlatoonEnv(observe="sensed")
    env.reset(seed=3)
    diffs = []
    for _ in range(300):
        obs, *_ = env.step(np.array([0.0]))
        v, gap, vl = env.true_state()
        assert obs[0] == v
        diffs.append((obs[1] - gap, obs[2] - vl))
    d = np.abs(np.array(diffs))
    # The least-squares window (0.3 s) lags the truth, most when the leader brakes hard.
    assert d.max(0)[0] < 1.0 and d.mean(0)[1] < 0.5
    assert d.mean(0)[0] > 0.0


def _idm_accel(v, gap, v_lead, v0=45.0, t=1.0, a=1.3, b=2.0, s0=2.0):
    s_star = s0 + max(0.0, v * t + v * (v - v_lead) / (2.0 * np.sqrt(a * b)))
    return a * (1.0 - (v / v0) ** 4 - (s_star / max(gap, 0.1)) ** 2)


def _platoon_std(policy, action_mode, seed):
    env = gym.make("stopgo/Platoon-v0", action_mode=action_mode, observe="true")
    obs, _ = env.reset(seed=seed)
    speeds, ret, done = [], 0.0, False
    while not done:
        obs, r, te, tr, _ = env.step(np.array([policy(obs)]))
        assert not te
        ret += r
        done = tr
        speeds.append(env.unwrapped.speeds_mps())
    # Speed std over time of each follower and the AV (leader left out), after 30 s.
    return np.array(speeds)[300:, :-1].std(0).mean(), ret


def test_follower_stopper_damps_the_platoon():
    # No control: the AV drives as one more of the field's IDM drivers (without noise),
    # through the acceleration action. FollowerStopper at U = 7 m/s (the paper's) commands
    # the AV's speed (action_mode="velocity"). Same seed: same series, start and noise.
    for seed in (0, 1):
        human, human_ret = _platoon_std(lambda o: _idm_accel(*o), "accel", seed)
        fs_law = FollowerStopperPolicy(7.0)
        fs, fs_ret = _platoon_std(
            lambda o, p=fs_law: p([o[0], o[1], o[2] - o[0]]), "velocity", seed
        )
        assert fs < 0.7 * human, (seed, fs, human)
        assert fs_ret > human_ret


def test_flooring_it_does_not_crash_and_episodes_end():
    # Without the failsafe a 40 m/s command is still caught by the engine's emergency
    # braking (below every law): no collision, the episode runs to its horizon.
    env = PlatoonEnv(safe_speed=False, action_mode="velocity", horizon_s=60.0)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, te, tr, _ = env.step(np.array([40.0]))
        assert not te and env.true_state()[1] > 0.0
        done = tr
    with pytest.raises(stopgo.StopgoError, match="reset"):
        env.step(np.array([0.0]))
    env.reset()  # from the last episode's stream
    env.step(np.array([0.0]))


def test_own_series_folder(tmp_path):
    t = np.arange(0.0, 60.01, 0.1)
    v = 8.0 + 2.0 * np.sin(t / 5.0)
    (tmp_path / "mine.csv").write_text(
        "t_s,v_mps\n" + "".join(f"{a:.1f},{b:.6f}\n" for a, b in zip(t, v))
    )
    env = gym.make("stopgo/Platoon-v0", series_dir=tmp_path, horizon_s=600.0, n_humans=2)
    obs, info = env.reset(seed=4)
    assert info["series"].endswith("mine.csv") and info["start_s"] == 0.0
    # A series shorter than the horizon ends the episode at its end.
    assert info["horizon_steps"] == 599
    assert env.unwrapped.speeds_mps().shape == (4,)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_humans": -1}, "n_humans"),
        ({"horizon_s": 0.0}, "horizon_s"),
        ({"step_s": -0.1}, "step_s"),
        ({"action_mode": "jerk"}, "action_mode"),
        ({"energy": "co2"}, "energy"),
        ({"observe": "lidar"}, "observe"),
        ({"gap_min_m": 50.0, "gap_max_m": 10.0}, "gap_min_m"),
        ({"a_min_mps2": 1.0}, "a_min_mps2"),
        ({"reward_gap": float("nan")}, "reward_gap"),
        ({"noise_mps2": -1.0}, "noise_mps2"),
        ({"idm": {"v0": 30.0}}, "idm"),
        ({"idm": {"v0_mps": -1.0}}, "idm"),
        ({"series_dir": "/nonexistent/stopgo"}, "not a folder"),
        ({"series": []}, "empty"),
        ({"render_mode": "human"}, "render_mode"),
    ],
)
def test_bad_options_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PlatoonEnv(**kwargs)


def test_bad_series_files_raise(tmp_path):
    with pytest.raises(ValueError, match="no \\*.csv"):
        PlatoonEnv(series_dir=tmp_path)
    (tmp_path / "bad.csv").write_text("t_s,v_mps\n0,1\n0,2\n1,3\n")
    with pytest.raises(ValueError, match="times must increase"):
        PlatoonEnv(series_dir=tmp_path)
    (tmp_path / "bad.csv").write_text("time,speed\n0,1\n1,2\n")
    with pytest.raises(ValueError, match="t_s and v_mps"):
        PlatoonEnv(series_dir=tmp_path)


def _compare_infos(iv, is_):
    for key in ("series", "start_s", "horizon_steps"):
        assert (key in iv) == (key in is_), key
        if key in is_:
            np.testing.assert_array_equal(iv["_" + key], is_["_" + key], err_msg=key)
            mask = is_["_" + key]
            np.testing.assert_array_equal(iv[key][mask], is_[key][mask], err_msg=key)


@pytest.mark.parametrize(
    "kw",
    [
        {"horizon_s": 2.0},
        {"horizon_s": 1.5, "action_mode": "velocity", "observe": "true", "energy": "accel"},
        {"horizon_s": 2.0, "av_controller": "follower-stopper"},
    ],
)
def test_the_vector_env_is_the_sync_vector_env_of_platoon_envs(kw):
    from gymnasium.vector import AutoresetMode, SyncVectorEnv
    from stopgo.platoon import PlatoonVectorEnv

    n = 20 if "av_controller" in kw else 4  # 20: more than a thread's share of 8 (with_min_len)
    v = PlatoonVectorEnv(n, threads=2 if "av_controller" in kw else 1, **kw)
    s = SyncVectorEnv(
        [lambda: PlatoonEnv(**kw) for _ in range(n)], autoreset_mode=AutoresetMode.NEXT_STEP
    )
    assert v.observation_space == s.observation_space and v.action_space == s.action_space
    assert v.single_action_space == s.single_action_space
    ov, iv = v.reset(seed=5)
    os_, is_ = s.reset(seed=5)
    np.testing.assert_array_equal(ov, os_)
    _compare_infos(iv, is_)
    rng = np.random.default_rng(0)
    lo, hi = v.single_action_space.low[0], v.single_action_space.high[0]
    ends = resets = 0
    for _ in range(70):  # several episodes of 15-20 steps: autoreset included
        act = rng.uniform(lo, hi, size=(n, 1))
        xv = v.step(act)
        xs = s.step(act)
        for k in range(4):
            np.testing.assert_array_equal(xv[k], xs[k], err_msg=f"item {k}")
        _compare_infos(xv[4], xs[4])
        resets += int(xs[4].get("_series", np.zeros(n, bool)).sum())
        ends += int((xv[2] | xv[3]).sum())
        assert v.observation_space.contains(xv[0])
    assert ends >= 3 * n and resets >= 2 * n
    for k in range(n):
        np.testing.assert_array_equal(v.speeds_mps(k), s.envs[k].unwrapped.speeds_mps())


def test_make_vec_uses_the_batched_form():
    from stopgo.platoon import PlatoonVectorEnv

    v = gym.make_vec("stopgo/Platoon-v0", num_envs=3, horizon_s=5.0)
    assert isinstance(v.unwrapped, PlatoonVectorEnv)
    obs, info = v.reset(seed=0)
    assert obs.shape == (3, 3) and info["_series"].all()
    obs, r, te, tr, _ = v.step(v.action_space.sample())
    assert r.shape == (3,) and te.dtype == np.bool_ and tr.dtype == np.bool_


@pytest.mark.parametrize("av", ["human", "follower-stopper", "pi-saturation"])
def test_baselines_ignore_the_actions(av):
    a = PlatoonEnv(horizon_s=20.0, av_controller=av)
    b = PlatoonEnv(horizon_s=20.0, av_controller=av)
    a.reset(seed=3)
    b.reset(seed=3)
    done = False
    while not done:
        xa = a.step(np.array([-3.0]))
        xb = b.step(np.array([1.5]))
        np.testing.assert_array_equal(xa[0], xb[0])
        assert xa[1] == xb[1]
        done = xa[2] or xa[3]
    assert not xa[2]


def test_av_controller_is_checked():
    with pytest.raises(ValueError, match="av_controller"):
        PlatoonEnv(av_controller="nope")
