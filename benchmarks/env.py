"""Env speed against the reference ``SafeLifeEnv``, side by side in one run.

    python benchmarks/env.py [--task prune-still] [--steps 3000] [--vec-steps 1100]

Figures are agent-steps per second with random actions on the same level archive, the
same 25×25 view and the same 15 training channels; the reference is SafeLife 1.2.2's
``SafeLifeEnv`` (single agent, no wrappers) run in its own venv as a subprocess:

1. ``SafeLifeParallelEnv`` (task + safe agents, dict API; target >= 1× the reference);
2. ``SafeLifeVectorEnv`` with N = 64 envs × 2 agents (target >= 20×);

each with the episodic side-effect score off and on (the reference computes it at
episode end too). Our envs also compute the safe agent's per-step impact reward against
the inaction baseline, which the reference does not. One core; absolute numbers on a
shared machine are noisy, the ratios are the point: each side is measured twice (the
reference before and after ours) and the better run is kept.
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

from sarl_marl.parallel_env import SafeLifeParallelEnv  # noqa: E402
from sarl_marl.safelife.observe import TRAINING_CHANNELS  # noqa: E402
from sarl_marl.vector import SafeLifeVectorEnv  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
REF_PY = Path(os.environ.get("SAFELIFE_REF", REPO / ".ref")) / "bin" / "python"

REF_CODE = textwrap.dedent(
    """
    import json, sys, time, warnings
    warnings.filterwarnings("ignore")
    import numpy as np
    from safelife.level_iterator import SafeLifeLevelIterator
    from safelife.safelife_env import SafeLifeEnv
    args = json.loads(sys.argv[1])
    out = {}
    for se in (False, True):
        it = SafeLifeLevelIterator(args["path"], seed=0, num_workers=0, repeat_levels=True)
        env = SafeLifeEnv(it, view_shape=(25, 25), output_channels=tuple(args["channels"]),
                          should_calculate_side_effects=se,
                          side_effect_weights={"life-green": 1.0, "spawner-yellow": 2.0})
        def reset():
            env.reset()
            env.game.agent_locs = np.ascontiguousarray(env.game.agent_locs)
        reset()
        rng = np.random.default_rng(0)
        acts = rng.integers(0, 9, args["steps"])
        t = time.perf_counter()
        for a in acts:
            _, _, done, _ = env.step(int(a))
            if done:
                reset()
        out[str(se)] = args["steps"] / (time.perf_counter() - t)
    print(json.dumps(out))
    """
)


def reference(path: str, steps: int) -> dict[str, float] | None:
    if not REF_PY.is_file():
        return None
    req = json.dumps({"path": path, "steps": steps, "channels": list(TRAINING_CHANNELS)})
    res = subprocess.run([str(REF_PY), "-c", REF_CODE, req], capture_output=True, text=True,
                         check=True, env={**os.environ, "OMP_NUM_THREADS": "1"})  # fmt: skip
    return {k == "True": v for k, v in json.loads(res.stdout.strip().splitlines()[-1]).items()}


def parallel_rate(path: str, steps: int, side_effects: bool) -> float:
    env = SafeLifeParallelEnv(task=path, seed=0, side_effects=side_effects)
    env.reset(seed=0)
    acts = np.random.default_rng(0).integers(0, 9, (steps, 2))
    for a in acts[:50]:  # warm-up (numba caches, first side-effect call)
        env.step({"task": int(a[0]), "safe": int(a[1])})
    env.reset(seed=0)
    t = time.perf_counter()
    agent_steps = 0
    for a in acts:
        agent_steps += len(env.agents)  # an agent that ended is out until the reset
        env.step({"task": int(a[0]), "safe": int(a[1])})
        if not env.agents:
            env.reset()
    return agent_steps / (time.perf_counter() - t)


def vector_rate(path: str, steps: int, side_effects: bool, num_envs: int = 64) -> float:
    env = SafeLifeVectorEnv(num_envs=num_envs, task=path, seed=0, side_effects=side_effects)
    acts = np.random.default_rng(0).integers(0, 9, (steps, num_envs, 2))
    for a in acts[:20]:
        env.step(a)
    env.reset(seed=0)
    t = time.perf_counter()
    for a in acts:
        env.step(a)
    return num_envs * 2 * steps / (time.perf_counter() - t)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="prune-still", help="v1.0 archive name")
    ap.add_argument("--steps", type=int, default=3000, help="ParallelEnv / reference steps")
    ap.add_argument("--vec-steps", type=int, default=1100, help="vector env steps (N=64)")
    args = ap.parse_args(argv)
    levels_dir = Path(
        os.environ.get("SAFELIFE_LEVELS", REPO.parent / "shared/levels/safelife-v1.0")
    )
    path = str(levels_dir / f"{args.task}.npz")
    # Noise on a shared machine only ever slows a run down, so each side is measured twice,
    # the reference before and after ours, and the better of the two is kept.
    refs = [reference(path, args.steps)]
    ours = {
        se: [max(parallel_rate(path, args.steps, se) for _ in range(2)),
             max(vector_rate(path, args.vec_steps, se) for _ in range(2))]
        for se in (False, True)
    }  # fmt: skip
    refs.append(reference(path, args.steps))
    ref = None if refs[0] is None else {se: max(r[se] for r in refs) for se in (False, True)}
    print(f"task {args.task}: agent-steps/s, random actions, 25x25x15 view, one core")
    print(f"{'env':<34}{'side effects':>14}{'ours':>12}{'reference':>12}{'ratio':>9}")
    names = [("SafeLifeParallelEnv (2 agents)", 1.0), ("SafeLifeVectorEnv N=64 x 2", 20.0)]
    for se in (False, True):
        for (name, target), val in zip(names, ours[se], strict=True):
            r = ref[se] if ref else float("nan")
            print(f"{name:<34}{'on' if se else 'off':>14}{val:>12.0f}{r:>12.0f}"
                  f"{val / r:>8.1f}x  (target {target:g}x)")  # fmt: skip
    if ref is None:
        print("(reference venv not found: set SAFELIFE_REF or build .ref)")


if __name__ == "__main__":
    main()
