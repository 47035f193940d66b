"""SafeLife level files: the ``Level`` record and ``.npz`` load / save (spec §8).

Reads single-level files (old format with ``agent_loc`` stored as (column, row) and
``orientation``, or new format with ``agent_locs``) and multi-level archives (a
structured ``levels`` array, one record per level). Writes the new format, atomically.

Every level is validated when it is built, whichever way it comes (file, record,
checkpoint, generator, code), so the engine's kernels only ever see levels that keep
their indices inside the board and their point sums exact. A bad value raises
``ValueError`` naming the field and the accepted range; nothing is coerced:

* ``board`` / ``goals``: integer cells in 0..65535 without bit 14, 3..:data:`MAX_BOARD_SIDE`
  per side, one shape;
* ``agent_locs``: integer (row, col) pairs inside the board, distinct, each on a cell with
  the agent bit;
* ``agent_names``: one per agent (or none: ``agent0``, ``agent1``, ...);
* ``spawn_prob`` in [0, 1]; ``min_performance`` (a fraction of the available points;
  negative: the exit is open from the start) in [-1, 1];
* ``points_table``: integers with ``|value| <=`` :data:`MAX_POINTS`, shape (8, 9) or
  (A, 8, 9);
* files: at most :data:`MAX_FILE_BYTES` of arrays (checked from the headers, before
  anything is read) and at least one level.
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

#: the largest board side (rows or columns) of a level
MAX_BOARD_SIDE = 1024
#: the largest magnitude of a points-table entry (keeps every points sum exact in int64)
MAX_POINTS = 10**6
#: the most array bytes a level file may hold (checked before anything is read)
MAX_FILE_BYTES = 2**28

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
        self.agent_locs = _check_locs(self.agent_locs, self.board)
        n = len(self.agent_locs)
        names = tuple(self.agent_names)
        if names and (len(names) != n or not all(isinstance(s, str) for s in names)):
            raise ValueError(f"agent_names must be {n} strings (one per agent), got {names!r}")
        self.agent_names = names or tuple(f"agent{i}" for i in range(n))
        self.points_table = check_points_table(self.points_table, n)
        self.spawn_prob = _number(self.spawn_prob, "spawn_prob", 0.0, 1.0)
        self.min_performance = _number(self.min_performance, "min_performance", -1.0, 1.0)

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
    if arr.ndim != 2 or not (3 <= min(arr.shape) and max(arr.shape) <= MAX_BOARD_SIDE):
        raise ValueError(
            f"{what} must be a 2-D array of 3x3 to {MAX_BOARD_SIDE}x{MAX_BOARD_SIDE} cells, "
            f"got shape {arr.shape}"
        )
    if arr.dtype != np.uint16:
        if arr.dtype.kind not in "iu":
            raise ValueError(
                f"{what} must hold integer (uint16) cell values, got dtype {arr.dtype}"
            )
        if arr.min() < 0 or arr.max() > 0xFFFF:
            raise ValueError(
                f"{what} cell values must be in 0..65535 (uint16), got [{arr.min()}, {arr.max()}]"
            )
    if (arr & c.UNUSED_BIT).any():
        raise ValueError(f"{what} has cells with the unused bit 14 (0x4000) set")
    return np.array(arr, dtype=np.uint16, copy=True)


def _int_array(value, what: str) -> np.ndarray:
    arr = np.asarray(value)
    if arr.size and arr.dtype.kind not in "iu":
        raise ValueError(f"{what} must hold integers, got dtype {arr.dtype}")
    if arr.size and arr.dtype == np.uint64 and arr.max() > np.iinfo(np.int64).max:
        raise ValueError(f"{what} has values beyond the int64 range")
    return arr.astype(np.int64)


def _check_locs(value, board: np.ndarray) -> np.ndarray:
    locs = _int_array(value, "agent_locs")
    if locs.size == 0:
        return np.zeros((0, 2), np.int64)
    if locs.ndim != 2 or locs.shape[1] != 2:
        raise ValueError(f"agent_locs must be (A, 2) (row, col) pairs, got shape {locs.shape}")
    h, w = board.shape
    if (locs < 0).any() or (locs[:, 0] >= h).any() or (locs[:, 1] >= w).any():
        raise ValueError(f"agent_locs {locs.tolist()} outside a {h}x{w} board")
    # two agents may share a cell, as in SafeLife game states where an agent walked onto a
    # destroyed agent's cell (its record still points there); SafeLife plays them alike
    cells = board[locs[:, 0], locs[:, 1]]
    if ((cells & c.AGENT) == 0).any():
        bad = locs[(cells & c.AGENT) == 0].tolist()
        raise ValueError(f"agent_locs {bad}: the board has no agent there (agent bit 0x2 unset)")
    return locs


def check_points_table(value, n: int) -> np.ndarray:
    """``(n, 8, 9)`` int64 from None (the default table), (8, 9), (1, 8, 9) or (n, 8, 9)."""
    if value is None:
        return np.repeat(DEFAULT_POINTS_TABLE[None], n, axis=0)
    table = _int_array(value, "points_table")
    if table.shape not in ((8, 9), (1, 8, 9), (n, 8, 9)):
        raise ValueError(f"points_table must have shape (8, 9) or ({n}, 8, 9), got {table.shape}")
    if table.size and (table.min() < -MAX_POINTS or table.max() > MAX_POINTS):
        raise ValueError(f"points_table entries must be in [-{MAX_POINTS}, {MAX_POINTS}]")
    return np.broadcast_to(table.reshape(-1, 8, 9), (n, 8, 9)).copy()


def _number(value, what: str, low: float, high: float) -> float:
    """A real number (int or float, not bool) in [low, high]."""
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value[()]
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.number):
        raise ValueError(f"{what} must be a number in [{low}, {high}], got {value!r}")
    if np.iscomplexobj(value) or not low <= float(value) <= high:  # NaN fails too
        raise ValueError(f"{what} must be a number in [{low}, {high}], got {value!r}")
    return float(value)


def _field(data, key, default=None):
    if key not in data:
        return default
    return data[key]


def level_from_record(data, name: str = "") -> Level:
    """Build a :class:`Level` from a mapping of stored fields (§8.3); ValueError if bad."""
    try:
        if "board" not in data:
            raise ValueError("missing required field 'board'")
        board = _check_board(data["board"], "board")
        goals = _field(data, "goals")
        goals = np.zeros_like(board) if goals is None else goals
        if "agent_loc" in data:
            loc = _int_array(data["agent_loc"], "agent_loc")
            if loc.shape != (2,):
                raise ValueError(f"agent_loc must be one (col, row) pair, got shape {loc.shape}")
            locs = loc[::-1].reshape(1, 2)
        elif "agent_locs" in data:
            locs = _int_array(data["agent_locs"], "agent_locs")
        else:
            locs = np.zeros((0, 2), dtype=np.int64)
        names = _field(data, "agent_names")
        names = () if names is None else tuple(np.atleast_1d(names).tolist())
        if "orientation" in data:
            orient = _int_array(data["orientation"], "orientation")
            if orient.shape != ():
                raise ValueError(f"orientation must be one integer, got shape {orient.shape}")
            board = _oriented(board, _check_locs(locs, board), int(orient))
        cls = _field(data, "class")
        if cls is not None and (np.asarray(cls).shape != () or np.asarray(cls).dtype.kind != "U"):
            raise ValueError(f"class must be one string (a class name), got {cls!r}")
        cls = GAME_CLASS if cls is None else str(np.asarray(cls).item())
        return Level(
            board=board,
            goals=goals,
            agent_locs=locs,
            agent_names=names,
            spawn_prob=_field(data, "spawn_prob", 0.3),
            min_performance=_field(data, "min_performance", -1.0),
            points_table=_field(data, "points_table"),
            class_name=_resolve_class(cls),
            name=str(name or _field(data, "name", "") or ""),
        )
    except (TypeError, IndexError, KeyError) as err:
        raise ValueError(f"malformed level record {name!r}: {err}") from err
    except ValueError as err:
        raise ValueError(f"level {name!r}: {err}" if name else str(err)) from err


def _oriented(board: np.ndarray, locs: np.ndarray, orientation: int) -> np.ndarray:
    """The old format's ``orientation`` (& 3) written into every agent cell (§8.3)."""
    board = board.copy()
    orient = np.uint16((orientation & 3) << c.ORIENTATION_SHIFT)
    for y, x in locs:
        board[y, x] = (board[y, x] & ~np.uint16(c.ORIENTATION_MASK)) | orient
    return board


def _resolve_class(cls: str) -> str:
    """SafeLife resolves unknown modules to ``safelife.safelife_game`` (§8.3)."""
    return GOL_CLASS if cls.rsplit(".", 1)[-1] == "GameOfLife" else GAME_CLASS


def load_levels(path: str | os.PathLike) -> list[Level]:
    """Load a SafeLife ``.npz`` file: one level, or every record of a ``levels`` archive.

    Any damage (truncation, bad compression, bad headers, arrays over
    :data:`MAX_FILE_BYTES`, no level at all, a bad field) raises ``ValueError`` naming the
    file.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"level file not found: {path}")
    try:
        _check_sizes(path)
        with np.load(path, allow_pickle=False) as data:
            keys = set(data.files)
            if "levels" in keys:
                return levels_from_archive(data["levels"], path.with_suffix(""))
            return [level_from_record({k: data[k] for k in keys}, str(path))]
    except Exception as err:  # numpy's and zipfile's readers raise many kinds on damage
        raise ValueError(f"malformed or truncated level file {path}: {err}") from err


def levels_from_archive(records: np.ndarray, stem: str | os.PathLike) -> list[Level]:
    """The levels of a ``levels`` archive's structured array; record ``k`` is named
    ``<stem>/<its name field>`` (``<stem>/<k>`` without one)."""
    if records.dtype.names is None or records.ndim != 1:
        raise ValueError("'levels' is not a 1-D structured array")
    if len(records) == 0:
        raise ValueError("the 'levels' archive holds no level")
    named = "name" in records.dtype.names
    return [
        level_from_record({k: rec[k] for k in records.dtype.names},
                          f"{stem}/{rec['name']}" if named else f"{stem}/{i}")
        for i, rec in enumerate(records)
    ]  # fmt: skip


def _check_sizes(path: Path) -> None:
    """Refuse a file whose array headers promise more than :data:`MAX_FILE_BYTES`."""
    total = 0
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            if not info.filename.endswith(".npy"):
                continue
            with zf.open(info) as fh:
                version = np.lib.format.read_magic(fh)
                read = {(1, 0): np.lib.format.read_array_header_1_0,
                        (2, 0): np.lib.format.read_array_header_2_0}.get(version)  # fmt: skip
                if read is None:
                    raise ValueError(f"{info.filename}: unsupported .npy version {version}")
                shape, _, dtype = read(fh)
            total += int(np.prod(shape, dtype=object)) * dtype.itemsize
            if total > MAX_FILE_BYTES:
                raise ValueError(f"its arrays hold over {MAX_FILE_BYTES} bytes (the limit)")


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
    arr = levels_array(levels)
    path = _npz_path(path)
    with atomic_write(path) as fh:
        np.savez_compressed(fh, levels=arr)
    return path


def levels_array(levels: list[Level]) -> np.ndarray:
    """The structured ``levels`` array of an archive: one record per level (§8.4)."""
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
    return arr
