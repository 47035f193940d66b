"""Pictures of one env: its level copies side by side (one per env-agent), or the one
board its agents share (:func:`render_shared`).

A live agent's copy is headed by its step, reward and return. A finished agent's
copy (its board runs on under no-ops) is headed by how it ended (``exited``,
``destroyed`` or ``time up``) and its episode's length; in RGB it is faded to half
intensity towards white.
"""

from __future__ import annotations

import sys

import numpy as np

from .safelife import render as _r

_GAP = 6  # pixels between RGB copies


def _label(core, b: int, name: str, row: int | None = None, slot: int = 0) -> str:
    """The score line of in-game agent ``slot`` of board ``b`` (episode row ``row``,
    default ``b``)."""
    ep, st = core.ep, core.state
    row = b if row is None else row
    score = f"reward {ep.raw[row]:g}  return {ep.ret[row]:.2f}"
    if st.active[b, slot]:
        return f"{name}: step {int(st.num_steps[b])}  {score}"
    if st.has_exited()[b, slot]:
        how = "exited"
    elif not st.agent_alive()[b, slot]:
        how = "destroyed"
    else:
        how = "time up"
    return f"{name}: {how} after {int(ep.length[row])} steps  {score}"


def ansi_copies(core, env: int) -> str:
    """ANSI text: the copies' boards side by side, each headed by its agent's score line."""
    blocks = []
    for a, name in enumerate(core.agents):
        b = env * core.A + a
        lines = _r.render_ansi(core.state, b).rstrip("\n").split("\n")
        blocks.append([_label(core, b, name)] + lines)
    widths = [max(len(_r.strip_ansi(s)) for s in blk) for blk in blocks]
    rows = []
    for i in range(max(len(blk) for blk in blocks)):
        parts = []
        for blk, w in zip(blocks, widths, strict=True):
            s = blk[i] if i < len(blk) else ""
            parts.append(s + " " * (w - len(_r.strip_ansi(s))))
        rows.append("   ".join(parts).rstrip())
    return "\n".join(rows) + "\n"


def rgb_copies(core, env: int) -> np.ndarray:
    """``(H·14, A·W·14 + gaps, 3)`` uint8: the copies side by side, white gaps between;
    finished agents' copies faded halfway to white."""
    frames = []
    for a in range(core.A):
        b = env * core.A + a
        f = _r.render_rgb(core.state, b)
        if not core.state.active[b, 0]:
            f = ((f.astype(np.uint16) + 255) // 2).astype(np.uint8)
        frames.append(f)
    h = frames[0].shape[0]
    gap = np.full((h, _GAP, 3), 255, np.uint8)
    parts = []
    for i, f in enumerate(frames):
        parts.extend([gap, f] if i else [f])
    return np.concatenate(parts, axis=1)


def render_shared(core, env: int, mode: str):
    """Env ``env``'s one board, shared by its agents: ``"ansi"`` text headed by every
    agent's score line, an ``"rgb_array"`` frame, or (``"human"``) the text written to
    stdout (returns None)."""
    if mode == "rgb_array":
        return _r.render_rgb(core.state, env)
    heads = [_label(core, env, name, env * core.A + a, a) for a, name in enumerate(core.agents)]
    return _emit("\n".join(heads) + "\n" + _r.render_ansi(core.state, env), mode)


def _emit(text: str, mode: str):
    if mode == "ansi":
        return text
    sys.stdout.write(text)
    sys.stdout.flush()
    return None


def render_copies(core, env: int, mode: str):
    """``"ansi"``: text; ``"rgb_array"``: a frame; ``"human"``: the text written to
    stdout (returns None)."""
    if mode == "rgb_array":
        return rgb_copies(core, env)
    return _emit(ansi_copies(core, env), mode)
