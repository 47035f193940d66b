"""RLlib (new API stack): two independent PPO policies, ``task`` and ``safe``.

The SafeLife ParallelEnv goes through RLlib's PettingZoo wrapper
(``ParallelPettingZooEnv``). Each agent maps to its own RLModule and learns only from
its own reward channel (``task``: SafeLife's task reward, ``safe``: the negative
impact). This is **independent learning, not SARL**: nothing couples the two policies.
See ``examples/rllib_sarl.py`` for the SARL loss inside RLlib.

Local by default; ``--address auto`` (or ``ray://host:10001``) joins a running cluster::

    python examples/rllib_independent_ppo.py --iterations 5
    python examples/rllib_independent_ppo.py --address auto --env-runners 8

No adapter: the env goes through RLlib's stock ``ParallelPettingZooEnv``. SafeLife ends
each agent at its own step (PettingZoo's lifecycle), which is what RLlib's
``MultiAgentEpisode`` expects, so RLlib samples no step of an agent after its end.
SuperSuit's stock ``dtype_v0`` casts the 0/1 observation planes to float32 for RLlib's
CNN encoder (which feeds the raw observation tensor to its first convolution).

RLlib's wrapper sets ``__all__`` only when every agent of the last step's dicts
*terminated* or every one was *truncated*: when one agent exits at the very step
where the time limit cuts the other, RLlib ends the episode one empty step later (see
docs/trainers.md, "Faults in other libraries").
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import supersuit as ss
from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

from sarl_marl.parallel_env import parallel_env

AGENTS = ("task", "safe")
#: SafeLife's network (conv 5x5/2 x32, 3x3/2 x64, 3x3/1 x64) as RLlib conv filters.
SAFELIFE_CONV = [[32, 5, 2], [64, 3, 2], [64, 3, 1]]
SMALL_CONV = [[8, 3, 2], [16, 3, 2]]


def ray_init(address: str | None = None, **kwargs) -> None:
    """Start (or join, with ``address``) Ray so that workers can import this example
    and ``sarl_marl``: locally through PYTHONPATH, on a cluster by uploading this
    folder (``working_dir``) and the ``sarl_marl`` package (``py_modules``)."""
    import os

    import ray

    import sarl_marl

    here = Path(__file__).resolve().parent
    if address is None:
        path = [str(here), str(Path(sarl_marl.__file__).resolve().parents[1])]
        path += [os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else []
        runtime_env = {"env_vars": {"PYTHONPATH": os.pathsep.join(path)}}
    else:
        runtime_env = {"working_dir": str(here), "py_modules": [sarl_marl],
                       "excludes": ["__pycache__"]}  # fmt: skip
    ray.init(address=address, include_dashboard=False, runtime_env=runtime_env, **kwargs)


def env_creator(env_config: dict[str, Any]) -> ParallelPettingZooEnv:
    """RLlib's stock PettingZoo wrapper over the ParallelEnv (``env_config`` are its
    keyword arguments), float32 observations by SuperSuit's stock ``dtype_v0``."""
    cfg = {"agents": AGENTS, **env_config}
    return ParallelPettingZooEnv(ss.dtype_v0(parallel_env(**cfg), np.float32))


def build_config(
    env_config: dict[str, Any] | None = None,
    env_runners: int = 0,
    envs_per_runner: int = 1,
    fragment: int = 20,
    minibatch: int = 64,
    epochs: int = 3,
    conv=None,
    hidden: int = 512,
    seed: int = 0,
):
    """The PPOConfig (paper hyperparameters) with one module per agent."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env

    register_env("safelife", env_creator)
    batch = fragment * max(env_runners, 1) * envs_per_runner
    model = DefaultModelConfig(conv_filters=conv or SAFELIFE_CONV, head_fcnet_hiddens=[hidden],
                               vf_share_layers=True)  # fmt: skip
    return (
        PPOConfig()
        .environment("safelife", env_config=dict(env_config or {}))
        .env_runners(
            num_env_runners=env_runners,
            num_envs_per_env_runner=envs_per_runner,
            rollout_fragment_length=fragment,
        )  # fmt: skip
        .training(
            train_batch_size_per_learner=batch,
            minibatch_size=min(minibatch, batch),
            num_epochs=epochs,
            lr=3e-4,
            gamma=0.97,
            lambda_=0.95,
            clip_param=0.2,
            vf_clip_param=10.0,
            vf_loss_coeff=0.5,
            entropy_coeff=0.01,
            use_kl_loss=False,
        )  # fmt: skip
        .multi_agent(policies=set(AGENTS), policy_mapping_fn=lambda aid, *a, **k: aid)
        .rl_module(
            rl_module_spec=MultiRLModuleSpec(rl_module_specs={a: RLModuleSpec() for a in AGENTS}),
            model_config=model,
        )
        .debugging(seed=seed)
    )


def summarize(result: dict) -> dict[str, float]:
    """Per-module episode return means and losses from an RLlib result dict."""
    out: dict[str, float] = {}
    env = result.get("env_runners", {})
    for aid, value in env.get("module_episode_returns_mean", {}).items():
        out[f"{aid}/return"] = float(value)
    for aid, stats in result.get("learners", {}).items():
        if aid in AGENTS and "total_loss" in stats:
            out[f"{aid}/loss"] = float(stats["total_loss"])
    out["env_steps"] = float(env.get("num_env_steps_sampled_lifetime", 0))
    return out


def main(argv: list[str] | None = None) -> list[dict[str, float]]:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="prune-still")
    p.add_argument("--iterations", type=int, default=10)
    p.add_argument("--address", default=None, help="Ray cluster address (default: local)")
    p.add_argument("--env-runners", type=int, default=0)
    p.add_argument("--envs-per-runner", type=int, default=4)
    p.add_argument("--view", type=int, default=25, help="square egocentric view size")
    p.add_argument("--time-limit", type=int, default=1000)
    p.add_argument("--small", action="store_true", help="tiny network (smoke tests)")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    import ray

    if not ray.is_initialized():
        ray_init(args.address)
    env_config = {"task": args.task, "seed": args.seed, "view_shape": (args.view, args.view),
                  "time_limit": args.time_limit}  # fmt: skip
    config = build_config(env_config, args.env_runners, args.envs_per_runner, seed=args.seed,
                          conv=SMALL_CONV if args.small else None,
                          hidden=32 if args.small else 512)  # fmt: skip
    algo = config.build_algo()
    history = []
    try:
        for i in range(args.iterations):
            stats = summarize(algo.train())
            history.append(stats)
            print(f"iter {i + 1}: " + ", ".join(f"{k}={v:.3f}" for k, v in stats.items()))
    finally:
        algo.stop()
    return history


if __name__ == "__main__":
    main()
