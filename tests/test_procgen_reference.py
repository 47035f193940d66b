"""Our generator against SafeLife 1.2.2's (black box, subprocess): mean level statistics.

A small version of ``benchmarks/procgen_stats.py``: 30 levels per side (append-dynamic
behind ``slow``),
fixed seeds (so the test is deterministic), the main means within 20 % / 1.5 cells.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

STATS = Path(__file__).resolve().parents[1] / "benchmarks" / "procgen_stats.py"


def _stats_module():
    spec = importlib.util.spec_from_file_location("procgen_stats", STATS)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.reference
@pytest.mark.parametrize(
    ("config", "metrics"),
    [
        ("prune-still", ("life-g", "life-r", "wall-k", "crate-k", "available points", "empty")),
        pytest.param(
            "append-dynamic",
            ("life-g", "goal-b", "wall-k", "crate-k", "available points"),
            marks=pytest.mark.slow,
        ),
    ],
)
def test_mean_statistics_match_reference(config, metrics):
    st = _stats_module()
    n = 30
    data = st.run_reference(config, n, 1)
    ref = st.summarise(st.reference_levels(data), list(data["failed_layers"]))
    ours = st.summarise(*st.our_levels(config, n, 2))
    for key in metrics:
        r, o = ref.get(key, 0.0), ours.get(key, 0.0)
        assert abs(o - r) <= max(0.2 * r, 1.5), f"{config} {key}: reference {r:.2f}, ours {o:.2f}"
