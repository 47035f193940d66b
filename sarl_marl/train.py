"""``python -m sarl_marl.train``: train a task agent with PPO, the reward-penalty
baseline, PPO-Lagrangian, AUP or SARL co-training. Wiring only: every option is a field of
:class:`sarl_marl.trainers.config.TrainConfig` (its docstrings are the help texts).

With no arguments it runs the short default job: SARL-JS on prune-still, writing
logs, champion checkpoints and a plot to runs/prune-still-sarl-js-s0/.
Precedence: defaults < ``--config FILE`` (YAML/JSON) < command-line options. With
``--resume`` the run's own config is used and only the options given here change it.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

import yaml

from sarl_marl.trainers.config import (
    COST_CRITICS,
    DEVICES,
    LAGRANGE_UPDATES,
    METHODS,
    PRECISIONS,
    TrainConfig,
    field_docs,
    field_type,
    load_config_file,
)

CHOICES = {"method": METHODS, "precision": PRECISIONS, "device": DEVICES,
           "lagrange_update": LAGRANGE_UPDATES, "cost_critic": COST_CRITICS}  # fmt: skip


def bool_arg(text: str) -> bool:
    """An argparse type for true/false options: 1/true/yes/on or 0/false/no/off, else an error."""
    low = text.lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def _int(text: str) -> int:
    """An integer, also written as 2e5 or 200_000 (a whole number either way)."""
    try:
        return int(text.replace("_", ""))
    except ValueError:
        pass
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if not value.is_integer():
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}")
    return int(value)


def _optional(kind):
    def parse(text: str):
        return None if text.lower() == "none" else kind(text)

    parse.__name__ = kind.__name__
    return parse


def build_parser() -> argparse.ArgumentParser:
    from sarl_marl.safelife.procgen.config import CONFIG_NAMES

    parser = argparse.ArgumentParser(
        prog="python -m sarl_marl.train",
        description=__doc__.split("\n\n")[0].replace("``", ""),
        epilog=f"tasks: {', '.join(CONFIG_NAMES)}. methods: {', '.join(METHODS)}.",
    )
    parser.add_argument("--config", metavar="FILE", default=argparse.SUPPRESS,
                        help="YAML or JSON file of config fields (unknown keys are errors)")  # fmt: skip
    docs = field_docs()
    for f in dataclasses.fields(TrainConfig):
        kind = field_type(f.name)
        optional = "None" in str(f.type)
        parse = {bool: bool_arg, int: _int}.get(kind, kind)
        text = docs.get(f.name, "").replace("``", "")
        kwargs = dict(type=_optional(parse) if optional else parse, default=argparse.SUPPRESS,
                      help=f"{text} (default: {f.default})")  # fmt: skip
        if f.name in CHOICES:
            kwargs["choices"] = CHOICES[f.name]
        flags = ["--" + f.name.replace("_", "-")]
        if f.name == "impact_baseline":  # the name for the baseline method's penalty
            flags.append("--penalty-baseline")
            kwargs["help"] += " (alias: --penalty-baseline)"
        parser.add_argument(*flags, dest=f.name, **kwargs)
    return parser


def config_from_args(argv=None) -> tuple[TrainConfig, dict]:
    """(config, the options given explicitly) from the command line."""
    parser = build_parser()
    args = vars(parser.parse_args(argv))
    data: dict = {}
    try:
        if "config" in args:
            path = args.pop("config")
            try:
                data.update(load_config_file(path))
            except (OSError, UnicodeError, yaml.YAMLError, RecursionError) as exc:
                raise ValueError(f"--config {path}: cannot read it ({_first_line(exc)})") from exc
        data.update(args)
        return TrainConfig.from_dict(data), args
    except ValueError as exc:  # one line, without the long usage block
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None


def _first_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__


def main(argv=None) -> int:
    """Exit codes: 0 done, 2 bad input or an unusable output folder (one ``error:`` line),
    130 stopped by Ctrl-C (one line: where the checkpoint is, how to continue)."""
    cfg, given = config_from_args(argv)
    from sarl_marl.trainers.runner import Interrupted, Run

    try:
        if cfg.resume:
            run = Run.resume(cfg.resume, {k: v for k, v in given.items() if k != "resume"})
        else:
            run = Run.create(cfg)
        result = run.train()
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # disk full, read-only folder, ... while writing the run
        where = f" ({exc.filename})" if exc.filename else ""
        print(f"error: cannot write the run: {exc.strerror or exc}{where}", file=sys.stderr)
        return 2
    except Interrupted as exc:
        out = exc.checkpoint.parent
        print(f"interrupted at step {exc.step:,}: checkpoint saved to {exc.checkpoint}; "
              f"continue with --resume {out}", file=sys.stderr)  # fmt: skip
        return 130
    except KeyboardInterrupt:
        print("interrupted at once (second Ctrl-C): the run continues from its last "
              "checkpoint with --resume", file=sys.stderr)  # fmt: skip
        return 130
    print(run.summary(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
