"""What the training benchmarks print about the machine: CPU, load, other jobs, peaks.

Imported by ``train.py``, ``train_run.py`` and ``precision_check.py`` (run them as
scripts from the repository root; this folder is then on ``sys.path``).
"""

from __future__ import annotations

import os
import time

import torch

from sarl_marl.trainers.runner import cpu_model as cpu_name  # noqa: F401 (as run.json has it)


def cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


class BusyMeter:
    """Cores busy machine-wide and in this process (with its child processes) between
    start() and stop()."""

    def start(self) -> BusyMeter:
        self._t, self._machine, self._own = time.perf_counter(), _busy_jiffies(), _own_cpu()
        return self

    def stop(self) -> dict[str, float]:
        wall = time.perf_counter() - self._t
        machine = _busy_jiffies()
        out = {"own_cores": (_own_cpu() - self._own) / max(wall, 1e-9)}
        if machine is not None and self._machine is not None:
            ticks = os.sysconf("SC_CLK_TCK")
            out["machine_cores"] = (machine - self._machine) / ticks / max(wall, 1e-9)
            out["other_cores"] = max(out["machine_cores"] - out["own_cores"], 0.0)
        return out


def _busy_jiffies() -> float | None:
    try:
        with open("/proc/stat") as fh:
            fields = [float(x) for x in fh.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0.0)
    return sum(fields[:8]) - idle


def _own_cpu() -> float:
    """CPU seconds of this process and its children: waited-for ones (``os.times``) and
    live ones (``/proc``: e.g. the SARL safe agent's worker process)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system + _live_children_cpu()


def _live_children_cpu() -> float:
    me, total, ticks = os.getpid(), 0.0, os.sysconf("SC_CLK_TCK")
    try:
        pids = [int(p) for p in os.listdir("/proc") if p.isdigit()]
    except OSError:
        return 0.0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as fh:
                stat = fh.read().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(stat[1]) == me:  # fields after the name: state, ppid, ..., utime (12), stime
            total += (float(stat[11]) + float(stat[12])) / ticks
    return total


def matmul_peak(dtype: torch.dtype, n: int = 2048, seconds: float = 1.0) -> float:
    """Best GFLOP/s of an n×n by n×n matmul in ``dtype`` on this thread layout."""
    a = torch.randn(n, n).to(dtype)
    b = torch.randn(n, n).to(dtype)
    a @ b  # first call: oneDNN primitive creation
    best = float("inf")
    end = time.perf_counter() + seconds
    while time.perf_counter() < end or best == float("inf"):
        t0 = time.perf_counter()
        a @ b
        best = min(best, time.perf_counter() - t0)
    return 2 * n**3 / best / 1e9
