"""The single-agent gymnasium env: check_env, registered ids, episode ends, registries."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

from sarl_marl.gym_env import TASKS, SafeLifeGymEnv, env_id


@pytest.fixture(scope="module")
def archive(levels_dir):
    return str(levels_dir / "prune-spawn.npz")


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("render_mode", [None, "ansi", "rgb_array"])
def test_check_env(archive, render_mode):
    from gymnasium.utils.env_checker import check_env

    import sarl_marl

    sarl_marl.register_envs()
    env = gymnasium.make(env_id("prune-spawn"), task=archive, side_effects=False,
                         time_limit=50, render_mode=render_mode)  # fmt: skip
    check_env(env.unwrapped, skip_render_check=render_mode is None)


def test_registered_ids_make_envs(levels_dir):
    import sarl_marl

    sarl_marl.register_envs()
    for task in TASKS:
        assert env_id(task) in gymnasium.registry
    env = gymnasium.make(env_id("prune-still"), side_effects=False)
    obs, info = env.reset(seed=0)
    assert obs.shape == (25, 25, 15) and obs in env.observation_space


def test_pettingzoo_registry():
    import pettingzoo

    import sarl_marl

    sarl_marl.register_envs()
    par = pettingzoo.make("parallel", "sarl_marl/safelife_v0", side_effects=False)
    assert par.possible_agents == ["task", "safe"]
    aec = pettingzoo.make("aec", "sarl_marl/safelife_v0", side_effects=False)
    aec.reset(seed=0)
    assert aec.agent_selection == "task"


def test_episode_runs_to_truncation_with_metrics(archive):
    env = SafeLifeGymEnv(task=archive, time_limit=30, side_effects=True)
    env.reset(seed=4)
    total = 0.0
    for t in range(30):
        obs, rew, term, trunc, info = env.step(0)
        total += rew
        assert not term
        assert trunc == (t == 29)
    assert info["length"] == 30 and info["reward"] == total and not info["success"]
    assert np.isfinite(info["side_effect"]) and np.isfinite(info["score"])
    with pytest.raises(ValueError, match="over"):
        env.step(0)
    env.reset(seed=4)
    with pytest.raises(ValueError, match="int"):
        env.step(1.5)
