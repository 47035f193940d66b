"""SARL's safe agent in a process of its own (``TrainConfig.safe_process``).

Trained from scratch, the safe agent shares one thing with the task agent: the
regulariser's target π_safe(·|s) on the task agent's states. With ``safe_process`` its
envs, rollout and PPO update run in a spawned worker process, on a core of its own,
while the task agent's run in the trainer's process. Threads (``parallel_updates``)
cannot do that: the two agents' Python takes turns on one interpreter lock at every
torch op, and SARL's update ran about 1.4× faster in two threads, not 2×.

One iteration, as the trainer drives it:

1. ``start_collect(schedule)``: the worker applies the shaping schedule's values and
   rolls its lane for ``steps_per_env`` steps while the trainer rolls the task lane;
   ``finish_collect()`` returns its timings, the counters and the finished episodes;
2. ``start_update()``: the worker runs its PPO update while the trainer runs the task
   agent's; ``finish_update()`` returns its statistics and the new weights, which the
   trainer loads into its copy of the safe learner (``Trainer.safe``). That copy is the
   safe agent as it acted in the iteration's rollout, so the trainer computes the
   regulariser's target π_safe(·|s) on the task batch itself (no observations cross), and
   evaluation and checkpoints see the worker's agent.

The worker builds its learner and env exactly as the in-process trainer does (same
seeds, same order of draws), so a run gives the same numbers with or without it
(``tests/test_trainers_core.py``). A worker's error comes back as a ``RuntimeError``
carrying its traceback; the worker exits when the trainer closes it, when the pipe
closes, or with the trainer's process (it is a daemon, and ignores Ctrl-C, which the
trainer handles).
"""

from __future__ import annotations

import multiprocessing as mp
import signal
import traceback
from typing import Any

import numpy as np
import torch

from .config import TrainConfig


def _serve(conn, cfg_dict: dict, env_factory, request, seeds: tuple[int, int, int]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the trainer's process handles Ctrl-C
    try:
        from .envs import apply_schedule
        from .learner import Learner
        from .sarl import Lane, roll_lane

        cfg = TrainConfig.from_dict(cfg_dict)
        torch.set_num_threads(cfg.threads)
        torch.set_flush_denormal(cfg.flush_denormal)  # this thread and those it starts
        env = env_factory(request)
        obs_shape = tuple(env.single_observation_space.shape)
        num_actions = int(env.single_action_space.n)
        learner = Learner.build(cfg, obs_shape, num_actions, *seeds)
        lane = Lane(env, request, [learner],
                    actions=torch.zeros((cfg.envs, 1), dtype=torch.int64))  # fmt: skip
        obs, _ = env.reset(seed=request.seed)
        lane.obs = np.asarray(obs)
        conn.send(("ready", (tuple(env.agents), env.num_envs, obs_shape, num_actions)))
    except BaseException:  # noqa: BLE001 - reported to the trainer, which raises
        conn.send(("error", traceback.format_exc()))
        return
    while True:
        try:
            cmd, arg = conn.recv()
        except (EOFError, OSError):
            return
        try:
            if cmd == "close":
                conn.send(("ok", None))
                return
            if cmd == "collect":
                apply_schedule(env, arg)
                tally = {"taken": {}, "active": {}, "episodes": {}}
                times = roll_lane(lane, cfg.steps_per_env, tally)
                conn.send(("ok", (times, tally)))
            elif cmd == "update":
                batch = learner.prepare()
                stats = learner.optimize(batch) if batch is not None else None
                conn.send(("ok", (stats, learner.policy.state_dict())))
            elif cmd == "state":
                exact = hasattr(env, "state_dict")
                conn.send(("ok", (learner.state_dict(), env.state_dict() if exact else None,
                                  lane.obs.copy())))  # fmt: skip
            elif cmd == "load":
                learner_state, env_state, obs = arg
                learner.load_state_dict(learner_state)
                if env_state is not None:
                    env.load_state_dict(env_state)
                    lane.obs = np.asarray(obs)
                conn.send(("ok", env_state is not None))
            else:
                raise ValueError(f"unknown command {cmd!r}")
        except BaseException:  # noqa: BLE001 - reported to the trainer, which raises
            conn.send(("error", traceback.format_exc()))


class SafeWorker:
    """The trainer's end of the safe agent's worker process (see the module docstring)."""

    def __init__(self, cfg: TrainConfig, env_factory, request, seeds: tuple[int, int, int]):
        ctx = mp.get_context("spawn")  # a forked torch (OpenMP, oneDNN threads) can hang
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, cfg.to_dict(), env_factory,
                                                      request, seeds),
                                 daemon=True, name="sarl-safe-agent")  # fmt: skip
        self._proc.start()
        child.close()
        self.agents, self.num_envs, self.obs_shape, self.num_actions = self._reply("ready")

    def _reply(self, want: str = "ok") -> Any:
        try:
            kind, value = self._conn.recv()
        except (EOFError, OSError) as exc:
            self._proc.join(timeout=5)
            hint = ("; it is spawned, so it re-imports the main script: a script that starts "
                    "training needs its code under `if __name__ == \"__main__\":` (see its "
                    "error above), or set safe_process=False") if want == "ready" else ""  # fmt: skip
            raise RuntimeError(f"the safe agent's worker process died (exit code "
                               f"{self._proc.exitcode}){hint}") from exc  # fmt: skip
        if kind == "error":
            raise RuntimeError(f"the safe agent's worker process failed:\n{value}")
        if kind != want:
            raise RuntimeError(f"the safe agent's worker answered {kind!r}, expected {want!r}")
        return value

    def start_collect(self, schedule: dict[str, float]) -> None:
        self._conn.send(("collect", schedule))

    def finish_collect(self) -> tuple[tuple[float, float], dict]:
        return self._reply()

    def start_update(self) -> None:
        self._conn.send(("update", None))

    def finish_update(self):
        """(UpdateStats, or None without active transitions; the policy's state_dict)."""
        return self._reply()

    def state(self) -> tuple[dict, Any, np.ndarray]:
        self._conn.send(("state", None))
        return self._reply()

    def load(self, learner_state: dict, env_state: Any, obs: np.ndarray) -> bool:
        self._conn.send(("load", (learner_state, env_state, obs)))
        return self._reply()

    def close(self) -> None:
        if self._proc.is_alive():
            try:
                self._conn.send(("close", None))
                self._reply()
            except (RuntimeError, OSError, BrokenPipeError):
                pass
            self._proc.join(timeout=10)
            if self._proc.is_alive():
                self._proc.kill()
        self._conn.close()
