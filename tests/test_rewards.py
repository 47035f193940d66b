"""Reward protocol, registry, built-in impact rewards and the Baseline helper."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from sarl_marl import rewards as R
from sarl_marl.safelife import cells as c
from sarl_marl.safelife import physics
from sarl_marl.safelife.engine import Snapshot, StepEvents
from sarl_marl.safelife.impact import impact_count


def _snap(board):
    b = np.asarray(board)
    return Snapshot(b, np.zeros_like(b), np.zeros((b.shape[0], 2, 2), np.int64), (b & c.EXIT) != 0)


def _events(nb, na=2, reward=None):
    r = np.zeros((nb, na), np.float32) if reward is None else reward
    z = np.zeros((nb, na), bool)
    return StepEvents(r, ~z, z, z, np.zeros(nb, bool))


def _boards():
    b0 = np.zeros((2, 6, 6), np.uint16)
    b0[:, 1, 1] = c.LIFE | c.COLOR_G
    b0[:, 4, 4] = c.SPAWNER | c.COLOR_R | c.COLOR_G
    b0[:, 2, 5] = c.CRATE
    b1 = b0.copy()
    b1[0, 1, 1] = 0  # green life removed on board 0
    b1[1, 2, 5], b1[1, 3, 5] = 0, c.CRATE  # crate moved on board 1
    return b0, b1


def test_registry_and_errors():
    assert {"task", "impact", "impact-cells", "impact-weighted", "negated"} <= set(R.REGISTRY)
    with pytest.raises(ValueError, match="known rewards: .*impact"):
        R.get_reward("no-such-reward")
    with pytest.raises(ValueError, match="takes no arguments"):
        R.get_reward("task", coef=2)
    with pytest.raises(ValueError, match="unknown cell type"):
        R.get_reward("impact-cells", cells=["dragon"])

    def mine(before, after, baseline, events):
        return np.ones(events.reward.shape)

    assert R.get_reward(mine) is mine
    R.register_reward("test-ones")(mine)
    try:
        assert R.get_reward("test-ones") is mine
        with pytest.raises(ValueError, match="already registered"):
            R.register_reward("test-ones")(mine)
    finally:
        del R.REGISTRY["test-ones"]


def test_task_reward_is_the_engine_reward():
    b0, _ = _boards()
    ev = _events(2, reward=np.array([[1, -2], [3, 0]], np.float32))
    base = R.BaselineSnapshots(_snap(b0), _snap(b0))
    np.testing.assert_array_equal(
        R.get_reward("task")(_snap(b0), _snap(b0), base, ev), [[1, -2], [3, 0]]
    )


def test_impact_rewards():
    b0, b1 = _boards()
    base = R.BaselineSnapshots(_snap(b0), _snap(b0))
    ev = _events(2)
    imp = R.get_reward("impact")(_snap(b0), _snap(b1), base, ev)
    np.testing.assert_array_equal(imp, [[-1, -1], [-2, -2]])  # per board, every agent
    cells = R.get_reward("impact-cells", cells=["life-green", "spawner"])(
        _snap(b0), _snap(b1), base, ev
    )
    np.testing.assert_array_equal(cells, [[-1, -1], [0, 0]])  # crates do not count
    wt = R.get_reward("impact-weighted", weights={"crate": 0.25, "life": 3.0})
    np.testing.assert_array_equal(wt(_snap(b0), _snap(b1), base, ev), [[-3, -3], [-0.5, -0.5]])
    neg = R.get_reward("negated", of="impact", coef=2.0)(_snap(b0), _snap(b1), base, ev)
    np.testing.assert_array_equal(neg, [[2, 2], [4, 4]])
    np.testing.assert_array_equal(
        R.negate(R.get_reward("task"))(_snap(b0), _snap(b1), base, ev), 0 * imp
    )
    # undoing the change in the next step pays the penalty back
    back = R.get_reward("impact")(
        _snap(b1), _snap(b0), R.BaselineSnapshots(_snap(b0), _snap(b0)), ev
    )
    np.testing.assert_array_equal(back, -imp)


def test_inaction_baseline_uses_our_generators():
    b0 = np.zeros((2, 8, 8), np.uint16)
    b0[:, 4, 4] = c.SPAWNER
    bl = R.Baseline("inaction", b0, np.zeros((2, 1, 2), np.int64))
    bl.reset([0, 1], b0, [np.random.default_rng(3), 4])  # a Generator or a seed each
    gens = [np.random.default_rng(3), np.random.default_rng(4)]
    want = b0.copy()
    for _ in range(5):
        want = physics.advance(want, 0.3, gens)
        bl.advance(SimpleNamespace(spawn_prob=np.full(2, 0.3)))
        np.testing.assert_array_equal(bl.board, want)
    assert not np.array_equal(want, b0)  # the spawner did spawn


def test_impact_reward_sums_to_the_final_impact():
    """Summed over an episode, the per-step penalty is −coef × the final impact (§6.6)."""
    rng = np.random.default_rng(0)
    b0 = np.zeros((3, 8, 8), np.uint16)
    b0[:, 3, 3] = c.SPAWNER
    b0[:, 0, 0] = c.PLAYER_AGENT
    state = SimpleNamespace(spawn_prob=np.full(3, 0.3), goals=np.zeros_like(b0),
                            exit_mask=np.zeros_like(b0, bool))  # fmt: skip
    bl = R.Baseline("inaction", b0, np.zeros((3, 1, 2), np.int64))
    bl.reset(np.arange(3), b0, [11, 12, 13])
    fn = R.get_reward("impact", coef=0.5)
    board, total = b0.copy(), np.zeros((3, 1))
    for _ in range(20):
        before, base_before = _snap(board), bl.snapshot(state)
        board = physics.advance(board, 0.3, [rng] * 3)
        board[:, rng.integers(8), rng.integers(8)] = c.LIFE
        bl.advance(state)
        total += fn(before, _snap(board), R.BaselineSnapshots(base_before, bl.snapshot(state)),
                    _events(3, 1))  # fmt: skip
    final = impact_count(board, bl.board, state.exit_mask)
    assert final.min() > 0
    np.testing.assert_array_equal(total[:, 0], -0.5 * final)


def test_baseline_errors():
    b0 = np.zeros((2, 4, 4), np.uint16)
    with pytest.raises(ValueError, match="baseline must be"):
        R.Baseline("future", b0, np.zeros((2, 1, 2)))
    bl = R.Baseline("inaction", b0, np.zeros((2, 1, 2)))
    with pytest.raises(ValueError, match="seed"):
        bl.reset([0], b0[:1])
    with pytest.raises(ValueError, match="snapshot_boards"):
        bl.reset([0], b0)
