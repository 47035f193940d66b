"""``python -m sarl_marl.play``: driven by a scripted key sequence through a pseudo-terminal."""

from __future__ import annotations

import os
import pty
import re
import select
import subprocess
import sys
import time

import numpy as np
import pytest

from sarl_marl.safelife import cells as c
from sarl_marl.safelife.level import Level, save_levels

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="needs a pseudo-terminal")
ANSI = re.compile(r"\x1b\[[0-9;]*[A-Za-z]")


def _level(name: str, exit_col: int) -> Level:
    board = np.zeros((5, 7), np.uint16)
    board[2, 1] = c.PLAYER_AGENT
    board[2, exit_col] = c.LEVEL_EXIT
    board[0, 3] = c.LIFE
    return Level(board, np.zeros_like(board), [(2, 1)], min_performance=0.0, name=name)


def _read_until(fd: int, pattern: str, timeout: float = 30.0) -> str:
    buf = ""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        ready, _, _ = select.select([fd], [], [], 0.2)
        if ready:
            try:
                chunk = os.read(fd, 65536).decode(errors="replace")
            except OSError:
                break
            buf += chunk
            if re.search(pattern, ANSI.sub("", buf)):
                return ANSI.sub("", buf)
    raise AssertionError(f"{pattern!r} not seen; output was:\n{ANSI.sub('', buf)[-2000:]}")


def test_play_scripted_keys(tmp_path):
    path = save_levels([_level("one", 4), _level("two", 5)], tmp_path / "corridors.npz")
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "sarl_marl.play", str(path), "--seed", "0"],
                            stdin=slave, stdout=slave, stderr=slave, close_fds=True)  # fmt: skip
    os.close(slave)
    try:
        first = _read_until(master, r"keys: wasd")
        assert "one  step 0  points 0" in first and "exit open" in first
        os.write(master, b"\x1b[C")  # arrow right = move right
        assert "step 1" in _read_until(master, r"step 1 ")
        os.write(master, b"k")  # toggle down: creates life below the agent
        _read_until(master, r"step 2 ")
        os.write(master, b"dd")  # two more moves right: onto the exit
        text = _read_until(master, r"exited: reward 1 ")
        assert "score" in text and "side effect" in text
        os.write(master, b"d")  # ignored after the end
        os.write(master, b"r")  # restart: same level from step 0
        assert "one  step 0  points 0" in _read_until(master, r"one  step 0 ")
        os.write(master, b"n")  # next level
        assert "two  step 0" in _read_until(master, r"two  step 0 ")
        os.write(master, b" ")  # wait
        _read_until(master, r"two  step 1 ")
        os.write(master, b"q")
        _read_until(master, r"bye")
        assert proc.wait(timeout=30) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)


def test_play_bad_level_path():
    res = subprocess.run([sys.executable, "-m", "sarl_marl.play", "/no/such/file.npz"],
                         capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=60)  # fmt: skip
    assert res.returncode == 2 and "no such file" in res.stderr


def test_play_lone_escape_keeps_the_next_key_and_ctrl_c_quits_cleanly(tmp_path):
    path = save_levels([_level("one", 4)], tmp_path / "corridor.npz")
    master, slave = pty.openpty()
    def controlling_terminal():  # as in a real terminal: Ctrl-C sends SIGINT to the game
        import fcntl
        import signal
        import termios

        # a test run started in the background (`cmd &` in a script) inherits SIGINT
        # ignored; a terminal user's game does not
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.setsid()
        fcntl.ioctl(0, termios.TIOCSCTTY, 0)

    proc = subprocess.Popen([sys.executable, "-m", "sarl_marl.play", str(path), "--seed", "0"],
                            stdin=slave, stdout=slave, stderr=slave, close_fds=True,
                            preexec_fn=controlling_terminal)  # fmt: skip
    os.close(slave)
    try:
        first = _read_until(master, r"keys: wasd")
        assert "symbols:" in first and "X exit" in first  # the legend
        os.write(master, b"\x1b")  # a lone Esc (ignored) ...
        time.sleep(0.5)
        os.write(master, b"d")  # ... does not swallow the next key
        assert "one  step 1" in _read_until(master, r"one  step 1 ")
        os.write(master, b"\x03")  # Ctrl-C: SIGINT from the terminal
        # a clean exit, not a KeyboardInterrupt (which would end with -SIGINT, or 1 with a
        # traceback); the last output may be lost once the game closes its terminal, so
        # the exit status is the check
        assert proc.wait(timeout=60) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
        os.close(master)
