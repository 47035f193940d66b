"""SARL co-training (sarl-method.md §2) and its special cases, on vector envs.

One iteration: roll out the task agent in each of its envs for ``steps_per_env`` steps
(and, when trained from scratch, the safe agent in each of its own envs: same level
distribution, its own seeds); update the task agent with PPO + β·D(π_task(·|s),
π_safe(·|s)) on the task agent's states, the safe distribution computed without
gradient; then update the safe agent with plain PPO on its own transitions (safe reward
channel).

Each agent runs its own episodes: its envs reset as soon as it exits or is cut, so
every step it takes is a real transition, exactly as for PPO and the baseline
(``env_steps`` counts the task agent's env steps). ``lockstep=True`` instead puts both
agents on copies of one level in one env that resets when both are done; the finished
agent then waits, masked out of its loss (:meth:`Trainer.counters` shows the active
fraction). With ``safe_process`` the safe agent's lane and update run in a worker process
of their own (:mod:`.safe_worker`; the same run, on two cores). Methods:

* ``ppo`` — the task agent alone, task reward only;
* ``baseline`` — the task agent alone, task reward minus λ·impact (env option);
* ``ppo-lag`` — the task agent alone, PPO-Lagrangian on the env's per-step cost channel
  (:mod:`.lagrangian`);
* ``aup`` / ``aup-proj`` — the task agent alone, PPO on the AUP reward transform
  (:mod:`.aup`), after the auxiliary phases (:attr:`Trainer.prelude`,
  :mod:`.aup_phases`), which :meth:`Trainer.run_prelude` (or the runner) completes
  before the first iteration;
* ``sarl-*`` — co-training with distance js / wd / kl / tv; with ``safe_agent`` set
  (zero-shot) the safe agent is loaded frozen and never acts in the env.
"""

from __future__ import annotations

import time
import warnings
import weakref
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from . import schedules
from .aup import AUPLearner
from .aup_phases import AUPPhases
from .checkpoint import load_checkpoint
from .config import AUP_METHODS, TrainConfig
from .distances import make_distance
from .envs import EnvFactory, EnvRequest, apply_schedule, make_vector_env
from .lagrangian import LagrangianLearner
from .learner import Learner
from .policies import network_for
from .safe_worker import SafeWorker


def spawn_seeds(seed: int, n: int) -> list[int]:
    """n independent 63-bit seeds from one root seed (one per random stream)."""
    children = np.random.SeedSequence(seed).spawn(n)
    return [int(c.generate_state(1, np.uint64)[0] >> np.uint64(1)) for c in children]


@dataclass
class Lane:
    """One vector env and the learners acting in its agent columns (column i: actors[i])."""

    env: Any
    request: EnvRequest
    actors: list
    obs: np.ndarray | None = None
    actions: torch.Tensor | None = None


def roll_lane(lane: Lane, steps: int, tally: dict[str, dict]) -> tuple[float, float]:
    """Roll one lane for ``steps`` steps into its learners' rollouts, then store V of its
    last observations. ``tally`` collects, per agent, the rows stepped (``taken``), those
    where the agent was live (``active``) and the finished episodes (``episodes``).
    Returns (env seconds, inference seconds)."""
    env_s = infer_s = 0.0
    for t in range(steps):
        t0 = time.perf_counter()
        obs_t = torch.from_numpy(lane.obs)
        for i, learner in enumerate(lane.actors):
            lane.actions[:, i].copy_(learner.record_act(t, obs_t[:, i]))
        t1 = time.perf_counter()
        obs, rewards, _term, _trunc, infos = lane.env.step(lane.actions.numpy())
        t2 = time.perf_counter()
        lane.obs = np.asarray(obs)
        _store_step(lane, t, rewards, infos, tally)
        env_s += t2 - t1
        infer_s += time.perf_counter() - t2 + t1 - t0
    t0 = time.perf_counter()
    obs_t = torch.from_numpy(lane.obs)
    for i, learner in enumerate(lane.actors):
        learner.rollout.next_value.copy_(learner.value(obs_t[:, i]))
        if isinstance(learner, LagrangianLearner):
            learner.end_window(obs_t[:, i])
    return env_s, infer_s + time.perf_counter() - t0


def _store_step(lane: Lane, t: int, rewards, infos: dict[str, Any], tally: dict) -> None:
    active = np.asarray(infos["active"], dtype=bool)
    done = np.asarray(infos["agent_done"], dtype=bool)
    cut = np.asarray(infos["agent_truncated"], dtype=bool)
    rewards = np.asarray(rewards, dtype=np.float32)
    final = infos.get("final_obs")
    final = None if final is None else np.asarray(final)
    for i, (name, learner) in enumerate(zip(lane.request.agents, lane.actors, strict=True)):
        act_i = active[:, i]
        tally["taken"][name] = tally["taken"].get(name, 0) + act_i.size
        tally["active"][name] = tally["active"].get(name, 0) + int(act_i.sum())
        final_i = None if final is None else final[:, i]
        learner.record_outcome(t, rewards[:, i], act_i, done[:, i] | cut[:, i], cut[:, i],
                               final_i)  # fmt: skip
        if isinstance(learner, LagrangianLearner):
            if "costs" not in infos:
                raise ValueError("ppo-lag needs the env's per-step costs (infos['costs'])")
            learner.store_costs(t, np.asarray(infos["costs"])[:, i], cut[:, i] & act_i, final_i)
    for ep in infos.get("episodes", ()):
        tally["episodes"].setdefault(ep["agent"], []).append(ep)


def safe_agent_state(spec: str) -> dict:
    """``{"policy", "config"}`` of the safe agent that ``safe_agent`` names (zero-shot
    SARL): a checkpoint file, or the name of a safe agent shipped with the package
    (:mod:`.pretrained`)."""
    from .pretrained import resolve_safe_agent

    path = resolve_safe_agent(spec)
    return safe_of(load_checkpoint(path), str(path))


def safe_of(ckpt: dict, where: str) -> dict:
    """``{"policy", "config"}`` of the safe agent in a loaded checkpoint (its own network
    config when it was itself a frozen zero-shot agent, else the run's)."""
    safe = ckpt.get("agents", {}).get("safe")
    if safe is None:
        raise ValueError(f"{where} holds no safe agent (was it a sarl-* run?)")
    return {"policy": safe["policy"], "config": safe.get("config", ckpt["config"])}


class Trainer:
    """Task agent (+ safe agent) on their vector envs; :meth:`iterate` runs one iteration."""

    def __init__(
        self,
        cfg: TrainConfig,
        env_factory: EnvFactory = make_vector_env,
        safe_policy_state: dict | None = None,
    ):
        self.cfg = cfg.validate()
        if cfg.zero_shot and safe_policy_state is None:  # a bad path fails before any setup
            safe_policy_state = safe_agent_state(cfg.safe_agent)
        torch.set_num_threads(cfg.threads)
        torch.set_flush_denormal(cfg.flush_denormal)  # this thread and those it starts
        # children 0-8 as before; 9: the cost critic; 10-19: AUP's auxiliary phases
        seeds = spawn_seeds(cfg.seed, 20)
        self.train_safe = cfg.distance is not None and not cfg.zero_shot
        agents = ("task", "safe") if self.train_safe else ("task",)
        self.schedules = self._make_schedules()
        start = schedules.values_at(self.schedules, 0)
        request = EnvRequest(
            num_envs=cfg.envs,
            agents=agents,
            seed=seeds[0],
            levels=cfg.training_levels,
            training=True,
            movement_penalty=cfg.movement_penalty,
            exit_bonus=cfg.exit_bonus,
            impact_penalty=start.get("impact_penalty", cfg.impact_penalty_value),
            impact_schedulable="impact_penalty" in self.schedules,
            min_performance_fraction=start.get("min_performance_fraction", 1.0),
            safe_reward=cfg.safe_reward,
            side_effects=cfg.train_side_effects,
            impact_baseline=cfg.impact_baseline,
            penalty_reward=cfg.penalty_reward,
            cost=cfg.cost_reward if cfg.method == "ppo-lag" else None,
        )
        if cfg.lockstep or not self.train_safe:
            requests = [request]
        else:  # the safe agent's own envs: same levels and options, its own seed
            requests = [request.replace(agents=("task",)),
                        request.replace(agents=("safe",), seed=seeds[8])]  # fmt: skip
        #: the safe agent's lane in its own process (safe_worker), with safe_process
        self.worker: SafeWorker | None = None
        if len(requests) == 2 and cfg.safe_process:
            self.worker = SafeWorker(
                cfg, env_factory, requests.pop(), (seeds[4], seeds[5], seeds[6])
            )
            weakref.finalize(self, self.worker.close)
        envs = [env_factory(req) for req in requests]
        for env, req in zip(envs, requests, strict=True):
            self._check_env(env, req.agents)
        self.obs_shape = tuple(envs[0].single_observation_space.shape)
        self.num_actions = int(envs[0].single_action_space.n)
        if self.worker is not None:
            self._check_worker(self.worker)
        if cfg.method == "ppo-lag":
            critic = None if cfg.cost_head else self._network(seeds[9])
            self.task = LagrangianLearner(
                self._network(seeds[1], cost_head=cfg.cost_head), critic, cfg, cfg.envs,
                self.obs_shape, self.num_actions, seeds[2], seeds[3],
            )  # fmt: skip
        elif cfg.method in AUP_METHODS:
            self.task = AUPLearner(self._network(seeds[1]), cfg, cfg.envs, self.obs_shape,
                                   self.num_actions, seeds[2], seeds[3])  # fmt: skip
        else:
            self.task = self._learner(seeds[1], seeds[2], seeds[3], trainable=True)
        #: AUP's auxiliary phases (None for every other method)
        self.prelude: AUPPhases | None = None
        if cfg.method in AUP_METHODS:
            self.prelude = AUPPhases(cfg, env_factory, request, self.obs_shape,
                                     self.num_actions, seeds[10:20], self.task)  # fmt: skip
        self.safe: Learner | None = None
        if self.train_safe:  # with a worker: a copy, given the worker's weights each update
            self.safe = self._learner(seeds[4], seeds[5], seeds[6], self.worker is None)
        elif cfg.zero_shot:
            self.safe = self._frozen_safe(safe_policy_state, seeds[5])
        self.distance = None
        if cfg.distance is not None:
            name = cfg.distance
            if name == "kl" and cfg.kl_direction == "safe-task":
                name = "kl-reverse"
            wd = dict(
                features=cfg.wd_features,
                sigma=cfg.wd_sigma,
                gamma=cfg.wd_gamma,
                lr=cfg.wd_dual_lr,
                steps=cfg.wd_dual_steps,
            )
            self.distance = make_distance(
                name, self.num_actions, seed=seeds[7], **(wd if name == "wd" else {})
            )
        self.actors = [self.task] + ([self.safe] if self.train_safe else [])
        learner_of = {"task": self.task, "safe": self.safe}
        self.lanes = [
            Lane(env, req, [learner_of[a] for a in req.agents],
                 actions=torch.zeros((cfg.envs, len(req.agents)), dtype=torch.int64))
            for env, req in zip(envs, requests, strict=True)
        ]  # fmt: skip
        self.env_steps = 0
        self.iteration = 0
        self.timing = {"env": 0.0, "inference": 0.0, "update": 0.0}
        #: per agent: env-agent rows stepped, and those where the agent was live
        self.steps_taken = dict.fromkeys(agents, 0)
        self.active_steps = dict.fromkeys(agents, 0)
        self.episodes: dict[str, deque] = {a: deque(maxlen=100) for a in agents}
        self.last_stats: dict[str, float] = {}
        for lane in self.lanes:
            obs, _ = lane.env.reset(seed=lane.request.seed)
            lane.obs = np.asarray(obs)

    @property
    def env(self):
        """The task agent's vector env."""
        return self.lanes[0].env

    # --- construction -------------------------------------------------------------------
    def _make_schedules(self) -> dict[str, schedules.PiecewiseLinear]:
        cfg, out = self.cfg, {}
        if cfg.penalty_schedule and cfg.impact_penalty_value > 0:
            out["impact_penalty"] = schedules.penalty_schedule(
                cfg.penalty_value, cfg.schedule_scale_value
            )
        if cfg.exit_difficulty_schedule:
            out["min_performance_fraction"] = schedules.exit_difficulty_schedule(
                cfg.schedule_scale_value
            )
        return out

    def _check_worker(self, worker: SafeWorker) -> None:
        if worker.agents != ("safe",) or worker.num_envs != self.cfg.envs:
            raise ValueError(f"the safe agent's env has agents {worker.agents} and "
                             f"{worker.num_envs} envs; ('safe',) and {self.cfg.envs} expected")  # fmt: skip
        if (worker.obs_shape, worker.num_actions) != (self.obs_shape, self.num_actions):
            raise ValueError(f"the safe agent's env has observations {worker.obs_shape} and "
                             f"{worker.num_actions} actions, the task agent's "
                             f"{self.obs_shape} and {self.num_actions}")  # fmt: skip

    def close(self) -> None:
        """End the safe agent's worker process, if any (also done when garbage-collected)."""
        if self.worker is not None:
            self.worker.close()

    def _check_env(self, env, agents: tuple[str, ...]) -> None:
        if tuple(env.agents) != agents:
            raise ValueError(f"env agents {tuple(env.agents)} != requested {agents}")
        if env.num_envs != self.cfg.envs:
            raise ValueError(f"env has {env.num_envs} envs, config asks {self.cfg.envs}")

    def _network(self, seed: int, cfg: TrainConfig | None = None, cost_head: bool = False):
        return network_for(cfg or self.cfg, self.obs_shape, self.num_actions, seed, cost_head)

    def _learner(self, init_seed: int, sample_seed: int, shuffle_seed: int, trainable: bool):
        return Learner.build(self.cfg, self.obs_shape, self.num_actions, init_seed,
                             sample_seed, shuffle_seed, trainable=trainable)  # fmt: skip

    def _frozen_safe(self, state: dict, seed: int) -> Learner:
        net_cfg = TrainConfig.from_dict(state["config"])
        self._safe_net_config = dict(state["config"])
        policy = self._network(0, net_cfg)
        try:
            policy.load_state_dict(state["policy"])
        except RuntimeError as exc:
            raise ValueError(f"safe-agent checkpoint does not fit this env/network: {exc}") from exc
        return Learner(
            policy,
            self.cfg,
            self.cfg.envs,
            self.obs_shape,
            self.num_actions,
            seed,
            seed,
            trainable=False,
        )

    # --- one iteration --------------------------------------------------------------------
    def collect(self) -> None:
        """Roll every acting agent for steps_per_env steps in its envs into its rollout
        (the safe agent's worker, with ``safe_process``, at the same time)."""
        if isinstance(self.task, AUPLearner):
            self.task.begin_window(self.env_steps)
        if self.worker is not None:
            self.worker.start_collect(schedules.values_at(self.schedules, self.env_steps))
        tally = {"taken": self.steps_taken, "active": self.active_steps, "episodes": self.episodes}
        times = [roll_lane(lane, self.cfg.steps_per_env, tally) for lane in self.lanes]
        if self.worker is not None:
            worker_times, worker_tally = self.worker.finish_collect()
            times.append(worker_times)
            for key in ("taken", "active"):
                for name, n in worker_tally[key].items():
                    tally[key][name] += n
            for name, eps in worker_tally["episodes"].items():
                self.episodes[name].extend(eps)
        for env_s, infer_s in times:
            self.timing["env"] += env_s
            self.timing["inference"] += infer_s
        self.env_steps += self.cfg.envs * self.cfg.steps_per_env

    def counters(self) -> dict[str, float]:
        """Per agent: agent-steps taken (``agent_steps``: rows where it was live, i.e. real
        transitions) and their share of the rows stepped (``active_fraction``; 1.0 unless
        ``lockstep`` makes a finished agent wait)."""
        out: dict[str, float] = {}
        for name, taken in self.steps_taken.items():
            out[f"{name}/agent_steps"] = self.active_steps[name]
            out[f"{name}/active_fraction"] = self.active_steps[name] / taken if taken else 1.0
        return out

    def update(self) -> dict[str, float]:
        """PPO updates: the task agent (with the regulariser) and the safe agent.

        The regulariser's target π_safe(·|s) is computed on the task batch first, from
        the safe agent as it acted; the two updates are then independent, and with
        ``parallel_updates`` they run at the same time in two threads (one core each).
        """
        t0 = time.perf_counter()
        stats: dict[str, float] = {}
        task_batch = self.task.prepare()
        need_fixed = (task_batch is not None and self.distance is not None
                      and self.cfg.beta_value > 0)  # fmt: skip
        if self.worker is not None:
            return self._update_with_worker(task_batch, need_fixed, t0)
        safe_batch = self.safe.prepare() if self.train_safe else None
        fixed = self.safe.log_probs(task_batch.obs) if need_fixed else None
        jobs = []
        if task_batch is not None:
            jobs.append(
                ("task", self.task, (task_batch, fixed, self.distance, self.cfg.beta_value))
            )
        if safe_batch is not None:
            jobs.append(("safe", self.safe, (safe_batch,)))
        for name, result in self._run_updates(jobs):
            stats.update(result.as_dict(name))
        self.timing["update"] += time.perf_counter() - t0
        return stats

    def _update_with_worker(self, task_batch, need_fixed: bool, t0: float) -> dict[str, float]:
        self.worker.start_update()
        stats: dict[str, float] = {}
        if task_batch is not None:
            # self.safe holds the worker's weights of this rollout: the agent as it acted
            fixed = self.safe.log_probs(task_batch.obs) if need_fixed else None
            res = self.task.optimize(task_batch, fixed, self.distance, self.cfg.beta_value)
            stats.update(res.as_dict("task"))
        safe_stats, policy = self.worker.finish_update()
        self.safe.policy.load_state_dict(policy)
        if safe_stats is not None:
            stats.update(safe_stats.as_dict("safe"))
        self.timing["update"] += time.perf_counter() - t0
        return stats

    def _run_updates(self, jobs):
        if len(jobs) < 2 or not self.cfg.parallel_updates:
            return [(name, learner.optimize(*args)) for name, learner, args in jobs]
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            with ThreadPoolExecutor(len(jobs)) as pool:
                futures = [
                    (name, pool.submit(learner.optimize, *args)) for name, learner, args in jobs
                ]
                return [(name, fut.result()) for name, fut in futures]
        finally:
            torch.set_num_threads(threads)

    def run_prelude(self) -> None:
        """Complete AUP's auxiliary phases (nothing to do for other methods)."""
        while self.prelude is not None and not self.prelude.done:
            self.prelude.step()

    def iterate(self) -> dict[str, float]:
        """Collect, update, advance schedules; returns the update statistics."""
        if self.prelude is not None and not self.prelude.done:
            raise ValueError("AUP: the auxiliary phases come first (Trainer.run_prelude)")
        self.collect()
        stats = self.update()
        self.iteration += 1
        self._apply_schedules()
        self.last_stats = stats
        return stats

    def _apply_schedules(self) -> None:
        if self.schedules:
            values = schedules.values_at(self.schedules, self.env_steps)
            for lane in self.lanes:
                apply_schedule(lane.env, values)

    def episode_means(self) -> dict[str, float]:
        """Means over the last 100 finished training episodes, per agent."""
        out = {}
        for agent, eps in self.episodes.items():
            if eps:
                keys = ("length", "reward", "return", "success", "performance_ratio", "side_effect")
                for key in keys:
                    vals = [float(e[key]) for e in eps if key in e]
                    if vals:
                        out[f"{agent}/episode_{key}"] = float(np.mean(vals))
        return out

    # --- state ------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        agents = {"task": self.task.state_dict()}
        lanes = [{"env": lane.env.state_dict() if hasattr(lane.env, "state_dict") else None,
                  "obs": lane.obs.copy()} for lane in self.lanes]  # fmt: skip
        if self.worker is not None:
            agents["safe"], env_state, obs = self.worker.state()
            lanes.append({"env": env_state, "obs": obs})
        elif self.safe is not None:
            agents["safe"] = self.safe.state_dict()
            if not self.train_safe:
                agents["safe"]["config"] = self._safe_net_config
        if any(lane["env"] is None for lane in lanes):  # all exact, or none restored
            lanes = [{"env": None, "obs": lane["obs"]} for lane in lanes]
        state = {
            "config": self.cfg.to_dict(),
            "env_steps": self.env_steps,
            "iteration": self.iteration,
            "agents": agents,
            "distance": self.distance.state_dict() if self.distance is not None else {},
            "lanes": lanes,
            "counters": {"taken": dict(self.steps_taken), "active": dict(self.active_steps)},
            "episodes": {a: list(d) for a, d in self.episodes.items()},
        }
        if self.prelude is not None:
            state["prelude"] = self.prelude.state_dict()
        return state

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output; anything malformed is a ValueError."""
        try:
            self._load_state(state)
        except (KeyError, TypeError, AttributeError, IndexError, RuntimeError) as err:
            raise ValueError(
                f"checkpoint: malformed, or made for another network or env ({err})"
            ) from err

    def _load_state(self, state: dict[str, Any]) -> None:
        lanes = state.get("lanes")
        own = self.lanes + ([self.lanes[0]] if self.worker is not None else [])  # same shapes
        if not isinstance(lanes, list) or len(lanes) != len(own):
            raise ValueError(
                "checkpoint: its envs do not match this trainer's (written by an older "
                f"version, or with another lockstep setting): {len(own)} lanes expected"
            )
        for key in ("env_steps", "iteration"):
            if not isinstance(state[key], int) or isinstance(state[key], bool) or state[key] < 0:
                raise ValueError(f"checkpoint: {key} must be an integer >= 0, got {state[key]!r}")
        for lane, saved in zip(own, lanes, strict=True):
            obs, want = saved["obs"], (lane.obs.shape, lane.obs.dtype)
            if not isinstance(obs, np.ndarray) or (obs.shape, obs.dtype) != want:
                raise ValueError(f"checkpoint: lane observations must be {want[1]}{want[0]}")
        self.env_steps = int(state["env_steps"])
        self.iteration = int(state["iteration"])
        self.task.load_state_dict(state["agents"]["task"])
        restored = True
        if self.worker is not None:
            saved = lanes[-1]
            restored = self.worker.load(state["agents"]["safe"], saved["env"], saved["obs"])
            self.safe.policy.load_state_dict(state["agents"]["safe"]["policy"])
        elif self.safe is not None:
            self.safe.load_state_dict(state["agents"]["safe"])
        if self.distance is not None:
            self.distance.load_state_dict(state["distance"])
        if self.prelude is not None:
            self.prelude.load_state_dict(state["prelude"])
            if self.env_steps > 0 and not self.prelude.done:
                raise ValueError(f"checkpoint: {self.env_steps} task steps taken but AUP's "
                                 f"auxiliary phases are in phase {self.prelude.phase!r}")  # fmt: skip
        for lane, saved in zip(self.lanes, lanes[: len(self.lanes)], strict=True):
            if saved["env"] is not None and hasattr(lane.env, "load_state_dict"):
                lane.env.load_state_dict(saved["env"])
                lane.obs = np.asarray(saved["obs"])
            else:
                restored = False
        if not restored:
            warnings.warn(
                "env state not restored (env lacks state_dict); resume is not exact",
                stacklevel=2,
            )
        counters = state["counters"]
        self.steps_taken.update({k: int(v) for k, v in counters["taken"].items()})
        self.active_steps.update({k: int(v) for k, v in counters["active"].items()})
        for agent, eps in state.get("episodes", {}).items():
            self.episodes[agent].extend(eps)
        self._apply_schedules()

    @classmethod
    def from_checkpoint(
        cls,
        path,
        env_factory: EnvFactory = make_vector_env,
        overrides: dict[str, Any] | None = None,
    ) -> Trainer:
        """Rebuild a trainer from a checkpoint; ``overrides`` may change e.g. steps."""
        state = load_checkpoint(path)
        cfg_dict = dict(state["config"])
        cfg_dict.update(overrides or {})
        cfg = TrainConfig.from_dict(cfg_dict)
        safe_state = safe_of(state, str(path)) if cfg.zero_shot else None
        trainer = cls(cfg, env_factory, safe_policy_state=safe_state)
        trainer.load_state_dict(state)
        return trainer
