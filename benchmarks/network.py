"""The network alone at SafeLife's PPO settings: plain layers against ours, fp32 and bf16.

    python benchmarks/network.py [--rounds 3] [--threads 1]

One "iteration" is what the trainer asks of one agent's network per update: inference
on 20 batches of 16 observations, then 3 epochs of 5 minibatches of 64 (forward,
backward, fused Adam step), on fixed random sparse 0/1 observations. ``plain`` is
``SafeLifeCNN.forward_reference`` (SafeLife's transposed view, torch's conv2d/oneDNN
for every layer, autocast casting every weight at every call); ``ours`` is
``SafeLifeCNN.forward`` (channels-last read, ``conv_nhwc`` for the 3×3 layers, weight
casts reused by bf16 inference). Variants alternate for ``--rounds`` rounds; the best
time of each is kept, and ratios are printed against plain fp32.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402
from machine import load  # noqa: E402

from sarl_marl.trainers.policies import make_network  # noqa: E402
from sarl_marl.trainers.precision import Compute  # noqa: E402


def iteration_times(forward: str, precision: str, repeats: int) -> tuple[float, float]:
    """Best (inference, update) seconds of one iteration over ``repeats`` iterations."""
    net = make_network("safelife-cnn", (25, 25, 15), 9, seed=0)
    run = net if forward == "ours" else net.forward_reference
    opt = torch.optim.Adam(net.parameters(), lr=3e-4, fused=True)
    gen = torch.Generator().manual_seed(0)
    obs = (torch.rand(320, 25, 25, 15, generator=gen) < 0.03).to(torch.uint8)
    compute = Compute.create(precision)
    best = [float("inf"), float("inf")]
    for i in range(repeats + 2):  # two warm-up iterations
        t0 = time.perf_counter()
        with torch.inference_mode(), compute.autocast():
            for t in range(20):
                run(obs[16 * t : 16 * (t + 1)])
        t1 = time.perf_counter()
        for _ in range(3):
            for mb in torch.randperm(320, generator=gen).split(64):
                with compute.autocast():
                    logp, value = run(obs.index_select(0, mb))
                loss = logp[:, 0].mean() + (value**2).mean()
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
        t2 = time.perf_counter()
        if i >= 2:
            best = [min(best[0], t1 - t0), min(best[1], t2 - t1)]
    return best[0], best[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=4, help="iterations per variant and round")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"{args.threads} thread(s); load average at start {load()}")
    variants = [(f, p) for p in ("fp32", "bf16") for f in ("plain", "ours")]
    best = {v: [float("inf"), float("inf")] for v in variants}
    for _ in range(args.rounds):
        for v in variants:
            inf, upd = iteration_times(*v, args.repeats)
            best[v] = [min(best[v][0], inf), min(best[v][1], upd)]
    base = sum(best[("plain", "fp32")])
    print(f"{'forward':<8}{'prec':<6}{'inference ms':>14}{'update ms':>11}{'agent-steps/s':>15}"
          f"{'vs plain fp32':>15}")  # fmt: skip
    for (forward, precision), (inf, upd) in best.items():
        print(f"{forward:<8}{precision:<6}{1e3 * inf:>14.1f}{1e3 * upd:>11.1f}"
              f"{320 / (inf + upd):>15.0f}{base / (inf + upd):>14.2f}x")  # fmt: skip
    print(f"load average at end {load()}")


if __name__ == "__main__":
    main()
