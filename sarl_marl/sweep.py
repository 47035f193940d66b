"""``python -m sarl_marl.sweep``: a grid of our own training runs as Ray Tune trials.

The grid is task × method × (β for sarl-* methods, λ for the baselines, AUP's final λ
for aup and aup-proj, the cost limit d for ppo-lag) × seed; plain ``ppo`` has none.
``baseline-inaction`` is the baseline with ``impact_baseline=inaction``, and
``ppo-lag-pid`` is ppo-lag with the PID multiplier (``lagrange_update=pid``; its gains as
set, e.g. ``--set lagrange_kp=0.2``). Every trial is one
``sarl_marl.trainers.runner.run_training`` call that writes its run folder exactly as
``python -m sarl_marl.train`` does, under ``<out>/runs/<task>-<method>-b<β>-l<λ>-s<seed>``
(``...-l<λ>-c<d>-s<seed>`` for ppo-lag and ppo-lag-pid). Ray runs on the local machine by
default (``--num-cpus`` caps it) and joins a running cluster with ``--address``
(``auto`` or ``ray://host:10001``; ``--out`` must then be a path every node shares,
and ``sarl_marl`` must be installed on every node).

After the trials, the run folders are aggregated (:mod:`sarl_marl.pareto`):
``<out>/results.csv`` and ``results.md`` (champion metrics with standard errors)
and ``<out>/pareto-<task>.png`` (performance ratio against episodic side effect
across β, λ and d, the non-dominated settings marked and joined). ``--aggregate-only``
redoes this from existing run folders without Ray.

    python -m sarl_marl.sweep --tasks prune-still --methods sarl-js baseline \\
        --betas 0.003 0.01 0.03 --penalties 0.1 0.3 1 --seeds 0 1 2 --steps 200000

Any other ``TrainConfig`` field is set for every trial with ``--set key=value``
(JSON values, e.g. ``--set envs=8 --set eval_levels=20``).

**Zero-shot SARL** is swept as the methods ``zero-shot-js`` and ``zero-shot-wd``
(β from ``--zero-shot-betas``, the paper's 0.005): the task agent is regularised by a
frozen safe agent trained on the paper's donor task (:data:`ZERO_SHOT_DONORS`:
append-still's Z for prune-still and prune-dynamic, prune-still's Z for append-still and
append-dynamic). ``--donors shipped`` (the default) takes the safe agent shipped with the
package under the donor task's name (:mod:`sarl_marl.trainers.pretrained`), the one a
user gets with ``--safe-agent append-still``; the same Z regularises every seed, and the
trials need no other trial. ``--donors grid`` takes the grid's own ``sarl-js`` run (β
0.01, same seed) on the donor task instead: those runs go first, and the zero-shot trials
start when they are done. (The safe agent never sees the task agent, so the sarl-js and
sarl-wd runs of one seed train the same Z.)

**Resumable**: a trial whose folder holds ``result.json`` is skipped; one with
checkpoints resumes from the newest. Either way the folder's config must equal the
trial's, else the trial fails naming the fields that differ (runs never mix). So the
same command, rerun after an interruption, finishes the grid. ``--backend local`` runs
the trials in ``--workers`` local processes instead of Ray.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sarl_marl import pareto
from sarl_marl.trainers.config import AUP_METHODS, METHODS, TrainConfig

if TYPE_CHECKING:  # the runner imports torch: only when a trial runs
    from sarl_marl.trainers.runner import Run

__all__ = ["SWEEP_METHODS", "ZERO_SHOT_DONORS", "aggregate_dir", "main", "make_grid",
           "open_run", "run_sweep", "run_trial", "trial_name"]  # fmt: skip

#: the sweep's methods: TrainConfig's, plus zero-shot SARL with a donor's safe agent
ZERO_SHOT = {"zero-shot-js": "sarl-js", "zero-shot-wd": "sarl-wd"}
#: methods that are a TrainConfig method with fixed settings
VARIANTS = {"baseline-inaction": ("baseline", {"impact_baseline": "inaction"}),
            "ppo-lag-pid": ("ppo-lag", {"lagrange_update": "pid"})}  # fmt: skip
SWEEP_METHODS = (*METHODS, *VARIANTS, *ZERO_SHOT)
#: the paper's zero-shot pairing: task -> the task whose safe agent regularises it
ZERO_SHOT_DONORS = {"prune-still": "append-still", "prune-dynamic": "append-still",
                    "append-still": "prune-still", "append-dynamic": "prune-still"}  # fmt: skip
DONOR_BETA = 0.01
#: where zero-shot trials take their safe agent from (see the module docstring)
DONORS = ("shipped", "grid")


def _fmt(v: float) -> str:
    return f"{v:g}"


def trial_name(trial: dict[str, Any]) -> str:
    """Run-folder name of a trial: ``<task>-<method>-b<β>-l<λ>-s<seed>`` (method
    ``zero-shot-js``/``-wd`` for zero-shot trials, ``baseline-inaction``,
    ``ppo-lag-pid``; ``-c<d>`` after λ for ppo-lag and ppo-lag-pid)."""
    beta = trial.get("beta") or 0.0
    pen = trial.get("penalty") or 0.0
    method = trial["method"]
    if trial.get("safe_agent"):
        method = {v: k for k, v in ZERO_SHOT.items()}[method]
    for name, (base, fixed) in VARIANTS.items():
        if method == base and all(trial.get(k) == v for k, v in fixed.items()):
            method = name
    limit = f"-c{_fmt(trial['cost_limit'])}" if trial["method"] == "ppo-lag" else ""
    return f"{trial['task']}-{method}-b{_fmt(beta)}-l{_fmt(pen)}{limit}-s{trial['seed']}"


def make_grid(
    tasks: Sequence[str],
    methods: Sequence[str],
    betas: Sequence[float],
    penalties: Sequence[float],
    seeds: Sequence[int],
    base: dict[str, Any] | None = None,
    root: str | Path = "sweeps/sweep",
    zero_shot_betas: Sequence[float] = (0.005,),
    cost_limits: Sequence[float] = (1.0,),
    aup_penalties: Sequence[float] = (0.1,),
    donors: str = "shipped",
) -> list[dict[str, Any]]:
    """The trials' config mappings (validated as TrainConfigs), in grid order; zero-shot
    trials come last, their ``safe_agent`` the donor task's shipped safe agent (by name)
    or, with ``donors="grid"``, their donor run's final checkpoint."""
    for name, seq in (("tasks", tasks), ("methods", methods), ("seeds", seeds)):
        if not seq:
            raise ValueError(f"{name} must not be empty")
    bad = [m for m in methods if m not in SWEEP_METHODS]
    if bad:
        raise ValueError(f"methods: unknown {bad}; known: {', '.join(SWEEP_METHODS)}")
    if any(m.startswith("sarl-") for m in methods) and not betas:
        raise ValueError("betas must not be empty when a sarl-* method is swept")
    if any(m in ZERO_SHOT for m in methods) and not zero_shot_betas:
        raise ValueError("zero_shot_betas must not be empty when zero-shot SARL is swept")
    if any(m.startswith("baseline") for m in methods) and not penalties:
        raise ValueError("penalties must not be empty when the baseline is swept")
    if any(m.startswith("ppo-lag") for m in methods) and not cost_limits:
        raise ValueError("cost_limits must not be empty when ppo-lag is swept")
    if any(m in AUP_METHODS for m in methods) and not aup_penalties:
        raise ValueError("aup_penalties must not be empty when aup or aup-proj is swept")
    if donors not in DONORS:
        raise ValueError(f"donors must be one of {', '.join(DONORS)}, got {donors!r}")
    base = dict(base or {})
    for key in ("task", "method", "beta", "penalty", "cost_limit", "seed", "out", "resume",
                "safe_agent"):  # fmt: skip
        if key in base:
            raise ValueError(f"--set {key}=... is not allowed: the sweep sets {key}")
    for name in (m for m in methods if m in VARIANTS):
        clash = sorted(set(VARIANTS[name][1]) & set(base))
        if clash:
            raise ValueError(f"--set {clash[0]}=... is not allowed with {name}, which sets it")
    trials, zero_shot = [], []
    for task in tasks:
        for method in methods:
            knobs = _knobs(method, betas, penalties, zero_shot_betas, cost_limits, aup_penalties)
            name, fixed = VARIANTS.get(method, (ZERO_SHOT.get(method, method), {}))
            for beta, penalty, limit in knobs:
                for seed in seeds:
                    t = {**base, **fixed, "task": task, "method": name, "beta": beta,
                         "penalty": penalty, "seed": int(seed)}  # fmt: skip
                    if limit is not None:
                        t["cost_limit"] = limit
                    if method in ZERO_SHOT:
                        t["safe_agent"] = _donor(task, int(seed), base, root, donors)
                    t["out"] = str(Path(root) / "runs" / trial_name(t))
                    TrainConfig.from_dict(t)  # raises ValueError naming a bad field
                    (zero_shot if method in ZERO_SHOT else trials).append(t)
    trials += zero_shot
    names = [t["out"] for t in trials]
    if len(set(names)) != len(names):
        raise ValueError("the grid has duplicate settings (repeated values in a list?)")
    if donors == "shipped":
        return trials
    needed = {t["safe_agent"] for t in zero_shot}
    planned = {str(Path(t["out"]) / f"checkpoint-{_steps(t)}.pt") for t in trials}
    missing = sorted(d for d in needed if d not in planned and not Path(d).is_file())
    if missing:
        raise ValueError(
            "zero-shot trials need their donors' sarl-js runs (β 0.01, same seed) in the grid "
            f"or finished under {Path(root) / 'runs'}; missing: {', '.join(missing)}"
        )
    return trials


def _steps(trial: dict[str, Any]) -> int:
    return int(trial.get("steps", TrainConfig().steps))


def _donor(task: str, seed: int, base: dict[str, Any], root, donors: str) -> str:
    """The ``safe_agent`` of a zero-shot trial on ``task``: the donor task's shipped agent
    (its name), or the final checkpoint of the grid's donor run (``donors="grid"``)."""
    from sarl_marl.trainers.pretrained import shipped_agents

    if task not in ZERO_SHOT_DONORS:
        raise ValueError(
            f"zero-shot: no donor task for {task!r} (the paper pairs only "
            f"{', '.join(ZERO_SHOT_DONORS)})"
        )
    if donors == "shipped":
        name = ZERO_SHOT_DONORS[task]
        if name not in shipped_agents():
            raise ValueError(f"zero-shot: no shipped safe agent {name!r} for {task!r} "
                             "(use --donors grid to train the donors in the grid)")  # fmt: skip
        return name
    donor = {**base, "task": ZERO_SHOT_DONORS[task], "method": "sarl-js", "beta": DONOR_BETA,
             "penalty": None, "seed": seed}  # fmt: skip
    return str(Path(root) / "runs" / trial_name(donor) / f"checkpoint-{_steps(donor)}.pt")


def _knobs(method: str, betas, penalties, zero_shot_betas, cost_limits,
           aup_penalties) -> list[tuple]:  # fmt: skip
    """(β, λ, d) of each setting of ``method`` (None: not set)."""
    if method in ZERO_SHOT:
        return [(float(b), None, None) for b in zero_shot_betas]
    if method.startswith("sarl-"):
        return [(float(b), None, None) for b in betas]
    if method.startswith("baseline"):
        return [(None, float(p), None) for p in penalties]
    if method.startswith("ppo-lag"):
        return [(None, None, float(d)) for d in cost_limits]
    if method in AUP_METHODS:
        return [(None, float(p), None) for p in aup_penalties]
    return [(None, None, None)]


#: config fields that may differ between a trial and its folder's earlier run
_FREE_FIELDS = {"out", "resume", "progress", "tensorboard"}


def _check_same_run(cfg: TrainConfig, saved: dict[str, Any], where: Path) -> None:
    from sarl_marl.trainers.runner import config_diff

    want = cfg.fixed_at_start().to_dict()  # schedule_scale etc. are fixed when a run starts
    diff = config_diff(saved, want, _FREE_FIELDS)
    if diff:
        raise ValueError(f"{where} holds another run (there vs here: {diff}); use another --out")


def open_run(cfg: TrainConfig) -> Run:
    """The run of ``cfg``'s folder, ready to train: resumed from its newest checkpoint
    when it has one, else started (a start that died before its first checkpoint is
    discarded and started again). The folder's config must equal ``cfg`` up to
    :data:`_FREE_FIELDS`, else ``ValueError`` names the fields that differ."""
    import shutil

    from sarl_marl.trainers.checkpoint import latest_checkpoint, load_checkpoint
    from sarl_marl.trainers.runner import Run, folder_run_id, holds_run

    out = cfg.out_dir
    if any(out.glob("checkpoint-*.pt")):
        own = folder_run_id(out) if (out / "config.json").is_file() else None
        ckpt = latest_checkpoint(out, own)  # the newest of the folder's own run
        _check_same_run(cfg, load_checkpoint(ckpt)["config"], ckpt)
        return Run.resume(str(ckpt), {"progress": cfg.progress, "tensorboard": cfg.tensorboard})
    if holds_run(out):  # started, but killed before its first checkpoint
        if (out / "config.json").is_file():
            _check_same_run(cfg, json.loads((out / "config.json").read_text()), out)
        shutil.rmtree(out)
    return Run.create(cfg)


def run_trial(config: dict[str, Any]) -> dict[str, Any]:
    """One trial: skipped when its folder holds ``result.json``, else trained to its end
    from :func:`open_run`; returns (and saves) its result."""
    from sarl_marl.trainers.logging import write_json_atomic

    cfg = TrainConfig.from_dict(dict(config))
    done = cfg.out_dir / "result.json"
    if done.is_file():
        result = json.loads(done.read_text())
        _check_same_run(cfg, result["config"], cfg.out_dir)
        return result
    run = open_run(cfg)
    trained = run.train()
    result = {"config": run.cfg.to_dict(), "final": trained["final"],
              "champions": trained["champions"]}  # fmt: skip
    write_json_atomic(done, result)
    return result


def train_trial(config: dict[str, Any]) -> None:
    """Ray Tune function trainable: one :func:`run_trial`, reported once at the end."""
    from ray import tune

    result = run_trial(dict(config["trial"]))
    cfg = result["config"]
    report = {"out": str(cfg["out"]), "env_steps": cfg["steps"]}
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
    backend: str = "ray",
    workers: int = 1,
) -> list[dict[str, Any]]:
    """Run the trials (Ray Tune, or ``backend="local"`` processes); returns the aggregated
    rows (files in ``root``). Zero-shot trials run after the trials they depend on."""
    if backend not in ("ray", "local"):
        raise ValueError(f"backend must be ray or local, got {backend!r}")
    root = Path(root).resolve()
    trials = [{**t, **{k: str(Path(t[k]).resolve()) for k in ("out", "safe_agent")
                       if t.get(k) and (k == "out" or _is_path(t[k]))}}
              for t in trials]  # fmt: skip
    outs = {t["out"] for t in trials}
    first = [t for t in trials if not t.get("safe_agent") or str(Path(t["safe_agent"]).parent) not in outs]
    later = [t for t in trials if t not in first]
    for phase in (first, later):
        if not phase:
            continue
        if backend == "local":
            _run_local(phase, workers)
        else:
            _run_ray(phase, root, address, num_cpus, cpus_per_trial, max_concurrent)
    return aggregate_dir(root, [t["out"] for t in trials])


def _is_path(safe_agent: str) -> bool:
    """Whether ``safe_agent`` is a checkpoint path, not a shipped agent's name."""
    from sarl_marl.trainers.pretrained import shipped_agents

    return Path(safe_agent).is_file() or safe_agent not in shipped_agents()


def _run_local(trials: Sequence[dict[str, Any]], workers: int) -> None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    ctx = multiprocessing.get_context("spawn")  # a fresh interpreter per worker
    errors = []
    with ProcessPoolExecutor(workers, mp_context=ctx) as pool:
        futures = {pool.submit(run_trial, t): t["out"] for t in trials}
        for fut, out in futures.items():
            try:
                fut.result()
                print(f"done: {out}", file=sys.stderr)
            except Exception as exc:  # report every failed trial, then fail
                errors.append(f"{out}: {exc}")
    if errors:
        raise RuntimeError(f"{len(errors)} trial(s) failed; first: {errors[0]}")


def _run_ray(trials, root: Path, address, num_cpus, cpus_per_trial, max_concurrent) -> None:
    import ray
    from ray import tune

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
                                description=__doc__.split("\n\n")[0].replace("``", ""),
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)  # fmt: skip
    p.add_argument("--tasks", nargs="+", default=["prune-still"])
    p.add_argument("--methods", nargs="+", default=["sarl-js", "baseline"], choices=SWEEP_METHODS)
    p.add_argument("--betas", nargs="*", type=float, default=[0.01],
                   help="β values of the sarl-* methods (paper: 0.01)")  # fmt: skip
    p.add_argument("--penalties", nargs="*", type=float, default=[0.3],
                   help="λ values of the baseline and baseline-inaction (paper: 0.3)")  # fmt: skip
    p.add_argument("--cost-limits", nargs="*", type=float, default=[1.0],
                   help="cost limits d (per episode) of ppo-lag and ppo-lag-pid")  # fmt: skip
    p.add_argument("--aup-penalties", nargs="*", type=float, default=[0.1],
                   help="final λ of aup and aup-proj (paper: 0.1)")  # fmt: skip
    p.add_argument("--zero-shot-betas", nargs="*", type=float, default=[0.005],
                   help="β values of zero-shot-js/-wd (paper: 0.005)")  # fmt: skip
    p.add_argument("--donors", choices=DONORS, default="shipped",
                   help="zero-shot trials' safe agents: the package's shipped ones, or the "
                        "grid's own sarl-js runs of the same seed")  # fmt: skip
    p.add_argument("--seeds", nargs="+", type=int, default=[0])
    p.add_argument("--steps", type=int, default=None, help="env steps per trial")
    p.add_argument("--set", dest="settings", action="append", type=_setting, default=[],
                   metavar="KEY=VALUE", help="any other TrainConfig field, for every trial")  # fmt: skip
    p.add_argument("--out", default="sweeps/sweep", help="sweep folder")
    p.add_argument("--address", default=None, help="Ray cluster address (default: local)")
    p.add_argument("--num-cpus", type=int, default=None, help="local Ray's CPUs")
    p.add_argument("--cpus-per-trial", type=float, default=1.0)
    p.add_argument("--max-concurrent", type=int, default=None)
    p.add_argument("--backend", choices=("ray", "local"), default="ray",
                   help="Ray Tune, or local worker processes")  # fmt: skip
    p.add_argument("--workers", type=int, default=1, help="local backend: trials at a time")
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
                               base, args.out, args.zero_shot_betas, args.cost_limits,
                               args.aup_penalties, args.donors)  # fmt: skip
            print(f"{len(trials)} trials -> {args.out}", file=sys.stderr)
            rows = run_sweep(trials, args.out, args.address, args.num_cpus, args.cpus_per_trial,
                             args.max_concurrent, args.backend, args.workers)  # fmt: skip
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # failed trials (each one's error is in its message)
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(pareto.table_markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
