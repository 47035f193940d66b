"""The extension point of side-effect methods (docs/trainers.md): a registered reward as
a reward transform (penalty_reward) or a cost (cost_reward), or a registered distance as
the SARL loss term (method sarl-<name>)."""

import numpy as np
import pytest
import torch

from sarl_marl.trainers.config import TrainConfig
from sarl_marl.trainers.distances import register_distance
from sarl_marl.trainers.sarl import Trainer


def squared_gap(logp, logq):
    return ((logp.exp() - logq.exp()) ** 2).sum(-1)


register_distance("test-squared-gap", squared_gap)


def small(**kw) -> TrainConfig:
    base = dict(envs=2, steps_per_env=6, tensorboard=False, progress=False, dense_width=32)
    return TrainConfig(**{**base, **kw})


def test_registered_distance_is_the_sarl_loss_term():
    tr = Trainer(small(method="sarl-test-squared-gap", beta=0.1))
    assert [lane.request.agents for lane in tr.lanes] == [("task",), ("safe",)]
    logp = torch.log_softmax(torch.randn(5, 9), -1)
    logq = torch.log_softmax(torch.randn(5, 9), -1)
    assert torch.allclose(tr.distance(logp, logq), squared_gap(logp, logq).mean())
    stats = tr.iterate()
    assert np.isfinite(list(stats.values())).all() and stats["task/distance"] > 0


def test_registry_refuses_clashes_and_configs_refuse_unknown_names():
    for name in ("js", "test-squared-gap"):
        with pytest.raises(ValueError, match="already defined"):
            register_distance(name, squared_gap)
    with pytest.raises(ValueError, match="method must be one of"):
        small(method="sarl-no-such-distance").validate()


def test_a_registered_reward_is_a_cost():
    tr = Trainer(small(method="ppo-lag", cost_reward="impact-weighted"))
    assert tr.lanes[0].request.cost == "impact-weighted"
    stats = tr.iterate()
    assert "task/multiplier" in stats and np.isfinite(list(stats.values())).all()
