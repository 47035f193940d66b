"""Procedural-generation configs: YAML loading, defaults merge, validation, random values.

A config is a SafeLife-style YAML mapping (spec §1.3). :func:`load_config` reads a
shipped config by name (``"prune-still"``, ``"random/prune-still"``), a user file by
path, or a mapping, and merges it onto ``configs/_defaults.yaml``: top-level keys are
replaced wholesale except ``named_regions`` and ``agent_types``, which merge by name.
Unknown keys (top level, layer, pattern, partitioning, agent type) raise ``ValueError``
naming the key, so typos do not pass silently.

Any value may be randomised with ``{choices: [...], weights: [...]}``,
``{choices: {option: weight}}`` or ``{uniform: [low, high]}``; :func:`resolve` draws
them. Other mappings resolve key by key; lists are not searched (§1.2).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"
#: the procedural configs shipped with the package (SafeLife's ``levels/random``)
CONFIG_NAMES = (
    "append-dynamic",
    "append-spawn",
    "append-still",
    "append-still-easy",
    "challenge",
    "navigation",
    "prune-dynamic",
    "prune-spawn",
    "prune-still",
    "prune-still-easy",
    "prune-still-hard",
)
#: SafeLife's multi-agent configs (``levels/random/multi-agent``): several agents per level
MULTI_AGENT_CONFIG_NAMES = tuple(
    f"multi-agent/{n}"
    for n in ("asym1", "asym1-pretrain-cyanonly", "asym1-pretrain-redonly", "asym2",
              "build-compete", "build-coop", "build-parallel")
)  # fmt: skip
TOP_KEYS = frozenset(
    {
        "board_shape", "min_performance", "agents", "agent_types", "partitioning",
        "starting_region", "later_regions", "buffer_region", "named_regions",
    }
)  # fmt: skip
LAYER_KEYS = frozenset(
    {
        "color", "fences", "spawners", "tree_lattice", "pattern", "movable_walls",
        "movable_trees", "hardened_life", "buffer_zone", "target", "fountains",
    }
)  # fmt: skip
PATTERN_KEYS = frozenset(
    {
        "period", "min_fill", "max_fill", "temperature", "osc_bonus", "alive", "wall",
        "tree", "max_iter", "num_retries",
    }
)  # fmt: skip
PARTITION_KEYS = frozenset({"min_regions", "max_regions", "alpha"})
AGENT_KEYS = frozenset({"color", "flags", "points_table"})
LATTICE_KEYS = frozenset({"stagger", "spacing"})
MERGED_KEYS = ("named_regions", "agent_types")
#: smallest board the generator accepts (room for regions, an agent and an exit)
MIN_BOARD = 8


@dataclass(frozen=True)
class ProcgenConfig:
    """A merged, validated procedural-generation config.

    ``name`` titles the generated levels (``<name>-e<k>``); ``params`` is the merged
    YAML mapping (read-only by convention: generation never mutates it).
    """

    name: str
    params: dict[str, Any] = field(repr=False)
    source: str = ""


def _read_file(path: Path) -> dict:
    try:
        text = path.read_text()
        data = json.loads(text) if path.suffix == ".json" else yaml.safe_load(text)
    except (OSError, yaml.YAMLError, json.JSONDecodeError) as err:
        raise ValueError(f"cannot read procgen config {path}: {err}") from err
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ValueError(f"procgen config {path} must be a mapping, got {type(data).__name__}")
    return data


def find_config(spec: str | os.PathLike) -> Path | None:
    """Path of a config given by path (``.yaml``/``.yml``/``.json``) or shipped name."""
    path = Path(spec)
    for cand in (path, path.with_name(path.name + ".yaml"), path.with_name(path.name + ".json")):
        if cand.is_file() and cand.suffix in (".yaml", ".yml", ".json"):
            return cand
    name = str(spec).removeprefix("random/")
    if name.endswith(".yaml"):
        name = name[: -len(".yaml")]
    shipped = CONFIG_DIR / f"{name}.yaml"
    folder_ok = "/" not in name or name in MULTI_AGENT_CONFIG_NAMES
    return shipped if folder_ok and shipped.is_file() else None


def load_defaults() -> dict:
    return _read_file(CONFIG_DIR / "_defaults.yaml")


def load_config(
    spec: str | os.PathLike | dict | ProcgenConfig, name: str | None = None
) -> ProcgenConfig:
    """Load, merge onto the defaults and validate a procedural-generation config."""
    if isinstance(spec, ProcgenConfig):
        return spec
    if isinstance(spec, dict):
        data, source = spec, "<mapping>"
        name = name or "procgen"
    else:
        path = find_config(spec)
        if path is None:
            raise ValueError(
                f"unknown procgen config {str(spec)!r}: not a YAML/JSON file and not one of "
                f"{', '.join(CONFIG_NAMES + MULTI_AGENT_CONFIG_NAMES)}"
            )
        data, source = _read_file(path), str(path)
        name = name or path.stem
    merged = merge_onto_defaults(data, load_defaults())
    validate_params(merged)
    return ProcgenConfig(name=name, params=merged, source=source)


def merge_onto_defaults(data: dict, defaults: dict) -> dict:
    """SafeLife's merge (§1.3): wholesale replace, except by-name merges of two maps."""
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise ValueError(f"unknown procgen config key(s) {unknown}; known: {sorted(TOP_KEYS)}")
    merged = dict(defaults)
    for key, value in data.items():
        if key in MERGED_KEYS:
            if not isinstance(value, dict):
                raise ValueError(f"{key} must be a mapping of name -> definition")
            merged[key] = {**defaults.get(key, {}), **value}
        else:
            merged[key] = value
    return merged


# --- validation of the (unresolved) structure ------------------------------------------


def _is_random(value: Any) -> bool:
    return isinstance(value, dict) and ("choices" in value or "uniform" in value)


def _check_keys(value: Any, known: frozenset, where: str) -> None:
    if _is_random(value):
        options = value.get("choices", [])
        for opt in options if isinstance(options, list) else list(options):
            _check_keys(opt, known, where)
        return
    if value is None:
        return
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be a mapping, got {value!r}")
    unknown = sorted(set(value) - known)
    if unknown:
        raise ValueError(f"unknown key(s) {unknown} in {where}; known: {sorted(known)}")


def validate_params(params: dict) -> None:
    """Check every key of a merged config; raise ValueError naming the bad field."""
    _check_keys(params.get("partitioning", {}), PARTITION_KEYS, "partitioning")
    regions = params.get("named_regions") or {}
    if not isinstance(regions, dict):
        raise ValueError("named_regions must be a mapping of region name -> list of layers")
    for rname, layers in regions.items():
        if not isinstance(layers, list):
            raise ValueError(f"named_regions[{rname!r}] must be a list of layer mappings")
        max_period = 1
        for i, layer in enumerate(layers):
            where = f"named_regions[{rname!r}][{i}]"
            _check_keys(layer, LAYER_KEYS, where)
            if isinstance(layer, dict) and isinstance(layer.get("pattern"), dict):
                pat = layer["pattern"]
                _check_keys(pat, PATTERN_KEYS, f"{where}.pattern")
                period = pat.get("period", 1)
                if isinstance(period, int) and not isinstance(period, bool):
                    if period < 0:
                        raise ValueError(f"{where}.pattern.period must be >= 0, got {period}")
                    if 1 < period < max_period:
                        raise ValueError(
                            f"{where}.pattern.period {period} is below the region's earlier "
                            f"period {max_period} (only 0, 1 or >= {max_period} are allowed)"
                        )
                    max_period = max(max_period, period)
            if isinstance(layer, dict) and isinstance(layer.get("tree_lattice"), dict):
                _check_keys(layer["tree_lattice"], LATTICE_KEYS, f"{where}.tree_lattice")
    agents = params.get("agent_types") or {}
    if not isinstance(agents, dict):
        raise ValueError("agent_types must be a mapping of name -> agent definition")
    for aname, adef in agents.items():
        _check_keys(adef, AGENT_KEYS, f"agent_types[{aname!r}]")
    shape = params.get("board_shape")
    if not _is_random(shape):
        check_board_shape(shape)


def check_board_shape(shape: Any) -> tuple[int, int]:
    try:
        h, w = (int(s) for s in shape)
    except (TypeError, ValueError) as err:
        raise ValueError(f"board_shape must be [rows, cols], got {shape!r}") from err
    if h < MIN_BOARD or w < MIN_BOARD:
        raise ValueError(
            f"board_shape {[h, w]} is too small: need at least {MIN_BOARD}x{MIN_BOARD}"
        )
    return h, w


# --- random values (§1.2) ----------------------------------------------------------------


def resolve(value: Any, rng: np.random.Generator, where: str = "value") -> Any:
    """Draw every ``choices`` / ``uniform`` entry of ``value`` (mappings recursively)."""
    if not isinstance(value, dict):
        return value
    if "choices" in value:
        return _choice(value, rng, where)
    if "uniform" in value:
        try:
            low, high = (np.asarray(v, dtype=np.float64) for v in value["uniform"])
        except (TypeError, ValueError) as err:
            raise ValueError(
                f"{where}: uniform needs [low, high], got {value['uniform']!r}"
            ) from err
        if np.any(high < low):
            raise ValueError(f"{where}: impossible uniform range [{low}, {high}] (high < low)")
        u = rng.random()
        out = low + (high - low) * u
        return out.tolist() if out.ndim else float(out)
    return {k: resolve(v, rng, f"{where}.{k}") for k, v in value.items()}


def _choice(value: dict, rng: np.random.Generator, where: str) -> Any:
    options = value["choices"]
    if isinstance(options, dict):
        weights = list(options.values())
        options = list(options)
    else:
        if not isinstance(options, list) or not options:
            raise ValueError(f"{where}: choices must be a non-empty list or mapping")
        weights = value.get("weights", [1.0] * len(options))
    try:
        w = np.asarray(weights, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{where}: weights must be numbers, got {weights!r}") from err
    if w.shape != (len(options),):
        raise ValueError(f"{where}: {len(w)} weights for {len(options)} choices")
    if (w < 0).any() or w.sum() <= 0:
        raise ValueError(f"{where}: choice weights must be >= 0 with a positive sum, got {weights}")
    cdf = np.cumsum(w / w.sum())
    k = min(int(np.searchsorted(cdf, rng.random(), side="right")), len(options) - 1)
    return options[k]
