"""SafeLife's piecewise-linear training schedules (safelife-levels-training.md §4.4).

A schedule maps the training step counter (task-agent env steps) to a value, linear
between knots and constant outside them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import EXIT_DIFFICULTY_RAMP, PENALTY_RAMP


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


def penalty_schedule(penalty: float, scale: float = 1.0) -> PiecewiseLinear:
    """Impact-penalty coefficient: 0 until 1M steps, ramping to ``penalty`` at 2M (knots
    times ``scale``)."""
    start, end = PENALTY_RAMP
    return PiecewiseLinear((start * scale, end * scale), (0.0, float(penalty)))


def exit_difficulty_schedule(scale: float = 1.0) -> PiecewiseLinear:
    """min_performance fraction: 0.001 until 0.5M steps, ramping to 1 at 2M (knots times
    ``scale``)."""
    start, end = EXIT_DIFFICULTY_RAMP
    return PiecewiseLinear((start * scale, end * scale), (0.001, 1.0))


def values_at(schedules: dict[str, PiecewiseLinear], step: float) -> dict[str, float]:
    """Evaluate every named schedule at ``step``."""
    return {name: fn(step) for name, fn in schedules.items()}
