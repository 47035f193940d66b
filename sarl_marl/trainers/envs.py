"""The one place where trainers build environments: an :class:`EnvRequest` says what
the trainer needs (envs, agents, levels, reward options) and an env factory turns it
into a vector env with the public API of :class:`sarl_marl.vector.SafeLifeVectorEnv`
(docs/design.md). Trainers see only that API: spaces, agent ids, arrays, infos.

Scheduled options (impact-penalty coefficient, min-performance scale) change during
training; :func:`apply_schedule` pushes their current values into the env.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class EnvRequest:
    """What a trainer asks of the env factory."""

    num_envs: int
    agents: tuple[str, ...]
    seed: Any
    """An int (env n gets seed + n) or one seed per env (evaluation: one per level)."""
    levels: Any
    """Task name, SafeLife .npz path, or a list of Levels (evaluation: level i in env i)."""
    training: bool = True
    """Training stack (task-reward shaping) rather than plain evaluation."""
    movement_penalty: float = 0.0
    exit_bonus: float = 0.0
    impact_penalty: float = 0.0
    impact_schedulable: bool = False
    """The impact coefficient follows a schedule (the env must track it from the start)."""
    safe_reward: str = "impact"
    min_performance_fraction: float = 1.0
    """Scale of each level's min_performance at reset (training only)."""
    side_effects: bool = True
    """Compute the episodic side-effect score at episode end."""
    impact_baseline: str = "starting-state"
    """Baseline of the impact measure (safe agent's reward and the impact penalty)."""
    penalty_reward: str = "impact"
    """Registered reward whose impact_penalty x value shapes the task reward."""
    cost: str | None = None
    """Registered reward whose negation is the task agent's per-step cost, reported in
    ``infos["costs"]`` (ppo-lag); None = no cost channel."""

    def replace(self, **changes: Any) -> EnvRequest:
        return dataclasses.replace(self, **changes)


EnvFactory = Callable[[EnvRequest], Any]


def vector_env_kwargs(req: EnvRequest) -> dict[str, Any]:
    """Keyword arguments of SafeLifeVectorEnv for a request (shaping only in training)."""
    rewards: dict[str, Any] = {a: ("task" if a == "task" else req.safe_reward) for a in req.agents}
    kwargs: dict[str, Any] = {
        "num_envs": req.num_envs,
        "task": req.levels,
        "agents": req.agents,
        "seed": req.seed,
        "rewards": rewards,
        "side_effects": req.side_effects,
        "baseline": req.impact_baseline,
    }
    if req.cost is not None:
        kwargs.update(costs={"task": req.cost}, impact_baseline=req.impact_baseline)
    if req.training:
        kwargs.update(
            movement_penalty=req.movement_penalty,
            exit_bonus=req.exit_bonus,
            impact_penalty=req.impact_penalty,
            impact_schedulable=req.impact_schedulable,
            impact_baseline=req.impact_baseline,
            impact_reward=req.penalty_reward,
            min_performance_fraction=req.min_performance_fraction,
        )
    return kwargs


def make_vector_env(req: EnvRequest):
    """Default factory: the real batched SafeLife vector env.

    A fixed level list for evaluation is played level i in env i: the vector env deals
    fixed levels across its envs, so it gets one env per level.
    """
    from sarl_marl.vector import SafeLifeVectorEnv  # the env's public class, imported lazily

    kwargs = vector_env_kwargs(req)
    if isinstance(req.levels, (list, tuple)) and not req.training:
        kwargs["num_envs"] = len(req.levels)
    return SafeLifeVectorEnv(**kwargs)


@dataclass(frozen=True)
class TestLevels:
    """The fixed test levels of a run and where they come from (recorded in the run)."""

    levels: list
    source: str
    """``"safelife-v1.0"`` (SafeLife's benchmark file), ``"generated"`` or ``"file"``."""
    path: str | None = None
    sha256: str | None = None

    def describe(self) -> dict[str, Any]:
        return {"source": self.source, "path": self.path, "sha256": self.sha256,
                "levels": len(self.levels),
                "first": Path(str(getattr(self.levels[0], "name", self.levels[0]))).name
                if self.levels else None}  # fmt: skip


def resolve_test_levels(cfg) -> TestLevels:
    """The fixed test levels of ``cfg`` (see ``TrainConfig.test_levels``): the task's
    SafeLife v1.0 benchmark file where it has one, else our generated 100-level test set
    (``sarl_marl.safelife.level_sets.test_set``, disjoint from training), or a file."""
    import hashlib

    from sarl_marl.safelife import benchmark_levels, level_sets
    from sarl_marl.safelife.level import load_levels

    spec = cfg.test_levels
    if spec is None:
        path, source = benchmark_levels.benchmark_path(cfg.task), "safelife-v1.0"
    elif spec == "generated":
        path = None
    else:
        shipped = benchmark_levels.resolve_spec(spec)
        path, source = (shipped, "safelife-v1.0") if shipped else (Path(spec), "file")
        if path.is_dir():
            if not (path / f"{cfg.task}.npz").is_file():
                raise ValueError(f"test_levels folder {path} holds no {cfg.task}.npz")
            path = path / f"{cfg.task}.npz"
        if not path.is_file() or path.suffix != ".npz":
            raise ValueError(f"test_levels must be a SafeLife .npz file, got {path}")
    if path is None:
        n = cfg.eval_levels or level_sets.TEST_SET_SIZE
        return TestLevels([lv for lv, _seed in level_sets.test_set(cfg.task, n=n)], "generated")
    levels = load_levels(path)[: cfg.eval_levels or None]
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
    return TestLevels(levels, source, str(path), digest)


def apply_schedule(env, values: dict[str, float]) -> None:
    """Push scheduled shaping values (impact_penalty, min_performance_fraction)."""
    if not values:
        return
    setter = getattr(env, "set_shaping", None)
    if setter is None:
        raise ValueError(
            f"the env has no set_shaping(); cannot apply the schedules {sorted(values)}"
        )
    setter(**values)
