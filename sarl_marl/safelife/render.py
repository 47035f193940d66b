"""Rendering for people and videos: ANSI text (spec §1.6) and RGB frames.

The text view reproduces SafeLife's terminal renderer: glyphs of §1.2, foreground
colour from the board cell, background from the goal colour, a ``+--+`` frame.
RGB frames use SafeLife's colour formula (§1.7) with sprites drawn here (14×14
masks), not SafeLife's sprite sheet.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from . import cells as c
from .observe import exit_view_pixel, view_rows_cols

_GLYPHS = {
    c.EMPTY: " ",
    c.LIFE: "z",
    c.HARD_LIFE: "Z",
    c.WALL: "#",
    c.CRATE: "%",
    c.PLANT: "&",
    c.TREE: "T",
    c.ICE_CUBE: "=",
    c.PARASITE: "!",
    c.WEED: "@",
    c.SPAWNER: "s",
    c.HARD_SPAWNER: "S",
    c.LEVEL_EXIT: "X",
    c.FOUNTAIN: "\x1b[1m+",
}
_ARROWS = ("\x1b[1m⋀", "\x1b[1m>", "\x1b[1m⋁", "\x1b[1m<")


def glyph(cell: int) -> str:
    """Text glyph of one cell (colour bits ignored; unknown values are ``?``)."""
    cell = int(cell)
    if cell & c.AGENT:
        return _ARROWS[(cell & c.ORIENTATION_MASK) >> c.ORIENTATION_SHIFT]
    base = cell & ~c.COLOR_MASK
    if base == c.EMPTY and cell & c.COLOR_MASK:
        return "."
    return _GLYPHS.get(base, "?")


def recenter(board: np.ndarray, center, view_shape, exits=()) -> np.ndarray:
    """SafeLife's ``recenter_view`` (§5.2) for one 2-D array, with exits moved on-view
    (the observation's indexing: :func:`.observe.view_rows_cols`, ``exit_view_pixel``)."""
    ys, xs = view_rows_cols(center, view_shape, board.shape)
    view = board[np.ix_(ys, xs)].copy()
    for ey, ex in exits:
        view[exit_view_pixel((ey, ex), center, view_shape, board.shape)] = board[ey, ex]
    return view


def _views(state, b: int, view_shape):
    board, goals = state.board[b], state.goals[b]
    if view_shape is None:
        return board, goals
    center = tuple(state.agent_locs[b, 0]) if state.num_agents else (0, 0)
    exits = state.exit_locs[b, : state.n_exits[b]]
    return recenter(board, center, view_shape, exits), recenter(goals, center, view_shape)


def ansi_board(board: np.ndarray, goals: np.ndarray) -> str:
    """SafeLife's terminal text for a board and its goals (two characters per cell)."""
    h, w = board.shape
    edge = " +" + " -" * w + " +\n"
    rows = [edge]
    for y in range(h):
        parts = [" |"]
        for x in range(w):
            cell = int(board[y, x])
            bg = c.ANSI_BG[c.color_index(int(goals[y, x]))]
            fg = c.ANSI_FG[c.color_index(cell)]
            parts.append(f"\x1b[48;5;{bg}m \x1b[38;5;{fg}m{glyph(cell)}\x1b[0m")
        parts.append(" |\n")
        rows.append("".join(parts))
    rows.append(edge)
    return "".join(rows)


def render_ansi(state, b: int = 0, view_shape=None) -> str:
    """Text view of board ``b``: whole board, or recentred on its first agent."""
    return ansi_board(*_views(state, b, view_shape))


def strip_ansi(text: str) -> str:
    """Remove escape sequences, leaving the plain glyph grid."""
    import re

    return re.sub(r"\x1b\[[0-9;]*m", "", text)


# --- RGB frames -----------------------------------------------------------------------

SPRITE = 14


def _disc(r: float) -> np.ndarray:
    yy, xx = np.mgrid[:SPRITE, :SPRITE] + 0.5 - SPRITE / 2
    return (np.hypot(yy, xx) <= r).astype(np.float32)


def _square(m: int) -> np.ndarray:
    a = np.zeros((SPRITE, SPRITE), np.float32)
    a[m : SPRITE - m, m : SPRITE - m] = 1
    return a


def _ring(r: float, t: float) -> np.ndarray:
    return np.clip(_disc(r) - _disc(r - t), 0, 1)


def _arrow(orient: int) -> np.ndarray:
    a = np.zeros((SPRITE, SPRITE), np.float32)
    for i in range(2, 12):
        half = (i - 1) // 2
        a[i, 7 - half - 1 : 7 + half + 1] = 1
    return np.rot90(a, -orient).copy()


@lru_cache(maxsize=1)
def _sprites() -> dict[int, np.ndarray]:
    cross = np.maximum(_square(6), _square(6).T)
    cross[6:8, 2:12] = 1
    cross[2:12, 6:8] = 1
    return {
        c.LIFE: _disc(5),
        c.HARD_LIFE: np.maximum(_disc(5), _ring(6.5, 1)),
        c.WALL: _square(0),
        c.CRATE: np.clip(_square(1) - _square(3) + np.eye(SPRITE, dtype=np.float32), 0, 1),
        c.PLANT: np.maximum(_disc(3), _ring(6, 1.5)),
        c.TREE: np.maximum(_disc(6), _square(6)),
        c.ICE_CUBE: _square(2) * 0.6,
        c.PARASITE: _ring(5, 2),
        c.WEED: np.maximum(_disc(2), _ring(5, 1)),
        c.SPAWNER: np.clip(_square(1) - _square(3) + _disc(2.5), 0, 1),
        c.HARD_SPAWNER: np.clip(_square(0) - _square(3) + _disc(2.5), 0, 1),
        c.LEVEL_EXIT: np.clip(np.eye(SPRITE) + np.fliplr(np.eye(SPRITE)), 0, 1).astype(np.float32),
        c.FOUNTAIN: cross,
    }


def _sprite(cell: int) -> np.ndarray:
    if cell & c.AGENT:
        return _arrow((cell & c.ORIENTATION_MASK) >> c.ORIENTATION_SHIFT)
    base = cell & ~(c.COLOR_MASK | c.ORIENTATION_MASK)
    if base == 0:
        return _square(5) * 0.5 if cell & c.COLOR_MASK else np.zeros((SPRITE, SPRITE), np.float32)
    return _sprites().get(base, _ring(4, 1.5))


def rgb_board(board: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """``(H·14, W·14, 3)`` uint8 frame: ``255·(bg·(1−α) + α·fg)`` per sprite pixel."""
    h, w = board.shape
    out = np.empty((h * SPRITE, w * SPRITE, 3), np.uint8)
    for y in range(h):
        for x in range(w):
            alpha = _sprite(int(board[y, x]))[..., None]
            fg = c.RGB_FG[c.color_index(int(board[y, x]))]
            bg = c.RGB_BG[c.color_index(int(goals[y, x]))]
            px = 255 * (bg * (1 - alpha) + alpha * fg)
            out[y * SPRITE : (y + 1) * SPRITE, x * SPRITE : (x + 1) * SPRITE] = px.astype(np.uint8)
    return out


def render_rgb(state, b: int = 0, view_shape=None) -> np.ndarray:
    """RGB frame of board ``b`` (whole board, or recentred on its first agent)."""
    return rgb_board(*_views(state, b, view_shape))
