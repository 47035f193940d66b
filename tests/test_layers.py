"""Layers point one way: the engine (``sarl_marl.safelife``) imports no env or trainer stack.

A fresh interpreter imports every module of the engine package, found by walking it
(``pkgutil.walk_packages``, not a hand-kept list), and then requires that neither
torch, pettingzoo nor gymnasium entered ``sys.modules``. They are installed (hard
dependencies of the package), so an import of any of them anywhere in the engine,
direct or through a third-party module (POT's backends import torch), shows up here.
Blocking their import instead would not do: POT catches the ImportError and carries on.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FORBIDDEN = ("torch", "pettingzoo", "gymnasium")

_WALK = """
import importlib, json, pkgutil, sys

def fail(name):
    raise ImportError(f"cannot import {name}")

import sarl_marl.safelife as pkg
names = [m.name for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + ".", onerror=fail)]
for name in names:
    importlib.import_module(name)
top = {m.partition(".")[0] for m in sys.modules}
print(json.dumps({"modules": names, "loaded": sorted(top & set(json.loads(sys.argv[1])))}))
"""


def walk_engine(forbidden=FORBIDDEN) -> dict:
    """Import every engine module in a fresh interpreter; what it imported of ``forbidden``."""
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])
    )
    out = subprocess.run([sys.executable, "-c", _WALK, json.dumps(list(forbidden))],
                         capture_output=True, text=True, env=env, check=True)  # fmt: skip
    return json.loads(out.stdout)


def test_engine_modules_import_without_torch_or_pettingzoo():
    for name in FORBIDDEN:  # else the check below would pass by their absence
        assert importlib.util.find_spec(name) is not None, f"{name} is not installed"
    result = walk_engine()
    modules = set(result["modules"])
    on_disk = {
        "sarl_marl." + ".".join(p.relative_to(REPO / "sarl_marl").with_suffix("").parts)
        for p in (REPO / "sarl_marl" / "safelife").rglob("*.py")
    }
    on_disk = {m.removesuffix(".__init__") for m in on_disk} - {"sarl_marl.safelife"}
    assert modules == on_disk, f"walk missed {sorted(on_disk - modules)}"
    assert result["loaded"] == [], f"the engine imported {result['loaded']}"
