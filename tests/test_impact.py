"""Impact measure: masks and quirks, the fused count, and the env's penalty vs the reference."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import reference as harness
from test_side_effects_reference import run_tool

from sarl_marl import rewards as R
from sarl_marl.safelife import cells as c
from sarl_marl.safelife.engine import Snapshot, StepEvents
from sarl_marl.safelife.impact import changed_cells, impact_count


def _board():
    b = np.zeros((6, 6), np.uint16)
    b[0, 0] = c.PLAYER_AGENT | (1 << c.ORIENTATION_SHIFT)
    b[3, 3] = c.LEVEL_EXIT
    b[1, 4] = c.WALL
    b[4, 1] = c.LIFE | c.COLOR_R
    return b


def test_masks_and_orientation_quirk():
    b0 = _board()
    ex = ((b0 & c.EXIT) != 0)[None]
    b1 = b0.copy()
    b1[1, 4] = 0  # wall removed: walls compare equal to empty after the mask
    b1[3, 3] = c.OPEN_EXIT  # exit colour change is ignored
    b1[4, 1] = c.HARD_LIFE | c.COLOR_R  # life == hard life after the mask
    assert impact_count(b1[None], b0[None], ex).tolist() == [0]
    b2 = b0.copy()
    b2[0, 0], b2[0, 1] = 0, c.PLAYER_AGENT | (2 << c.ORIENTATION_SHIFT)  # moved right
    want = np.zeros((1, 6, 6), bool)
    want[0, 0, 0] = want[0, 0, 1] = True  # orientation bits survive the mask (Q13)
    np.testing.assert_array_equal(changed_cells(b2[None], b0[None], ex), want)


def test_ignore_reward_cells():
    b0 = _board()
    ex = np.zeros((1, 6, 6), bool)
    goals = np.zeros((1, 6, 6), np.uint16)
    goals[0, 2, 2] = 4 << c.COLOR_SHIFT  # blue goal
    b1 = b0.copy()
    b1[4, 1] = 0  # red life removed: not an effect when ignoring reward cells
    b1[2, 2] = c.LIFE | c.COLOR_G  # green life on a blue goal: not an effect either
    b1[5, 5] = c.LIFE  # plain new life elsewhere: an effect
    assert impact_count(b1[None], b0[None], ex, goals).tolist() == [3]
    assert impact_count(b1[None], b0[None], ex, goals, ignore_reward_cells=True).tolist() == [1]
    with pytest.raises(ValueError, match="goals"):
        impact_count(b1[None], b0[None], ex, ignore_reward_cells=True)


@pytest.mark.reference
def test_impact_reward_matches_reference_wrapper_step_by_step(levels_dir):
    """The env's impact penalty (``Baseline`` + the ``impact`` reward, as the env core calls
    them) equals SafeLife's ``SimpleSideEffectPenalty`` on every step."""
    rng = np.random.default_rng(9)
    cases = []
    for fam in harness.FAMILIES:
        for baseline in ("starting-state", "inaction"):
            cases.append(
                {
                    "archive": str(levels_dir / f"{fam}.npz"),
                    "index": int(rng.integers(100)),
                    "actions": rng.integers(0, 9, 120).tolist(),
                    "game_seed": int(rng.integers(1 << 30)),
                    "baseline": baseline,
                    "ignore_reward_cells": bool(rng.integers(2)),
                    "global_seed": int(rng.integers(1 << 30)),
                }
            )
    for case, out in zip(cases, run_tool({"op": "impact", "cases": cases}), strict=True):
        boards, goals = np.array(out["boards"]), np.array(out["goals"])
        ours = _env_impact_penalties(boards, goals, case)
        np.testing.assert_array_equal(ours, out["penalties"])
        assert np.abs(out["penalties"]).sum() > 0  # the trajectory did have effects


def _env_impact_penalties(boards, goals, case) -> list[float]:
    ex = (((boards[0] & c.EXIT) != 0) & ((boards[0] & c.AGENT) == 0))[None]
    locs = np.zeros((1, 1, 2), np.int64)
    base = R.Baseline(case["baseline"], boards[:1], locs)
    base.reset([0], boards[:1], [np.random.default_rng(case["global_seed"])])
    fn = R.get_reward("impact", ignore_reward_cells=case["ignore_reward_cells"])
    events = StepEvents(*(np.zeros((1, 1), t) for t in (np.float32, bool, bool, bool)),
                        np.zeros(1, bool))  # fmt: skip
    ours = []
    for t in range(1, len(boards)):
        before = Snapshot(boards[t - 1][None], goals[t - 1][None], locs, ex)
        after = Snapshot(boards[t][None], goals[t][None], locs, ex)
        base_before = base.snapshot(SimpleNamespace(goals=before.goals, exit_mask=ex))
        base.advance(SimpleNamespace(spawn_prob=np.array([0.3])))
        base_after = base.snapshot(SimpleNamespace(goals=after.goals, exit_mask=ex))
        ours.append(fn(before, after, R.BaselineSnapshots(base_before, base_after), events)[0, 0])
    return ours


def test_fused_impact_count_equals_changed_cells_sum():
    rng = np.random.default_rng(0)
    vals = np.array([0, c.LIFE, c.ALIVE | c.COLOR_R, c.ALIVE | c.COLOR_R | c.DESTRUCTIBLE, c.WALL,
                     c.AGENT, c.SPAWNER, c.ALIVE | c.COLOR_G, c.ALIVE | c.COLOR_B], np.uint16)  # fmt: skip
    for _ in range(50):
        a, b = rng.choice(vals, (2, 3, 7, 9))
        ex = rng.random((3, 7, 9)) < 0.1
        goals = (rng.integers(0, 8, (3, 7, 9)) << 9).astype(np.uint16)
        for ignore in (False, True):
            want = changed_cells(a, b, ex, goals, ignore).sum(axis=(1, 2))
            np.testing.assert_array_equal(impact_count(a, b, ex, goals, ignore), want)
