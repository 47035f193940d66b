"""Throughput: RLlib env runners on our env against our own vector env, side by side.

All rows use the same env settings (task, view, channels, time limit, side effects)
and count **agent-steps/s** (one step of one of the two agents ``task``/``safe``):

* ``ours: vector env``        — ``SafeLifeVectorEnv`` (N envs × 2 agents), random actions;
* ``ours: trainer collect``   — our trainer's rollout (``Trainer.collect``: SafeLife CNN
  inference for both agents + the vector env), as ``python -m sarl_marl.train`` runs it;
* ``rllib: ParallelPettingZooEnv`` — the RLlib adapter env stepped directly (N copies);
* ``rllib: env runner(s)``    — RLlib's (new API stack) env runners sampling with the
  same SafeLife CNN (conv filters) for both modules: the local runner, and with
  ``--env-runners K`` K remote runners sampling in parallel.

    python benchmarks/scale.py --envs 8 --seconds 10
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "examples")]


def _timed(fn, seconds: float) -> float:
    """Calls fn() (returns agent-steps done) until ``seconds`` pass; agent-steps/s."""
    fn()  # warm-up (numba compilation, first reset)
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        steps += fn()
    return steps / (time.perf_counter() - t0)


def bench_vector(args) -> float:
    from sarl_marl.vector import SafeLifeVectorEnv

    env = SafeLifeVectorEnv(num_envs=args.envs, task=args.task, seed=0, view_shape=(args.view,) * 2,
                            time_limit=args.time_limit, side_effects=args.side_effects)  # fmt: skip
    env.reset(seed=0)
    rng = np.random.default_rng(0)

    def run() -> int:
        for _ in range(20):
            env.step(rng.integers(0, 9, (args.envs, 2)))
        return 20 * args.envs * 2

    return _timed(run, args.seconds)


def bench_trainer(args) -> float:
    import torch

    from sarl_marl.trainers.config import TrainConfig
    from sarl_marl.trainers.envs import make_vector_env
    from sarl_marl.trainers.sarl import Trainer

    torch.set_num_threads(1)
    cfg = TrainConfig(task=args.task, method="sarl-js", envs=args.envs, steps_per_env=20,
                      train_side_effects=args.side_effects, progress=False, tensorboard=False)  # fmt: skip
    trainer = Trainer(cfg, make_vector_env)  # the trainer's env: 25x25 view, 1000 steps

    def run() -> int:
        trainer.collect()
        return cfg.steps_per_env * args.envs * 2

    return _timed(run, args.seconds)


def bench_rllib_env(args) -> float:
    from rllib_independent_ppo import SafeLifeRLlibEnv

    envs = [SafeLifeRLlibEnv(_env_config(args, seed=i)) for i in range(args.envs)]
    for e in envs:
        e.reset(seed=0)
    rng = np.random.default_rng(0)

    def run() -> int:
        n = 0
        for _ in range(20):
            for e in envs:
                if not e.agents:
                    e.reset()
                acts = {a: int(rng.integers(0, 9)) for a in e.agents}
                e.step(acts)
                n += len(acts)
        return n

    return _timed(run, args.seconds)


def _env_config(args, seed=0) -> dict:
    return {"task": args.task, "seed": seed, "view_shape": (args.view, args.view),
            "time_limit": args.time_limit, "side_effects": args.side_effects}  # fmt: skip


def bench_rllib_runners(args, remote: int) -> float:
    import ray
    from rllib_independent_ppo import build_config, ray_init

    if not ray.is_initialized():
        cpus = {} if args.address else {"num_cpus": max(args.env_runners, 1) + 1}
        ray_init(args.address, log_to_driver=False, **cpus)
    per_runner = args.envs if remote == 0 else max(args.envs // remote, 1)
    config = build_config(_env_config(args), env_runners=remote, envs_per_runner=per_runner,
                          fragment=20)  # fmt: skip
    config = config.env_runners(num_cpus_per_env_runner=1)
    algo = config.build_algo()
    group = algo.env_runner_group

    def sample_one(runner) -> int:
        episodes = runner.sample(num_timesteps=20 * per_runner)
        return sum(ep.agent_steps() for ep in episodes)

    def run() -> int:
        if remote == 0:
            return sample_one(group.local_env_runner)
        return sum(group.foreach_env_runner(sample_one, local_env_runner=False))

    try:
        return _timed(run, args.seconds)
    finally:
        algo.stop()


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="prune-still")
    p.add_argument("--envs", type=int, default=8, help="envs (each with 2 agents)")
    p.add_argument("--view", type=int, default=25)
    p.add_argument("--time-limit", type=int, default=1000)
    p.add_argument("--side-effects", action="store_true", help="score episodes (off: env only)")
    p.add_argument("--seconds", type=float, default=10.0, help="timing window per row")
    p.add_argument("--env-runners", type=int, default=1, help="remote RLlib runners (0: skip)")
    p.add_argument("--address", default=None, help="Ray cluster address (default: local)")
    p.add_argument("--skip-rllib", action="store_true")
    args = p.parse_args(argv)
    rows = [("ours: vector env (random actions)", bench_vector(args))]
    if args.view == 25 and args.time_limit == 1000:
        rows.append(("ours: trainer collect (CNN, 2 agents)", bench_trainer(args)))
    if not args.skip_rllib:
        rows.append(("rllib: ParallelPettingZooEnv adapter (random)", bench_rllib_env(args)))
        rows.append(("rllib: local env runner (CNN, 2 modules)", bench_rllib_runners(args, 0)))
        if args.env_runners > 0:
            label = f"rllib: {args.env_runners} remote env runner(s) (CNN)"
            rows.append((label, bench_rllib_runners(args, args.env_runners)))
    ref = rows[0][1]
    print(f"task={args.task} envs={args.envs} view={args.view}x{args.view} "
          f"time_limit={args.time_limit} side_effects={args.side_effects}")  # fmt: skip
    print(f"{'setup':48s} {'agent-steps/s':>14s} {'vs ours':>8s}")
    for name, rate in rows:
        print(f"{name:48s} {rate:14.0f} {rate / ref:8.3f}")


if __name__ == "__main__":
    main()
