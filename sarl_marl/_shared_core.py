"""The core of SafeLife's own multi-agent mode: N envs, each one board that its A
in-game agents share (rules spec §3.3, §4.6, §6.1; levels/training spec §4.7).

Env ``n`` plays board ``n``; episode row ``r = n·A + a`` is in-game agent ``a`` of that
board, and every ``(N, A)`` array here is indexed the same way. The agents act in index
order within a step (earlier agents' changes are visible to later ones), each scores
with its own points table and sees its own egocentric view, as in SafeLife with
``single_agent=False``.

**Lifecycle** (as :mod:`sarl_marl._core`). An agent ends at its own step:
``terminated`` when it exits or is destroyed, ``truncated`` when the time limit cuts
it. From the next step on its actions are no-ops (SafeLife's training loop sends 0 for
done agents) and its reward is 0, while the others play on, on the same board. Env
``n`` is done when all its agents are; autoreset then loads its next level.

**Side effects** are scored as SafeLife does in multi-agent mode: once per episode,
on the step where the board's last agent ends, from the whole board; the score goes to
every agent's row of that episode (the records of agents that ended earlier were made
before it, with ``side_effect`` "not yet").

**Rewards** are SafeLife's own: each agent's change in points from its own table, +1
on exiting. The per-copy core's reward channels, baselines and training shaping are
not offered here.
"""

from __future__ import annotations

import numpy as np

from . import _episodes, _state
from ._core import check_actions, draw_levels, make_streams, observe_and_autoreset
from .safelife import engine, serial
from .safelife.observe import check_view, observe

_EP_ARRAYS = _state.SHARED_EP_ARRAYS


def agent_ids(names) -> list[str]:
    """PettingZoo agent ids from a level's agent names: the names themselves when they
    are distinct, else ``<name>_<index>`` for every agent (build-coop: two ``default``)."""
    names = [str(n) for n in names]
    if len(set(names)) == len(names):
        return names
    return [f"{n}_{i}" for i, n in enumerate(names)]


class SharedCore:
    """Batched shared-board core. Arrays are ``(N, A, ...)``; rows ``n·A + a``."""

    def __init__(self, num_envs: int, task, seed, *, agents=None, view_shape, channels,
                 time_limit, side_effects, autoreset, remove_white_goals=True,
                 deal=(0, None), physics_mode="auto") -> None:  # fmt: skip
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        if int(time_limit) < 1:
            raise ValueError(f"time_limit must be >= 1, got {time_limit}")
        check_view(view_shape, channels)
        self.N = int(num_envs)
        self.view_shape = (int(view_shape[0]), int(view_shape[1]))
        self.channels = None if channels is None else tuple(int(ch) for ch in channels)
        self.time_limit = int(time_limit)
        self.side_effects = bool(side_effects)
        self.autoreset = bool(autoreset)
        self.remove_white_goals = bool(remove_white_goals)
        self.streams = make_streams(task, seed, self.N, deal, one_agent=False)
        drawn = [st.next() for st in self.streams]
        self._set_agents(drawn[0][0], agents)
        self._check_levels([lv for lv, _ in drawn])
        self.state = engine.init_state([lv for lv, _ in drawn], [sq for _, sq in drawn],
                                       physics_mode=physics_mode)  # fmt: skip
        self.level_seeds = [sq for _, sq in drawn]
        self.ep = _episodes.new_episode(self.N * self.A)
        self.over = np.zeros(self.N, bool)
        self._after_reset(np.arange(self.N))
        self._obs = None
        self.obs = self._observe()

    def _set_agents(self, level, agents) -> None:
        """Agent ids from the first level's names, or the given ``agents`` (one per agent)."""
        self.level_names = tuple(level.agent_names)
        if not self.level_names:
            raise ValueError(f"level {level.name!r} has no in-game agent")
        self.names_given = agents is not None
        if agents is None:
            self.agents = tuple(agent_ids(self.level_names))
        else:
            self.agents = tuple(str(a) for a in agents)
            if len(set(self.agents)) != len(self.agents) or len(self.agents) != len(
                self.level_names
            ):
                raise ValueError(
                    f"agents must be {len(self.level_names)} distinct names (one per in-game "
                    f"agent of level {level.name!r}), got {agents!r}"
                )
        self.A = len(self.agents)

    def _check_levels(self, levels) -> None:
        for lv in levels:
            if len(lv.agent_locs) != self.A:
                raise ValueError(
                    f"level {lv.name!r} has {len(lv.agent_locs)} in-game agents; this env's "
                    f"levels have {self.A} ({', '.join(self.agents)})"
                )
            if not self.names_given and tuple(lv.agent_names) != self.level_names:
                raise ValueError(
                    f"level {lv.name!r} names its agents {list(lv.agent_names)}, the first "
                    f"level {list(self.level_names)}; give agents=[...] to name them yourself"
                )

    def rows_of(self, envs) -> np.ndarray:
        """Episode rows ``n·A + a`` of envs ``envs`` (every agent of each)."""
        return (np.asarray(envs, np.int64)[:, None] * self.A + np.arange(self.A)).reshape(-1)

    def live(self) -> np.ndarray:
        """``(N·A,)`` bool: the agent of row ``n·A + a`` has not ended its episode yet."""
        return self.state.active.reshape(-1)

    # --- reset ----------------------------------------------------------------------
    def reset(self, envs=None, seeds=None) -> None:
        """Load the next level of each env in ``envs`` (all by default); ``obs`` is then
        the new observation."""
        with draw_levels(self.streams, envs, seeds) as (envs, drawn):  # undone if refused
            self._check_levels([lv for lv, _ in drawn])
            engine.reset_boards(self.state, envs, [lv for lv, _ in drawn],
                                [sq for _, sq in drawn])  # fmt: skip
        for n, (_, sq) in zip(envs, drawn, strict=True):
            self.level_seeds[n] = sq
        self.over[envs] = False
        self._after_reset(envs)
        self.obs = self._observe()

    def _after_reset(self, envs) -> None:
        _episodes.reset_rows(
            self.ep, self.rows_of(envs), self.state.agent_locs[envs].reshape(-1, 2)
        )

    def _observe(self) -> np.ndarray:
        """``(N, A, h, w, C)`` uint8 views, each centred on its own agent (or raw words)."""
        if self.channels is None:
            return observe(self.state, self.view_shape, None, self.remove_white_goals)
        self._obs = observe(self.state, self.view_shape, self.channels,
                            self.remove_white_goals, out=self._obs)  # fmt: skip
        return self._obs

    # --- step ---------------------------------------------------------------------------
    def step(self, actions):
        """One step of every env. Returns ``(obs, rewards, terminated, truncated, info)``,
        all ``(N, A, ...)``; ``info`` as the per-copy core's."""
        acts = check_actions(actions, (self.N, self.A))
        if not self.autoreset and self.over.any():
            raise ValueError(f"envs {np.flatnonzero(self.over).tolist()} are over; call reset()")
        st, ep = self.state, self.ep
        active = st.active.copy()
        events = engine.step(st, np.where(active, acts, 0), self.time_limit)
        ended = active & ~st.active
        terminated = ended & ~st.agent_alive()  # exited or destroyed
        truncated = ended & ~terminated  # cut by the time limit
        ep.length += active.reshape(-1)
        ep.raw += events.reward.reshape(-1)
        ep.ret += events.reward.reshape(-1)
        env_done = ~st.active.any(axis=1)
        done_envs = np.flatnonzero(env_done)
        if self.side_effects and len(done_envs):
            seeds = [self.level_seeds[n] for n in done_envs]
            _episodes.episodic_side_effects(st, ep, done_envs, seeds, per_board=self.A)
        done_rows = np.flatnonzero(ended.reshape(-1))
        info = {"active": active, "agent_done": terminated, "agent_truncated": truncated,
                "env_done": env_done,
                "episodes": self.episode_records(done_rows) if len(done_rows) else []}  # fmt: skip
        observe_and_autoreset(self, done_envs, info)
        return self.obs, events.reward.copy(), terminated, truncated, info

    # --- metrics ------------------------------------------------------------------------
    def episode_records(self, rows) -> list[dict]:
        """Final metrics of the agents of ``rows`` (call at their last step)."""
        return _episodes.episode_records(self.state, self.ep, self.agents, rows,
                                         self.side_effects, self.A)  # fmt: skip

    def metrics(self, rows) -> list[dict]:
        """Each row's episode so far (final at its agent's last step)."""
        return _episodes.metrics(self.state, self.ep, rows, self.side_effects, self.A)

    # --- plain-data state (checkpoints) ------------------------------------------------
    def state_dict(self) -> dict:
        """Everything that evolves, as plain data (arrays, numbers, lists, dicts)."""
        return {
            "game": serial.game_state_dict(self.state),
            "episode": serial.arrays(self.ep, _EP_ARRAYS),
            "over": self.over.copy(),
            "level_seeds": [serial.seedseq_state(s) for s in self.level_seeds],
            "streams": [s.state_dict() for s in self.streams],
        }

    def load_state_dict(self, data: dict) -> None:
        """Restore :meth:`state_dict` output into a core built with the same arguments.
        Everything is validated before anything is set: a bad field leaves it as it was."""
        _state.apply_state(self, _state.checked_state(self, data, _EP_ARRAYS))
        self.obs = self._observe()
