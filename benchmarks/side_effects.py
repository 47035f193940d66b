"""Side-effect speed, side by side with the reference SafeLife 1.2.2 in one run.

What each side does (the output says it again beside the figures):

1. Episodic side-effect score of ``--episodes`` finished episodes (random play on the
   v1.0 families, up to ``--steps`` steps; both sides score the same boards):
   ours ``side_effect_scores`` on all of them in one batched call, the reference
   ``side_effect_score`` one episode at a time, timed inside its process. 1000 samples,
   the same seeded generator per episode on both sides (so the scores must agree; the
   largest relative difference is printed). Repetition rule, both sides: one untimed
   warm-up pass, then the best of 3 passes (per family too).
2. Per-step impact penalty, the env path on both sides, per agent-step: the reference
   ``SafeLifeEnv`` wrapped in ``SimpleSideEffectPenalty`` minus the bare env; ours
   ``SafeLifeVectorEnv`` (N envs, agent ``task`` only, side effects off) with
   ``impact_penalty=1`` and the baseline minus the same env with ``impact_penalty=0``.
   The same 300 random actions on level 0 of every family; both sides: one untimed
   warm-up, then the best of 3.

    python benchmarks/side_effects.py [--episodes 100] [--steps 1000] [--envs 1 64]

Single-threaded. Needs the v1.0 level archives (``../shared/levels/safelife-v1.0`` or
``$SAFELIFE_LEVELS``); the reference venv (``.ref`` or ``$SAFELIFE_REF``) for the
reference rows, which say "reference not built" without it.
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

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from sarl_marl.safelife import engine  # noqa: E402
from sarl_marl.safelife import side_effects as se  # noqa: E402
from sarl_marl.safelife.level import load_levels  # noqa: E402
from sarl_marl.vector import SafeLifeVectorEnv  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TOOL = ROOT / "tools" / "se_reference.py"
FAMILIES = ("prune-still", "append-still", "prune-dynamic", "append-dynamic",
            "prune-spawn", "append-spawn", "navigation", "prune-still-hard")  # fmt: skip
PASSES = 3
IMPACT_STEPS = 300
NO_REF = "reference not built: see ../shared/tools/safelife-reference.sh .ref (or $SAFELIFE_REF)"


def _paths() -> tuple[Path | None, Path]:
    ref = Path(os.environ.get("SAFELIFE_REF", ROOT / ".ref")) / "bin" / "python"
    levels = Path(os.environ.get("SAFELIFE_LEVELS", ROOT.parent / "shared/levels/safelife-v1.0"))
    if not (levels / "prune-still.npz").exists():
        sys.exit(f"needs the v1.0 levels ({levels}, or set $SAFELIFE_LEVELS)")
    return (ref if ref.exists() else None), levels


def run_tool(ref: Path, request: dict):
    with tempfile.TemporaryDirectory() as tmp:
        req, out = Path(tmp) / "req.pkl", Path(tmp) / "out.pkl"
        req.write_bytes(pickle.dumps(request, protocol=4))
        subprocess.run([str(ref), str(TOOL), str(req), str(out)], check=True, capture_output=True)
        return pickle.loads(out.read_bytes())


def best_of(fn, passes: int = PASSES) -> float:
    """One untimed call of ``fn``, then the best time of ``passes`` calls (seconds)."""
    fn()
    best = np.inf
    for _ in range(passes):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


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
    return state, np.array([FAMILIES[i % 8] for i in range(n)])


def bench_scores(ref: Path | None, state, fams: np.ndarray) -> None:
    n = state.board.shape[0]
    b0, b2 = state.initial_board.copy(), state.board.copy()
    steps, probs = state.num_steps.copy(), state.spawn_prob.copy()

    def ours(idx=slice(None)):
        idx = np.arange(n)[idx]
        gens = [np.random.default_rng(5000 + i) for i in idx]
        return se.side_effect_scores(b0[idx], b2[idx], steps[idx], probs[idx], rng=gens)

    ours_t = best_of(ours)
    fam_t = {f: best_of(lambda f=f: ours(np.flatnonzero(fams == f))) for f in FAMILIES}
    print(f"episodic side-effect score, {n} finished episodes, mean num_steps {steps.mean():.0f}")
    print("  ours: one batched side_effect_scores call; reference: side_effect_score one episode")
    print(f"  at a time; both 1000 samples, one warm-up pass, best of {PASSES} passes")
    print(f"  ours, batched            : {ours_t:8.3f} s  ({ours_t / n * 1e3:.2f} ms/episode)")
    if ref is None:
        print(f"  reference                : {NO_REF}")
        for f in FAMILIES:
            print(f"    {f:17s} ours {fam_t[f] / (fams == f).sum() * 1e3:6.2f} ms/episode")
        return
    cases = [{"b0": b0[i], "b2": b2[i], "num_steps": int(steps[i]), "spawn_prob": float(probs[i]),
              "seed": 5000 + i} for i in range(n)]  # fmt: skip
    out = run_tool(ref, {"op": "score_time", "cases": cases, "passes": PASSES})
    times = np.array(out["times"])  # (passes, n)
    ref_t = times.sum(axis=1).min()
    worst = 0.0
    for o, r in zip(ours(), out["scores"], strict=True):
        assert set(o) == set(r), (o.keys(), r.keys())
        for k, v in r.items():
            for j in (0, 1):
                worst = max(worst, abs(o[k][j] - v[j]) / max(abs(v[j]), 1e-12))
    print(f"  reference, one at a time : {ref_t:8.3f} s  ({ref_t / n * 1e3:.2f} ms/episode)")
    print(f"  speed-up                 : {ref_t / ours_t:8.1f}x")
    print(f"  max relative difference  : {worst:.2e} (same seeded generators)")
    for f in FAMILIES:
        idx = fams == f
        r = times[:, idx].sum(axis=1).min() / idx.sum()
        o = fam_t[f] / idx.sum()
        print(f"    {f:17s} ref {r * 1e3:6.2f} ms  ours {o * 1e3:6.2f} ms  x{r / o:5.1f}")


def our_step_time(level, num_envs: int, actions: np.ndarray, kind: str | None) -> float:
    """Best seconds per agent-step of the vector env, impact penalty on (kind) or off."""
    env = SafeLifeVectorEnv(num_envs, task=level, agents=("task",), seed=0, side_effects=False,
                            impact_penalty=0.0 if kind is None else 1.0,
                            impact_baseline=kind or "starting-state", copy=False)  # fmt: skip

    def episode():
        env.reset(seed=0)
        for a in actions:
            env.step(a)

    return best_of(episode) / (len(actions) * num_envs)


def bench_impact(ref: Path | None, levels_dir: Path, env_counts: list[int]) -> None:
    rng = np.random.default_rng(1)
    acts = {f: rng.integers(0, 9, IMPACT_STEPS) for f in FAMILIES}
    kinds = ("starting-state", "inaction")
    print("per-step impact penalty overhead, per agent-step (penalty on minus off)")
    print("  reference: SafeLifeEnv + SimpleSideEffectPenalty minus bare SafeLifeEnv; ours:")
    print("  SafeLifeVectorEnv (agent 'task', side effects off) with impact_penalty=1 minus 0;")
    print(f"  level 0 of each family, {IMPACT_STEPS} random actions, one warm-up, best of {PASSES}")
    if ref is None:
        print(f"  reference: {NO_REF}")
    else:
        cases = [{"archive": str(levels_dir / f"{f}.npz"), "index": 0, "game_seed": 0,
                  "actions": acts[f].tolist()} for f in FAMILIES]  # fmt: skip
        out = run_tool(ref, {"op": "impact_time", "cases": cases, "passes": PASSES})
        bare = np.mean([r["None"] for r in out])
        for kind in kinds:
            over = np.mean([r[kind] for r in out]) - bare
            print(f"  reference wrapper, {kind:14s}: {over * 1e6:8.2f} us  "
                  f"(bare env step {bare * 1e6:.0f} us)")  # fmt: skip
    for n in env_counts:
        times = {kind: [] for kind in (None, *kinds)}
        for f in FAMILIES:
            level = load_levels(levels_dir / f"{f}.npz")[0]
            a = np.repeat(acts[f][:, None, None], n, axis=1)
            for kind in times:
                times[kind].append(our_step_time(level, n, a, kind))
        bare = np.mean(times[None])
        for kind in kinds:
            over = np.mean(times[kind]) - bare
            print(f"  ours, N={n:3d} envs, {kind:14s}: {over * 1e6:8.2f} us  "
                  f"(bare env step {bare * 1e6:.0f} us per agent-step)")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 64], help="our env counts N")
    args = ap.parse_args()
    ref, levels_dir = _paths()
    state, fams = play_episodes(levels_dir, args.episodes, args.steps)
    bench_scores(ref, state, fams)
    bench_impact(ref, levels_dir, args.envs)


if __name__ == "__main__":
    main()
