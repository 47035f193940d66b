"""Side-by-side pictures of one env's level copies (one per env-agent)."""

from __future__ import annotations

import numpy as np

from .safelife import render as _r

_GAP = 6  # pixels between RGB copies


def _label(core, b: int, name: str) -> str:
    ep = core.ep
    return (
        f"{name}: step {int(core.state.num_steps[b])}  reward {ep.raw[b]:g}  return {ep.ret[b]:.2f}"
    )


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
    """``(H·14, A·W·14 + gaps, 3)`` uint8: the copies side by side, white gaps between."""
    frames = [_r.render_rgb(core.state, env * core.A + a) for a in range(core.A)]
    h = frames[0].shape[0]
    gap = np.full((h, _GAP, 3), 255, np.uint8)
    parts = []
    for i, f in enumerate(frames):
        parts.extend([gap, f] if i else [f])
    return np.concatenate(parts, axis=1)


def render_copies(core, env: int, mode: str):
    return ansi_copies(core, env) if mode == "ansi" else rgb_copies(core, env)
