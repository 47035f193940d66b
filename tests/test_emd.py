"""EMD-hat with pre-flow: tiny histograms solved by hand (spec §6.4)."""

from __future__ import annotations

import numpy as np
import pytest

from sarl_marl.safelife import emd as emd_mod
from sarl_marl.safelife.emd import earth_mover_distance, emd_hat, ground_distance, transport_cost


def test_one_unit_uses_the_directed_cost():
    cost = np.array([[0.0, 0.3], [0.7, 0.0]])
    assert emd_hat([1, 0], [0, 1], cost) == pytest.approx(0.3, abs=1e-12)
    assert emd_hat([0, 1], [1, 0], cost) == pytest.approx(0.7, abs=1e-12)


def test_extra_mass_is_charged_once_per_unit():
    cost = np.array([[0.0, 0.3], [0.3, 0.0]])
    # one unit moves (0.3), one unit has nowhere to go (penalty 1.0)
    assert emd_hat([2, 0], [0, 1], cost) == pytest.approx(1.3, abs=1e-12)
    assert emd_hat([0, 0], [0, 3], cost) == pytest.approx(3.0, abs=1e-12)
    assert emd_hat([2, 0], [0, 1], cost, extra_mass_penalty=0.5) == pytest.approx(0.8, abs=1e-12)


def test_pre_flow_is_part_of_the_definition():
    # bins 0 -> 1 -> 2 are cheap hops, 0 -> 2 is expensive. A plain LP would route
    # 0->1 and 1->2 (0.2); EMD-hat first keeps bin 1's common unit in place, so the
    # residual unit must go 0 -> 2 (0.9).
    cost = np.array([[0.0, 0.1, 0.9], [0.1, 0.0, 0.1], [0.9, 0.1, 0.0]])
    assert emd_hat([1, 1, 0], [0, 1, 1], cost) == pytest.approx(0.9, abs=1e-12)


def test_assignment_and_fractional_split():
    cost = np.zeros((4, 4))
    cost[0, 2], cost[0, 3], cost[1, 2], cost[1, 3] = 0.1, 0.5, 0.2, 0.3
    # 0->2 + 1->3 = 0.4 beats 0->3 + 1->2 = 0.7
    assert emd_hat([1, 1, 0, 0], [0, 0, 1, 1], cost) == pytest.approx(0.4, abs=1e-12)
    cost3 = np.array([[0.0, 0.2, 0.4], [0.2, 0.0, 0.1], [0.4, 0.1, 0.0]])
    assert emd_hat([0.5, 0, 0], [0, 0.25, 0.25], cost3) == pytest.approx(0.15, abs=1e-12)


def test_asymmetric_wrap_quirk_and_symmetric_fix():
    a = np.zeros((3, 4))
    b = np.zeros((3, 4))
    a[0, 0], b[0, 3] = 1, 1
    # source column 0 -> sink column 3: dx = -3 is not wrapped
    assert earth_mover_distance(a, b) == pytest.approx(np.tanh(3 / 5), abs=1e-12)
    # source column 3 -> sink column 0: dx = 3 wraps to 1
    assert earth_mover_distance(b, a) == pytest.approx(np.tanh(1 / 5), abs=1e-12)
    assert earth_mover_distance(a, b, wrap="symmetric") == pytest.approx(np.tanh(1 / 5), abs=1e-12)
    assert earth_mover_distance(a, b, wrap="none") == pytest.approx(np.tanh(3 / 5), abs=1e-12)


def test_small_differences_are_dropped():
    a = np.zeros((3, 3))
    b = np.zeros((3, 3))
    a[0, 0], b[1, 1] = 1.0, 1.0
    a[2, 2] = 1e-4  # below 1e-3 * max |a - b|: ignored entirely (no extra mass)
    assert earth_mover_distance(a, b) == pytest.approx(np.tanh(2 / 5), abs=1e-12)
    assert earth_mover_distance(a, a) == 0.0


def test_ground_distance_matrix():
    src = np.array([[0, 0], [2, 3]])
    d = ground_distance(src, src, (3, 4), tanh_scale=0)
    # (0,0)->(2,3): dy=-2, dx=-3 unwrapped = 5; (2,3)->(0,0): dy=2 -> 1, dx=3 -> 1 = 2
    np.testing.assert_array_equal(d, np.array([[0.0, 5.0], [2.0, 0.0]]))
    np.testing.assert_array_equal(ground_distance(src, src, (3, 4)), np.tanh(d / 5))


def test_bad_input():
    with pytest.raises(ValueError, match="wrap"):
        ground_distance([[0, 0]], [[0, 0]], (3, 3), wrap="diagonal")
    with pytest.raises(ValueError, match="shape"):
        earth_mover_distance(np.zeros((3, 3)), np.zeros((3, 4)))
    with pytest.raises(ValueError, match="non-negative"):
        emd_hat([-1, 0], [0, 1], np.zeros((2, 2)))


def _lp_transport(a, b, cost):
    """Independent check: the same transport problem as a scipy linear program."""
    from scipy.optimize import linprog

    n, m = cost.shape
    rows = np.kron(np.eye(n), np.ones(m))  # Σ_j f_ij <= a_i
    cols = np.kron(np.ones(n), np.eye(m))  # Σ_i f_ij <= b_j
    moved = min(a.sum(), b.sum())
    res = linprog(cost.ravel(), A_ub=np.vstack([rows, cols]), b_ub=np.concatenate([a, b]),
                  A_eq=np.ones((1, n * m)), b_eq=[moved], bounds=(0, None), method="highs")  # fmt: skip
    assert res.status == 0
    return res.fun


def test_transport_shortcuts_and_simplex_match_an_lp():
    rng = np.random.default_rng(3)
    for n, m in [(1, 1), (1, 5), (6, 1), (1, 9), (4, 7), (8, 3), (5, 5)]:
        for _ in range(4):
            a, b = rng.random(n) * 2, rng.random(m)
            cost = rng.random((n, m))
            assert transport_cost(a, b, cost) == pytest.approx(
                _lp_transport(a, b, cost), rel=1e-9, abs=1e-12
            )


def test_cached_cost_table_equals_direct_distances(monkeypatch):
    rng = np.random.default_rng(4)
    for h, w in [(3, 5), (9, 7), (26, 26)]:
        ys, xs = np.divmod(np.arange(h * w), w)
        cells = np.stack([ys, xs], axis=1)
        for wrap in ("asymmetric", "symmetric", "none"):
            for scale in (5.0, 0.0):
                np.testing.assert_array_equal(
                    emd_mod._cell_table((h, w), wrap, scale),
                    ground_distance(cells, cells, (h, w), wrap, scale),
                )
        a = rng.random((h, w)) * (rng.random((h, w)) < 0.4)
        b = rng.random((h, w)) * (rng.random((h, w)) < 0.4)
        cached = earth_mover_distance(a, b)
        monkeypatch.setattr(emd_mod, "_TABLE_CELLS", 0)
        assert earth_mover_distance(a, b) == cached
        monkeypatch.undo()
