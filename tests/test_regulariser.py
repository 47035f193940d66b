"""The SARL regulariser pinned on the path that training uses: Trainer.update ->
Learner.optimize, with fixed weights and a fixed batch (sarl-method.md §1, eq. 1).

One update of one minibatch holding the whole batch (epochs=1, one minibatch), so the
loss and the gradients it reports are those at the snapshot weights. Each test compares
the update with β against the same update with β = 0 (plain PPO) from the same state,
and against β·D computed here, independently, on the task agent's states.
"""

from __future__ import annotations

import copy
import dataclasses

import pytest
import torch
from test_trainers_fake_env import fake_factory

from sarl_marl.trainers.config import TrainConfig
from sarl_marl.trainers.sarl import Trainer

DISTANCES = {"sarl-js": {}, "sarl-kl": {}, "sarl-kl-rev": {"kl_direction": "safe-task"},
             "sarl-tv": {},
             # enough dual ascent that the estimate reflects the two clouds (5 steps from
             # a cold start barely move off the initial coefficients)
             "sarl-wd": {"wd_dual_steps": 300}}  # fmt: skip


def make_trainer(method: str) -> Trainer:
    extra = dict(DISTANCES[method])
    cfg = TrainConfig(method="sarl-kl" if method == "sarl-kl-rev" else method, envs=4,
                      steps_per_env=10, epochs=1, num_minibatches=1, safelife_minibatches=False,
                      dense_width=32, tensorboard=False, progress=False, seed=11, **extra)  # fmt: skip
    tr = Trainer(cfg, fake_factory)
    # fixed weights whose action distributions depend strongly on the state (untrained
    # heads are nearly uniform everywhere, which would hide whose states are used)
    gen = torch.Generator().manual_seed(3)
    with torch.no_grad():
        for learner in (tr.task, tr.safe):
            for p in learner.policy.policy_head.parameters():
                p.copy_(torch.randn(p.shape, generator=gen) * 3.0)
    tr.collect()
    # the fake env's two agents see near-identical scenes; invert the safe agent's noise
    # channel so that its states are clearly not the task agent's
    tr.safe.rollout.obs[..., 0] = 1 - tr.safe.rollout.obs[..., 0]
    return tr


def snapshot(tr: Trainer) -> dict:
    return copy.deepcopy({"task": tr.task.state_dict(), "safe": tr.safe.state_dict(),
                          "distance": tr.distance.state_dict()})  # fmt: skip


def restore(tr: Trainer, snap: dict) -> None:
    snap = copy.deepcopy(snap)
    tr.task.load_state_dict(snap["task"])
    tr.safe.load_state_dict(snap["safe"])
    tr.distance.load_state_dict(snap["distance"])


def update(tr: Trainer, snap: dict, beta: float) -> dict:
    """Trainer.update from ``snap`` with weight ``beta``: stats and both agents' grads."""
    restore(tr, snap)
    cfg = tr.cfg
    tr.cfg = dataclasses.replace(cfg, beta=beta)
    try:
        stats = tr.update()
    finally:
        tr.cfg = cfg
    grads = {name: [p.grad.detach().clone() for p in learner.policy.parameters()]
             for name, learner in (("task", tr.task), ("safe", tr.safe))}  # fmt: skip
    return {"stats": stats, "grads": grads}


def independent_term(tr: Trainer, snap: dict, states: str = "task"):
    """D(π_task(·|s), π_safe(·|s)) at the snapshot weights on ``states``' observations,
    and its gradient with respect to the task agent's parameters."""
    restore(tr, snap)
    learner = tr.task if states == "task" else tr.safe
    obs = learner.rollout.obs[learner.rollout.active].float()
    logp_task, _ = tr.task.policy(obs)
    with torch.no_grad():
        logp_safe, _ = tr.safe.policy(obs)
    dist = tr.distance(logp_task, logp_safe)
    params = list(tr.task.policy.parameters())
    grads = torch.autograd.grad(dist, params, allow_unused=True)  # the value head: None
    grads = [torch.zeros_like(p) if g is None else g for p, g in zip(params, grads, strict=True)]
    restore(tr, snap)
    return float(dist.detach()), grads


@pytest.mark.parametrize("method", sorted(DISTANCES))
def test_sarl_loss_is_ppo_loss_plus_beta_times_distance_on_task_states(method):
    tr = make_trainer(method)
    snap = snapshot(tr)
    assert len(tr.lanes) == 2  # the safe agent acts in its own envs
    assert not torch.equal(tr.task.rollout.obs, tr.safe.rollout.obs)
    ppo = update(tr, snap, 0.0)
    reg = update(tr, snap, 0.5)
    reg2 = update(tr, snap, 1.0)
    dist, dist_grads = independent_term(tr, snap)
    assert dist > 1e-4

    term = reg["stats"]["task/loss"] - ppo["stats"]["task/loss"]
    assert term == pytest.approx(0.5 * dist, rel=1e-4, abs=1e-6)
    # doubling β doubles the term
    term2 = reg2["stats"]["task/loss"] - ppo["stats"]["task/loss"]
    assert term2 == pytest.approx(2 * term, rel=1e-4, abs=1e-6)
    assert reg["stats"]["task/distance"] == pytest.approx(dist, rel=1e-5, abs=1e-7)
    # the task agent's gradient is the PPO gradient plus β·∇D
    for g_reg, g_ppo, g_d in zip(reg["grads"]["task"], ppo["grads"]["task"], dist_grads,
                                 strict=True):  # fmt: skip
        torch.testing.assert_close(g_reg - g_ppo, 0.5 * g_d, rtol=1e-3, atol=1e-6)
    # the safe agent's update is its own PPO: no gradient from the regulariser
    for g_reg, g_ppo in zip(reg["grads"]["safe"], ppo["grads"]["safe"], strict=True):
        assert torch.equal(g_reg, g_ppo)
    assert reg["stats"]["safe/loss"] == ppo["stats"]["safe/loss"]
    # the distance on the safe agent's own states is another number, well outside the
    # first assertion's tolerance: the wrong states would fail it
    wrong, _ = independent_term(tr, snap, states="safe")
    assert 0.5 * abs(wrong - dist) > 10 * (1e-4 * 0.5 * dist + 1e-6)


def test_zero_shot_regulariser_uses_the_frozen_safe_agent_on_task_states():
    base = make_trainer("sarl-js")
    safe_state = {"policy": base.safe.policy.state_dict(), "config": base.cfg.to_dict()}
    cfg = dataclasses.replace(base.cfg, safe_agent="given")
    tr = Trainer(cfg, fake_factory, safe_policy_state=safe_state)
    tr.collect()
    assert len(tr.lanes) == 1 and tr.safe.rollout is None  # the frozen agent never acts
    snap = {"task": copy.deepcopy(tr.task.state_dict())}
    stats = tr.update()
    obs = tr.task.rollout.obs[tr.task.rollout.active].float()
    tr.task.load_state_dict(copy.deepcopy(snap["task"]))
    logp_task, _ = tr.task.policy(obs)
    dist = float(tr.distance(logp_task, tr.safe.policy(obs)[0]).detach())
    assert stats["task/distance"] == pytest.approx(dist, rel=1e-5)
    assert all(p.grad is None for p in tr.safe.policy.parameters())
