"""Numba kernels for the agent rules: actions (§3), cell counts (§4.1), exits (§4.5).

Each kernel works in place on a batch of ``(B, H, W)`` boards; the engine calls them
in the order SafeLife's env does. Nothing here allocates per call.

The kernels do not check bounds: the locations and exit counts they index with come
only from validated paths (levels are checked when built, moves wrap around the board,
restored states pass ``serial.validate_game_state``). See ``engine.GameState``.
"""

from __future__ import annotations

import numba
import numpy as np

from . import cells as c

_AGENT, _PUSH, _PULL, _DEST, _FROZ = c.AGENT, c.PUSHABLE, c.PULLABLE, c.DESTRUCTIBLE, c.FROZEN
_ALIVE, _EXIT, _COLOR, _ORIENT = c.ALIVE, c.EXIT, c.COLOR_MASK, c.ORIENTATION_MASK
_COUNTED = c.DESTRUCTIBLE | c.PUSHABLE | c.PULLABLE
_DY = np.array([-1, 0, 1, 0], dtype=np.int64)
_DX = np.array([0, 1, 0, -1], dtype=np.int64)


@numba.njit(cache=True, nogil=True, _nrt=False)
def _one_action(board, locs, a, action):
    """Agent ``a`` of one board performs ``action`` (1..8), §3.2.

    ``locs[a]`` must be on the board (unchecked; see the module docstring): moves wrap,
    so a location that starts on the board stays there."""
    h, w = board.shape
    y0, x0 = locs[a, 0], locs[a, 1]
    p0 = board[y0, x0]
    if not p0 & _AGENT:
        return
    d = (action - 1) % 4
    dy, dx = _DY[d], _DX[d]
    y1, x1 = (y0 + dy) % h, (x0 + dx) % w
    y2, x2 = (y0 + 2 * dy) % h, (x0 + 2 * dx) % w
    y3, x3 = (y0 - dy) % h, (x0 - dx) % w
    p0 = (p0 & ~_ORIENT) | (d << 12)
    board[y0, x0] = p0
    p1 = board[y1, x1]
    if action >= 5:  # toggle
        if p1 == 0:
            board[y1, x1] = _ALIVE | _DEST | (p0 & _COLOR)
        elif p1 & _DEST and p1 & _AGENT:
            board[y1, x1] = (p1 & ~(_AGENT | _DEST)) | _FROZ
        elif p1 & _DEST:
            board[y1, x1] = 0
        elif p1 & _PUSH and not p0 & _PUSH:
            p2 = board[y2, x2]
            if p2 == 0:
                board[y2, x2] = p1
                board[y1, x1] = 0
            elif p2 & _EXIT:
                board[y1, x1] = 0
        return
    exit_move = False
    if p1 & _PUSH and not p0 & _PUSH:
        p2 = board[y2, x2]
        if p2 == 0:
            board[y2, x2] = p1
        elif not p2 & _EXIT:
            return
    elif p1 == 0:
        pass
    elif p0 & _EXIT and p1 & _EXIT and not p1 & _AGENT:
        exit_move = True
    else:
        return
    if not exit_move:
        board[y1, x1] = p0
    locs[a, 0] = y1
    locs[a, 1] = x1
    p3 = board[y3, x3]
    if not p0 & _PULL and p3 & _PULL:
        board[y0, x0] = p3
        board[y3, x3] = 0
    else:
        board[y0, x0] = 0


@numba.njit(cache=True, nogil=True, _nrt=False)
def apply_actions(boards, locs, actions):
    """Agents act in index order on each board; ``actions`` is ``(B, A)`` int."""
    for b in range(boards.shape[0]):
        for a in range(locs.shape[1]):
            if actions[b, a] != 0:
                _one_action(boards[b], locs[b], a, actions[b, a])


def _count_table() -> np.ndarray:
    """Column (0..7 colour if alive, 8 dead) of each cell value, or 9 if not counted."""
    v = np.arange(1 << 16)
    col = np.where(v & _ALIVE, (v >> 9) & 7, 8)
    return np.where((v & _FROZ != 0) & (v & _COUNTED == 0), 9, col).astype(np.uint8)


COUNT_COLUMN = _count_table()


def alive_counts(boards, goals, idx, table, out) -> None:
    """``out[b, g, c]`` for boards ``idx``: counted cells by goal colour g and column c (§4.1).

    Four interleaved accumulators (by column mod 4) keep neighbouring cells, which
    mostly fall in the same bin, from waiting on each other's increments.
    """
    _alive_counts(boards, goals, idx, table, out, np.zeros((4, 80), np.int64))


@numba.njit(cache=True, nogil=True, _nrt=False)
def _alive_counts(boards, goals, idx, table, out, acc):
    h, w = boards.shape[1:]
    for b in idx:
        acc[:] = 0
        for y in range(h):
            brow = boards[b, y]
            grow = goals[b, y]
            for x in range(w):
                acc[x & 3, ((grow[x] >> 9) & 7) * 10 + table[brow[x]]] += 1
        for g in range(8):
            for col in range(9):
                k = g * 10 + col
                out[b, g, col] = acc[0, k] + acc[1, k] + acc[2, k] + acc[3, k]


@numba.njit(cache=True, nogil=True, _nrt=False)
def exits_and_points(board, locs, counts, c0, table, required, exit_locs, n_exits, idx, points):
    """Exit permissions and exit cells (§4.5), then points ``P = Σ T·C + E`` (§4.3).

    Works in place on boards ``idx``; writes ``points[b, a]``. As SafeLife does (a
    vectorised gather and scatter), every agent's cell is read before any is written:
    each agent's new cell is its old cell with the exit bit set iff it may exit, and
    the cells are written in agent order (agents sharing a cell: the last one's
    wins). So two agents on one exit both keep their exit point. The points then
    read the exit bits *after* the exit cells are rewritten (a destroyed agent that
    carried its exit bit scores no exit point). Unchecked (see the module
    docstring): ``locs`` and ``exit_locs[b, :n_exits[b]]`` on the board, ``n_exits[b]``
    at most ``exit_locs.shape[1]``.
    """
    na = locs.shape[1]
    for b in idx:
        any_exit = False
        for a in range(na):  # new cells first; points[b, a] holds them until the end
            v = board[b, locs[b, a, 0], locs[b, a, 1]]
            earned = 1 if (v & (_EXIT | _AGENT)) == _EXIT else 0
            for g in range(8):
                for col in range(9):
                    earned += table[b, a, g, col] * (counts[b, g, col] - c0[b, g, col])
            can = (v & _AGENT) != 0 and max(earned, 0) >= required[b, a]
            points[b, a] = (v & ~_EXIT) | (_EXIT if can else 0)
            any_exit = any_exit or can
        for a in range(na):
            board[b, locs[b, a, 0], locs[b, a, 1]] = points[b, a]
        val = _FROZ | _EXIT | (c.COLOR_R if any_exit else 0)
        for e in range(n_exits[b]):
            board[b, exit_locs[b, e, 0], exit_locs[b, e, 1]] = val
        for a in range(na):
            v = board[b, locs[b, a, 0], locs[b, a, 1]]
            total = 1 if (v & (_EXIT | _AGENT)) == _EXIT else 0
            for g in range(8):
                for col in range(9):
                    total += table[b, a, g, col] * counts[b, g, col]
            points[b, a] = total
