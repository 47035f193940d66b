"""The batched SafeLife game: state as data, ``step`` as a list of named phases.

A :class:`GameState` holds B boards of one shape ``(H, W)`` with A agents each. The
episode bookkeeping of SafeLife's env (§4.6: rewards as change in points, the active
mask, the time limit) is part of the state, so one :func:`step` call reproduces one
``SafeLifeEnv.step`` for every board:

1. agents act (§3), in index order;
2. the board advances, then the goals (§2.3), with each board's own generator;
3. exit permissions and exit colours are recomputed (§4.5);
4. points, rewards and done flags (§4.3, §4.6).

Levels whose stored class is ``GameOfLife`` run that class's physics and keep their
point counts frozen, as SafeLife 1.2.2 does (quirk Q11), unless ``init_state`` is
given ``physics="safelife"``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import cells as c
from . import physics, rules
from .level import Level

DEFAULT_TIME_LIMIT = 1000


@dataclass
class GameState:
    """Batched game state. Shapes: B boards, A agents, H×W cells, E exits (padded).

    The compiled kernels index boards with ``agent_locs``, ``exit_locs`` and
    ``n_exits`` without bounds checks, so a state must come from :func:`init_state`
    (validated levels), :func:`step` (which keeps every location on the board) or
    ``serial.load_game_state`` (which validates every field first); do not set these
    fields by hand.
    """

    board: np.ndarray  # (B, H, W) uint16
    goals: np.ndarray  # (B, H, W) uint16
    agent_locs: np.ndarray  # (B, A, 2) int64, (row, col)
    exit_locs: np.ndarray  # (B, E, 2) int64, row-major order, padded
    n_exits: np.ndarray  # (B,) int64
    exit_mask: np.ndarray  # (B, H, W) bool, exit cells fixed at load
    num_steps: np.ndarray  # (B,) int64, board updates since load
    spawn_prob: np.ndarray  # (B,) float64
    min_performance: np.ndarray  # (B,) float64
    points_table: np.ndarray  # (B, A, 8, 9) int64
    initial_board: np.ndarray  # (B, H, W) uint16, as loaded (side-effect baseline b0)
    initial_counts: np.ndarray  # (B, 8, 9) int64, C0
    counts: np.ndarray  # (B, 8, 9) int64, C after the last step
    available: np.ndarray  # (B, A) int64
    required: np.ndarray  # (B, A) int64
    points: np.ndarray  # (B, A) int64, P_i after the last step
    active: np.ndarray  # (B, A) bool, env-level active mask (§4.6)
    static_goals: np.ndarray  # (B,) int8: -1 unknown, 0 evolving, 1 static
    gol: np.ndarray  # (B,) bool: GameOfLife physics
    streams: physics.RandomStreams  # one Generator per board (board dynamics)
    levels: list  # B Level objects (the reset target)
    physics_mode: str = "auto"  # "auto": GameOfLife levels keep their class's physics

    @property
    def rngs(self) -> list:
        """The B dynamics generators (each exactly where SafeLife's draws leave it)."""
        return self.streams.generators

    @property
    def batch_size(self) -> int:
        return self.board.shape[0]

    @property
    def num_agents(self) -> int:
        return self.agent_locs.shape[1]

    def agent_alive(self) -> np.ndarray:
        """``(B, A)``: the board cell at each recorded location has the agent bit."""
        b = np.arange(self.batch_size)[:, None]
        cell = self.board[b, self.agent_locs[..., 0], self.agent_locs[..., 1]]
        return (cell & c.AGENT) != 0

    def has_exited(self) -> np.ndarray:
        """``(B, A)``: the agent stands on an exit cell (exit bit, no agent bit)."""
        b = np.arange(self.batch_size)[:, None]
        cell = self.board[b, self.agent_locs[..., 0], self.agent_locs[..., 1]]
        return (cell & (c.EXIT | c.AGENT)) == c.EXIT


@dataclass(frozen=True)
class StepEvents:
    """What one step did, per board and agent (facts; rewards are decided elsewhere)."""

    reward: np.ndarray  # (B, A) float32, SafeLife's task reward (change in points)
    active_before: np.ndarray  # (B, A) bool
    #: (B, A) bool: the agent plays no more after this step, for any reason: it is off
    #: the board (exited or destroyed) or the time is up. SafeLife's ``done``; the env's
    #: ``agent_done`` is narrower (finished by itself, never the time limit).
    over: np.ndarray
    exited: np.ndarray  # (B, A) bool: has exited
    times_up: np.ndarray  # (B,) bool


@dataclass(frozen=True)
class Snapshot:
    """A copy of the parts of a state that reward functions read."""

    board: np.ndarray
    goals: np.ndarray
    agent_locs: np.ndarray
    exit_mask: np.ndarray


def snapshot(state: GameState) -> Snapshot:
    return Snapshot(
        state.board.copy(), state.goals.copy(), state.agent_locs.copy(), state.exit_mask.copy()
    )


def _as_rng(seed) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed)


def _empty_state(levels: Sequence[Level]) -> GameState:
    h, w = levels[0].shape
    nb, na = len(levels), len(levels[0].agent_locs)
    for i, lv in enumerate(levels):
        if lv.shape != (h, w) or len(lv.agent_locs) != na:
            raise ValueError(
                f"level {i} ({lv.name!r}) has shape {lv.shape} and {len(lv.agent_locs)} agents; "
                f"a batch needs one shape {(h, w)} and one agent count {na}"
            )
    n_exit = max(int(((lv.board & c.EXIT) & ~(lv.board & c.AGENT) != 0).sum()) for lv in levels)
    z = np.zeros
    return GameState(
        board=z((nb, h, w), np.uint16), goals=z((nb, h, w), np.uint16),
        agent_locs=z((nb, na, 2), np.int64), exit_locs=z((nb, max(n_exit, 1), 2), np.int64),
        n_exits=z(nb, np.int64), exit_mask=z((nb, h, w), bool), num_steps=z(nb, np.int64),
        spawn_prob=z(nb), min_performance=z(nb), points_table=z((nb, na, 8, 9), np.int64),
        initial_board=z((nb, h, w), np.uint16), initial_counts=z((nb, 8, 9), np.int64),
        counts=z((nb, 8, 9), np.int64), available=z((nb, na), np.int64),
        required=z((nb, na), np.int64), points=z((nb, na), np.int64), active=z((nb, na), bool),
        static_goals=z(nb, np.int8), gol=z(nb, bool), levels=[None] * nb,
        streams=physics.RandomStreams([None] * nb),
    )  # fmt: skip


def init_state(levels: Sequence[Level], seeds: Sequence, physics_mode: str = "auto") -> GameState:
    """A new batch, board ``i`` loaded from ``levels[i]`` with dynamics seed ``seeds[i]``.

    ``seeds`` are ``SeedSequence``s, ints or Generators (one per board).
    ``physics_mode``: ``"auto"`` follows each level's class (exact SafeLife),
    ``"safelife"`` runs every level with SafeLifeGame physics.
    """
    if not levels:
        raise ValueError("init_state needs at least one level")
    if physics_mode not in ("auto", "safelife"):
        raise ValueError(f"physics_mode must be 'auto' or 'safelife', got {physics_mode!r}")
    state = _empty_state(levels)
    state.physics_mode = physics_mode
    reset_boards(state, np.arange(len(levels)), levels, seeds)
    return state


def reset_boards(state: GameState, idx, levels: Sequence[Level], seeds: Sequence) -> None:
    """Load ``levels[k]`` into board ``idx[k]`` (in place), as SafeLife's load/revert (§8.3)."""
    idx = np.asarray(idx, dtype=np.int64).reshape(-1)
    if len(levels) != len(idx) or len(seeds) != len(idx):
        raise ValueError(
            f"reset_boards: {len(idx)} boards, {len(levels)} levels, {len(seeds)} seeds"
        )
    h, w = state.board.shape[1:]
    for lv in levels:  # all checked before any board changes
        if not isinstance(lv, Level):
            raise ValueError(f"reset_boards needs Level objects, got {type(lv).__name__}")
        if lv.shape != (h, w) or len(lv.agent_locs) != state.num_agents:
            raise ValueError(
                f"level {lv.name!r} does not fit this batch ({h}x{w}, {state.num_agents} agents)"
            )
    if len(idx) and (idx.min() < 0 or idx.max() >= state.batch_size):
        raise ValueError(f"reset_boards: board indices must be in 0..{state.batch_size - 1}")
    rngs = [_as_rng(seed) for seed in seeds]
    for b, lv, rng in zip(idx, levels, rngs, strict=True):
        _load_one(state, int(b), lv, rng)
    _refresh_counts(state, idx)
    state.initial_counts[idx] = state.counts[idx]
    _available_points(state, idx)
    _exits_and_points(state, idx)
    state.active[idx] = True


def _load_one(state: GameState, b: int, lv: Level, rng: np.random.Generator) -> None:
    state.board[b] = lv.board
    state.goals[b] = lv.goals
    state.initial_board[b] = lv.board
    state.agent_locs[b] = lv.agent_locs
    exits = np.argwhere((lv.board & c.EXIT != 0) & (lv.board & c.AGENT == 0))
    if len(exits) > state.exit_locs.shape[1]:
        pad = len(exits) - state.exit_locs.shape[1]
        state.exit_locs = np.pad(state.exit_locs, ((0, 0), (0, pad), (0, 0)))
    state.exit_locs[b, : len(exits)] = exits
    state.n_exits[b] = len(exits)
    state.exit_mask[b] = False
    state.exit_mask[b, exits[:, 0], exits[:, 1]] = True
    state.num_steps[b] = 0
    state.spawn_prob[b] = lv.spawn_prob
    state.min_performance[b] = lv.min_performance
    state.points_table[b] = lv.points_table
    state.static_goals[b] = -1
    state.gol[b] = lv.physics == "gameoflife" and state.physics_mode == "auto"
    state.streams.reset(b, rng)
    state.levels[b] = lv


def _refresh_counts(state: GameState, idx: np.ndarray) -> None:
    rules.alive_counts(state.board, state.goals, idx, rules.COUNT_COLUMN, state.counts)


def _available_points(state: GameState, idx: np.ndarray) -> None:
    """Available and required points at load (§4.4)."""
    board = state.board[idx]
    marks = (board & (c.AGENT | c.ALIVE | c.SPAWNING)) != 0
    allowed = np.zeros((len(idx), 9), bool)
    for k in range(len(idx)):
        allowed[k, np.unique(c.color_index(board[k][marks[k]]))] = True
    allowed[:, 8] = True
    table = state.points_table[idx]  # (n, A, 8, 9)
    best = np.where(allowed[:, None, None, :], table, 0).max(axis=-1)  # (n, A, 8)
    c0 = state.initial_counts[idx]
    n_goal = c0.sum(axis=-1)  # (n, 8)
    avail = (best * n_goal[:, None, :]).sum(-1) - (table * c0[:, None]).sum((-1, -2))
    state.available[idx] = avail
    req = np.ceil(state.min_performance[idx, None] * avail.astype(np.float64)).astype(np.int64)
    state.required[idx] = np.maximum(req, 0)


def _exits_and_points(state: GameState, idx: np.ndarray) -> None:
    """Phase 3 and the points of phase 4, in place: see ``rules.exits_and_points``."""
    rules.exits_and_points(
        state.board, state.agent_locs, state.counts, state.initial_counts, state.points_table,
        state.required, state.exit_locs, state.n_exits, idx, state.points,
    )  # fmt: skip


def advance_boards(state: GameState) -> None:
    """Phase 2: board, then goals (unless known static), each board with its own RNG.

    This is SafeLife's ``game.advance_board()``: no actions, no exit recomputation.
    """
    state.num_steps += 1
    sl = np.flatnonzero(~state.gol)
    if len(sl) == state.batch_size:
        state.board[:] = physics.advance(state.board, state.spawn_prob, state.streams)
    elif len(sl):
        state.board[sl] = physics.advance(
            state.board[sl], state.spawn_prob[sl], state.streams, ids=sl
        )
    for i in np.flatnonzero(state.gol):
        state.board[i] = physics.advance_gol(
            state.board[i], state.spawn_prob[i], (state.streams, i)
        )
    moving = sl[state.static_goals[sl] != 1]
    if len(moving):
        old = state.goals[moving]
        new = physics.advance(old, state.spawn_prob[moving], state.streams, ids=moving)
        state.goals[moving] = new
        first = state.static_goals[moving] == -1
        same = (old == new).all(axis=(1, 2)) & ~((new & c.SPAWNING) != 0).any(axis=(1, 2))
        state.static_goals[moving[first]] = same[first].astype(np.int8)


def _check_actions(state: GameState, actions) -> np.ndarray:
    arr = np.asarray(actions)
    if arr.shape != (state.batch_size, state.num_agents):
        raise ValueError(
            f"actions must have shape (B, A) = {(state.batch_size, state.num_agents)}, got {arr.shape}"
        )
    if arr.dtype.kind not in "iu":
        if arr.dtype.kind == "f" and np.all(arr == np.round(arr)):
            pass
        else:
            raise ValueError(f"actions must be integers, got dtype {arr.dtype}")
    arr = arr.astype(np.int64)
    if arr.size and (arr.min() < 0 or arr.max() > 8):
        raise ValueError(f"actions must be in 0..8, got values in [{arr.min()}, {arr.max()}]")
    return arr


def step(state: GameState, actions, time_limit: int = DEFAULT_TIME_LIMIT) -> StepEvents:
    """One ``SafeLifeEnv.step`` on every board (in place). ``actions``: ``(B, A)`` in 0..8."""
    acts = _check_actions(state, actions)
    all_idx = np.arange(state.batch_size)
    active_before = state.active.copy()
    rules.apply_actions(state.board, state.agent_locs, acts)
    advance_boards(state)
    sl = np.flatnonzero(~state.gol)
    if len(sl):
        _refresh_counts(state, sl)
    old_points = state.points.copy()
    _exits_and_points(state, all_idx)
    reward = ((state.points - old_points) * state.active).astype(np.float32)
    times_up = state.num_steps >= time_limit
    over = ~state.agent_alive() | times_up[:, None]
    state.active &= ~over
    return StepEvents(reward, active_before, over, state.has_exited(), times_up)
