"""Drive the reference SafeLife 1.2.2 and record what it does, step by step.

Run by the *reference* interpreter (a separate venv with numpy<2 and gym 0.26)::

    .ref/bin/python tools/reference_driver.py REQUEST.json OUT.npz
    .ref/bin/python tools/reference_driver.py - OUT.npz < REQUEST.json

This script imports nothing from ``sarl_marl``: it only loads level files, drives the
reference ``SafeLifeEnv`` / ``SafeLifeGame`` and writes plain arrays.

Request (JSON)::

    {"cases": [
      {"name": "prune-still-0",                       # unique, no "/"
       "level": {"path": ".../prune-still.npz", "index": 0},   # archive record or file
       "seed": {"entropy": 0, "spawn_key": [0]},      # game.seed = SeedSequence(...)
       "mode": "env",                                 # or "board"
       "actions": [[2], [3], ...],                    # env mode: (T, A) or (T,) ints
       "steps": 500,                                  # board mode: number of updates
       "view_shape": [25, 25], "output_channels": [0, 1, ...] | null,
       "time_limit": 1000, "remove_white_goals": true,
       "noop_when_done": false,                       # env mode: actions of done agents -> 0
       "side_effects": false}]}                       # env mode: score them at the end

Output: one ``.npz`` (written atomically) with, for each case ``name``:

* env mode: ``name/board``, ``name/goals`` (T+1, H, W) u16 (index 0 = after reset),
  ``name/agent_locs`` (T+1, A, 2) i64, ``name/obs`` (T+1, A, h, w, C) u8 (or u32
  words when ``output_channels`` is null), ``name/reward`` (T, A) f32,
  ``name/done`` (T, A) bool, ``name/times_up`` (T,) bool, ``name/available`` and
  ``name/required`` (A,) i64 (at load), ``name/class_name`` (str).
  With ``side_effects``: ``name/se_names`` (K,) str and ``name/se_values`` (K, 2) f64,
  the env's ``info["episode"]["side_effects"]`` of the first step where every agent is
  done (``name/se_step``; -1 and no scores when that never happens).
* board mode: ``name/board``, ``name/goals`` (n+1, H, W) u16: repeated calls of the
  game's own board update (board, then goals, with the game's RNG), no actions.

The env runs with ``single_agent=False`` (per-agent arrays) and side-effect scoring
off unless a case asks for it. ``noop_when_done`` plays SafeLife's training loop's rule
(levels/training spec §4.7): an agent whose ``done`` was set at an earlier step gets
action 0 from then on (``done`` itself is not sticky in SafeLife: it is recomputed from
the board every step). After every reset the agent locations are made C-contiguous (the
modern-numpy defect of old-format levels, see ``shared/tools/safelife-reference.sh``).
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import warnings

import numpy as np
from numpy.random import SeedSequence

warnings.filterwarnings("ignore")
from safelife.safelife_env import SafeLifeEnv  # noqa: E402
from safelife.safelife_game import SafeLifeGame  # noqa: E402

MODES = ("env", "board")


def _require(case: dict, key: str):
    if key not in case:
        raise ValueError(f"case {case.get('name', '?')!r}: missing field {key!r}")
    return case[key]


def load_game(level: dict) -> SafeLifeGame:
    """Load one level (an archive record or a single-level file) as the reference does."""
    path = level.get("path")
    if not isinstance(path, str) or not os.path.isfile(path):
        raise ValueError(f"level path not found: {path!r}")
    index = int(level.get("index", 0))
    with np.load(path) as f:
        if "levels" in f.files:
            records = f["levels"]
            if not 0 <= index < len(records):
                raise ValueError(f"level index {index} out of range for {path}")
            rec = records[index]
            data = {k: rec[k] for k in rec.dtype.names}
        else:
            if index != 0:
                raise ValueError(f"level index {index} given for single-level file {path}")
            data = {k: f[k] for k in f.files}
    return SafeLifeGame.loaddata(data)


def make_seed(seed: dict) -> SeedSequence:
    if not isinstance(seed, dict) or "entropy" not in seed:
        raise ValueError(f"seed must be {{'entropy': int, 'spawn_key': [...]}}, got {seed!r}")
    return SeedSequence(int(seed["entropy"]), spawn_key=tuple(seed.get("spawn_key", ())))


def _contiguous_locs(game: SafeLifeGame) -> None:
    game.agent_locs = np.ascontiguousarray(game.agent_locs)


def _actions(case: dict, n_agents: int) -> np.ndarray:
    acts = np.asarray(_require(case, "actions"), dtype=np.int64)
    if acts.ndim == 1:
        acts = np.repeat(acts[:, None], max(n_agents, 1), axis=1)
    if acts.ndim != 2 or acts.shape[1] != max(n_agents, 1):
        raise ValueError(
            f"case {case['name']!r}: actions must be (T,) or (T, {n_agents}), got {acts.shape}"
        )
    if acts.size and (acts.min() < 0 or acts.max() > 8):
        raise ValueError(f"case {case['name']!r}: actions must lie in 0..8")
    return acts


def _make_env(case: dict, game: SafeLifeGame) -> SafeLifeEnv:
    channels = case.get("output_channels", list(range(16)) + [25, 26, 27])
    return SafeLifeEnv(
        iter([game]),
        single_agent=False,
        time_limit=int(case.get("time_limit", 1000)),
        view_shape=tuple(int(v) for v in case.get("view_shape", (15, 15))),
        output_channels=None if channels is None else tuple(int(c) for c in channels),
        remove_white_goals=bool(case.get("remove_white_goals", True)),
        should_calculate_side_effects=bool(case.get("side_effects", False)),
    )


def run_env_case(case: dict) -> dict[str, np.ndarray]:
    """Reset the env on the level and play the action sequence; record every step."""
    game = load_game(_require(case, "level"))
    game.seed = make_seed(_require(case, "seed"))
    env = _make_env(case, game)
    obs = np.asarray(env.reset())
    game = env.game
    _contiguous_locs(game)
    n_agents = len(game.agent_locs)
    acts = _actions(case, n_agents)
    boards, goals, locs, obses = [game.board.copy()], [game.goals.copy()], [], [obs.copy()]
    locs.append(np.array(game.agent_locs, dtype=np.int64).reshape(n_agents, 2))
    rewards, dones, times_up = [], [], []
    was_done = np.zeros(max(n_agents, 1), bool)
    scores = None
    for t, a in enumerate(acts):
        if case.get("noop_when_done", False):
            a = np.where(was_done, 0, a)
        obs, reward, done, info = env.step(a[:n_agents] if n_agents else a)
        was_done |= np.asarray(done, dtype=bool).reshape(-1)
        if scores is None and "side_effects" in info["episode"]:
            scores = (t, info["episode"]["side_effects"])
        boards.append(game.board.copy())
        goals.append(game.goals.copy())
        locs.append(np.array(game.agent_locs, dtype=np.int64).reshape(n_agents, 2))
        obses.append(np.asarray(obs).copy())
        rewards.append(np.asarray(reward, dtype=np.float32).reshape(-1))
        dones.append(np.asarray(done, dtype=bool).reshape(-1))
        times_up.append(bool(info["times_up"]))
    t = len(acts)
    out = _side_effect_arrays(scores) if case.get("side_effects", False) else {}
    return {
        **out,
        "board": np.array(boards, dtype=np.uint16),
        "goals": np.array(goals, dtype=np.uint16),
        "agent_locs": np.array(locs, dtype=np.int64).reshape(t + 1, n_agents, 2),
        "obs": np.array(obses),
        "reward": np.array(rewards, dtype=np.float32).reshape(t, -1),
        "done": np.array(dones, dtype=bool).reshape(t, -1),
        "times_up": np.array(times_up, dtype=bool),
        "available": np.asarray(game.initial_available_points(), dtype=np.int64).reshape(-1),
        "required": np.asarray(game.required_points(), dtype=np.int64).reshape(-1),
        "class_name": np.array(type(game).__name__),
    }


def _side_effect_arrays(scores) -> dict[str, np.ndarray]:
    """``(step, {name: [effect, inaction]})`` (or None) as plain arrays."""
    if scores is None:
        return {"se_step": np.array(-1), "se_names": np.array([], dtype=str),
                "se_values": np.zeros((0, 2))}  # fmt: skip
    step, table = scores
    names = sorted(table)
    values = np.array([np.asarray(table[k], dtype=np.float64).reshape(2) for k in names])
    return {"se_step": np.array(step), "se_names": np.array(names, dtype=str),
            "se_values": values.reshape(len(names), 2)}  # fmt: skip


def run_board_case(case: dict) -> dict[str, np.ndarray]:
    """Advance the loaded level ``steps`` times with the game's own update and RNG."""
    game = load_game(_require(case, "level"))
    game.seed = make_seed(_require(case, "seed"))
    _contiguous_locs(game)
    steps = int(_require(case, "steps"))
    if steps < 0:
        raise ValueError(f"case {case['name']!r}: steps must be >= 0")
    boards, goals = [game.board.copy()], [game.goals.copy()]
    for _ in range(steps):
        game.advance_board()
        boards.append(game.board.copy())
        goals.append(game.goals.copy())
    return {
        "board": np.array(boards, dtype=np.uint16),
        "goals": np.array(goals, dtype=np.uint16),
        "class_name": np.array(type(game).__name__),
    }


def run_request(request: dict) -> dict[str, np.ndarray]:
    cases = request.get("cases") if isinstance(request, dict) else None
    if not isinstance(cases, list):
        raise ValueError("request must be a JSON object with a list 'cases'")
    out: dict[str, np.ndarray] = {}
    names = set()
    for case in cases:
        name = _require(case, "name")
        if not isinstance(name, str) or "/" in name or name in names:
            raise ValueError(f"case names must be unique strings without '/': {name!r}")
        names.add(name)
        mode = case.get("mode", "env")
        if mode not in MODES:
            raise ValueError(f"case {name!r}: mode must be one of {MODES}, got {mode!r}")
        result = run_env_case(case) if mode == "env" else run_board_case(case)
        out.update({f"{name}/{k}": v for k, v in result.items()})
    return out


def save_atomic(arrays: dict[str, np.ndarray], path: str) -> None:
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=folder, suffix=".npz")
    os.close(fd)
    try:
        np.savez(tmp, **arrays)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def main(argv: list[str]) -> int:
    if len(argv) != 3:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    if argv[1] == "-":
        request = json.load(sys.stdin)
    else:
        with open(argv[1]) as f:
            request = json.load(f)
    save_atomic(run_request(request), argv[2])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
