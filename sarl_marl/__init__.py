"""sarl_marl: an exact, batched SafeLife 1.2.2, its PettingZoo env and SARL co-training.

``import sarl_marl`` registers the envs (``sarl_marl._registration``): Gymnasium ids
``sarl_marl/SafeLife-<task>-v0`` and the PettingZoo ids ``sarl_marl/safelife_v0`` and
``sarl_marl/safelife_shared_v0`` (SafeLife's multi-agent mode, agents on one board), so
that ``gymnasium.make(...)`` and ``pettingzoo.make("parallel", ...)`` work after it.
Registering imports neither torch nor the env modules; ``import sarl_marl.safelife``
stays numpy + numba only.

Submodules and classes are imported on first use:

* ``sarl_marl.safelife_v0``: the PettingZoo env module (``parallel_env()``, ``env()``,
  ``raw_env()``), as ``pettingzoo.butterfly.pistonball_v6`` is;
  ``sarl_marl.safelife_shared_v0`` the same for the shared board;
* ``sarl_marl.parallel_env`` is always the **module** :mod:`sarl_marl.parallel_env`
  (its factory function is ``sarl_marl.parallel_env.parallel_env``), whatever the
  import order;
* ``SafeLifeParallelEnv``, ``SafeLifeVectorEnv``, ``SafeLifeGymEnv``,
  ``SafeLifeSharedParallelEnv``, ``SafeLifeSharedVectorEnv``;
* ``register_envs()``: register in both registries now (idempotent).
"""

from __future__ import annotations

import importlib

from . import _registration

__version__ = "0.1.0"

_CLASSES = {
    "SafeLifeParallelEnv": "sarl_marl.parallel_env",
    "SafeLifeVectorEnv": "sarl_marl.vector",
    "SafeLifeGymEnv": "sarl_marl.gym_env",
    "SafeLifeSharedParallelEnv": "sarl_marl.shared_env",
    "SafeLifeSharedVectorEnv": "sarl_marl.shared_env",
}
_MODULES = ("parallel_env", "safelife_v0", "safelife_shared_v0")
register_envs = _registration.register_envs

__all__ = [*_CLASSES, *_MODULES, "register_envs", "__version__"]


def __getattr__(name: str):
    if name in _CLASSES:
        value = getattr(importlib.import_module(_CLASSES[name]), name)
    elif name in _MODULES:
        value = importlib.import_module(f"sarl_marl.{name}")
    else:
        raise AttributeError(f"module 'sarl_marl' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))


_registration.install()
