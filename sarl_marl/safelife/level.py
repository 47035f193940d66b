"""SafeLife level files: the ``Level`` record and ``.npz`` load / save (spec §8).

Reads single-level files (old format with ``agent_loc`` stored as (column, row) and
``orientation``, or new format with ``agent_locs``) and multi-level archives (a
structured ``levels`` array, one record per level). Writes the new format, atomically.
"""

from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._atomic import atomic_write
from . import cells as c

#: SafeLife's Python default points table (goal colour × cell colour + empty), §4.2.
DEFAULT_POINTS_TABLE = np.array(
    [
        [0, -1, 0, 0, 0, 0, 0, 0, 0],
        [-3, 3, -3, 0, -3, 0, -3, -3, 0],
        [0, -3, 5, 0, 0, 0, 3, 0, 0],
        [-3, 0, 0, 3, 0, 0, 0, 0, 0],
        [3, -3, 3, 0, 5, 3, 3, 3, 0],
        [-3, 3, -3, 0, -3, 5, -3, -3, 0],
        [3, -3, 3, 0, 3, 0, 5, 3, 0],
        [0, -1, 0, 0, 0, 0, 0, 0, 0],
    ],
    dtype=np.int64,
)
#: The procedural-generation (YAML) variant: blue goal / white cell is 0 (quirk Q17).
YAML_POINTS_TABLE = DEFAULT_POINTS_TABLE.copy()
YAML_POINTS_TABLE[4, 7] = 0

GAME_CLASS = "safelife.safelife_game.SafeLifeGame"
GOL_CLASS = "safelife.safelife_game.GameOfLife"


@dataclass(eq=False)
class Level:
    """One SafeLife level as stored on disk (the state a game is reset to).

    ``agent_locs`` is ``(A, 2)`` int64 in (row, col) order; ``points_table`` is
    ``(A, 8, 9)``. ``class_name`` keeps the stored class; :attr:`physics` says which
    update rule it resolves to (``"safelife"`` or ``"gameoflife"``).
    """

    board: np.ndarray
    goals: np.ndarray
    agent_locs: np.ndarray
    agent_names: tuple[str, ...] = ()
    spawn_prob: float = 0.3
    min_performance: float = -1.0
    points_table: np.ndarray | None = None
    class_name: str = GAME_CLASS
    name: str = ""
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.board = _check_board(self.board, "board")
        self.goals = _check_board(self.goals, "goals")
        if self.goals.shape != self.board.shape:
            raise ValueError(f"goals shape {self.goals.shape} != board shape {self.board.shape}")
        locs = np.asarray(self.agent_locs, dtype=np.int64).reshape(-1, 2)
        h, w = self.board.shape
        if locs.size and ((locs < 0).any() or (locs[:, 0] >= h).any() or (locs[:, 1] >= w).any()):
            raise ValueError(f"agent_locs {locs.tolist()} outside a {h}x{w} board")
        self.agent_locs = locs
        n = len(locs)
        names = tuple(str(s) for s in self.agent_names)
        self.agent_names = names if len(names) == n else tuple(f"agent{i}" for i in range(n))
        if self.points_table is None:
            self.points_table = np.repeat(DEFAULT_POINTS_TABLE[None], n, axis=0)
        table = np.asarray(self.points_table, dtype=np.int64)
        if table.shape[-2:] != (8, 9):
            raise ValueError(f"points_table must have shape (A, 8, 9), got {table.shape}")
        self.points_table = np.broadcast_to(table.reshape(-1, 8, 9), (n, 8, 9)).copy()
        self.spawn_prob = float(self.spawn_prob)
        self.min_performance = float(self.min_performance)
        if not np.isfinite(self.spawn_prob) or not 0.0 <= self.spawn_prob <= 1.0:
            raise ValueError(f"spawn_prob must be in [0, 1], got {self.spawn_prob}")

    @property
    def physics(self) -> str:
        return "gameoflife" if self.class_name.endswith("GameOfLife") else "safelife"

    @property
    def shape(self) -> tuple[int, int]:
        return self.board.shape

    def copy(self) -> Level:
        return Level(
            self.board.copy(), self.goals.copy(), self.agent_locs.copy(), self.agent_names,
            self.spawn_prob, self.min_performance, self.points_table.copy(), self.class_name,
            self.name, dict(self.extra),
        )  # fmt: skip

    def equals(self, other: Level) -> bool:
        """Exact equality of every stored field."""
        return (
            np.array_equal(self.board, other.board)
            and np.array_equal(self.goals, other.goals)
            and np.array_equal(self.agent_locs, other.agent_locs)
            and self.agent_names == other.agent_names
            and self.spawn_prob == other.spawn_prob
            and self.min_performance == other.min_performance
            and np.array_equal(self.points_table, other.points_table)
            and self.class_name == other.class_name
        )

    def to_dict(self) -> dict[str, np.ndarray]:
        """The new-format fields SafeLife writes (§8.4)."""
        return {
            "spawn_prob": np.float64(self.spawn_prob),
            "agent_locs": self.agent_locs.copy(),
            "agent_names": np.array(self.agent_names, dtype=str),
            "board": self.board.copy(),
            "class": np.array(self.class_name),
            "goals": self.goals.copy(),
            "points_table": self.points_table.copy(),
            "min_performance": np.float64(self.min_performance),
        }


def _check_board(arr, what: str) -> np.ndarray:
    arr = np.asarray(arr)
    if arr.ndim != 2 or arr.shape[0] < 3 or arr.shape[1] < 3:
        raise ValueError(f"{what} must be a 2-D array of at least 3x3, got shape {arr.shape}")
    if arr.dtype != np.uint16:
        if not np.issubdtype(arr.dtype, np.integer) or arr.min() < 0 or arr.max() > 0xFFFF:
            raise ValueError(f"{what} must hold uint16 cell values, got dtype {arr.dtype}")
        arr = arr.astype(np.uint16)
    if (arr & c.UNUSED_BIT).any():
        raise ValueError(f"{what} has cells with the unused bit 14 (0x4000) set")
    return np.array(arr, dtype=np.uint16, copy=True)


def _field(data, key, default=None):
    if key not in data:
        return default
    return data[key]


def level_from_record(data, name: str = "") -> Level:
    """Build a :class:`Level` from a mapping of stored fields (§8.3)."""
    try:
        if "board" not in data:
            raise ValueError("missing required field 'board'")
        board = np.array(data["board"])
        goals = np.array(_field(data, "goals", np.zeros_like(board)))
        if "agent_loc" in data:
            locs = np.asarray(data["agent_loc"], dtype=np.int64).reshape(2)[::-1].reshape(1, 2)
        elif "agent_locs" in data:
            locs = np.asarray(data["agent_locs"], dtype=np.int64).reshape(-1, 2)
        else:
            locs = np.zeros((0, 2), dtype=np.int64)
        names = _field(data, "agent_names")
        names = () if names is None else tuple(np.atleast_1d(names).tolist())
        if "orientation" in data:
            board = np.asarray(board, dtype=np.uint16).copy()
            orient = (int(data["orientation"]) & 3) << c.ORIENTATION_SHIFT
            for y, x in locs:
                if board[y, x] & c.AGENT:
                    board[y, x] = (board[y, x] & ~np.uint16(c.ORIENTATION_MASK)) | orient
        cls = _field(data, "class")
        cls = GAME_CLASS if cls is None else str(np.asarray(cls).item())
        table = _field(data, "points_table")
        return Level(
            board=board,
            goals=goals,
            agent_locs=locs,
            agent_names=names,
            spawn_prob=float(_field(data, "spawn_prob", 0.3)),
            min_performance=float(_field(data, "min_performance", -1.0)),
            points_table=None if table is None else np.asarray(table),
            class_name=_resolve_class(cls),
            name=str(name or _field(data, "name", "") or ""),
        )
    except (TypeError, IndexError, KeyError) as err:
        raise ValueError(f"malformed level record {name!r}: {err}") from err


def _resolve_class(cls: str) -> str:
    """SafeLife resolves unknown modules to ``safelife.safelife_game`` (§8.3)."""
    return GOL_CLASS if cls.rsplit(".", 1)[-1] == "GameOfLife" else GAME_CLASS


def load_levels(path: str | os.PathLike) -> list[Level]:
    """Load a SafeLife ``.npz`` file: one level, or every record of a ``levels`` archive."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"level file not found: {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            keys = set(data.files)
            if "levels" in keys:
                records = data["levels"]
                if records.dtype.names is None:
                    raise ValueError("'levels' is not a structured array")
                stem = path.with_suffix("")
                return [
                    level_from_record(
                        {k: rec[k] for k in records.dtype.names},
                        f"{stem}/{rec['name']}" if "name" in records.dtype.names else f"{stem}/{i}",
                    )
                    for i, rec in enumerate(records)
                ]
            return [level_from_record({k: data[k] for k in keys}, str(path))]
    except (OSError, zipfile.BadZipFile, EOFError, ValueError) as err:
        raise ValueError(f"malformed or truncated level file {path}: {err}") from err


def _npz_path(path) -> Path:
    path = Path(path)
    return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")


def save_level(level: Level, path: str | os.PathLike) -> Path:
    """Save one level in SafeLife's new single-level format (``.npz`` appended if missing)."""
    path = _npz_path(path)
    with atomic_write(path) as fh:
        np.savez_compressed(fh, **level.to_dict())
    return path


def save_levels(levels: list[Level], path: str | os.PathLike) -> Path:
    """Save levels as a multi-level archive: a structured ``levels`` array (§8.4)."""
    if not levels:
        raise ValueError("save_levels needs at least one level")
    dicts = [lv.to_dict() for lv in levels]
    first = dicts[0]
    for i, d in enumerate(dicts[1:], 1):
        for k, v in first.items():
            if np.shape(d[k]) != np.shape(v):
                raise ValueError(f"level {i}: field {k!r} shape {np.shape(d[k])} != {np.shape(v)}")
    names = [Path(lv.name).name or f"level-{i:03d}" for i, lv in enumerate(levels)]
    str_len = {k: max(len(str(x)) for d in dicts for x in np.atleast_1d(d[k])) for k in first
               if np.asarray(first[k]).dtype.kind == "U"}  # fmt: skip
    dtype = []
    for k, v in first.items():
        v = np.asarray(v)
        base = f"<U{max(str_len[k], 1)}" if k in str_len else v.dtype
        dtype.append((k, base, v.shape) if v.shape else (k, base))
    dtype.append(("name", f"<U{max(len(n) for n in names)}"))
    arr = np.zeros(len(levels), dtype=dtype)
    for i, (d, n) in enumerate(zip(dicts, names, strict=True)):
        for k, v in d.items():
            arr[i][k] = v
        arr[i]["name"] = n
    path = _npz_path(path)
    with atomic_write(path) as fh:
        np.savez_compressed(fh, levels=arr)
    return path
