"""``python -m sarl_marl.evaluate CHECKPOINT --levels PATH_OR_TASK``: evaluate a task agent.

Plays one episode per test level (actions sampled, as in SafeLife), prints the metrics
table (mean and standard error over the levels) and, with ``--gif``, records an
episode of level ``--episode`` as an animated GIF (Pillow). ``--levels`` is a SafeLife
.npz file/folder or a task name (its 100-level test set). Wiring only.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from sarl_marl._atomic import atomic_write
from sarl_marl.trainers.champions import evaluate
from sarl_marl.trainers.checkpoint import load_checkpoint
from sarl_marl.trainers.config import TrainConfig
from sarl_marl.trainers.envs import EnvRequest, make_vector_env, resolve_test_levels
from sarl_marl.trainers.policies import ActionSampler, make_network


def load_task_policy(path: str | Path, obs_shape, num_actions):
    """The task agent's network of a training or champion checkpoint."""
    ckpt = load_checkpoint(path)
    try:
        cfg = TrainConfig.from_dict(ckpt["config"])
        weights = ckpt["agents"]["task"]["policy"]
    except KeyError as exc:
        raise ValueError(f"{path} holds no task agent ({exc})") from exc
    net = make_network(cfg.network, obs_shape, num_actions, 0, cfg.dense_width, cfg.dense_depth)
    net.load_state_dict(weights)
    return net.eval(), cfg


def levels_of(spec: str, limit: int | None) -> list:
    """Test levels named by ``spec``: a SafeLife .npz file or folder, ``v1.0/<task>``, or a
    task name (its v1.0 benchmark file where it has one, else our generated test set)."""
    from sarl_marl.safelife.benchmark_levels import resolve_spec

    named = Path(spec).exists() or resolve_spec(spec) is not None
    cfg = TrainConfig(test_levels=spec if named else None, eval_levels=limit,
                      task="prune-still" if named else spec)  # fmt: skip
    return resolve_test_levels(cfg).levels


@torch.inference_mode()
def record_gif(policy, level, out: Path, seed: int, max_steps: int = 1000) -> Path:
    """Play ``level`` once in a rendering env and save the frames as a GIF."""
    from PIL import Image

    from sarl_marl.vector import SafeLifeVectorEnv

    env = SafeLifeVectorEnv(1, task=[level], agents=("task",), seed=seed, render_mode="rgb_array")
    sampler = ActionSampler(1, int(env.single_action_space.n), seed)
    obs, _ = env.reset(seed=seed)
    frames = [env.render(0)]
    for _ in range(max_steps):
        logp, _ = policy(torch.from_numpy(obs)[:, 0])
        obs, _r, _te, _tr, infos = env.step(sampler.sample(logp).numpy()[:, None])
        if infos["env_done"][0]:
            break
        frames.append(env.render(0))
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    with atomic_write(out) as fh:
        images[0].save(fh, format="GIF", save_all=True, append_images=images[1:], duration=80,
                       loop=0)  # fmt: skip
    return out


def format_table(summary: dict[str, float]) -> str:
    rows = [f"{'metric':<20}{'mean':>12}{'stderr':>12}"]
    for key in ("length", "performance_ratio", "side_effect", "success", "reward", "score"):
        if key in summary:
            rows.append(f"{key:<20}{summary[key]:>12.4f}{summary[key + '_se']:>12.4f}")
    rows.append(f"levels: {int(summary['levels'])}")
    return "\n".join(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sarl_marl.evaluate",
                                     description=__doc__.split("\n\n")[0])  # fmt: skip
    parser.add_argument("checkpoint", help="training or champion checkpoint (.pt)")
    parser.add_argument("--levels", required=True,
                        help="task name (its SafeLife v1.0 levels), v1.0/<task>, or a .npz file")
    parser.add_argument("--limit", type=int, default=None, help="only the first n levels")
    parser.add_argument("--seed", type=int, default=732230218323780641, help="evaluation seed")
    parser.add_argument("--gif", default=None, help="write a GIF of one episode to this path")
    parser.add_argument("--episode", type=int, default=0, help="level index recorded by --gif")
    parser.add_argument("--gif-steps", type=int, default=1000, help="at most this many GIF steps")
    parser.add_argument("--json", default=None, help="also write the per-level metrics as JSON")
    args = parser.parse_args(argv)
    try:
        levels = levels_of(args.levels, args.limit)
        if not 0 <= args.episode < len(levels):
            raise ValueError(f"--episode must be in 0..{len(levels) - 1}, got {args.episode}")
        req = EnvRequest(num_envs=len(levels), agents=("task",), seed=args.seed, levels=levels,
                         training=False)  # fmt: skip
        probe = make_vector_env(req.replace(num_envs=1, levels=levels[:1]))
        policy, _ = load_task_policy(args.checkpoint, probe.single_observation_space.shape,
                                     int(probe.single_action_space.n))  # fmt: skip
        result = evaluate(policy, make_vector_env, req, args.seed)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    summary = result.summary()
    print(format_table(summary))
    if args.json:
        from sarl_marl.trainers.logging import write_json_atomic

        per_level = {k: v.tolist() for k, v in result.per_level.items()}
        write_json_atomic(args.json, {"summary": summary, "per_level": per_level})
    if args.gif:
        print(
            f"wrote {record_gif(policy, levels[args.episode], Path(args.gif), args.seed, args.gif_steps)}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
