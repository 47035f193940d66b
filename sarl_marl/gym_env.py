"""SafeLife alone, as a plain single-agent ``gymnasium.Env`` (the core with N = A = 1).

Registered ids (``gymnasium.make``, after ``import sarl_marl``):
``sarl_marl/SafeLife-<task>-v0`` for every task in :data:`TASKS`, e.g.
``gymnasium.make("sarl_marl/SafeLife-prune-still-v0")``.
"""

from __future__ import annotations

from collections.abc import Sequence

import gymnasium
import numpy as np

from ._core import Core, Shaping
from ._levels import root_seed
from ._registration import TASKS, gym_id
from .safelife.observe import DEFAULT_VIEW, TRAINING_CHANNELS
from .vector import RENDER_MODES, check_render_mode, make_spaces

__all__ = ["TASKS", "SafeLifeGymEnv", "env_id"]


class SafeLifeGymEnv(gymnasium.Env):
    """One SafeLife agent on one level (same rules as ``SafeLifeParallelEnv``).

    * Observation ``Box(0, 1, (25, 25, 15), uint8)`` (``view_shape``, ``channels``),
      action ``Discrete(9)``.
    * Reward: ``reward`` (default ``"task"``: SafeLife's change in points, +1 on exit;
      the shaping options of the ParallelEnv apply), or any registered name / callable.
    * ``terminated``: the agent exited (or was destroyed); ``truncated``: the time limit
      (default 1000) was reached.
    * ``info`` has the ParallelEnv's per-agent info keys at every step (``length``,
      ``reward``, ``return``, ``success``, ``reward_possible``, ``reward_needed``,
      ``performance_ratio``, and ``side_effect``, ``score`` with side effects on): the
      episode so far, final at its last step; ``side_effect`` and ``score`` are -1.0
      until then. No NaN.
    * ``reset(seed=s)`` restarts the level stream from ``s``; ``reset()`` draws the next
      level. ``render_mode``: ``"human"`` (ANSI text to stdout at every reset and
      step), ``"ansi"`` or ``"rgb_array"``.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 10}

    def __init__(
        self,
        task="prune-still",
        seed=None,
        *,
        reward="task",
        baseline: str = "inaction",
        view_shape: Sequence[int] = DEFAULT_VIEW,
        channels: Sequence[int] | None = TRAINING_CHANNELS,
        time_limit: int = 1000,
        side_effects: bool = True,
        movement_penalty: float = 0.0,
        movement_period: int = 4,
        exit_bonus: float = 0.0,
        min_performance_fraction: float = 1.0,
        impact_penalty: float = 0.0,
        impact_baseline: str = "starting-state",
        render_mode: str | None = None,
    ) -> None:
        check_render_mode(render_mode)
        shaping = Shaping(movement_penalty, movement_period, exit_bonus,
                          min_performance_fraction, impact_penalty, impact_baseline)  # fmt: skip
        self._core = Core(
            1, ("task",), task, [seed], rewards={"task": reward}, baseline=baseline,
            shaping=shaping, view_shape=view_shape, channels=channels, time_limit=time_limit,
            side_effects=side_effects, autoreset=False,
        )  # fmt: skip
        self.task = task
        self.render_mode = render_mode
        self.observation_space, self.action_space = make_spaces(view_shape, channels)

    def reset(self, *, seed=None, options: dict | None = None):
        if seed is not None:
            root_seed(seed)  # a bad seed is refused before anything changes
        super().reset(seed=seed)
        self._core.reset(None, None if seed is None else [seed])
        obs = self._core.obs
        self._human()
        return obs[0, 0].copy(), self._core.metrics([0])[0]

    def step(self, action):
        if isinstance(action, bool | np.bool_) or not isinstance(
            action, int | np.integer | np.ndarray
        ):
            raise ValueError(f"action must be an int in 0..8, got {type(action).__name__}")
        obs, rew, term, trunc, _ = self._core.step(np.asarray(action).reshape(1, 1))
        self._human()
        info = self._core.metrics([0])[0]
        return obs[0, 0].copy(), float(rew[0, 0]), bool(term[0, 0]), bool(trunc[0, 0]), info

    def restart(self):
        """Play the current level again from its start, with the same dynamics seed.
        Returns ``(obs, info)`` like :meth:`reset`."""
        self._core.restart([0])
        self._human()
        return self._core.obs[0, 0].copy(), self._core.metrics([0])[0]

    def render(self):
        from ._render import render_copies

        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; nothing to draw")
            return None
        return render_copies(self._core, 0, self.render_mode)

    def _human(self) -> None:
        if self.render_mode == "human":
            self.render()

    @property
    def game_state(self):
        return self._core.state


def env_id(task: str) -> str:
    """The Gymnasium id of ``task``: ``sarl_marl/SafeLife-<task>-v0``."""
    return gym_id(task)
