"""Statistical match of our procedural levels against SafeLife 1.2.2's generator.

For each config, generates ``--n`` levels with our generator and ``--n`` with the
reference (run as a black box in its own venv: its level iterator over
``random/<config>`` with a seed, one subprocess per config), then compares per-level
means of: every cell type × colour on the board, goal cells per colour, red cells,
failed pattern layers (SafeLife logs them; we count them) and available / required
points (both computed by our engine from the stored boards, so the metric is the
same code on both sides). A mean passes when it is within 15 % of the reference's, or
within 1 cell / point when counts are small. ``z`` is the difference in standard errors
of the two means; ``--self-check`` also compares the reference with itself on other
seeds, which shows how often the tolerance fails from sampling alone.

    python benchmarks/procgen_stats.py [--n 200] [--configs prune-still,...] [--seed 1]

A ``--configs`` entry ending in ``.yaml`` is a SafeLife-style file given to both sides.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from sarl_marl.safelife import cells as c  # noqa: E402
from sarl_marl.safelife import engine  # noqa: E402
from sarl_marl.safelife.level import Level  # noqa: E402
from sarl_marl.safelife.level_sets import make_level_source  # noqa: E402
from sarl_marl.safelife.procgen import CONFIG_NAMES  # noqa: E402
from sarl_marl.safelife.procgen.config import MULTI_AGENT_CONFIG_NAMES  # noqa: E402

#: run inside the reference venv: argv = config, n, seed, output .npz
REFERENCE_SCRIPT = r"""
import logging, sys, time
import numpy as np
from safelife.level_iterator import SafeLifeLevelIterator

class Count(logging.Handler):
    n = 0
    def emit(self, record):
        if "num_retries exceeded" in record.getMessage():
            Count.n += 1

logging.getLogger("safelife").addHandler(Count())
logging.getLogger("safelife").setLevel(logging.DEBUG)
logging.getLogger("safelife").propagate = False
name, n, seed, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
path = name if name.endswith((".yaml", ".json")) else "random/" + name
it = SafeLifeLevelIterator(path, seed=seed, num_workers=0)
rec = {k: [] for k in ("board", "goals", "agent_locs", "points_table", "min_performance",
                       "seconds", "failed_layers")}
for _ in range(n):
    before = Count.n
    t = time.perf_counter()
    g = next(it)
    rec["seconds"].append(time.perf_counter() - t)
    rec["failed_layers"].append(Count.n - before)
    rec["board"].append(np.array(g.board))
    rec["goals"].append(np.array(g.goals))
    rec["agent_locs"].append(np.array(g.agent_locs).reshape(-1, 2))
    rec["points_table"].append(np.array(g.points_table))
    rec["min_performance"].append(float(g.min_performance))
np.savez(out, **{k: np.array(v) for k, v in rec.items()})
"""

_BASE_NAMES = {
    c.LIFE: "life", c.HARD_LIFE: "hard-life", c.WALL: "wall", c.CRATE: "crate",
    c.TREE: "tree", c.PLANT: "plant", c.SPAWNER: "spawner", c.HARD_SPAWNER: "hard-spawner",
    c.FOUNTAIN: "fountain", c.ICE_CUBE: "ice-cube", c.WEED: "weed", c.PARASITE: "parasite",
}  # fmt: skip
_COLORS = ("k", "r", "g", "y", "b", "m", "c", "w")


def reference_python() -> Path | None:
    env = os.environ.get("SAFELIFE_REF")
    exe = (Path(env) if env else REPO / ".ref") / "bin" / "python"
    return exe if exe.exists() else None


def run_reference(config: str, n: int, seed: int) -> dict[str, np.ndarray]:
    """Generate ``n`` reference levels (and per-level seconds, failed layers)."""
    exe = reference_python()
    if exe is None:
        raise SystemExit("reference venv not found (.ref or $SAFELIFE_REF)")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "ref.npz"
        subprocess.run([str(exe), "-c", REFERENCE_SCRIPT, config, str(n), str(seed), str(out)],
                       check=True, cwd=tmp)  # fmt: skip
        with np.load(out) as data:
            return {k: data[k] for k in data.files}


def level_metrics(board: np.ndarray, goals: np.ndarray) -> dict[str, float]:
    """Counts of one level: cell types × colour, goal colours, red cells."""
    out: dict[str, float] = defaultdict(float)
    plain = board & ~np.uint16(c.COLOR_MASK | c.ORIENTATION_MASK)
    colour = c.color_index(board)
    for value, name in _BASE_NAMES.items():
        sel = plain == value
        for k in np.flatnonzero(np.bincount(colour[sel], minlength=8)):
            out[f"{name}-{_COLORS[k]}"] += float((colour[sel] == k).sum())
    out["empty"] = float((board == 0).sum())
    out["red cells"] = float(((colour == 1) & ((board & c.EXIT) == 0)).sum())
    gcol = c.color_index(goals)
    for k in range(1, 8):
        out[f"goal-{_COLORS[k]}"] = float((gcol == k).sum())
    return out


def per_level(levels: list[Level], failed: list[int]) -> list[dict[str, float]]:
    """Every metric of every level (missing metrics are 0)."""
    rows = [level_metrics(lv.board, lv.goals) for lv in levels]
    state = engine.init_state(levels, list(range(len(levels))))
    for r, avail, req, f in zip(rows, state.available, state.required, failed, strict=True):
        for a in range(len(avail)):  # agent 0 unnamed; others (multi-agent configs) by index
            tag = f" (agent {a})" if a else ""
            r[f"available points{tag}"] = float(avail[a])
            r[f"required points{tag}"] = float(req[a])
        r["failed pattern layers"] = float(f)
    keys = sorted({k for r in rows for k in r})
    return [{k: r.get(k, 0.0) for k in keys} for r in rows]


def summarise(levels: list[Level], failed: list[int]) -> dict[str, float]:
    """Mean of every metric over the levels, plus failed layers and points."""
    rows = per_level(levels, failed)
    return {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}


def standard_errors(levels: list[Level], failed: list[int]) -> dict[str, float]:
    """Standard error of each mean (sample std / sqrt(n))."""
    rows = per_level(levels, failed)
    return {k: float(np.std([r[k] for r in rows], ddof=1) / np.sqrt(len(rows))) for k in rows[0]}


def reference_levels(data: dict[str, np.ndarray]) -> list[Level]:
    return [
        Level(board=b, goals=g, agent_locs=a, points_table=t, min_performance=m)
        for b, g, a, t, m in zip(data["board"], data["goals"], data["agent_locs"],
                                 data["points_table"], data["min_performance"], strict=True)
    ]  # fmt: skip


def our_levels(config: str, n: int, seed: int) -> tuple[list[Level], list[int]]:
    src = make_level_source(config, seed)
    levels, failed = [], []
    for _ in range(n):
        before = src.gen_stats.failed_layers
        lv, _ = src.next()
        levels.append(lv)
        failed.append(src.gen_stats.failed_layers - before)
    return levels, failed


def compare(ref: dict[str, float], ours: dict[str, float]) -> list[tuple[str, float, float, bool]]:
    rows = []
    for k in sorted(set(ref) | set(ours)):
        r, o = ref.get(k, 0.0), ours.get(k, 0.0)
        if r < 0.05 and o < 0.05:
            continue
        ok = abs(o - r) <= max(0.15 * abs(r), 1.0)
        rows.append((k, r, o, ok))
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=200, help="levels per config and side")
    ap.add_argument("--configs", default=",".join(CONFIG_NAMES + MULTI_AGENT_CONFIG_NAMES))
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", help="also write the table to this JSON file")
    ap.add_argument("--self-check", action="store_true",
                    help="also compare the reference with itself on other seeds")  # fmt: skip
    args = ap.parse_args(argv)
    table, n_bad, n_self = {}, 0, 0
    for name in args.configs.split(","):
        data = run_reference(name, args.n, args.seed)
        ref_lv, ref_failed = reference_levels(data), list(data["failed_layers"])
        ours_lv, ours_failed = our_levels(name, args.n, args.seed + 1)
        ref, ours = summarise(ref_lv, ref_failed), summarise(ours_lv, ours_failed)
        se_r, se_o = standard_errors(ref_lv, ref_failed), standard_errors(ours_lv, ours_failed)
        rows = compare(ref, ours)
        table[name] = rows
        print(f"\n== {name}  ({args.n} levels each)")
        print(f"{'metric':24s} {'reference':>10s} {'ours':>10s} {'ratio':>7s} {'z':>6s}  ok")
        for k, r, o, ok in rows:
            ratio = o / r if r else float("inf")
            se = np.hypot(se_r.get(k, 0.0), se_o.get(k, 0.0))
            z = (o - r) / se if se > 0 else 0.0
            print(f"{k:24s} {r:10.2f} {o:10.2f} {ratio:7.2f} {z:6.1f}  {'yes' if ok else 'NO'}")
            n_bad += not ok
        if args.self_check:  # the reference against itself on other seeds: the noise floor
            other = run_reference(name, args.n, args.seed + 1000)
            again = summarise(reference_levels(other), list(other["failed_layers"]))
            bad = [k for k, _, _, ok in compare(ref, again) if not ok]
            n_self += len(bad)
            print(f"reference vs reference (seed {args.seed + 1000}): "
                  f"{len(bad)} outside the tolerance {bad}")  # fmt: skip
    print(f"\n{n_bad} metric(s) outside the tolerance (15 % or 1 cell)")
    if args.self_check:
        print(f"reference vs itself on other seeds: {n_self} metric(s) outside the tolerance")
    if args.json:
        Path(args.json).write_text(json.dumps(table, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
