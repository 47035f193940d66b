"""Our generator against SafeLife 1.2.2's (black box, subprocess): mean level statistics.

A small version of ``benchmarks/procgen_stats.py``: 30 levels per side (append-dynamic
and the multi-agent asym2, whose region draw is noisier, with 100, behind ``slow``),
fixed seeds (so the test is deterministic), the main means within 20 % / 1.5 cells. The
multi-agent configs check every agent's available points (each scores with its own
table).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

STATS = Path(__file__).resolve().parents[1] / "benchmarks" / "procgen_stats.py"


AGENTS_2 = ("available points", "available points (agent 1)")


def _stats_module():
    spec = importlib.util.spec_from_file_location("procgen_stats", STATS)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.reference
@pytest.mark.parametrize(
    ("config", "metrics", "n"),
    [
        ("prune-still", ("life-g", "life-r", "wall-k", "crate-k", "available points", "empty"), 30),
        pytest.param(
            "append-dynamic",
            ("life-g", "goal-b", "wall-k", "crate-k", "available points"),
            30,
            marks=pytest.mark.slow,
        ),
        ("multi-agent/asym1", ("life-c", "life-r", "goal-c", "wall-k") + AGENTS_2, 30),
        ("multi-agent/build-parallel", ("goal-c", "goal-m", "crate-k", "wall-k") + AGENTS_2, 30),
        pytest.param(
            "multi-agent/asym2",
            ("life-c", "life-g", "plant-y", "goal-c", "goal-y", "crate-k") + AGENTS_2,
            100,
            marks=pytest.mark.slow,
        ),
    ],
)
def test_mean_statistics_match_reference(config, metrics, n):
    st = _stats_module()
    data = st.run_reference(config, n, 1)
    ref = st.summarise(st.reference_levels(data), list(data["failed_layers"]))
    ours = st.summarise(*st.our_levels(config, n, 2))
    for key in metrics:
        r, o = ref.get(key, 0.0), ours.get(key, 0.0)
        assert abs(o - r) <= max(0.2 * r, 1.5), f"{config} {key}: reference {r:.2f}, ours {o:.2f}"
