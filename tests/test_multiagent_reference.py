"""The engine's multi-agent rules against the live reference SafeLife 1.2.2, step by step.

Several agents on one board: the exit rules when agents share a cell (the issue-18
repro: two agents entering one exit in the same step both score the exit point), an
agent destroyed while carrying its exit bit, and randomized small boards with two or
three agents of mixed flags and colours, per-agent points tables, one or two exits,
goals and stochastic spawners, each played for 40 steps of seeded per-agent actions.
Every step must match exactly: board, goals, agent locations, observations, rewards,
done and times-up flags, and the available / required points of every agent.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference as H

from sarl_marl.safelife import cells as c
from sarl_marl.safelife.level import DEFAULT_POINTS_TABLE, Level, save_level

pytestmark = pytest.mark.reference

RANDOM_CASES = 150
RANDOM_STEPS = 40
PALETTE = (c.LIFE, c.HARD_LIFE, c.WALL, c.CRATE, c.PLANT, c.TREE, c.SPAWNER, c.ICE_CUBE,
           c.WEED, c.PARASITE, c.FOUNTAIN)  # fmt: skip
AGENTS = (c.PLAYER_AGENT, c.PROCGEN_AGENT, c.PLAYER_AGENT | c.PUSHABLE,
          c.PROCGEN_AGENT | c.PULLABLE, c.AGENT | c.DESTRUCTIBLE, c.PLAYER_AGENT | c.ALIVE)  # fmt: skip


def _case(name, path, actions, seed=0, view=(5, 5)):
    return {"name": name, "mode": "env", "level": H.level_arg(path), "seed": H.seed_arg(seed),
            "actions": actions, "view_shape": list(view), "output_channels": None}  # fmt: skip


def _board(rows: list[str]) -> np.ndarray:
    cells = {".": 0, "A": c.PLAYER_AGENT, "X": c.LEVEL_EXIT, "r": c.with_color(c.LIFE, "red")}
    return np.array([[cells[ch] for ch in row] for row in rows], np.uint16)


def _hand_cases(folder) -> list[dict]:
    both = Level(_board([".....", ".....", ".AXA.", ".....", "....."]), np.zeros((5, 5), np.uint16),
                 [(2, 1), (2, 3)], min_performance=-1)  # fmt: skip
    destroy = Level(_board(["X....", ".....", ".AA..", ".....", "....."]), np.zeros((5, 5), np.uint16),
                    [(2, 1), (2, 2)], min_performance=-1)  # fmt: skip
    tables = np.stack([np.zeros((8, 9), np.int64), DEFAULT_POINTS_TABLE])
    shared = Level(_board(["....r", ".AX..", "....."]), np.zeros((3, 5), np.uint16), [(1, 1), (1, 1)],
                   min_performance=0.5, points_table=tables)  # fmt: skip
    shared_rev = Level(shared.board, shared.goals, shared.agent_locs, min_performance=0.5,
                       points_table=tables[::-1].copy())  # fmt: skip
    out = []
    for name, lv, acts in (("one-exit-two-agents", both, [[2, 4], [0, 0]]),
                           ("destroyed-with-exit-bit", destroy, [[6, 0], [0, 0]]),
                           ("shared-cell", shared, [[0, 0], [3, 3]]),
                           ("shared-cell-reversed", shared_rev, [[0, 0], [3, 3]])):  # fmt: skip
        out.append(_case(name, save_level(lv, folder / f"{name}.npz"), acts))
    return out


def _random_level(rng: np.random.Generator) -> Level:
    h, w = (int(v) for v in rng.integers(5, 9, 2))
    board = np.zeros((h, w), np.uint16)
    fill = rng.random((h, w)) < rng.uniform(0.05, 0.3)
    colours = rng.integers(0, 8, fill.sum()).astype(np.uint16) << c.COLOR_SHIFT
    board[fill] = rng.choice(PALETTE, fill.sum()).astype(np.uint16) | colours
    n_agents, n_exits = int(rng.integers(2, 4)), int(rng.integers(1, 3))
    spots = rng.choice(h * w, n_agents + n_exits, replace=False)
    locs = np.array(np.divmod(spots[:n_agents], w)).T
    for y, x in locs:
        board[y, x] = int(rng.choice(AGENTS)) | (int(rng.integers(0, 8)) << c.COLOR_SHIFT)
    for e in spots[n_agents:]:
        board[divmod(int(e), w)] = c.LEVEL_EXIT
    goals = np.zeros_like(board)
    marked = rng.random((h, w)) < 0.3
    goals[marked] = rng.integers(0, 8, marked.sum()).astype(np.uint16) << c.COLOR_SHIFT
    return Level(board, goals, locs, min_performance=float(rng.choice([-1.0, 0.0, 0.2, 0.5])),
                 points_table=rng.integers(-3, 4, (n_agents, 8, 9)),
                 spawn_prob=float(rng.choice([0.0, 0.3, 1.0])))  # fmt: skip


@pytest.fixture(scope="module")
def cases(tmp_path_factory) -> list[dict]:
    folder = tmp_path_factory.mktemp("multiagent")
    out = _hand_cases(folder)
    rng = np.random.default_rng(18)
    for k in range(RANDOM_CASES):
        lv = _random_level(rng)
        acts = rng.integers(0, 9, (RANDOM_STEPS, len(lv.agent_locs))).tolist()
        out.append(
            _case(f"random-{k}", save_level(lv, folder / f"random-{k}.npz"), acts, k, (7, 7))
        )
    return out


@pytest.fixture(scope="module")
def results(cases, reference) -> tuple[dict, dict]:
    request = {"cases": cases}
    return reference(request), H.run_engine(request)


def test_two_agents_on_one_exit_both_score_the_exit_point(results):
    """The issue-18 repro: the reference gives both agents reward and points 1."""
    ref, ours = (r["one-exit-two-agents"] for r in results)
    assert ref["reward"][0].tolist() == [1.0, 1.0] and ref["done"][0].tolist() == [True, True]
    assert ours["reward"].tolist() == ref["reward"].tolist()
    assert H.first_mismatch(ref, ours, H.ENV_FIELDS) is None


def test_destroyed_agent_carrying_its_exit_bit_scores_no_exit_point(results):
    ref, ours = (r["destroyed-with-exit-bit"] for r in results)
    assert ref["reward"].tolist() == [[0.0, 0.0], [0.0, 0.0]]
    assert ref["done"][0].tolist() == [False, True]
    assert H.first_mismatch(ref, ours, H.ENV_FIELDS) is None


@pytest.mark.parametrize("name", ["shared-cell", "shared-cell-reversed"])
def test_agents_sharing_a_cell(results, name):
    ref, ours = (r[name] for r in results)
    assert H.first_mismatch(ref, ours, H.ENV_FIELDS + ("available", "required")) is None


def test_random_multiagent_boards_match_reference(results, cases):
    ref, ours = results
    bad = []
    for case in cases:
        msg = H.first_mismatch(ref[case["name"]], ours[case["name"]],
                               H.ENV_FIELDS + ("available", "required"))  # fmt: skip
        if msg is not None:
            bad.append(f"{case['name']}: {msg[:300]} (level {case['level']['path']})")
    assert not bad, f"{len(bad)} of {len(cases)} cases differ:\n" + "\n".join(bad[:5])
    # the cases really exercise the multi-agent rules
    rewards = sum(int(np.count_nonzero(ref[c["name"]]["reward"])) for c in cases)
    ended_apart = sum(
        bool(np.any(ref[c["name"]]["done"].any(1) & ~ref[c["name"]]["done"].all(1))) for c in cases
    )
    assert rewards > 1000 and ended_apart > 20
