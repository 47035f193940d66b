"""Registration in Gymnasium's and PettingZoo's registries, done by ``import sarl_marl``.

``import sarl_marl`` calls :func:`install`: it registers at once in whichever of
``gymnasium`` and ``pettingzoo`` is already imported, and registers in the others right
after their own import finishes (a post-import hook on ``sys.meta_path``, removed once
both are done). So ``import sarl_marl, gymnasium`` and ``import gymnasium, sarl_marl``
both make ``gymnasium.make("sarl_marl/SafeLife-prune-still-v0")`` work, while ``import
sarl_marl.safelife`` still imports neither library (nor torch, nor the env modules).

This module imports nothing from sarl_marl: the registries hold ``"module:attr"``
strings, resolved only when an env is made.
"""

from __future__ import annotations

import importlib.abc
import sys

#: PettingZoo id of the ParallelEnv / AEC env.
PETTINGZOO_ID = "sarl_marl/safelife_v0"
#: PettingZoo id of SafeLife's own multi-agent mode (several agents on one board).
PETTINGZOO_SHARED_ID = "sarl_marl/safelife_shared_v0"

#: SafeLife's tasks (the v1.0 benchmark families): Gymnasium ids
#: ``sarl_marl/SafeLife-<task>-v0``.
TASKS = (
    "append-still", "prune-still", "append-dynamic", "prune-dynamic",
    "append-spawn", "prune-spawn", "navigation", "prune-still-hard",
)  # fmt: skip


def gym_id(task: str) -> str:
    """The Gymnasium id of ``task``."""
    return f"sarl_marl/SafeLife-{task}-v0"


def register_gymnasium() -> None:
    """Register ``sarl_marl/SafeLife-<task>-v0`` for every task (idempotent)."""
    import gymnasium

    for task in TASKS:
        if gym_id(task) not in gymnasium.registry:
            gymnasium.register(
                gym_id(task), entry_point="sarl_marl.gym_env:SafeLifeGymEnv",
                kwargs={"task": task}, max_episode_steps=None,
            )  # fmt: skip


def register_pettingzoo() -> None:
    """Register ``sarl_marl/safelife_v0`` and ``sarl_marl/safelife_shared_v0`` as parallel
    and AEC envs (idempotent)."""
    from pettingzoo.env_registry import registration as reg
    from pettingzoo.env_registry.exceptions import PettingZooRegistryError

    for env_id, module in ((PETTINGZOO_ID, "safelife_v0"),
                           (PETTINGZOO_SHARED_ID, "safelife_shared_v0")):  # fmt: skip
        for kind, entry in (("parallel", "parallel_env"), ("aec", "env")):
            try:
                reg.spec(kind, env_id)  # the registry normalises ids (safelife-v0)
            except PettingZooRegistryError:
                reg.register(kind, env_id, entry_point=f"sarl_marl.{module}:{entry}")


def register_envs() -> None:
    """Register in both registries now (imports gymnasium and pettingzoo)."""
    register_gymnasium()
    register_pettingzoo()


_REGISTRARS = {"gymnasium": register_gymnasium, "pettingzoo": register_pettingzoo}


class _RegisterAfterImport(importlib.abc.MetaPathFinder):
    """Finds nothing itself: wraps the loader of ``gymnasium`` / ``pettingzoo`` so that
    the registrar runs once that package's ``__init__`` has finished."""

    def __init__(self, pending: dict) -> None:
        self.pending = pending

    def find_spec(self, name, path=None, target=None):
        if name not in self.pending:
            return None
        for finder in sys.meta_path:
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(name, path, target)
            if spec is not None:
                break
        else:
            return None
        if spec.loader is not None and hasattr(spec.loader, "exec_module"):
            spec.loader = _ThenRegister(spec.loader, self.pending.pop(name))
        if not self.pending and self in sys.meta_path:
            sys.meta_path.remove(self)
        return spec


class _ThenRegister(importlib.abc.Loader):
    """A loader that runs ``loader``, then ``registrar`` (other attributes delegate)."""

    def __init__(self, loader, registrar) -> None:
        self._loader, self._registrar = loader, registrar

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module) -> None:
        self._loader.exec_module(module)
        self._registrar()

    def __getattr__(self, name):
        return getattr(self._loader, name)


def install() -> None:
    """Register now where the library is imported, else right after its import."""
    pending = {}
    for name, registrar in _REGISTRARS.items():
        if name in sys.modules:
            registrar()
        else:
            pending[name] = registrar
    if pending and not any(isinstance(f, _RegisterAfterImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _RegisterAfterImport(pending))
