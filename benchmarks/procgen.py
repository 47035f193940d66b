"""Generation speed: seconds per level, ours vs SafeLife 1.2.2, side by side.

For each config, times ``--n`` levels of our generator (one process, after a warm-up
level so numba compilation is excluded; the compile time is printed separately) and
``--n`` levels of the reference generator (its level iterator with ``num_workers=0``,
timed per level inside the reference venv, in the same run). Prints median and 90th
percentile seconds per level and the reference / ours ratios. Both sides generate the
same seeds ``--repeats`` times (default 3), alternating reference and ours, and keep each
level's best time: the work is the same each time, so the spread is the shared
machine's noise.

    python benchmarks/procgen.py [--n 20] [--n-navigation 6] [--configs a,b]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from procgen_stats import REPO, run_reference  # noqa: E402

sys.path.insert(0, str(REPO))
from sarl_marl.safelife.procgen import CONFIG_NAMES, generate, load_config  # noqa: E402

SLOW = ("navigation",)


def time_ours(config: str, n: int, seed: int) -> np.ndarray:
    """Seconds per level of our generator, one pass over the seeds."""
    cfg = load_config(config)
    out = []
    for child in np.random.SeedSequence(seed).spawn(n):
        t = time.perf_counter()
        generate(cfg, child)
        out.append(time.perf_counter() - t)
    return np.array(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20, help="levels per config and side")
    ap.add_argument("--n-navigation", type=int, default=6, help="levels for navigation (slow)")
    ap.add_argument("--configs", default=",".join(CONFIG_NAMES))
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--repeats", type=int, default=3,
                    help="runs of each level per side; the best time of a level is kept")  # fmt: skip
    args = ap.parse_args(argv)
    t = time.perf_counter()
    generate("append-dynamic", 0)
    generate("navigation", 0)
    print(f"warm-up (numba compile or cache load): {time.perf_counter() - t:.1f} s")
    head = (f"{'config':18s} {'n':>3s} | {'ref med':>8s} {'ref p90':>8s} | {'ours med':>8s} "
            f"{'ours p90':>8s} | {'x med':>6s} {'x p90':>6s}")  # fmt: skip
    print(head)
    print("-" * len(head))
    worst = np.inf
    for name in args.configs.split(","):
        n = args.n_navigation if name in SLOW else args.n
        refs, ours = [], []
        for _ in range(args.repeats):  # alternate the sides so drifts hit both
            refs.append(run_reference(name, n, args.seed)["seconds"])
            ours.append(time_ours(name, n, args.seed))
        ref, ours = np.min(refs, axis=0), np.min(ours, axis=0)
        rm, rp = np.median(ref), np.percentile(ref, 90)
        om, op = np.median(ours), np.percentile(ours, 90)
        worst = min(worst, rm / om)
        print(f"{name:18s} {n:3d} | {rm:8.4f} {rp:8.4f} | {om:8.4f} {op:8.4f} | "
              f"{rm / om:6.1f} {rp / op:6.1f}")  # fmt: skip
    print(f"smallest median speed-up: {worst:.1f}x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
