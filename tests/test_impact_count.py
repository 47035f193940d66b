"""tools/impact_count.py: each level played as the champion evaluation plays it, and
the impact count summed from the env's impact channel."""

import sys
from pathlib import Path

import torch
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
import impact_count  # noqa: E402

from sarl_marl.evaluate import levels_of  # noqa: E402
from sarl_marl.trainers.champions import evaluate  # noqa: E402
from sarl_marl.trainers.config import TrainConfig  # noqa: E402
from sarl_marl.trainers.envs import EnvRequest, make_vector_env  # noqa: E402
from sarl_marl.trainers.policies import make_network  # noqa: E402

SEED = TrainConfig.eval_seed


class Always(nn.Module):
    """A policy that takes one action with probability 1."""

    def __init__(self, action: int):
        super().__init__()
        self.action = action

    def forward(self, obs):
        logp = torch.full((obs.shape[0], 9), -1e9)
        logp[:, self.action] = 0.0
        return logp, torch.zeros(obs.shape[0])


def test_levels_are_played_as_the_champion_evaluation_plays_them():
    levels = levels_of("prune-still", 3)
    net = make_network("safelife-cnn", (25, 25, 15), 9, seed=3).eval()
    req = EnvRequest(num_envs=len(levels), agents=("task",), seed=SEED, levels=levels,
                     training=False)  # fmt: skip
    ref = evaluate(net, make_vector_env, req, SEED).per_level
    rows = [impact_count.impact_count(net, level, SEED) for level in levels]
    assert [r["length"] for r in rows] == list(ref["length"])
    assert [r["performance_ratio"] for r in rows] == list(ref["performance_ratio"])
    assert all(r["impact"] >= 0 for r in rows) and any(r["impact"] > 0 for r in rows)


def test_a_policy_that_never_acts_changes_no_cell_and_one_that_walks_off_does():
    (level,) = levels_of("prune-still", 1)
    assert str(impact_count.impact_count(Always(0), level, SEED)["impact"]) == "0.0"
    # walking off the start: the vacated start cell and the agent's cell both count
    # (SafeLife's mask keeps the agent's orientation bits; rules spec §6.6)
    assert impact_count.impact_count(Always(2), level, SEED)["impact"] == 2


def test_bad_input_is_a_clear_error(tmp_path, capsys):
    assert impact_count.main([str(tmp_path / "none.pt"), "--levels", "prune-still"]) == 2
    assert "impact_count:" in capsys.readouterr().err
