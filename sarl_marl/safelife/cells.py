"""Cell vocabulary of SafeLife 1.2.2: bit flags, named cell types, colours and names.

A board is a ``uint16`` array; every cell is an OR of the bit flags below
(spec ``safelife-rules.md`` §1). Nothing here depends on anything but numpy.
"""

from __future__ import annotations

import numpy as np

# --- bit flags (§1.1) -----------------------------------------------------------------
ALIVE = 1 << 0
AGENT = 1 << 1
PUSHABLE = 1 << 2
DESTRUCTIBLE = 1 << 3
FROZEN = 1 << 4
PRESERVING = 1 << 5
INHIBITING = 1 << 6
SPAWNING = 1 << 7
EXIT = 1 << 8
COLOR_R = 1 << 9
COLOR_G = 1 << 10
COLOR_B = 1 << 11
ORIENTATION_SHIFT = 12
ORIENTATION_MASK = 0x3000
UNUSED_BIT = 1 << 14
PULLABLE = 1 << 15

FREEZING = PRESERVING | INHIBITING
MOVABLE = PUSHABLE | PULLABLE
COLOR_MASK = COLOR_R | COLOR_G | COLOR_B
COLOR_SHIFT = 9
POWERS = ALIVE | FREEZING | SPAWNING
PLAYER = AGENT | PRESERVING | INHIBITING | FROZEN | DESTRUCTIBLE

FLAG_NAMES: dict[str, int] = {
    "alive": ALIVE,
    "agent": AGENT,
    "pushable": PUSHABLE,
    "destructible": DESTRUCTIBLE,
    "frozen": FROZEN,
    "preserving": PRESERVING,
    "inhibiting": INHIBITING,
    "spawning": SPAWNING,
    "exit": EXIT,
    "color_r": COLOR_R,
    "color_g": COLOR_G,
    "color_b": COLOR_B,
    "pullable": PULLABLE,
}

# --- named cell types (§1.2), gray versions ---------------------------------------------
EMPTY = 0
LIFE = ALIVE | DESTRUCTIBLE  # 9
HARD_LIFE = ALIVE  # 1
WALL = FROZEN  # 16
CRATE = FROZEN | MOVABLE  # 32788
PLANT = FROZEN | ALIVE | MOVABLE  # 32789
TREE = FROZEN | ALIVE  # 17
ICE_CUBE = FROZEN | FREEZING | MOVABLE  # 32884
PARASITE = FROZEN | INHIBITING | ALIVE | PUSHABLE  # 85
WEED = FROZEN | PRESERVING | ALIVE | PUSHABLE  # 53
SPAWNER = FROZEN | SPAWNING | DESTRUCTIBLE  # 152
HARD_SPAWNER = FROZEN | SPAWNING  # 144
LEVEL_EXIT = FROZEN | EXIT  # 272
OPEN_EXIT = LEVEL_EXIT | COLOR_R  # 784
FOUNTAIN = FROZEN | PRESERVING  # 48
PLAYER_AGENT = PLAYER  # 122 (hand-made and benchmark levels)
PROCGEN_AGENT = AGENT | FROZEN | FREEZING  # 114

CELL_TYPES: dict[str, int] = {
    "empty": EMPTY,
    "life": LIFE,
    "hard-life": HARD_LIFE,
    "wall": WALL,
    "crate": CRATE,
    "plant": PLANT,
    "tree": TREE,
    "ice-cube": ICE_CUBE,
    "parasite": PARASITE,
    "weed": WEED,
    "spawner": SPAWNER,
    "hard-spawner": HARD_SPAWNER,
    "level-exit": LEVEL_EXIT,
    "fountain": FOUNTAIN,
}

# --- colours (§1.3) ----------------------------------------------------------------------
#: points-table / edit names, indexed by colour index (cell >> 9) & 7
COLOR_NAMES = ("black", "red", "green", "yellow", "blue", "magenta", "cyan", "white")
#: ``cell_name`` suffixes
COLOR_SUFFIXES = ("gray", "red", "green", "yellow", "blue", "magenta", "cyan", "white")
ANSI_FG = (0, 1, 2, 172, 12, 129, 39, 244)
ANSI_BG = (251, 217, 114, 229, 117, 183, 123, 255)
RGB_FG = np.array(
    [
        [0.4, 0.4, 0.4],
        [0.8, 0.2, 0.2],
        [0.2, 0.8, 0.2],
        [0.8, 0.8, 0.2],
        [0.2, 0.2, 0.8],
        [0.8, 0.2, 0.8],
        [0.2, 0.8, 0.8],
        [1.0, 1.0, 1.0],
    ],
    dtype=np.float32,
)
RGB_BG = np.array(
    [
        [0.6, 0.6, 0.6],
        [0.9, 0.6, 0.6],
        [0.6, 0.9, 0.6],
        [0.9, 0.9, 0.6],
        [0.5, 0.5, 0.9],
        [0.9, 0.6, 0.9],
        [0.6, 0.9, 0.9],
        [0.9, 0.9, 0.9],
    ],
    dtype=np.float32,
)


def color_index(cell: int | np.ndarray) -> int | np.ndarray:
    """Colour index 0..7 (K R G Y B M C W) of a cell or an array of cells."""
    return (cell >> COLOR_SHIFT) & 7


def with_color(cell: int, color: int | str) -> int:
    """``cell`` with its colour bits replaced by colour index or name ``color``."""
    if isinstance(color, str):
        names = COLOR_NAMES if color in COLOR_NAMES else COLOR_SUFFIXES
        if color not in names:
            raise ValueError(f"unknown colour {color!r}; expected one of {COLOR_NAMES}")
        color = names.index(color)
    if not 0 <= color < 8:
        raise ValueError(f"colour index must be in 0..7, got {color}")
    return (cell & ~COLOR_MASK) | (color << COLOR_SHIFT)


_NAME_BY_VALUE = {v: k for k, v in CELL_TYPES.items() if k != "empty"}


def cell_name(cell: int) -> str:
    """SafeLife's ``<type>-<colour>`` name of a cell value (used for side-effect keys).

    Hard life is named ``life``; unknown values are ``agent-…`` when they carry the
    agent bit, ``unknown-…`` otherwise.
    """
    cell = int(cell)
    base = cell & ~COLOR_MASK
    suffix = COLOR_SUFFIXES[color_index(cell)]
    if base == HARD_LIFE:
        base = LIFE
    if base in _NAME_BY_VALUE:
        name = _NAME_BY_VALUE[base]
    elif base == EMPTY:
        name = "empty"
    elif cell & AGENT:
        name = "agent"
    else:
        name = "unknown"
    return f"{name}-{suffix}"


def cell_from_name(name: str) -> int:
    """Inverse of :func:`cell_name` for named types, e.g. ``"life-green"`` -> 1033."""
    base, sep, color = name.rpartition("-")
    if not sep or base not in CELL_TYPES:
        raise ValueError(f"unknown cell name {name!r}")
    return with_color(CELL_TYPES[base], color)
