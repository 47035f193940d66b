"""The shared-board ParallelEnv against the reference's multi-agent ``SafeLifeEnv``.

The reference runs with ``single_agent=False`` and SafeLife's training-loop rule for
done agents (action 0 from then on, ``noop_when_done``); ours is
:class:`sarl_marl.shared_env.SafeLifeSharedParallelEnv` on the same level file, level
seed and actions (the live agents' actions only: the env takes no others). Every step
must match: each live agent's observation, reward and end (an agent ends at the step
of its first SafeLife ``done``: terminated if it is off the board, else truncated),
the board, and ``env.agents`` emptying exactly when every reference agent is done.

Levels: a two-agent v1.0 file (prune-spawn 0 with a second agent: stochastic, played
to the time limit), a static two-agent prune-still file (with SafeLife's episodic side
effects, scored when the last agent ends), a generated asym1 level (our generator,
saved as a SafeLife file: cyan and magenta agents with their own tables), a generated
build-coop level (two agents of one name), the two-agents-one-exit repro, and
randomized small boards where agents destroy, push and out-wait each other.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference as H
from test_multiagent_reference import _random_level
from test_reference_engine import _two_agent_level

from sarl_marl.safelife import cells as c
from sarl_marl.safelife import side_effects as se
from sarl_marl.safelife.level import Level, save_level
from sarl_marl.safelife.procgen import generate
from sarl_marl.shared_env import SafeLifeSharedParallelEnv

pytestmark = pytest.mark.reference

VIEW, CHANNELS = (15, 15), H.TRAINING_CHANNELS
RANDOM_BOARDS = 30


def _case(name, path, seed, steps, n_agents, limit=1000, side_effects=False, view=VIEW):
    acts = np.random.default_rng(seed).integers(0, 9, (steps, n_agents)).tolist()
    return {"name": name, "mode": "env", "level": H.level_arg(path),
            "seed": H.seed_arg(seed, (0,)), "actions": acts, "view_shape": list(view),
            "output_channels": list(CHANNELS), "time_limit": limit, "noop_when_done": True,
            "side_effects": side_effects}  # fmt: skip


@pytest.fixture(scope="module")
def cases(levels_dir, tmp_path_factory) -> list[dict]:
    folder = tmp_path_factory.mktemp("shared")
    spawn = _two_agent_level(levels_dir, folder, "prune-spawn")
    still = _two_agent_level(levels_dir, folder, "prune-still")
    asym1 = save_level(generate("multi-agent/asym1", 3)[0], folder / "asym1.npz")
    coop = save_level(generate("multi-agent/build-coop", 4)[0], folder / "build-coop.npz")
    board = np.zeros((5, 5), np.uint16)
    board[2, 1] = board[2, 3] = c.PLAYER_AGENT
    board[2, 2] = c.LEVEL_EXIT
    repro = Level(board, np.zeros_like(board), [(2, 1), (2, 3)], min_performance=-1)
    out = [
        _case("two-agents-prune-spawn", spawn, 5, 260, 2, limit=250),
        _case("two-agents-prune-still", still, 6, 160, 2, limit=150, side_effects=True),
        _case("asym1", asym1, 7, 130, 2, limit=120, side_effects=True),
        _case("build-coop", coop, 8, 100, 2, limit=90),
    ]
    one_exit = _case("one-exit", save_level(repro, folder / "one-exit.npz"), 0, 3, 2)
    one_exit["actions"] = [[2, 4], [0, 0], [0, 0]]
    out.append(one_exit)
    rng = np.random.default_rng(180)
    for k in range(RANDOM_BOARDS):
        lv = _random_level(rng)
        path = save_level(lv, folder / f"random-{k}.npz")
        out.append(_case(f"random-{k}", path, 100 + k, 40, len(lv.agent_locs), limit=35,
                         view=(7, 7)))  # fmt: skip
    return out


@pytest.fixture(scope="module")
def reference_runs(cases, reference) -> dict:
    return reference({"cases": cases})


def _play(case: dict, ref: dict) -> tuple[list[str], dict]:
    """Play ``case`` on our env next to the reference's record; return the mismatches
    (at most a few) and our final infos."""
    env = SafeLifeSharedParallelEnv(
        case["level"]["path"], seed=case["seed"]["entropy"], view_shape=case["view_shape"],
        channels=CHANNELS, time_limit=case["time_limit"], side_effects=case["side_effects"],
    )  # fmt: skip
    names = env.possible_agents
    obs, _ = env.reset(seed=case["seed"]["entropy"])  # the stream's first level seed
    bad = [
        f"reset obs of {a}"
        for i, a in enumerate(names)
        if not np.array_equal(obs[a], ref["obs"][0, i])
    ]
    done_before = np.zeros(len(names), bool)
    final = {}
    for t, acts in enumerate(case["actions"]):
        if not env.agents:
            break
        live = list(env.agents)
        if live != [a for i, a in enumerate(names) if not done_before[i]]:
            bad.append(f"step {t}: live agents {live}, reference {~done_before}")
            break
        obs, rew, term, trunc, infos = env.step({a: acts[names.index(a)] for a in live})
        board = ref["board"][t + 1]
        locs = ref["agent_locs"][t + 1]
        if not np.array_equal(env.state(), board):
            bad.append(f"step {t}: board differs")
        for a in live:
            i = names.index(a)
            ends = bool(ref["done"][t, i])
            alive = bool(board[tuple(locs[i])] & c.AGENT)
            want = (
                ref["obs"][t + 1, i],
                float(ref["reward"][t, i]),
                ends and not alive,
                ends and alive,
            )
            got = (obs[a], rew[a], term[a], trunc[a])
            if not np.array_equal(got[0], want[0]) or got[1:] != want[1:]:
                bad.append(f"step {t} agent {a}: reward/term/trunc {got[1:]} vs {want[1:]}"
                           f"{'' if np.array_equal(got[0], want[0]) else ', obs differs'}")  # fmt: skip
            if term[a] or trunc[a]:
                final[a] = infos[a]
        done_before |= ref["done"][t]
        if len(bad) > 3:
            break
    if not bad and bool(env.agents) != (not done_before.all()):
        bad.append(f"after the actions: live {env.agents}, reference done {done_before}")
    return bad, {"infos": final, "env": env}


def test_shared_env_matches_reference_multiagent_env(cases, reference_runs):
    problems = {}
    for case in cases:
        bad, _ = _play(case, reference_runs[case["name"]])
        if bad:
            problems[case["name"]] = bad
    assert not problems, f"{len(problems)} of {len(cases)} cases differ: {problems}"


def test_the_cases_exercise_the_shared_board(cases, reference_runs):
    """Agents end apart, get destroyed, exit together; rewards come from both tables."""
    ref = reference_runs
    assert ref["one-exit"]["reward"][0].tolist() == [1.0, 1.0]
    apart = [n for n, r in ref.items() if (r["done"].any(1) & ~r["done"].all(1)).any()]
    assert len(apart) >= 5, apart
    destroyed = 0
    for r in ref.values():
        t_end = r["done"].argmax(0)
        for i, t in enumerate(t_end):
            if r["done"][t, i] and not r["times_up"][t]:
                board, loc = r["board"][t + 1], r["agent_locs"][t + 1, i]
                destroyed += not (board[tuple(loc)] & c.EXIT)  # ended off the board, not exited
    assert destroyed >= 3
    for name in ("asym1", "two-agents-prune-spawn"):
        assert np.count_nonzero(ref[name]["reward"], axis=0).min() > 0, name  # both agents score


@pytest.mark.parametrize("name", ["two-agents-prune-still", "asym1"])
def test_episode_side_effects_match_reference(cases, reference_runs, name):
    """Scored once, from the whole board, when the last agent ends (SafeLife's rule)."""
    case = next(c for c in cases if c["name"] == name)
    ref = reference_runs[name]
    assert int(ref["se_step"]) >= 0 and ref["done"][int(ref["se_step"])].all()
    theirs = dict(zip(ref["se_names"].tolist(), ref["se_values"].tolist(), strict=True))
    bad, out = _play(case, ref)
    assert not bad
    env = out["env"]
    ours = se.state_side_effects(env.game_state, [0])[0]
    assert set(ours) == set(theirs)
    for key, (effect, inaction) in theirs.items():
        assert ours[key][0] == pytest.approx(effect, rel=1e-5, abs=1e-6), key
        assert ours[key][1] == pytest.approx(inaction, rel=1e-9), key
    want = se.normalized_side_effect(theirs)
    assert env.episode_side_effect == pytest.approx(want, rel=1e-5, abs=1e-9)
    last = int(ref["se_step"])
    for i, a in enumerate(env.possible_agents):  # the agents ending at the last step carry it
        t_end = int(ref["done"][:, i].argmax())
        expect = want if t_end == last else -1.0
        assert out["infos"][a]["side_effect"] == pytest.approx(expect, rel=1e-5, abs=1e-9)
    if name == "two-agents-prune-still":
        assert want > 0  # a real side effect on green life
