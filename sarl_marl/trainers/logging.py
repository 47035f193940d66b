"""Run logs: training metrics and evaluations as CSV/JSON (atomic rewrites) and TensorBoard.

Rows are kept in memory and each write replaces the whole file (temp + os.replace),
so a crash never leaves a half-written log. On resume, :meth:`MetricsLogger.load`
reads the existing CSV back, keeps its rows up to the checkpoint's step exactly as
written (text, not re-parsed numbers) and drops the rest, so a killed and resumed run
writes the same bytes as one that never stopped. Only deterministic values belong in
such a log: the runner writes wall-clock figures to a log of their own.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

from .._atomic import atomic_write


def write_text_atomic(path: str | Path, text: str) -> None:
    with atomic_write(path, "w") as fh:
        fh.write(text)


def write_json_atomic(path: str | Path, data: Any) -> None:
    write_text_atomic(path, json.dumps(data, indent=1, allow_nan=True) + "\n")


def write_csv_atomic(path: str | Path, rows: list[dict[str, Any]]) -> None:
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, restval="")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(path, buf.getvalue())


def _step(row: dict[str, str]) -> float:
    try:
        return int(row.get("step") or "")
    except ValueError:
        return math.inf  # a damaged row: dropped


class MetricsLogger:
    """Scalar metrics against env steps: ``<name>.csv`` and optional TensorBoard."""

    def __init__(self, out_dir: str | Path, name: str = "train", tensorboard: bool = True):
        self.path = Path(out_dir) / f"{name}.csv"
        self.rows: list[dict[str, Any]] = []
        self._tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(str(Path(out_dir) / "tensorboard"))

    def load(self, max_step: int) -> None:
        """Resume: keep the existing rows up to ``max_step``, as written."""
        if not self.path.is_file():
            return
        with open(self.path, newline="") as fh:
            reader = csv.DictReader(fh)
            rows = [row for row in reader if _step(row) <= max_step]
        self.rows = [{k: ("" if v is None else v) for k, v in row.items() if k is not None}
                     for row in rows]  # fmt: skip

    def log(self, step: int, metrics: dict[str, float], prefix: str = "") -> None:
        row = {"step": int(step), **{k: float(v) for k, v in metrics.items()}}
        self.rows.append(row)
        if self._tb is not None:
            for key, value in metrics.items():
                self._tb.add_scalar(f"{prefix}{key}", float(value), int(step))

    def hparams(self, config: dict[str, Any], metrics: dict[str, float]) -> None:
        """The run's settings and outcome in TensorBoard's HParams tab (same run folder),
        so runs can be compared by their settings there."""
        if self._tb is None:
            return
        from torch.utils.tensorboard.summary import hparams

        plain = {k: v if isinstance(v, bool | int | float | str) else str(v)
                 for k, v in config.items()}  # fmt: skip
        writer = self._tb._get_file_writer()
        for summary in hparams(plain, metrics):
            writer.add_summary(summary)
        for key, value in metrics.items():
            self._tb.add_scalar(key, float(value))

    def flush(self) -> None:
        write_csv_atomic(self.path, self.rows)
        if self._tb is not None:
            self._tb.flush()

    def close(self) -> None:
        self.flush()
        if self._tb is not None:
            self._tb.close()
