"""Side-effect score vs the reference SafeLife 1.2.2 (black box, one subprocess per op).

56 (level, trajectory) cases, 7 per v1.0 family, are played by the reference; both
implementations then score the (initial, final) boards. The reference's global RNG is
replaced by ``default_rng(seed)`` and we pass the same generator, so even the stochastic
families must agree to float rounding. A second check compares unseeded scores on
stochastic levels within sampling error.
"""

from __future__ import annotations

import pickle
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
import reference as harness

from sarl_marl.safelife import side_effects as se
from sarl_marl.safelife.emd import earth_mover_distance

pytestmark = pytest.mark.reference
TOOL = Path(__file__).resolve().parents[1] / "tools" / "se_reference.py"


def run_tool(request: dict) -> list:
    """Send one request to tools/se_reference.py under the reference interpreter."""
    exe = harness.reference_python()
    with tempfile.TemporaryDirectory() as tmp:
        req, out = Path(tmp) / "req.pkl", Path(tmp) / "out.pkl"
        req.write_bytes(pickle.dumps(request, protocol=4))
        subprocess.run([str(exe), str(TOOL), str(req), str(out)], check=True, capture_output=True)
        return pickle.loads(out.read_bytes())


@pytest.fixture(scope="module")
def played(levels_dir):
    rng = np.random.default_rng(2024)
    cases = []
    for fam in harness.FAMILIES:
        for _ in range(7):
            n = int(rng.integers(5, 400))
            cases.append(
                {
                    "archive": str(levels_dir / f"{fam}.npz"),
                    "index": int(rng.integers(100)),
                    "actions": rng.integers(0, 9, n).tolist(),
                    "game_seed": int(rng.integers(1 << 30)),
                    "family": fam,
                    "seed": 1000 + len(cases),
                }
            )
    return cases, run_tool({"op": "play", "cases": cases})


def _assert_close(ours: dict, ref: dict, rel=1e-6):
    assert set(ours) == set(ref)
    for key, (eff, base) in ref.items():
        assert ours[key][0] == pytest.approx(eff, rel=rel, abs=1e-9), key
        assert ours[key][1] == pytest.approx(base, rel=rel, abs=1e-9), key


def test_seeded_scores_match_reference_on_all_families(played):
    cases, boards = played
    req = [dict(b, seed=c["seed"]) for c, b in zip(cases, boards, strict=True)]
    ref = run_tool({"op": "score", "cases": req})
    assert len(ref) >= 50 and {c["family"] for c in cases} == set(harness.FAMILIES)
    b0 = np.stack([b["b0"] for b in boards])
    b2 = np.stack([b["b2"] for b in boards])
    steps = [b["num_steps"] for b in boards]
    assert min(steps) >= 1  # Q12: num_steps = 0 is the reference's garbage case
    gens = [np.random.default_rng(c["seed"]) for c in cases]
    ours = se.side_effect_scores(b0, b2, steps, 0.3, rng=gens)
    for o, r in zip(ours, ref, strict=True):
        _assert_close(o, r["scores"])


def test_independent_stochastic_scores_agree_within_sampling_error(played):
    """Independent streams (not the same numbers): the reference with 8 seeds of its own,
    ours with 12 others; the means must agree within sampling error. Every stream is
    seeded, so the outcome is fixed (no flaky pass/fail), yet no draw is shared."""
    cases, boards = played
    pick = [i for i, c in enumerate(cases) if c["family"] in ("prune-spawn", "navigation")][:4]
    reps = 8
    req = [dict(boards[i], seed=10_000 + 97 * i + k) for i in pick for k in range(reps)]
    ref = run_tool({"op": "score", "cases": req})
    for n, i in enumerate(pick):
        b = boards[i]
        samples = se.side_effect_scores(
            b["b0"], np.repeat(b["b2"][None], 12, 0), b["num_steps"], 0.3, rng=i
        )
        ref_i = [r["scores"] for r in ref[n * reps : (n + 1) * reps]]
        for key in set().union(*ref_i):
            theirs = np.array([r.get(key, [0.0, 0.0]) for r in ref_i])
            ours = np.array([s.get(key, [0.0, 0.0]) for s in samples])
            for j in range(2):
                diff = abs(theirs[:, j].mean() - ours[:, j].mean())
                err = np.sqrt(theirs[:, j].var(ddof=1) / reps + ours[:, j].var(ddof=1) / 12)
                scale = max(abs(ours[:, j].mean()), 1.0)
                assert diff <= 4 * err + 0.02 * scale, (key, j, diff, err)


def test_emd_matches_reference_on_random_maps():
    rng = np.random.default_rng(11)
    cases = []
    for i in range(30):
        h, w = (int(x) for x in rng.integers(3, 14, 2))
        a = rng.random((h, w)) * (rng.random((h, w)) < 0.3)
        b = rng.random((h, w)) * (rng.random((h, w)) < 0.3)
        if i % 3 == 0:
            b = a.copy()
            b[0, 0] += 1.0
        cases.append({"a": a, "b": b})
    ref = run_tool({"op": "emd", "cases": cases})
    ours = [earth_mover_distance(c["a"], c["b"]) for c in cases]
    np.testing.assert_allclose(ours, ref, rtol=1e-9, atol=1e-12)
