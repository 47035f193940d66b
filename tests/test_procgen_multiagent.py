"""SafeLife's multi-agent procedural configs (levels/training spec §1.13.4) in our YAML.

Each config loads by name (``multi-agent/<name>``, also ``random/multi-agent/<name>``),
and its levels carry the spec's agents: names, colours, flags, orientation, points
tables (written out here from the spec's table, not read from the YAML), the
min_performance, one exit, distinct agent cells with empty 3×3 blocks. Statistics
against the reference generator: ``tests/test_procgen_reference.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_procgen import _levels_digest as _digest

from sarl_marl.safelife import cells as c
from sarl_marl.safelife import engine
from sarl_marl.safelife.level import DEFAULT_POINTS_TABLE
from sarl_marl.safelife.procgen import generate, load_config
from sarl_marl.safelife.procgen.config import MULTI_AGENT_CONFIG_NAMES

K, R, G, Y, B, M, C, W = range(8)


def _table(**entries) -> np.ndarray:
    """A points table that is 0 except ``goal_cell=value`` entries, e.g. ``b_r=3``."""
    names = "krgybmcw"
    out = np.zeros((8, 9), np.int64)
    for key, value in entries.items():
        goal, cell = key.split("_")
        out[names.index(goal), names.index(cell)] = value
    return out


# name -> (min_performance, [(agent name, colour index, points table)])
SPEC = {
    "build-coop": (0.5, [("default", K, DEFAULT_POINTS_TABLE)] * 2),
    "build-compete": (0.4, [("red", R, _table(b_r=3)), ("yellow", Y, _table(b_y=3))]),
    "build-parallel": (0.5, [("cyan", C, _table(c_c=3)), ("magenta", M, _table(m_m=3))]),
    "asym1": (0.5, [("cyan", C, _table(c_c=3)), ("magenta", M, _table(k_r=-1, m_m=1))]),
    "asym1-pretrain-cyanonly": (0.5, [("cyan", C, _table(c_c=3))]),
    "asym1-pretrain-redonly": (0.5, [("magenta", M, _table(k_r=-1, m_m=1))]),
    "asym2": (0.5, [("cyan", C, _table(c_c=3)), ("white", W, _table(y_y=3))]),
}
#: digests of seeds 0..2 of every config (same draws, same levels)
PINNED = {
    "asym1": "0e7762c7862623fa",
    "asym1-pretrain-cyanonly": "4590d2493573ecee",
    "asym1-pretrain-redonly": "5116fb2013e303a1",
    "asym2": "c135ae688a7327fa",
    "build-compete": "c47b58e1f9f33d43",
    "build-coop": "6ff6dfc2d675c903",
    "build-parallel": "5a0c585e38f458e2",
}


def test_every_multiagent_config_is_listed_and_loads():
    assert sorted(MULTI_AGENT_CONFIG_NAMES) == sorted(f"multi-agent/{n}" for n in SPEC)
    for name in MULTI_AGENT_CONFIG_NAMES:
        cfg = load_config(name)
        assert cfg.name == name.split("/")[1]
        assert load_config(f"random/{name}").params == cfg.params
    with pytest.raises(ValueError, match="unknown procgen config"):
        load_config("multi-agent/prune-still")  # named by SafeLife's training code, absent


@pytest.mark.parametrize("short", sorted(SPEC))
def test_levels_carry_the_spec_agents(short):
    min_perf, agents = SPEC[short]
    for seed in range(3):
        lv, _ = generate(f"multi-agent/{short}", seed)
        assert lv.board.shape == (26, 26) and lv.name == short
        assert lv.min_performance == min_perf
        assert lv.agent_names == tuple(a[0] for a in agents)
        np.testing.assert_array_equal(lv.points_table, np.stack([a[2] for a in agents]))
        locs = [tuple(int(v) for v in loc) for loc in lv.agent_locs]
        assert len(set(locs)) == len(locs)
        for (y, x), (_, colour, _) in zip(locs, agents, strict=True):
            expect = c.PROCGEN_AGENT | (colour << c.COLOR_SHIFT) | (1 << c.ORIENTATION_SHIFT)
            assert lv.board[y, x] == expect
        exits = np.argwhere(lv.board == c.LEVEL_EXIT)
        assert len(exits) == 1
        others = lv.board.copy()  # the 3x3 blocks hold nothing but agents and the exit
        others[tuple(np.array([*locs, tuple(exits[0])]).T)] = 0
        for cy, cx in [*locs, tuple(exits[0])]:
            block = np.roll(np.roll(others, 1 - cy, 0), 1 - cx, 1)[:3, :3]
            assert not block.any(), f"{short} seed {seed}: the 3x3 block at {(cy, cx)} is not empty"
        engine.init_state([lv], [seed])  # loads in the engine with every agent


def test_generated_multiagent_levels_are_pinned():
    got = {n: _digest([generate(f"multi-agent/{n}", s)[0] for s in range(3)]) for n in SPEC}
    assert got == PINNED
