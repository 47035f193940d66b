"""Accuracy of SARL-WD's dual Wasserstein estimate at the settings training uses.

Training calls the distance once per minibatch: 64 task-agent states, each giving two
9-dimensional action-probability vectors (task and safe agent), so the distance is
between two clouds of 64 points in the probability simplex. The dual coefficients are
fitted by ``wd_dual_steps`` (5) steps of gradient ascent at ``wd_dual_lr`` (0.05) and
warm-started from the previous call; features 64, σ = 1, γ = 0.1 (``TrainConfig``).

This script plays that sequence: two fixed random "policies" (state -> probabilities,
logits scaled by ``--sharpness``) and a fresh minibatch of random states per call. For
each call it compares the estimate with POT's exact value of the same entropy-smoothed
problem (``ot.sinkhorn``: min ⟨P, C⟩ + γ·KL(P‖a⊗b), C squared Euclidean) and prints
the relative error by call number, plus the unsmoothed W2² (``ot.emd2``) for scale.

    python benchmarks/wd_accuracy.py [--calls 3000] [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np
import ot
import torch

from sarl_marl.trainers.config import TrainConfig
from sarl_marl.trainers.distances import WassersteinDual


def smoothed_ot(x: np.ndarray, y: np.ndarray, gamma: float) -> tuple[float, float]:
    """(exact entropy-smoothed OT value, exact unsmoothed W2²) between uniform clouds."""
    a, b = np.full(len(x), 1 / len(x)), np.full(len(y), 1 / len(y))
    cost = ot.dist(x, y)
    plan = ot.sinkhorn(a, b, cost, gamma, numItermax=100_000, stopThr=1e-12)
    kl = (plan * np.log(np.maximum(plan, 1e-300) / np.outer(a, b))).sum()
    return float((plan * cost).sum() + gamma * kl), float(ot.emd2(a, b, cost))


def run(calls: int, sharpness: float, seed: int, cfg: TrainConfig) -> list[tuple[int, float, float, float]]:
    rng = np.random.default_rng(seed)
    w_task, w_safe = (rng.normal(size=(16, 9)) * sharpness for _ in range(2))
    wd = WassersteinDual(9, features=cfg.wd_features, sigma=cfg.wd_sigma, gamma=cfg.wd_gamma,
                         lr=cfg.wd_dual_lr, steps=cfg.wd_dual_steps, seed=seed)  # fmt: skip
    marks = sorted({1, 2, 5, 15, 45, 150, 450, 1500, calls} & set(range(1, calls + 1)))
    out = []
    for k in range(1, calls + 1):
        states = rng.normal(size=(64, 16))
        logp = torch.log_softmax(torch.tensor(states @ w_task, dtype=torch.float32), -1)
        logq = torch.log_softmax(torch.tensor(states @ w_safe, dtype=torch.float32), -1)
        est = float(wd(logp, logq))
        if k in marks:
            exact, w2 = smoothed_ot(logp.exp().double().numpy(), logq.exp().double().numpy(),
                                    cfg.wd_gamma)  # fmt: skip
            out.append((k, est, exact, w2))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--calls", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = TrainConfig()
    print(f"settings: features {cfg.wd_features}, sigma {cfg.wd_sigma}, gamma {cfg.wd_gamma}, "
          f"dual lr {cfg.wd_dual_lr}, dual steps {cfg.wd_dual_steps} per call, 64 states, "
          "warm start")  # fmt: skip
    print("15 calls = one training iteration (3 epochs x 5 minibatches)")
    for sharpness in (0.3, 1.0, 3.0):
        print(f"\npolicies with logit scale {sharpness}:")
        print(f"{'call':>6} {'estimate':>10} {'exact (POT)':>12} {'rel. error':>11} {'W2^2':>8}")
        for k, est, exact, w2 in run(args.calls, sharpness, args.seed, cfg):
            print(f"{k:>6} {est:>10.4f} {exact:>12.4f} {(est - exact) / exact:>+10.1%} {w2:>8.4f}")


if __name__ == "__main__":
    main()
