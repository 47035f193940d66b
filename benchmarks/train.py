"""Training throughput of our trainer and of SafeLife 1.2.2's own PPO trainer, one run.

    python benchmarks/train.py                      # the full measurement (about 20 min)
    python benchmarks/train.py --seconds 20 --ref-seconds 90 --rounds 1   # a short look

Both sides train at SafeLife's settings (16 envs, 20 steps per env, 3 epochs of 5
minibatches of 64, the CNN of safelife-levels-training.md §4.5) on one task, with the
same intra-op thread count (``--threads``, 1 by default: with one thread per core, a
trainer collapses when another job holds a core). The reference is SafeLife's own
trainer (``start-training.py --algo ppo``) run by ``../shared/tools/
safelife-train-reference.py`` in its venv ``.ref-train`` (build it with
``bash ../shared/tools/safelife-train-reference.sh .ref-train``), which prints its
sustained env-steps/s (t >= 30 s). The two alternate, ``--rounds`` times (ours, then
the reference), and the best figure of each is kept; every ratio is ours over the
reference's figure from this run.

Ours counts active agent-steps only (an agent waiting for the other one to finish its
episode is not counted): ``task/s`` is the task agent's env-steps/s, ``agents/s`` both
agents' for SARL. SARL runs the safe agent in a worker process of its own
(``--safe-process``, on by default: its envs, rollout and update on the second core, see
``sarl_marl/trainers/safe_worker.py``); with ``--safe-process false`` the two agents'
updates run in one worker thread each (``--parallel-updates``). With the worker, the
``env%`` and ``infer%`` shares add both processes' rollout times (which overlap), and
``update%`` includes the wait for the worker's update. The FLOP count (torch's FlopCounterMode on our network) is per task-step:
inference plus ``epochs`` forward+backward passes, for SARL both agents plus the safe
network's forward on the task batch (the regulariser's target). The matmul peaks are
2048² products on this thread layout, measured here; ``%peak`` is the network
GFLOP/s over the whole wall time against the peak of the row's precision on the cores
the row trains on (one per worker: SARL's safe process or update thread is a second),
``%peak net`` the same over the time spent in the network only. Without bf16 units
(no ``amx_bf16`` or ``avx512_bf16`` flag) torch's bf16 is a software path whose 2048²
figure is no peak of anything, so the bf16 rows print no ``%peak`` there.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from functools import lru_cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import torch  # noqa: E402
from machine import BusyMeter, cpu_flags, cpu_name, load, matmul_peak  # noqa: E402

from sarl_marl.train import bool_arg  # noqa: E402
from sarl_marl.trainers.config import TrainConfig  # noqa: E402
from sarl_marl.trainers.policies import make_network  # noqa: E402
from sarl_marl.trainers.sarl import Trainer  # noqa: E402

REF_PYTHON = ROOT / ".ref-train" / "bin" / "python"
REF_TOOL = ROOT.parent / "shared" / "tools" / "safelife-train-reference.py"
NOT_BUILT = (
    "reference not built: see ../shared/reference/README.md "
    "(bash ../shared/tools/safelife-train-reference.sh .ref-train)"
)


def settings(method: str, precision: str, args) -> TrainConfig:
    """SafeLife's PPO settings (the TrainConfig defaults) with the benchmark's layout."""
    return TrainConfig(method=method, task=args.task, precision=precision, device=args.device,
                       envs=16, steps_per_env=20, epochs=3, num_minibatches=4,
                       threads=args.threads, parallel_updates=args.parallel_updates,
                       safe_process=args.safe_process, tensorboard=False,
                       progress=False).validate()  # fmt: skip


def measure_ours(method: str, precision: str, args) -> dict[str, float]:
    """Active steps/s over ``args.seconds`` of whole iterations, after one warm-up."""
    tr = Trainer(settings(method, precision, args))
    try:
        return _measure(tr, method, args)
    finally:
        tr.close()


def _measure(tr: Trainer, method: str, args) -> dict[str, float]:
    tr.iterate()  # warm-up: allocations, numba and oneDNN first calls
    tr.timing = dict.fromkeys(tr.timing, 0.0)
    before = dict(tr.active_steps)  # per agent: steps where it was live
    meter, t0 = BusyMeter().start(), time.perf_counter()
    while True:
        tr.iterate()
        if time.perf_counter() - t0 >= args.seconds:
            break
    wall = time.perf_counter() - t0
    active = [tr.active_steps[a] - before[a] for a in tr.active_steps]  # task first
    busy = meter.stop()
    agents = 2 if tr.train_safe else 1  # the trainer's own rule (zero-shot Z is frozen)
    flops = network_flops(agents, tr.obs_shape, tr.num_actions, tr.cfg.epochs)
    return {"agents": agents, "task_per_s": active[0] / wall, "agents_per_s": sum(active) / wall, "wall": wall,
            "network_s": tr.timing["inference"] + tr.timing["update"], "flops": flops,
            **{f"{k}_share": v / wall for k, v in tr.timing.items()}, **busy,
            "load": load()}  # fmt: skip


def measure_reference(args) -> dict | str:
    """SafeLife's trainer for ``args.ref_seconds``; its JSON, or why there is none."""
    python = Path(args.ref_python)
    if not python.exists():
        return NOT_BUILT
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "ref.json"
        cmd = [str(python), str(args.ref_tool), "--task", args.task, "--seconds",
               str(args.ref_seconds), "--threads", str(args.threads), "--json", str(out)]  # fmt: skip
        if not args.ref_video:
            cmd.append("--no-video")
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if not out.exists():
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
            return f"reference run failed (exit {proc.returncode}): {' | '.join(tail)}"
        data = json.loads(out.read_text())
    if not data.get("steps_per_s"):
        return f"reference run gave no sustained rate: {data.get('error') or data.get('line')}"
    return data


@lru_cache
def network_flops(agents: int, obs_shape: tuple, num_actions: int, epochs: int) -> float:
    """FLOPs of the network work per task-step (inference + epochs × forward/backward)."""
    from torch.utils.flop_counter import FlopCounterMode

    net = make_network("safelife-cnn", obs_shape, num_actions, seed=0)
    obs = torch.zeros((64, *obs_shape), dtype=torch.uint8)
    with FlopCounterMode(display=False) as count, torch.inference_mode():
        net(obs)
    forward = count.get_total_flops() / 64
    with FlopCounterMode(display=False) as count:
        logp, value = net(obs)
        (logp.sum() + value.sum()).backward()
    train = count.get_total_flops() / 64
    per_agent = forward + epochs * train
    return per_agent if agents == 1 else 2 * per_agent + forward


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--methods", nargs="+", default=["ppo", "sarl-js"])
    ap.add_argument("--precisions", nargs="+", default=["fp32", "bf16"], choices=["fp32", "bf16"])
    ap.add_argument("--task", default="prune-still")
    ap.add_argument("--seconds", type=float, default=60.0, help="each of our measurements")
    ap.add_argument("--ref-seconds", type=float, default=240.0, help="each reference run")
    ap.add_argument("--rounds", type=int, default=2, help="ours-then-reference rounds")
    ap.add_argument("--threads", type=int, default=1, help="intra-op threads, both sides")
    ap.add_argument("--parallel-updates", type=bool_arg,
                    default=True, help="SARL: both agents' updates at once (true/false)")  # fmt: skip
    ap.add_argument("--safe-process", type=bool_arg,
                    default=True, help="SARL: the safe agent in a process of its own "
                    "(true/false; instead of --parallel-updates' threads)")  # fmt: skip
    ap.add_argument("--device", default="cpu", choices=["cpu", "cuda", "auto"])
    ap.add_argument("--no-reference", action="store_true", help="skip the reference trainer")
    ap.add_argument("--ref-video", action="store_true", help="let the reference write videos")
    ap.add_argument("--ref-python", default=str(REF_PYTHON))
    ap.add_argument("--ref-tool", default=str(REF_TOOL))
    ap.add_argument("--json", metavar="PATH", help="also write every figure to PATH")
    args = ap.parse_args()
    os.environ.setdefault("NUMBA_NUM_THREADS", str(args.threads))
    torch.set_num_threads(args.threads)

    flags = cpu_flags()
    units = [f for f in ("amx_bf16", "avx512_bf16") if f in flags]
    print(f"{cpu_name()}, {os.cpu_count()} cores ({', '.join(units) or 'no bf16 units'}); "
          f"torch {torch.__version__}")  # fmt: skip
    sarl = ("the safe agent in its own process" if args.safe_process else
            f"parallel SARL updates {'on' if args.parallel_updates else 'off'}")  # fmt: skip
    print(f"layout: {args.threads} intra-op thread(s) per worker, {sarl}; device "
          f"{args.device}; load average at start {load()}")  # fmt: skip
    peaks = {"fp32": matmul_peak(torch.float32), "bf16": matmul_peak(torch.bfloat16)}
    print(f"matmul 2048² peak here, per worker: fp32 {peaks['fp32']:.3g} GFLOP/s, "
          f"bf16 {peaks['bf16']:.3g} GFLOP/s")  # fmt: skip

    configs = [(m, p) for m in args.methods for p in args.precisions]
    ours: dict[tuple[str, str], dict] = {}
    refs: list[dict] = []
    ref_note = None
    for r in range(args.rounds):
        for key in configs:
            res = measure_ours(*key, args)
            print(f"  round {r + 1}: {key[0]} {key[1]}: {res['task_per_s']:.0f} task-steps/s "
                  f"(load {res['load']}, other jobs {res.get('other_cores', float('nan')):.2f} "
                  f"cores)", flush=True)  # fmt: skip
            if key not in ours or res["task_per_s"] > ours[key]["task_per_s"]:
                ours[key] = res
        if not args.no_reference and ref_note is None:
            ref = measure_reference(args)
            if isinstance(ref, str):
                ref_note = ref
                print(f"  {ref}", flush=True)
            else:
                refs.append(ref)
                print(f"  round {r + 1}: reference {ref['steps_per_s']:.0f} env-steps/s "
                      f"(load at end {' '.join(map(str, ref['loadavg_end']))}, other jobs "
                      f"{ref.get('other_jobs_cores', float('nan')):.2f} cores)", flush=True)  # fmt: skip
    best_ref = max(refs, key=lambda d: d["steps_per_s"]) if refs else None
    report(args, ours, best_ref, ref_note, peaks, bf16_units=bool(units))
    if args.json:
        Path(args.json).write_text(json.dumps(
            {"ours": {f"{m} {p}": v for (m, p), v in ours.items()}, "reference": refs,
             "peaks_gflops": peaks, "args": vars(args)}, indent=1, default=str))  # fmt: skip


def workers(agents: int, args) -> int:
    """Cores a row trains on: SARL's safe agent adds a process or an update thread."""
    two = agents == 2 and (args.safe_process or args.parallel_updates)
    return args.threads * (2 if two else 1)


def report(args, ours: dict, ref: dict | None, ref_note: str | None, peaks: dict,
           bf16_units: bool = True) -> None:
    ref_rate = ref["steps_per_s"] if ref else None
    print()
    print(f"{'method':<9}{'prec':<6}{'task/s':>8}{'agents/s':>10}{'x ref':>7}{'env%':>6}"
          f"{'infer%':>8}{'update%':>9}{'GFLOP/s':>9}{'%peak':>7}{'%peak net':>10}")  # fmt: skip
    def share(gflops: float, net_gflops: float, peak: float | None) -> str:
        if peak is None:
            return f"{'-':>7}{'-':>10}"
        return f"{100 * gflops / peak:>6.1f}%{100 * net_gflops / peak:>9.1f}%"

    for (method, precision), r in ours.items():
        peak = (None if precision == "bf16" and not bf16_units else
                peaks[precision] * workers(r["agents"], args))  # fmt: skip
        gflops = r["flops"] * r["task_per_s"] / 1e9
        net_gflops = gflops * r["wall"] / r["network_s"]
        ratio = f"{r['task_per_s'] / ref_rate:6.2f}x" if ref_rate else f"{'-':>7}"
        print(f"{method:<9}{precision:<6}{r['task_per_s']:>8.0f}{r['agents_per_s']:>10.0f}"
              f"{ratio}{100 * r['env_share']:>6.0f}{100 * r['inference_share']:>8.0f}"
              f"{100 * r['update_share']:>9.0f}{gflops:>9.1f}{share(gflops, net_gflops, peak)}")  # fmt: skip
    for method, flops in {m: r["flops"] for (m, _), r in ours.items()}.items():
        print(f"network FLOPs per task-step, {method}: {flops / 1e6:.1f} MFLOP")
    if ref is not None:
        spans = ", ".join(f"{x:.0f}" for x in ref.get("rate_by_30s", []))
        print(f"reference SafeLife 1.2.2 trainer ({args.task}, threads {args.threads}, video "
              f"{'on' if args.ref_video else 'off'}): {ref_rate:.0f} env-steps/s sustained "
              f"(best of {args.rounds}; by 30 s: {spans}; load at end "
              f"{' '.join(map(str, ref['loadavg_end']))})")  # fmt: skip
    elif ref_note is not None:
        print(ref_note)
    if not bf16_units and any(p == "bf16" for _, p in ours):
        print("no bf16 units on this CPU: bf16 runs a software path, no %peak")
    print(f"load average at end {load()}; targets: ppo >= 4x (stretch 6x), sarl-js task-steps "
          f">= 2.5x, training >= 30% of the bf16 peak (stretch)")  # fmt: skip


if __name__ == "__main__":
    main()
