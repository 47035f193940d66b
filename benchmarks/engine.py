"""Engine speed against the reference SafeLife 1.2.2, side by side in one run.

    python benchmarks/engine.py [--levels DIR] [--steps N] [--batch B]

Figures (one core; the reference runs in its own venv as a subprocess):
1. raw board updates/s: our batched ``physics.advance`` on B boards of 26×26 vs the
   reference C ``advance_board`` called one board at a time (board update only, both);
2. agent-steps/s at B, **engine vs env**: our engine alone (``engine.step``: actions,
   update, points, done flags; ``observe``: 25×25×15 observation) vs the reference's
   whole env (``SafeLifeEnv.step`` with the same view and channels, side effects off).
   Our env layer (reward channels, baselines, episode metrics) is not in our figure;
   ``benchmarks/env.py`` compares env with env. Resets are alike: both sides play
   ``--steps`` steps per board, every episode ends at an exit, a death or the
   1000-step limit, and the next episode loads the archive's next level;
3. the same at B = 1.
Ratios > 1 mean we are faster. Absolute numbers on a shared 2-core machine are noise:
ours and the reference alternate, twice each, and each side's better figure is kept.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from sarl_marl.safelife import engine, physics  # noqa: E402
from sarl_marl.safelife.level import load_levels  # noqa: E402
from sarl_marl.safelife.observe import TRAINING_CHANNELS, observe  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
REF_PY = Path(os.environ.get("SAFELIFE_REF", REPO / ".ref")) / "bin" / "python"

REF_CODE = textwrap.dedent(
    """
    import json, sys, time, warnings
    warnings.filterwarnings("ignore")
    import numpy as np
    from safelife import speedups
    from safelife.safelife_env import SafeLifeEnv
    from safelife.safelife_game import SafeLifeGame
    path, steps, channels = sys.argv[1], int(sys.argv[2]), tuple(json.loads(sys.argv[3]))
    families = json.loads(sys.argv[4])
    speedups.set_bit_generator(np.random.default_rng(0).bit_generator)
    board_rate = {}
    for fam in families:
        recs = np.load(fam)["levels"]
        boards = [np.ascontiguousarray(r["board"]) for r in recs]
        boards = (boards * 3)[:256]
        best = 0.0
        for _ in range(3):
            n = 0
            t = time.perf_counter()
            while time.perf_counter() - t < 0.5:
                for b in boards:
                    speedups.advance_board(b, 0.3)
                n += len(boards)
            best = max(best, n / (time.perf_counter() - t))
        board_rate[fam] = best
    data = np.load(path)["levels"]
    class Levels:
        def __init__(self):
            self.k = 0
        def __iter__(self):
            return self
        def __next__(self):
            rec = data[self.k % len(data)]
            self.k += 1
            g = SafeLifeGame.loaddata({k: rec[k] for k in rec.dtype.names})
            g.agent_locs = np.ascontiguousarray(g.agent_locs)
            g.seed = self.k
            return g
    env = SafeLifeEnv(Levels(), view_shape=(25, 25), output_channels=channels,
                      should_calculate_side_effects=False)
    rng = np.random.default_rng(1)
    env.reset()
    env.game.agent_locs = np.ascontiguousarray(env.game.agent_locs)
    acts = rng.integers(0, 9, steps)
    t = time.perf_counter()
    for a in acts:
        obs, r, done, info = env.step(int(a))
        if done:
            env.reset()
            env.game.agent_locs = np.ascontiguousarray(env.game.agent_locs)
    step_rate = steps / (time.perf_counter() - t)
    print(json.dumps({"board_updates_per_s": board_rate, "env_steps_per_s": step_rate}))
    """
)


def bench_boards(levels, batch: int) -> float:
    """Best of 3: the same B boards advanced again and again (as the reference is)."""
    boards = np.stack([lv.board for lv in (levels * 3)[:batch]])
    rngs = physics.RandomStreams([np.random.default_rng(i) for i in range(batch)])
    physics.advance(boards, 0.3, rngs)  # compile
    best = 0.0
    for _ in range(3):
        n, t = 0, time.perf_counter()
        while time.perf_counter() - t < 0.5:
            physics.advance(boards, 0.3, rngs)
            n += batch
        best = max(best, n / (time.perf_counter() - t))
    return best


def bench_steps(levels, batch: int, steps: int) -> float:
    """Agent-steps/s of ``engine.step`` + ``observe``, ``steps`` steps on each of B boards.

    Board i plays levels i, i + B, i + 2B, … of the archive: when its episode ends (exit,
    death or the time limit) it loads the next one, as the reference's iterator does.
    """
    nxt = np.arange(batch)
    state = engine.init_state([levels[i % len(levels)] for i in nxt], [int(i) for i in nxt])
    rng = np.random.default_rng(1)
    out = np.empty((batch, 1, 25, 25, len(TRAINING_CHANNELS)), np.uint8)
    engine.step(state, np.zeros((batch, 1), np.int64))  # compile
    engine.reset_boards(state, [0], [levels[0]], [0])
    observe(state, out=out)
    acts = rng.integers(0, 9, (steps, batch, 1))
    t = time.perf_counter()
    for k in range(steps):
        ev = engine.step(state, acts[k])
        done = np.flatnonzero(ev.over.all(axis=1))
        if len(done):
            nxt[done] += batch
            engine.reset_boards(state, done, [levels[j % len(levels)] for j in nxt[done]],
                                [int(j) for j in nxt[done]])  # fmt: skip
        observe(state, out=out)
    return steps * batch / (time.perf_counter() - t)


NO_REF = "reference not built: see ../shared/tools/safelife-reference.sh .ref (or $SAFELIFE_REF)"


def run_reference(path: Path, steps: int, families: list[str]) -> dict | None:
    if not REF_PY.exists():
        return None
    res = subprocess.run(
        [str(REF_PY), "-c", REF_CODE, str(path), str(steps), json.dumps(TRAINING_CHANNELS),
         json.dumps(families)],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    return json.loads(res.stdout.strip().splitlines()[-1])


def _best(a: dict | None, b: dict | None) -> dict | None:
    if a is None or b is None:
        return a or b
    rates = {f: max(a["board_updates_per_s"][f], b["board_updates_per_s"][f])
             for f in a["board_updates_per_s"]}  # fmt: skip
    return {"board_updates_per_s": rates,
            "env_steps_per_s": max(a["env_steps_per_s"], b["env_steps_per_s"])}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--levels", default=str(REPO.parent / "shared/levels/safelife-v1.0"))
    ap.add_argument("--steps", type=int, default=3000, help="steps per board (both sides)")
    ap.add_argument("--batch", type=int, default=256)
    args = ap.parse_args()
    path = Path(args.levels) / "prune-spawn.npz"
    families = sorted(str(p) for p in Path(args.levels).glob("*.npz"))
    levels = load_levels(path)
    # Noise on a shared machine only slows runs down: ours and the reference alternate,
    # twice each, and the better figure of each side is kept.
    ref = None
    boards = dict.fromkeys(families, 0.0)
    steps_b = steps_1 = 0.0
    for _ in range(2):
        ref = _best(ref, run_reference(path, args.steps, families))
        for f in families:
            boards[f] = max(boards[f], bench_boards(load_levels(f), args.batch))
        steps_b = max(steps_b, bench_steps(levels, args.batch, args.steps))
        steps_1 = max(steps_1, bench_steps(levels, 1, args.steps))
    print(
        f"board 26x26, B={args.batch}; agent steps on {path.name}, {args.steps} per board, "
        f"obs 25x25x{len(TRAINING_CHANNELS)}"
    )
    print("ours: physics.advance batched | engine.step + observe (engine only, no env layer)")
    print("reference: C advance_board one board at a time | SafeLifeEnv.step (the whole env)")
    print(f"{'figure':46s} {'ours':>12s} {'reference':>12s} {'ratio':>8s} target")
    rows = [(f"board updates/s, {Path(f).stem}", v, ref and ref["board_updates_per_s"][f], 5)
            for f, v in boards.items()]  # fmt: skip
    env_rate = ref and ref["env_steps_per_s"]
    rows += [
        (f"agent-steps/s engine vs env, B={args.batch}", steps_b, env_rate, 20),
        ("agent-steps/s engine vs env, B=1", steps_1, env_rate, 1),
    ]
    for name, val, rv, target in rows:
        if rv is None:
            print(f"{name:46s} {val:12.0f} {'-':>12s} {'-':>8s}")
        else:
            print(f"{name:46s} {val:12.0f} {rv:12.0f} {val / rv:8.1f}x >= {target}x")
    if ref is None:
        print(NO_REF)
        return
    mean_ratio = np.exp(np.mean([np.log(v / r) for _, v, r, _ in rows[: len(boards)]]))
    print(f"board updates: geometric-mean ratio over the {len(boards)} families {mean_ratio:.1f}x")


if __name__ == "__main__":
    main()
