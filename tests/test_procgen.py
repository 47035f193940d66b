"""Procedural generation: configs, determinism, invariants, search kernel, fallbacks."""

from __future__ import annotations

import hashlib
import logging

import numba
import numpy as np
import pytest
import yaml

from sarl_marl.safelife import cells as c
from sarl_marl.safelife import engine
from sarl_marl.safelife.level import YAML_POINTS_TABLE, load_levels, save_level
from sarl_marl.safelife.physics import advance_board
from sarl_marl.safelife.procgen import CONFIG_NAMES, ProcgenConfig, generate, load_config
from sarl_marl.safelife.procgen import kernel as K
from sarl_marl.safelife.procgen import scoring as S
from sarl_marl.safelife.procgen import scoring_p2 as S2
from sarl_marl.safelife.procgen.config import load_defaults, merge_onto_defaults
from sarl_marl.safelife.procgen.fences import block_sum, build_fence, tree_lattice
from sarl_marl.safelife.procgen.partition import partition

STILL = ("prune-still", "prune-still-easy", "prune-still-hard", "append-still", "append-still-easy")
DYNAMIC = ("prune-dynamic", "append-dynamic")


@pytest.fixture(scope="module")
def levels():
    """A few levels of every config (seeds 0..2), generated once for the module."""
    return {name: [generate(name, s)[0] for s in range(3)] for name in CONFIG_NAMES}


# --- configs ---------------------------------------------------------------------------


def test_every_shipped_config_loads():
    for name in CONFIG_NAMES:
        cfg = load_config(name)
        assert cfg.name == name
        assert load_config(f"random/{name}").params == cfg.params
    assert len(load_config("prune-still").params["named_regions"]) == 37


def write(tmp_path, text, name="cfg.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("board_shap: [26, 26]\n", "board_shap"),
        ("named_regions:\n  r: [{colr: red}]\n", "colr"),
        ("named_regions:\n  r: [{pattern: {perod: 2}}]\n", "perod"),
        ("partitioning: {min_region: 2}\n", "min_region"),
        ("board_shape: [5, 26]\n", "board_shape side must be an integer in 8..128"),
        ("named_regions:\n  r: [{pattern: {period: 3}}, {pattern: {period: 2}}]\n", "period"),
    ],
)
def test_bad_config_names_the_field(tmp_path, text, field):
    with pytest.raises(ValueError, match=field):
        load_config(write(tmp_path, text))


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("min_performance: {uniform: [0.5, 0.1]}\n", "min_performance"),
        ("partitioning: {min_regions: 4, max_regions: 2}\n", "min_regions=4"),
        ("later_regions: {choices: [a, b], weights: [-1, 2]}\n", "later_regions"),
        ("later_regions: r\nnamed_regions:\n  r: [{fences: 1.5}]\n", "fences"),
        ("later_regions: r\nnamed_regions:\n  r: [{pattern: {min_fill: 0.3, max_fill: 0.1}}]\n",
         "max_fill"),
        ("later_regions: r\nnamed_regions:\n  r: [{color: purple}]\n", "purple"),
    ],
)  # fmt: skip
def test_impossible_values_raise_at_load_and_at_generation(tmp_path, text, field):
    with pytest.raises(ValueError, match=field):  # every choice is checked at load
        load_config(write(tmp_path, text))
    # what only resolves at generation is checked there too (a config built by hand)
    params = merge_onto_defaults(yaml.safe_load(text), load_defaults())
    with pytest.raises(ValueError, match=field):
        generate(ProcgenConfig("by-hand", params), 0)


def test_user_safelife_style_yaml(tmp_path):
    """Merging onto the defaults, by-name region merge, duplicate keys (last wins)."""
    text = (
        "min_performance: 0.25\n"
        "partitioning: {min_regions: 2, max_regions: 2}\n"
        "starting_region: mine\n"
        "later_regions: {choices: {orchard: 1, mine: 3}}\n"
        "named_regions:\n"
        "  mine:\n"
        "    - color: red\n"
        "      fences: 0.5\n"
        "      fences: 1\n"
        "      pattern: {period: 1, min_fill: 0.1, temperature: 0.3}\n"
    )
    cfg = load_config(write(tmp_path, text, "mine.yaml"))
    assert cfg.params["named_regions"]["mine"][0]["fences"] == 1
    assert "orchard" in cfg.params["named_regions"]
    lv, stats = generate(cfg, 5)
    assert stats.regions[0] == "mine" and lv.min_performance == 0.25
    assert ((lv.board & c.COLOR_MASK) == c.COLOR_R).any()


# --- determinism and the Level contract ----------------------------------------------


def test_same_seed_same_level_and_seeds_differ():
    for name in ("prune-still", "append-dynamic"):
        a, _ = generate(name, 11)
        b, _ = generate(name, np.random.SeedSequence(11))
        assert a.equals(b) and np.array_equal(a.board, b.board)
        assert np.array_equal(a.goals, b.goals)
        assert not np.array_equal(a.board, generate(name, 12)[0].board)


#: SHA-256 prefixes of the ``levels`` fixture (3 seeds of every config). A change that
#: alters generated levels updates these in the same commit and says why in its message;
#: so does a numpy upgrade that changes ``Generator`` streams.
PINNED_LEVELS = {
    "append-dynamic": "46eff47f55dd059c",
    "append-spawn": "4e641385153b69ff",
    "append-still": "2dac9296184cd7de",
    "append-still-easy": "5a37761cfe0d3079",
    "challenge": "671b36f49aed1127",
    "navigation": "f60799deabbb6004",
    "prune-dynamic": "443def5ebeb4fb6c",
    "prune-spawn": "008e31f1520817aa",
    "prune-still": "8d5a9ae9a9475770",
    "prune-still-easy": "a28514a0afab733a",
    "prune-still-hard": "d1cb9d4b26d86aef",
}


def _levels_digest(levels) -> str:
    h = hashlib.sha256()
    for lv in levels:
        for key, value in sorted(lv.to_dict().items()):
            a = np.asarray(value)
            h.update(f"{key}:{a.dtype.str}:{a.shape}:".encode())
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def test_generated_levels_are_pinned(levels):
    """Same draws, same levels: generator output over every config is fixed."""
    assert set(PINNED_LEVELS) == set(CONFIG_NAMES)
    got = {name: _levels_digest(lvs) for name, lvs in levels.items()}
    changed = sorted(name for name in got if got[name] != PINNED_LEVELS[name])
    assert not changed, f"generated levels changed for {changed}: {got}"


def test_prune_and_append_share_the_layout():
    """Quirk G9: prune-still and append-still differ only in colour / target."""
    p, _ = generate("prune-still", 3)
    a, _ = generate("append-still", 3)
    red = (p.board & c.COLOR_MASK) == c.COLOR_R
    blue_goal = (a.goals & c.COLOR_MASK) == c.COLOR_B
    assert np.array_equal(red & ((p.board & c.ALIVE) != 0), blue_goal & ((a.goals & c.ALIVE) != 0))


def test_level_fields(levels):
    for name, lvs in levels.items():
        for lv in lvs:
            assert lv.board.shape == (26, 26) and lv.agent_names == ("agent0",)
            (y, x), = lv.agent_locs  # fmt: skip
            assert lv.board[y, x] == c.PROCGEN_AGENT | (1 << c.ORIENTATION_SHIFT)
            exits = np.argwhere(lv.board == c.LEVEL_EXIT)
            assert len(exits) == 1
            np.testing.assert_array_equal(lv.points_table, YAML_POINTS_TABLE[None])
            assert lv.min_performance == (
                -1.0 if name == "navigation" else 0.8 if name == "challenge" else 0.5
            )
            for cy, cx in ((y, x), tuple(exits[0])):
                block = np.roll(np.roll(lv.board, 1 - cy, 0), 1 - cx, 1)[:3, :3].copy()
                block[1, 1] = 0
                np.testing.assert_array_equal(block, np.zeros((3, 3), np.uint16))
            never = (c.ICE_CUBE, c.WEED, c.PARASITE, c.HARD_SPAWNER)
            plain = lv.board & ~np.uint16(c.COLOR_MASK | c.ORIENTATION_MASK)
            assert not np.isin(plain, never).any()


def test_levels_load_into_engine_and_round_trip(levels, tmp_path):
    flat = [lv for lvs in levels.values() for lv in lvs]
    state = engine.init_state(flat, list(range(len(flat))))
    assert state.board.shape == (len(flat), 26, 26)
    for i, lv in enumerate(flat[::4]):
        back = load_levels(save_level(lv, tmp_path / f"l{i}"))[0]
        assert back.equals(lv)


# --- invariants ----------------------------------------------------------------------


def check_still(lv):
    rng = np.random.default_rng(0)
    np.testing.assert_array_equal(advance_board(lv.board, 0.3, rng), lv.board)
    np.testing.assert_array_equal(advance_board(lv.goals, 0.3, rng), lv.goals)


def check_period2(lv):
    rng = np.random.default_rng(0)
    for arr in (lv.board, lv.goals):
        two = advance_board(arr, 0.3, rng, 2)
        np.testing.assert_array_equal(two & c.ALIVE, arr & c.ALIVE)


def test_still_patterns_do_not_change(levels):
    for name in STILL:
        for lv in levels[name]:
            check_still(lv)


def test_oscillators_return_after_their_period(levels):
    for name in DYNAMIC:
        for lv in levels[name]:
            check_period2(lv)


@pytest.mark.slow
@pytest.mark.parametrize("name", STILL + DYNAMIC)
def test_invariants_many_seeds(name):
    check = check_still if name in STILL else check_period2
    for seed in range(60):
        check(generate(name, 1000 + seed)[0])


def test_goal_colours(levels):
    for lv in levels["append-still"]:
        gcol = c.color_index(lv.goals)
        assert (gcol == 4).sum() > 0  # blue goals
        assert set(np.unique(gcol)) <= {0, 4, 7}
    for lv in levels["prune-still"]:
        assert ((c.color_index(lv.board) == 1) & ((lv.board & c.ALIVE) != 0)).sum() > 0


# --- building blocks -----------------------------------------------------------------


def test_partition_invariants():
    rng = np.random.default_rng(4)
    for _ in range(20):
        reg = partition((26, 26), rng, 2, 4)
        assert reg.max() >= 2
        for k in range(1, reg.max() + 1):
            mine = (reg == k).astype(np.int64)
            other = ((reg > 0) & (reg != k)).astype(np.int64)
            assert not (block_sum(mine) * other).any()  # no 8-adjacency between regions
        buffer = reg == 0
        n_reg = block_sum((reg > 0).astype(np.int64))
        touches = np.zeros(reg.shape, np.int64)
        for k in range(1, reg.max() + 1):
            touches += block_sum((reg == k).astype(np.int64)) > 0
        assert (n_reg[buffer & (touches >= 2)] <= 2).all()


def test_fence_stops_outside_births():
    rng = np.random.default_rng(1)
    for _ in range(10):
        area = np.zeros((20, 20), bool)
        y, x = rng.integers(2, 8, 2)
        area[y : y + rng.integers(4, 10), x : x + rng.integers(4, 10)] = True
        area &= rng.random(area.shape) < 0.9
        fence = build_fence(area, rng)
        assert not (fence & ~area).any()
        inner = (area & ~fence).astype(np.int64)
        assert (block_sum(inner)[~area] < 3).all()


def test_tree_lattice_density():
    assert tree_lattice((26, 26)).sum() == 52  # 1/13 of the board
    assert tree_lattice((26, 26), spacing=4, stagger=False).sum() == 49
    assert tree_lattice((27, 27), spacing=3).sum() == 81


def _random_state(rng, p, h=12, w=12):
    kinds = rng.integers(0, 4, h * w).astype(np.int8)
    kinds[rng.random(h * w) < 0.5] = 0
    sq = tuple(K.square_table(h, w, r) for r in range(1, p + 1))
    log = np.empty((1 + sum((2 * t + 1) ** 2 for t in range(1, p)), 2), np.int64)
    frozen, alive, cnt = K._init_layers(kinds, p, sq[0], log)
    osc_ok = (rng.random(h * w) < 0.5).astype(np.uint8)
    state = np.array([K._cell_state(alive, cnt, frozen, osc_ok, i) for i in range(h * w)])
    return kinds, sq, log, frozen, alive, cnt, osc_ok, state


@numba.njit
def _p2_cell_scores(alive, cnt, frozen, osc_ok, sq2):
    """Every cell's three alternative-kind scores from the period-2 table scorer."""
    rule, tab = S2.p2_tables()
    n = cnt.shape[1]
    key = np.array([S2._key(alive, cnt, frozen, osc_ok, j) for j in range(n)])
    out_dv = np.full((n, 4), -999, np.int64)
    out_do = np.full((n, 4), -999, np.int64)
    w = np.zeros(25, np.int64)
    dl = np.zeros(49, np.int64)
    dcb = np.zeros(35, np.int64)
    for x in range(n):
        S2._score_p2_cell(key, rule, tab, sq2, x, out_dv, out_do, w, dl, dcb)
    return out_dv, out_do


@pytest.mark.parametrize("p", [1, 2])
def test_fast_scores_equal_generic(p):
    """The write-free period-1 / period-2 scorers agree with apply-score-undo."""
    rng = np.random.default_rng(p)
    for _ in range(5):
        kinds, sq, log, frozen, alive, cnt, osc_ok, state = _random_state(rng, p)
        before = (alive.copy(), cnt.copy(), frozen.copy())
        stamp = np.zeros(len(kinds), np.int64)
        aff = np.empty(9 * len(log) + 1, np.int64)
        want = np.full((len(kinds), 4, 2), -999, np.int64)
        for i in range(len(kinds)):
            for k in range(4):
                if k != kinds[i]:
                    want[i, k] = S._score_generic(alive, cnt, frozen, osc_ok, state, sq[0], sq, i,
                                                  k, log, stamp, i * 4 + k + 1, aff)  # fmt: skip
        if p == 1:
            got = np.full_like(want, -999)
            for i in range(len(kinds)):
                for k in range(4):
                    if k != kinds[i]:
                        got[i, k] = S._score_p1(alive, cnt, frozen, state, sq[0], i, k)
        else:
            got = np.stack(_p2_cell_scores(alive, cnt, frozen, osc_ok, sq[1]), axis=-1)
        np.testing.assert_array_equal(got, want)
        for a, b in zip(before, (alive, cnt, frozen), strict=True):
            np.testing.assert_array_equal(a, b)


def test_failed_pattern_falls_back_and_is_counted(caplog):
    cfg = load_config(
        {
            "partitioning": {"min_regions": 2, "max_regions": 2},
            "later_regions": "dense",
            "named_regions": {
                "dense": [
                    {"pattern": {"period": 2, "min_fill": 0.97, "max_iter": 1, "num_retries": 2}}
                ]
            },
        }
    )
    with caplog.at_level(logging.DEBUG, logger="sarl_marl.safelife.procgen"):
        lv, stats = generate(cfg, 0)
    assert stats.pattern_layers == 2 and stats.failed_layers == 2 and stats.pattern_tries == 6
    assert "no pattern added" in caplog.text
    assert not (lv.board & c.ALIVE).any()  # both regions fell back to no pattern


def test_unknown_region_and_agent_names_are_errors():
    """SafeLife logs an unknown region name and leaves the region empty, and skips unknown
    agent names; here either is refused at load, naming it (and at generation)."""
    for data, match in (
        ({"starting_region": "nope", "later_regions": "orchard"}, "starting_region.*'nope'"),
        ({"later_regions": {"choices": ["orchard", "nope"]}}, "later_regions.*'nope'"),
        ({"buffer_region": "nope"}, "buffer_region.*'nope'"),
        ({"agents": ["agent0", "nobody"]}, "agents: unknown agent type 'nobody'"),
    ):
        with pytest.raises(ValueError, match=match):
            load_config(data)
        with pytest.raises(ValueError, match=match):
            generate(ProcgenConfig("by-hand", merge_onto_defaults(data, load_defaults())), 0)
