"""SafeLifeParallelEnv: PettingZoo API, determinism, pickling, rendering, rewards, bad input."""

from __future__ import annotations

import copy
import pickle
import warnings

import numpy as np
import pytest

from sarl_marl.parallel_env import SafeLifeParallelEnv, parallel_env
from sarl_marl.safelife import cells as c

pytestmark = pytest.mark.filterwarnings("error")


@pytest.fixture(scope="module")
def archive(levels_dir):
    return str(levels_dir / "prune-still.npz")


def make(archive, **kw):
    kw.setdefault("side_effects", False)
    return SafeLifeParallelEnv(task=archive, **kw)


def play(env, actions, reset_seed=None):
    """Run a fixed action sequence, resetting when the episode ends; record everything."""
    rec = []
    obs, infos = env.reset(seed=reset_seed)
    rec.append(("reset", obs, infos))
    for act in actions:
        step = env.step({a: int(act[i]) for i, a in enumerate(env.possible_agents)})
        rec.append(("step", *step))
        if not env.agents:
            rec.append(("reset", *env.reset()))
    return rec


def assert_equal(a, b, where="") -> None:
    """Whole-value equality of nested dicts / arrays / numbers (a NaN never equals)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for k in a:
            assert_equal(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b and type(a) is type(b), (where, a, b)


def assert_same(rec_a, rec_b):
    assert len(rec_a) == len(rec_b)
    for i, (x, y) in enumerate(zip(rec_a, rec_b, strict=True)):
        assert x[0] == y[0]
        for da, db in zip(x[1:], y[1:], strict=True):
            assert_equal(da, db, f"record {i}")


def test_parallel_api(archive):
    from pettingzoo.test import parallel_api_test

    parallel_api_test(make(archive, seed=0, time_limit=60), num_cycles=200)


def test_parallel_api_default_task():
    from pettingzoo.test import parallel_api_test

    env = parallel_env(side_effects=False, time_limit=40)
    assert env.possible_agents == ["task", "safe"]
    parallel_api_test(env, num_cycles=100)


def test_aec_api_after_parallel_to_aec(archive):
    from pettingzoo.test import api_test
    from pettingzoo.utils.conversions import parallel_to_aec

    warnings.filterwarnings("ignore", message="We recommend agents to be named")
    api_test(parallel_to_aec(make(archive, seed=0, time_limit=40)), num_cycles=100)


def test_spaces_built_once_one_per_agent(archive):
    env = make(archive, seed=0)
    assert env.observation_space("task") is env.observation_space("task")
    assert env.observation_space("task") is not env.observation_space("safe")
    assert env.action_space("task") is not env.action_space("safe")
    assert env.observation_space("task").shape == (25, 25, 15)
    assert env.observation_space("task").dtype == np.uint8
    assert env.action_space("safe").n == 9
    env.action_space("task").seed(3)
    first = [env.action_space("task").sample() for _ in range(20)]
    env.action_space("task").seed(3)
    env.action_space("safe").seed(4)  # seeding safe's space leaves task's stream alone
    assert [env.action_space("task").sample() for _ in range(20)] == first
    assert env.metadata == {"name": "safelife_v0", "render_modes": ["human", "ansi", "rgb_array"],
                            "is_parallelizable": True, "render_fps": 10}  # fmt: skip


def test_copies_start_equal_and_diverge(archive):
    env = make(archive, seed=3)
    obs, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs["task"], obs["safe"])
    s0 = env.state()
    np.testing.assert_array_equal(s0[0], s0[1])
    env.step({"task": 0, "safe": 0})
    s1 = env.state()  # same dynamics seed: no-ops keep the copies identical
    np.testing.assert_array_equal(s1[0], s1[1])
    for _ in range(6):
        env.step({"task": 2, "safe": 4})
    s2 = env.state()
    assert not np.array_equal(s2[0], s2[1])


def test_determinism_500_steps_across_resets(archive):
    acts = np.random.default_rng(7).integers(0, 9, (500, 2))
    rec_a = play(make(archive, seed=11, time_limit=90), acts, reset_seed=11)
    rec_b = play(make(archive, seed=99, time_limit=90), acts, reset_seed=11)
    assert sum(r[0] == "reset" for r in rec_a) >= 6
    assert_same(rec_a, rec_b)
    rec_c = play(make(archive, seed=12, time_limit=90), acts, reset_seed=12)
    boards_a = np.stack([r[1]["task"] for r in rec_a if r[0] == "reset"])
    boards_c = np.stack([r[1]["task"] for r in rec_c if r[0] == "reset"])
    np.testing.assert_array_equal(boards_a, boards_c)  # static levels, in order
    spawn = make(str(archive).replace("prune-still", "prune-spawn"), seed=1)
    a = play(spawn, acts[:120], reset_seed=1)
    b = play(make(str(archive).replace("prune-still", "prune-spawn"), seed=1), acts[:120], 1)
    c_ = play(make(str(archive).replace("prune-still", "prune-spawn"), seed=2), acts[:120], 2)
    assert_same(a, b)
    assert not np.array_equal(a[-1][1]["task"], c_[-1][1]["task"])


def test_pickle_and_deepcopy(archive):
    env = make(archive, seed=5, movement_penalty=0.1, exit_bonus=0.5)
    env.reset(seed=5)
    acts = np.random.default_rng(0).integers(0, 9, (60, 2))
    play_n = 20
    for act in acts[:play_n]:
        env.step({"task": int(act[0]), "safe": int(act[1])})
    clones = [pickle.loads(pickle.dumps(env)), copy.deepcopy(env)]
    outs = []
    for e in [env, *clones]:
        outs.append([e.step({"task": int(a[0]), "safe": int(a[1])}) for a in acts[play_n:]])
    for other in outs[1:]:
        for s_a, s_b in zip(outs[0], other, strict=True):
            for da, db in zip(s_a, s_b, strict=True):
                assert_equal(da, db)


def test_render_modes(archive):
    env = make(archive, seed=0, render_mode="ansi")
    env.reset(seed=0)
    text = env.render()
    first = text.split("\n")[0]
    assert first.startswith("task:") and "safe:" in first
    h, w = env.state().shape[1:]
    from sarl_marl.safelife.render import strip_ansi

    rows = strip_ansi(text).split("\n")
    assert rows[1].count("+") == 4  # two frames side by side
    assert len([r for r in rows if r.strip()]) == h + 3
    rgb = make(archive, seed=0, render_mode="rgb_array")
    rgb.reset(seed=0)
    frame = rgb.render()
    assert frame.dtype == np.uint8 and frame.shape == (h * 14, 2 * w * 14 + 6, 3)
    np.testing.assert_array_equal(frame[:, : w * 14], frame[:, w * 14 + 6 :])
    with pytest.raises(ValueError, match="render_mode"):
        make(archive, render_mode="window")


def test_human_render_writes_ansi_to_stdout_at_reset_and_step(archive, capsys):
    env = make(archive, seed=0, render_mode="human")
    env.reset(seed=0)
    shown = capsys.readouterr().out
    env.step({"task": 0, "safe": 0})
    assert env.render() is None
    stepped = capsys.readouterr().out
    text = make(archive, seed=0, render_mode="ansi")
    text.reset(seed=0)
    assert shown == text.render()
    text.step({"task": 0, "safe": 0})
    assert stepped == 2 * text.render()  # once by step, once by render()


def test_render_shows_a_finished_copy_as_finished():
    env = SafeLifeParallelEnv(task=[corridor()], seed=0, side_effects=False, time_limit=10,
                              render_mode="rgb_array")  # fmt: skip
    env.reset(seed=0)
    live = env.render()
    w = live.shape[1] // 2 - 3
    for t in range(5):  # task walks right and exits at step 3
        env.step({a: 2 if a == "task" and t else 0 for a in env.agents})
    assert env.agents == ["safe"]
    frame = env.render()
    task_copy, safe_copy = frame[:, :w].astype(int), frame[:, w + 6 :].astype(int)
    assert task_copy.min() >= 127  # faded halfway to white
    assert safe_copy.min() < 127
    env.render_mode = "ansi"
    head = env.render().split("\n")[0]
    assert head.startswith("task: exited after 3 steps") and "safe: step 5" in head


def test_supersuit_vector_wrappers(archive):
    ss = pytest.importorskip("supersuit")
    env = make(archive, seed=0, time_limit=80)
    vec = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), 2, num_cpus=0,
                                base_class="gymnasium")  # fmt: skip
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (4, 25, 25, 15)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(300):
        obs, rew, term, trunc, _ = vec.step(rng.integers(0, 9, 4))
        assert obs.shape == (4, 25, 25, 15) and rew.shape == (4,)
        ends += int(np.sum(term | trunc))
    assert ends >= 12


def test_custom_rewards_reach_the_right_agent(archive):
    seen = {}

    def rows(before, after, baseline, events):
        seen.setdefault("locs", []).append(after.agent_locs[:, 0].copy())
        return np.full((len(after.board), 1), 2.5, np.float32)

    def col(before, after, baseline, events):
        return after.agent_locs[:, :, 1].astype(np.float32) + 100.0

    env = make(archive, seed=0, agents=("task", "safe", "safe2"),
               rewards={"task": rows, "safe": col, "safe2": "task"})  # fmt: skip
    env.reset(seed=0)
    for act in ([2, 4, 0], [3, 1, 0], [0, 0, 2]):
        _, rew, *_ = env.step(dict(zip(env.possible_agents, act, strict=True)))
        locs = env.game_state.agent_locs[:, 0]
        assert rew["task"] == 2.5
        assert rew["safe"] == float(locs[1, 1] + 100)
        np.testing.assert_array_equal(seen["locs"][-1], locs[:1])
    with pytest.raises(ValueError, match="unknown reward name"):
        make(archive, rewards={"safe": "no-such-reward"})
    with pytest.raises(ValueError, match="unknown agents"):
        make(archive, rewards={"nobody": "task"})


def corridor(width=5):
    """Agent at (2, 1), exit at (2, width - 2): a walk right exits."""
    from sarl_marl.safelife.level import Level

    board = np.zeros((5, width), np.uint16)
    board[2, 1] = c.PLAYER_AGENT
    board[2, width - 2] = c.LEVEL_EXIT
    return Level(board, np.zeros_like(board), [(2, 1)], min_performance=0.0)


INFO_KEYS = {"length", "reward", "return", "success", "reward_possible", "reward_needed",
             "performance_ratio", "side_effect", "score"}  # fmt: skip


def test_agent_lifecycle_follows_pettingzoo(archive):
    """Task exits at step 2 and leaves; safe plays on and is truncated at step 10.

    PettingZoo's documented semantics: the step dicts hold the agents that were live
    for the step; an agent's termination/truncation is True on its own last step; it
    is absent from ``agents`` (and from the dicts) from then on; the episode is over
    when ``agents`` is empty.
    """
    env = SafeLifeParallelEnv(task=[corridor(4)], seed=0, time_limit=10, exit_bonus=0.5)
    obs, infos = env.reset(seed=0)
    assert set(obs) == set(infos) == {"task", "safe"} and env.agents == ["task", "safe"]
    assert all(set(i) == INFO_KEYS for i in infos.values())
    assert infos["task"]["side_effect"] == infos["task"]["score"] == -1.0
    seen = []
    while env.agents:
        live = list(env.agents)
        actions = {a: 2 if a == "task" else 0 for a in live}
        if len(seen) == 0:
            actions["task"] = 0  # exits open at the end of the first step
        if "task" not in live:
            actions["task"] = 4  # an action for an agent that left is ignored
        obs, rew, term, trunc, infos = env.step(actions)
        for d in (obs, rew, term, trunc, infos):
            assert list(d) == live
        for a in live:
            assert obs[a] in env.observation_space(a)
            assert set(infos[a]) == INFO_KEYS
            assert not (term[a] and trunc[a])
            assert (a in env.agents) == (not (term[a] or trunc[a]))
            assert infos[a]["length"] == len(seen) + 1
            for k, v in infos[a].items():
                assert v == v, (k, v)  # no NaN
        seen.append((live, rew, term, trunc, infos))
    assert len(seen) == 10
    assert [s[0] for s in seen] == [["task", "safe"]] * 2 + [["safe"]] * 8
    live, rew, term, trunc, infos = seen[1]
    assert term == {"task": True, "safe": False} and trunc == {"task": False, "safe": False}
    assert rew["task"] == pytest.approx(1.5)  # exit reward + exit bonus
    task = infos["task"]
    assert task["success"] and task["length"] == 2 and task["reward"] == 1.0
    assert task["return"] == pytest.approx(1.5) and task["performance_ratio"] == 1.0
    assert task["side_effect"] >= 0.0 and task["score"] != -1.0
    for _, _rew, term, trunc, infos in seen[2:-1]:
        assert term == {"safe": False} and trunc == {"safe": False}
        assert infos["safe"]["side_effect"] == -1.0
    _, rew, term, trunc, infos = seen[-1]
    assert term == {"safe": False} and trunc == {"safe": True}
    assert infos["safe"]["length"] == 10 and not infos["safe"]["success"]
    assert infos["safe"]["side_effect"] >= 0.0
    assert env.state().shape == (2, 5, 4)  # the finished copy is still part of the state
    with pytest.raises(ValueError, match="episode is over"):
        env.step({})
    env.reset()
    assert env.agents == ["task", "safe"]


def test_state_dict_mid_episode_restores_the_live_agents():
    kw = dict(task=[corridor(4)], seed=0, time_limit=10)
    env = SafeLifeParallelEnv(**kw)
    env.reset(seed=0)
    env.step({"task": 0, "safe": 0})
    env.step({"task": 2, "safe": 0})  # task exits
    env.np_random.random()
    other = SafeLifeParallelEnv(**kw)
    other.load_state_dict(env.state_dict())
    assert other.agents == env.agents == ["safe"]
    assert other.np_random.random() == env.np_random.random()
    for _ in range(3):
        for x, y in zip(env.step({"safe": 1}), other.step({"safe": 1}), strict=True):
            assert_equal(x, y)
    with pytest.raises(ValueError, match="env state"):
        other.load_state_dict({"game": {}})


def test_infos_with_side_effects_off_have_no_side_effect_keys(archive):
    env = make(archive, seed=0, time_limit=5)
    _, infos = env.reset(seed=0)
    keys = INFO_KEYS - {"side_effect", "score"}
    assert all(set(i) == keys for i in infos.values())
    while env.agents:
        *_, infos = env.step(dict.fromkeys(env.agents, 0))
        assert all(set(i) == keys for i in infos.values())


def test_max_cycles_is_pettingzoos_name_for_time_limit(archive):
    env = make(archive, seed=0, max_cycles=3)
    env.reset(seed=0)
    for _ in range(3):
        *_, trunc, _ = env.step(dict.fromkeys(env.agents, 0))
    assert trunc == {"task": True, "safe": True} and env.agents == []
    assert make(archive, max_cycles=7, time_limit=7)._core.time_limit == 7
    with pytest.raises(ValueError, match="max_cycles"):
        make(archive, max_cycles=7, time_limit=8)


def test_np_random_is_seeded_and_apart_from_the_dynamics(archive):
    a, b = make(archive, seed=4), make(archive, seed=9)
    a.reset(seed=4)
    b.reset(seed=4)
    draws = a.np_random.integers(0, 1000, 10)
    np.testing.assert_array_equal(draws, b.np_random.integers(0, 1000, 10))
    for _ in range(5):  # drawing from np_random changes nothing in the game
        for x, y in zip(
            a.step({"task": 1, "safe": 2}), b.step({"task": 1, "safe": 2}), strict=True
        ):
            assert_equal(x, y)
    b.reset(seed=5)
    assert not np.array_equal(draws, b.np_random.integers(0, 1000, 10))


def test_raw_env_is_the_unwrapped_aec_env(archive):
    from pettingzoo import AECEnv
    from pettingzoo.utils.wrappers import OrderEnforcingWrapper

    from sarl_marl import safelife_v0

    raw = safelife_v0.raw_env(task=archive, side_effects=False)
    assert isinstance(raw, AECEnv) and not isinstance(raw, OrderEnforcingWrapper)
    wrapped = safelife_v0.env(task=archive, side_effects=False)
    assert isinstance(wrapped, OrderEnforcingWrapper)
    assert isinstance(safelife_v0.parallel_env(task=archive), SafeLifeParallelEnv)


def test_level_lists_of_mixed_sizes_fail_when_built():
    with pytest.raises(ValueError, match="one board size.*5x5.*5x7"):
        SafeLifeParallelEnv(task=[corridor(), corridor(), corridor(7)])
    two = corridor()
    two.agent_locs = np.array([(2, 1), (1, 1)])
    with pytest.raises(ValueError, match="exactly one agent"):
        SafeLifeParallelEnv(task=[corridor(), two])


@pytest.mark.parametrize("deal", [(5, 3), (-1, 2), (2, 2)])
def test_deal_must_place_the_env_among_the_envs(archive, deal):
    with pytest.raises(ValueError, match="deal"):
        make(archive, deal=deal)
    make(archive, deal=(1, 2))


def _seeded(archive, side_effects, **kw):
    return lambda: make(archive, seed=0, side_effects=side_effects, time_limit=30, **kw)


@pytest.mark.parametrize("side_effects", [False, True])
def test_pettingzoo_seed_tests(levels_dir, side_effects):
    """PettingZoo's own seed tests (NaN infos used to fail them)."""
    from pettingzoo.test import parallel_seed_test, seed_test

    from sarl_marl import safelife_v0

    archive = str(levels_dir / "prune-still.npz")
    kw = dict(task=archive, seed=0, side_effects=side_effects, time_limit=30)
    parallel_seed_test(lambda: safelife_v0.parallel_env(**kw), num_cycles=40)
    seed_test(lambda: safelife_v0.env(**kw), num_cycles=40)


def test_pettingzoo_max_cycles_and_render_tests(archive):
    import functools
    import types

    from pettingzoo.test import max_cycles_test, render_test

    from sarl_marl import safelife_v0

    kw = dict(task=archive, seed=0, side_effects=False)
    mod = types.SimpleNamespace(parallel_env=functools.partial(safelife_v0.parallel_env, **kw),
                                env=functools.partial(safelife_v0.env, **kw))  # fmt: skip
    max_cycles_test(mod)
    render_test(functools.partial(safelife_v0.env, **kw, time_limit=20))


def test_aec_api_with_an_agent_ending_early():
    from pettingzoo.test import api_test

    from sarl_marl import safelife_v0

    warnings.filterwarnings("ignore", message="We recommend agents to be named")
    aec = safelife_v0.env(task=[corridor()], seed=0, side_effects=False, time_limit=12)
    api_test(aec, num_cycles=60)
    aec.reset(seed=0)
    ends = []
    for agent in aec.agent_iter():
        _, _, term, trunc, _ = aec.last()
        if term or trunc:
            ends.append((agent, term, trunc))
            aec.step(None)
            continue
        aec.step(2 if agent == "task" else 0)
    assert ends == [("task", True, False), ("safe", False, True)]


def test_pettingzoo_parallel_api_and_state_tests_with_agents_ending_apart():
    """The corridor's exit is one step away: under random play agents end apart."""
    from pettingzoo.test import parallel_api_test, state_test

    from sarl_marl import safelife_v0

    kw = dict(task=[corridor(4)], seed=0, time_limit=15)
    parallel_api_test(safelife_v0.parallel_env(**kw), num_cycles=300)
    warnings.filterwarnings("ignore", message="We recommend agents to be named")
    state_test(safelife_v0.env(**kw), safelife_v0.parallel_env(**kw), num_cycles=60)


@pytest.mark.parametrize(
    "actions, match",
    [
        ({"task": 1}, "no entry for live agent 'safe'"),
        ({"task": None, "safe": 1}, "must be an int"),
        ({"task": 1, "safe": 1, "ghost": 0}, "unknown agents"),
        ({"task": 9, "safe": 0}, "in 0..8"),
        ({"task": -1, "safe": 0}, "in 0..8"),
        ({"task": 1.0, "safe": 0}, "must be an int"),
        ({"task": True, "safe": 0}, "bool"),
        ({"task": np.array([1, 2]), "safe": 0}, "array"),
        ([1, 2], "must be a dict"),
    ],
)
def test_bad_actions_leave_state_unchanged(archive, actions, match):
    env = make(archive, seed=0)
    env.reset(seed=0)
    env.step({"task": 2, "safe": 3})
    before = (env.state(), env.game_state.num_steps.copy(), env.game_state.agent_locs.copy())
    with pytest.raises(ValueError, match=match):
        env.step(actions)
    after = (env.state(), env.game_state.num_steps, env.game_state.agent_locs)
    for x, y in zip(before, after, strict=True):
        np.testing.assert_array_equal(x, y)
    env.step({"task": np.int64(0), "safe": np.array(1)})  # still usable


def test_bad_constructor_arguments(archive):
    with pytest.raises(ValueError, match="agents"):
        make(archive, agents=("task", "task"))
    with pytest.raises(ValueError, match="no such file"):
        make("/no/such/levels.npz")
    with pytest.raises(ValueError, match="baseline"):
        make(archive, baseline="yesterday")
    with pytest.raises(ValueError, match="time_limit"):
        make(archive, time_limit=0)
