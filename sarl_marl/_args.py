"""Checks of the env constructors' arguments: every env builds a core, which calls these.

A bad argument raises ``ValueError`` naming it and what it accepts; nothing is coerced
(``agents="task"`` is not four agents, ``time_limit=1.5`` is not 1, ``num_envs="2"`` is
not 2, ``side_effects="no"`` is not true).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


def whole(value: Any, what: str, low: int = 0) -> int:
    """An int (a Python or numpy integer, not a bool) ``>= low``."""
    if not isinstance(value, int | np.integer) or isinstance(value, bool | np.bool_):
        raise ValueError(f"{what} must be an integer >= {low}, got {value!r}")
    if value < low:
        raise ValueError(f"{what} must be an integer >= {low}, got {value}")
    return int(value)


def flag(value: Any, what: str) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{what} must be True or False, got {value!r}")
    return bool(value)


def agent_names(agents: Any) -> tuple[str, ...]:
    """A non-empty sequence of distinct, non-empty strings (a string alone is refused)."""
    ok = isinstance(agents, Sequence) and not isinstance(agents, str | bytes)
    names = tuple(agents) if ok else ()
    if not ok or not names or not all(isinstance(a, str) and a for a in names):
        raise ValueError(f"agents must be a list of agent names (strings), got {agents!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"agents must be distinct names, got {agents!r}")
    return names


def deal(value: Any, num_envs: int) -> tuple[int, int]:
    """``(first, of)``: play fixed levels as envs ``first .. first + N - 1`` of ``of``
    (``of`` None: N)."""
    if not isinstance(value, Sequence) or isinstance(value, str | bytes) or len(value) != 2:
        raise ValueError(f"deal must be a pair (first env, number of envs), got {value!r}")
    first = whole(value[0], "deal[0]")
    of = num_envs if value[1] is None else whole(value[1], "deal[1]", 1)
    if first + num_envs > of:
        raise ValueError(f"deal must place {num_envs} envs among {of}, got {tuple(value)}")
    return first, of


def check_core_args(num_envs, agents, time_limit, deal_arg, **flags) -> tuple:
    """``(num_envs, agents, time_limit, (first, of), {flag: bool})``, all checked."""
    n = whole(num_envs, "num_envs", 1)
    return (n, agent_names(agents), whole(time_limit, "time_limit", 1), deal(deal_arg, n),
            {k: flag(v, k) for k, v in flags.items()})  # fmt: skip
