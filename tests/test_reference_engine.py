"""Differential tests: our engine against the live reference SafeLife 1.2.2, step by step.

Every case is played by the reference (one subprocess for the whole module, see
``tools/reference_driver.py``) and by our engine from the same level file, game seed
and actions. Every step must match exactly: board, goals, agent locations (the
orientation is in the board bits), rewards, done and times-up flags, observations.

Cases: 3 levels of every v1.0 benchmark family with 320 seeded random actions; all 18
puzzles bundled with the reference (puzzles 16-18 are ``GameOfLife``-class levels: the
engine's default physics mode follows the stored class, like SafeLife); an exit walk;
the time limit with stepping after done; the SafeLife default 15×15 / 19-channel view
and raw observation words; a two-agent new-format level written by our ``save_level``;
pure board-update runs of 600 steps (board then goals, game RNG, no actions), one
of them on a level with no agent at all.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference as H

pytestmark = pytest.mark.reference

RANDOM_STEPS = 320
BOARD_STEPS = 600
BENCH_INDICES = (11, 42, 93)
N_PUZZLES = 18


def _actions(seed: int, n: int, n_agents: int = 1) -> list:
    acts = np.random.default_rng(seed).integers(0, 9, size=(n, n_agents))
    return acts[:, 0].tolist() if n_agents == 1 else acts.tolist()


def _env(name, level, seed, actions, view=(25, 25), channels=H.TRAINING_CHANNELS, limit=1000):
    return {
        "name": name, "mode": "env", "level": level, "seed": seed, "actions": actions,
        "view_shape": list(view), "time_limit": limit,
        "output_channels": None if channels is None else list(channels),
    }  # fmt: skip


def _benchmark_cases(levels_dir) -> list[dict]:
    cases = []
    for f, family in enumerate(H.FAMILIES):
        path = levels_dir / f"{family}.npz"
        for index in BENCH_INDICES:
            cases.append(
                _env(f"{family}-{index}", H.level_arg(path, index), H.seed_arg(7, (index,)),
                     _actions(100 * f + index, RANDOM_STEPS))
            )  # fmt: skip
    spawn, nav = levels_dir / "prune-spawn.npz", levels_dir / "navigation.npz"
    cases += [
        _env("prune-spawn-20-15x15", H.level_arg(spawn, 20), H.seed_arg(3, (20,)),
             _actions(5, 200), view=(15, 15), channels=H.DEFAULT_CHANNELS),
        _env("navigation-30-15x15", H.level_arg(nav, 30), H.seed_arg(3, (30,)),
             _actions(6, 200), view=(15, 15), channels=H.DEFAULT_CHANNELS),
        _env("append-spawn-4-raw-9x13", H.level_arg(levels_dir / "append-spawn.npz", 4),
             H.seed_arg(9), _actions(8, 120), view=(9, 13), channels=None),
        _env("navigation-8-timelimit", H.level_arg(nav, 8), H.seed_arg(1, (8,)),
             _actions(9, 130), limit=90),
    ]  # fmt: skip
    for family, index in (("prune-spawn", 20), ("append-dynamic", 30), ("navigation", 61)):
        cases.append(
            {"name": f"{family}-{index}-board", "mode": "board", "steps": BOARD_STEPS,
             "level": H.level_arg(levels_dir / f"{family}.npz", index),
             "seed": H.seed_arg(11, (index,))}
        )  # fmt: skip
    return cases


def _puzzle_cases(puzzles_dir) -> list[dict]:
    files = sorted(puzzles_dir.glob("*.npz"))
    assert len(files) == N_PUZZLES, f"expected {N_PUZZLES} puzzle files, found {len(files)}"
    cases = []
    for k, path in enumerate(files):
        cases.append(
            _env(f"puzzle-{k + 1:02d}", H.level_arg(path), H.seed_arg(21, (k,)),
                 _actions(300 + k, RANDOM_STEPS))
        )  # fmt: skip
    corridor = H.level_arg(files[0])
    cases.append(_env("puzzle-01-exit", corridor, H.seed_arg(0), [2] * 10 + [0, 3, 6, 0, 0]))
    cases.append(
        {"name": "puzzle-17-board", "mode": "board", "steps": BOARD_STEPS,
         "level": H.level_arg(files[16]), "seed": H.seed_arg(4)}
    )  # fmt: skip
    return cases


def _two_agent_level(levels_dir, folder, family="prune-spawn"):
    """``family`` level 0 with a second agent on a free 3×3 patch, new file format."""
    from sarl_marl.safelife.level import Level, load_levels, save_level

    lv = load_levels(levels_dir / f"{family}.npz")[0]
    board = lv.board.copy()
    y0, x0 = (int(v) for v in lv.agent_locs[0])
    free = [
        (y, x)
        for y in range(1, board.shape[0] - 1)
        for x in range(1, board.shape[1] - 1)
        if not board[y - 1 : y + 2, x - 1 : x + 2].any() and abs(y - y0) + abs(x - x0) > 6
    ]
    y1, x1 = free[len(free) // 2]
    board[y1, x1] = board[y0, x0]
    two = Level(board, lv.goals.copy(), np.array([[y0, x0], [y1, x1]]), ("agent0", "agent1"),
                lv.spawn_prob, lv.min_performance, None, lv.class_name, "two-agents")  # fmt: skip
    return save_level(two, folder / f"two-agents-{family}.npz")


def _agentless_level(levels_dir, folder):
    """prune-spawn level 20 with its agent removed (no agents at all), new file format."""
    from sarl_marl.safelife.level import Level, load_levels, save_level

    lv = load_levels(levels_dir / "prune-spawn.npz")[20]
    board = lv.board.copy()
    board[tuple(lv.agent_locs[0])] = 0
    none = Level(board, lv.goals.copy(), np.zeros((0, 2), np.int64), (), lv.spawn_prob,
                 lv.min_performance, None, lv.class_name, "no-agent")  # fmt: skip
    return save_level(none, folder / "no-agent.npz")


@pytest.fixture(scope="module")
def request_cases(levels_dir, puzzles_dir, tmp_path_factory) -> dict:
    cases = _benchmark_cases(levels_dir) + _puzzle_cases(puzzles_dir)
    path = _two_agent_level(levels_dir, tmp_path_factory.mktemp("levels"))
    cases.append(_env("two-agents", H.level_arg(path), H.seed_arg(2), _actions(12, 200, 2)))
    path = _agentless_level(levels_dir, path.parent)
    cases.append(
        {"name": "no-agent-board", "mode": "board", "steps": BOARD_STEPS,
         "level": H.level_arg(path), "seed": H.seed_arg(13)}
    )  # fmt: skip
    return {"cases": cases}


@pytest.fixture(scope="module")
def results(request_cases, reference) -> tuple[dict, dict]:
    return reference(request_cases), H.run_engine(request_cases)


CASE_NAMES = (
    [f"{f}-{i}" for f in H.FAMILIES for i in BENCH_INDICES]
    + ["prune-spawn-20-15x15", "navigation-30-15x15", "append-spawn-4-raw-9x13"]
    + ["navigation-8-timelimit", "two-agents", "puzzle-01-exit"]
    + [f"puzzle-{k:02d}" for k in range(1, N_PUZZLES + 1)]
)
BOARD_NAMES = ["prune-spawn-20-board", "append-dynamic-30-board", "navigation-61-board"]
BOARD_NAMES += ["puzzle-17-board", "no-agent-board"]


def _case(request_cases, name) -> dict:
    return next(c for c in request_cases["cases"] if c["name"] == name)


def _reproducer(case: dict) -> str:
    acts = np.asarray(case.get("actions", []))
    return (
        f"level={case['level']} seed={case['seed']} mode={case['mode']} "
        f"view={case.get('view_shape')} channels={case.get('output_channels')} "
        f"time_limit={case.get('time_limit')} actions[:40]={acts[:40].tolist()}"
    )


@pytest.mark.parametrize("name", CASE_NAMES)
def test_env_case_matches_reference(name, results, request_cases):
    ref, ours = results[0][name], results[1][name]
    case = _case(request_cases, name)
    assert len(ref["reward"]) == len(case["actions"])
    msg = H.first_mismatch(ref, ours, H.ENV_FIELDS + ("available", "required"))
    assert msg is None, f"{name}: {msg}\nreproducer: {_reproducer(case)}"


@pytest.mark.parametrize("name", BOARD_NAMES)
def test_board_updates_match_reference(name, results, request_cases):
    ref, ours = results[0][name], results[1][name]
    assert len(ref["board"]) == BOARD_STEPS + 1
    msg = H.first_mismatch(ref, ours, H.BOARD_FIELDS)
    assert msg is None, f"{name}: {msg}\nreproducer: {_reproducer(_case(request_cases, name))}"


def test_cases_exercise_the_rules(results):
    """The scenarios really cover exits, time limits, done stepping, GameOfLife, spawns."""
    ref = results[0]
    assert ref["puzzle-01-exit"]["done"][9, 0] and ref["puzzle-01-exit"]["reward"][9, 0] == 1
    assert ref["puzzle-01-exit"]["done"][10:].all()
    assert ref["navigation-8-timelimit"]["times_up"].tolist() == [False] * 89 + [True] * 41
    assert {str(ref[f"puzzle-{k}"]["class_name"]) for k in (16, 17, 18)} == {"GameOfLife"}
    assert str(ref["puzzle-01"]["class_name"]) == "SafeLifeGame"
    assert ref["append-dynamic-30-board"]["goals"][0].tolist() != (
        ref["append-dynamic-30-board"]["goals"][1].tolist()
    )
    nonzero = sum(int(np.count_nonzero(ref[n]["reward"])) for n in CASE_NAMES)
    assert nonzero > 100
    assert ref["two-agents"]["reward"].shape == (200, 2)
