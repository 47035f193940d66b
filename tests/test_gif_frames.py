"""tools/gif_frames.py: chosen frames of a GIF laid out as one PNG."""

import sys
from pathlib import Path

import pytest
from PIL import Image

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import gif_frames  # noqa: E402


def _gif(path: Path, n: int = 4) -> Path:
    # frame k is a 6x4 image of grey level 40k, so each frame can be told apart
    frames = [Image.new("RGB", (6, 4), (40 * k, 40 * k, 40 * k)) for k in range(n)]
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=100)
    return path


def test_sheet_lays_the_chosen_frames_out_in_rows(tmp_path):
    gif = _gif(tmp_path / "e.gif")
    out = tmp_path / "s.png"
    assert gif_frames.main([str(gif), str(out), "--frames", "3", "0", "2", "--cols", "2"]) == 0
    sheet = Image.open(out).convert("RGB")
    assert sheet.size == (12, 8)  # 2 columns, 2 rows
    assert sheet.getpixel((1, 1)) == (120, 120, 120)  # frame 3 first
    assert sheet.getpixel((7, 1)) == (0, 0, 0)  # then frame 0
    assert sheet.getpixel((1, 5)) == (80, 80, 80)  # frame 2 on the second row
    assert sheet.getpixel((7, 5)) == (255, 255, 255)  # the empty cell stays white
    assert not list(tmp_path.glob("*.tmp"))


def test_frames_outside_the_gif_are_refused_and_nothing_is_written(tmp_path, capsys):
    gif = _gif(tmp_path / "e.gif")
    out = tmp_path / "s.png"
    assert gif_frames.main([str(gif), str(out), "--frames", "1", "4"]) == 2
    assert "has frames 0..3; asked for [4]" in capsys.readouterr().err
    assert not out.exists()
    with pytest.raises(ValueError, match="--cols must be at least 1"):
        gif_frames.contact_sheet(gif, [0], cols=-1)
    assert gif_frames.main([str(tmp_path / "missing.gif"), str(out), "--frames", "0"]) == 2
