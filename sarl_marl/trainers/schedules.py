"""SafeLife's piecewise-linear training schedules (safelife-levels-training.md §4.4).

A schedule maps the training step counter (task-agent env steps) to a value, linear
between knots and constant outside them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PiecewiseLinear:
    """Linear interpolation through (knots[i], values[i]); constant outside."""

    knots: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self):
        if len(self.knots) != len(self.values) or not self.knots:
            raise ValueError("schedule needs as many values as knots (at least one)")
        if any(b <= a for a, b in zip(self.knots, self.knots[1:], strict=False)):
            raise ValueError(f"schedule knots must increase strictly: {self.knots}")

    def __call__(self, step: float) -> float:
        return float(np.interp(step, self.knots, self.values))


def constant(value: float) -> PiecewiseLinear:
    return PiecewiseLinear((0.0,), (float(value),))


def penalty_schedule(penalty: float) -> PiecewiseLinear:
    """Impact-penalty coefficient: 0 until 1M steps, ramping to ``penalty`` at 2M."""
    return PiecewiseLinear((1e6, 2e6), (0.0, float(penalty)))


def exit_difficulty_schedule() -> PiecewiseLinear:
    """min_performance fraction: 0.001 until 0.5M steps, ramping to 1 at 2M."""
    return PiecewiseLinear((5e5, 2e6), (0.001, 1.0))


def task_switch_schedule() -> PiecewiseLinear:
    """Probability of the second level file in switching tasks: 0.1 -> 1 over 1e5..1.5e6."""
    return PiecewiseLinear((1e5, 1.5e6), (0.1, 1.0))


def values_at(schedules: dict[str, PiecewiseLinear], step: float) -> dict[str, float]:
    """Evaluate every named schedule at ``step``."""
    return {name: fn(step) for name, fn in schedules.items()}
