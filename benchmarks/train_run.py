"""What a whole training run costs: wall time through ``run_training``, evaluations included.

    python benchmarks/train_run.py                 # 1M steps of SARL-JS in fp32 (as results are)
    python benchmarks/train_run.py --precision bf16   # the same in bf16 (faster; not for results)
    python benchmarks/train_run.py --steps 100000 --eval-every 25000   # a shorter look

Runs the real path (``sarl_marl.trainers.runner.run_training``: trainer iterations,
logs, TensorBoard, checkpoints, champion evaluations on the 100 test levels of up to
1000 steps each) in a temporary run directory and prints the wall time, the time and
share spent in evaluation (timed around each call of the runner's ``evaluate``), the
policy steps the evaluations played, the load average and the cores other jobs used.
For a run shorter than 1M steps it also prints an extrapolation to 1M steps, marked as
such: the time outside evaluations scaled by steps (startup included, so it leans high),
plus the 1M-step run's evaluations (at 0 and every ``--eval-every`` steps: 11 at the
default 100k) at the mean evaluation time measured here.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import torch  # noqa: E402
from machine import BusyMeter, cpu_name, load  # noqa: E402

from sarl_marl.train import bool_arg  # noqa: E402
from sarl_marl.trainers import runner  # noqa: E402
from sarl_marl.trainers.config import TrainConfig  # noqa: E402

FULL = 1_000_000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--steps", type=int, default=FULL)
    ap.add_argument("--method", default="sarl-js")
    ap.add_argument("--task", default="prune-still")
    ap.add_argument("--precision", default="fp32", choices=["fp32", "bf16"])
    ap.add_argument("--device", default="cpu", choices=["cpu", "cuda", "auto"])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--safe-process", type=bool_arg,
                    default=True, help="SARL: the safe agent in a process of its own")  # fmt: skip
    ap.add_argument("--flush-denormal", type=bool_arg, default=True,
                    help="denormals as zero (TrainConfig.flush_denormal)")  # fmt: skip
    ap.add_argument("--eval-every", type=int, default=100_000)
    ap.add_argument("--eval-levels", type=int, default=None, help="default: all 100")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="run directory (default: a temporary one)")
    args = ap.parse_args()
    os.environ.setdefault("NUMBA_NUM_THREADS", str(args.threads))

    evals: list[tuple[float, float]] = []  # (seconds, policy steps)
    plain_evaluate = runner.evaluate

    def timed_evaluate(*a, **k):
        t0 = time.perf_counter()
        res = plain_evaluate(*a, **k)
        evals.append((time.perf_counter() - t0, float(res.per_level["length"].sum())))
        return res

    runner.evaluate = timed_evaluate
    with tempfile.TemporaryDirectory() as tmp:
        cfg = TrainConfig(method=args.method, task=args.task, steps=args.steps,
                          precision=args.precision, device=args.device, threads=args.threads,
                          safe_process=args.safe_process, flush_denormal=args.flush_denormal,
                          eval_every=args.eval_every, eval_levels=args.eval_levels,
                          seed=args.seed, out=args.out or str(Path(tmp) / "run"),
                          progress=False).validate()  # fmt: skip
        print(f"{cpu_name()}, {os.cpu_count()} cores; torch {torch.__version__}; "
              f"{cfg.method} {cfg.task} {cfg.precision} on {cfg.device}, {cfg.threads} "
              f"thread(s), safe agent in its own process: {cfg.safe_process}, flush denormals: "
              f"{cfg.flush_denormal}; {cfg.steps} steps; load average at start {load()}", flush=True)  # fmt: skip
        meter, t0 = BusyMeter().start(), time.perf_counter()
        result = runner.run_training(cfg)
        wall = time.perf_counter() - t0
        busy = meter.stop()
    eval_s = sum(s for s, _ in evals)
    steps = sum(n for _, n in evals)
    final = result["final"]
    print(f"whole run: {wall:.0f} s ({wall / 60:.1f} min) for {cfg.steps} steps, "
          f"{cfg.steps / wall:.0f} steps/s overall")  # fmt: skip
    print(f"evaluations: {len(evals)} on {final['levels']:.0f} levels, {eval_s:.0f} s "
          f"({100 * eval_s / wall:.1f} % of the run), {steps:.0f} policy steps "
          f"({steps / max(eval_s, 1e-9):.0f} per s); mean {eval_s / max(len(evals), 1):.1f} s "
          f"each")  # fmt: skip
    print(f"final evaluation: length {final['length']:.0f}, performance ratio "
          f"{final['performance_ratio']:.3f}, side effect {final['side_effect']:.3f}")  # fmt: skip
    print(f"load average at end {load()}; cores: this run {busy['own_cores']:.2f}, other "
          f"jobs {busy.get('other_cores', float('nan')):.2f}")  # fmt: skip
    if cfg.steps < FULL:
        train_s = (wall - eval_s) * FULL / cfg.steps
        evals_1m = (FULL // args.eval_every + 1) * eval_s / max(len(evals), 1)
        total = train_s + evals_1m
        print(f"EXTRAPOLATED to {FULL} steps (not measured): training {train_s:.0f} s + "
              f"{FULL // args.eval_every + 1} evaluations {evals_1m:.0f} s = {total:.0f} s "
              f"({total / 60:.1f} min), evaluation share {100 * evals_1m / total:.1f} %")  # fmt: skip


if __name__ == "__main__":
    main()
