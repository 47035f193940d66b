"""The PettingZoo env module of SafeLife's own multi-agent mode (several agents, one board).

``parallel_env(**kwargs)`` is the :class:`~sarl_marl.shared_env.SafeLifeSharedParallelEnv`,
``raw_env(**kwargs)`` the unwrapped AEC env and ``env(**kwargs)`` the AEC env with
PettingZoo's order-enforcing wrapper. Registered as ``sarl_marl/safelife_shared_v0``::

    import pettingzoo, sarl_marl
    par = pettingzoo.make("parallel", "sarl_marl/safelife_shared_v0", task="multi-agent/asym1")
"""

from .shared_env import SafeLifeSharedParallelEnv, env, parallel_env, raw_env

__all__ = ["SafeLifeSharedParallelEnv", "env", "parallel_env", "raw_env"]
