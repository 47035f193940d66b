"""Unit tests of the engine: Life patterns, each physics rule, each action, points, bad input.

Expected boards are written out in full and compared as whole arrays.
"""

import copy
import pickle

import numpy as np
import pytest

from sarl_marl.safelife import cells as c
from sarl_marl.safelife import engine, physics, rules
from sarl_marl.safelife.level import (
    DEFAULT_POINTS_TABLE,
    Level,
    load_levels,
    save_level,
    save_levels,
)
from sarl_marl.safelife.observe import observe

L = c.LIFE
RNG = np.random.default_rng


def grid(rows, mapping=None):
    mapping = {".": 0, "z": L, "#": c.WALL, "%": c.CRATE, "s": c.SPAWNER, "X": c.LEVEL_EXIT,
               "A": c.PLAYER_AGENT | (1 << 12), "+": c.FOUNTAIN, "!": c.PARASITE,
               "&": c.PLANT, "@": c.WEED, **(mapping or {})}  # fmt: skip
    return np.array([[mapping[ch] for ch in row] for row in rows], dtype=np.uint16)


def step_board(board, p=0.3, seed=0, n=1):
    return physics.advance_board(board, p, RNG(seed), n)


# --- Life patterns --------------------------------------------------------------------


def test_block_is_still():
    b = grid(["......", ".zz...", ".zz...", "......", "......"])
    assert np.array_equal(step_board(b, n=7), b)


def test_blinker_oscillates_with_period_two():
    b = grid([".....", "..z..", "..z..", "..z..", "....."])
    one = grid([".....", ".....", ".zzz.", ".....", "....."])
    assert np.array_equal(step_board(b), one)
    assert np.array_equal(step_board(b, n=2), b)


def test_glider_moves_and_wraps_around():
    b = grid([".z....", "..z...", "zzz...", "......", "......", "......"])
    # after 4 generations a glider moves one cell down and right
    assert np.array_equal(step_board(b, n=4), np.roll(np.roll(b, 1, 0), 1, 1))
    # 24 generations on a 6x6 torus: six cells each way = back home
    assert np.array_equal(step_board(b, n=24), b)


def test_wraparound_neighbours():
    b = np.zeros((5, 5), np.uint16)
    b[0, 0] = b[0, 4] = b[4, 0] = L  # three cells across the corner, wrapped
    out = step_board(b)
    expect = np.zeros_like(b)
    expect[0, 0] = expect[0, 4] = expect[4, 0] = expect[4, 4] = L
    assert np.array_equal(out, expect)


# --- physics rules ---------------------------------------------------------------------


def test_birth_colour_is_per_bit_majority_and_destructibility_vote():
    red, blue, hard = c.with_color(L, "red"), c.with_color(L, "blue"), c.HARD_LIFE
    b = np.zeros((5, 5), np.uint16)
    b[1, 1], b[1, 3], b[3, 2] = red, red, blue  # cell (2, 2) has exactly 3 parents
    assert step_board(b)[2, 2] == c.ALIVE | c.DESTRUCTIBLE | c.COLOR_R
    b[1, 1], b[1, 3] = hard, hard
    b[3, 2] = L
    assert step_board(b)[2, 2] == c.ALIVE  # two hardened parents -> hardened child


def test_frozen_and_preserving_and_inhibiting():
    b = np.zeros((6, 6), np.uint16)
    b[2, 2] = L  # lonely: would die
    b[2, 3] = c.FOUNTAIN  # preserving in its block
    out = step_board(b)
    assert out[2, 2] == L
    b = np.zeros((6, 6), np.uint16)
    b[1, 1], b[1, 3], b[3, 2] = L, L, L
    b[2, 2] = c.PARASITE & ~np.uint16(c.ALIVE)  # inhibiting blocks the birth on itself
    assert step_board(b)[2, 2] == b[2, 2]


def test_spawner_draws_once_per_eligible_cell_in_row_major_order():
    b = np.zeros((5, 5), np.uint16)
    b[2, 2] = c.with_color(c.SPAWNER, "yellow")
    eligible = [(y, x) for y in (1, 2, 3) for x in (1, 2, 3) if (y, x) != (2, 2)]
    u = RNG(7).random(len(eligible))
    expect = b.copy()
    for (y, x), ui in zip(eligible, u, strict=True):
        if ui < np.float32(0.5):
            expect[y, x] = c.ALIVE | c.DESTRUCTIBLE | c.COLOR_R | c.COLOR_G
    rng = RNG(7)
    assert np.array_equal(physics.advance_board(b, 0.5, rng), expect)
    assert rng.random() == RNG(7).random(len(eligible) + 1)[-1]  # exactly k draws


def test_batched_equals_one_board_at_a_time():
    rs = RNG(1)
    boards = rs.choice(np.array([0, 0, 0, L, L, c.SPAWNER, c.WALL], np.uint16), (8, 12, 10))
    seeds = [np.random.SeedSequence(i) for i in range(8)]
    batched = physics.advance(boards, 0.3, [RNG(s) for s in seeds], n_steps=5)
    single = [physics.advance_board(boards[i], 0.3, RNG(seeds[i]), 5) for i in range(8)]
    assert np.array_equal(batched, np.stack(single))


def test_gameoflife_physics_excludes_self():
    b = np.zeros((5, 5), np.uint16)
    b[1:4, 2] = c.ALIVE  # blinker of hard life: the classic B3/S23 rule on 8 neighbours
    out = physics.advance_gol(b, 0.0, RNG(0))
    expect = np.zeros_like(b)
    expect[2, 1:4] = c.ALIVE  # newborns have 3 hard parents -> hard; the centre survives
    assert np.array_equal(out, expect)
    b[1:4, 2] = L  # destructible parents -> destructible children
    expect[2, 1:4] = [L, L, L]
    assert np.array_equal(physics.advance_gol(b, 0.0, RNG(0)), expect)


# --- actions ------------------------------------------------------------------------------


def act(board, loc, action):
    boards = board[None].copy()
    locs = np.array([[loc]], dtype=np.int64)
    rules.apply_actions(boards, locs, np.array([[action]]))
    return boards[0], tuple(locs[0, 0])


AG = c.PLAYER_AGENT


def agent(d):
    return AG | (d << 12)


def test_move_and_orientation():
    b = grid([".....", "..A..", "....."])
    out, loc = act(b, (1, 2), 2)
    assert loc == (1, 3)
    assert np.array_equal(out, grid([".....", "...R.", "....."], {"R": agent(1)}))
    out, loc = act(b, (1, 2), 1)  # move up onto row 0
    assert loc == (0, 2) and out[0, 2] == agent(0) and out[1, 2] == 0


def test_blocked_move_still_turns():
    b = grid([".....", "..A#.", "....."])
    out, loc = act(b, (1, 2), 2)
    assert loc == (1, 2)
    assert np.array_equal(out, grid([".....", "..R#.", "....."], {"R": agent(1)}))


def test_push_and_pull_crate():
    b = grid([".......", ".%A%...", "......."])
    out, loc = act(b, (1, 2), 2)  # push right crate, pull left crate along
    assert loc == (1, 3)
    assert np.array_equal(out, grid([".......", "..%R%..", "......."], {"R": agent(1)}))


def test_push_into_exit_destroys_block():
    b = grid(["......", ".A%X..", "......"])
    out, loc = act(b, (1, 1), 2)
    assert loc == (1, 2) and out[1, 2] == agent(1) and out[1, 3] == c.LEVEL_EXIT


def test_toggle_creates_and_destroys_life():
    b = grid([".....", "..A..", "....."])
    out, loc = act(b, (1, 2), 6)
    assert loc == (1, 2) and out[1, 3] == L and out[1, 2] == agent(1)
    out2, _ = act(out, (1, 2), 6)
    assert out2[1, 3] == 0
    b = grid([".....", "..A#.", "....."])
    assert act(b, (1, 2), 6)[0][1, 3] == c.WALL  # walls are not destructible


def test_toggle_shoves_pushable():
    b = grid(["......", ".A@...", "......"])
    out, _ = act(b, (1, 1), 6)
    assert out[1, 2] == 0 and out[1, 3] == c.WEED


def test_exit_only_when_allowed():
    b = grid(["......", ".AX...", "......"])
    out, loc = act(b, (1, 1), 2)
    assert loc == (1, 1)  # no exit bit on the agent: blocked
    b[1, 1] |= c.EXIT
    out, loc = act(b, (1, 1), 2)
    assert loc == (1, 2) and out[1, 2] == c.LEVEL_EXIT and out[1, 1] == 0


def test_agent_destroys_other_agent_and_order_matters():
    b = grid(["......", ".AA...", "......"])
    boards = b[None].copy()
    locs = np.array([[[1, 1], [1, 2]]], dtype=np.int64)
    rules.apply_actions(boards, locs, np.array([[6, 2]]))
    # agent 0 destroys agent 1 first; agent 1 then has no agent bit and does nothing
    assert boards[0, 1, 2] == (agent(1) & ~(c.AGENT | c.DESTRUCTIBLE)) | c.FROZEN
    assert tuple(locs[0, 1]) == (1, 2)


# --- points, exits, episode ---------------------------------------------------------------


def small_level(rows, goals=None, **kw):
    b = grid(rows)
    loc = np.argwhere(b & c.AGENT)
    g = np.zeros_like(b) if goals is None else grid(goals, {"r": c.COLOR_R, "b": c.COLOR_B})
    return Level(b, g, loc, **kw)


def test_prune_reward_exit_opening_and_exit_bonus():
    # one red cell on no goal: -1 point; removing it earns 1 = required -> exit opens
    lv = small_level(["........", ".A......", "........", ".....X.."], min_performance=1.0)
    lv.board[1, 2] = c.with_color(c.FOUNTAIN | c.ALIVE | c.DESTRUCTIBLE, "red") & ~np.uint16(
        c.FROZEN
    )
    st = engine.init_state([lv], [0])
    assert st.points.tolist() == [[-1]] and st.available.tolist() == [[1]]
    assert st.required.tolist() == [[1]] and st.board[0, 3, 5] == c.LEVEL_EXIT
    ev = engine.step(st, [[6]])  # destroy the red cell
    assert ev.reward.tolist() == [[1.0]] and st.board[0, 3, 5] == c.OPEN_EXIT
    assert st.board[0, 1, 1] & c.EXIT
    for a in (3, 3, 2, 2, 2):
        ev = engine.step(st, [[a]])
    assert tuple(st.agent_locs[0, 0]) == (3, 4)
    ev = engine.step(st, [[2]])
    assert ev.reward.tolist() == [[1.0]]  # the +1 for exiting
    assert ev.over.all() and ev.exited.all() and not st.active.any()
    ev = engine.step(st, [[2]])  # stepping after done: zero reward, still done
    assert ev.reward.tolist() == [[0.0]] and ev.over.all()


def _two_agents(rows, **kw):
    b = grid(rows, {"A": c.PLAYER_AGENT})
    return Level(b, np.zeros_like(b), np.argwhere(b & c.AGENT), **kw)


def test_two_agents_entering_one_exit_both_score_the_exit_point():
    """The issue-18 repro: SafeLife reads every agent's cell before writing any."""
    lv = _two_agents([".....", ".....", ".AXA.", ".....", "....."], min_performance=-1)
    st = engine.init_state([lv], [0])
    ev = engine.step(st, [[2, 4]])
    assert ev.reward.tolist() == [[1.0, 1.0]] and st.points.tolist() == [[1, 1]]
    assert ev.exited.tolist() == [[True, True]] and ev.over.all()
    assert st.board[0, 2].tolist() == [0, 0, c.LEVEL_EXIT, 0, 0]


def test_destroyed_agent_carrying_its_exit_bit_scores_no_exit_point():
    lv = _two_agents(["X....", ".....", ".AA..", ".....", "....."], min_performance=-1)
    st = engine.init_state([lv], [0])
    assert st.board[0, 2, 2] & c.EXIT  # both may exit from the start
    ev = engine.step(st, [[6, 0]])  # agent 0 destroys agent 1
    assert st.board[0, 2, 2] == c.FROZEN | c.PRESERVING | c.INHIBITING  # exit bit cleared
    assert ev.reward.tolist() == [[0.0, 0.0]] and ev.over.tolist() == [[False, True]]
    assert not ev.exited.any()


def test_agents_sharing_a_cell_the_last_agents_exit_permission_wins():
    b = grid([".....", ".AX..", "....."], {"A": c.PLAYER_AGENT})
    b[0, 4] = c.with_color(c.LIFE, "red")  # one point to earn: -1 on no goal
    scoring, blind = DEFAULT_POINTS_TABLE, np.zeros((8, 9), np.int64)
    for tables, allowed in (((scoring, blind), [[1, 0]]), ((blind, scoring), [[0, 1]])):
        # agent 1's record points at agent 0's cell (a destroyed agent's cell re-entered)
        lv = Level(b, np.zeros_like(b), [[1, 1], [1, 1]], min_performance=0.5,
                   points_table=np.stack(tables))  # fmt: skip
        st = engine.init_state([lv], [0])
        assert st.required.tolist() == allowed  # the blind agent needs nothing: may exit
        # the cell keeps the exit bit iff agent 1 (written last) may exit
        assert bool(st.board[0, 1, 1] & c.EXIT) == (allowed == [[1, 0]])
        assert st.board[0, 1, 2] == c.OPEN_EXIT


def test_time_limit():
    lv = small_level(["....", ".A..", "....", "...."])
    st = engine.init_state([lv], [0])
    for _ in range(2):
        ev = engine.step(st, [[0]], time_limit=3)
        assert not ev.over.any()
    ev = engine.step(st, [[0]], time_limit=3)
    assert ev.over.all() and ev.times_up.all() and not ev.exited.any()


def test_observation_recentres_and_moves_exit_to_edge():
    lv = small_level(
        [".........."] + [".A........"] + ["..........", "....X....."] + [".........."] * 3
    )
    st = engine.init_state([lv], [0])
    words = observe(st, view_shape=(3, 3), channels=None)
    assert words.shape == (1, 1, 3, 3)
    assert words[0, 0, 1, 1] == st.board[0, 1, 1]
    assert (
        words[0, 0, 2, 2] == c.OPEN_EXIT
    )  # exit down-right, clipped to the corner (open: nothing required)
    planes = observe(st, view_shape=(3, 3), channels=(1, 8))
    assert planes[0, 0, :, :, 0].tolist() == [[0, 0, 0], [0, 1, 0], [0, 0, 0]]


def test_rendered_views_recentre_like_observations(levels_dir):
    """``render.recenter`` and the observation share one recentring rule (§5.2)."""
    from sarl_marl.safelife.render import recenter

    st = engine.init_state(load_levels(levels_dir / "navigation.npz")[:3], [0, 1, 2])
    for t in range(30):
        for view in ((25, 25), (7, 11), (40, 33)):
            words = observe(st, view_shape=view, channels=None)
            for b in range(3):
                exits = st.exit_locs[b, : st.n_exits[b]]
                drawn = recenter(st.board[b], st.agent_locs[b, 0], view, exits)
                np.testing.assert_array_equal(drawn, words[b, 0] & 0xFFFF)
        engine.step(st, np.full((3, 1), [2, 3, 1, 4, 6, 2][t % 6]))


@pytest.mark.parametrize("nc", [3, 8, 9, 12, 15, 16, 17, 19, 24, 25])
def test_plane_observations_equal_bits_of_the_word_view(levels_dir, nc):
    """Every channel layout (the 8-byte-store path for 9..24 channels, the byte path
    otherwise) equals the bits of the raw word view, exits included."""
    lv = load_levels(levels_dir / "append-spawn.npz")[:6]
    st = engine.init_state(lv, list(range(6)))
    for _ in range(3):
        engine.step(st, RNG(1).integers(0, 9, (6, 1)))
    channels = tuple(RNG(nc).choice(32, nc, replace=False).tolist())
    for view in [(25, 25), (15, 15), (3, 5)]:
        words = observe(st, view_shape=view, channels=None, remove_white_goals=False)
        want = ((words[..., None] >> np.array(channels, np.uint32)) & 1).astype(np.uint8)
        got = observe(st, view_shape=view, channels=channels, remove_white_goals=False)
        np.testing.assert_array_equal(got, want)
        strided = np.zeros((*want.shape[:-1], nc + 1), np.uint8)[..., :nc]  # not contiguous
        observe(st, view_shape=view, channels=channels, remove_white_goals=False, out=strided)
        np.testing.assert_array_equal(strided, want)


# --- level files and bad input ----------------------------------------------------------


def test_save_load_round_trip(tmp_path):
    lv = small_level(["....", ".A..", "...X", "...."], points_table=np.ones((8, 9), int))
    p = save_level(lv, tmp_path / "one")
    assert p.name == "one.npz" and load_levels(p)[0].equals(lv)
    q = save_levels([lv, lv.copy()], tmp_path / "many.npz")
    back = load_levels(q)
    assert len(back) == 2 and all(b.equals(lv) for b in back)


def test_malformed_and_truncated_files(tmp_path):
    lv = small_level(["....", ".A..", "...X", "...."])
    p = save_level(lv, tmp_path / "lv.npz")
    data = p.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="trunc.npz"):
        load_levels(tmp_path / "trunc.npz")
    np.savez(tmp_path / "noboard.npz", goals=np.zeros((4, 4), np.uint16))
    with pytest.raises(ValueError, match="board"):
        load_levels(tmp_path / "noboard.npz")
    with pytest.raises(ValueError, match="not found"):
        load_levels(tmp_path / "missing.npz")


def test_bad_boards():
    good = np.zeros((4, 4), np.uint16)
    with pytest.raises(ValueError, match="3x3"):
        Level(np.zeros((2, 4), np.uint16), np.zeros((2, 4), np.uint16), [])
    with pytest.raises(ValueError, match="bit 14"):
        Level(good | np.uint16(0x4000), good, [])
    with pytest.raises(ValueError, match="uint16"):
        Level(good.astype(np.float32) + 0.5, good, [])
    with pytest.raises(ValueError, match="uint16"):
        physics.advance(good.astype(np.int32)[None], 0.3, [RNG(0)])
    with pytest.raises(ValueError, match="spawn_prob"):
        Level(good, good, [], spawn_prob=1.5)


def test_bad_actions_leave_state_unchanged():
    lv = small_level(["....", ".A..", "....", "...."])
    st = engine.init_state([lv], [0])
    before = st.board.copy(), st.num_steps.copy()
    for bad in ([[9]], [[-1]], [1], [[1, 2]], [[1.5]]):
        with pytest.raises(ValueError, match="actions"):
            engine.step(st, bad)
    assert np.array_equal(st.board, before[0]) and np.array_equal(st.num_steps, before[1])


def test_bad_config_values():
    lv = small_level(["....", ".A..", "....", "...."])
    with pytest.raises(ValueError, match="physics_mode"):
        engine.init_state([lv], [0], physics_mode="conway")
    with pytest.raises(ValueError, match="view_shape"):
        observe(engine.init_state([lv], [0]), view_shape=(0, 5))
    other = small_level([".....", ".A...", ".....", "....."])
    with pytest.raises(ValueError, match="shape"):
        engine.init_state([lv, other], [0, 1])


@pytest.mark.parametrize("p", [0.0, 0.3, 1.0])
@pytest.mark.parametrize("shape", [(9, 11), (3, 3), (5, 6), (26, 26), (7, 30)])
def test_fast_kernel_equals_plain_kernel_and_draws_exactly(p, shape):
    rs = RNG(5)
    words = rs.integers(0, 1 << 16, (6, *shape)).astype(np.uint16) & np.uint16(0xBFFF)
    mix = rs.choice(np.array([0, 0, 0, L, L, 1, c.SPAWNER, 1688, c.WALL, c.PLANT], np.uint16),
                    (6, *shape))  # fmt: skip
    for boards in (words, mix):
        seeds = [np.random.SeedSequence(i) for i in range(6)]
        plain = physics.advance(boards, p, [RNG(s) for s in seeds], 4, plain=True)
        gens = [RNG(s) for s in seeds]
        fast = physics.advance(boards, p, gens, 4)
        streams = physics.RandomStreams([RNG(s) for s in seeds][::-1])
        rows = physics.advance(boards, p, streams, 4, ids=np.arange(6)[::-1])
        assert np.array_equal(plain, fast) and np.array_equal(plain, rows)
        # each generator is left exactly where one-at-a-time drawing leaves it
        refs = [RNG(s) for s in seeds]
        physics.advance(boards, p, refs, 4, plain=True)
        assert [g.random() for g in gens] == [r.random() for r in refs]


def test_streams_rebind_on_copy_and_refuse_missing_generators():
    streams = physics.RandomStreams([RNG(1), None])
    with pytest.raises(ValueError, match=r"boards \[1\] have no random generator"):
        physics.advance(np.zeros((2, 4, 4), np.uint16), 0.5, streams)
    board = np.full((1, 5, 5), c.SPAWNER, np.uint16)
    board[0, 1:4, 1:4] = 0
    before = streams.generators[0].bit_generator.state
    for clone in (copy.deepcopy(streams), pickle.loads(pickle.dumps(streams))):
        physics.advance(board, 0.5, clone)  # draws from the copy's generator only
        assert clone.generators[0].bit_generator.state != before
        assert streams.generators[0].bit_generator.state == before
