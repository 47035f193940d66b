"""SafeLife 1.2.2 re-implemented: exact, batched over boards, numpy + numba only.

Layout (state is data, behaviour is functions of it):

* :mod:`.cells` — bit flags, named cell types, colours, ``cell_name``;
* :mod:`.physics` — the automaton, batched (``advance``), with one RNG per board;
* :mod:`.engine` — :class:`~.engine.GameState` and ``init_state`` / ``step`` /
  ``reset_boards``: actions, board update, exits, points, rewards, done flags;
* :mod:`.observe`, :mod:`.render` — egocentric observations; ANSI and RGB views;
* :mod:`.level` — SafeLife ``.npz`` level files; :mod:`.level_sets`, :mod:`.procgen`
  — level sources and procedural generation;
* :mod:`.side_effects`, :mod:`.impact` — SafeLife's side-effect metrics;
* :mod:`._cache` — the on-disk caches (numba's machine code, the level sets), keyed by
  the source code that fills them.

Quick use::

    from sarl_marl.safelife import engine, load_levels
    from sarl_marl.safelife.observe import observe
    levels = load_levels("safelife-v1.0/prune-still.npz")
    state = engine.init_state(levels[:8], seeds=range(8))
    events = engine.step(state, actions)          # actions: (B, A) ints in 0..8
    obs = observe(state)                          # (B, A, 25, 25, 15) uint8
"""

from ._cache import install_numba_cache

install_numba_cache()  # before any module below defines a cached numba function

from .level import Level, load_levels, save_level, save_levels  # noqa: E402
from .observe import DEFAULT_CHANNELS, TRAINING_CHANNELS  # noqa: E402

__all__ = [
    "DEFAULT_CHANNELS",
    "TRAINING_CHANNELS",
    "Level",
    "load_levels",
    "save_level",
    "save_levels",
]
