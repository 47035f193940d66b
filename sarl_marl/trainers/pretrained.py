"""Pretrained safe agents shipped with the package: zero-shot SARL by name.

``--safe-agent prune-still`` (config ``safe_agent="prune-still"``) loads the safe agent
shipped as ``sarl_marl/trainers/pretrained/prune-still.pt``; an existing file path is
always taken as a path first. Each shipped agent is a sarl_marl checkpoint holding only
the safe agent's network and the config it was trained with (``agents.safe``), beside a
``<name>.json`` that says where it came from (the run, its commit and config, the file's
size and SHA-256) and how it plays (its own evaluation on its task's SafeLife v1.0 test
levels, and the run's task-agent evaluations).

:func:`export_safe_agent` writes both from a finished SARL run folder; ``python
tools/ship_safe_agent.py RUN_DIR`` is its command line.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from .checkpoint import load_checkpoint, save_checkpoint

#: where the shipped agents live (package data)
SHIPPED_DIR = Path(__file__).resolve().parent / "pretrained"


def shipped_agents(directory: str | Path | None = None) -> dict[str, Path]:
    """Name -> checkpoint of every shipped safe agent (a ``.pt`` with its ``.json``)."""
    root = Path(directory) if directory is not None else SHIPPED_DIR
    if not root.is_dir():
        return {}
    return {p.stem: p for p in sorted(root.glob("*.pt")) if p.with_suffix(".json").is_file()}


def resolve_safe_agent(spec: str, directory: str | Path | None = None) -> Path:
    """The checkpoint that ``safe_agent`` names: an existing file, else a shipped agent's
    name; ValueError naming both possibilities (and the shipped names) otherwise."""
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"safe_agent must be a checkpoint path or a shipped name, got {spec!r}")
    path = Path(spec)
    if path.is_file():
        return path
    shipped = shipped_agents(directory)
    if spec in shipped:
        return shipped[spec]
    names = ", ".join(shipped) or "none"
    raise ValueError(
        f"safe_agent: {spec!r} is neither a checkpoint file nor a shipped safe agent "
        f"(shipped: {names})"
    )


def describe(name: str, directory: str | Path | None = None) -> dict[str, Any]:
    """The ``<name>.json`` record of a shipped agent."""
    shipped = shipped_agents(directory)
    if name not in shipped:
        raise ValueError(
            f"no shipped safe agent {name!r} (shipped: {', '.join(shipped) or 'none'})"
        )
    return json.loads(shipped[name].with_suffix(".json").read_text())


def file_sha256(path: Path) -> str:
    """The SHA-256 of a file's bytes (hex)."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def export_safe_agent(
    run_dir: str | Path,
    name: str,
    out_dir: str | Path | None = None,
    evaluation: dict[str, Any] | None = None,
) -> Path:
    """Write ``<out_dir>/<name>.pt`` (the final checkpoint's safe agent: network and config
    only) and ``<name>.json`` from a finished sarl-* run folder; returns the ``.pt`` path.

    ``evaluation`` is the safe agent's own evaluation to record (e.g. on its task's v1.0
    levels, as ``tools/ship_safe_agent.py`` computes it). The run must be complete (its
    final checkpoint at ``config.steps``) and must have trained its safe
    agent (not a zero-shot run, whose safe agent is another run's)."""
    from .checkpoint import latest_checkpoint
    from .runner import folder_run_id
    from .sarl import safe_of

    run_dir = Path(run_dir)
    if not name or "/" in name or name.startswith("."):
        raise ValueError(f"name must be a plain file stem, got {name!r}")
    cfg_path = run_dir / "config.json"
    if not cfg_path.is_file():
        raise ValueError(f"{run_dir} is not a run folder (no config.json)")
    config = json.loads(cfg_path.read_text())
    if not str(config.get("method", "")).startswith("sarl-"):
        raise ValueError(f"{run_dir} is a {config.get('method')!r} run: no safe agent to ship")
    if config.get("safe_agent"):
        raise ValueError(f"{run_dir} is a zero-shot run: its safe agent is another run's")
    info_path = run_dir / "run.json"
    run_info = json.loads(info_path.read_text()) if info_path.is_file() else {}
    rid = folder_run_id(run_dir)
    ckpt_path = latest_checkpoint(run_dir, rid)
    ckpt = load_checkpoint(ckpt_path)
    steps = int(ckpt.get("env_steps", -1))
    if steps < int(config["steps"]):
        raise ValueError(f"{run_dir} is unfinished: its last checkpoint is at {steps} of "
                         f"{config['steps']} steps")  # fmt: skip
    safe = safe_of(ckpt, str(ckpt_path))
    out = Path(out_dir) if out_dir is not None else SHIPPED_DIR
    out.mkdir(parents=True, exist_ok=True)
    target = out / f"{name}.pt"
    save_checkpoint(target, {"agents": {"safe": safe}, "config": safe["config"],
                             "env_steps": steps, "run_id": rid})  # fmt: skip
    evaluations = run_dir / "evaluations.json"
    record = {
        "name": name,
        "file": target.name,
        "bytes": target.stat().st_size,
        "sha256": file_sha256(target),
        "use": f"python -m sarl_marl.train --task <task> --method sarl-js --safe-agent {name}",
        "source": {
            "run_id": rid,
            "git_commit": run_info.get("git"),
            "package_version": run_info.get("sarl_marl"),
            "checkpoint": ckpt_path.name,
            "steps": steps,
            "config": config,
        },
        "safe_agent_evaluation": evaluation,
        "run_evaluations": json.loads(evaluations.read_text()) if evaluations.is_file() else None,
    }
    from .logging import write_json_atomic

    write_json_atomic(target.with_suffix(".json"), record)
    return target
