"""stopgo.multiagent: one agent per AV as a PettingZoo ParallelEnv (rings and open roads)."""

from __future__ import annotations

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test
from stopgo import multiagent

# A 1 km open road whose first 10 vehicles start on it (every second one an AV) and whose
# arrivals (1,800 veh/h) are AVs at a share of 0.5: agents are there from the start,
# arrive and leave all through an episode.
OPEN = dict(
    overrides={
        "road.length_m": 1000.0,
        "detectors.positions_m": [500.0],
        "vehicles.count": 10,
        "inflow.av_share": 0.5,
        "inflow.av_controller": {"kind": "follower-stopper"},
        "groups": [{"name": "avs", "every": 2}],
        "events": [
            {"t_s": 0.0, "group": "avs", "controller": {"kind": "follower-stopper"}, "u_mps": 15.0}
        ],
    },
    horizon_s=120.0,
)


def open_road(**kw):
    return multiagent.parallel_env("open-road", **{**OPEN, **kw})


# The built-in lane-drop road shortened: 2 km of 3 lanes, lane 2 (the leftmost) ending at
# 1.2 km after a 300 m merge zone, 3,600 veh/h arriving, 30 % of them AVs; 12 vehicles on the
# road at the start, every third an AV.
LANE_DROP = dict(
    overrides={
        "road.length_m": 2000.0,
        "lane_drops": [{"lane": 2, "at_m": 1200.0, "merge_zone_m": 300.0}],
        "detectors.positions_m": [1000.0],
        "inflow.demand_veh_per_h": 3600.0,
        "inflow.av_share": 0.3,
        "inflow.av_controller": {"kind": "follower-stopper"},
        "vehicles.count": 12,
        "groups": [{"name": "avs", "every": 3}],
        "events": [
            {"t_s": 0.0, "group": "avs", "controller": {"kind": "follower-stopper"}, "u_mps": 15.0}
        ],
    },
    horizon_s=150.0,
)


def lane_drop(**kw):
    return multiagent.parallel_env("lane-drop", **{**LANE_DROP, **kw})


def test_default_ring_agents_and_spaces():
    env = multiagent.parallel_env()
    obs, infos = env.reset(seed=0)
    assert len(env.agents) == 10 and env.agents == env.possible_agents
    assert all(a.startswith("av_") for a in env.agents)
    assert set(obs) == set(infos) == set(env.agents)
    for a in env.agents:
        assert env.observation_space(a).contains(obs[a])
        assert env.action_space(a).shape == (1,)
    # The AVs of ring-large: every 22nd vehicle.
    assert [int(a[3:]) for a in env.agents] == list(range(22, 221, 22))


def test_parallel_api_ring():
    parallel_api_test(multiagent.parallel_env(horizon_s=20.0, warmup_s=5.0), num_cycles=300)


def test_parallel_api_open_road_with_arriving_and_leaving_avs():
    parallel_api_test(open_road(), num_cycles=1000)


def test_parallel_api_lane_drop_road():
    parallel_api_test(lane_drop(), num_cycles=1500)


def _lane_leader_obs(core, max_gap_m, ring_m=None):
    """Each AV's [v, gap, v_lead] from the state: its leader the nearest vehicle ahead on
    its own lane (on a ring of `ring_m` metres, around it)."""
    ids, x, lanes = core.vehicle_ids(), core.positions_m(), core.lanes()
    v, length = core.speeds_mps(), core.lengths_m()
    if ring_m is not None:
        x = np.mod(x, ring_m)
    out = {}
    for i, vid in enumerate(ids):
        same = [j for j in range(len(ids)) if lanes[j] == lanes[i] and j != i]
        if ring_m is not None and same:
            j = min(same, key=lambda j: (x[j] - x[i]) % ring_m)
            gap = min(max((x[j] - x[i]) % ring_m - length[j], 0.0), max_gap_m)
            out[f"av_{vid}"] = (v[i], gap, v[j])
            continue
        ahead = [j for j in same if x[j] > x[i]]
        if ahead:
            j = min(ahead, key=lambda j: x[j])
            gap = min(max(x[j] - length[j] - x[i], 0.0), max_gap_m)
            out[f"av_{vid}"] = (v[i], gap, v[j])
        else:
            out[f"av_{vid}"] = (v[i], max_gap_m, v[i])
    return out


def test_lane_drop_agents_change_lanes_and_see_their_lanes_leader():
    env = lane_drop(reward_scope="local", observe="true")
    core = env._core
    obs, _ = env.reset(seed=2)
    rng = np.random.default_rng(1)
    checked = 0
    while env.agents:
        actions = {a: np.array([rng.uniform(5.0, 30.0)]) for a in env.agents}
        obs, rewards, term, trunc, _ = env.step(actions)
        assert not any(term[a] for a in env.agents)
        want = _lane_leader_obs(core, 200.0)
        for a in env.agents:
            np.testing.assert_allclose(obs[a], want[a], rtol=1e-12, atol=1e-9, err_msg=a)
            checked += 1
    assert checked > 1000
    changes = core.lane_changes()
    agent_ids = {int(a[3:]) for a in env.possible_agents}
    merged = {vid for _, vid, lane_from, lane_to in changes if lane_from == 2 and lane_to == 1}
    assert merged & agent_ids, "no AV merged out of the dropped lane"
    assert {vid for _, vid, _, _ in changes} & agent_ids


def test_two_lane_ring_agents_see_their_lanes_leader():
    # ring-2lane (260 m, 44 drivers, MOBIL) with every 11th vehicle an AV.
    env = multiagent.parallel_env(
        "ring-2lane",
        overrides={
            "groups": [{"name": "avs", "every": 11}],
            "events": [
                {
                    "t_s": 0.0,
                    "group": "avs",
                    "controller": {"kind": "follower-stopper"},
                    "u_mps": 5.0,
                }
            ],
        },
        warmup_s=20.0,
        horizon_s=60.0,
        observe="true",
    )
    core = env._core
    env.reset(seed=1)
    assert len(env.agents) == 4
    rng = np.random.default_rng(2)
    while env.agents:
        obs, *_ = env.step({a: np.array([rng.uniform(0.0, 12.0)]) for a in env.agents})
        want = _lane_leader_obs(core, 200.0, ring_m=260.0)
        for a in env.agents:
            np.testing.assert_allclose(obs[a], want[a], rtol=1e-9, atol=1e-9, err_msg=a)
    assert core.lane_changes(), "no lane change at all"


def test_open_road_agents_arrive_and_leave():
    env = open_road(action_mode="accel", reward_scope="local")
    obs, _ = env.reset(seed=3)
    first = set(env.agents)
    assert len(first) == 5
    seen, left, arrived = set(first), set(), set()
    rng = np.random.default_rng(0)
    for _ in range(1200):
        actions = {a: rng.uniform(-0.5, 1.5, size=1) for a in env.agents}
        before = set(env.agents)
        obs, rew, term, trunc, infos = env.step(actions)
        assert before <= set(obs) and set(obs) == set(rew) == set(term) == set(trunc)
        new = set(obs) - before
        assert not (new & seen), "an agent came back"
        assert all(not term[a] and not trunc[a] for a in new)
        arrived |= new
        seen |= new
        gone = {a for a in obs if term[a]}
        assert not any(trunc[a] for a in gone)
        left |= gone
        assert set(env.agents) == set(obs) - gone - {a for a in obs if trunc[a]}
        assert set(env.agents) <= set(env.possible_agents)
        for a in env.agents:
            assert env.observation_space(a).contains(obs[a]), (a, obs[a])
        if not env.agents:
            break
    assert len(arrived) >= 10 and len(left) >= 10
    assert first <= left  # the first AVs reach the end of the 1 km road
    # Truncated at the horizon: 120 s.
    assert any(trunc.values()) and not env.agents
    with pytest.raises(ValueError, match="call reset"):
        env.step({})


def test_determinism_with_a_seed():
    def rollout(seed, env):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(7)
        out = [np.stack([obs[a] for a in env.agents])]
        for _ in range(100):
            acts = {a: rng.uniform(0.0, 10.0, size=1) for a in env.agents}
            obs, rew, *_ = env.step(acts)
            out.append(np.stack([obs[a] for a in sorted(obs)]))
            out.append(np.array([rew[a] for a in sorted(rew)]))
        return out

    for make in (lambda: multiagent.parallel_env(warmup_s=10.0), open_road):
        a, b = make(), make()
        ra, rb, rc = rollout(5, a), rollout(5, b), rollout(6, b)
        assert all(np.array_equal(x, y) for x, y in zip(ra, rb))
        assert len(ra) != len(rc) or not all(np.array_equal(x, y) for x, y in zip(ra, rc))
        # A reset with the same seed on a used environment gives the episode again.
        assert all(np.array_equal(x, y) for x, y in zip(ra, rollout(5, a)))


def test_threads_give_the_same_bits():
    def rollout(threads):
        env = multiagent.parallel_env(vehicles=2200, warmup_s=2.0, threads=threads)
        obs, _ = env.reset(seed=4)
        for _ in range(20):
            obs, *_ = env.step({a: np.array([5.0]) for a in env.agents})
        return np.stack([obs[a] for a in env.agents]), env.speeds_mps()

    for x, y in zip(rollout(1), rollout(2)):
        assert np.array_equal(x, y)


def test_actions_drive_the_avs():
    # With ideal actuation an acceleration a gives v + a dt (where the safe speed allows).
    env = multiagent.parallel_env(action_mode="accel", warmup_s=20.0, safe_speed=False)
    obs, _ = env.reset(seed=1)
    dt = env._core.step_s
    obs2, *_ = env.step({a: np.array([-0.5]) for a in env.agents})
    for a in env.agents:
        if obs[a][0] > 0.1:
            assert obs2[a][0] == pytest.approx(obs[a][0] - 0.5 * dt, abs=1e-6)
    # Velocity commands: all AVs asked for 0 m/s slow down; an agent left out keeps its
    # last command.
    env = multiagent.parallel_env(warmup_s=20.0, normalize=True)
    obs, _ = env.reset(seed=1)
    assert all(o[1] <= 2.0 for o in obs.values())  # gaps normalised by 100 m (cap 200 m)
    for _ in range(20):
        obs, rew, *_ = env.step({a: np.array([0.0]) for a in env.agents[1:]})
    v = {a: obs[a][0] for a in env.agents}
    assert all(v[a] < 0.05 for a in env.agents[1:])
    assert v[env.agents[0]] > 0.05
    # The shared reward is the mean speed of all vehicles.
    assert len(set(rew.values())) == 1
    assert rew[env.agents[0]] == pytest.approx(float(env.speeds_mps().mean()))


def test_any_scenario_with_avs():
    # Experiment A: its one AV (the paper's fleet vehicle), its later events dropped.
    env = multiagent.parallel_env("experiment-a", horizon_s=10.0)
    obs, _ = env.reset(seed=1)
    assert len(env.agents) == 1 and env.possible_agents == env.agents
    for _ in range(200):
        obs, rew, term, trunc, _ = env.step({a: np.array([5.0]) for a in env.agents})
    assert all(trunc.values()) and env.agents == []
    # A dict scenario and a ring resized at its density.
    env = multiagent.parallel_env("ring-large", vehicles=2200, warmup_s=1.0, horizon_s=1.0)
    env.reset(seed=0)
    assert len(env.agents) == 100


def test_aec_form():
    from pettingzoo.test import api_test

    api_test(multiagent.env(horizon_s=5.0, warmup_s=1.0), num_cycles=20)
    assert multiagent.raw_env(horizon_s=5.0).possible_agents


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (dict(action_mode="jump"), "action_mode"),
        (dict(reward_scope="team"), "reward_scope"),
        (dict(reward="comfort"), "reward"),
        (dict(horizon_s=0.0), "horizon_s"),
        (dict(warmup_s=-1.0), "warmup_s"),
        (dict(vehicles=1), "vehicles"),
        (dict(max_gap_m=0.0), "max_gap_m"),
        (dict(v_max_mps=float("nan")), "v_max_mps"),
        (dict(step_s=-0.1), "step_s"),
        (dict(threads=0), "threads"),
        (dict(action_mode="accel", ideal_actuation=False), "ideal_actuation"),
        (dict(scenario="ring-human-22"), "no AVs"),
        (dict(scenario="no-such-scenario"), "no-such-scenario"),
        (dict(scenario="open-road", vehicles=10), "vehicles"),
        (dict(scenario="open-road", overrides={"inflow.av_share": 0.1}, warmup_s=10.0), "warmup_s"),
        (dict(overrides={"vehicles.count": "many"}), "vehicles.count"),
        (dict(render_mode="human"), "render_mode"),
        (dict(observe="radar"), "observe"),
    ],
)
def test_bad_options_raise_one_line(kw, match):
    with pytest.raises(ValueError, match=match) as e:
        multiagent.parallel_env(**kw)
    assert "\n" not in str(e.value)


def test_bad_steps_raise_one_line():
    env = multiagent.parallel_env(warmup_s=1.0)
    with pytest.raises(ValueError, match="reset"):
        env.step({})
    env.reset(seed=0)
    for actions, match in [
        ({"av_1": np.array([1.0])}, "av_1"),
        ({env.agents[0]: np.array([np.inf])}, "finite"),
    ]:
        with pytest.raises(ValueError, match=match) as e:
            env.step(actions)
        assert "\n" not in str(e.value)


@pytest.mark.parametrize(
    "av, kw",
    [
        ("human", {}),
        ("follower-stopper", {}),
        ("pi-saturation", {}),
        ("follower-stopper", {"scenario": "open-road", **OPEN}),
    ],
)
def test_baselines_ignore_the_actions(av, kw):
    base = dict(vehicles=44, horizon_s=10.0, warmup_s=5.0) if not kw else {}
    a = multiagent.parallel_env(**{**base, **kw}, av_controller=av)
    b = multiagent.parallel_env(**{**base, **kw}, av_controller=av)
    a.reset(seed=4)
    b.reset(seed=4)
    for _ in range(60):
        if not a.agents:
            break
        xa = a.step({g: np.array([0.0]) for g in a.agents})
        xb = b.step({g: np.array([25.0]) for g in b.agents})
        assert xa[0].keys() == xb[0].keys()
        for g in xa[0]:
            np.testing.assert_array_equal(xa[0][g], xb[0][g])
            assert xa[1][g] == xb[1][g]


def test_human_baseline_refuses_arriving_avs():
    with pytest.raises(Exception, match="human"):
        multiagent.parallel_env("open-road", **OPEN, av_controller="human")


# Sensed observations (the default) against the true state.


def _rollout(env, seed, steps, v_cmd=8.0):
    """Every step's observations `{agent: obs}` (the reset's first) under constant
    commands, which do not depend on the observations: the traffic is the same whatever
    the env observes."""
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        if not env.agents:
            break
        obs, *_ = env.step({a: np.array([v_cmd]) for a in env.agents})
        out.append(obs)
    return out


def _same(xs, ys):
    return len(xs) == len(ys) and all(
        x.keys() == y.keys() and all(np.array_equal(x[a], y[a]) for a in x) for x, y in zip(xs, ys)
    )


def test_observe_true_is_the_state_at_the_steps_start():
    # On one lane the true observation is the gap and leader speed the step sensed at its
    # start (before the move), and the AV's speed now.
    env = multiagent.parallel_env(warmup_s=5.0, observe="true")
    core = env._core
    env.reset(seed=2)
    for _ in range(30):
        before = _lane_leader_obs(core, 200.0, ring_m=2600.0)
        obs, *_ = env.step({a: np.array([9.0]) for a in env.agents})
        v = dict(zip(core.vehicle_ids().tolist(), core.speeds_mps()))
        for a in env.agents:
            _, gap, v_lead = before[a]
            np.testing.assert_allclose(obs[a], [v[int(a[3:])], gap, v_lead], rtol=1e-12, atol=1e-5)


def test_sensed_gaps_are_noisy_and_reproducible():
    noisy = {"overrides": {"av.sensing.gap_noise_m": 0.5}, "vehicles": 44, "warmup_s": 5.0}
    sensed = _rollout(multiagent.parallel_env(**noisy), 3, 100)
    again = _rollout(multiagent.parallel_env(**noisy), 3, 100)
    true = _rollout(multiagent.parallel_env(**noisy, observe="true"), 3, 100)
    other = _rollout(multiagent.parallel_env(**noisy), 4, 100)
    assert _same(sensed, again)
    assert not _same(sensed, other)
    s = np.array([[o[a] for a in sorted(o)] for o in sensed])
    t = np.array([[o[a] for a in sorted(o)] for o in true])
    # The AV's own speed is exact; the gap carries the noise (0.5 m, smoothed over 3
    # samples) and the leader speed its slope.
    assert np.array_equal(s[..., 0], t[..., 0])
    err = np.abs(s[..., 1] - t[..., 1])
    assert 0.05 < err.mean() < 1.0 and (err > 0).mean() > 0.99
    assert np.abs(s[..., 2] - t[..., 2]).mean() > 0.1
    # Without noise (the default) the sensed gap is the smoothed true one: close, not equal.
    quiet = {"vehicles": 44, "warmup_s": 5.0}
    s0 = _rollout(multiagent.parallel_env(**quiet), 3, 100)
    t0 = _rollout(multiagent.parallel_env(**quiet, observe="true"), 3, 100)
    s0 = np.array([[o[a] for a in sorted(o)] for o in s0])
    t0 = np.array([[o[a] for a in sorted(o)] for o in t0])
    assert np.abs(s0[..., 1] - t0[..., 1]).max() < 0.5
    assert not np.array_equal(s0[..., 1:], t0[..., 1:])


def test_ideal_sensing_gives_the_true_state():
    ideal = {"overrides": {"av.sensing.ideal": True}, "vehicles": 44, "warmup_s": 5.0}
    sensed = _rollout(multiagent.parallel_env(**ideal), 1, 60)
    true = _rollout(multiagent.parallel_env(**ideal, observe="true"), 1, 60)
    assert len(sensed) == len(true) == 61
    for x, y in zip(sensed, true):
        assert x.keys() == y.keys()
        for a in x:
            # The leader speed is the AV's own plus the true dv: equal to rounding.
            np.testing.assert_allclose(x[a], y[a], rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("make", [open_road, lane_drop], ids=["open-road", "lane-drop"])
def test_sensors_come_and_go_with_the_agents(make):
    # Noisy sensors on roads whose AVs arrive and leave: the same arrays from the same seed,
    # the same agents as the true observation's, and a new agent's sensor starts afresh.
    base = OPEN if make is open_road else LANE_DROP
    noisy = {"overrides": {**base["overrides"], "av.sensing.gap_noise_m": 0.3}}
    sensed = _rollout(make(**noisy), 5, 2000, v_cmd=14.0)
    assert _same(sensed, _rollout(make(**noisy), 5, 2000, v_cmd=14.0))
    true = _rollout(make(**noisy, observe="true"), 5, 2000, v_cmd=14.0)
    assert [x.keys() for x in sensed] == [x.keys() for x in true]
    # Without noise (the engine's own AV sensors then drive a little differently).
    quiet = _rollout(make(), 5, 2000, v_cmd=14.0)
    quiet_true = _rollout(make(observe="true"), 5, 2000, v_cmd=14.0)
    assert [x.keys() for x in quiet] == [x.keys() for x in quiet_true]
    space = make().observation_space("av_1")
    for x, y in zip(sensed, true):
        for a in x:
            assert np.all(np.isfinite(x[a])) and space.contains(x[a]), (a, x[a])
            assert x[a][0] == y[a][0]
    seen, fresh = set(quiet[0]), 0
    for k, (q, y) in enumerate(zip(quiet, quiet_true)):
        for a in q:
            assert space.contains(q[a]), (a, q[a])
            if k and a not in seen and y[a][1] < 200.0:
                # Entered in this step: the sensor's one sample, so (without noise) the
                # true gap and no dv (the leader at the AV's speed).
                assert q[a][1] == y[a][1] and q[a][2] == q[a][0]
                fresh += 1
        seen |= set(q)
    assert fresh >= 5
    assert len(seen) > len(quiet[0]) + 5
