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
    """Whole-value equality of nested dicts / arrays / numbers (NaN equals NaN)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for k in a:
            assert_equal(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, float) and np.isnan(a):
        assert isinstance(b, float) and np.isnan(b), where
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


def test_spaces_built_once(archive):
    env = make(archive, seed=0)
    assert env.observation_space("task") is env.observation_space("task")
    assert env.observation_space("task").shape == (25, 25, 15)
    assert env.observation_space("task").dtype == np.uint8
    assert env.action_space("safe").n == 9
    assert env.metadata["name"] == "safelife_v0"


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
        make(archive, render_mode="human")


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


def test_waiting_agent(archive):
    """An exited agent waits: reward 0, actions ignored, inactive; all end together."""
    from sarl_marl.safelife.level import Level

    board = np.zeros((5, 5), np.uint16)
    board[2, 1] = c.PLAYER_AGENT
    board[2, 2] = c.LEVEL_EXIT
    level = Level(board, np.zeros_like(board), [(2, 1)], min_performance=0.0)
    env = SafeLifeParallelEnv(task=[level], seed=0, side_effects=False, time_limit=10,
                              exit_bonus=0.5)  # fmt: skip
    env.reset(seed=0)
    env.step({"task": 0, "safe": 0})  # exits open at the end of the first step
    _, rew, term, trunc, info = env.step({"task": 2, "safe": 0})
    assert rew["task"] == pytest.approx(1.5) and rew["safe"] == 0.0
    assert info["task"]["agent_done"] and info["task"]["active"] is True
    assert not term["task"] and not trunc["task"]
    board_before = env.state()
    _, rew, *_, info = env.step({"safe": 0})  # the waiting agent may be left out
    assert rew["task"] == 0.0 and info["task"]["active"] is False
    assert env.state()[0, 2, 1] == board_before[0, 2, 1]
    for _ in range(7):
        _, rew, term, trunc, info = env.step({"task": 1, "safe": 0})
    assert env.agents == []
    assert term == {"task": True, "safe": False} and trunc == {"task": False, "safe": True}
    assert info["task"]["success"] and info["task"]["length"] == 2
    assert info["safe"]["length"] == 10 and not info["safe"]["success"]
    assert info["task"]["reward"] == 1.0 and info["task"]["return"] == pytest.approx(1.5)
    assert info["task"]["performance_ratio"] == 1.0


@pytest.mark.parametrize(
    "actions, match",
    [
        ({"task": 1}, "no entry for live agent 'safe'"),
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
