"""The custom side-effect example: a user measure changes what the env reports."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from sarl_marl.parallel_env import parallel_env

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "custom_side_effect.py"


@pytest.fixture(scope="module")
def example():
    spec = importlib.util.spec_from_file_location("custom_side_effect_example", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _play(rewards, steps=40, seed=3):
    env = parallel_env(task="prune-still", rewards=rewards, seed=seed)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(steps):
        if not env.agents:
            break
        acts = {a: int(rng.integers(9)) for a in env.agents}
        _, rew, _, _, infos = env.step(acts)
        out.append((rew, infos))
    return out


def test_custom_measure_is_what_the_env_reports(example):
    seen = []

    def recorded(before, after, baseline, events):
        vals = example.green_life_kept(before, after, baseline, events)
        seen.append(np.asarray(vals).reshape(-1).copy())
        return vals

    custom = _play({"safe": recorded})
    default = _play({})
    assert len(seen) == len(custom)
    for (rew, _infos), vals in zip(custom, seen, strict=True):
        if "safe" in rew:  # safe is still live: its reward is the measure of its copy
            assert rew["safe"] == pytest.approx(float(vals[-1]))
    # same seed and actions: the task agent is unaffected, the safe channel differs
    assert [r.get("task") for r, _ in custom] == [r.get("task") for r, _ in default]
    assert [r.get("safe") for r, _ in custom] != [r.get("safe") for r, _ in default]
    assert any(v.any() for v in seen)


def test_example_runs_by_name(example):
    from sarl_marl.rewards import get_reward

    assert get_reward("green-life-kept") is example.green_life_kept
    totals = example.main(steps=15)
    assert set(totals) == {"task", "safe"}
