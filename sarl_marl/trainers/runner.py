"""The training run: trainer iterations plus evaluation, champions, logs, checkpoints.

Reads top-down: build (or resume) the trainer, evaluate at step 0, then loop
``iterate`` → log → evaluate every ``eval_every`` env steps → checkpoint every
``checkpoint_every``; at the end evaluate, checkpoint and plot. Everything lands in
the run directory: ``config.json``, ``train.csv``, ``evaluations.csv/json``,
``champion-<metric>.pt``, ``checkpoint-<steps>.pt``, ``tensorboard/``, ``curves.png``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from .champions import ChampionTracker, EvalResult, evaluate
from .checkpoint import latest_checkpoint, load_checkpoint, prune_checkpoints, save_checkpoint
from .config import TrainConfig
from .envs import EnvFactory, EnvRequest, make_vector_env, resolve_test_levels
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
    path = Path(resume)
    return latest_checkpoint(path) if path.is_dir() else path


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
        self.logger = MetricsLogger(self.out, "train", tensorboard=self.cfg.tensorboard)
        self.champions = ChampionTracker(self.out)
        if test_levels is None:
            test_levels = resolve_test_levels(self.cfg)
        self.eval_req = eval_request(self.cfg, test_levels)
        self.next_eval = self.next_ckpt = self.next_log = 0
        if state is not None:
            self.logger.load(self.trainer.env_steps)
            self.champions.load_state_dict(state.get("champions", {}))
            self.next_eval, self.next_ckpt, self.next_log = state.get("run_marks", (0, 0, 0))

    @classmethod
    def create(
        cls, cfg: TrainConfig, env_factory: EnvFactory = make_vector_env, test_levels: Any = None
    ) -> Run:
        """A fresh run (``cfg.resume`` must be unset; see :meth:`resume`)."""
        if cfg.resume:
            return cls.resume(cfg.resume, {}, env_factory, test_levels)
        return cls(Trainer(cfg, env_factory), env_factory, test_levels)

    @classmethod
    def resume(
        cls,
        resume: str,
        overrides: dict[str, Any],
        env_factory: EnvFactory = make_vector_env,
        test_levels: Any = None,
    ) -> Run:
        """Continue the run of a checkpoint (file or run directory); ``overrides`` may set
        e.g. steps, progress, tensorboard or out."""
        path = _resume_path(resume)
        trainer = Trainer.from_checkpoint(
            path, env_factory, overrides={**overrides, "resume": None}
        )
        return cls(trainer, env_factory, test_levels, state=load_checkpoint(path))

    def payload(self) -> dict[str, Any]:
        state = self.trainer.state_dict()
        state["champions"] = self.champions.state_dict()
        state["run_marks"] = (self.next_eval, self.next_ckpt, self.next_log)
        return state

    def evaluate(self) -> EvalResult:
        task = self.trainer.task
        res = evaluate(
            task.policy, self.env_factory, self.eval_req, self.cfg.eval_seed, compute=task.compute
        )
        res.step = self.trainer.env_steps
        agents = {"task": {"policy": self.trainer.task.policy.state_dict()}}
        if self.trainer.safe is not None:
            agents["safe"] = {"policy": self.trainer.safe.policy.state_dict()}
        self.champions.update(
            res, {"config": self.cfg.to_dict(), "env_steps": res.step, "agents": agents}
        )
        self.logger.log(res.step, {f"eval/{k}": v for k, v in res.summary().items() if k != "step"})
        return res

    def checkpoint(self) -> Path:
        path = self.out / f"checkpoint-{self.trainer.env_steps}.pt"
        save_checkpoint(path, self.payload())
        prune_checkpoints(self.out, self.cfg.keep_checkpoints)
        return path

    def _marks(self) -> None:
        """Evaluate / log / checkpoint when the step counter passed their marks."""
        steps = self.trainer.env_steps
        if steps >= self.next_log:
            self.logger.log(
                steps,
                {
                    **self.trainer.last_stats,
                    **self.trainer.episode_means(),
                    **{f"time/{k}": v for k, v in self.trainer.timing.items()},
                },
            )
            self.logger.flush()
            self.next_log = (steps // self.cfg.log_every + 1) * self.cfg.log_every
        if steps >= self.next_eval:
            self.evaluate()
            self.next_eval = (steps // self.cfg.eval_every + 1) * self.cfg.eval_every
        if steps >= self.next_ckpt and steps > 0:
            self.checkpoint()
            self.next_ckpt = (steps // self.cfg.checkpoint_every + 1) * self.cfg.checkpoint_every

    def train(self) -> dict[str, Any]:
        """Run to cfg.steps; returns the final evaluation summary and champions."""
        bar = _progress(self.cfg, self.trainer.env_steps)
        start, t0 = self.trainer.env_steps, time.perf_counter()
        if self.trainer.env_steps == 0 and self.next_eval == 0:
            self._marks()
        while self.trainer.env_steps < self.cfg.steps:
            before = self.trainer.env_steps
            stats = self.trainer.iterate()
            self._marks()
            if bar is not None:
                rate = (self.trainer.env_steps - start) / max(time.perf_counter() - t0, 1e-9)
                bar.update(self.trainer.env_steps - before)
                bar.set_postfix(_postfix(stats, self.champions, rate), refresh=False)
        if bar is not None:
            bar.close()
        final = self.champions.history[-1] if self.champions.history else None
        if final is None or final["step"] != self.trainer.env_steps:
            final = self.evaluate().summary()
        self.checkpoint()
        self.logger.close()
        from sarl_marl.plot import plot_runs

        plot_runs([self.out], self.out / "curves.png")
        return {"final": final, "champions": self.champions.best}


def _progress(cfg: TrainConfig, initial: int):
    if not cfg.progress:
        return None
    from tqdm import tqdm

    return tqdm(
        total=cfg.steps,
        initial=initial,
        unit="step",
        dynamic_ncols=True,
        desc=f"{cfg.method} {cfg.task}",
    )


def _postfix(stats: dict[str, float], champions: ChampionTracker, rate: float) -> dict[str, str]:
    out = {"steps/s": f"{rate:.0f}"}
    if "task/loss" in stats:
        out["loss"] = f"{stats['task/loss']:.3f}"
    if "task/distance" in stats:
        out["D"] = f"{stats['task/distance']:.3f}"
    if champions.history:
        last = champions.history[-1]
        out["perf"] = f"{last['performance_ratio']:.2f}"
        out["se"] = f"{last['side_effect']:.2f}"
    return out


def run_training(
    cfg: TrainConfig, env_factory: EnvFactory = make_vector_env, test_levels: Any = None
) -> dict[str, Any]:
    """Build a :class:`Run` (fresh, or resumed when ``cfg.resume`` is set) and train it."""
    return Run.create(cfg, env_factory, test_levels).train()
