"""Record the compact golden fixture ``tests/golden/reference_v1.npz`` from the reference.

    python tools/record_golden.py [--out tests/golden/reference_v1.npz]

Needs the reference SafeLife 1.2.2 venv (``.ref`` or ``$SAFELIFE_REF``; build it with
``../shared/tools/safelife-reference.sh .ref``) and the v1.0 benchmark archives
(``../shared/levels/safelife-v1.0`` or ``$SAFELIFE_LEVELS``). Re-record when the cases
below change or the level files do; the traces come from the reference alone, so
re-recording on an unchanged reference and levels gives the same traces (check with
``python -m pytest tests/test_golden.py``, which replays our engine on them).

The fixture lets ``tests/test_golden.py`` check the engine step by step where the
reference is absent. Per case it stores the exact inputs (level family and index,
game seed, actions, env settings, as JSON in ``cases``) and the reference's outputs:

* ``<name>/state_digest`` (T+1, 8) u8: SHA-256 prefix of board+goals bytes per step
  (index 0 = after reset); ``<name>/obs_digest`` the same for the observation;
* ``<name>/reward``, ``done``, ``times_up``, ``agent_locs``, ``available``, ``required``
  in full;
* ``<name>/ckpt_steps`` and the full ``ckpt_board`` / ``ckpt_goals`` / ``ckpt_obs`` at
  those steps (for readable diffs).

``provenance`` (JSON) says where the file came from: ``reference`` (SafeLife's version,
a SHA-256 over the reference package's source and data files, its compiled
extensions' SHA-256s, its numpy and Python versions: ``tests/reference.py``
``reference_identity``), ``command`` (this recorder's command line),
``driver_sha256`` (``tools/reference_driver.py``), ``recorder_numpy_version`` and
``levels_sha256`` (``{family: SHA-256}`` of each archive used, so a changed level file
is reported as such rather than as an engine mismatch).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shlex
import sys
from collections import deque
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]
import reference as H  # noqa: E402

from sarl_marl._atomic import atomic_write  # noqa: E402

RANDOM_STEPS = 300
BOARD_STEPS = 500
MOVES = {(-1, 0): 1, (0, 1): 2, (1, 0): 3, (0, -1): 4}


def random_actions(seed: int, n: int) -> list[int]:
    return np.random.default_rng(seed).integers(0, 9, size=n).tolist()


def plan_to_exit(board: np.ndarray, start: tuple[int, int]) -> list[int] | None:
    """Shortest 4-way path (toroidal) over empty cells from the agent to an exit cell."""
    h, w = board.shape
    exit_cells = (board & 0x100 != 0) & (board & 0x2 == 0)
    prev = {start: None}
    queue = deque([start])
    while queue:
        y, x = queue.popleft()
        if exit_cells[y, x]:
            path = []
            node = (y, x)
            while prev[node] is not None:
                node, act = prev[node]
                path.append(act)
            return path[::-1]
        for (dy, dx), act in MOVES.items():
            nxt = ((y + dy) % h, (x + dx) % w)
            if nxt not in prev and (board[nxt] == 0 or exit_cells[nxt]):
                prev[nxt] = ((y, x), act)
                queue.append(nxt)
    return None


def _case(name, family, index, seed, actions, view, channels, limit=1000) -> dict:
    return {
        "name": name, "family": family, "index": int(index), "mode": "env",
        "seed": H.seed_arg(*seed), "actions": [int(a) for a in actions],
        "view_shape": list(view), "output_channels": list(channels), "time_limit": int(limit),
    }  # fmt: skip


def golden_cases() -> list[dict]:
    """The recorded scenarios (inputs only)."""
    cases = []
    for f, family in enumerate(H.FAMILIES):
        for index in (0, 57):
            acts = random_actions(1000 * f + index, RANDOM_STEPS)
            cases.append(
                _case(f"{family}-{index}", family, index, (0, (index,)), acts, (25, 25),
                      H.TRAINING_CHANNELS)
            )  # fmt: skip
    for family, index in (("prune-spawn", 3), ("append-dynamic", 7)):
        acts = random_actions(77 + index, 200)
        cases.append(
            _case(f"{family}-{index}-15x15", family, index, (5, (index,)), acts, (15, 15),
                  H.DEFAULT_CHANNELS)
        )  # fmt: skip
    acts = random_actions(99, 150)
    cases.append(
        _case("navigation-5-timelimit", "navigation", 5, (0, (5,)), acts, (25, 25),
              H.TRAINING_CHANNELS, limit=100)
    )  # fmt: skip
    for family, index, steps in (
        ("prune-spawn", 0, BOARD_STEPS),
        ("append-dynamic", 0, BOARD_STEPS),
        ("navigation", 1, BOARD_STEPS),
    ):
        cases.append(
            {"name": f"{family}-{index}-board", "family": family, "index": index,
             "mode": "board", "seed": H.seed_arg(0, (index,)), "steps": steps}
        )  # fmt: skip
    return cases


def to_request(cases: list[dict], levels_dir: Path) -> dict:
    out = []
    for case in cases:
        c = {k: v for k, v in case.items() if k != "family"}
        c["level"] = H.level_arg(levels_dir / f"{case['family']}.npz", case["index"])
        out.append(c)
    return {"cases": out}


def exit_cases(levels_dir: Path, n_found: int = 2) -> list[dict]:
    """Navigation levels where an open-loop shortest path really reaches the exit."""
    from sarl_marl.safelife.level import load_levels

    levels = load_levels(levels_dir / "navigation.npz")
    candidates = []
    for index, lv in enumerate(levels[:40]):
        path = plan_to_exit(lv.board, tuple(int(v) for v in lv.agent_locs[0]))
        if path:
            candidates.append(
                _case(f"navigation-{index}-exit", "navigation", index, (0, (index,)),
                      path + [0] * 10 + [2, 6], (25, 25), H.TRAINING_CHANNELS)
            )  # fmt: skip
    result = H.run_reference(to_request(candidates, levels_dir))
    found = []
    for case in candidates:
        r = result[case["name"]]
        exit_step = len(case["actions"]) - 12
        if r["done"][exit_step - 1, 0] and r["reward"][exit_step - 1, 0] >= 1:
            found.append(case)
        if len(found) == n_found:
            break
    return found


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def provenance(cases: list[dict], levels_dir: Path, argv: list[str]) -> dict:
    """What recorded the fixture, with what, on which level files (module docstring)."""
    return {
        "reference": H.reference_identity(),
        "command": shlex.join(["python", "tools/record_golden.py", *argv]),
        "driver_sha256": _sha256(H.DRIVER),
        "recorder_numpy_version": np.__version__,
        "levels_sha256": {
            family: _sha256(levels_dir / f"{family}.npz")
            for family in sorted({c["family"] for c in cases})
        },
    }


def record(cases: list[dict], levels_dir: Path, argv: list[str]) -> dict[str, np.ndarray]:
    result = H.run_reference(to_request(cases, levels_dir))
    arrays: dict[str, np.ndarray] = {
        "cases": np.array(json.dumps(cases)),
        "provenance": np.array(json.dumps(provenance(cases, levels_dir, argv), sort_keys=True)),
    }
    for case in cases:
        r, name = result[case["name"]], case["name"]
        for key, value in H.step_digests(r).items():
            arrays[f"{name}/{key}"] = value
        t = len(r["board"]) - 1
        ckpt = np.array(sorted({0, t // 2, t}), dtype=np.int64)
        arrays[f"{name}/ckpt_steps"] = ckpt
        arrays[f"{name}/ckpt_board"] = r["board"][ckpt]
        arrays[f"{name}/ckpt_goals"] = r["goals"][ckpt]
        if case["mode"] == "env":
            arrays[f"{name}/ckpt_obs"] = r["obs"][ckpt]
            for key in ("reward", "done", "times_up", "agent_locs", "available", "required"):
                arrays[f"{name}/{key}"] = r[key]
    return arrays


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=REPO / "tests" / "golden" / "reference_v1.npz")
    args = parser.parse_args(argv)
    levels_dir = H.find_levels_dir()
    if levels_dir is None or H.reference_python() is None:
        print("needs the reference venv and the v1.0 levels", file=sys.stderr)
        return 2
    cases = golden_cases() + exit_cases(levels_dir)
    with atomic_write(args.out) as fh:
        np.savez_compressed(fh, **record(cases, levels_dir, argv))
    print(f"wrote {args.out} ({args.out.stat().st_size} bytes, {len(cases)} cases)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
