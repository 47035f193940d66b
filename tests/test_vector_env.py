"""SafeLifeVectorEnv: equal to N ParallelEnvs step for step, shapes, autoreset, shaping."""

from __future__ import annotations

import numpy as np
import pytest

from sarl_marl.parallel_env import SafeLifeParallelEnv
from sarl_marl.safelife import cells as c
from sarl_marl.safelife.level import Level
from sarl_marl.vector import SafeLifeVectorEnv

AGENTS = ("task", "safe")


@pytest.fixture(scope="module")
def spawn_archive(levels_dir):
    return str(levels_dir / "prune-spawn.npz")


def corridor(min_performance=0.0, width=7) -> Level:
    """Agent at (2, 1), exit at (2, width - 2): a walk right exits."""
    board = np.zeros((5, width), np.uint16)
    board[2, 1] = c.PLAYER_AGENT
    board[2, width - 2] = c.LEVEL_EXIT
    return Level(board, np.zeros_like(board), [(2, 1)], min_performance=min_performance)


@pytest.mark.parametrize("level", ["spawn", "short corridor"])
def test_vector_equals_n_parallel_envs(spawn_archive, level):
    """Step for step, resets included; the short corridor has many mixed endings (an
    agent exits while the other plays on, or both are cut by the time limit)."""
    n, seed = 3, 40
    steps, task, limit = (
        (260, spawn_archive, 70) if level == "spawn" else (150, [corridor(0, 4)], 12)
    )
    kw = dict(task=task, time_limit=limit, side_effects=True, movement_penalty=0.1,
              exit_bonus=0.5, impact_penalty=0.2)  # fmt: skip
    vec = SafeLifeVectorEnv(num_envs=n, seed=seed, **kw)
    pars = [SafeLifeParallelEnv(seed=seed + i, deal=(i, n), **kw) for i in range(n)]
    vobs, _ = vec.reset(seed=seed)
    for i, p in enumerate(pars):
        pobs, _ = p.reset(seed=seed + i)
        for k, a in enumerate(AGENTS):
            np.testing.assert_array_equal(vobs[i, k], pobs[a])
    rng = np.random.default_rng(1)
    resets = early = 0
    for _ in range(steps):
        acts = rng.integers(0, 9, (n, 2))
        vobs, vrew, vterm, vtrunc, vinfo = vec.step(acts)
        for i, p in enumerate(pars):
            live = list(p.agents)
            obs, rew, term, trunc, info = p.step({a: int(acts[i, k]) for k, a in enumerate(AGENTS)})
            last = vinfo["final_obs"][i] if vinfo["env_done"][i] else vobs[i]
            mine = {e["agent"]: e for e in vinfo["episodes"] if e["env"] == i}
            for k, a in enumerate(AGENTS):
                assert vinfo["active"][i, k] == (a in live)
                if a not in live:  # ended earlier: inactive rows until env i resets
                    assert vrew[i, k] == 0 and not vterm[i, k] and not vtrunc[i, k]
                    assert a not in obs and a not in mine
                    continue
                np.testing.assert_array_equal(last[k], obs[a])
                assert vrew[i, k] == np.float32(rew[a])
                assert vterm[i, k] == term[a] and vtrunc[i, k] == trunc[a]
                assert vinfo["agent_done"][i, k] == term[a]
                assert vinfo["agent_truncated"][i, k] == trunc[a]
                if term[a] or trunc[a]:  # its record at its own last step
                    want = {key: v for key, v in mine[a].items() if key not in ("env", "agent")}
                    assert_same_record(info[a], want)
                    early += bool(p.agents)
                else:
                    assert a not in mine
            assert vinfo["env_done"][i] == (not p.agents)
            if not p.agents:
                resets += 1
                obs, _ = p.reset()
                for k, a in enumerate(AGENTS):
                    np.testing.assert_array_equal(vobs[i, k], obs[a])
        np.testing.assert_array_equal(vec.state(), np.stack([p.state() for p in pars]))
    assert resets >= 9
    assert early >= (0 if level == "spawn" else 20)


def assert_same_record(got: dict, want: dict) -> None:
    assert got.keys() == want.keys()
    for k, v in want.items():
        assert got[k] == v and type(got[k]) is type(v), (k, got[k], v)


def test_shapes_spaces_and_dtypes(spawn_archive):
    vec = SafeLifeVectorEnv(num_envs=4, task=spawn_archive, seed=0, side_effects=False)
    obs, infos = vec.reset()
    assert vec.agents == AGENTS and vec.num_envs == 4 and vec.num_agents == 2
    assert vec.single_observation_space.shape == (25, 25, 15)
    assert vec.single_action_space.n == 9
    assert obs.shape == (4, 2, 25, 25, 15) and obs.dtype == np.uint8
    assert obs in vec.observation_space
    obs, rew, term, trunc, info = vec.step(np.zeros((4, 2), np.int64))
    assert rew.shape == (4, 2) and rew.dtype == np.float32
    assert term.shape == trunc.shape == info["active"].shape == (4, 2)
    assert info["env_done"].shape == (4,)
    small = SafeLifeVectorEnv(num_envs=2, task=spawn_archive, seed=0, view_shape=(9, 11),
                              channels=(0, 1), agents=("task",))  # fmt: skip
    assert small.reset()[0].shape == (2, 1, 9, 11, 2)


def test_same_step_autoreset_and_termination():
    vec = SafeLifeVectorEnv(num_envs=2, task=[corridor()], seed=0, time_limit=8,
                            side_effects=False)  # fmt: skip
    vec.reset(seed=0)
    first = vec.reset()[0].copy()
    walk = np.array([[2, 0], [0, 0]])
    for t in range(8):
        obs, rew, term, trunc, info = vec.step(walk if t else np.zeros((2, 2), np.int64))
        if t < 5:
            assert not info["env_done"].any()
        if t == 4:  # env 0's task walked 4 cells to the exit: terminated at its own step
            assert term.tolist() == [[True, False], [False, False]]
            assert [(e["env"], e["agent"]) for e in info["episodes"]] == [(0, "task")]
            assert not info["env_done"].any() and "final_obs" not in info
        elif t < 7:
            assert not term.any() and not trunc.any()
    # safe stood still -> truncated at 8, as were both agents of env 1
    assert info["env_done"].tolist() == [True, True]
    assert term.tolist() == [[False, False], [False, False]]
    assert trunc.tolist() == [[False, True], [True, True]]
    np.testing.assert_array_equal(obs, first)  # both envs restarted the one level
    assert not np.array_equal(info["final_obs"][0, 0], obs[0, 0])
    eps = {(e["env"], e["agent"]): e for e in info["episodes"]}
    assert set(eps) == {(0, "safe"), (1, "task"), (1, "safe")}
    assert eps[(0, "safe")]["length"] == 8 and not eps[(1, "task")]["success"]


def test_agent_done_and_waiting_flags():
    vec = SafeLifeVectorEnv(num_envs=1, task=[corridor()], seed=0, time_limit=9,
                            side_effects=False)  # fmt: skip
    vec.reset(seed=0)
    flags = []
    for t in range(7):
        a = 0 if t == 0 else 2
        _, rew, _, _, info = vec.step(np.array([[a, a if t < 2 else 0]]))
        flags.append((info["active"][0, 0], info["agent_done"][0, 0], rew[0, 0]))
    assert [f[1] for f in flags] == [False] * 4 + [True, False, False]
    assert [f[0] for f in flags] == [True] * 5 + [False, False]
    assert flags[4][2] == 1.0 and flags[5][2] == 0.0


def test_movement_penalty_matches_safelife_rule():
    """−p when standing where it stood `period` steps ago; never in the first steps."""
    lv = corridor(width=9)
    vec = SafeLifeVectorEnv(num_envs=1, task=[lv], agents=("task",), seed=0,
                            movement_penalty=0.1, side_effects=False)  # fmt: skip
    vec.reset(seed=0)
    seq = [0, 0, 0, 0, 0, 2, 4, 2, 4, 2, 2, 4, 4]
    got = [float(vec.step(np.array([[a]]))[1][0, 0]) for a in seq]
    locs = [1, 1, 1, 1, 1, 2, 1, 2, 1, 2, 3, 2, 1]
    hist = [1, *locs]
    want = [-0.1 if t >= 4 and hist[t] == hist[t - 4] else 0.0 for t in range(1, len(seq) + 1)]
    np.testing.assert_allclose(got, np.float32(want))


def test_min_performance_fraction_scales_required_points(levels_dir):
    path = str(levels_dir / "prune-still.npz")
    full = SafeLifeVectorEnv(num_envs=1, task=path, seed=0, side_effects=False)
    half = SafeLifeVectorEnv(num_envs=1, task=path, seed=0, side_effects=False,
                             min_performance_fraction=0.5)  # fmt: skip
    req_full = full.game_state.required[:, 0]
    avail = full.game_state.available[:, 0]
    assert req_full[0] == int(np.ceil(0.5 * avail[0]))
    assert half.game_state.required[0, 0] == int(np.ceil(0.25 * avail[0]))


def test_bad_actions_leave_state_unchanged(spawn_archive):
    vec = SafeLifeVectorEnv(num_envs=2, task=spawn_archive, seed=0, side_effects=False)
    vec.step(np.ones((2, 2), np.int64))
    before = vec.state(), vec.game_state.num_steps.copy()
    for bad, match in [(np.zeros((2, 3), int), "shape"), (np.full((2, 2), 9), "0..8"),
                       (np.zeros((2, 2)), "integers"), ([[0, 1], [2, -1]], "0..8")]:  # fmt: skip
        with pytest.raises(ValueError, match=match):
            vec.step(bad)
        np.testing.assert_array_equal(vec.state(), before[0])
        np.testing.assert_array_equal(vec.game_state.num_steps, before[1])


def test_seed_list_and_reset_seed(spawn_archive):
    a = SafeLifeVectorEnv(num_envs=2, task=spawn_archive, seed=[7, 3], side_effects=False)
    b = SafeLifeVectorEnv(num_envs=2, task=spawn_archive, seed=None, side_effects=False)
    b.reset(seed=[7, 3])
    acts = np.random.default_rng(0).integers(0, 9, (40, 2, 2))
    for act in acts:
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(act)
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_array_equal(ra, rb)
    with pytest.raises(ValueError, match="per-env seeds"):
        SafeLifeVectorEnv(num_envs=2, task=spawn_archive, seed=[1, 2, 3])
