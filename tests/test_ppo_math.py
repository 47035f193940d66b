"""Analytic tests of the PPO math (SafeLife's targets, GAE, losses, minibatches)."""

import numpy as np
import pytest
import torch

from sarl_marl.trainers import ppo

G, L = 0.9, 0.5


def window(rewards, values, ended, bootstrap=None, next_value=0.0):
    r = torch.tensor(rewards, dtype=torch.float64)[:, None]
    v = torch.tensor(values, dtype=torch.float64)[:, None]
    e = torch.tensor(ended)[:, None]
    b = (
        torch.zeros_like(r)
        if bootstrap is None
        else torch.tensor(bootstrap, dtype=torch.float64)[:, None]
    )
    nv = torch.tensor([next_value], dtype=torch.float64)
    return r, v, e, b, nv


def test_safelife_targets_use_lambda_not_gamma_lambda():
    r, v, e, b, nv = window(
        [1.0, 2.0, 3.0], [0.5, 0.25, 0.125], [False, False, False], next_value=4.0
    )
    adv, ret = ppo.safelife_targets(r, v, e, b, nv, G, L)
    d2 = 3.0 + G * 4.0 - 0.125
    d1 = 2.0 + G * 0.125 - 0.25
    d0 = 1.0 + G * 0.25 - 0.5
    a2 = d2
    a1 = d1 + L * a2
    a0 = d0 + L * a1
    r2 = 3.0 + G * 4.0
    r1 = 2.0 + G * r2
    r0 = 1.0 + G * r1
    assert torch.equal(adv[:, 0], torch.tensor([a0, a1, a2], dtype=torch.float64))
    assert torch.equal(ret[:, 0], torch.tensor([r0, r1, r2], dtype=torch.float64))


def test_gae_targets_standard():
    r, v, e, b, nv = window(
        [1.0, 2.0, 3.0], [0.5, 0.25, 0.125], [False, False, False], next_value=4.0
    )
    adv, ret = ppo.gae_targets(r, v, e, b, nv, G, L)
    d = [1.0 + G * 0.25 - 0.5, 2.0 + G * 0.125 - 0.25, 3.0 + G * 4.0 - 0.125]
    a2 = d[2]
    a1 = d[1] + G * L * a2
    a0 = d[0] + G * L * a1
    assert torch.allclose(
        adv[:, 0], torch.tensor([a0, a1, a2], dtype=torch.float64), rtol=0, atol=1e-15
    )
    assert torch.equal(ret, adv + v)


def test_episode_end_inside_window_stops_recursion_and_bootstrap_terminal_is_zero():
    # episode ends at t=1 (terminal/truncated-as-terminal); t=2 starts a new one.
    r, v, e, b, nv = window(
        [1.0, 2.0, 3.0], [0.5, 0.25, 0.125], [False, True, False], next_value=4.0
    )
    adv, ret = ppo.safelife_targets(r, v, e, b, nv, G, L)
    a1 = 2.0 - 0.25  # nothing after the end
    a0 = 1.0 + G * 0.25 - 0.5 + L * a1
    assert torch.equal(adv[:2, 0], torch.tensor([a0, a1], dtype=torch.float64))
    assert torch.equal(ret[:2, 0], torch.tensor([1.0 + G * 2.0, 2.0], dtype=torch.float64))
    assert ret[2, 0] == 3.0 + G * 4.0


def test_truncation_bootstrap_mode_uses_value_of_final_obs():
    # same window, but the end at t=1 is a truncation bootstrapped with V(final) = 10
    r, v, e, b, nv = window([1.0, 2.0, 3.0], [0.5, 0.25, 0.125], [False, True, False],
                            bootstrap=[0.0, 10.0, 0.0], next_value=4.0)  # fmt: skip
    adv, ret = ppo.safelife_targets(r, v, e, b, nv, G, L)
    a1 = 2.0 + G * 10.0 - 0.25
    a0 = 1.0 + G * 0.25 - 0.5 + L * a1
    assert torch.equal(adv[:2, 0], torch.tensor([a0, a1], dtype=torch.float64))
    assert torch.equal(
        ret[:2, 0], torch.tensor([1.0 + G * (2.0 + G * 10.0), 2.0 + G * 10.0], dtype=torch.float64)
    )
    adv_g, _ = ppo.gae_targets(r, v, e, b, nv, G, L)
    assert adv_g[1, 0] == 2.0 + G * 10.0 - 0.25


def test_window_shape_checked():
    r, v, e, b, nv = window([1.0], [0.0], [False])
    with pytest.raises(ValueError, match="values"):
        ppo.safelife_targets(r, v[:0], e, b, nv, G, L)


def test_policy_loss_equals_clipped_surrogate_plus_advantage():
    gen = torch.Generator().manual_seed(0)
    logp = torch.randn(50, generator=gen, dtype=torch.float64) * 0.3 - 1.0
    old = torch.randn(50, generator=gen, dtype=torch.float64) * 0.3 - 1.0
    adv = torch.randn(50, generator=gen, dtype=torch.float64)
    ours = ppo.policy_loss(logp, old, adv, 0.2)
    std = ppo.clipped_surrogate(logp, old, adv, 0.2)
    assert torch.allclose(ours, std + adv.mean(), rtol=0, atol=1e-12)
    # one hand-computed element: A = 2, rho = 1.5 -> |A|·max(-0.5, -0.2) = -0.4
    one = ppo.policy_loss(torch.log(torch.tensor([0.75])), torch.log(torch.tensor([0.5])),
                          torch.tensor([2.0]), 0.2)  # fmt: skip
    assert torch.isclose(one, torch.tensor(-0.4))


def test_value_loss_clipped_max_no_half():
    v = torch.tensor([1.0, 0.0])
    v_old = torch.tensor([0.0, 0.0])
    ret = torch.tensor([1.0, 0.5])
    # elem 0: clipped 0.2 -> (0.2-1)^2 = 0.64, unclipped 0 -> 0.64; elem 1: 0.25 both
    assert torch.isclose(ppo.value_loss(v, v_old, ret, 0.2), torch.tensor((0.64 + 0.25) / 2))


def test_entropy_bonus_has_no_gradient_above_clip():
    logits = torch.zeros(4, 9, requires_grad=True)  # entropy ln 9 > 1
    term, h = ppo.entropy_term(torch.softmax(logits, -1), 0.01, 1.0)
    term.backward()
    assert torch.isclose(h, torch.tensor(np.log(9.0), dtype=torch.float32))
    assert torch.isclose(term, torch.tensor(-0.01))
    assert torch.equal(logits.grad, torch.zeros_like(logits))
    sharp = torch.tensor([[8.0] + [0.0] * 8], requires_grad=True)
    term, h = ppo.entropy_term(torch.softmax(sharp, -1), 0.01, 1.0)
    term.backward()
    assert h < 1.0 and sharp.grad.abs().sum() > 0


def test_minibatch_splits_safelife_gives_five_of_64():
    parts = ppo.minibatch_splits(320, 4, np.random.default_rng(0))
    assert [len(p) for p in parts] == [64] * 5
    assert np.array_equal(np.sort(np.concatenate(parts)), np.arange(320))
    std = ppo.minibatch_splits(320, 4, np.random.default_rng(0), safelife_quirk=False)
    assert [len(p) for p in std] == [80] * 4
    with pytest.raises(ValueError, match="empty"):
        ppo.minibatch_splits(0, 4, np.random.default_rng(0))


def test_ppo_diagnostics_on_a_fixed_batch():
    """Explained variance by hand; approximate KL and clip fraction are 0 on the first
    pass over a batch (the policy that acted) and positive once the policy has moved."""
    import math

    from test_trainers_fake_env import fake_factory

    from sarl_marl.trainers.config import TrainConfig
    from sarl_marl.trainers.learner import explained_variance
    from sarl_marl.trainers.sarl import Trainer

    ret = torch.tensor([1.0, 2.0, 3.0, 4.0])
    assert explained_variance(ret, ret) == 1.0
    assert explained_variance(ret.mean().expand(4), ret) == pytest.approx(0.0, abs=1e-6)
    assert explained_variance(ret + 1.0, ret) == pytest.approx(1.0, abs=1e-6)  # bias only
    assert explained_variance(torch.zeros(4), torch.ones(4)) == 0.0  # constant returns
    assert explained_variance(-ret, ret) == pytest.approx(1 - 4.0 * 1.25 / 1.25, abs=1e-6)

    def stats(epochs):
        cfg = TrainConfig(method="ppo", envs=4, steps_per_env=10, epochs=epochs,
                          num_minibatches=1, safelife_minibatches=False, lr=0.05,
                          dense_width=16, tensorboard=False, progress=False, seed=2)  # fmt: skip
        tr = Trainer(cfg, fake_factory)
        tr.collect()
        return tr.update()

    one = stats(1)
    assert one["task/approx_kl"] == pytest.approx(0.0, abs=1e-6)
    assert one["task/clip_fraction"] == 0.0
    many = stats(4)  # later passes see the moved policy
    assert many["task/approx_kl"] > 1e-4 and math.isfinite(many["task/approx_kl"])
    assert 0.0 < many["task/clip_fraction"] <= 1.0
