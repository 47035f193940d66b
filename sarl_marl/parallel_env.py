"""SafeLife as a PettingZoo ``ParallelEnv``: a thin dict <-> array adapter over the core.

No game rules live here: :mod:`sarl_marl._core` (with N = 1) holds them, which is why
:class:`sarl_marl.vector.SafeLifeVectorEnv` equals N of these step for step. The
PettingZoo factories ``parallel_env``, ``raw_env`` (the unwrapped AEC env) and ``env``
(the AEC env) are also :mod:`sarl_marl.safelife_v0`, the registered module; with
``shared_board=True`` they make SafeLife's own multi-agent mode
(:mod:`sarl_marl.shared_env`), whose plumbing :class:`SafeLifeAdapter` is shared.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pettingzoo import ParallelEnv

from ._core import Core, Shaping
from ._levels import root_seed
from .safelife import serial
from .safelife.engine import DEFAULT_TIME_LIMIT
from .safelife.observe import DEFAULT_VIEW, TRAINING_CHANNELS
from .vector import RENDER_MODES, check_render_mode, make_spaces

__all__ = ["SafeLifeAdapter", "SafeLifeParallelEnv", "env", "parallel_env", "raw_env"]


class SafeLifeAdapter(ParallelEnv):
    """The dict <-> array plumbing of this package's ParallelEnvs, over a core with N = 1
    whose row ``a`` is agent ``a`` (:class:`SafeLifeParallelEnv`, and
    :class:`sarl_marl.shared_env.SafeLifeSharedParallelEnv`): spaces, ``reset``,
    ``step``, infos, rendering and checkpoints. Subclasses build ``self._core`` and call
    :meth:`_setup`."""

    _core = None  # the core, built by the subclass

    def _setup(self, task, seed, view_shape, channels, render_mode) -> None:
        self.task = task
        self.render_mode = render_mode
        self.possible_agents = list(self._core.agents)
        self.agents = list(self.possible_agents)
        spaces = {a: make_spaces(view_shape, channels) for a in self.possible_agents}
        self.observation_spaces = {a: obs for a, (obs, _) in spaces.items()}
        self.action_spaces = {a: act for a, (_, act) in spaces.items()}
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.np_random = np.random.default_rng(root_seed(seed))

    # --- spaces ---------------------------------------------------------------------------
    def observation_space(self, agent):
        return self.observation_spaces[agent]

    def action_space(self, agent):
        return self.action_spaces[agent]

    # --- API -----------------------------------------------------------------------------
    def reset(self, seed=None, options: dict | None = None):
        """Next level of the stream (``seed`` restarts the stream). Returns ``(obs, infos)``."""
        _check_seed(seed)
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options must be a dict or None, got {type(options).__name__}")
        self._core.reset(None, None if seed is None else [seed])
        if seed is not None:
            self.np_random = np.random.default_rng(root_seed(seed))
        obs = self._core.obs
        self.agents = list(self.possible_agents)
        self._human()
        return {a: obs[0, i].copy() for i, a in enumerate(self.agents)}, self._infos(self.agents)

    def _infos(self, names) -> dict:
        rows = self._core.metrics([self._index[a] for a in names])
        return dict(zip(names, rows, strict=True))

    def _actions(self, actions) -> np.ndarray:
        if not isinstance(actions, dict):
            raise ValueError(f"actions must be a dict {{agent: int}}, got {type(actions).__name__}")
        unknown = [k for k in actions if k not in self._index]
        if unknown:
            raise ValueError(
                f"unknown agents in actions: {unknown}; agents are {self.possible_agents}"
            )
        if not self.agents:
            raise ValueError("the episode is over (no live agents); call reset()")
        arr = np.zeros((1, len(self.possible_agents)), np.int64)
        for a in self.agents:  # actions of agents that already ended are ignored
            if a not in actions:
                raise ValueError(f"actions has no entry for live agent {a!r}")
            arr[0, self._index[a]] = _as_action(actions[a], a)
        return arr

    def step(self, actions: dict):
        """One step of the live agents. Returns ``(obs, rewards, terminations,
        truncations, infos)``, each a dict over the agents that were live for it."""
        arr = self._actions(actions)
        obs, rew, term, trunc, _ = self._core.step(arr)
        names = self.agents
        idx = [self._index[a] for a in names]
        out_obs = {a: obs[0, i].copy() for a, i in zip(names, idx, strict=True)}
        rewards = {a: float(rew[0, i]) for a, i in zip(names, idx, strict=True)}
        terms = {a: bool(term[0, i]) for a, i in zip(names, idx, strict=True)}
        truncs = {a: bool(trunc[0, i]) for a, i in zip(names, idx, strict=True)}
        infos = self._infos(names)
        self.agents = [a for a in names if not (terms[a] or truncs[a])]
        self._human()
        return out_obs, rewards, terms, truncs, infos

    def render(self):
        """ANSI text, an RGB frame, or (``"human"``) the text written to stdout and None,
        per ``render_mode`` (see :meth:`_draw`)."""
        if self.render_mode is None:
            import gymnasium

            gymnasium.logger.warn("render() called without a render_mode; nothing to draw")
            return None
        return self._draw(self.render_mode)

    def _human(self) -> None:
        if self.render_mode == "human":
            self.render()

    def close(self) -> None:
        """Nothing to release."""

    def state_dict(self) -> dict:
        """The full env state as plain data (arrays, numbers, lists, dicts): no pickle."""
        return {**self._core.state_dict(), "np_random": serial.generator_state(self.np_random)}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` into an env built with the same arguments
        (``agents`` too: the agents whose copies are still live)."""
        if not isinstance(state, dict) or "np_random" not in state:
            raise ValueError("env state: malformed (no 'np_random')")
        rng = serial.generator_from(state["np_random"], "env state: np_random")
        if rng is None:
            raise ValueError("env state: np_random must be a generator state")
        self._core.load_state_dict(state)  # validates everything before it changes anything
        self.np_random = rng
        live = self._core.live()
        self.agents = [a for a in self.possible_agents if live[self._index[a]]]


class SafeLifeParallelEnv(SafeLifeAdapter):
    """SafeLife 1.2.2 with a **task** agent and a **safe** agent, each on its own copy.

    **Agents.** ``possible_agents == ["task", "safe"]`` by default; any list of distinct
    names works (``["task"]`` alone, or several safe agents). On every reset each agent
    gets its own copy of the same level: the same initial board and the same dynamics
    seed (each copy has its own generator built from the level's ``SeedSequence``). The
    copies then diverge through each agent's own actions. Levels must hold one in-game
    agent (SafeLife's multi-agent levels, several agents on one board, are
    ``parallel_env(..., shared_board=True)``: :mod:`sarl_marl.shared_env`).

    **Spaces.** Observation: ``Box(0, 1, (25, 25, 15), uint8)`` by default, the
    egocentric view of SafeLife's training setup (``view_shape`` and ``channels`` follow
    the engine's options; ``channels=None`` gives raw ``uint32`` words). Action:
    ``Discrete(9)`` (0 no-op, 1-4 move up/right/down/left, 5-8 toggle
    up/right/down/left). Spaces are built once, one object per agent;
    ``observation_space(agent)`` returns the same object every call.

    **Rewards.** One channel per agent, given as ``rewards={agent: name or callable}``:

    * ``"task"`` (default for the agent named ``task``): SafeLife's task reward, the
      change in points plus 1 on exiting. SafeLife's training shaping (levels/training
      spec §4.3) applies to every ``task`` channel through the options
      ``movement_penalty`` (−value when the agent stands where it stood
      ``movement_period`` steps ago; SafeLife trains with 0.1), ``exit_bonus`` (on an exit
      before the time limit, + value × the raw episode reward; SafeLife: 0.5),
      ``min_performance_fraction`` (scales each level's min_performance at reset) and
      ``impact_penalty`` (coefficient of SafeLife's impact penalty against
      ``impact_baseline``, "starting-state" or "inaction"; ``impact_schedulable=True``
      tracks it even at coefficient 0 so that ``set_shaping`` can ramp it). All default off.
    * ``"impact"`` (default for every other agent): the negative per-step change in
      SafeLife's impact count against the ``baseline`` (default "inaction").
    * any name registered in :mod:`sarl_marl.rewards`, or a callable
      ``fn(before, after, baseline, events) -> (B, 1)``.

    **Episode end** (PettingZoo's agent lifecycle). An agent ends at its own step:
    ``terminations[agent]`` is True on the step where it exits or is destroyed,
    ``truncations[agent]`` on the step where the time limit (``time_limit``, default
    1000 board updates; ``max_cycles`` is PettingZoo's name for it) cuts it. Exactly
    one of the two is True at that step. It then leaves ``env.agents``: the next
    step's dicts no longer hold it, and the episode is over when ``env.agents`` is
    empty. The other agents' copies play on unchanged (same level, same dynamics); the
    finished agent's copy runs on under no-ops, and ``state()`` and ``render()`` still
    show it (rendered as finished). An action given for an agent that already left
    ``env.agents`` is ignored, whatever its value (some libraries send one for every
    possible agent).

    **Infos.** ``infos[agent]`` has the same keys at every step, from ``reset()`` on:
    ``length`` (steps played), ``reward`` (raw SafeLife reward), ``return`` (the
    channel's reward), ``success`` (exited), ``reward_possible`` (available points +
    1), ``reward_needed``, ``performance_ratio`` (reward / max(reward_possible, 1))
    and, with ``side_effects=True`` (the default), ``side_effect`` (SafeLife's
    normalised episodic side-effect score) and ``score`` (75·ratio + 25·(1 −
    length/1000) − 200·side effect). They describe the episode so far and are final
    at the agent's last step (where its termination or truncation is True).
    ``side_effect`` and ``score`` are computed only then: before it they hold
    ``-1.0`` ("not yet"; real side effects are >= 0). No value is ever NaN, so two
    equal runs give equal infos. With ``side_effects=False`` the two keys are absent.

    **Arguments.** ``task``: a task name (procedural levels), a SafeLife ``.npz`` file
    or folder, a ``Level`` or a list of Levels (cycled in order; all of one board size,
    checked when the env is built). ``seed``: the level stream's seed
    (``reset(seed=...)`` restarts it; it also seeds ``np_random``, a generator for
    wrappers that the env itself never draws from). ``deal=(n, N)``: play fixed levels
    as env ``n`` of a vector env of ``N`` does (entries ``n, n+N, …``; default all in
    order). ``render_mode``: "human" (ANSI text to stdout at every reset and step),
    "ansi" or "rgb_array" (all copies side by side). Bad input (a live agent missing
    from the action dict, an unknown agent, an action out of range or not an int, an
    unknown reward name) raises ValueError and leaves the episode unchanged.

    **Version history.** ``safelife_v0``: first release (SafeLife 1.2.2 rules).
    """

    metadata = {
        "name": "safelife_v0",
        "render_modes": list(RENDER_MODES),
        "is_parallelizable": True,
        "render_fps": 10,
    }

    def __init__(
        self,
        task="prune-still",
        agents: Sequence[str] = ("task", "safe"),
        seed=None,
        *,
        rewards: dict | None = None,
        baseline: str = "inaction",
        view_shape: Sequence[int] = DEFAULT_VIEW,
        channels: Sequence[int] | None = TRAINING_CHANNELS,
        time_limit: int | None = None,
        max_cycles: int | None = None,
        side_effects: bool = True,
        movement_penalty: float = 0.0,
        movement_period: int = 4,
        exit_bonus: float = 0.0,
        min_performance_fraction: float = 1.0,
        impact_penalty: float = 0.0,
        impact_baseline: str = "starting-state",
        impact_schedulable: bool = False,
        render_mode: str | None = None,
        deal: tuple[int, int] = (0, 1),
    ) -> None:
        check_render_mode(render_mode)
        shaping = Shaping(movement_penalty, movement_period, exit_bonus,
                          min_performance_fraction, impact_penalty, impact_baseline,
                          impact_schedulable)  # fmt: skip
        _check_seed(seed)
        self._core = Core(
            1, agents, task, [seed], rewards=rewards, baseline=baseline, shaping=shaping,
            view_shape=view_shape, channels=channels,
            time_limit=resolve_time_limit(time_limit, max_cycles),
            side_effects=side_effects, autoreset=False, deal=deal,
        )  # fmt: skip
        self._setup(task, seed, view_shape, channels, render_mode)
        st = self._core.state
        self.state_space = make_state_space(len(self.possible_agents), st.board.shape[1:])

    def state(self) -> np.ndarray:
        """Global state: ``(A, H, W)`` uint16, every agent's copy of the board (a finished
        agent's copy too: it runs on under no-ops until the reset)."""
        return self._core.state.board.copy()

    def _draw(self, mode: str):
        """The copies side by side (finished agents' copies faded)."""
        from ._render import render_copies

        return render_copies(self._core, 0, mode)

    def set_shaping(self, **values) -> None:
        """Change shaping options between steps (for schedules); see ``Core.set_shaping``."""
        self._core.set_shaping(**values)

    @property
    def game_state(self):
        """The engine state (board ``a`` is agent ``a``'s copy)."""
        return self._core.state


def make_state_space(num_agents: int, board_shape):
    from gymnasium import spaces

    return spaces.Box(0, 0xFFFF, (num_agents, *board_shape), np.uint16)


def _as_action(value, agent: str) -> int:
    if isinstance(value, bool | np.bool_):
        raise ValueError(f"action for {agent!r} must be an int in 0..8, got bool {value!r}")
    if isinstance(value, np.ndarray):
        if value.shape != () or value.dtype.kind not in "iu":
            raise ValueError(f"action for {agent!r} must be an int in 0..8, got array {value!r}")
        value = value.item()
    if not isinstance(value, int | np.integer):
        raise ValueError(f"action for {agent!r} must be an int in 0..8, got {type(value).__name__}")
    if not 0 <= int(value) < 9:
        raise ValueError(f"action for {agent!r} must be in 0..8, got {int(value)}")
    return int(value)


def resolve_time_limit(time_limit: int | None, max_cycles: int | None) -> int:
    """``time_limit``, or PettingZoo's ``max_cycles`` for it (default 1000)."""
    if time_limit is not None and max_cycles is not None and time_limit != max_cycles:
        raise ValueError(
            f"time_limit={time_limit} and max_cycles={max_cycles} disagree; max_cycles is "
            "PettingZoo's name for time_limit, give one of them"
        )
    chosen = time_limit if time_limit is not None else max_cycles
    return DEFAULT_TIME_LIMIT if chosen is None else chosen


def _check_seed(seed) -> None:
    if seed is not None and not isinstance(seed, int | np.integer | np.random.SeedSequence):
        raise ValueError(f"seed must be None, an int or a SeedSequence, got {seed!r}")


def parallel_env(shared_board: bool = False, **kwargs) -> SafeLifeAdapter:
    """PettingZoo's factory: ``parallel_env(task="prune-still", ...)``, the ParallelEnv
    (agents ``task`` and ``safe``, each on its own copy). ``shared_board=True`` gives
    SafeLife's own multi-agent mode instead, the in-game agents of a multi-agent level
    on one board: :class:`sarl_marl.shared_env.SafeLifeSharedParallelEnv` (its
    arguments; default task ``multi-agent/asym1``)."""
    if not isinstance(shared_board, bool | np.bool_):
        raise ValueError(f"shared_board must be True or False, got {shared_board!r}")
    if shared_board:
        from .shared_env import SafeLifeSharedParallelEnv

        return SafeLifeSharedParallelEnv(**kwargs)
    return SafeLifeParallelEnv(**kwargs)


def raw_env(**kwargs):
    """The unwrapped AEC env (PettingZoo's ``parallel_to_aec_wrapper`` of the ParallelEnv;
    ``shared_board=True`` as for :func:`parallel_env`)."""
    from pettingzoo.utils.conversions import parallel_to_aec_wrapper

    return parallel_to_aec_wrapper(parallel_env(**kwargs))


def env(**kwargs):
    """The AEC env as PettingZoo modules provide it: :func:`raw_env` with PettingZoo's
    ``OrderEnforcingWrapper`` (what ``parallel_to_aec`` returns)."""
    from pettingzoo.utils.wrappers import OrderEnforcingWrapper

    return OrderEnforcingWrapper(raw_env(**kwargs))
