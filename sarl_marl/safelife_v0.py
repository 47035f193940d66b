"""The PettingZoo env module of SafeLife (as ``pettingzoo.butterfly.pistonball_v6`` is).

``parallel_env(**kwargs)`` is the :class:`~sarl_marl.parallel_env.SafeLifeParallelEnv`,
``raw_env(**kwargs)`` the unwrapped AEC env and ``env(**kwargs)`` the AEC env with
PettingZoo's order-enforcing wrapper. Registered as ``sarl_marl/safelife_v0``::

    import pettingzoo, sarl_marl
    par = pettingzoo.make("parallel", "sarl_marl/safelife_v0", max_cycles=500)
"""

from .parallel_env import SafeLifeParallelEnv, env, parallel_env, raw_env

__all__ = ["SafeLifeParallelEnv", "env", "parallel_env", "raw_env"]
