"""Play a SafeLife level in the terminal: ``python -m sarl_marl.play TASK_OR_FILE``.

Like SafeLife's ``safelife play``: the whole board in ANSI colour, a score line, one key
per action. Use it to understand a task or to check levels by hand.

Keys: ``w a s d`` or the arrow keys move (up, left, down, right); ``i j k l`` toggle
(up, left, down, right); space or ``.`` waits (no-op); ``r`` restarts the level (same
seed); ``n`` goes to the next level; ``q`` (or Ctrl-C / Ctrl-D) quits. A legend of the
board's symbols is shown under it.
"""

from __future__ import annotations

import argparse
import os
import select
import sys

from .gym_env import SafeLifeGymEnv

KEYS = {
    " ": 0, ".": 0,
    "w": 1, "d": 2, "s": 3, "a": 4,
    "i": 5, "l": 6, "k": 7, "j": 8,
    "\x1b[A": 1, "\x1b[C": 2, "\x1b[B": 3, "\x1b[D": 4,
}  # fmt: skip
HELP = "keys: wasd/arrows move, ijkl toggle, space wait, r restart, n next level, q quit"
LEGEND = ("symbols: ⋀>⋁< you (facing)  X exit (red: open)  z life  Z hard life  # wall  "
          "% crate  T tree  & plant  s/S spawner  . goal  = ice  ! parasite  @ weed  "
          "+ fountain; colours: red/green/blue/...; goals are the coloured background")  # fmt: skip
CLEAR = "\x1b[H\x1b[2J"


class KeyReader:
    """Single key presses from a file descriptor (raw mode when it is a terminal)."""

    def __init__(self, fd: int) -> None:
        self.fd = fd
        self._saved = None

    def __enter__(self) -> KeyReader:
        if os.isatty(self.fd):
            import termios
            import tty

            self._saved = termios.tcgetattr(self.fd)
            tty.setcbreak(self.fd)
        return self

    def __exit__(self, *exc) -> None:
        if self._saved is not None:
            import termios

            termios.tcsetattr(self.fd, termios.TCSADRAIN, self._saved)

    def key(self) -> str:
        """The next key ("" at end of input); arrow keys come back as escape sequences, a
        lone Esc as "\x1b" (it does not wait for, and so swallow, the next key)."""
        ch = os.read(self.fd, 1).decode(errors="replace")
        if ch != "\x1b" or not self._more():
            return ch
        seq = ch + os.read(self.fd, 1).decode(errors="replace")
        if seq == "\x1b[" and self._more():
            seq += os.read(self.fd, 1).decode(errors="replace")
        return seq

    def _more(self, timeout: float = 0.05) -> bool:
        """Whether another byte of an escape sequence arrives right away."""
        return bool(select.select([self.fd], [], [], timeout)[0])


def status_line(env: SafeLifeGymEnv, info: dict, ended: str | None) -> str:
    """Level, step, points, reward so far, exit requirement and the episode state."""
    st = env.game_state
    name = os.path.basename(st.levels[0].name) or "level"
    exit_open = "open" if _exit_open(st) else "closed"
    line = (f"{name}  step {int(st.num_steps[0])}  points {int(st.points[0, 0])}  "
            f"reward {info['reward']:g}/{info['reward_possible']:g}  "
            f"needed {int(st.required[0, 0])}  exit {exit_open}")  # fmt: skip
    if ended:
        line += f"  -- {ended}: r restart, n next level, q quit"
    return line


def _exit_open(st) -> bool:
    from .safelife import cells as c

    locs = st.exit_locs[0, : st.n_exits[0]]
    return bool(len(locs)) and bool((st.board[0, locs[:, 0], locs[:, 1]] & c.COLOR_R).any())


def draw(env: SafeLifeGymEnv, info: dict, ended: str | None, out) -> None:
    from .safelife.render import render_ansi

    board = render_ansi(env.game_state, 0)
    out.write(CLEAR + board + status_line(env, info, ended) + "\n" + HELP + "\n" + LEGEND + "\n")
    out.flush()


def play(task, seed: int | None = None, fd: int | None = None, out=None) -> int:
    """Run the interactive loop until ``q`` or end of input. Returns the exit status."""
    out = sys.stdout if out is None else out
    fd = sys.stdin.fileno() if fd is None else fd
    env = SafeLifeGymEnv(task=task, seed=seed, side_effects=True, render_mode="ansi")
    _, info = env.reset(seed=seed)
    with KeyReader(fd) as keys:
        try:
            _loop(env, info, keys, out)
        except KeyboardInterrupt:  # Ctrl-C in a terminal raises SIGINT, at any point
            pass
    out.write("bye\n")
    out.flush()
    return 0


def _loop(env: SafeLifeGymEnv, info: dict, keys: KeyReader, out) -> None:
    ended = None
    draw(env, info, ended, out)
    while True:
        key = keys.key()
        if key in ("", "q", "\x03", "\x04"):
            return
        if key == "r":
            _, info = env.restart()
            ended = None
        elif key == "n":
            _, info = env.reset()
            ended = None
        elif key in KEYS and ended is None:
            _, _, term, trunc, info = env.step(KEYS[key])
            if term or trunc:
                ended = _summary(term, info)
        else:
            continue
        draw(env, info, ended, out)


def _summary(terminated: bool, info: dict) -> str:
    what = "exited" if info.get("success") else ("done" if terminated else "time up")
    se = info.get("side_effect", float("nan"))
    return (f"{what}: reward {info['reward']:g} ({100 * info['performance_ratio']:.0f}%), "
            f"side effect {se:.3f}, score {info['score']:.1f}")  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m sarl_marl.play", description=__doc__.split("\n")[0]
    )
    ap.add_argument("task", help="task name, SafeLife .npz level file or folder of them")
    ap.add_argument("--seed", type=int, default=None, help="level-stream seed")
    args = ap.parse_args(argv)
    try:
        return play(args.task, args.seed)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
