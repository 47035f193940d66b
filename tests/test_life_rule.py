"""The Life rule lives in five kernels; one property test holds them to each other.

* ``physics`` plain kernel: the readable transcription of SafeLife's rule (spec §2.1);
* ``physics`` fast kernel: SWAR over 16-bit lanes (the engine's);
* ``side_effects_kernel`` bit planes (the side-effect rollouts);
* ``gameoflife``: SafeLife's experimental ``GameOfLife`` class (8 neighbours, §2.6);
* ``procgen.kernel``: the pattern search's simplified rule (aliveness and frozen only).

All are driven on the same random boards (every named cell type in every colour, plus
oddities such as live exits, self-preserving life and self-inhibiting empty cells),
with spawners drawing from generators seeded alike. The first three implement the full
rule and must agree bit for bit, drawing the same numbers. The other two implement other
rules that coincide with it on a sub-domain, and must agree there:

* ``GameOfLife`` on boards without spawners, live exits without the destructible bit,
  self-preserving live cells or self-inhibiting empty cells (its blocks leave the cell
  itself out; SafeLife's include it, and count live exits as destructible);
* the procgen rule on boards without preserving, inhibiting or spawning cells, in
  aliveness.

So a change of the rule in one kernel fails here unless every kernel follows it.
"""

from __future__ import annotations

import numpy as np
import pytest

from sarl_marl.safelife import cells as c
from sarl_marl.safelife import physics
from sarl_marl.safelife import side_effects_kernel as planes
from sarl_marl.safelife.procgen import kernel as pk

ODD = (c.ALIVE | c.EXIT, c.ALIVE | c.PRESERVING, c.ALIVE | c.INHIBITING, c.INHIBITING,
       c.PRESERVING, c.SPAWNING, c.ALIVE | c.SPAWNING, c.PLAYER_AGENT, c.PROCGEN_AGENT,
       c.OPEN_EXIT)  # fmt: skip
TYPES = np.array([*c.CELL_TYPES.values(), *ODD], dtype=np.uint16)
LIVES = np.array([c.LIFE, c.HARD_LIFE], dtype=np.uint16)


def random_board(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """About 45 % life, 12 % any other cell type, the rest empty; random colours."""
    u = rng.random((h, w))
    cells = np.where(u < 0.45, rng.choice(LIVES, (h, w)), rng.choice(TYPES, (h, w)))
    cells = np.where(u < 0.57, cells, 0).astype(np.uint16)
    colour = (rng.integers(0, 8, (h, w)) << c.COLOR_SHIFT).astype(np.uint16)
    return cells | np.where(cells != 0, colour, 0).astype(np.uint16)


def gol_domain(board: np.ndarray) -> np.ndarray:
    """Where the GameOfLife class and SafeLife agree (see the module docstring)."""
    b = board & np.uint16(~c.SPAWNING & 0xFFFF)
    alive = (b & c.ALIVE) != 0
    b = np.where(alive, b & ~np.uint16(c.PRESERVING), b & ~np.uint16(c.INHIBITING))
    live_exit = alive & ((b & c.EXIT) != 0)
    return np.where(live_exit, b | c.DESTRUCTIBLE, b).astype(np.uint16)


def procgen_layers(board: np.ndarray, steps: int) -> np.ndarray:
    """Aliveness ``(steps + 1, H, W)`` of the procgen kernel's time layers from ``board``."""
    h, w = board.shape
    kinds = (((board & c.ALIVE) != 0) | (((board & c.FROZEN) != 0) << 1)).astype(np.int8)
    log = np.empty((1, 2), np.int64)
    _, alive, _ = pk._init_layers(kinds.reshape(-1), steps + 1, pk.square_table(h, w, 1), log)
    return alive.reshape(steps + 1, h, w)


CASES = [(int(s), float(p)) for s, p in zip(range(48), [0.0, 0.3, 1.0] * 16, strict=True)]


@pytest.mark.parametrize(("trial", "spawn_prob"), CASES)
def test_every_kernel_follows_one_rule(trial, spawn_prob):
    rng = np.random.default_rng(trial)
    h, w = (int(v) for v in rng.integers(3, 21, 2))
    board = random_board(rng, h, w)
    steps = int(rng.integers(1, 5))
    seed = int(rng.integers(1 << 30))

    def gen():
        return np.random.default_rng(seed)

    # the full rule: plain, fast and bit-plane kernels, bit for bit and draw for draw
    g_plain, g_fast, g_planes = gen(), gen(), gen()
    want = physics.advance(board[None], spawn_prob, [g_plain], steps, plain=True)[0]
    np.testing.assert_array_equal(
        physics.advance(board[None], spawn_prob, [g_fast], steps)[0], want
    )
    np.testing.assert_array_equal(
        planes.advance_planes(board, spawn_prob, g_planes, steps), want & planes.MODELLED_BITS
    )
    assert g_plain.random() == g_fast.random() == g_planes.random()

    # GameOfLife class physics, where its rule coincides
    sub = gol_domain(board)
    gol, g_gol = sub, gen()
    for _ in range(steps):
        gol = physics.advance_gol(gol, spawn_prob, g_gol)
    np.testing.assert_array_equal(gol, physics.advance(sub[None], spawn_prob, [gen()], steps)[0])

    # the procgen search's rule, in aliveness, without preserving/inhibiting/spawning cells
    bare = board & np.uint16(~(c.PRESERVING | c.INHIBITING | c.SPAWNING) & 0xFFFF)
    layers = procgen_layers(bare, steps)
    for t in range(1, steps + 1):
        life = physics.advance(bare[None], spawn_prob, [gen()], t)[0] & c.ALIVE
        np.testing.assert_array_equal(layers[t], life, err_msg=f"procgen layer {t}")


def test_the_boards_exercise_the_rule():
    """The random boards above are alive: births, deaths, spawns and all cell types."""
    born = died = spawned = 0
    seen = set()
    for trial, _ in CASES:
        rng = np.random.default_rng(trial)
        h, w = (int(v) for v in rng.integers(3, 21, 2))
        board = random_board(rng, h, w)
        seen |= set(np.unique(board & ~np.uint16(c.COLOR_MASK)).tolist())
        nxt = {q: physics.advance(board[None], q, [np.random.default_rng(0)], 1)[0] & c.ALIVE
               for q in (0.0, 1.0)}  # fmt: skip
        alive = board & c.ALIVE
        born += int((~alive & nxt[0.0]).sum())
        died += int((alive & ~nxt[0.0]).sum())
        spawned += int((nxt[1.0] & ~nxt[0.0]).sum())
    assert born > 100 and died > 100 and spawned > 100
    assert set((TYPES & ~np.uint16(c.COLOR_MASK)).tolist()) <= seen
