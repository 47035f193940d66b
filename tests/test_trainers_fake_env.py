"""A tiny vector env following the SafeLifeVectorEnv contract (docs/design.md).

Test double for the trainer unit tests only: the smoke/integration tests use the real
env. Each env holds one "level" (a start position on a line of 8 cells); every agent
plays its own copy. Actions 1-5 / 6-8 move right / left; reaching cell 7 exits (+1 task
reward); the episode is cut at ``time_limit``. The safe channel pays -0.1 per move.
Noise cells in the observation come from each env's own generator, so seeds matter.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from sarl_marl.trainers.envs import EnvRequest

LINE = 8


class FakeVectorEnv:
    def __init__(self, req: EnvRequest, time_limit: int = 9, obs_hw: int = 25):
        self.req = req
        self.agents = tuple(req.agents)
        self.num_envs = req.num_envs
        self.num_agents = len(self.agents)
        self.time_limit = time_limit
        self.single_observation_space = spaces.Box(0, 1, (obs_hw, obs_hw, 15), np.uint8)
        self.single_action_space = spaces.Discrete(9)
        self.options = {"impact_penalty": req.impact_penalty}
        self.fixed = None if isinstance(req.levels, str) else list(req.levels)
        n, a = self.num_envs, self.num_agents
        self.pos = np.zeros((n, a), np.int64)
        self.active = np.zeros((n, a), bool)
        self.t = np.zeros(n, np.int64)
        self.ret = np.zeros((n, a))
        self.moves = np.zeros((n, a))
        self.episode_index = np.zeros(n, np.int64)
        self.rngs = [np.random.default_rng(0) for _ in range(n)]

    def set_shaping(self, **values):
        self.options.update(values)

    def _reset_env(self, n: int) -> None:
        if self.fixed is not None:
            start = int(self.fixed[n]) % 5
        else:
            start = int(self.rngs[n].integers(0, 5))
        self.pos[n] = start
        self.active[n] = True
        self.t[n] = 0
        self.ret[n] = 0.0
        self.moves[n] = 0.0

    def _observe(self) -> np.ndarray:
        n, a = self.num_envs, self.num_agents
        hw = self.single_observation_space.shape[0]
        obs = np.zeros((n, a, hw, hw, 15), np.uint8)
        for i in range(n):
            noise = self.rngs[i].random((hw, hw)) < 0.05
            for j in range(a):
                obs[i, j, self.pos[i, j], 0, 1] = 1
                obs[i, j, :, :, 0] = noise
                obs[i, j, 0, : self.t[i] % hw, 2] = 1
        return obs

    def reset(self, seed=None, options=None):
        if seed is not None:
            children = np.random.SeedSequence(seed).spawn(self.num_envs)
            self.rngs = [np.random.default_rng(c) for c in children]
        for n in range(self.num_envs):
            self._reset_env(n)
        return self._observe(), {}

    def step(self, actions):
        actions = np.asarray(actions)
        if actions.shape != (self.num_envs, self.num_agents):
            raise ValueError(f"actions shape {actions.shape}")
        active = self.active.copy()
        move = np.where((actions >= 1) & (actions <= 5), 1, np.where(actions >= 6, -1, 0)) * active
        self.pos = np.clip(self.pos + move, 0, LINE - 1)
        exited = active & (self.pos == LINE - 1)
        rewards = np.zeros((self.num_envs, self.num_agents), np.float32)
        for j, name in enumerate(self.agents):
            if name == "task":
                penalty = self.options.get("impact_penalty", 0.0) * 0.1 * (move[:, j] != 0)
                rewards[:, j] = exited[:, j] - penalty
            else:
                rewards[:, j] = -0.1 * (move[:, j] != 0)
        rewards *= active
        self.ret += np.where(active, exited, 0.0)
        self.moves += move != 0
        self.t += 1
        self.active &= ~exited
        times_up = self.t >= self.time_limit
        cut = active & ~exited & times_up[:, None]
        env_done = times_up | ~self.active.any(1)
        final_obs = self._observe()
        episodes = []
        for n in np.flatnonzero(env_done):
            for j, name in enumerate(self.agents):
                episodes.append(
                    {
                        "env": int(n),
                        "agent": name,
                        "length": int(self.t[n]),
                        "reward": float(self.ret[n, j]),
                        "success": bool(self.ret[n, j] > 0),
                        "performance_ratio": float(self.ret[n, j]),
                        "side_effect": float(self.moves[n, j] / 10),
                        "score": 0.0,
                    }
                )
            self.episode_index[n] += 1
            self._reset_env(n)
        terminated = env_done[:, None] & ~self.active & ~cut
        truncated = env_done[:, None] & ~terminated
        infos = {
            "active": active,
            "agent_done": exited,
            "agent_truncated": cut,
            "env_done": env_done,
            "final_obs": final_obs,
            "episodes": episodes,
        }
        return (
            self._observe() if env_done.any() else final_obs,
            rewards,
            terminated,
            truncated,
            infos,
        )

    def state_dict(self):
        return {
            "pos": self.pos.copy(),
            "active": self.active.copy(),
            "t": self.t.copy(),
            "ret": self.ret.copy(),
            "moves": self.moves.copy(),
            "episode_index": self.episode_index.copy(),
            "options": dict(self.options),
            "rngs": [r.bit_generator.state for r in self.rngs],
        }

    def load_state_dict(self, state):
        for key in ("pos", "active", "t", "ret", "moves", "episode_index"):
            setattr(self, key, np.array(state[key]))
        self.options = dict(state["options"])
        self.rngs = []
        for s in state["rngs"]:
            bg = np.random.PCG64()
            bg.state = s
            self.rngs.append(np.random.Generator(bg))


def fake_factory(req: EnvRequest) -> FakeVectorEnv:
    return FakeVectorEnv(req)


def test_fake_env_follows_contract():
    env = FakeVectorEnv(EnvRequest(num_envs=3, agents=("task", "safe"), seed=1, levels="x"))
    obs, _ = env.reset(seed=1)
    assert obs.shape == (3, 2, 25, 25, 15) and obs.dtype == np.uint8
    seen_done = False
    for _ in range(30):
        obs, rew, term, trunc, info = env.step(np.ones((3, 2), np.int64))
        assert rew.shape == (3, 2)
        assert not np.any(info["agent_done"] & ~info["active"])
        assert not np.any(info["agent_truncated"] & ~info["active"])
        seen_done |= bool(info["env_done"].any())
    assert seen_done
