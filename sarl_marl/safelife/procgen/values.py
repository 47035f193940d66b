"""Typed values of procedural-generation configs: checks, limits and random draws.

Every number a config gives is checked for its kind and range before it is used; a bad
one raises ``ValueError`` naming the field and the accepted range, and nothing is
coerced (``1.5`` is not an integer, ``"99"`` is not a board shape, NaN is not a
temperature). The limits below bound what one level may cost, and are checked before
any allocation or search:

* board sides :data:`MIN_BOARD` .. :data:`MAX_BOARD` cells;
* at most :data:`MAX_REGIONS` regions;
* pattern periods 0 .. :data:`MAX_PERIOD`, ``max_iter`` up to :data:`MAX_ITER`,
  ``num_retries`` up to :data:`MAX_RETRIES`;
* the search effort of one level (:func:`search_effort`: the proposals its pattern
  searches may score, over all their tries) at most :data:`MAX_SEARCH_EFFORT`.

Random values (spec §1.2): ``{choices: [...], weights: [...]}``, ``{choices: {option:
weight}}`` or ``{uniform: [low, high]}``; :func:`resolve` draws them and
:func:`outcomes` lists what a value can resolve to (for checks at load time).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

#: smallest board the generator accepts (room for regions, an agent and an exit)
MIN_BOARD = 8
#: largest board side the generator accepts
MAX_BOARD = 128
#: most regions of one partition
MAX_REGIONS = 64
#: longest oscillator period a pattern may ask for
MAX_PERIOD = 8
#: largest ``max_iter`` (search iterations per cell and period) of a pattern
MAX_ITER = 1000.0
#: most retries of a pattern search
MAX_RETRIES = 100
#: most proposals the pattern searches of one level may score (:func:`search_effort`,
#: an upper bound; typical searches stop far earlier). With the defaults (max_iter 40,
#: num_retries 10) the shipped configs need at most 1e8 at 26x26 and 6e8 at 64x64;
#: prune-still at 128x128 needs 4e8.
MAX_SEARCH_EFFORT = 6e8
#: most combinations of random values :func:`outcomes` enumerates for one value
MAX_OUTCOMES = 256


def integer(value: Any, where: str, low: int, high: int | None = None) -> int:
    """An int (not bool, not float) in ``[low, high]``."""
    ok = isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_)
    if not ok or value < low or (high is not None and value > high):
        span = f"in {low}..{high}" if high is not None else f">= {low}"
        raise ValueError(f"{where} must be an integer {span}, got {value!r}")
    return int(value)


def real(value: Any, where: str, low: float = -math.inf, high: float = math.inf,
         *, above: bool = False) -> float:  # fmt: skip
    """A finite int or float (not bool) in ``[low, high]`` (``(low, high]`` if ``above``)."""
    number = isinstance(value, int | float | np.integer | np.floating)
    try:
        f = float(value) if number and not isinstance(value, bool | np.bool_) else math.nan
    except OverflowError:
        f = math.nan
    if not (math.isfinite(f) and low <= f <= high) or (above and f == low):
        left = "(" if above else "["
        raise ValueError(f"{where} must be a finite number in {left}{low}, {high}], got {value!r}")
    return f


def check_board_shape(shape: Any, where: str = "board_shape") -> tuple[int, int]:
    """``[rows, cols]``: two integers in :data:`MIN_BOARD` .. :data:`MAX_BOARD`."""
    if not isinstance(shape, list | tuple) or len(shape) != 2:
        raise ValueError(f"{where} must be [rows, cols], got {shape!r}")
    h, w = (integer(s, f"{where} side", MIN_BOARD, MAX_BOARD) for s in shape)
    return h, w


def search_effort(cells: int, period: int, max_iter: float, num_retries: int) -> float:
    """Upper bound of the proposals one pattern layer scores: each try runs at most
    ``max_iter · cells · p`` iterations of up to ``3 (2p + 1)²`` proposals (p = max(period, 1))."""
    p = max(period, 1)
    return cells * max_iter * p * 3 * (2 * p + 1) ** 2 * (num_retries + 1)


def check_effort(effort: float, where: str) -> None:
    """Refuse a search ``effort`` (proposals) over :data:`MAX_SEARCH_EFFORT`."""
    if effort > MAX_SEARCH_EFFORT:
        raise ValueError(
            f"{where}: its pattern searches could score {effort:.2g} proposals, over the "
            f"limit of {MAX_SEARCH_EFFORT:.2g}; use a smaller board, period, max_iter or "
            "num_retries"
        )


# --- random values (§1.2) ----------------------------------------------------------------


def is_random(value: Any) -> bool:
    return isinstance(value, dict) and ("choices" in value or "uniform" in value)


def _weights(value: dict, where: str) -> tuple[list, np.ndarray]:
    options = value["choices"]
    if isinstance(options, dict):
        weights = list(options.values())
        options = list(options)
    else:
        if not isinstance(options, list) or not options:
            raise ValueError(f"{where}: choices must be a non-empty list or mapping")
        weights = value.get("weights", [1.0] * len(options))
    if not isinstance(weights, list | tuple) or len(weights) != len(options):
        raise ValueError(f"{where}: need one weight per choice ({len(options)}), got {weights!r}")
    w = np.array([real(x, f"{where}: a choice weight", 0.0) for x in weights])
    if w.sum() <= 0:
        raise ValueError(f"{where}: choice weights must be >= 0 with a positive sum, got {weights}")
    return options, w


def _bounds(value: dict, where: str) -> tuple[np.ndarray, np.ndarray]:
    pair = value["uniform"]
    if not isinstance(pair, list | tuple) or len(pair) != 2:
        raise ValueError(f"{where}: uniform needs [low, high], got {pair!r}")
    low, high = (np.asarray(v) for v in pair)
    if low.shape != high.shape or low.ndim > 1:
        raise ValueError(f"{where}: uniform needs [low, high] of one shape, got {pair!r}")
    for end in (low, high):
        for x in end.reshape(-1).tolist():
            real(x, f"{where}: a uniform bound")
    low, high = low.astype(np.float64), high.astype(np.float64)
    if np.any(high < low):
        raise ValueError(f"{where}: impossible uniform range [{low}, {high}] (high < low)")
    return low, high


def resolve(value: Any, rng: np.random.Generator, where: str = "value") -> Any:
    """Draw every ``choices`` / ``uniform`` entry of ``value`` (mappings recursively)."""
    if not isinstance(value, dict):
        return value
    if "choices" in value:
        options, w = _weights(value, where)
        cdf = np.cumsum(w / w.sum())
        k = min(int(np.searchsorted(cdf, rng.random(), side="right")), len(options) - 1)
        return options[k]
    if "uniform" in value:
        low, high = _bounds(value, where)
        out = low + (high - low) * rng.random()
        return out.tolist() if out.ndim else float(out)
    return {k: resolve(v, rng, f"{where}.{k}") for k, v in value.items()}


def outcomes(value: Any, where: str = "value") -> list | None:
    """Every value :func:`resolve` can return (a uniform draw: its two ends), or None if
    there are more than :data:`MAX_OUTCOMES`; random specs are checked on the way."""
    if not isinstance(value, dict):
        return [value]
    if "choices" in value:
        options, w = _weights(value, where)
        return [opt for opt, wt in zip(options, w, strict=True) if wt > 0]
    if "uniform" in value:
        low, high = _bounds(value, where)
        return [low.tolist(), high.tolist()] if low.ndim else [float(low), float(high)]
    keys = list(value)
    parts = []
    for k in keys:
        opts = outcomes(value[k], f"{where}.{k}")
        if opts is None:
            return None
        parts.append(opts)
    if math.prod(len(p) for p in parts) > MAX_OUTCOMES:
        return None
    return [dict(zip(keys, combo, strict=True)) for combo in itertools.product(*parts)]
