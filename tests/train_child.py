"""``python tests/train_child.py SCENARIOS ARGS``: ``python -m sarl_marl.train ARGS`` on the
fake env, once per scenario, each with a fault injected (for test_run_faults.py).

``SCENARIOS`` is a JSON list of ``[name, kill, sigint]``:

* ``kill`` ``"iterate:N"`` — SIGKILL at the start of the N-th trainer iteration;
  ``"replace:NAME"`` — SIGKILL while saving NAME: its temporary file is written and
  synced, the rename over NAME has not happened; ``""`` — none;
* ``sigint`` ``"N"`` / ``"N,N"`` — one or two SIGINTs (Ctrl-C) during the N-th iteration.

The imports are paid once: each scenario runs in a process forked before any torch
work, with ``--out`` (from ARGS) as its folder, which is then renamed to
``<out>-<name>``; its stderr goes to ``<out>-<name>.err``. Prints a JSON mapping of
name to the scenario's exit code (negative: killed by that signal).
"""

from __future__ import annotations

import json
import os
import signal
import sys
import traceback
import types
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from test_trainers_fake_env import fake_factory  # noqa: E402

from sarl_marl import _atomic, train  # noqa: E402
from sarl_marl.trainers import runner, sarl  # noqa: E402

LEVELS = [0, 1, 2]


def _install_fake_env() -> None:
    create, resume = runner.Run.create.__func__, runner.Run.resume.__func__
    runner.Run.create = classmethod(lambda cls, cfg, *a, **k: create(cls, cfg, fake_factory, LEVELS))
    runner.Run.resume = classmethod(
        lambda cls, path, overrides, *a, **k: resume(cls, path, overrides, fake_factory, LEVELS)
    )


def _install_faults(kill: str, sigint: str) -> None:
    iterate, calls = sarl.Trainer.iterate, [0]

    def faulty_iterate(self):
        calls[0] += 1
        if kill == f"iterate:{calls[0]}":
            os.kill(os.getpid(), signal.SIGKILL)
        for n in sigint.split(",") if sigint else ():
            if int(n) == calls[0]:
                os.kill(os.getpid(), signal.SIGINT)
        return iterate(self)

    sarl.Trainer.iterate = faulty_iterate
    if kill.startswith("replace:"):
        name, real = kill.split(":", 1)[1], os.replace

        def faulty_replace(src, dst, *args, **kwargs):
            if Path(dst).name == name:
                os.kill(os.getpid(), signal.SIGKILL)
            return real(src, dst, *args, **kwargs)

        _atomic.os = types.SimpleNamespace(**{**vars(os), "replace": faulty_replace})


def _scenario(args: list[str], kill: str, sigint: str, err: Path) -> int:
    pid = os.fork()
    if pid == 0:  # the scenario's own process
        fd = os.open(err, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
        os.dup2(fd, 2)
        code = 1
        try:
            _install_faults(kill, sigint)
            code = train.main(args)
        except BaseException:
            traceback.print_exc()
        finally:
            sys.stderr.flush()
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    return -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)


if __name__ == "__main__":
    scenarios, args = json.loads(sys.argv[1]), sys.argv[2:]
    out = Path(args[args.index("--out") + 1])
    _install_fake_env()
    codes = {}
    for name, kill, sigint in scenarios:
        codes[name] = _scenario(args, kill, sigint, out.with_name(f"{out.name}-{name}.err"))
        if out.exists():
            out.rename(out.with_name(f"{out.name}-{name}"))
    print(json.dumps(codes))
