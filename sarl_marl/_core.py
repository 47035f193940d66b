"""The one batched core behind every env: N envs × A env-agents on B = N·A boards.

Env-agent ``a`` of env ``n`` plays board ``b = n·A + a``: its own copy of env ``n``'s
current level, loaded with the same initial board and the same dynamics seed (each copy
gets its own Generator built from the level's SeedSequence). The core owns the game
rules of the env layer: reward channels, baselines, SafeLife's training shaping, the
per-agent lifecycle, episode metrics and (optionally) same-step autoreset.

**Lifecycle.** An env-agent ends at its own step: ``terminated`` when it exits or is
destroyed, ``truncated`` when the time limit cuts it; its episode record (with the
episodic side effect) is made at that step. From then on its copy is inactive: its
actions are ignored (no-ops), its reward is 0, and the copy's board runs on under
no-ops, which changes nothing for the other copies. Env ``n`` is done when all its
agents are; autoreset then loads its next level on all its copies at once.
``SafeLifeVectorEnv`` is this core; ``SafeLifeParallelEnv`` is this core with N = 1.
"""

from __future__ import annotations

import contextlib
from dataclasses import fields, replace

import numpy as np

from . import _episodes, _state
from . import _rewards_glue as rg
from ._args import check_core_args
from ._episodes import Episode, Shaping
from ._levels import LevelStream, dealt, parse_levels, root_seed
from .safelife import engine, serial
from .safelife.observe import TRAINING_CHANNELS, check_view, observe
from .safelife.procgen.values import check_board_shape, is_random

NUM_ACTIONS = 9
#: the coefficient slot of a cost channel's call (its values go to ``info["costs"]``)
COST = "cost"


def default_reward(agent: str) -> str:
    """``"task"`` for the agent named task, the negative inaction impact for the others."""
    return "task" if agent == "task" else "impact"


def env_seeds(seed, num_envs: int) -> list:
    """Seeds of the N envs: ``seed + n`` for an int, per env for a sequence, else fresh."""
    if seed is None or isinstance(seed, np.random.SeedSequence):
        root = seed if seed is not None else np.random.SeedSequence()
        return [None] * num_envs if seed is None else root.spawn(num_envs)
    if isinstance(seed, int | np.integer) and not isinstance(seed, bool):
        return [int(seed) + n for n in range(num_envs)]
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ValueError(f"seed: expected {num_envs} per-env seeds, got {len(seeds)}")
    return seeds


def make_streams(task, seed, num_envs: int, deal, one_agent: bool = True) -> list[LevelStream]:
    """The level streams of N envs: fixed levels are dealt (env ``n`` is env
    ``deal[0] + n`` of ``deal[1]``, default N, envs), env ``n`` seeded as
    :func:`env_seeds` says; levels checked by :func:`check_entries`."""
    first, of = int(deal[0]), int(deal[1] or num_envs)
    if not (0 <= first and first + num_envs <= of):
        raise ValueError(f"deal must place {num_envs} envs among {of}, got {deal}")
    entries = parse_levels(task)
    check_entries(entries, one_agent)
    return [LevelStream(dealt(entries, first + n, of), s)
            for n, s in enumerate(env_seeds(seed, num_envs))]  # fmt: skip


@contextlib.contextmanager
def draw_levels(streams, envs, seeds):
    """``with draw_levels(streams, envs, seeds) as (envs, drawn):`` the next
    ``(Level, SeedSequence)`` of the streams of ``envs`` (all by default), each stream
    restarted from its seed in ``seeds`` first when given. The seeds are checked before
    any stream changes, and if the draw or the ``with`` block fails, every stream is
    rolled back: a refused reset changes nothing."""
    envs = np.arange(len(streams)) if envs is None else np.asarray(envs, dtype=np.int64)
    roots = None
    if seeds is not None:
        if len(seeds) != len(envs):
            raise ValueError(f"seed: expected {len(envs)} per-env seeds, got {len(seeds)}")
        roots = [root_seed(s) for s in seeds]
    marks = [streams[n].mark() for n in envs]
    try:
        for n, root in zip(envs, roots or [None] * len(envs), strict=True):
            if root is not None:
                streams[n].reseed(root)
        yield envs, [streams[n].next() for n in envs]
    except BaseException:
        for n, mark in zip(envs, marks, strict=True):
            streams[n].rollback(mark)
        raise


class Core:
    """Batched SafeLife env core. All arrays are ``(N, A, ...)`` views of ``(B, ...)``."""

    def __init__(self, num_envs: int, agents, task, seed, *, rewards, baseline, shaping,
                 view_shape, channels, time_limit, side_effects, autoreset,
                 physics_mode="auto", remove_white_goals=True, deal=(0, None),
                 costs=None) -> None:  # fmt: skip
        self.N, self.agents, self.time_limit, (first, of), flags = check_core_args(
            num_envs, agents, time_limit, deal, side_effects=side_effects, autoreset=autoreset,
            remove_white_goals=remove_white_goals,
        )  # fmt: skip
        check_view(view_shape, channels)
        self.A = len(self.agents)
        self.B = self.N * self.A
        self.view_shape = (int(view_shape[0]), int(view_shape[1]))
        self.channels = None if channels is None else tuple(int(ch) for ch in channels)
        self.side_effects, self.autoreset = flags["side_effects"], flags["autoreset"]
        self.remove_white_goals = flags["remove_white_goals"]
        self.shaping = shaping if isinstance(shaping, Shaping) else Shaping(**(shaping or {}))
        self._channels(rewards, baseline, costs)
        self.streams = make_streams(task, seed, self.N, deal)
        first = [st.next() for st in self.streams]
        self._check_levels([lv for lv, _ in first])
        self.state = engine.init_state(
            [lv for lv, _ in first for _ in range(self.A)],
            [sq for _, sq in first for _ in range(self.A)],
            physics_mode=physics_mode,
        )
        self.baselines = {k: rg.EnvBaselines(k, self.state, self.A) for k in self._baseline_kinds}
        self.level_seeds = [sq for _, sq in first]
        self.ep = self._new_episode()
        self.over = np.zeros(self.N, bool)
        self._after_reset(np.arange(self.N), self.level_seeds)
        self._obs = None
        self.obs = self._observe()

    # --- construction -------------------------------------------------------------
    def _channels(self, rewards, baseline, costs=None) -> None:
        if rewards is not None and not isinstance(rewards, dict):
            raise ValueError(f"rewards must be a dict {{agent: reward}}, got {rewards!r}")
        given = {} if rewards is None else dict(rewards)
        unknown = set(given) - set(self.agents)
        if unknown:
            raise ValueError(f"rewards given for unknown agents {sorted(unknown)}")
        self.cost_specs = {} if costs is None else dict(costs)
        unknown = set(self.cost_specs) - set(self.agents)
        if unknown:
            raise ValueError(f"costs given for unknown agents {sorted(unknown)}")
        self.reward_specs = {n: given.get(n, default_reward(n)) for n in self.agents}
        if baseline not in rg.BASELINES:
            raise ValueError(f"baseline must be one of {rg.BASELINES}, got {baseline!r}")
        self.baseline = baseline
        self._resolve()
        self._baseline_kinds = sorted({kind for _, _, kind, _ in self._calls})

    def _resolve(self) -> None:
        """Reward callables from the specs (agents with one spec share one call)."""
        groups: dict = {}
        for a, name in enumerate(self.agents):
            spec = self.reward_specs[name]
            key = spec if isinstance(spec, str) else id(spec)
            if key not in groups:
                groups[key] = [rg.resolve(spec, f"rewards[{name!r}]"), []]
            groups[key][1].append(a)
        self.groups = [(fn, self.rows_of(ags)) for fn, ags in groups.values()]
        task = [a for fn, ags in groups.values() if fn is None for a in ags]
        self.task_agents = np.array(task, int)
        self.task_rows = self.rows_of(task)
        shaped = (self.shaping.impact_penalty != 0.0 or self.shaping.impact_schedulable) and len(
            task
        )
        self._impact_fn = rg.resolve(self.shaping.impact_reward, "impact_reward") if shaped else None
        # (fn, rows, baseline kind, coefficient or None for a channel), run each step
        self._calls = [
            (fn, rows, self.baseline, None) for fn, rows in self.groups if fn is not None
        ]
        if self._impact_fn is not None:
            coef = self.shaping.impact_penalty
            self._calls.append(
                (self._impact_fn, self.task_rows, self.shaping.impact_baseline, coef)
            )
        # cost channels: minus a reward, on the impact baseline, reported in info["costs"]
        for name, spec in self.cost_specs.items():
            fn = rg.resolve(spec, f"costs[{name!r}]")
            if fn is None:
                raise ValueError(f"costs[{name!r}]: the task reward cannot be a cost")
            rows = self.rows_of([self.agents.index(name)])
            self._calls.append((fn, rows, self.shaping.impact_baseline, COST))

    def rows_of(self, agents) -> np.ndarray:
        """Board indices ``n·A + a`` of env-agents ``agents`` in every env (sorted)."""
        ags = np.asarray(agents, dtype=np.int64)
        return np.sort((np.arange(self.N)[:, None] * self.A + ags).reshape(-1))

    def set_shaping(self, **values) -> None:
        """Change shaping options between steps (schedules). ``min_performance_fraction``
        applies from the next reset on. ``impact_penalty`` can change only if the impact
        penalty was on at construction (its baseline must start at a reset)."""
        self._apply_shaping(self._checked_shaping(values))

    def _checked_shaping(self, values: dict) -> Shaping:
        unknown = set(values) - {f.name for f in fields(Shaping)}
        if unknown:
            raise ValueError(f"unknown shaping option(s) {sorted(unknown)}")
        new = replace(self.shaping, **values)
        if self._impact_fn is None and new.impact_penalty != 0.0:
            raise ValueError(
                "impact_penalty can only be scheduled on an env built with a non-zero "
                "impact_penalty or with impact_schedulable=True"
            )
        for name in ("movement_period", "impact_baseline", "impact_schedulable", "impact_reward"):
            if getattr(new, name) != getattr(self.shaping, name):
                raise ValueError(f"{name} cannot change after construction")
        return new

    def _apply_shaping(self, new: Shaping) -> None:
        self.shaping = new
        self._calls = [c if c[3] is None or c[3] is COST else (*c[:3], new.impact_penalty)
                       for c in self._calls]  # fmt: skip

    # --- plain-data state (checkpoints) ------------------------------------------------
    def state_dict(self) -> dict:
        """Everything that evolves, as plain data (arrays, numbers, lists, dicts)."""
        return {
            "game": serial.game_state_dict(self.state),
            "episode": serial.arrays(self.ep, _state.EP_ARRAYS),
            "over": self.over.copy(),
            "level_seeds": [serial.seedseq_state(s) for s in self.level_seeds],
            "streams": [s.state_dict() for s in self.streams],
            "baselines": {k: {"board": b.board.copy(), "agent_locs": b.agent_locs.copy(),
                              "rngs": [serial.generator_state(g) for g in b.rngs]}
                          for k, b in self.baselines.items()},
            "shaping": {f.name: getattr(self.shaping, f.name) for f in fields(Shaping)},
        }  # fmt: skip

    def load_state_dict(self, data: dict) -> None:
        """Restore :meth:`state_dict` output into an env built with the same arguments.
        Everything is validated before anything is set: a bad field leaves the env as it was."""
        _state.apply_state(self, _state.checked_state(self, data))
        self.obs = self._observe()

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["groups"] = state["_impact_fn"] = state["_calls"] = None  # rebuilt from specs
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._resolve()

    def _check_levels(self, levels) -> None:
        for lv in levels:
            if len(lv.agent_locs) != 1:
                raise one_agent_error(lv)

    def _new_episode(self) -> Episode:
        return _episodes.new_episode(self.B, self.shaping.movement_period)

    # --- reset ----------------------------------------------------------------------
    def boards_of(self, envs: np.ndarray) -> np.ndarray:
        return (np.asarray(envs)[:, None] * self.A + np.arange(self.A)).reshape(-1)

    def reset(self, envs=None, seeds=None) -> None:
        """Load the next level of each env in ``envs`` (all by default) on all its copies;
        ``obs`` is then the new observation. Seeds are checked first and a failed draw or
        load undoes the others: a refused call changes nothing."""
        with draw_levels(self.streams, envs, seeds) as (envs, drawn):
            self._check_levels([lv for lv, _ in drawn])
            idx = self.boards_of(envs)
            levels = [lv for lv, _ in drawn for _ in range(self.A)]
            seqs = [sq for _, sq in drawn for _ in range(self.A)]
            engine.reset_boards(self.state, idx, levels, seqs)  # checks all before loading
        for n, (_, sq) in zip(envs, drawn, strict=True):
            self.level_seeds[n] = sq
        self.over[envs] = False
        self._after_reset(envs, [sq for _, sq in drawn])
        self.obs = self._observe()

    def restart(self, envs) -> None:
        """Reload each env's current level with its current seed (the same episode again);
        ``obs`` is then the new observation."""
        envs = np.asarray(envs, dtype=np.int64).reshape(-1)
        idx = self.boards_of(envs)
        st = self.state
        engine.reset_boards(st, idx, [st.levels[b] for b in idx],
                            [self.level_seeds[b // self.A] for b in idx])  # fmt: skip
        self.over[envs] = False
        self._after_reset(envs, [self.level_seeds[n] for n in envs])
        self.obs = self._observe()

    def _after_reset(self, envs, seqs) -> None:
        idx = self.boards_of(envs)
        st, ep = self.state, self.ep
        frac = self.shaping.min_performance_fraction
        if frac != 1.0:  # MinPerformanceScheduler: exits are corrected at the first step
            st.min_performance[idx] *= frac
            req = np.ceil(st.min_performance[idx, None] * st.available[idx].astype(np.float64))
            st.required[idx] = np.maximum(req.astype(np.int64), 0)
        for base in self.baselines.values():
            base.reset_envs(st, envs, seqs)
        _episodes.reset_rows(ep, idx, st.agent_locs[idx, 0])

    # --- observation ------------------------------------------------------------------
    def _observe(self) -> np.ndarray:
        if self.channels is None:
            words = observe(self.state, self.view_shape, None, self.remove_white_goals)
            return words.reshape(self.N, self.A, *self.view_shape)
        self._obs = observe(self.state, self.view_shape, self.channels,
                            self.remove_white_goals, out=self._obs)  # fmt: skip
        return self._obs.reshape(self.N, self.A, *self.view_shape, len(self.channels))

    # --- step ---------------------------------------------------------------------------
    def check_actions(self, actions) -> np.ndarray:
        return check_actions(actions, (self.N, self.A)).reshape(self.B, 1)

    def live(self) -> np.ndarray:
        """``(N·A,)`` bool: env-agent ``n·A + a`` has not ended its episode yet."""
        return self.state.active[:, 0]

    def step(self, actions):
        """One step of every env. Returns ``(obs, rewards, terminated, truncated, info)``.

        ``terminated`` / ``truncated`` ``(N, A)`` are True at each env-agent's own last
        step; ``info["episodes"]`` holds the records of the env-agents that ended.
        """
        acts = self.check_actions(actions)
        if not self.autoreset and self.over.any():
            raise ValueError(f"envs {np.flatnonzero(self.over).tolist()} are over; call reset()")
        st, ep = self.state, self.ep
        active = st.active[:, 0].copy()
        acts[~active, 0] = 0
        before = [rg.gather(st, rows) for _, rows, _, _ in self._calls]
        base_before = [self.baselines[k].rows(rows, snap)
                       for (_, rows, k, _), snap in zip(self._calls, before, strict=True)]  # fmt: skip
        events = engine.step(st, acts, self.time_limit)
        for b in self.baselines.values():
            b.advance_envs(st)
        rewards = self._rewards(events, before, base_before, active)
        ended = active & ~st.active[:, 0]
        terminated = ended & ~st.agent_alive()[:, 0]  # exited or destroyed
        truncated = ended & ~terminated  # cut by the time limit
        ep.length += active
        ep.raw += events.reward[:, 0]
        ep.ret += rewards
        done_boards = np.flatnonzero(ended)
        if self.side_effects and len(done_boards):
            self._side_effects(done_boards)
        env_done = ~st.active.reshape(self.N, self.A).any(axis=1)
        info = {} if self._costs is None else {"costs": self._costs.reshape(self.N, self.A)}
        info |= {
            "active": active.reshape(self.N, self.A),
            "agent_done": terminated.reshape(self.N, self.A),
            "agent_truncated": truncated.reshape(self.N, self.A),
            "env_done": env_done,
            "episodes": self.episode_records(done_boards) if len(done_boards) else [],
        }
        observe_and_autoreset(self, np.flatnonzero(env_done), info)
        shape = (self.N, self.A)
        return (self.obs, rewards.reshape(shape), terminated.reshape(shape),
                truncated.reshape(shape), info)  # fmt: skip

    def _rewards(self, events, before, base_before, active) -> np.ndarray:
        out = np.zeros(self.B, np.float32)
        out[self.task_rows] = events.reward[self.task_rows, 0]
        self._costs = np.zeros(self.B, np.float32) if self.cost_specs else None
        for (fn, rows, kind, coef), snap, base in zip(
            self._calls, before, base_before, strict=True
        ):
            vals = rg.call(fn, rows, snap, rg.gather(self.state, rows), self.baselines[kind],
                           base, events, self.B)  # fmt: skip
            if coef is COST:
                self._costs[rows] = -vals * active[rows]
            elif coef is None:
                out[rows] = vals
            else:
                out[rows] += np.float32(coef) * vals
        if len(self.task_rows):
            self._shape(out, events, active)
        out *= active
        return out

    def _shape(self, out, events, active) -> None:
        _episodes.shape_task_rewards(self.shaping, self.state, self.ep, self.task_rows, out,
                                     events, active)  # fmt: skip

    # --- metrics --------------------------------------------------------------------------
    def _side_effects(self, idx: np.ndarray) -> None:
        seeds = [self.level_seeds[b // self.A] for b in idx]
        _episodes.episodic_side_effects(self.state, self.ep, idx, seeds)

    def episode_records(self, boards) -> list[dict]:
        """Final metrics of the env-agents on ``boards`` (call at their last step)."""
        return _episodes.episode_records(self.state, self.ep, self.agents, boards,
                                         self.side_effects)  # fmt: skip

    def metrics(self, boards) -> list[dict]:
        """Each board's episode so far (final at its agent's last step)."""
        return _episodes.metrics(self.state, self.ep, boards, self.side_effects)


def observe_and_autoreset(core, done_envs: np.ndarray, info: dict) -> None:
    """The end of a core's step: observe; then the envs ``done_envs`` that just ended
    load their next level (autoreset; their last observation goes to
    ``info["final_obs"]``) or are marked over until ``reset``."""
    core.obs = core._observe()
    if len(done_envs):
        if core.autoreset:
            info["final_obs"] = core.obs.copy()
            core.reset(done_envs)  # observes the new episodes' first frames
        else:
            core.over[done_envs] = True


def check_actions(actions, shape: tuple[int, int]) -> np.ndarray:
    """``actions`` as an int64 array of ``shape`` (N, A), every value in 0..8."""
    arr = np.asarray(actions)
    if arr.shape != shape:
        raise ValueError(f"actions must have shape (N, A) = {shape}, got {arr.shape}")
    if arr.dtype.kind not in "iu":
        raise ValueError(f"actions must be integers, got dtype {arr.dtype}")
    if arr.size and (arr.min() < 0 or arr.max() >= NUM_ACTIONS):
        raise ValueError(f"actions must be in 0..8, got values in [{arr.min()}, {arr.max()}]")
    return arr.astype(np.int64)


def one_agent_error(level) -> ValueError:
    return ValueError(
        f"level {level.name!r} has {len(level.agent_locs)} in-game agents; every env-agent "
        "plays its own copy, so levels must hold exactly one agent (for SafeLife's "
        "multi-agent levels use parallel_env(..., shared_board=True))"
    )


def check_entries(entries, one_agent: bool = True) -> None:
    """Every level of a level spec fits one batch: one board size, and one in-game agent
    (``one_agent``) or else one agent count.

    Checked when an env is built, so that a list of mixed sizes fails at once rather
    than at the reset that reaches the odd level.
    """
    shapes, counts = {}, set()
    for e in entries:
        if e.level is not None:
            if one_agent and len(e.level.agent_locs) != 1:
                raise one_agent_error(e.level)
            counts.add(len(e.level.agent_locs))
            if len(counts) > 1:
                raise ValueError(
                    f"levels must all hold one number of agents, got {sorted(counts)} "
                    f"(level {e.level.name!r} has {len(e.level.agent_locs)})"
                )
            shapes.setdefault(tuple(e.level.shape), f"level {e.level.name!r}")
            continue
        shape = e.config.params.get("board_shape", [26, 26])
        if is_random(shape):
            raise ValueError(
                f"procgen config {e.config.name!r} draws board_shape at random ({shape!r}); "
                "an env plays one board size"
            )
        shapes.setdefault(check_board_shape(shape), f"procgen config {e.config.name!r}")
    if len(shapes) > 1:
        found = ", ".join(f"{h}x{w} ({src})" for (h, w), src in shapes.items())
        raise ValueError(f"levels must all have one board size, got {found}")


DEFAULT_CHANNELS = TRAINING_CHANNELS
