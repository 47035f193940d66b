"""The shared-board envs: PettingZoo's API tests, the agent lifecycle on one board,
names, side effects per episode, the vector env equal to N ParallelEnvs, checkpoints,
rendering, registration and bad input. (Against the reference: test_shared_env_reference.)
"""

from __future__ import annotations

import functools
import types
import warnings

import numpy as np
import pytest

from sarl_marl import safelife_shared_v0
from sarl_marl.parallel_env import SafeLifeParallelEnv, parallel_env
from sarl_marl.safelife import cells as c
from sarl_marl.safelife.level import Level
from sarl_marl.safelife.observe import TRAINING_CHANNELS
from sarl_marl.shared_env import SafeLifeSharedParallelEnv, SafeLifeSharedVectorEnv

pytestmark = pytest.mark.filterwarnings("error")
INFO_KEYS = {"length", "reward", "return", "success", "reward_possible", "reward_needed",
             "performance_ratio", "side_effect", "score"}  # fmt: skip
AGENT_PLANE = TRAINING_CHANNELS.index(1)


def two_agent_corridor(width=8, green=False) -> Level:
    """Agent 0 at (2, 1) one step left of the exit (2, 2); agent 1 at (2, width - 2).
    With ``green``: a still block of green life right above agent 1 (a side effect to
    score when agent 1 toggles it)."""
    board = np.zeros((5, width), np.uint16)
    board[2, 1] = board[2, width - 2] = c.PLAYER_AGENT
    board[2, 2] = c.LEVEL_EXIT
    if green:
        board[0:2, width - 3 : width - 1] = c.with_color(c.LIFE, "green")
    return Level(board, np.zeros_like(board), [(2, 1), (2, width - 2)], min_performance=-1,
                 name="corridor")  # fmt: skip


def ignore_naming_advice():
    warnings.filterwarnings("ignore", message="We recommend agents to be named")


# --- PettingZoo's tests ---------------------------------------------------------------
def test_parallel_api_on_asym1():
    from pettingzoo.test import parallel_api_test

    env = parallel_env(shared_board=True, task="multi-agent/asym1", seed=0, max_cycles=40)
    assert env.possible_agents == ["cyan", "magenta"]
    parallel_api_test(env, num_cycles=100)


def test_parallel_api_and_state_tests_with_agents_ending_apart():
    from pettingzoo.test import parallel_api_test, state_test

    kw = dict(task=[two_agent_corridor()], seed=0, time_limit=15)
    parallel_api_test(safelife_shared_v0.parallel_env(**kw), num_cycles=300)
    ignore_naming_advice()
    state_test(safelife_shared_v0.env(**kw), safelife_shared_v0.parallel_env(**kw), num_cycles=60)


@pytest.mark.parametrize("side_effects", [False, True])
def test_pettingzoo_aec_seed_max_cycles_and_render_tests(side_effects):
    from pettingzoo.test import (
        api_test,
        max_cycles_test,
        parallel_seed_test,
        render_test,
        seed_test,
    )

    ignore_naming_advice()
    kw = dict(task="multi-agent/build-coop", seed=0, side_effects=side_effects, time_limit=25)
    api_test(safelife_shared_v0.env(**kw), num_cycles=60)
    parallel_seed_test(lambda: safelife_shared_v0.parallel_env(**kw), num_cycles=30)
    seed_test(lambda: safelife_shared_v0.env(**kw), num_cycles=30)
    if side_effects:
        return
    kw.pop("time_limit")
    mod = types.SimpleNamespace(parallel_env=functools.partial(safelife_shared_v0.parallel_env, **kw),
                                env=functools.partial(safelife_shared_v0.env, **kw))  # fmt: skip
    max_cycles_test(mod)
    render_test(functools.partial(safelife_shared_v0.env, **kw, time_limit=15))


def test_registered_in_pettingzoo():
    import pettingzoo

    import sarl_marl  # noqa: F401

    par = pettingzoo.make("parallel", "sarl_marl/safelife_shared_v0", max_cycles=5,
                          side_effects=False)  # fmt: skip
    assert isinstance(par, SafeLifeSharedParallelEnv) and par.possible_agents == ["cyan", "magenta"]
    aec = pettingzoo.make("aec", "sarl_marl/safelife_shared_v0", task="multi-agent/asym2")
    assert aec.possible_agents == ["cyan", "white"]
    assert par.metadata["name"] == "safelife_shared_v0"


# --- rules on one board ----------------------------------------------------------------
def test_lifecycle_exit_first_then_time_limit_and_the_episodes_side_effect():
    """Agent 0 exits at step 1 and leaves; agent 1 plays on and is truncated at the
    limit; the side effect is scored once, from the whole board, at the last end."""
    env = SafeLifeSharedParallelEnv([two_agent_corridor(green=True)], seed=0, time_limit=6)
    obs, infos = env.reset(seed=0)
    assert env.agents == ["agent0", "agent1"] and set(obs) == set(infos) == set(env.agents)
    assert all(set(i) == INFO_KEYS for i in infos.values())
    for o in obs.values():  # each view is centred on its own agent
        assert o[12, 12, AGENT_PLANE] == 1 and o.shape == (25, 25, 15)
    assert not np.array_equal(obs["agent0"], obs["agent1"])
    obs, rew, term, trunc, infos = env.step({"agent0": 2, "agent1": 5})  # exit; toggle green
    assert rew == {"agent0": 1.0, "agent1": 0.0}
    assert term == {"agent0": True, "agent1": False} and not any(trunc.values())
    assert infos["agent0"]["success"] and infos["agent0"]["length"] == 1
    assert infos["agent0"]["side_effect"] == -1.0 and infos["agent0"]["score"] == -1.0
    assert env.agents == ["agent1"] and env.episode_side_effect == -1.0
    assert env.state()[2, 1] == 0 and env.state()[2, 2] & c.EXIT  # agent 0 is gone
    for t in range(2, 7):
        obs, rew, term, trunc, infos = env.step({"agent1": 0, "agent0": 3})  # agent0 ignored
        assert set(obs) == {"agent1"}
        assert trunc["agent1"] == (t == 6) and not term["agent1"]
    assert env.agents == [] and infos["agent1"]["length"] == 6
    assert infos["agent1"]["side_effect"] == env.episode_side_effect > 0
    with pytest.raises(ValueError, match="episode is over"):
        env.step({})


def test_an_agent_destroyed_by_another_is_terminated_without_success():
    env = SafeLifeSharedParallelEnv([two_agent_corridor(width=5)], seed=0, time_limit=9,
                                    side_effects=False)  # fmt: skip
    env.reset(seed=0)
    for act in (1, 4, 4):  # agent 1 walks from (2, 3) round the exit to (1, 1), above agent 0
        _, _, term, _, _ = env.step({"agent0": 0, "agent1": act})
        assert not any(term.values())
    _, rew, term, trunc, infos = env.step({"agent0": 0, "agent1": 7})  # toggle down
    assert term == {"agent0": True, "agent1": False} and not infos["agent0"]["success"]
    assert env.agents == ["agent1"] and tuple(env.game_state.agent_locs[0, 1]) == (1, 1)
    # a frozen block remains, without the exit bit the agent carried (min_performance -1)
    assert env.state()[2, 1] == c.FROZEN | c.PRESERVING | c.INHIBITING


def test_names_from_the_level_made_unique_or_given():
    coop = SafeLifeSharedParallelEnv("multi-agent/build-coop", seed=0, side_effects=False)
    assert coop.possible_agents == ["default_0", "default_1"]
    mine = SafeLifeSharedParallelEnv("multi-agent/asym1", ["c", "m"], seed=0)
    assert mine.possible_agents == ["c", "m"]
    with pytest.raises(ValueError, match="2 distinct names"):
        SafeLifeSharedParallelEnv("multi-agent/asym1", ["c", "c"], seed=0)
    with pytest.raises(ValueError, match="2 distinct names"):
        SafeLifeSharedParallelEnv("multi-agent/asym1", ["c"], seed=0)


def test_levels_must_agree_on_agents():
    one = two_agent_corridor()
    solo = Level(one.board.copy(), one.goals, one.agent_locs[:1], min_performance=-1)
    solo.board[2, 6] = 0
    with pytest.raises(ValueError, match="one number of agents"):
        SafeLifeSharedParallelEnv([one, solo], seed=0)
    renamed = Level(one.board, one.goals, one.agent_locs, ("left", "right"), min_performance=-1)
    env = SafeLifeSharedParallelEnv([one, renamed], seed=0, time_limit=1)
    env.step({"agent0": 0, "agent1": 0})
    with pytest.raises(ValueError, match="names its agents"):
        env.reset()  # the next level names its agents otherwise
    env = SafeLifeSharedParallelEnv([one, renamed], ["p", "q"], seed=0, time_limit=1)
    env.step({"p": 0, "q": 0})
    env.reset()  # given names: only the count matters
    empty = Level(np.zeros((5, 5), np.uint16), np.zeros((5, 5), np.uint16), np.zeros((0, 2)))
    with pytest.raises(ValueError, match="no in-game agent"):
        SafeLifeSharedParallelEnv([empty], seed=0)


def test_per_copy_envs_point_multiagent_levels_to_the_shared_board():
    with pytest.raises(ValueError, match="shared_board=True"):
        SafeLifeParallelEnv([two_agent_corridor()], seed=0)
    with pytest.raises(ValueError, match="shared_board must be True or False"):
        parallel_env(shared_board="yes")
    assert isinstance(parallel_env(shared_board=True), SafeLifeSharedParallelEnv)


def test_determinism_across_resets():
    def run():
        env = SafeLifeSharedParallelEnv("multi-agent/asym2", seed=3, time_limit=40)
        rng = np.random.default_rng(0)
        out = [env.reset(seed=3)]
        for _ in range(130):
            out.append(env.step({a: int(rng.integers(9)) for a in env.agents}))
            if not env.agents:
                out.append(env.reset())
        return out

    a, b = run(), run()
    assert len(a) == len(b) > 130
    for x, y in zip(a, b, strict=True):
        for dx, dy in zip(x, y, strict=True):
            assert dx.keys() == dy.keys()
            for k in dx:
                v, w = dx[k], dy[k]
                assert np.array_equal(v, w) if isinstance(v, np.ndarray) else v == w


def test_state_dict_restores_mid_episode_with_an_agent_gone():
    env = SafeLifeSharedParallelEnv([two_agent_corridor(green=True)], seed=0, time_limit=9)
    env.reset(seed=0)
    env.step({"agent0": 2, "agent1": 4})
    saved = env.state_dict()
    later = [env.step({"agent1": a}) for a in (4, 5, 0)]
    other = SafeLifeSharedParallelEnv([two_agent_corridor(green=True)], seed=0, time_limit=9)
    other.load_state_dict(saved)
    assert other.agents == ["agent1"]
    again = [other.step({"agent1": a}) for a in (4, 5, 0)]
    for x, y in zip(later, again, strict=True):
        np.testing.assert_array_equal(x[0]["agent1"], y[0]["agent1"])
        assert x[1:] == y[1:]
    with pytest.raises(ValueError, match="malformed"):
        other.load_state_dict({"np_random": saved["np_random"]})


def test_render_modes_show_the_one_board_and_every_agent():
    env = SafeLifeSharedParallelEnv([two_agent_corridor()], seed=0, render_mode="ansi")
    env.reset(seed=0)
    env.step({"agent0": 2, "agent1": 0})
    text = env.render()
    assert text.startswith("agent0: exited after 1 steps") and "\nagent1: step 1" in text
    rgb = SafeLifeSharedParallelEnv([two_agent_corridor()], seed=0, render_mode="rgb_array")
    rgb.reset(seed=0)
    frame = rgb.render()
    assert frame.dtype == np.uint8 and frame.shape[2] == 3 and frame.shape[:2] == (5 * 14, 8 * 14)


# --- the vector env ------------------------------------------------------------------------
@pytest.mark.parametrize("task", ["corridor", "multi-agent/asym1"])
def test_vector_equals_n_parallel_envs(task):
    """Step for step, autoresets included (the corridor ends often, agents apart)."""
    n, seed, steps = 3, 11, 120
    levels, limit = ([two_agent_corridor(green=True)], 9) if task == "corridor" else (task, 30)
    vec = SafeLifeSharedVectorEnv(n, levels, seed=seed, time_limit=limit)
    pars = [SafeLifeSharedParallelEnv(levels, seed=seed + i, deal=(i, n), time_limit=limit)
            for i in range(n)]  # fmt: skip
    names = vec.agents
    vobs, _ = vec.reset(seed=seed)
    for i, p in enumerate(pars):
        pobs, _ = p.reset(seed=seed + i)
        for k, a in enumerate(names):
            np.testing.assert_array_equal(vobs[i, k], pobs[a])
    rng = np.random.default_rng(2)
    resets = apart = 0
    for _ in range(steps):
        acts = rng.integers(0, 9, (n, len(names)))
        vobs, vrew, vterm, vtrunc, vinfo = vec.step(acts)
        for i, p in enumerate(pars):
            live = list(p.agents)
            obs, rew, term, trunc, info = p.step(
                {a: int(acts[i, k]) for k, a in enumerate(names) if a in live}
            )
            last = vinfo["final_obs"][i] if vinfo["env_done"][i] else vobs[i]
            mine = {e["agent"]: e for e in vinfo["episodes"] if e["env"] == i}
            for k, a in enumerate(names):
                assert vinfo["active"][i, k] == (a in live)
                if a not in live:
                    assert vrew[i, k] == 0 and not vterm[i, k] and not vtrunc[i, k]
                    continue
                np.testing.assert_array_equal(last[k], obs[a])
                assert vrew[i, k] == np.float32(rew[a])
                assert (vterm[i, k], vtrunc[i, k]) == (term[a], trunc[a])
                if term[a] or trunc[a]:
                    assert {
                        k2: v for k2, v in mine[a].items() if k2 not in ("env", "agent")
                    } == info[a]
                    apart += bool(p.agents)
            assert vinfo["env_done"][i] == (not p.agents)
            if not p.agents:
                resets += 1
                obs, _ = p.reset()
                for k, a in enumerate(names):
                    np.testing.assert_array_equal(vobs[i, k], obs[a])
        np.testing.assert_array_equal(vec.state(), np.stack([p.state() for p in pars]))
    assert resets >= 6
    if task == "corridor":
        assert apart >= 3


def test_vector_env_refuses_shaping_and_bad_actions():
    vec = SafeLifeSharedVectorEnv(2, [two_agent_corridor()], seed=0, side_effects=False)
    vec.reset()
    with pytest.raises(ValueError, match="no training shaping"):
        vec.set_shaping(impact_penalty=0.1)
    with pytest.raises(ValueError, match=r"shape \(N, A\) = \(2, 2\)"):
        vec.step(np.zeros((2, 1), np.int64))
    with pytest.raises(ValueError, match="0..8"):
        vec.step(np.full((2, 2), 9))
    assert vec.observation_space.shape == (2, 2, 25, 25, 15)
