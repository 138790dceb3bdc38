"""Parameter sharing: one PPO policy (stable-baselines3) drives every AV of a ring.

Each AV of ``stopgo.multiagent``'s ParallelEnv is one slot of a stable-baselines3
``VecEnv`` (:class:`SharedPolicyVecEnv`, no SuperSuit needed), so one policy learns from
every agent's experience and acts for all of them. The ring (ring-large's setup resized to
220 vehicles, 10 AVs) keeps its agents for the whole episode; when the episode ends every
slot is done and the environment resets, as SB3's vector environments do.

    pip install ".[rl]" pettingzoo
    python examples/multiagent/shared_ppo.py --timesteps 20480

Prints the training log, then the mean speed of all vehicles over one episode under the
learned policy against the AVs holding their speed (acceleration 0).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv, VecMonitor
from stopgo import multiagent


class SharedPolicyVecEnv(VecEnv):
    """A ParallelEnv whose agents stay for the whole episode (a ring) as a VecEnv of one
    slot per agent (``possible_agents`` order), for a policy shared by all of them."""

    def __init__(self, par_env, seed: int = 0):
        self.par_env = par_env
        self.slots = list(par_env.possible_agents)
        a0 = self.slots[0]
        super().__init__(len(self.slots), par_env.observation_space(a0), par_env.action_space(a0))
        self._seed = seed
        self._actions = None

    def _stack(self, obs):
        return np.stack([obs[a] for a in self.slots]).astype(np.float32)

    def reset(self):
        obs, _ = self.par_env.reset(seed=self._seed)
        self._seed += 1
        if self.par_env.agents != self.slots:
            raise ValueError("SharedPolicyVecEnv needs the same agents in every episode")
        return self._stack(obs)

    def step_async(self, actions):
        self._actions = actions

    def step_wait(self):
        acts = dict(zip(self.slots, np.asarray(self._actions, dtype=np.float64).reshape(-1, 1)))
        obs, rew, term, trunc, _ = self.par_env.step(acts)
        o = self._stack(obs)
        r = np.array([rew[a] for a in self.slots], dtype=np.float32)
        done = np.array([term[a] or trunc[a] for a in self.slots])
        infos = [{} for _ in self.slots]
        if done.all():
            for k, a in enumerate(self.slots):
                infos[k]["terminal_observation"] = o[k]
                infos[k]["TimeLimit.truncated"] = bool(trunc[a] and not term[a])
            o = self.reset()
        return o, r, done, infos

    def close(self):
        self.par_env.close()

    def get_attr(self, attr_name, indices=None):
        return [getattr(self.par_env, attr_name)] * len(self._indices(indices))

    def set_attr(self, attr_name, value, indices=None):
        setattr(self.par_env, attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return [getattr(self.par_env, method_name)(*args, **kwargs)] * len(self._indices(indices))

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * len(self._indices(indices))

    def _indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices


def episode_mean_speed(par_env, act, seed: int) -> float:
    obs, _ = par_env.reset(seed=seed)
    speeds = []
    while par_env.agents:
        obs, *_ = par_env.step({a: act(obs[a]) for a in par_env.agents})
        speeds.append(par_env.speeds_mps().mean())
    return float(np.mean(speeds))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--timesteps", type=int, default=20_480, help="agent-steps of training")
    p.add_argument("--horizon-s", type=float, default=60.0)
    p.add_argument("--torch-threads", type=int, default=1)
    args = p.parse_args()
    torch.set_num_threads(args.torch_threads)
    # Accelerations in [-1, 1] m/s^2: an untrained policy (mean 0) about holds its speed.
    options = dict(
        action_mode="accel", a_max_mps2=1.0, normalize=True, horizon_s=args.horizon_s, warmup_s=75.0
    )
    venv = VecMonitor(SharedPolicyVecEnv(multiagent.parallel_env(**options)))
    model = PPO("MlpPolicy", venv, n_steps=128, batch_size=256, verbose=1, seed=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    print(f"trained {args.timesteps} agent-steps in {time.perf_counter() - t0:.1f} s")

    env = multiagent.parallel_env(**options)
    learned = episode_mean_speed(
        env, lambda o: model.predict(o.astype(np.float32), deterministic=True)[0], seed=100
    )
    hold = episode_mean_speed(env, lambda o: np.array([0.0]), seed=100)
    print(
        f"mean speed of all vehicles: learned policy {learned:.2f} m/s, AVs at 0 m/s^2 {hold:.2f} m/s"
    )


if __name__ == "__main__":
    main()
