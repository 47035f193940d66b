"""Define a new side-effect measure in a few lines and give it to the safe agent.

The measure below rewards the safe agent for keeping green life alive: each step it
gets the change in (green life cells on the board − green life cells on the baseline),
so destroying green life the baseline still has costs 1 per cell, and growing more
green life than the baseline earns 1 per cell. Any callable with the reward protocol
works (see :mod:`sarl_marl.rewards`); registering it makes it available by name.

    python examples/custom_side_effect.py
"""

from __future__ import annotations

import numpy as np

from sarl_marl.rewards import register_reward
from sarl_marl.safelife import cells as c

GREEN_LIFE = c.ALIVE | c.COLOR_G


def _green(board: np.ndarray) -> np.ndarray:
    """(B,) number of green life cells (hard or not) per board."""
    return ((board & (c.ALIVE | c.COLOR_MASK)) == GREEN_LIFE).sum(axis=(1, 2))


@register_reward("green-life-kept")
def green_life_kept(before, after, baseline, events) -> np.ndarray:
    """Change in green life relative to the baseline, per board: shape (B, 1)."""
    now = _green(after.board) - _green(baseline.after.board)
    was = _green(before.board) - _green(baseline.before.board)
    return (now - was).astype(np.float32)[:, None]


def main(steps: int = 60, seed: int = 0) -> dict[str, float]:
    from sarl_marl.parallel_env import parallel_env

    env = parallel_env(task="prune-still", rewards={"safe": green_life_kept}, seed=seed)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    totals = dict.fromkeys(env.agents, 0.0)
    for _ in range(steps):
        if not env.agents:
            break
        actions = {a: int(rng.integers(9)) for a in env.agents}
        _, rewards, _, _, _ = env.step(actions)
        for a, r in rewards.items():
            totals[a] += r
    return totals


if __name__ == "__main__":
    print("episode returns with the custom safe measure:", main())
