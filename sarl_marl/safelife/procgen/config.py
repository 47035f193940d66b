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

:func:`validate_params` checks at load everything a config can resolve to (every
choice, both ends of a uniform range; up to :data:`.values.MAX_OUTCOMES` combinations
per value), against the kinds and limits of :mod:`.values`: the board shape, the
partitioning, the agent types, every layer of every region type, each pattern's
search effort, and every region or agent name it may draw. Unlike SafeLife, which logs
an unknown region name and leaves the region empty, and skips unknown agent names, an
unknown name is an error. What resolves only at generation is checked again there.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .. import cells as c
from ..level import DEFAULT_POINTS_TABLE, check_points_table
from .layers import parse_layer
from .values import (
    MAX_REGIONS,
    MIN_BOARD,
    check_board_shape,
    check_effort,
    integer,
    is_random,
    outcomes,
    real,
    resolve,
    search_effort,
)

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
AGENT_FLAGS = ("alive", "pushable", "pullable", "destructible", "frozen", "preserving",
               "inhibiting", "spawning")  # fmt: skip
__all__ = ["MIN_BOARD", "ProcgenConfig", "check_board_shape", "load_config", "resolve"]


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
    except (OSError, UnicodeError, yaml.YAMLError, ValueError, RecursionError) as err:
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


# --- validation -----------------------------------------------------------------------------


def _check_keys(value: Any, known: frozenset, where: str) -> None:
    if is_random(value):
        options = value.get("choices", [])
        for opt in options if isinstance(options, list | dict) else []:
            _check_keys(opt, known, where)
        return
    if value is None:
        return
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be a mapping, got {value!r}")
    unknown = sorted(set(value) - known)
    if unknown:
        raise ValueError(f"unknown key(s) {unknown} in {where}; known: {sorted(known)}")


def _each(value: Any, where: str) -> list:
    """What ``value`` may resolve to ([] when there are too many combinations to list)."""
    found = outcomes(value, where)
    return [] if found is None else found


def validate_params(params: dict) -> None:
    """Check everything a merged config may resolve to; raise ValueError naming the field."""
    _check_keys(params.get("partitioning", {}), PARTITION_KEYS, "partitioning")
    regions = params.get("named_regions") or {}
    if not isinstance(regions, dict):
        raise ValueError("named_regions must be a mapping of region name -> list of layers")
    agents = params.get("agent_types") or {}
    if not isinstance(agents, dict):
        raise ValueError("agent_types must be a mapping of name -> agent definition")
    for aname, adef in agents.items():
        _check_keys(adef, AGENT_KEYS, f"agent_types[{aname!r}]")
    types = agent_types(params)
    shapes = [check_board_shape(s) for s in _each(params.get("board_shape"), "board_shape")]
    largest = max(shapes, key=lambda hw: hw[0] * hw[1], default=None)
    for mp in _each(params.get("min_performance", -1), "min_performance"):
        real(mp, "min_performance", -1.0, 1.0)
    for part in _each(params.get("partitioning") or {}, "partitioning"):
        partition_params(part)
    drawn = {}
    for key, optional in (("starting_region", True), ("later_regions", False),
                          ("buffer_region", True)):  # fmt: skip
        drawn[key] = {region_name(name, key, regions, optional)
                      for name in _each(params.get(key), key)} - {None}  # fmt: skip
    per_cell = {rname: _check_region(rname, layers) for rname, layers in regions.items()}
    if largest is not None:  # regions share the board: a level costs at most its
        inner = drawn["starting_region"] | drawn["later_regions"]  # costliest type over
        effort = largest[0] * largest[1] * (  # the whole board, plus the buffer's
            max((per_cell[t] for t in inner), default=0)
            + max((per_cell[t] for t in drawn["buffer_region"]), default=0)
        )
        check_effort(effort, f"board_shape {list(largest)} with these region types")
    for entries in _each(params.get("agents") or [], "agents"):
        agent_names(entries, types)


def _check_region(rname: str, layers: Any) -> float:
    """Check a region type's layers; returns its search effort per cell (the sum over its
    layers of the costliest value each may resolve to)."""
    if not isinstance(layers, list):
        raise ValueError(f"named_regions[{rname!r}] must be a list of layer mappings")
    max_period, per_cell = 1, 0.0
    for i, layer in enumerate(layers):
        where = f"named_regions[{rname!r}][{i}]"
        _check_keys(layer, LAYER_KEYS, where)
        if isinstance(layer, dict) and isinstance(layer.get("pattern"), dict):
            _check_keys(layer["pattern"], PATTERN_KEYS, f"{where}.pattern")
        if isinstance(layer, dict) and isinstance(layer.get("tree_lattice"), dict):
            _check_keys(layer["tree_lattice"], LATTICE_KEYS, f"{where}.tree_lattice")
        patterns = [p for p in (parse_layer(r, where).pattern for r in _each(layer, where)) if p]
        per_cell += max((search_effort(1, p.period, p.max_iter, p.num_retries)
                         for p in patterns), default=0.0)  # fmt: skip
        if len({p.period for p in patterns}) == 1:  # a fixed period must not fall
            period = patterns[0].period
            if 1 < period < max_period:
                raise ValueError(
                    f"{where}.pattern.period {period} is below the region's earlier "
                    f"period {max_period} (only 0, 1 or >= {max_period} are allowed)"
                )
            max_period = max(max_period, period)
    return per_cell


def region_name(name: Any, key: str, regions: dict, optional: bool) -> str | None:
    """A region type drawn for ``key``: a name of ``named_regions`` (or null if optional)."""
    if name is None and optional:
        return None
    if not isinstance(name, str) or name not in regions:
        raise ValueError(f"{key}: unknown region type {name!r}; named_regions has "
                         f"{sorted(regions)}")  # fmt: skip
    return name


def agent_names(entries: Any, types: dict) -> list[str]:
    """The ``agents`` list (entries may be random): names of agent types, at least one."""
    if not isinstance(entries, list) or not entries:
        raise ValueError(f"agents must be a non-empty list of agent type names, got {entries!r}")
    for entry in entries:
        for name in _each(entry, "agents"):
            if not isinstance(name, str) or name not in types:
                raise ValueError(f"agents: unknown agent type {name!r}; known: {sorted(types)}")
    return entries


def agent_types(params: dict) -> dict[str, tuple[int, np.ndarray]]:
    """name -> (cell value without orientation, points table (8, 9)), validated."""
    types = {"default": (c.PROCGEN_AGENT, DEFAULT_POINTS_TABLE.copy())}
    for name, adef in (params.get("agent_types") or {}).items():
        adef = adef or {}
        where = f"agent_types[{name!r}]"
        color = adef.get("color") or "black"
        if color not in c.COLOR_NAMES:
            raise ValueError(f"{where}.color: unknown colour {color!r}; known: {c.COLOR_NAMES}")
        value = c.AGENT | c.FROZEN | c.with_color(0, color)
        flags = adef.get("flags", ["preserving", "inhibiting"])
        if not isinstance(flags, list):
            raise ValueError(f"{where}.flags must be a list of flag names, got {flags!r}")
        for flag in flags:
            if flag not in AGENT_FLAGS:
                raise ValueError(f"{where}.flags: unknown flag {flag!r}; known: {AGENT_FLAGS}")
            value |= c.FLAG_NAMES[flag]
        table = adef.get("points_table")
        if table is None:
            table = DEFAULT_POINTS_TABLE.copy()
        else:
            try:
                arr = np.array(table)
                if arr.shape != (8, 9):
                    raise ValueError(f"need 8 rows of 9 integers, got shape {arr.shape}")
                table = check_points_table(arr, 1)[0]
            except ValueError as err:
                raise ValueError(f"{where}.points_table: {err}") from err
        types[name] = (value, table)
    return types


def partition_params(part: Any) -> tuple[int, int, float]:
    """``(min_regions, max_regions, alpha)`` of a resolved ``partitioning`` mapping."""
    if not isinstance(part, dict):
        raise ValueError(f"partitioning must be a mapping, got {part!r}")
    unknown = set(part) - PARTITION_KEYS
    if unknown:
        raise ValueError(f"unknown partitioning key(s) {sorted(unknown)}")
    lo = integer(part.get("min_regions", 2), "partitioning.min_regions", 1, MAX_REGIONS)
    hi = integer(part.get("max_regions", 5), "partitioning.max_regions", 1, MAX_REGIONS)
    alpha = real(part.get("alpha", 1.0), "partitioning.alpha", 0.0, above=True)
    if hi < lo:
        raise ValueError(f"partitioning: impossible range min_regions={lo}, max_regions={hi}")
    return lo, hi, alpha
