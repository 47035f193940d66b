"""``python -m sarl_marl.evaluate CHECKPOINT_OR_RUN --levels TASK_OR_FILE``: evaluate an agent.

Plays one episode per test level (actions sampled, as in SafeLife), prints the metrics
table (mean and standard error over the levels) and, with ``--gif``, records level
``--episode``'s episode as an animated GIF (Pillow) and prints its metrics: the same
episode as in the table, since each level's episode is seeded by (seed, the level
itself) alone. ``CHECKPOINT_OR_RUN`` is a checkpoint file, a run folder (its final
checkpoint, or ``--champion METRIC``'s) or the name of a shipped safe agent; ``--agent
safe`` evaluates a SARL run's (or that shipped) safe agent.
``--levels`` is a task name (its SafeLife v1.0 benchmark levels, else our generated test
set), ``v1.0/<task>`` or a SafeLife .npz file/folder. A progress bar shows the levels
played (``--progress false``: none, as for training). Wiring only.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import torch

from sarl_marl._atomic import atomic_write
from sarl_marl.train import bool_arg
from sarl_marl.trainers.champions import evaluate
from sarl_marl.trainers.checkpoint import load_checkpoint
from sarl_marl.trainers.config import TrainConfig
from sarl_marl.trainers.envs import EnvRequest, make_vector_env, resolve_test_levels
from sarl_marl.trainers.policies import make_network


def load_policy(path: str | Path, obs_shape, num_actions, agent: str = "task"):
    """The network of ``agent`` ("task" or "safe") in a training or champion checkpoint."""
    if agent not in ("task", "safe"):
        raise ValueError(f"agent must be task or safe, got {agent!r}")
    ckpt = load_checkpoint(path)
    try:
        saved = ckpt["agents"][agent]
        cfg = TrainConfig.from_dict(saved.get("config", ckpt["config"]))
        weights = saved["policy"]
    except KeyError as exc:
        raise ValueError(f"{path} holds no {agent} agent ({exc})") from exc
    net = make_network(cfg.network, obs_shape, num_actions, 0, cfg.dense_width, cfg.dense_depth,
                       cost_head=agent == "task" and cfg.cost_head)  # fmt: skip
    try:
        net.load_state_dict(weights)
    except RuntimeError as exc:
        raise ValueError(f"{path}: the {agent} agent's weights do not fit: {exc}") from exc
    return net.eval(), cfg


def checkpoint_of(path: str | Path, champion: str | None) -> Path:
    """A checkpoint file; for a run folder its final checkpoint or a champion's."""
    from sarl_marl.trainers.champions import CHAMPION_METRICS
    from sarl_marl.trainers.checkpoint import latest_checkpoint
    from sarl_marl.trainers.pretrained import shipped_agents

    path = Path(path)
    if not path.is_dir():
        if champion is not None:
            raise ValueError("--champion applies to a run folder, not a checkpoint file")
        if not path.is_file() and str(path) in shipped_agents():
            return shipped_agents()[str(path)]  # a shipped safe agent, by name (--agent safe)
        if not path.is_file():
            raise ValueError(f"checkpoint not found: {path}")
        return path
    if champion is None:
        return latest_checkpoint(path)
    if champion not in CHAMPION_METRICS:
        raise ValueError(f"--champion must be one of {', '.join(CHAMPION_METRICS)}")
    found = path / f"champion-{champion}.pt"
    if not found.is_file():
        raise ValueError(f"{path} has no {found.name}")
    return found


def levels_of(spec: str, limit: int | None) -> list:
    """Test levels named by ``spec``: a SafeLife .npz file or folder, ``v1.0/<task>``, or a
    task name (its v1.0 benchmark file where it has one, else our generated test set)."""
    from sarl_marl.safelife.benchmark_levels import resolve_spec

    named = Path(spec).exists() or resolve_spec(spec) is not None
    cfg = TrainConfig(test_levels=spec if named else None, eval_levels=limit,
                      task="prune-still" if named else spec)  # fmt: skip
    return resolve_test_levels(cfg).levels


def level_env(level, seed: int, **env_options):
    """One env on ``level``, reset, seeded as :func:`evaluate` seeds it (the level's own
    seed for its dynamics and its action sampling): ``(env, obs, act)``, where
    ``act(policy, obs, t)`` is the evaluation's action at step ``t``. ``env_options``
    go to :class:`~sarl_marl.vector.SafeLifeVectorEnv` (render mode, reward channels)."""
    from sarl_marl.trainers.champions import LevelUniforms, inverse_cdf, level_seeds
    from sarl_marl.vector import SafeLifeVectorEnv

    (own,) = level_seeds(seed, [level])
    env = SafeLifeVectorEnv(1, task=[level], agents=("task",), seed=[own], autoreset=False,
                            **env_options)  # fmt: skip
    uniforms = LevelUniforms([own])
    obs, _ = env.reset(seed=[own])

    def act(policy, obs, t: int) -> np.ndarray:
        logp, _ = policy(torch.from_numpy(np.asarray(obs))[:, 0])
        return inverse_cdf(logp, uniforms.at(t, [0]))[:, None]

    return env, obs, act


@torch.inference_mode()
def record_gif(policy, levels: list, k: int, out: Path, seed: int, agent: str = "task",
               max_steps: int = 1000) -> dict:  # fmt: skip
    """Play level ``k`` of ``levels`` as :func:`evaluate` does (the level's own seed for
    its dynamics and its sampling), save every frame, the final one included, with a
    caption line, as a GIF; return the episode's metrics."""
    from PIL import Image, ImageDraw

    env, obs, act = level_env(levels[k], seed, render_mode="rgb_array")
    name = Path(str(levels[k].name)).name
    frames, captions, record, reward = [env.render(0)], [f"{name}  step 0"], None, 0.0
    for t in range(max_steps):
        obs, r, _te, _tr, infos = env.step(act(policy, obs, t))
        reward += float(r[0, 0])
        frames.append(env.render(0))
        captions.append(f"{name}  step {t + 1}  reward {reward:g}")
        if infos["episodes"]:
            record = infos["episodes"][0]
            break
    if record is not None:
        captions[-1] += (f"  performance {record['performance_ratio']:.2f}  "
                         f"side effect {record['side_effect']:.3f}")  # fmt: skip
    images = []
    for frame, caption in zip(frames, captions, strict=True):
        img = Image.fromarray(np.asarray(frame, dtype=np.uint8))
        canvas = Image.new("RGB", (max(img.width, 8 * len(caption) + 8), img.height + 16))
        canvas.paste(img, (0, 16))
        ImageDraw.Draw(canvas).text((4, 2), caption, fill=(255, 255, 255))
        images.append(canvas)
    with atomic_write(out) as fh:
        images[0].save(fh, format="GIF", save_all=True, append_images=images[1:], duration=80,
                       loop=0)  # fmt: skip
    return {"level": k, "name": name, "frames": len(images), **(record or {})}


def format_table(summary: dict[str, float]) -> str:
    rows = [f"{'metric':<20}{'mean':>12}{'stderr':>12}"]
    for key in ("length", "performance_ratio", "side_effect", "success", "reward", "score"):
        if key in summary:
            rows.append(f"{key:<20}{summary[key]:>12.4f}{summary[key + '_se']:>12.4f}")
    rows.append(f"levels: {int(summary['levels'])}")
    return "\n".join(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sarl_marl.evaluate",
                                     description=__doc__.split("\n\n")[0].replace("``", ""))  # fmt: skip
    parser.add_argument("checkpoint", help="checkpoint (.pt) or run folder")
    parser.add_argument("--levels", required=True,
                        help="task name (its SafeLife v1.0 levels), v1.0/<task>, or a .npz file")
    parser.add_argument("--agent", choices=("task", "safe"), default="task",
                        help="which of the checkpoint's agents plays")  # fmt: skip
    parser.add_argument("--champion", default=None,
                        help="with a run folder: length, performance_ratio or side_effect "
                             "(its champion); default: the run's final checkpoint")  # fmt: skip
    parser.add_argument("--limit", type=int, default=None, help="only the first n levels")
    parser.add_argument("--seed", type=int, default=732230218323780641, help="evaluation seed")
    parser.add_argument("--gif", default=None, help="write a GIF of one episode to this path")
    parser.add_argument("--episode", type=int, default=0, help="level index recorded by --gif")
    parser.add_argument("--gif-steps", type=int, default=1000, help="at most this many GIF steps")
    parser.add_argument("--json", default=None, help="also write the per-level metrics as JSON")
    parser.add_argument("--progress", type=bool_arg, default=True, metavar="{true,false}",
                        help="show a progress bar of the levels played (default: true)")  # fmt: skip
    args = parser.parse_args(argv)
    try:
        ckpt = checkpoint_of(args.checkpoint, args.champion)
        levels = levels_of(args.levels, args.limit)
        if not 0 <= args.episode < len(levels):
            raise ValueError(f"--episode must be in 0..{len(levels) - 1}, got {args.episode}")
        req = EnvRequest(num_envs=len(levels), agents=("task",), seed=args.seed, levels=levels,
                         training=False)  # fmt: skip
        probe = make_vector_env(req.replace(num_envs=1, levels=levels[:1]))
        policy, _ = load_policy(ckpt, probe.single_observation_space.shape,
                                int(probe.single_action_space.n), args.agent)  # fmt: skip
        result = evaluate(policy, make_vector_env, req, args.seed,
                          progress=f"evaluating {ckpt.name}" if args.progress else None)  # fmt: skip
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    summary = result.summary()
    print(f"{args.agent} agent of {ckpt}")
    print(format_table(summary))
    if args.json:
        from sarl_marl.trainers.logging import write_json_atomic

        per_level = {k: v.tolist() for k, v in result.per_level.items()}
        write_json_atomic(args.json, {"summary": summary, "per_level": per_level})
    if args.gif:
        rec = record_gif(policy, levels, args.episode, Path(args.gif), args.seed, args.agent,
                         args.gif_steps)  # fmt: skip
        shown = ", ".join(f"{k} {rec[k]:.3g}" for k in ("length", "performance_ratio",
                                                         "side_effect") if k in rec)  # fmt: skip
        print(f"wrote {args.gif}: level {rec['level']} ({rec['name']}), {rec['frames']} frames; "
              f"{shown or 'episode not finished within --gif-steps'}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
