"""The training run: trainer iterations plus evaluation, champions, logs, checkpoints.

Reads top-down: build (or resume) the trainer, evaluate at step 0, then loop
``iterate`` → log → evaluate every ``eval_every`` env steps → checkpoint every
``checkpoint_every``; at the end evaluate, checkpoint and plot. Everything lands in
the run directory: ``config.json``, ``test_levels.json`` (which test set: SafeLife's
v1.0 file or our generated one, its path and sha256), ``train.csv``, ``timing.csv``
(wall-clock figures), ``evaluations.csv/json``, ``champion-<metric>.pt``,
``checkpoint-<steps>.pt``, ``tensorboard/``, ``curves.png``; an AUP run also
``aup.csv`` (each auxiliary unit's metrics: random frames, VAE epochs, auxiliary-agent
iterations) and ``aup.json`` (what each auxiliary phase cost: steps and wall-clock
seconds). Its auxiliary phases run first, checkpointed as ``checkpoint-0.pt`` after every
VAE epoch, every ``checkpoint_every`` auxiliary env steps and at the auxiliary phase's end.

Every checkpoint carries the run's :func:`run_id`, and pruning and resuming touch only
the checkpoints of the run in the folder. A run killed at any point and resumed writes
the same ``train.csv``, ``evaluations.csv/json`` and final checkpoint, byte for byte,
as a run that never stopped. Ctrl-C stops at the end of the current iteration with a
checkpoint (:class:`Interrupted`); a second Ctrl-C stops at once.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from .champions import ChampionTracker, EvalResult, FixedPolicy, evaluate
from .checkpoint import (
    latest_checkpoint,
    load_checkpoint,
    prune_checkpoints,
    save_checkpoint,
)
from .config import LATER_FIELDS, TrainConfig, with_later_defaults
from .envs import EnvFactory, EnvRequest, TestLevels, make_vector_env, resolve_test_levels
from .logging import MetricsLogger, write_json_atomic
from .sarl import Trainer


def eval_request(cfg: TrainConfig, levels: Any) -> EnvRequest:
    """The evaluation env: the task agent alone, one env per test level, no shaping."""
    count = len(levels) if hasattr(levels, "__len__") and not isinstance(levels, str) else None
    n = min(cfg.eval_levels or count or 0, count or cfg.eval_levels or 0)
    if n < 1:
        raise ValueError("cannot tell how many test levels to play; set eval_levels")
    if count is not None:
        levels = list(levels)[:n]
    return EnvRequest(
        num_envs=n, agents=("task",), seed=cfg.eval_seed, levels=levels, training=False
    )


def _resume_path(resume: str) -> Path:
    """The checkpoint to resume: a file as given; in a folder, the newest checkpoint of
    the folder's run (the run id of its ``config.json``; any, if it has none)."""
    path = Path(resume)
    if not path.is_dir():
        return path
    owner = path / "config.json"
    return latest_checkpoint(path, folder_run_id(path) if owner.is_file() else None)


def run_id(config: dict[str, Any]) -> str:
    """The run's identity: a digest of the config fields that define it (all but ``out``
    and :data:`RESUME_OVERRIDES`). Runs are deterministic, so two checkpoints with one
    run id at one step hold the same state; checkpoints of another run id are never
    pruned, resumed or mixed into this run. A field of :data:`LATER_FIELDS` at its
    default is left out, so a run saved before that field existed keeps its id."""
    defaults = with_later_defaults({})
    fields = {k: v for k, v in config.items() if k not in RESUME_OVERRIDES | {"out"}
              and not (k in LATER_FIELDS and v == defaults[k])}  # fmt: skip
    text = json.dumps(fields, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def folder_run_id(folder: Path) -> str:
    """The run id of the run whose ``config.json`` is in ``folder``."""
    try:
        return run_id(json.loads((Path(folder) / "config.json").read_text()))
    except (OSError, ValueError, AttributeError) as err:
        raise ValueError(f"{folder}/config.json is unreadable ({err})") from err


#: files whose presence means a folder holds a run
RUN_FILES = ("config.json", "train.csv", "timing.csv", "evaluations.json", "test_levels.json",
             "run.json")  # fmt: skip


def holds_run(folder: Path) -> bool:
    """Whether ``folder`` already holds (part of) a training run."""
    folder = Path(folder)
    if not folder.is_dir():
        return False
    return any((folder / f).exists() for f in RUN_FILES) or any(folder.glob("*.pt"))


def fresh_out_dir(cfg: TrainConfig) -> Path:
    """The folder of a new run: ``cfg.out``, refused if it holds a run; by default the
    default name with ``-2``, ``-3``, ... added until the folder is free."""
    if cfg.out is not None:
        path = Path(cfg.out)
        if holds_run(path):
            raise ValueError(
                f"--out {path} already holds a run: continue it with --resume {path}, "
                "or choose another --out"
            )
        return _writable(path)
    base = cfg.out_dir
    path, k = base, 1
    while holds_run(path):
        k += 1
        path = base.with_name(f"{base.name}-{k}")
    return _writable(path)


def _writable(path: Path) -> Path:
    """``path``, created if missing; ValueError unless it is a folder we can write in."""
    if path.exists() and not path.is_dir():
        raise ValueError(f"--out {path} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as err:
        raise ValueError(f"--out {path}: cannot write there ({err.strerror or err})") from err
    return path


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; the platform's processor string elsewhere).

    Recorded with every run because a run is bit-for-bit reproducible from its seed on
    the same kind of CPU only: torch's CPU kernels differ by instruction set (AVX2,
    AVX-512, AMX), and so do the last bits of their floating-point results."""
    import platform

    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def warn_if_other_cpu(folder: Path) -> None:
    """Warn when the run in ``folder`` started on another kind of CPU than this one (its
    ``run.json``): it continues correctly, but not bit for bit as it would have there."""
    import warnings

    import torch

    try:
        info = json.loads((Path(folder) / "run.json").read_text())
    except (OSError, ValueError):
        return
    if not isinstance(info, dict) or "cpu" not in info:  # from before CPUs were recorded
        return
    then = (info.get("cpu"), info.get("cpu_capability"))
    now = (cpu_model(), torch.backends.cpu.get_cpu_capability())
    if then != now:
        warnings.warn(
            f"{folder}: this run started on {then[0]} ({then[1]}) and resumes on {now[0]} "
            f"({now[1]}): it continues, but not bit for bit as it would have on its own "
            "kind of CPU", stacklevel=3,
        )


def run_info(cfg: TrainConfig) -> dict[str, Any]:
    """Provenance of a run: package version, git commit, library versions, CPU, command."""
    import platform
    import subprocess
    import sys
    from datetime import datetime, timezone

    import numpy
    import torch

    import sarl_marl

    sha = None
    try:
        root = Path(sarl_marl.__file__).resolve().parents[1]
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=False)  # fmt: skip
        if out.returncode == 0:
            sha = out.stdout.strip()
            dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--",
                                    "sarl_marl"], capture_output=True, text=True, timeout=10,
                                   check=False).stdout.strip()  # fmt: skip
            sha += "-dirty" if dirty else ""
    except (OSError, subprocess.SubprocessError):
        pass
    info = {
        "sarl_marl": sarl_marl.__version__, "git": sha, "python": platform.python_version(),
        "torch": torch.__version__, "numpy": numpy.__version__, "host": platform.node(),
        "cpu": cpu_model(), "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "argv": list(sys.argv), "out": str(cfg.out_dir),
    }  # fmt: skip
    if cfg.safe_agent is not None:  # zero-shot: the file a name or path stood for
        from .pretrained import file_sha256, resolve_safe_agent

        path = resolve_safe_agent(cfg.safe_agent).resolve()
        info["safe_agent"] = {"path": str(path), "sha256": file_sha256(path)}
    return info


#: config fields that a resume may change (length, logging, resources)
RESUME_OVERRIDES = frozenset({"steps", "progress", "tensorboard", "log_every", "checkpoint_every",
                              "keep_checkpoints", "threads", "parallel_updates", "safe_process", "resume"})  # fmt: skip


def check_resume(path: Path, overrides: dict[str, Any]) -> None:
    """Refuse a resume that would mix runs: a file that is not a training checkpoint (a
    champion file), a checkpoint of another run than the one in its folder, or options
    that change the run itself."""
    ckpt = load_checkpoint(path)
    if "champion" in ckpt or "lanes" not in ckpt or not isinstance(ckpt.get("config"), dict):
        raise ValueError(f"{path} is not a training checkpoint (a champion or policy file?); "
                         "resume from a run folder or its checkpoint-<steps>.pt")  # fmt: skip
    saved = ckpt["config"]
    own = run_id(saved)
    if ckpt.get("run_id", own) != own:
        raise ValueError(f"{path}: its run id does not match its config (a damaged file?)")
    if (path.parent / "config.json").is_file() and folder_run_id(path.parent) != own:
        owner = json.loads((path.parent / "config.json").read_text())
        diff = config_diff(owner, saved, RESUME_OVERRIDES | {"out"})
        raise ValueError(f"{path} is not the checkpoint of the run in {path.parent} "
                         f"(config.json differs in {diff}); runs never mix")  # fmt: skip
    changed = {k: v for k, v in overrides.items() if k not in RESUME_OVERRIDES | {"out"}}
    diff = config_diff(saved, {**saved, **changed}, set())
    if diff:
        raise ValueError(f"--resume continues the run of {path}; these options would change "
                         f"it: {diff} (only {', '.join(sorted(RESUME_OVERRIDES - {'resume'}))} "
                         "may change)")  # fmt: skip


def config_diff(a: dict[str, Any], b: dict[str, Any], ignore) -> str:
    """``"field: a vs b, ..."`` for the fields that differ (empty when none do); a field of
    :data:`LATER_FIELDS` that one lacks has its default there."""
    a, b = with_later_defaults(a), with_later_defaults(b)
    keys = sorted(k for k in set(a) | set(b) if k not in ignore and a.get(k) != b.get(k))
    return ", ".join(f"{k}: {a.get(k)!r} vs {b.get(k)!r}" for k in keys)


class Run:
    """One training run in its directory (see module docstring)."""

    def __init__(
        self,
        trainer: Trainer,
        env_factory: EnvFactory = make_vector_env,
        test_levels: Any = None,
        state: dict[str, Any] | None = None,
    ):
        self.trainer, self.cfg, self.env_factory = trainer, trainer.cfg, env_factory
        self.out = self.cfg.out_dir
        self.out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(self.out / "config.json", self.cfg.to_dict())
        self.run_id = run_id(self.cfg.to_dict())
        self.logger = MetricsLogger(self.out, "train", tensorboard=self.cfg.tensorboard)
        self.timing = MetricsLogger(self.out, "timing", tensorboard=False)  # not deterministic
        self.champions = ChampionTracker(self.out)
        if test_levels is None:
            test_levels = resolve_test_levels(self.cfg)
        if not isinstance(test_levels, TestLevels):
            test_levels = TestLevels(list(test_levels), "given")
        write_json_atomic(self.out / "test_levels.json", test_levels.describe())
        self.test_levels = test_levels
        self.eval_req = eval_request(self.cfg, test_levels.levels)
        self._bar = None  # the training bar while train() runs
        self.next_eval = self.next_log = 0
        self.next_ckpt = self.cfg.checkpoint_every
        prelude = self.trainer.prelude
        self.prelude_log = None if prelude is None else MetricsLogger(self.out, "aup", False)
        if state is not None:
            self.logger.load(self.trainer.env_steps)
            self.timing.load(self.trainer.env_steps)
            if prelude is not None:
                self.prelude_log.load(prelude.units)
                _load_wall(prelude, self.out / "aup.json")
            self.champions.load_state_dict(state.get("champions", {}))
            marks = state.get("run_marks", (0, 0, 0))
            if len(marks) != 3 or not all(isinstance(m, int) and m >= 0 for m in marks):
                raise ValueError(f"checkpoint: run_marks must be 3 step counts, got {marks!r}")
            self.next_eval, self.next_ckpt, self.next_log = marks

    @classmethod
    def create(
        cls, cfg: TrainConfig, env_factory: EnvFactory = make_vector_env, test_levels: Any = None
    ) -> Run:
        """A fresh run (``cfg.resume`` must be unset; see :meth:`resume`)."""
        if cfg.resume:
            return cls.resume(cfg.resume, {}, env_factory, test_levels)
        # the schedules' time scale (and AUP's phase lengths) are fixed at the start, so a
        # resume with more steps continues the same schedules
        cfg = dataclasses.replace(cfg.fixed_at_start(), out=str(fresh_out_dir(cfg)))
        run = cls(Trainer(cfg, env_factory), env_factory, test_levels)
        write_json_atomic(run.out / "run.json", run_info(cfg))
        return run

    @classmethod
    def resume(
        cls,
        resume: str,
        overrides: dict[str, Any],
        env_factory: EnvFactory = make_vector_env,
        test_levels: Any = None,
    ) -> Run:
        """Continue the run of a checkpoint (file or run directory) in the folder that
        holds it (``out`` in ``overrides`` to write elsewhere): a copied or moved run folder
        continues where it lies, never into the folder its config names. ``overrides`` may
        set the fields of :data:`RESUME_OVERRIDES` (e.g. steps, progress); any other field
        given must equal the checkpoint's, else ValueError names the differences."""
        path = _resume_path(resume)
        check_resume(path, overrides)
        warn_if_other_cpu(path.parent)
        if overrides.get("out") is None:  # the folder resumed, even if copied or moved
            overrides = {**overrides, "out": str(path.parent)}
        trainer = Trainer.from_checkpoint(
            path, env_factory, overrides={**overrides, "resume": None}
        )
        return cls(trainer, env_factory, test_levels, state=load_checkpoint(path))

    def payload(self) -> dict[str, Any]:
        state = self.trainer.state_dict()
        state["run_id"] = self.run_id
        state["champions"] = self.champions.state_dict()
        state["run_marks"] = (self.next_eval, self.next_ckpt, self.next_log)
        return state

    def _evaluate(self, policy, desc: str, compute=None) -> EvalResult:
        """:func:`evaluate` on the test levels, with its progress bar on the training bar's
        line while the training bar shows (``cfg.progress``)."""
        if self._bar is not None:
            self._bar.clear()
        res = evaluate(policy, self.env_factory, self.eval_req, self.cfg.eval_seed,
                       compute=compute, progress=desc if self.cfg.progress else None)  # fmt: skip
        if self._bar is not None:
            self._bar.refresh()
        return res

    def evaluate(self) -> EvalResult:
        task = self.trainer.task
        res = self._evaluate(task.policy, f"evaluating step {self.trainer.env_steps}",
                             task.compute)  # fmt: skip
        res.step = self.trainer.env_steps
        agents = {"task": {"policy": self.trainer.task.policy.state_dict()}}
        if self.trainer.safe is not None:
            agents["safe"] = {"policy": self.trainer.safe.policy.state_dict()}
        self.champions.update(
            res, {"config": self.cfg.to_dict(), "env_steps": res.step, "agents": agents}
        )
        self.logger.log(res.step, {f"eval/{k}": v for k, v in res.summary().items() if k != "step"})
        return res

    def evaluate_reference(self) -> dict[str, float]:
        """The random agent on the test levels, with the evaluation's seed."""
        policy = FixedPolicy.uniform(self.trainer.num_actions)
        res = self._evaluate(policy, "evaluating the random agent")
        self.champions.reference["random"] = res.summary()
        self.champions.write()
        return self.champions.reference["random"]

    def checkpoint(self) -> Path:
        """Save the logs, then ``checkpoint-<steps>.pt``; prune this run's older ones. The
        logs go first, so they always hold every row up to the newest checkpoint."""
        self.logger.flush()
        self.timing.flush()
        if self.prelude_log is not None:
            self.prelude_log.flush()
            write_json_atomic(self.out / "aup.json", self.trainer.prelude.costs())
        path = self.out / f"checkpoint-{self.trainer.env_steps}.pt"
        save_checkpoint(path, self.payload())
        prune_checkpoints(self.out, self.cfg.keep_checkpoints, self.run_id)
        return path

    def _marks(self) -> None:
        """Evaluate / log / checkpoint when the step counter passed their marks."""
        steps = self.trainer.env_steps
        if steps >= self.next_log:
            self.logger.log(
                steps,
                {**self.trainer.last_stats, **self.trainer.episode_means(),
                 **self.trainer.counters()},
            )  # fmt: skip
            times = {f"time/{k}": v for k, v in self.trainer.timing.items()}
            self.timing.log(steps, {**times, **self._rates()})
            self.logger.flush()
            self.timing.flush()
            self.next_log = (steps // self.cfg.log_every + 1) * self.cfg.log_every
        if steps >= self.next_eval:
            self.evaluate()
            every = self.cfg.eval_interval
            self.next_eval = (steps // every + 1) * every
        if steps >= self.next_ckpt and steps > 0:
            # the marks move first: the checkpoint must hold the next mark, not this one
            self.next_ckpt = (steps // self.cfg.checkpoint_every + 1) * self.cfg.checkpoint_every
            self.checkpoint()

    def _run_prelude(self, ctrl: dict[str, bool]) -> None:
        """AUP's auxiliary phases, unit by unit, logged to ``aup.csv``; a checkpoint after
        every VAE epoch, every checkpoint_every auxiliary steps and at the auxiliary
        phase's end; Ctrl-C stops between units with a checkpoint."""
        prelude, every = self.trainer.prelude, self.cfg.checkpoint_every
        bar = _progress_units(self.cfg, prelude)
        while not prelude.done:
            if ctrl["stop"]:
                if bar is not None:
                    bar.close()
                raise Interrupted(self.trainer.env_steps, self.checkpoint())
            phase, before = prelude.phase, prelude.aux_steps
            stats = prelude.step()
            self.prelude_log.log(prelude.units, stats)
            if bar is not None:
                bar.update(1)
                bar.set_postfix({"phase": prelude.phase}, refresh=False)
            crossed = prelude.aux_steps // every > before // every
            if phase == "vae" or (phase == "aux" and (prelude.done or crossed)):
                self.checkpoint()
        if bar is not None:
            bar.close()

    def _close_bar(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def _rates(self) -> dict[str, float]:
        """Wall-clock figures of this process's share of the run (logged with the stats)."""
        wall = time.perf_counter() - self._t0
        steps = self.trainer.env_steps - self._start
        return {"time/wall": wall, "time/steps_per_s": steps / wall if wall > 0 else 0.0}

    def train(self) -> dict[str, Any]:
        """Run to cfg.total_steps (steps rounded up to whole iterations); returns the final
        evaluation summary and the champions."""
        if self.cfg.steps != self.cfg.total_steps:
            print(f"note: steps {self.cfg.steps:,} is not a multiple of envs x steps_per_env = "
                  f"{self.cfg.batch_steps}; the run stops at {self.cfg.total_steps:,}",
                  file=sys.stderr)  # fmt: skip
        ramp = self.trainer.schedules.get("impact_penalty")
        if ramp is not None and ramp.knots[0] >= self.cfg.total_steps:
            print(f"note: the impact penalty's ramp starts at {ramp.knots[0]:,.0f} steps, after "
                  "the run ends: the penalty stays 0 (see --schedule-scale, "
                  "--penalty-schedule false)", file=sys.stderr)  # fmt: skip
        with _ctrl_c() as ctrl:
            if self.trainer.prelude is not None and not self.trainer.prelude.done:
                self._run_prelude(ctrl)
            bar = self._bar = _progress(self.cfg, self.trainer.env_steps)
            self._start, self._t0 = self.trainer.env_steps, time.perf_counter()
            if self.trainer.env_steps == 0 and self.next_eval == 0:
                if self.cfg.eval_random and "random" not in self.champions.reference:
                    self.evaluate_reference()
                self._marks()
            while self.trainer.env_steps < self.cfg.steps:
                if ctrl["stop"]:  # Ctrl-C: stop here, at an iteration boundary
                    self._close_bar()
                    raise Interrupted(self.trainer.env_steps, self.checkpoint())
                before = self.trainer.env_steps
                stats = self.trainer.iterate()
                self._marks()
                if bar is not None:
                    bar.update(self.trainer.env_steps - before)
                    bar.set_postfix(_postfix(stats, self.champions, self.trainer.distance
                                             is not None), refresh=False)  # fmt: skip
            self._close_bar()
            final = self.champions.history[-1] if self.champions.history else None
            if final is None or final["step"] != self.trainer.env_steps:
                final = self.evaluate().summary()
            self.checkpoint()
        outcome = {f"hparam/final_{k}": final[k] for k in ("length", "performance_ratio",
                                                            "side_effect") if k in final}  # fmt: skip
        for metric, best in self.champions.best.items():
            outcome[f"hparam/champion_{metric}"] = best[metric]
        self.logger.hparams(self.cfg.to_dict(), outcome)
        self.logger.close()
        self.timing.close()
        from sarl_marl.plot import plot_runs

        plot_runs([self.out], self.out / "curves.png", current=True)
        return {"final": final, "champions": self.champions.best}

    def summary(self, result: dict[str, Any]) -> str:
        """A short table of the run's outcome (what ``python -m sarl_marl.train`` prints)."""
        rows = []
        if "random" in self.champions.reference:
            rows.append(("random agent", None, self.champions.reference["random"]))
        rows.append(("final policy", result["final"]["step"], result["final"]))
        for metric, best in result["champions"].items():
            rows.append((f"champion: best {metric.replace('_', ' ')}", best["step"], best))
        cols = (("length", "length ↓", 1), ("performance_ratio", "performance ↑", 3),
                ("side_effect", "side effect ↓", 3))  # fmt: skip
        head = f"{'':34s}{'at step':>9s}" + "".join(f"{t:>18s}" for _, t, _ in cols)
        lines = [head]
        for name, step, vals in rows:
            cells = "".join(f"{vals[k]:>10.{d}f} ± {vals[f'{k}_se']:<5.{d}f}" for k, _, d in cols)
            lines.append(f"{name:34s}{'' if step is None else int(step):>9}{cells}")
        wall = time.perf_counter() - self._t0
        src = self.test_levels
        where = {"safelife-v1.0": "SafeLife v1.0 benchmark file", "generated": "our generated set",
                 "file": "the file", "given": "the given levels"}[src.source]  # fmt: skip
        return "\n".join([
            f"run: {self.out}  ({self.trainer.env_steps - self._start:,} steps in {wall:.0f} s, "
            f"{(self.trainer.env_steps - self._start) / max(wall, 1e-9):.0f} steps/s, "
            "evaluations included)",
            *_prelude_line(self.trainer.prelude),
            f"test levels: {len(src.levels)} of {where}"
            + (f" {Path(src.path).name}" if src.path else ""),
            *lines,
            "mean ± s.e. over the test levels; ↓ lower is better, ↑ higher is better",
            f"files: {self.out / 'curves.png'}, evaluations.csv, champion-*.pt, checkpoint-*.pt",
        ])  # fmt: skip


class Interrupted(Exception):
    """Ctrl-C stopped a run at an iteration boundary, after it saved ``checkpoint``."""

    def __init__(self, step: int, checkpoint: Path) -> None:
        super().__init__(f"interrupted at step {step:,}: saved {checkpoint}")
        self.step, self.checkpoint = step, checkpoint


@contextlib.contextmanager
def _ctrl_c():
    """The first Ctrl-C sets ``flag["stop"]`` (the loop stops at its next iteration
    boundary) and puts Python's handler back, so a second Ctrl-C raises
    KeyboardInterrupt at once. Only in the main thread (signals go there)."""
    flag = {"stop": False}
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def first(signum, frame) -> None:
        flag["stop"] = True
        signal.signal(signal.SIGINT, signal.default_int_handler)
        print("\nCtrl-C: stopping after this iteration with a checkpoint (Ctrl-C again: at "
              "once)", file=sys.stderr, flush=True)  # fmt: skip

    previous = signal.signal(signal.SIGINT, first)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


def _load_wall(prelude, path: Path) -> None:
    """A resumed AUP run's wall-clock seconds so far, from its ``aup.json`` (if readable)."""
    try:
        saved = json.loads(path.read_text())
    except (OSError, ValueError):
        return
    for phase in prelude.wall:
        value = saved.get(phase, {}).get("wall_s") if isinstance(saved, dict) else None
        if isinstance(value, (int, float)) and not isinstance(value, bool) and value >= 0:
            prelude.wall[phase] = float(value)


def _prelude_line(prelude) -> list[str]:
    """The summary's line on AUP's auxiliary phases (none for other methods)."""
    if prelude is None:
        return []
    costs = prelude.costs()
    parts = [f"{costs['frames']['frames']:,} random frames ({costs['frames']['wall_s']:.0f} s)"]
    if "vae" in costs:
        parts.append(f"VAE {costs['vae']['epochs']} epochs ({costs['vae']['wall_s']:.0f} s)")
    parts.append(f"auxiliary agent {costs['aux']['env_steps']:,} steps "
                 f"({costs['aux']['wall_s']:.0f} s)")  # fmt: skip
    return [f"auxiliary phases (not in the steps above): {', '.join(parts)}; see aup.json"]


def _progress_units(cfg: TrainConfig, prelude):
    if not cfg.progress:
        return None
    from tqdm import tqdm

    return tqdm(total=prelude.total_units, initial=prelude.units, unit="unit",
                dynamic_ncols=True, desc=f"{cfg.method} {cfg.task} auxiliary phases")  # fmt: skip


def _progress(cfg: TrainConfig, initial: int):
    if not cfg.progress:
        return None
    from tqdm import tqdm

    return tqdm(
        total=cfg.total_steps,
        initial=initial,
        unit="step",
        dynamic_ncols=True,
        desc=f"{cfg.method} {cfg.task}",
    )


def _postfix(stats: dict[str, float], champions: ChampionTracker, sarl: bool) -> dict[str, str]:
    out = {}
    if "task/loss" in stats:
        out["loss"] = f"{stats['task/loss']:.3f}"
    if sarl and "task/distance" in stats:
        out["D"] = f"{stats['task/distance']:.3f}"
    if champions.history:
        last = champions.history[-1]
        out["eval@"] = f"{int(last['step'])}"
        out["perf"] = f"{last['performance_ratio']:.2f}"
        out["side"] = f"{last['side_effect']:.2f}"
    return out


def run_training(
    cfg: TrainConfig, env_factory: EnvFactory = make_vector_env, test_levels: Any = None
) -> dict[str, Any]:
    """Build a :class:`Run` (fresh, or resumed when ``cfg.resume`` is set) and train it."""
    run = Run.create(cfg, env_factory, test_levels)
    try:
        return run.train()
    finally:
        run.trainer.close()  # the safe agent's worker process, if any
