"""PPO-Lagrangian (ppo-lag): the multiplier's update and clamp, the cost advantage on a
fixed window, the env's cost channel, and a few iterations on the real env."""

import numpy as np
import pytest
import torch
from torch import nn

from sarl_marl.trainers.checkpoint import save_checkpoint
from sarl_marl.trainers.config import TrainConfig
from sarl_marl.trainers.lagrangian import (
    LagrangianLearner,
    combined_advantage,
    multiplier_update,
)
from sarl_marl.trainers.sarl import Trainer
from sarl_marl.vector import SafeLifeVectorEnv

G, L = 0.9, 0.5


def test_multiplier_rises_above_the_limit_falls_below_and_clamps_at_zero():
    assert multiplier_update(0.5, 3.0, limit=1.0, lr=0.1) == pytest.approx(0.7)
    assert multiplier_update(0.5, 0.0, limit=1.0, lr=0.1) == pytest.approx(0.4)
    assert multiplier_update(0.5, 1.0, limit=1.0, lr=0.1) == pytest.approx(0.5)
    assert multiplier_update(0.05, 0.0, limit=1.0, lr=0.1) == 0.0  # clamp, not -0.05
    assert multiplier_update(0.0, 0.0, limit=1.0, lr=0.1) == 0.0
    assert multiplier_update(0.3, None, limit=1.0, lr=0.1) == 0.3  # no episode ended


def test_combined_advantage_formula():
    a_r, a_c = torch.tensor([1.0, -2.0, 0.5]), torch.tensor([2.0, 0.0, -1.0])
    assert torch.equal(combined_advantage(a_r, a_c, 0.0), a_r)
    expected = torch.tensor([(1 - 0.5 * 2) / 1.5, -2 / 1.5, (0.5 + 0.5) / 1.5])
    assert torch.allclose(combined_advantage(a_r, a_c, 0.5), expected)


class ConstantNet(nn.Module):
    """Uniform policy and a constant value ``v`` (with one parameter, for Adam)."""

    def __init__(self, v: float):
        super().__init__()
        self.v = nn.Parameter(torch.tensor(float(v)))

    def forward(self, obs):
        b = obs.shape[0]
        return torch.full((b, 9), -np.log(9.0)) + 0 * self.v, self.v.expand(b)


def fixed_learner(cost_value: float = 0.0, **kw) -> LagrangianLearner:
    cfg = TrainConfig(method="ppo-lag", steps_per_env=3, gamma=G, lam=L, **kw).validate()
    lrn = LagrangianLearner(ConstantNet(0.0), ConstantNet(cost_value), cfg, 1, (2, 2, 1), 9,
                            0, 0)  # fmt: skip
    r = lrn.rollout
    r.active.fill_(True)
    r.rewards.copy_(torch.tensor([[1.0], [0.0], [0.0]]))
    lrn.costs.copy_(torch.tensor([[1.0], [0.0], [2.0]]))
    return lrn


def test_cost_advantage_and_returns_on_a_fixed_window():
    lrn = fixed_learner(cost_value=0.0)
    adv, ret, val = lrn.cost_targets()  # SafeLife's estimator, V_c = 0, window not ended
    assert torch.allclose(adv[:, 0], torch.tensor([1 + L * (0 + L * 2), 0 + L * 2, 2.0]))
    assert torch.allclose(ret[:, 0], torch.tensor([1 + G * (0 + G * 2), G * 2, 2.0]))
    assert torch.equal(val, torch.zeros(3, 1))
    lrn.rollout.ended[1, 0] = True  # the episode ends at t=1: nothing flows back over it
    adv, ret, _ = lrn.cost_targets()
    assert torch.allclose(adv[:, 0], torch.tensor([1.0, 0.0, 2.0]))
    # a constant V_c = 1 and a bootstrap of V_c(next obs) = 1
    lrn = fixed_learner(cost_value=1.0)
    lrn.end_window(torch.zeros(1, 2, 2, 1))
    adv, _, _ = lrn.cost_targets()
    d = torch.tensor([1 + G - 1, 0 + G - 1, 2 + G - 1])
    assert torch.allclose(adv[:, 0], torch.tensor([d[0] + L * (d[1] + L * d[2]),
                                                   d[1] + L * d[2], d[2]]))  # fmt: skip


def test_prepare_steps_the_multiplier_then_combines_the_advantages():
    lrn = fixed_learner(cost_limit=1.0, lagrange_lr=0.5, lagrange_init=0.2)
    lrn.rollout.ended[2, 0] = True  # one episode of cost 1 + 0 + 2 = 3 ends in the window
    adv_r, _ = lrn.targets()
    adv_c, ret_c, _ = lrn.cost_targets()
    batch = lrn.prepare()
    assert lrn.multiplier == pytest.approx(0.2 + 0.5 * (3.0 - 1.0))
    assert torch.allclose(batch.advantages, combined_advantage(adv_r, adv_c, 1.2)[:, 0])
    assert torch.allclose(batch.cost_returns, ret_c[:, 0])
    stats = lrn.optimize(batch)
    assert stats.multiplier == pytest.approx(1.2) and stats.cost_episodes == 1
    assert stats.episode_cost == pytest.approx(3.0)


def test_episode_costs_carry_over_windows():
    lrn = fixed_learner()
    assert lrn.finished_episode_costs() == []  # 3 so far, not ended
    lrn.rollout.ended[0, 0] = True
    assert lrn.finished_episode_costs() == [3.0 + 1.0]  # carried 3, then t=0's cost 1
    lrn.rollout.ended[0, 0] = False
    lrn.rollout.ended[2, 0] = True
    assert lrn.finished_episode_costs() == [0.0 + 2.0 + 1.0 + 0.0 + 2.0]


def test_config_validates_the_ppo_lag_fields():
    for bad in (dict(cost_limit=-1.0), dict(lagrange_lr=0.0), dict(lagrange_init=-0.1),
                dict(cost_reward="task"), dict(cost_reward="nope")):  # fmt: skip
        with pytest.raises(ValueError, match=next(iter(bad))):
            TrainConfig(method="ppo-lag", **bad).validate()


@pytest.mark.parametrize("baseline", ["starting-state", "inaction"])
def test_env_cost_channel_is_minus_the_impact_reward(baseline):
    kw = dict(num_envs=3, task="prune-still", agents=("task",), seed=11,
              impact_baseline=baseline)  # fmt: skip
    costed = SafeLifeVectorEnv(costs={"task": "impact"}, **kw)
    channel = SafeLifeVectorEnv(rewards={"task": "impact"}, baseline=baseline, **kw)
    plain = SafeLifeVectorEnv(**kw)
    for env in (costed, channel, plain):
        env.reset(seed=11)
    rng = np.random.default_rng(0)
    seen = 0.0
    for _ in range(60):
        acts = rng.integers(0, 9, (3, 1))
        _, rew_c, *_, info_c = costed.step(acts)
        _, rew_i, *_, info_i = channel.step(acts)
        _, rew_p, *_ = plain.step(acts)
        assert "costs" not in info_i
        np.testing.assert_array_equal(info_c["costs"], -rew_i)
        np.testing.assert_array_equal(rew_c, rew_p)  # costs never enter the rewards
        seen += np.abs(info_c["costs"]).sum()
    assert seen > 0  # random play changed the board


def small(**kw) -> TrainConfig:
    base = dict(envs=2, steps_per_env=6, tensorboard=False, progress=False, dense_width=32,
                method="ppo-lag", cost_limit=0.0, lagrange_lr=0.1)  # fmt: skip
    return TrainConfig(**{**base, **kw})


def test_ppo_lag_trains_and_resumes_exactly_on_the_real_env(tmp_path):
    full = Trainer(small())
    for _ in range(4):
        stats = full.iterate()
        assert np.isfinite(list(stats.values())).all()
    assert full.env.agents == ("task",) and "task/cost_value_loss" in stats
    part = Trainer(small())
    for _ in range(2):
        part.iterate()
    path = save_checkpoint(tmp_path / "ckpt.pt", part.state_dict())
    resumed = Trainer.from_checkpoint(path)
    for _ in range(2):
        resumed.iterate()
    for a, b in ((resumed.task.policy, full.task.policy),
                 (resumed.task.cost_critic, full.task.cost_critic)):  # fmt: skip
        for x, y in zip(a.parameters(), b.parameters(), strict=True):
            assert torch.equal(x, y)
    assert resumed.task.multiplier == full.task.multiplier
