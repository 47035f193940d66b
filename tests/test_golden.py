"""Fidelity checks that need no reference install: the golden fixture and spec §10.

``tests/golden/reference_v1.npz`` was recorded from SafeLife 1.2.2 by
``tools/record_golden.py`` (its docstring says how to re-record): exact inputs (level,
game seed, actions, env settings) and per-step SHA-256 prefixes of board+goals and of
the observation, full rewards, done flags, agent locations, and full arrays at a few
checkpoints, with its provenance (the reference's identity, the recorder's command, the
level files' hashes). Here our engine replays every case and must reproduce every step. The conformance vectors of
``safelife-rules.md`` §10 (positions, points, hash after 100 board updates, the
120-step trajectory vector) are checked against the spec's own numbers.
"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import numpy as np
import pytest
import reference as H
from numpy.random import SeedSequence

from sarl_marl.safelife import engine
from sarl_marl.safelife.level import load_levels

FIXTURE = Path(__file__).with_name("golden") / "reference_v1.npz"


def _load_fixture() -> tuple[list[dict], dict[str, np.ndarray]]:
    with np.load(FIXTURE) as f:
        arrays = {k: f[k] for k in f.files}
    return json.loads(str(arrays["cases"])), arrays


CASES, GOLDEN = _load_fixture()
CASE_NAMES = [c["name"] for c in CASES]
PROVENANCE = json.loads(str(GOLDEN["provenance"]))


def _check_level_files(levels_dir: Path) -> None:
    for family, digest in PROVENANCE["levels_sha256"].items():
        data = (levels_dir / f"{family}.npz").read_bytes()
        assert hashlib.sha256(data).hexdigest() == digest, (
            f"{family}.npz differs from the file the fixture was recorded on"
        )


def test_fixture_provenance(levels_dir):
    """The fixture names the reference, the command that recorded it and its level files."""
    ref = PROVENANCE["reference"]
    assert ref["safelife_version"] == "1.2.2"
    assert re.fullmatch("[0-9a-f]{64}", ref["safelife_sha256"])
    assert ref["compiled_sha256"] and ref["numpy_version"] and ref["python_version"]
    assert PROVENANCE["command"].startswith("python tools/record_golden.py")
    assert re.fullmatch("[0-9a-f]{64}", PROVENANCE["driver_sha256"])
    assert set(PROVENANCE["levels_sha256"]) == {c["family"] for c in CASES}
    _check_level_files(levels_dir)


@pytest.mark.reference
def test_fixture_was_recorded_by_this_reference():
    """The installed reference is the one that recorded the fixture (same SafeLife sources)."""
    live, stored = H.reference_identity(), PROVENANCE["reference"]
    for key in ("safelife_version", "safelife_sha256"):
        assert live[key] == stored[key], f"{key}: installed {live[key]}, fixture {stored[key]}"


@pytest.fixture(scope="module")
def replay(levels_dir) -> dict:
    """Our engine on every fixture case (after checking the level files are the same)."""
    _check_level_files(levels_dir)
    request = {"cases": []}
    for case in CASES:
        c = {k: v for k, v in case.items() if k != "family"}
        c["level"] = H.level_arg(levels_dir / f"{case['family']}.npz", case["index"])
        request["cases"].append(c)
    return H.run_engine(request)


def _first_bad_step(golden: np.ndarray, ours: np.ndarray) -> int | None:
    if golden.shape != ours.shape:
        return -1
    bad = np.flatnonzero((golden != ours).any(axis=1))
    return int(bad[0]) if len(bad) else None


@pytest.mark.parametrize("name", CASE_NAMES)
def test_engine_replays_golden(name, replay):
    case = next(c for c in CASES if c["name"] == name)
    ours = replay[name]
    dig = H.step_digests(ours)
    where = f"{name} (level {case['family']}[{case['index']}], seed {case['seed']})"
    problems = []
    for key in dig:
        t = _first_bad_step(GOLDEN[f"{name}/{key}"], dig[key])
        if t is not None:
            problems.append(f"{key} first differs at step {t}")
    ckpt = GOLDEN[f"{name}/ckpt_steps"]
    fields = ["board", "goals"] + (["obs"] if case["mode"] == "env" else [])
    golden_ckpt = {f: GOLDEN[f"{name}/ckpt_{f}"] for f in fields}
    msg = H.first_mismatch(golden_ckpt, {f: ours[f][ckpt] for f in fields}, tuple(fields))
    if msg:
        problems.append(f"at checkpoints {ckpt.tolist()}: {msg}")
    if case["mode"] == "env":
        keys = ("reward", "done", "times_up", "agent_locs", "available", "required")
        msg = H.first_mismatch({k: GOLDEN[f"{name}/{k}"] for k in keys}, ours, keys)
        if msg:
            problems.append(msg)
    assert not problems, f"{where}: " + "; ".join(problems)


def test_fixture_covers_the_rules():
    """The recorded scenarios include exits, the time limit, rewards and long runs."""
    assert {c["family"] for c in CASES} == set(H.FAMILIES)
    exits = [c["name"] for c in CASES if c["name"].endswith("-exit")]
    assert exits and all(GOLDEN[f"{n}/reward"].max() >= 1 for n in exits)
    assert GOLDEN["navigation-5-timelimit/times_up"].sum() == 51
    assert sum(int(np.count_nonzero(GOLDEN[f"{n}/reward"])) for n in exits + CASE_NAMES[:16]) > 100
    assert (
        min(len(GOLDEN[f"{c['name']}/state_digest"]) for c in CASES if c["mode"] == "board") > 500
    )
    assert min(len(c.get("actions", [0] * 300)) for c in CASES[:16]) >= 300
    assert FIXTURE.stat().st_size < 1_000_000


def test_mismatch_is_reported():
    """The comparison helper names the first differing step (so the replays can fail)."""
    ref = {"board": np.zeros((4, 3, 3), np.uint16), "reward": np.zeros((3, 1), np.float32)}
    ours = {k: v.copy() for k, v in ref.items()}
    assert H.first_mismatch(ref, ours, ("board", "reward")) is None
    ours["board"][2, 1, 0] = 5
    msg = H.first_mismatch(ref, ours, ("board", "reward"))
    assert msg is not None and msg.startswith("board[2]")
    assert not np.array_equal(H.digest(ref["board"][2]), H.digest(ours["board"][2]))


# --- spec §10 conformance vectors ------------------------------------------------------

VECTORS = {
    # family: agent, exit, initial points, available, required, stochastic, alive, hash
    "prune-still": ((25, 3), (12, 18), -17, 17, 9, False, 56, "0656ce24f7ecfbf1"),
    "append-still": ((1, 7), (14, 20), 0, 51, 26, False, 41, "cba39c0ddc89f93d"),
    "prune-dynamic": ((1, 13), (15, 1), -37, 37, 19, False, 81, "1e4e43589f72e1c7"),
    "append-dynamic": ((4, 8), (18, 23), 0, 105, 53, False, 60, "ab5a9e86b4074ce5"),
    "prune-spawn": ((11, 6), (1, 19), -13, 13, 7, True, 56, "4a44e6d1b4071c97"),
    "append-spawn": ((5, 12), (21, 25), 0, 30, 15, True, 50, "893888b0d1d56321"),
    "navigation": ((10, 16), (23, 3), 0, 0, 0, True, 131, "676022e40baec17a"),
    "prune-still-hard": ((5, 19), (17, 6), -30, 30, 15, False, 77, "e4972e82dd0f2140"),
}


def _hash16(board: np.ndarray, goals: np.ndarray) -> str:
    data = board.astype("<u2").tobytes() + goals.astype("<u2").tobytes()
    return hashlib.sha256(data).hexdigest()[:16]


def _advance(state, n: int) -> None:
    advance = getattr(engine, "advance_boards", None) or engine._advance_all
    for _ in range(n):
        advance(state)


def _first_level(levels_dir, family: str):
    return load_levels(levels_dir / f"{family}.npz")[0]


@pytest.mark.parametrize("family", list(VECTORS))
def test_conformance_vector(family, levels_dir):
    agent, exit_, points, avail, req, stochastic, alive, digest = VECTORS[family]
    lv = _first_level(levels_dir, family)
    state = engine.init_state([lv], [SeedSequence(0, spawn_key=(0,))])
    assert state.agent_locs[0].tolist() == [list(agent)]
    assert state.n_exits[0] == 1 and state.exit_locs[0, 0].tolist() == list(exit_)
    assert (state.points[0, 0], state.available[0, 0], state.required[0, 0]) == (points, avail, req)
    open_exit = req == 0
    assert state.board[0][agent] == (4474 if open_exit else 4218)
    assert state.board[0][exit_] == (784 if open_exit else 272)
    _advance(state, 100)
    assert int((state.board[0] & 1).sum()) == alive
    assert _hash16(state.board[0], state.goals[0]) == digest
    other = engine.init_state([lv], [SeedSequence(0, spawn_key=(1,))])
    _advance(other, 100)
    assert (_hash16(other.board[0], other.goals[0]) != digest) == stochastic


CYCLE = [2, 2, 3, 3, 6, 0, 4, 1, 5, 7, 8, 6, 6, 2, 3]
TRAJECTORIES = {
    "prune-spawn": (
        3.0,
        [(23, -1), (24, 1), (29, 1), (31, -1), (32, -2), (33, -2), (34, -4), (35, 3),
         (36, -3), (37, 8), (38, 2), (39, 1)],
        (20, 20), "74b3b9828d03b14d",
    ),
    "append-still": (
        3.0, [(20, 3), (24, -3), (115, 3), (116, 3), (118, -3)], (5, 23), "3393ef63f5ae31ad"
    ),
}  # fmt: skip


@pytest.mark.parametrize("family", list(TRAJECTORIES))
def test_trajectory_vector(family, levels_dir):
    total, first_nonzero, final_agent, final_hash = TRAJECTORIES[family]
    state = engine.init_state([_first_level(levels_dir, family)], [SeedSequence(0, spawn_key=(0,))])
    rewards, dones = [], []
    for a in CYCLE * 8:
        ev = engine.step(state, np.array([[a]]))
        rewards.append(float(ev.reward[0, 0]))
        dones.append(bool(ev.over[0, 0]))
    nonzero = [(t, r) for t, r in enumerate(rewards) if r != 0]
    assert not any(dones)
    assert sum(rewards) == total
    assert nonzero[: len(first_nonzero)] == first_nonzero
    assert tuple(state.agent_locs[0, 0].tolist()) == final_agent
    assert _hash16(state.board[0], state.goals[0]) == final_hash


def test_same_seed_same_dynamics_on_spawn_levels(levels_dir):
    """Stochastic levels: equal seeds give equal boards, another seed other boards."""
    lv = load_levels(levels_dir / "append-spawn.npz")[9]
    acts = np.random.default_rng(3).integers(0, 9, size=(200, 1, 1))
    runs = []
    for key in ((4,), (4,), (5,)):
        state = engine.init_state([lv], [SeedSequence(0, spawn_key=key)])
        boards = []
        for a in acts:
            engine.step(state, a)
            boards.append(state.board[0].copy())
        runs.append(np.array(boards))
    assert np.array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])
