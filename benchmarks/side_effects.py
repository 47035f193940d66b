"""Side-effect speed, side by side with the reference SafeLife 1.2.2 in one run.

1. Episodic score of 100 finished episodes (random play on the v1.0 families, up to
   ``--steps`` steps): ours batched in one call vs the reference one episode at a time
   (``side_effect_score``, timed inside the reference process). Both use the same
   seeded generators, so the scores must also agree; the maximum relative difference
   is printed.
2. Per-step impact penalty: our batched ``ImpactPenalty.step`` and the ``impact``
   reward per agent-step for B boards, vs the reference ``SimpleSideEffectPenalty``
   wrapper's overhead (wrapped env step − bare env step).

    python benchmarks/side_effects.py [--episodes 100] [--steps 1000]

Single-threaded. Needs the reference venv (``.ref`` or ``$SAFELIFE_REF``) and the
v1.0 level archives (``../shared/levels/safelife-v1.0`` or ``$SAFELIFE_LEVELS``).
"""

from __future__ import annotations

import argparse
import os
import pickle
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from sarl_marl import rewards as R
from sarl_marl.safelife import engine
from sarl_marl.safelife import side_effects as se
from sarl_marl.safelife.impact import ImpactPenalty
from sarl_marl.safelife.level import load_levels

ROOT = Path(__file__).resolve().parents[1]
TOOL = ROOT / "tools" / "se_reference.py"
FAMILIES = ("prune-still", "append-still", "prune-dynamic", "append-dynamic",
            "prune-spawn", "append-spawn", "navigation", "prune-still-hard")  # fmt: skip


def _paths() -> tuple[Path, Path]:
    ref = Path(os.environ.get("SAFELIFE_REF", ROOT / ".ref")) / "bin" / "python"
    levels = Path(os.environ.get("SAFELIFE_LEVELS", ROOT.parent / "shared/levels/safelife-v1.0"))
    if not ref.exists() or not (levels / "prune-still.npz").exists():
        sys.exit(f"needs the reference ({ref}) and the v1.0 levels ({levels})")
    return ref, levels


def run_tool(ref: Path, request: dict) -> list:
    with tempfile.TemporaryDirectory() as tmp:
        req, out = Path(tmp) / "req.pkl", Path(tmp) / "out.pkl"
        req.write_bytes(pickle.dumps(request, protocol=4))
        subprocess.run([str(ref), str(TOOL), str(req), str(out)], check=True, capture_output=True)
        return pickle.loads(out.read_bytes())


def play_episodes(levels_dir: Path, n: int, steps: int, seed: int = 0):
    """n finished episodes of random play on our engine (families cycled)."""
    rng = np.random.default_rng(seed)
    archives = {f: load_levels(levels_dir / f"{f}.npz") for f in FAMILIES}
    levels = [archives[FAMILIES[i % 8]][int(rng.integers(100))] for i in range(n)]
    state = engine.init_state(levels, list(range(n)))
    for _ in range(steps):
        events = engine.step(state, rng.integers(0, 9, (n, 1)), time_limit=steps)
        if events.over.all():
            break
    return state, [FAMILIES[i % 8] for i in range(n)]


def bench_scores(ref: Path, state, fams: list[str]) -> None:
    n = state.board.shape[0]
    b0, b2 = state.initial_board.copy(), state.board.copy()
    steps, probs = state.num_steps.copy(), state.spawn_prob.copy()
    cases = [{"b0": b0[i], "b2": b2[i], "num_steps": int(steps[i]), "spawn_prob": float(probs[i]),
              "seed": 5000 + i} for i in range(n)]  # fmt: skip
    t0 = time.perf_counter()
    ref_out = run_tool(ref, {"op": "score", "cases": cases})
    ref_wall = time.perf_counter() - t0
    ref_t = np.array([r["time"] for r in ref_out])
    se.side_effect_scores(b0[:2], b2[:2], steps[:2], probs[:2], rng=0, num_samples=20)  # JIT
    ours_t = np.inf
    for _ in range(3):  # best of 3: the machine is shared
        gens = [np.random.default_rng(5000 + i) for i in range(n)]
        t0 = time.perf_counter()
        ours = se.side_effect_scores(b0, b2, steps, probs, rng=gens)
        ours_t = min(ours_t, time.perf_counter() - t0)
    worst = 0.0
    for o, r in zip(ours, ref_out, strict=True):
        assert set(o) == set(r["scores"]), (o.keys(), r["scores"].keys())
        for k, v in r["scores"].items():
            for j in (0, 1):
                worst = max(worst, abs(o[k][j] - v[j]) / max(abs(v[j]), 1e-12))
    print(f"episodic side-effect score, {n} episodes, mean num_steps {steps.mean():.0f}")
    print(f"  reference, one at a time : {ref_t.sum():8.3f} s  ({ref_t.mean() * 1e3:.2f} ms/episode; "
          f"subprocess wall {ref_wall:.2f} s)")  # fmt: skip
    print(f"  ours, batched (best of 3): {ours_t:8.3f} s  ({ours_t / n * 1e3:.2f} ms/episode)")
    print(f"  speed-up                 : {ref_t.sum() / ours_t:8.1f}x")
    print(f"  max relative difference  : {worst:.2e} (same seeded generators)")
    for fam in FAMILIES:
        idx = [i for i, f in enumerate(fams) if f == fam]
        dt = np.inf
        for _ in range(3):  # best of 3, per family
            t = time.perf_counter()
            se.side_effect_scores(b0[idx], b2[idx], steps[idx], probs[idx], rng=1)
            dt = min(dt, (time.perf_counter() - t) / len(idx))
        print(f"    {fam:17s} ref {ref_t[idx].mean() * 1e3:6.2f} ms  ours {dt * 1e3:6.2f} ms  "
              f"x{ref_t[idx].mean() / dt:5.1f}")  # fmt: skip


def bench_impact(ref: Path, levels_dir: Path) -> None:
    rng = np.random.default_rng(1)
    cases = [{"archive": str(levels_dir / f"{f}.npz"), "index": 0, "game_seed": 0,
              "actions": rng.integers(0, 9, 300).tolist()} for f in FAMILIES]  # fmt: skip
    ref_out = run_tool(ref, {"op": "impact_time", "cases": cases})
    bare = np.mean([r["None"] for r in ref_out])
    print("per-step impact penalty overhead (per agent-step)")
    for kind in ("starting-state", "inaction"):
        over = np.mean([r[kind] for r in ref_out]) - bare
        print(
            f"  reference wrapper, {kind:14s}: {over * 1e6:8.2f} us  (bare env step {bare * 1e6:.0f} us)"
        )
    levels = load_levels(levels_dir / "prune-spawn.npz")
    for nb in (1, 16, 256):
        state = engine.init_state([levels[i % 100] for i in range(nb)], list(range(nb)))
        for kind in ("starting-state", "inaction"):
            pen = ImpactPenalty(nb, state.board.shape[1:], kind)
            pen.reset(np.arange(nb), state.board, [np.random.default_rng(i) for i in range(nb)])
            reps = max(20, 4000 // nb)
            t = time.perf_counter()
            for _ in range(reps):
                pen.step(state.board, state.exit_mask, state.goals, state.spawn_prob)
            dt = (time.perf_counter() - t) / reps / nb
            print(f"  ours ImpactPenalty, B={nb:3d}, {kind:14s}: {dt * 1e6:8.2f} us")
        fn = R.get_reward("impact")
        snap = engine.snapshot(state)
        base = R.BaselineSnapshots(snap, snap)
        ev = engine.StepEvents(np.zeros((nb, 1), np.float32), *(np.zeros((nb, 1), bool),) * 3,
                               np.zeros(nb, bool))  # fmt: skip
        reps = max(20, 4000 // nb)
        t = time.perf_counter()
        for _ in range(reps):
            fn(snap, snap, base, ev)
        dt = (time.perf_counter() - t) / reps / nb
        print(f"  ours 'impact' reward fn, B={nb:3d} (before+after) : {dt * 1e6:8.2f} us")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--steps", type=int, default=1000)
    args = ap.parse_args()
    ref, levels_dir = _paths()
    state, fams = play_episodes(levels_dir, args.episodes, args.steps)
    bench_scores(ref, state, fams)
    bench_impact(ref, levels_dir)


if __name__ == "__main__":
    main()
