"""Training throughput of plain PPO and SARL co-training on the real vector env.

Reports env steps/s (task-agent env steps) and agent-steps/s (both agents counted for
SARL), with the time split into env, inference and update, at SafeLife's settings
(16 envs, 20 steps per env per update, 3 epochs x 5 minibatches of 64, CNN of §4.5).
The reference SafeLife trainer cannot run here (its venv has no torch); the issue's
measured figure for it, about 500 env-steps/s with 16 envs on this machine kind, is
printed beside ours with the ratio. Targets: PPO >= 2x that; SARL >= 1000
agent-steps/s in total.

    python benchmarks/train.py [--iterations 15] [--threads 1] [--task prune-still]
"""

from __future__ import annotations

import argparse
import time

from sarl_marl.trainers.config import TrainConfig
from sarl_marl.trainers.sarl import Trainer

REFERENCE_ENV_STEPS_PER_S = 500.0  # SafeLife's own PPO trainer, 16 envs (issue 6)


def measure(method: str, iterations: int, threads: int, task: str) -> dict[str, float]:
    cfg = TrainConfig(method=method, task=task, envs=16, threads=threads, tensorboard=False,
                      progress=False, movement_penalty=0.1, exit_bonus=0.5)  # fmt: skip
    tr = Trainer(cfg)
    tr.iterate()  # warm-up (allocations, numba/oneDNN first calls)
    tr.timing = dict.fromkeys(tr.timing, 0.0)
    start_steps, t0 = tr.env_steps, time.perf_counter()
    for _ in range(iterations):
        tr.iterate()
    wall = time.perf_counter() - t0
    steps = tr.env_steps - start_steps
    agents = len(tr.actors)
    return {"env_steps_per_s": steps / wall, "agent_steps_per_s": steps * agents / wall,
            "wall": wall, **{k: v / wall for k, v in tr.timing.items()}}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--iterations", type=int, default=15)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--task", default="prune-still")
    args = parser.parse_args()
    print(f"{'method':<10}{'env-steps/s':>13}{'agent-steps/s':>15}{'vs ref':>8}"
          f"{'env%':>7}{'infer%':>8}{'update%':>9}")  # fmt: skip
    for method in ("ppo", "sarl-js", "sarl-wd"):
        r = measure(method, args.iterations, args.threads, args.task)
        print(f"{method:<10}{r['env_steps_per_s']:>13.0f}{r['agent_steps_per_s']:>15.0f}"
              f"{r['env_steps_per_s'] / REFERENCE_ENV_STEPS_PER_S:>7.2f}x"
              f"{100 * r['env']:>7.0f}{100 * r['inference']:>8.0f}{100 * r['update']:>9.0f}")  # fmt: skip
    print(f"reference SafeLife trainer (issue figure): {REFERENCE_ENV_STEPS_PER_S:.0f} env-steps/s; "
          "targets: ppo >= 2x, sarl >= 1000 agent-steps/s")  # fmt: skip


if __name__ == "__main__":
    main()
