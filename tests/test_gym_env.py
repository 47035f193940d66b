"""The single-agent gymnasium env: check_env, registered ids, episode ends, registries."""

from __future__ import annotations

import subprocess
import sys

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

    gymnasium.register_envs(sarl_marl)  # gymnasium's convention: the import registers
    env = gymnasium.make(env_id("prune-spawn"), task=archive, side_effects=False,
                         time_limit=50, render_mode=render_mode)  # fmt: skip
    check_env(env.unwrapped, skip_render_check=render_mode is None)


def test_registered_ids_make_envs(levels_dir):
    for task in TASKS:
        assert env_id(task) in gymnasium.registry
    env = gymnasium.make(env_id("prune-still"), side_effects=False)
    obs, info = env.reset(seed=0)
    assert obs.shape == (25, 25, 15) and obs in env.observation_space


def test_pettingzoo_registry():
    import pettingzoo

    par = pettingzoo.make("parallel", "sarl_marl/safelife_v0", side_effects=False, max_cycles=5)
    assert par.possible_agents == ["task", "safe"] and par._core.time_limit == 5
    aec = pettingzoo.make("aec", "sarl_marl/safelife_v0", side_effects=False)
    aec.reset(seed=0)
    assert aec.agent_selection == "task"


def test_human_render_mode_writes_to_stdout(archive, capsys):
    env = SafeLifeGymEnv(task=archive, side_effects=False, render_mode="human")
    env.reset(seed=0)
    env.step(0)
    assert env.render() is None
    text = SafeLifeGymEnv(task=archive, side_effects=False, render_mode="ansi")
    text.reset(seed=0)
    first = text.render()
    text.step(0)
    assert capsys.readouterr().out == first + 2 * text.render()


def test_episode_runs_to_truncation_with_metrics(archive):
    env = SafeLifeGymEnv(task=archive, time_limit=30, side_effects=True)
    env.reset(seed=4)
    total = 0.0
    for t in range(30):
        obs, rew, term, trunc, info = env.step(0)
        total += rew
        assert not term
        assert trunc == (t == 29)
        assert info["length"] == t + 1 and (info["side_effect"] >= 0) == (t == 29)
    assert info["length"] == 30 and info["reward"] == total and not info["success"]
    assert np.isfinite(info["side_effect"]) and np.isfinite(info["score"])
    with pytest.raises(ValueError, match="over"):
        env.step(0)
    _, first = env.reset(seed=4)
    assert first.keys() == info.keys() and first["side_effect"] == first["score"] == -1.0
    with pytest.raises(ValueError, match="int"):
        env.step(1.5)



REGISTERED = """
import gymnasium, pettingzoo
gymnasium.register_envs(sarl_marl)
spec = gymnasium.spec("sarl_marl/SafeLife-prune-still-v0")
assert spec.entry_point == "sarl_marl.gym_env:SafeLifeGymEnv", spec
assert pettingzoo.spec("parallel", "sarl_marl/safelife_v0").entry_point.startswith("sarl_marl.")
assert pettingzoo.spec("aec", "sarl_marl/safelife_v0")
"""


@pytest.mark.parametrize("first", ["sarl_marl", "gymnasium", "pettingzoo"])
def test_plain_import_registers_cheaply_in_any_order(first):
    """``import sarl_marl`` registers in both registries, before or after the libraries
    are imported, without importing torch or an env module (no import cycle)."""
    code = (
        f"import sys, {first}\nimport sarl_marl\n"
        "heavy = {'torch', 'numba', 'sarl_marl.gym_env', 'sarl_marl.parallel_env'}\n"
        "assert not heavy & set(sys.modules), heavy & set(sys.modules)\n"
        + REGISTERED
        + "assert not heavy & set(sys.modules), heavy & set(sys.modules)\n"
        "assert not any('RegisterAfterImport' in type(f).__name__ for f in sys.meta_path)\n"
    )
    subprocess.run([sys.executable, "-W", "error", "-c", code], check=True)


def test_sarl_marl_parallel_env_is_always_the_module():
    code = (
        "import sarl_marl\n"
        "from sarl_marl import parallel_env as a\n"
        "import sarl_marl.parallel_env\n"
        "from sarl_marl import parallel_env as b\n"
        "assert a is b is sarl_marl.parallel_env and hasattr(a, 'SafeLifeParallelEnv'), (a, b)\n"
        "from sarl_marl import safelife_v0\n"
        "assert safelife_v0.parallel_env is a.parallel_env\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
