"""Chosen frames of an episode GIF (``python -m sarl_marl.evaluate --gif``) as one PNG.

    python tools/gif_frames.py episode.gif sheet.png --frames 0 20 100 299 [--cols 3]

The frames are laid out left to right, ``--cols`` per row (default: all in one row), so
that an episode can be read at a glance in a results folder or an issue, where a GIF
would be large. Frame indices are 0-based; one past the GIF's last frame is an error.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from PIL import Image


def contact_sheet(gif: Path, frames: list[int], cols: int | None = None) -> Image.Image:
    """The ``frames`` of ``gif``, ``cols`` per row, on a white sheet."""
    if not frames:
        raise ValueError("no frames asked for")
    with Image.open(gif) as im:
        n = getattr(im, "n_frames", 1)
        bad = [f for f in frames if not 0 <= f < n]
        if bad:
            raise ValueError(f"{gif} has frames 0..{n - 1}; asked for {bad}")
        shots = []
        for f in frames:
            im.seek(f)
            shots.append(im.convert("RGB"))
    cols = min(cols or len(shots), len(shots))
    if cols < 1:
        raise ValueError(f"--cols must be at least 1, got {cols}")
    w, h = shots[0].size
    sheet = Image.new("RGB", (w * cols, h * math.ceil(len(shots) / cols)), "white")
    for k, shot in enumerate(shots):
        sheet.paste(shot, ((k % cols) * w, (k // cols) * h))
    return sheet


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("gif", type=Path)
    ap.add_argument("out", type=Path, help="the PNG to write")
    ap.add_argument("--frames", type=int, nargs="+", required=True)
    ap.add_argument("--cols", type=int, default=None)
    args = ap.parse_args(argv)
    try:
        sheet = contact_sheet(args.gif, args.frames, args.cols)
    except (OSError, ValueError) as exc:
        print(f"gif_frames: {exc}", file=sys.stderr)
        return 2
    tmp = args.out.with_name(args.out.name + ".tmp")
    sheet.save(tmp, format="PNG")
    tmp.replace(args.out)  # never a half-written sheet
    print(f"wrote {args.out}: frames {args.frames} of {args.gif}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
