"""bf16's gradient error on a trained agent's own batches: noise, or bias?

    python benchmarks/precision_bias.py RUN/checkpoint-500000.pt      # any run's checkpoint
    python benchmarks/precision_bias.py RUN/checkpoint-500000.pt --iterations 12

The run is rebuilt from its checkpoint in fp32 and plays ``--iterations`` training
iterations (rollouts of the task agent, with no update, so the weights stay fixed). On
every minibatch of 64 of each iteration's batch, the task agent's PPO loss gradient is
taken in fp32 and in bf16 at the same weights. Per parameter tensor it prints:

- ``step_err``: ‖g_bf16 − g_fp32‖ / ‖g_fp32‖ per minibatch, averaged (bf16's error on
  one step);
- ``mean_err``: the same for the gradients averaged over the K minibatches, and
  ``noise_only``, what ``mean_err`` would be if the per-step errors were independent
  noise (sqrt(Σ‖d_i‖²) / K / ‖ḡ_fp32‖): a ``mean_err`` well above it is a bias that
  does not average away;
- ``bias_cos``: the cosine between the mean error and the mean gradient (a bias along
  the gradient rescales the step; one across it turns it);
- ``mb_noise``: ‖g_fp32,i − ḡ_fp32‖ / ‖ḡ_fp32‖ averaged: the minibatch sampling noise
  that every PPO step carries anyway, the scale to hold bf16's error against.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from machine import load  # noqa: E402

from sarl_marl.trainers.precision import Compute  # noqa: E402
from sarl_marl.trainers.sarl import Trainer  # noqa: E402

MINIBATCH = 64


def gradients(checkpoint: str, iterations: int, seed: int) -> tuple[list[str], list, list]:
    """Names and, per minibatch, the fp32 and bf16 gradients of the task agent's loss."""
    trainer = Trainer.from_checkpoint(checkpoint, overrides={"precision": "fp32"})
    learner = trainer.task
    names, params = zip(*learner.policy.named_parameters(), strict=True)
    fp32, bf16 = Compute.create("fp32"), Compute.create("bf16")
    g32, g16 = [], []
    gen = torch.Generator().manual_seed(seed)
    try:
        for _ in range(iterations):
            trainer.collect()  # rollouts in fp32, as the fp32 run played them
            batch = learner.prepare()
            if batch is None:
                continue
            perm = torch.randperm(len(batch), generator=gen)
            for k in range(0, len(batch) - MINIBATCH + 1, MINIBATCH):
                mb = perm[k : k + MINIBATCH]
                for compute, out in ((fp32, g32), (bf16, g16)):
                    learner.compute = compute
                    loss, _ = learner.loss(batch, mb)
                    out.append([g.detach().flatten() for g in torch.autograd.grad(loss, params)])
                learner.compute = fp32
    finally:
        trainer.close()
    if not g32:
        raise SystemExit("no minibatch: the iterations played no active transition")
    return list(names), g32, g16


def report(names, g32, g16) -> None:
    k = len(g32)
    print(f"{k} minibatches of {MINIBATCH}; load {load()}")
    head = ("tensor", "step_err", "mean_err", "noise_only", "bias_cos", "mb_noise")
    print(f"{head[0]:22s}" + "".join(f"{h:>11s}" for h in head[1:]))
    for j, name in enumerate(names):
        a = torch.stack([g[j] for g in g32])
        d = torch.stack([g[j] for g in g16]) - a
        mean = a.mean(0)
        scale = mean.norm()
        row = (
            float((d.norm(dim=1) / a.norm(dim=1)).mean()),
            float(d.mean(0).norm() / scale),
            float(d.norm(dim=1).pow(2).sum().sqrt() / k / scale),
            float(F.cosine_similarity(d.mean(0), mean, dim=0)),
            float(((a - mean).norm(dim=1) / scale).mean()),
        )
        print(f"{name:22s}" + "".join(f"{v:11.4f}" for v in row))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("checkpoint", help="a training run's checkpoint (any method)")
    p.add_argument("--iterations", type=int, default=6, help="rollouts to take batches from")
    p.add_argument("--seed", type=int, default=0, help="minibatch shuffling")
    p.add_argument("--threads", type=int, default=1)
    args = p.parse_args(argv)
    if args.iterations < 1:
        p.error("--iterations must be >= 1")
    torch.set_num_threads(args.threads)
    report(*gradients(args.checkpoint, args.iterations, args.seed))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
