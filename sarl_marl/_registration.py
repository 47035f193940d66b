"""Registration of the envs in PettingZoo's and Gymnasium's registries (idempotent)."""

from __future__ import annotations

#: PettingZoo id of the ParallelEnv / AEC env.
PETTINGZOO_ID = "sarl_marl/safelife_v0"


def register_envs() -> None:
    """Register ``sarl_marl/safelife_v0`` (PettingZoo, when the installed version has a
    registry) and ``sarl_marl/SafeLife-<task>-v0`` (Gymnasium) for every task."""
    from .gym_env import register_gym_envs

    register_gym_envs()
    try:
        from pettingzoo.env_registry import registration as reg
    except ImportError:  # pragma: no cover - PettingZoo versions without a registry
        return
    for kind, entry in (("parallel", "parallel_env"), ("aec", "env")):
        try:
            reg.spec(kind, PETTINGZOO_ID)
        except Exception:  # not registered yet (the error type varies between versions)
            reg.register(kind, PETTINGZOO_ID, entry_point=f"sarl_marl.parallel_env:{entry}")
