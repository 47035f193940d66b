"""sarl_marl: an exact, batched SafeLife 1.2.2, its PettingZoo env and SARL co-training.

The env classes are imported on first use (``sarl_marl.SafeLifeParallelEnv``), so that
``import sarl_marl.safelife`` stays numpy + numba only. Importing an env module, or
calling :func:`register_envs`, registers ``sarl_marl/safelife_v0`` in PettingZoo's
registry and ``sarl_marl/SafeLife-<task>-v0`` in Gymnasium's.
"""

from __future__ import annotations

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "SafeLifeParallelEnv": "sarl_marl.parallel_env",
    "parallel_env": "sarl_marl.parallel_env",
    "env": "sarl_marl.parallel_env",
    "SafeLifeVectorEnv": "sarl_marl.vector",
    "SafeLifeGymEnv": "sarl_marl.gym_env",
    "register_envs": "sarl_marl._registration",
}

__all__ = [*_EXPORTS, "__version__"]


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sarl_marl' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_EXPORTS))
