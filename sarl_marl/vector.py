"""``SafeLifeVectorEnv``: N SafeLife envs × A agents stepped on one batched engine.

This is what trainers see: arrays of shape ``(N, A, ...)``, an ``active`` mask,
per-agent ends and same-step autoreset of each env once all its agents are done. It is defined as equal to N :class:`SafeLifeParallelEnv`\\ s, env
``n`` seeded ``seed + n`` (tests check this step by step, including resets), because
both are the same core (:mod:`sarl_marl._core`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from gymnasium import spaces

from ._core import NUM_ACTIONS, Core, Shaping, env_seeds
from .safelife.observe import DEFAULT_VIEW, TRAINING_CHANNELS

__all__ = ["RENDER_MODES", "SafeLifeVectorEnv", "check_render_mode", "make_spaces"]

#: render modes of every env here: ANSI text to the terminal, ANSI text, RGB frames
RENDER_MODES = ("human", "ansi", "rgb_array")


def check_render_mode(render_mode: str | None) -> None:
    if render_mode not in (None, *RENDER_MODES):
        raise ValueError(
            f"render_mode must be None, 'human', 'ansi' or 'rgb_array', got {render_mode!r}"
        )


def make_spaces(view_shape, channels) -> tuple[spaces.Space, spaces.Discrete]:
    """The per-agent observation and action spaces."""
    view = (int(view_shape[0]), int(view_shape[1]))
    if channels is None:
        obs = spaces.Box(0, np.iinfo(np.uint32).max, view, np.uint32)
    else:
        obs = spaces.Box(0, 1, (*view, len(channels)), np.uint8)
    return obs, spaces.Discrete(NUM_ACTIONS)


class SafeLifeVectorEnv:
    """N SafeLife envs, each with A agents on their own copies of the env's level.

    Every env-agent plays its own copy of its env's current level (same initial board,
    same dynamics seed). Rules are those of :class:`sarl_marl.parallel_env.SafeLifeParallelEnv`
    (its docstring documents agents, rewards, termination and arguments); this class
    only batches them.

    Step API::

        obs, infos = env.reset(seed=None)          # obs (N, A, h, w, C) uint8
        obs, rewards, terminated, truncated, infos = env.step(actions)  # actions (N, A)

    * ``rewards`` ``(N, A)`` float32; ``terminated`` / ``truncated`` ``(N, A)`` bool, set
      at each agent's **own** last step: ``terminated`` = it exited or was destroyed,
      ``truncated`` = the time limit cut it. From the next step on, that agent's rows
      are inactive until its env resets: ``infos["active"]`` False, reward 0, action
      ignored (its observation rows are those of its copy, which runs on under no-ops;
      they carry no transition).
    * Env ``n`` resets when **all** its agents are done (its copies stay in lock-step:
      they always play the same level).
    * ``infos["active"]`` ``(N, A)``: the agent was live for this step (its transition
      is real). ``infos["agent_done"]`` / ``infos["agent_truncated"]`` ``(N, A)``: equal
      to ``terminated`` / ``truncated``. ``infos["env_done"]`` ``(N,)``: env n's last
      agent ended at this step.
    * Autoreset is ``"same-step"``: when env n ends, ``obs[n]`` is already the first
      observation of its next episode and ``infos["final_obs"]`` (present only on steps
      where some env ended; rows of other envs repeat ``obs``) holds the last one. An
      agent that ends while its env goes on finds its final observation in ``obs``
      itself. A time-limit truncation always ends its env (the limit is the same for
      all copies), so it always has ``final_obs``.
    * ``infos["episodes"]``: one flat dict per agent that ended at this step: ``env,
      agent, length, reward, return, success, reward_possible, reward_needed,
      performance_ratio`` and, with ``side_effects`` on, ``side_effect, score`` (the
      ParallelEnv's final infos; no NaN).
    * ``impact_reward`` (default ``"impact"``): the registered reward whose
      ``impact_penalty`` × value the ``task`` channel's shaping adds (on
      ``impact_baseline``); the penalty method's reward transform.
    * ``costs`` (``{agent: reward}``, a registered reward name or callable): a cost
      channel per named agent, reported as ``infos["costs"]`` ``(N, A)`` float32 (0 for
      other agents and inactive rows): **minus** that reward, measured against the
      ``impact_baseline``; e.g. ``costs={"task": "impact"}`` gives the per-step increase
      of SafeLife's impact count (what PPO-Lagrangian constrains). Costs never enter
      ``rewards``.

    Seeding: env ``n`` uses ``seed + n`` (int seed), ``seed[n]`` (sequence), a spawned
    child (SeedSequence) or fresh entropy (None). Fixed levels (files, lists) are dealt:
    env ``n`` plays entries ``n, n + N, …``; procedural tasks are endless per env.
    """

    metadata = {"name": "safelife_vector_v0", "autoreset_mode": "same-step",
                "render_modes": list(RENDER_MODES)}  # fmt: skip

    def __init__(
        self,
        num_envs: int = 1,
        task="prune-still",
        agents: Sequence[str] = ("task", "safe"),
        seed=None,
        *,
        rewards: dict | None = None,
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
        impact_schedulable: bool = False,
        impact_reward: str = "impact",
        costs: dict | None = None,
        copy: bool = True,
        render_mode: str | None = None,
        autoreset: bool = True,
    ) -> None:
        check_render_mode(render_mode)
        shaping = Shaping(movement_penalty, movement_period, exit_bonus,
                          min_performance_fraction, impact_penalty, impact_baseline,
                          impact_schedulable, impact_reward)  # fmt: skip
        self._core = Core(
            num_envs, agents, task, seed, rewards=rewards, baseline=baseline, shaping=shaping,
            view_shape=view_shape, channels=channels, time_limit=time_limit,
            side_effects=side_effects, autoreset=autoreset, costs=costs,
        )  # fmt: skip
        self._setup(task, view_shape, channels, render_mode, copy)

    def _setup(self, task, view_shape, channels, render_mode, copy) -> None:
        """Spaces and settings over ``self._core`` (also for the shared-board vector env)."""
        self.task = task
        self.render_mode = render_mode
        self.copy = bool(copy)
        self.agents = self._core.agents
        self.num_envs, self.num_agents = self._core.N, self._core.A
        self.single_observation_space, self.single_action_space = make_spaces(view_shape, channels)
        obs = self.single_observation_space
        self.observation_space = spaces.Box(
            obs.low.min(), obs.high.max(), (self.num_envs, self.num_agents, *obs.shape), obs.dtype
        )
        self.action_space = spaces.MultiDiscrete(np.full((self.num_envs, self.num_agents), 9))

    # --- API -----------------------------------------------------------------------------
    def reset(self, seed=None, options: dict | None = None):
        """Reset every env (``seed`` as in the constructor). Returns ``(obs, infos)``."""
        seeds = None if seed is None else env_seeds(seed, self.num_envs)
        self._core.reset(None, seeds)
        n, a = self.num_envs, self.num_agents
        off = np.zeros((n, a), bool)
        infos = {"active": ~off, "agent_done": off, "agent_truncated": off.copy(),
                 "env_done": np.zeros(n, bool), "episodes": []}  # fmt: skip
        return self._out(self._core.obs), infos

    def step(self, actions):
        """Step all envs with ``actions`` ``(N, A)`` ints in 0..8."""
        obs, rew, term, trunc, info = self._core.step(actions)
        return self._out(obs), rew, term, trunc, info

    def _out(self, obs):
        return obs.copy() if self.copy else obs

    def set_shaping(self, **values) -> None:
        """Change shaping options between steps (for schedules); see ``Core.set_shaping``."""
        self._core.set_shaping(**values)

    def state_dict(self) -> dict:
        """The full env state as plain data (arrays, numbers, lists, dicts): no pickle."""
        return self._core.state_dict()

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` into an env built with the same arguments."""
        self._core.load_state_dict(state)

    @property
    def game_state(self):
        """The batched engine state (boards ``b = n·A + a``)."""
        return self._core.state

    def state(self) -> np.ndarray:
        """Global state: ``(N, A, H, W)`` uint16 boards of every copy."""
        st = self._core.state
        return st.board.reshape(self.num_envs, self.num_agents, *st.board.shape[1:]).copy()

    def render(self, env: int = 0):
        """Env ``env``'s copies side by side (on a shared board: its one board): text
        (``"ansi"``), a frame (``"rgb_array"``) or the text written to stdout
        (``"human"``, returns None; not drawn by step)."""
        if self.render_mode is None:
            raise ValueError(
                "render() needs render_mode='human', 'ansi' or 'rgb_array' at construction"
            )
        if not 0 <= env < self.num_envs:
            raise ValueError(f"env must be in 0..{self.num_envs - 1}, got {env}")
        return self._draw(env, self.render_mode)

    def _draw(self, env: int, mode: str):
        from ._render import render_copies

        return render_copies(self._core, env, mode)

    def close(self) -> None:
        """Nothing to release (no subprocesses, no files)."""
