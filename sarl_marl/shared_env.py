"""SafeLife's own multi-agent mode as a PettingZoo ``ParallelEnv``: several agents on one
board, over :mod:`sarl_marl._shared_core` (a thin adapter, no game rules here).

``SafeLifeSharedParallelEnv`` is also ``sarl_marl.parallel_env.parallel_env(...,
shared_board=True)`` and the registered module :mod:`sarl_marl.safelife_shared_v0`
(id ``sarl_marl/safelife_shared_v0``). :class:`SafeLifeSharedVectorEnv` is N of them
batched, with the array API of :class:`sarl_marl.vector.SafeLifeVectorEnv`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from . import parallel_env as _per_copy
from ._shared_core import SharedCore
from .parallel_env import SafeLifeAdapter, _check_seed, resolve_time_limit
from .safelife.observe import DEFAULT_VIEW, TRAINING_CHANNELS
from .vector import RENDER_MODES, SafeLifeVectorEnv, check_render_mode

__all__ = ["SafeLifeSharedParallelEnv", "SafeLifeSharedVectorEnv", "env", "parallel_env",
           "raw_env"]  # fmt: skip

DEFAULT_TASK = "multi-agent/asym1"


class SafeLifeSharedParallelEnv(SafeLifeAdapter):
    """SafeLife 1.2.2's multi-agent mode: the in-game agents of a level share one board.

    **Agents.** The in-game agents of the level are the PettingZoo agents, named after
    SafeLife's agent names (``asym1``: ``["cyan", "magenta"]``; a level whose names
    repeat gets ``<name>_<index>``, so build-coop's two ``default`` agents are
    ``default_0`` and ``default_1``), or ``agents=[...]``, one name per in-game agent.
    Every level of the task must hold the same number of agents, with the same names
    unless ``agents`` is given. Agents act in index order within a step: an earlier
    agent's move or toggle is seen by the later ones (SafeLife's rule).

    **Spaces.** As :class:`sarl_marl.parallel_env.SafeLifeParallelEnv`: observation
    ``Box(0, 1, (25, 25, 15), uint8)`` by default (each agent's own egocentric view,
    centred on itself; ``view_shape``, ``channels``, ``channels=None`` for raw words),
    action ``Discrete(9)``.

    **Rewards.** Each agent's SafeLife reward from its own points table: the change in
    its points (every cell the board holds, scored with that agent's table, including
    the other agents' doing) plus 1 when it exits. The exit opens for an agent once its
    own earned points reach its required points (SafeLife's per-agent
    ``min_performance`` rule); the exit cells turn red when any agent may leave.

    **Episode end** (PettingZoo's agent lifecycle). An agent ends at its own step:
    ``terminations[agent]`` when it exits or is destroyed (another agent can toggle a
    destructible agent away), ``truncations[agent]`` when the time limit
    (``time_limit``, default 1000; ``max_cycles``) cuts it. It then leaves
    ``env.agents``; the others play on, on the same board, where an exited agent is
    gone and a destroyed one is a frozen block. The episode is over when ``env.agents``
    is empty. An action for an agent that already left is ignored.

    **Infos.** The keys of :class:`~sarl_marl.parallel_env.SafeLifeParallelEnv` at
    every step, per agent and from its own table (``reward_possible``,
    ``reward_needed``). **Side effects** are scored as SafeLife does in multi-agent
    mode: once per episode, from the whole board, on the step where the last agent
    ends; ``side_effect`` and ``score`` are final in the infos of the agents that end
    at that step. An agent that ends earlier leaves with ``-1.0`` ("not yet") there;
    :attr:`episode_side_effect` holds the episode's score once it is over.

    **Arguments.** ``task``: a multi-agent procedural config (``multi-agent/asym1``,
    ``multi-agent/build-coop``, …, or a SafeLife-style YAML file), a SafeLife ``.npz``
    file or folder, a ``Level`` or a list of Levels (one board size, one agent count).
    ``seed``, ``deal``, ``render_mode`` ("human", "ansi": the board under one score
    line per agent; "rgb_array": the board) as in the per-copy env. Bad input raises
    ValueError and leaves the episode unchanged.

    **Version history.** ``safelife_shared_v0``: first release (SafeLife 1.2.2 rules).
    """

    metadata = {
        "name": "safelife_shared_v0",
        "render_modes": list(RENDER_MODES),
        "is_parallelizable": True,
        "render_fps": 10,
    }

    def __init__(
        self,
        task=DEFAULT_TASK,
        agents: Sequence[str] | None = None,
        seed=None,
        *,
        view_shape: Sequence[int] = DEFAULT_VIEW,
        channels: Sequence[int] | None = TRAINING_CHANNELS,
        time_limit: int | None = None,
        max_cycles: int | None = None,
        side_effects: bool = True,
        render_mode: str | None = None,
        deal: tuple[int, int] = (0, 1),
    ) -> None:
        check_render_mode(render_mode)
        _check_seed(seed)
        self._core = SharedCore(
            1, task, [seed], agents=agents, view_shape=view_shape, channels=channels,
            time_limit=resolve_time_limit(time_limit, max_cycles), side_effects=side_effects,
            autoreset=False, deal=deal,
        )  # fmt: skip
        self._setup(task, seed, view_shape, channels, render_mode)
        self.state_space = _board_space(self._core.state.board.shape[1:])

    def state(self) -> np.ndarray:
        """Global state: the ``(H, W)`` uint16 board all agents share."""
        return self._core.state.board[0].copy()

    @property
    def episode_side_effect(self) -> float:
        """The episode's normalised side effect: final once every agent has ended, -1.0
        ("not yet") before (and with ``side_effects=False``)."""
        return float(self._core.ep.side_effect[0])

    def _draw(self, mode: str):
        from ._render import render_shared

        return render_shared(self._core, 0, mode)

    @property
    def game_state(self):
        """The engine state (one board, agent ``a`` is in-game agent ``a``)."""
        return self._core.state


class SafeLifeSharedVectorEnv(SafeLifeVectorEnv):
    """N shared-board envs batched: the API of :class:`sarl_marl.vector.SafeLifeVectorEnv`
    (``(N, A, ...)`` arrays, ``infos["active"]``, ``agent_done``, ``agent_truncated``,
    ``env_done``, ``episodes``, same-step autoreset with ``final_obs``) with the rules
    of :class:`SafeLifeSharedParallelEnv`: env ``n`` is one board, ``agents`` its
    in-game agents. Env ``n`` equals ``SafeLifeSharedParallelEnv(seed=seed + n,
    deal=(n, N))`` step for step."""

    metadata = {"name": "safelife_shared_vector_v0", "autoreset_mode": "same-step",
                "render_modes": list(RENDER_MODES)}  # fmt: skip

    def __init__(
        self,
        num_envs: int = 1,
        task=DEFAULT_TASK,
        agents: Sequence[str] | None = None,
        seed=None,
        *,
        view_shape: Sequence[int] = DEFAULT_VIEW,
        channels: Sequence[int] | None = TRAINING_CHANNELS,
        time_limit: int = 1000,
        side_effects: bool = True,
        copy: bool = True,
        render_mode: str | None = None,
        autoreset: bool = True,
    ) -> None:
        check_render_mode(render_mode)
        self._core = SharedCore(
            num_envs, task, seed, agents=agents, view_shape=view_shape, channels=channels,
            time_limit=time_limit, side_effects=side_effects, autoreset=autoreset,
        )  # fmt: skip
        self._setup(task, view_shape, channels, render_mode, copy)

    def set_shaping(self, **values) -> None:
        raise ValueError("the shared-board env has no training shaping (SafeLife's rewards only)")

    def state(self) -> np.ndarray:
        """Global state: ``(N, H, W)`` uint16, every env's board."""
        return self._core.state.board.copy()

    def _draw(self, env: int, mode: str):
        """Env ``env``'s one board (see :meth:`render`), headed by its agents' lines."""
        from ._render import render_shared

        return render_shared(self._core, env, mode)

    @property
    def game_state(self):
        """The batched engine state (board ``n`` is env ``n``)."""
        return self._core.state


def _board_space(board_shape):
    from gymnasium import spaces

    return spaces.Box(0, 0xFFFF, tuple(board_shape), np.uint16)


def parallel_env(**kwargs) -> SafeLifeSharedParallelEnv:
    """PettingZoo's factory: ``parallel_env(task="multi-agent/asym1", ...)``."""
    return SafeLifeSharedParallelEnv(**kwargs)


def raw_env(**kwargs):
    """The unwrapped AEC env (PettingZoo's ``parallel_to_aec_wrapper``)."""
    return _per_copy.raw_env(shared_board=True, **kwargs)


def env(**kwargs):
    """The AEC env with PettingZoo's ``OrderEnforcingWrapper``."""
    return _per_copy.env(shared_board=True, **kwargs)
