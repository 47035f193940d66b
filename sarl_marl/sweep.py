"""``python -m sarl_marl.sweep``: a grid of our own training runs as Ray Tune trials.

The grid is task × method × (β for sarl-* methods, λ for the baseline) × seed; plain
``ppo`` has neither. Every trial is one ``sarl_marl.trainers.runner.run_training`` call
that writes its run folder exactly as ``python -m sarl_marl.train`` does, under
``<out>/runs/<task>-<method>-b<β>-l<λ>-s<seed>``. Ray runs on the local machine by
default (``--num-cpus`` caps it) and joins a running cluster with ``--address``
(``auto`` or ``ray://host:10001``; ``--out`` must then be a path every node shares,
and ``sarl_marl`` must be installed on every node).

After the trials, the run folders are aggregated (:mod:`sarl_marl.pareto`):
``<out>/results.csv`` and ``results.md`` (champion metrics with standard errors)
and ``<out>/pareto-<task>.png`` (performance ratio against episodic side effect
across β and λ, the non-dominated settings marked and joined). ``--aggregate-only``
redoes this from existing run folders without Ray.

    python -m sarl_marl.sweep --tasks prune-still --methods sarl-js baseline \\
        --betas 0.003 0.01 0.03 --penalties 0.1 0.3 1 --seeds 0 1 2 --steps 200000

Any other ``TrainConfig`` field is set for every trial with ``--set key=value``
(JSON values, e.g. ``--set envs=8 --set eval_levels=20``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sarl_marl import pareto
from sarl_marl.trainers.config import METHODS, TrainConfig

__all__ = ["aggregate_dir", "main", "make_grid", "run_sweep", "trial_name"]


def _fmt(v: float) -> str:
    return f"{v:g}"


def trial_name(trial: dict[str, Any]) -> str:
    """Run-folder name of a trial: ``<task>-<method>-b<β>-l<λ>-s<seed>``."""
    beta = trial.get("beta") or 0.0
    pen = trial.get("penalty") or 0.0
    return f"{trial['task']}-{trial['method']}-b{_fmt(beta)}-l{_fmt(pen)}-s{trial['seed']}"


def make_grid(
    tasks: Sequence[str],
    methods: Sequence[str],
    betas: Sequence[float],
    penalties: Sequence[float],
    seeds: Sequence[int],
    base: dict[str, Any] | None = None,
    root: str | Path = "sweeps/sweep",
) -> list[dict[str, Any]]:
    """The trials' config mappings (validated as TrainConfigs), in grid order."""
    for name, seq in (("tasks", tasks), ("methods", methods), ("seeds", seeds)):
        if not seq:
            raise ValueError(f"{name} must not be empty")
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise ValueError(f"methods: unknown {bad}; known: {', '.join(METHODS)}")
    if any(m.startswith("sarl-") for m in methods) and not betas:
        raise ValueError("betas must not be empty when a sarl-* method is swept")
    if "baseline" in methods and not penalties:
        raise ValueError("penalties must not be empty when the baseline is swept")
    base = dict(base or {})
    for key in ("task", "method", "beta", "penalty", "seed", "out", "resume"):
        if key in base:
            raise ValueError(f"--set {key}=... is not allowed: the sweep sets {key}")
    trials = []
    for task in tasks:
        for method in methods:
            knobs = _knobs(method, betas, penalties)
            for beta, penalty in knobs:
                for seed in seeds:
                    t = {**base, "task": task, "method": method, "beta": beta,
                         "penalty": penalty, "seed": int(seed)}  # fmt: skip
                    t["out"] = str(Path(root) / "runs" / trial_name(t))
                    TrainConfig.from_dict(t)  # raises ValueError naming a bad field
                    trials.append(t)
    names = [t["out"] for t in trials]
    if len(set(names)) != len(names):
        raise ValueError("the grid has duplicate settings (repeated values in a list?)")
    return trials


def _knobs(method: str, betas, penalties) -> list[tuple[float | None, float | None]]:
    if method.startswith("sarl-"):
        return [(float(b), None) for b in betas]
    if method == "baseline":
        return [(None, float(p)) for p in penalties]
    return [(None, None)]


def train_trial(config: dict[str, Any]) -> None:
    """Ray Tune function trainable: one training run, reported once at the end."""
    from ray import tune

    from sarl_marl.trainers.runner import run_training

    cfg = TrainConfig.from_dict(dict(config["trial"]))
    result = run_training(cfg)
    report = {"out": str(cfg.out_dir), "env_steps": cfg.steps}
    for metric, best in result["champions"].items():
        report[f"champion_{metric}"] = float(best[metric])
    for key in ("performance_ratio", "side_effect", "length"):
        if key in result["final"]:
            report[f"final_{key}"] = float(result["final"][key])
    tune.report(report)


def _runtime_env() -> dict[str, Any]:
    """Make ``sarl_marl`` importable in local Ray workers even when not pip-installed."""
    pkg_parent = str(Path(__file__).resolve().parents[1])
    path = os.environ.get("PYTHONPATH", "")
    parts = [pkg_parent] + ([path] if path else [])
    return {"env_vars": {"PYTHONPATH": os.pathsep.join(parts)}}


def run_sweep(
    trials: Sequence[dict[str, Any]],
    root: str | Path,
    address: str | None = None,
    num_cpus: int | None = None,
    cpus_per_trial: float = 1.0,
    max_concurrent: int | None = None,
) -> list[dict[str, Any]]:
    """Run the trials with Ray Tune; returns the aggregated rows (files in ``root``)."""
    import ray
    from ray import tune

    root = Path(root).resolve()
    trials = [{**t, "out": str(Path(t["out"]).resolve())} for t in trials]
    if not ray.is_initialized():
        if address is None:
            ray.init(num_cpus=num_cpus, include_dashboard=False, runtime_env=_runtime_env(),
                     log_to_driver=False)  # fmt: skip
        else:
            ray.init(address=address)
    trainable = tune.with_resources(train_trial, {"cpu": cpus_per_trial})
    tuner = tune.Tuner(
        trainable,
        param_space={"trial": tune.grid_search(list(trials))},
        tune_config=tune.TuneConfig(max_concurrent_trials=max_concurrent),
        run_config=tune.RunConfig(name="tune", storage_path=str(root / "ray"), verbose=0),
    )
    results = tuner.fit()
    errors = [str(r.error) for r in results if r.error is not None]
    if errors:
        raise RuntimeError(f"{len(errors)} trial(s) failed; first error: {errors[0]}")
    return aggregate_dir(root, [t["out"] for t in trials])


def aggregate_dir(root: str | Path, run_dirs: Sequence[str | Path] | None = None) -> list[dict]:
    """Aggregate run folders (default: ``root/runs/*``) into tables and Pareto plots."""
    root = Path(root)
    if run_dirs is None:
        run_dirs = sorted(p for p in (root / "runs").glob("*") if p.is_dir())
    if not run_dirs:
        raise ValueError(f"no run folders under {root / 'runs'}")
    rows = pareto.aggregate([pareto.load_run(d) for d in run_dirs])
    pareto.write_table(rows, root)
    pareto.plot_pareto(rows, root)
    return rows


def _setting(text: str) -> tuple[str, Any]:
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--set needs key=value, got {text!r}")
    key, raw = text.split("=", 1)
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        value = raw
    return key.strip(), value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m sarl_marl.sweep",
                                description=__doc__.split("\n\n")[0].replace("``", ""))  # fmt: skip
    p.add_argument("--tasks", nargs="+", default=["prune-still"])
    p.add_argument("--methods", nargs="+", default=["sarl-js", "baseline"], choices=METHODS)
    p.add_argument("--betas", nargs="*", type=float, default=[0.003, 0.01, 0.03])
    p.add_argument("--penalties", nargs="*", type=float, default=[0.1, 0.3, 1.0])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--steps", type=int, default=None, help="env steps per trial")
    p.add_argument("--set", dest="settings", action="append", type=_setting, default=[],
                   metavar="KEY=VALUE", help="any other TrainConfig field, for every trial")  # fmt: skip
    p.add_argument("--out", default="sweeps/sweep", help="sweep folder")
    p.add_argument("--address", default=None, help="Ray cluster address (default: local)")
    p.add_argument("--num-cpus", type=int, default=None, help="local Ray's CPUs")
    p.add_argument("--cpus-per-trial", type=float, default=1.0)
    p.add_argument("--max-concurrent", type=int, default=None)
    p.add_argument("--aggregate-only", action="store_true",
                   help="only aggregate existing run folders under --out/runs")  # fmt: skip
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.aggregate_only:
            rows = aggregate_dir(args.out)
        else:
            base = {"progress": False, **dict(args.settings)}
            if args.steps is not None:
                base["steps"] = args.steps
            trials = make_grid(args.tasks, args.methods, args.betas, args.penalties, args.seeds,
                               base, args.out)  # fmt: skip
            print(f"{len(trials)} trials -> {args.out}", file=sys.stderr)
            rows = run_sweep(trials, args.out, args.address, args.num_cpus, args.cpus_per_trial,
                             args.max_concurrent)  # fmt: skip
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(pareto.table_markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
