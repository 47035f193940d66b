"""Checkpoints: atomic writes, safe loads (``torch.load(weights_only=True)``).

A checkpoint is a nested mapping of tensors and plain Python values (str, int, float,
bool, None, lists, tuples, dicts). NumPy arrays are stored as tensors tagged with their
dtype and restored on load, so no pickled object of any other type is ever read; a
corrupt or foreign file raises ``ValueError`` naming it.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .._atomic import atomic_write

FORMAT = "sarl_marl.checkpoint/1"
_ARRAY_TAG = "__ndarray__"


def to_safe(obj: Any) -> Any:
    """Convert NumPy arrays/scalars inside ``obj`` to safe-loadable values.

    Containers are rebuilt and strings interned, so pickle's memo (which shares objects
    by identity) depends only on the contents: equal payloads give equal bytes, and a
    resumed run writes the same checkpoint file as one that never stopped."""
    if isinstance(obj, np.ndarray):
        return {
            _ARRAY_TAG: torch.from_numpy(np.array(obj, order="C", copy=True)),  # keeps 0-d
            "dtype": str(obj.dtype),
        }
    if isinstance(obj, np.generic):
        return to_safe(obj.item())
    if isinstance(obj, str):
        return sys.intern(str(obj))
    if isinstance(obj, dict):
        return {to_safe(k): to_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(to_safe(v) for v in obj)
    return obj


def from_safe(obj: Any) -> Any:
    """Inverse of :func:`to_safe`."""
    if isinstance(obj, dict):
        if _ARRAY_TAG in obj:
            return obj[_ARRAY_TAG].numpy().astype(obj["dtype"], copy=True)
        return {k: from_safe(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [from_safe(v) for v in obj]
    if isinstance(obj, tuple):
        return tuple(from_safe(v) for v in obj)
    return obj


def save_checkpoint(path: str | Path, payload: dict[str, Any]) -> Path:
    """Write ``payload`` (plus the format tag) atomically to ``path``."""
    path = Path(path)
    data = dict(to_safe(payload))
    data["format"] = FORMAT
    with atomic_write(path) as fh:
        torch.save(data, fh)
    return path


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Load a checkpoint written by :func:`save_checkpoint`; ValueError if unusable."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"checkpoint not found: {path}")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # corrupt zip, truncated file, disallowed pickle global
        raise ValueError(f"cannot load checkpoint {path}: corrupt or unsafe file ({exc})") from exc
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path} is not a sarl_marl checkpoint (format tag missing)")
    return from_safe(data)


def checkpoint_run_id(path: str | Path) -> str | None:
    """The ``run_id`` a checkpoint carries (None if it has none or cannot be read). Only
    the pickled index is read; tensors stay memory-mapped."""
    try:
        data = torch.load(path, map_location="cpu", weights_only=True, mmap=True)
    except Exception:  # corrupt, truncated, foreign: not this run's
        return None
    rid = data.get("run_id") if isinstance(data, dict) else None
    return rid if isinstance(rid, str) else None


def _checkpoints(run_dir: str | Path, run_id: str | None) -> list[Path]:
    """``checkpoint-<steps>.pt`` files, oldest first (of run ``run_id`` when given)."""
    found = sorted(Path(run_dir).glob("checkpoint-*.pt"), key=_step_of)
    found = [p for p in found if _step_of(p) >= 0]
    return found if run_id is None else [p for p in found if checkpoint_run_id(p) == run_id]


def latest_checkpoint(run_dir: str | Path, run_id: str | None = None) -> Path:
    """The newest ``checkpoint-<steps>.pt`` in a run directory (of run ``run_id``)."""
    found = _checkpoints(run_dir, run_id)
    if not found:
        of = "" if run_id is None else f" of run {run_id}"
        raise ValueError(f"no checkpoint-*.pt{of} in {run_dir}")
    return found[-1]


def prune_checkpoints(run_dir: str | Path, keep: int, run_id: str | None = None) -> None:
    """Delete all but the newest ``keep`` periodic checkpoints (of run ``run_id`` only:
    another run's checkpoints are never touched)."""
    found = _checkpoints(run_dir, run_id)
    for old in found[:-keep] if keep > 0 else found:
        old.unlink()


def _step_of(path: Path) -> int:
    try:
        return int(path.stem.split("-", 1)[1])
    except (IndexError, ValueError):
        return -1


def generator_state(rng: np.random.Generator) -> dict[str, Any]:
    return rng.bit_generator.state


def restore_generator(state: dict[str, Any]) -> np.random.Generator:
    name = state.get("bit_generator") if isinstance(state, dict) else None
    if name not in ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937"):
        raise ValueError(f"bad numpy generator state in checkpoint: {name!r}")
    bitgen = getattr(np.random, name)()
    bitgen.state = state
    return np.random.Generator(bitgen)
