"""Bad input never reaches the kernels (issue 17): checkpoints, level files, configs, env
arguments. Each gets a ``ValueError`` naming the field (an ``error:`` line and exit 2 at the
CLI), nothing is coerced, and a refused call leaves the state as it was.

Candidates that could crash the process (a bad value reaching an unchecked kernel
segfaults) run in a child process (``tests/fuzz_child.py``), so that a crash fails the
test rather than the run; the rest run here.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sarl_marl.parallel_env import SafeLifeParallelEnv
from sarl_marl.safelife import cells as c
from sarl_marl.safelife import level_sets as ls
from sarl_marl.safelife.level import MAX_BOARD_SIDE, Level, load_levels
from sarl_marl.safelife.procgen import generate, load_config
from sarl_marl.vector import SafeLifeVectorEnv

ROOT = Path(__file__).resolve().parents[1]
V1 = ROOT / "sarl_marl" / "safelife" / "levels" / "v1.0" / "prune-still.npz"


def fuzz(mode: str, examples: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, str(ROOT / "tests" / "fuzz_child.py"), mode,
                           str(examples)], env=env, capture_output=True, text=True,
                          timeout=900, check=False)  # fmt: skip
    assert proc.returncode == 0, f"the fuzz child died ({proc.returncode}): {proc.stderr[-3000:]}"
    result = json.loads(proc.stdout)
    assert not result["failures"], result["failures"][:5]
    return result


def corridor(**kw) -> Level:
    board = np.zeros((5, 7), np.uint16)
    board[2, 1] = c.PLAYER_AGENT
    board[2, 5] = c.LEVEL_EXIT
    return Level(board, np.zeros_like(board), [(2, 1)], **kw)


def record(**changes) -> dict:
    """The first v1.0 prune-still record (old format), with ``changes``."""
    with np.load(V1) as data:
        rec = data["levels"][0]
        out = {k: np.asarray(rec[k]) for k in rec.dtype.names if k != "name"}
    return {**out, **changes}


def saved(tmp_path: Path, rec: dict, name: str = "lv.npz") -> Path:
    path = tmp_path / name
    np.savez(path, **rec)
    return path


# --- 1. crafted checkpoints -------------------------------------------------------------------


def test_every_field_of_a_state_dict_mutated_gives_a_value_error_or_plays():
    """Every field of a real ParallelEnv state_dict in turn (deleted, other types, dtypes,
    shapes, extreme values), then random (hypothesis) mutations: a ValueError naming the
    field with the env unchanged, or a state that plays. In a child process."""
    result = fuzz("state", 60)
    assert result["checked"] > 1000 and result["accepted"] > 100


@pytest.mark.slow
def test_state_dict_fuzz_campaign():
    fuzz("state", 1500)


def test_the_issues_repro_is_a_value_error_and_changes_nothing():
    """agent_locs = 10**6 wrote a chosen value at a chosen offset (SIGSEGV); now it is
    refused before anything is restored (validated first: the kernels never see it)."""
    env = SafeLifeParallelEnv(seed=0)
    env.reset(seed=0)
    before = env.state().copy()
    for key, value in (("agent_locs", 10**6), ("exit_locs", -(10**6)), ("n_exits", 50)):
        sd = env.state_dict()
        sd["game"][key][...] = value
        with pytest.raises(ValueError, match=key):
            env.load_state_dict(sd)
        assert np.array_equal(env.state(), before)
    sd = env.state_dict()
    del sd["shaping"]  # a late key missing: nothing restored before the check
    sd["game"]["board"][:] = 0
    with pytest.raises(ValueError, match="shaping"):
        env.load_state_dict(sd)
    assert np.array_equal(env.state(), before)
    env.step({"task": 1, "safe": 1})


def test_engine_restore_validates_before_it_writes():
    """serial.load_game_state (the engine's restore, for any env built on it) checks every
    field first: a crafted one is refused and the state stays as it was."""
    from sarl_marl.safelife import engine, serial

    st = engine.init_state([corridor(), corridor()], [0, 1])
    engine.step(st, [[2], [0]])
    before = serial.game_state_dict(st)
    for key, value in (("agent_locs", -1), ("exit_locs", 7), ("n_exits", 2), ("num_steps", -1),
                       ("board", 0x4000), ("spawn_prob", np.nan), ("level_index", 5)):  # fmt: skip
        data = serial.game_state_dict(st)
        data[key][...] = value
        with pytest.raises(ValueError, match=key):
            serial.load_game_state(st, data, max_steps=1000)
        now = serial.game_state_dict(st)
        assert all(np.array_equal(now[k], before[k]) for k in serial._STATE_ARRAYS)
    data = serial.game_state_dict(st)
    data["num_steps"][...] = 5
    with pytest.raises(ValueError, match="num_steps"):  # past the env's time limit
        serial.load_game_state(st, data, max_steps=3)
    serial.load_game_state(st, before)
    engine.step(st, [[2], [2]])


def test_crafted_checkpoint_through_the_cli_is_an_error_line(tmp_path):
    from sarl_marl.trainers.checkpoint import save_checkpoint
    from sarl_marl.trainers.config import TrainConfig
    from sarl_marl.trainers.sarl import Trainer

    cfg = TrainConfig(method="ppo", envs=1, steps_per_env=4, steps=8, dense_width=8,
                      tensorboard=False, progress=False)  # fmt: skip
    state = Trainer(cfg).state_dict()
    state["lanes"][0]["env"]["game"]["agent_locs"][...] = 10**6
    path = save_checkpoint(tmp_path / "crafted.pt", state)
    proc = subprocess.run([sys.executable, "-m", "sarl_marl.train", "--resume", str(path)],
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True,
                          text=True, timeout=300, check=False)  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().startswith("error: env state: game state.agent_locs")
    assert "Traceback" not in proc.stderr


# --- 2. level files -----------------------------------------------------------------------------


@pytest.mark.parametrize("value", [70000, -65536, 16.9, np.nan])
@pytest.mark.parametrize("fmt", ["old", "new"])
def test_boards_are_validated_in_both_formats(tmp_path, value, fmt):
    rec = record()
    board = rec["board"].astype(np.float64 if isinstance(value, float) else np.int64)
    board[0, 0] = value
    if fmt == "new":
        rec = {"board": board, "goals": rec["goals"], "agent_locs": rec["agent_loc"][None, ::-1]}
    else:
        rec["board"] = board
    with pytest.raises(ValueError, match="board"):
        load_levels(saved(tmp_path, rec))


def test_agent_locations_must_be_agents(tmp_path):
    rec = record()
    board = rec["board"]
    y, x = rec["agent_loc"][::-1]
    wall = np.argwhere(board == c.WALL)[0]
    empty = np.argwhere(board == 0)[0]
    for loc in (wall, empty):
        bad = record(agent_loc=np.array(loc[::-1]))
        with pytest.raises(ValueError, match="no agent there"):
            load_levels(saved(tmp_path, bad))
    no_bit = board.copy()
    no_bit[y, x] &= ~np.uint16(c.AGENT)
    with pytest.raises(ValueError, match="agent_locs"):
        load_levels(saved(tmp_path, record(board=no_bit)))
    # two agent records on one agent cell are allowed: SafeLife game states have them
    # (an agent on a destroyed agent's cell) and play them alike (tests/test_engine_rules.py)
    assert len(Level(board, board * 0, [(y, x), (y, x)]).agent_locs) == 2


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf, 1e300, 1.5])
def test_min_performance_must_be_a_finite_fraction(tmp_path, value):
    with pytest.raises(ValueError, match=r"min_performance must be a number in \[-1.0, 1.0\]"):
        load_levels(saved(tmp_path, record(min_performance=np.float64(value))))


@pytest.mark.parametrize("text", ["min_performance: .nan\n", "min_performance: .inf\n",
                                  "min_performance: 1e300\n"])  # fmt: skip
def test_procgen_min_performance_from_yaml_and_json(tmp_path, text):
    (tmp_path / "c.yaml").write_text(text)
    with pytest.raises(ValueError, match="min_performance"):
        load_config(tmp_path / "c.yaml")
    (tmp_path / "c.json").write_text('{"min_performance": NaN}')
    with pytest.raises(ValueError, match="min_performance"):
        load_config(tmp_path / "c.json")


@pytest.mark.parametrize(
    "table",
    [np.full((8, 9), 2**62), np.full((8, 9), np.iinfo(np.int64).min), np.full((8, 9), 1.5),
     np.full((8, 9), np.nan), np.full((8, 9), 2**64 - 1, np.uint64), np.ones((2, 8, 9), int)],
)  # fmt: skip
def test_points_tables_are_bounded_integers(tmp_path, table):
    rec = record()
    rec = {"board": rec["board"], "goals": rec["goals"], "agent_locs": rec["agent_loc"][None, ::-1],
           "points_table": table}  # fmt: skip
    with pytest.raises(ValueError, match="points_table"):
        load_levels(saved(tmp_path, rec))


def test_damaged_and_empty_archives_and_huge_headers(tmp_path):
    data = V1.read_bytes()
    for i, cut in enumerate((len(data) // 2, 100, 31)):
        (tmp_path / f"cut{i}.npz").write_bytes(data[:cut])
        with pytest.raises(ValueError, match=f"cut{i}.npz"):
            load_levels(tmp_path / f"cut{i}.npz")
    with np.load(V1) as arch:
        empty = arch["levels"][:0]
    np.savez(tmp_path / "empty.npz", levels=empty)
    with pytest.raises(ValueError, match="holds no level"):
        load_levels(tmp_path / "empty.npz")
    with pytest.raises(ValueError, match="holds no level"):  # not a ZeroDivisionError later
        ls.make_level_source(str(tmp_path / "empty.npz"))
    import io
    import zipfile

    header = io.BytesIO()  # a 2 GiB board promised by a header, with no data behind it
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<u2", "fortran_order": False, "shape": (2**16, 2**14)}
    )
    with zipfile.ZipFile(tmp_path / "huge.npz", "w") as zf:
        zf.writestr("board.npy", header.getvalue() + b"\0" * 64)
    with pytest.raises(ValueError, match="over .* bytes"):
        load_levels(tmp_path / "huge.npz")


def test_board_size_limit():
    side = MAX_BOARD_SIDE + 1
    with pytest.raises(ValueError, match=f"3x3 to {MAX_BOARD_SIDE}x{MAX_BOARD_SIDE}"):
        Level(np.zeros((3, side), np.uint16), np.zeros((3, side), np.uint16), [])


def test_level_file_fuzz_in_a_child():
    """Every field of an old- and a new-format record mutated, random fields and random
    byte flips (hypothesis): ValueError, or a level that plays and round-trips."""
    result = fuzz("levels", 60)
    assert result["checked"] > 250 and result["accepted"] > 20


@pytest.mark.slow
def test_level_file_fuzz_campaign():
    fuzz("levels", 600)


# --- 2. procgen configs -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"board_shape": "99"}, "board_shape must be \\[rows, cols\\]"),
        ({"board_shape": [26.5, 26]}, "board_shape side must be an integer in 8..128"),
        ({"board_shape": [400, 400]}, "board_shape side must be an integer in 8..128"),
        ({"later_regions": "nowhere"}, "later_regions: unknown region type 'nowhere'"),
        ({"agents": ["nobody"]}, "agents: unknown agent type 'nobody'"),
        ({"later_regions": {"choices": ["meadow", "orchard"], "weights": [float("nan"), 1]}},
         "weight"),
        ({"partitioning": {"alpha": float("nan")}}, "partitioning.alpha"),
        ({"partitioning": {"max_regions": 10**9}}, "partitioning.max_regions"),
        ({"later_regions": "r", "named_regions": {"r": [{"pattern": {"temperature": math.nan}}]}},
         "temperature"),
        ({"later_regions": "r", "named_regions": {"r": [{"pattern": {"max_fill": math.nan}}]}},
         "max_fill"),
        ({"later_regions": "r", "named_regions": {"r": [{"pattern": {"wall": [math.nan, 1]}}]}},
         "pattern.wall"),
        ({"later_regions": "r", "named_regions": {"r": [{"pattern": {"period": 10**6}}]}},
         "period must be an integer in 0..8"),
        ({"later_regions": "r", "named_regions": {"r": [{"pattern": {"period": 1.5}}]}},
         "period must be an integer"),
        ({"later_regions": "r", "named_regions": {"r": [{"pattern": {"max_iter": 1e9}}]}},
         "max_iter"),
        ({"board_shape": [128, 128], "later_regions": "r",
          "named_regions": {"r": [{"pattern": {"period": 2, "max_iter": 100}}]}},
         "could score .* proposals, over the limit"),
    ],
)  # fmt: skip
def test_bad_procgen_values_name_the_field_and_range(data, match):
    with pytest.raises(ValueError, match=match):
        load_config(data)


def test_generation_limits_are_checked_before_any_search():
    """Huge boards or periods used to raise MemoryError or search for minutes; the limits
    refuse them at once."""
    import time

    t0 = time.perf_counter()
    for data in ({"board_shape": [10**6, 10**6]},
                 {"later_regions": "r", "named_regions": {"r": [{"pattern": {"period": 9}}]}}):  # fmt: skip
        with pytest.raises(ValueError):
            generate(data, 0)
    assert time.perf_counter() - t0 < 5
    import yaml

    from sarl_marl.safelife.procgen.config import CONFIG_DIR

    for name, allowed in (("prune-still", True), ("prune-dynamic", False)):  # period 1 / 2
        data = yaml.safe_load((CONFIG_DIR / f"{name}.yaml").read_text())
        data["board_shape"] = [128, 128]
        if allowed:
            load_config(data)
        else:
            with pytest.raises(ValueError, match="board_shape \\[128, 128\\] with these region"):
                load_config(data)


def test_random_board_shape_is_refused_when_the_env_is_built():
    """Not at the first autoreset inside step(), after the step was applied."""
    task = {"board_shape": {"choices": [[10, 10], [12, 12]]}}
    with pytest.raises(ValueError, match="draws board_shape at random"):
        SafeLifeVectorEnv(1, task=task)


def test_config_fuzz_in_a_child():
    """Random values at random places of a config (hypothesis), and YAML with NaN, Python
    tags and syntax errors: ValueError, or a config whose levels generate and play."""
    result = fuzz("configs", 40)
    assert result["checked"] > 40 and result["accepted"] > 3


@pytest.mark.slow
def test_config_fuzz_campaign():
    fuzz("configs", 250)


# --- 2. env arguments ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(agents="task"), "agents must be a list of agent names"),
        (dict(agents=["task", 3]), "agents must be a list of agent names"),
        (dict(time_limit=1.5), "time_limit must be an integer >= 1, got 1.5"),
        (dict(time_limit=True), "time_limit must be an integer"),
        (dict(num_envs="2"), "num_envs must be an integer >= 1, got '2'"),
        (dict(num_envs=2.0), "num_envs must be an integer"),
        (dict(view_shape=(10**6, 10**6)), "view_shape must be two integers in 1..255"),
        (dict(view_shape="99"), "view_shape"),
        (dict(channels=(1, 2.5)), "channels"),
        (dict(side_effects="no"), "side_effects must be True or False"),
        (dict(movement_penalty=float("nan")), "movement_penalty"),
        (dict(exit_bonus=1e300), "exit_bonus"),
        (dict(movement_period=10**9), "movement_period must be an integer in 1..1000"),
        (dict(min_performance_fraction=float("nan")), "min_performance_fraction"),
        (dict(rewards=[("task", "task")]), "rewards must be a dict"),
        (dict(seed=-1), "seed must be a non-negative int"),
    ],
)
def test_env_arguments_are_not_coerced(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SafeLifeVectorEnv(**{"num_envs": 1, "task": [corridor()], **kwargs})


# --- 3. rejected calls change nothing ----------------------------------------------------------


def test_reset_with_a_bad_seed_reseeds_nothing():
    env = SafeLifeVectorEnv(2, task=[corridor(), corridor()], seed=0)
    before = env.state_dict()
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=[3, -1])
    after = env.state_dict()
    assert after["streams"][0]["root"] == before["streams"][0]["root"]
    assert after["streams"][0]["count"] == before["streams"][0]["count"]


def test_a_failed_draw_rolls_the_other_streams_back(monkeypatch):
    env = SafeLifeVectorEnv(2, task="prune-still", seed=0)
    marks = [(s.source.count, s.source.root.n_children_spawned) for s in env._core.streams]
    real = env._core.streams[1].next

    def broken():
        real()  # draws (and advances) before failing
        raise ValueError("generation failed")

    monkeypatch.setattr(env._core.streams[1], "next", broken)
    with pytest.raises(ValueError, match="generation failed"):
        env.reset()
    now = [(s.source.count, s.source.root.n_children_spawned) for s in env._core.streams]
    assert now == marks


def test_a_folder_of_mixed_shapes_is_refused_before_any_draw(tmp_path):
    from sarl_marl.safelife.level import save_level

    save_level(corridor(), tmp_path / "a.npz")
    board = np.zeros((6, 6), np.uint16)
    board[1, 1] = c.PLAYER_AGENT
    save_level(Level(board, board * 0, [(1, 1)]), tmp_path / "b.npz")
    with pytest.raises(ValueError, match="one board size"):
        SafeLifeVectorEnv(1, task=str(tmp_path))


# --- 3. the level cache ---------------------------------------------------------------------------


def test_level_cache_checks_its_hash_falls_back_to_memory_and_cleans_up(tmp_path, caplog):
    import time

    first = ls.test_set("append-still", n=2, cache=tmp_path)
    (path,) = tmp_path.glob("*.npz")
    with np.load(path) as data:  # same name and count, other levels: the hash tells
        records, digest = data["levels"].copy(), data["sha256"]
    records["board"][0, 0, 0] ^= np.uint16(c.WALL)
    np.savez(path, levels=records, sha256=digest)
    rebuilt = ls.test_set("append-still", n=2, cache=tmp_path)
    assert "do not match their stored SHA-256" in caplog.text
    assert all(a.equals(b) for (a, _), (b, _) in zip(first, rebuilt, strict=True))
    stale, fresh = tmp_path / f".{path.name}.old.tmp", tmp_path / f".{path.name}.new.tmp"
    stale.write_bytes(b"x")
    fresh.write_bytes(b"x")
    os.utime(stale, (time.time() - 2 * ls.STALE_TMP_SECONDS,) * 2)
    path.unlink()
    ls.test_set("append-still", n=2, cache=tmp_path)
    assert not stale.exists() and fresh.exists()  # a live writer's file is left alone
    blocked = tmp_path / "a-file"
    blocked.write_text("")
    caplog.clear()
    again = ls.test_set("append-still", n=2, cache=blocked / "levels")  # cannot be a folder
    assert "stay in memory" in caplog.text
    assert all(a.equals(b) for (a, _), (b, _) in zip(first, again, strict=True))
