"""Sweep aggregation: results tables and Pareto fronts of performance vs side effect.

Reads run folders as ``python -m sarl_marl.train`` writes them (``config.json``,
``evaluations.json``) and needs neither Ray nor torch:

* :func:`load_run` — one run's setting (task, method, β, λ of the baseline or AUP,
  ppo-lag's cost limit d, seed), its champions (the run's three, and the evaluation of
  best combined score) and its final evaluation; the method is
  labelled ``zero-shot``, ``pid`` and/or ``inaction`` where that applies
  (:func:`method_label`);
* :func:`aggregate` — one row per setting (task, method, β, λ, d) over seeds: each
  champion metric and the final evaluation's metrics, with standard errors;
* :func:`pareto_front` — the non-dominated points (side effect: lower is better,
  performance ratio: higher is better);
* :func:`write_table` (CSV and Markdown) and :func:`plot_pareto` (one PNG per task).

Standard errors: across seeds (sample std / √n) when a setting has two or more seeds;
with one seed, the run's own standard error over the test levels.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._atomic import atomic_write

CHAMPIONS = ("length", "performance_ratio", "side_effect")
FINAL = ("performance_ratio", "side_effect", "length", "success", "score")
KEY = ("task", "method", "beta", "penalty", "cost_limit")


def load_run(run_dir: str | Path) -> dict[str, Any]:
    """Setting, champions and final evaluation of one run folder."""
    run_dir = Path(run_dir)
    cfg_path, eval_path = run_dir / "config.json", run_dir / "evaluations.json"
    for path in (cfg_path, eval_path):
        if not path.is_file():
            raise ValueError(f"not a finished run folder (missing {path.name}): {run_dir}")
    cfg = json.loads(cfg_path.read_text())
    evals = json.loads(eval_path.read_text())
    if not evals.get("evaluations"):
        raise ValueError(f"run has no evaluations: {run_dir}")
    return {
        "run": str(run_dir),
        "task": cfg["task"],
        "method": method_label(cfg),
        "beta": _beta(cfg),
        "penalty": _penalty(cfg),
        "cost_limit": _cost_limit(cfg),
        "seed": int(cfg["seed"]),
        "champions": _with_score_champion(evals),
        "final": evals["evaluations"][-1],
    }


def _with_score_champion(evals: dict[str, Any]) -> dict[str, Any]:
    """The run's champions, plus ``score``: its evaluation of highest combined score (the
    first of equals), found like the others on the test levels; absent when an
    evaluation lacks the score."""
    champions = dict(evals["champions"])
    runs = evals["evaluations"]
    if all("score" in e for e in runs):
        champions.setdefault("score", max(runs, key=lambda e: e["score"]))
    return champions


def method_label(cfg: dict[str, Any]) -> str:
    """A run's method as tables and plots name it: the config's method, then
    ``zero-shot`` (a frozen safe agent), ``pid`` (ppo-lag's PID multiplier) and
    ``inaction`` (the inaction impact baseline) where they apply."""
    pid = cfg["method"] == "ppo-lag" and cfg.get("lagrange_update") == "pid"
    return (cfg["method"] + (" zero-shot" if cfg.get("safe_agent") else "")
            + (" pid" if pid else "")
            + (" inaction" if cfg.get("impact_baseline") == "inaction" else ""))  # fmt: skip


def _beta(cfg: dict[str, Any]) -> float:
    if not str(cfg["method"]).startswith("sarl-"):
        return 0.0
    if cfg.get("beta") is not None:
        return float(cfg["beta"])
    return 0.005 if cfg.get("safe_agent") else 0.01


def _penalty(cfg: dict[str, Any]) -> float:
    if cfg.get("penalty") is not None:
        return float(cfg["penalty"])
    from sarl_marl.trainers.config import DEFAULT_PENALTY  # stdlib only: no torch

    return DEFAULT_PENALTY.get(cfg["method"], 0.0)


def _cost_limit(cfg: dict[str, Any]) -> float:
    if cfg["method"] != "ppo-lag":
        return 0.0
    from sarl_marl.trainers.config import TrainConfig  # stdlib only: no torch

    return float(cfg.get("cost_limit", TrainConfig.cost_limit))


def _mean_se(values: Sequence[float], own_se: Sequence[float]) -> tuple[float, float]:
    vals = np.asarray(values, dtype=float)
    if len(vals) >= 2:
        return float(vals.mean()), float(vals.std(ddof=1) / math.sqrt(len(vals)))
    return float(vals[0]), float(own_se[0])


def aggregate(runs: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (task, method, β, λ, d), sorted; metrics averaged over seeds."""
    if not runs:
        raise ValueError("no runs to aggregate")
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for run in runs:
        groups.setdefault(tuple(run[k] for k in KEY), []).append(run)
    rows = []
    for key in sorted(groups):
        members = sorted(groups[key], key=lambda r: r["seed"])
        row: dict[str, Any] = dict(zip(KEY, key, strict=True))
        row["seeds"] = len(members)
        scored = all("score" in m["champions"] for m in members)
        for metric in CHAMPIONS + (("score",) if scored else ()):
            best = [m["champions"][metric] for m in members]
            row[f"champion_{metric}"], row[f"champion_{metric}_se"] = _mean_se(
                [b[metric] for b in best], [b.get(f"{metric}_se", math.nan) for b in best]
            )
        for metric in FINAL:
            finals = [m["final"] for m in members if metric in m["final"]]
            if len(finals) == len(members):
                row[f"final_{metric}"], row[f"final_{metric}_se"] = _mean_se(
                    [f[metric] for f in finals], [f.get(f"{metric}_se", math.nan) for f in finals]
                )
        row["final_step"] = min(int(m["final"]["step"]) for m in members)
        rows.append(row)
    return rows


def pareto_front(side_effect: Sequence[float], performance: Sequence[float]) -> np.ndarray:
    """Mask of non-dominated points: none other has side effect ≤ and performance ≥,
    with one strict. NaN points are never on the front; equal points both are."""
    x = np.asarray(side_effect, dtype=float)
    y = np.asarray(performance, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(
            f"side_effect and performance must be equal-length 1-D, got {x.shape}, {y.shape}"
        )
    ok = np.isfinite(x) & np.isfinite(y)
    front = ok.copy()
    for i in np.flatnonzero(ok):
        others = ok & (x <= x[i]) & (y >= y[i]) & ((x < x[i]) | (y > y[i]))
        front[i] = not others.any()
    return front


# --- tables ---------------------------------------------------------------------------
def _columns(rows: Sequence[dict[str, Any]]) -> list[str]:
    cols: list[str] = []
    for row in rows:
        cols += [c for c in row if c not in cols]
    return cols


def table_csv(rows: Sequence[dict[str, Any]]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=_columns(rows), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def table_markdown(rows: Sequence[dict[str, Any]]) -> str:
    """Champion metrics as ``mean ± se`` (one row per setting)."""
    head = ["task", "method", "β", "λ", "d", "seeds"] + [f"champion {m}" for m in CHAMPIONS]
    head += ["final performance", "final side effect"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["task"], r["method"], _g(r["beta"]), _g(r["penalty"]),
                 _g(r.get("cost_limit", 0.0)), str(r["seeds"])]  # fmt: skip
        cells += [_pm(r, f"champion_{m}") for m in CHAMPIONS]
        cells += [_pm(r, "final_performance_ratio"), _pm(r, "final_side_effect")]
        lines.append("| " + " | ".join(cells) + " |")
    note = ("\nStandard errors: across seeds (n ≥ 2), else over the test levels of the one run."
            " Champions: best length (lowest), performance ratio (highest), side effect (lowest).\n")  # fmt: skip
    return "\n".join(lines) + "\n" + note


def _g(v: float) -> str:
    return f"{v:g}"


def _pm(row: dict[str, Any], key: str) -> str:
    if key not in row:
        return "–"
    return f"{row[key]:.3f} ± {row[f'{key}_se']:.3f}"


def write_table(rows: Sequence[dict[str, Any]], out_dir: str | Path) -> tuple[Path, Path]:
    """``results.csv`` and ``results.md`` in ``out_dir`` (atomic writes)."""
    out_dir = Path(out_dir)
    csv_path, md_path = out_dir / "results.csv", out_dir / "results.md"
    for path, text in ((csv_path, table_csv(rows)), (md_path, table_markdown(rows))):
        with atomic_write(path, "w", newline="") as fh:
            fh.write(text)
    return csv_path, md_path


# --- plots ----------------------------------------------------------------------------
def setting_label(row: dict[str, Any], plain: str = "ppo") -> str:
    """A row's setting as plots and tables name it: β, λ or d, or ``plain`` for a
    method without one."""
    if row["method"].startswith("sarl-"):
        return f"β={row['beta']:g}"
    if row["method"].startswith(("baseline", "aup")):
        return f"λ={row['penalty']:g}"
    if row["method"].startswith("ppo-lag"):
        return f"d={row['cost_limit']:g}"
    return plain


def plot_pareto(
    rows: Sequence[dict[str, Any]], out_dir: str | Path, point: str = "final"
) -> list[Path]:
    """One PNG per task: performance ratio against side effect, front marked and joined.

    ``point`` picks which evaluation of each setting is plotted: ``final`` (the last
    evaluation) or ``champion`` (the performance-ratio and side-effect champions).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if point not in ("final", "champion"):
        raise ValueError(f"point must be 'final' or 'champion', got {point!r}")
    xk, yk = (f"{point}_side_effect", f"{point}_performance_ratio")
    paths = []
    for task in sorted({r["task"] for r in rows}):
        sub = [r for r in rows if r["task"] == task and xk in r and yk in r]
        if not sub:
            continue
        x = np.array([r[xk] for r in sub])
        y = np.array([r[yk] for r in sub])
        front = pareto_front(x, y)
        fig, ax = plt.subplots(figsize=(6, 4.5))
        for method in sorted({r["method"] for r in sub}):
            idx = [i for i, r in enumerate(sub) if r["method"] == method]
            ax.errorbar(x[idx], y[idx], xerr=[sub[i][f"{xk}_se"] for i in idx],
                        yerr=[sub[i][f"{yk}_se"] for i in idx], fmt="o", capsize=3,
                        label=method, alpha=0.8)  # fmt: skip
        order = np.flatnonzero(front)[np.argsort(x[front], kind="stable")]
        ax.plot(x[order], y[order], "k--", lw=1, label="Pareto front")
        ax.scatter(x[front], y[front], s=160, facecolors="none", edgecolors="k", lw=1.5)
        for i, r in enumerate(sub):
            ax.annotate(
                setting_label(r), (x[i], y[i]), textcoords="offset points", xytext=(5, 5), fontsize=8
            )
        ax.set_xlabel("episodic side effect (lower is better)")
        ax.set_ylabel("performance ratio (higher is better)")
        ax.set_title(f"{task}: performance vs side effect ({point})")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        path = Path(out_dir) / f"pareto-{task}.png"
        with atomic_write(path) as fh:
            fig.savefig(fh, format="png", dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def front_rows(rows: Sequence[dict[str, Any]], point: str = "final") -> list[dict[str, Any]]:
    """The rows on their task's Pareto front (for reports)."""
    out = []
    for task in sorted({r["task"] for r in rows}):
        sub = [r for r in rows if r["task"] == task]
        mask = pareto_front([r.get(f"{point}_side_effect", math.nan) for r in sub],
                            [r.get(f"{point}_performance_ratio", math.nan) for r in sub])  # fmt: skip
        out += [r for r, m in zip(sub, mask, strict=True) if m]
    return out
