"""Distance tests: closed forms, bounds, stable gradients, dual WD against exact OT."""

import math

import numpy as np
import ot
import pytest
import torch

from sarl_marl.trainers.distances import (
    WassersteinDual,
    js_divergence,
    kl_divergence,
    make_distance,
    total_variation,
)


def logp(probs):
    return torch.log(torch.tensor(np.array(probs), dtype=torch.float64))


def test_js_closed_form_and_not_geometric_mean():
    p, q = np.array([0.7, 0.2, 0.1]), np.array([0.1, 0.3, 0.6])
    m = 0.5 * (p + q)
    want = 0.5 * np.sum(p * np.log(p / m)) + 0.5 * np.sum(q * np.log(q / m))
    got = js_divergence(logp([p]), logp([q]))
    assert got.shape == (1,)
    assert math.isclose(float(got[0]), want, rel_tol=1e-12)
    g = np.sqrt(p * q)  # the geometric-mean bug gives a different number
    wrong = 0.5 * np.sum(p * np.log(p / g)) + 0.5 * np.sum(q * np.log(q / g))
    assert not math.isclose(float(got[0]), wrong, rel_tol=1e-3)


def test_js_bounds_ln2_and_zero():
    disjoint = js_divergence(torch.tensor([[0.0, -80.0]], dtype=torch.float64),
                             torch.tensor([[-80.0, 0.0]], dtype=torch.float64))  # fmt: skip
    assert math.isclose(float(disjoint[0]), math.log(2), rel_tol=1e-9)
    same = js_divergence(logp([[0.3, 0.7]]), logp([[0.3, 0.7]]))
    assert float(same[0]) == 0.0
    gen = torch.Generator().manual_seed(0)
    a = torch.log_softmax(torch.randn(200, 9, generator=gen) * 5, -1)
    b = torch.log_softmax(torch.randn(200, 9, generator=gen) * 5, -1)
    v = js_divergence(a, b)
    assert bool((v >= -1e-7).all() and (v <= math.log(2) + 1e-6).all())


def test_js_gradient_finite_near_zero_probabilities():
    logits = torch.tensor([[60.0, -60.0, 0.0], [-80.0, 80.0, -80.0]], requires_grad=True)
    target = torch.log_softmax(torch.tensor([[-70.0, 70.0, 0.0], [80.0, -80.0, 0.0]]), -1)
    js_divergence(torch.log_softmax(logits, -1), target).sum().backward()
    assert torch.isfinite(logits.grad).all()
    # float32 probabilities as small as 1e-35 still give finite gradients
    tiny = torch.tensor([[0.0, -80.0, -80.0]], requires_grad=True)
    js_divergence(
        torch.log_softmax(tiny, -1), torch.log_softmax(-tiny.detach(), -1)
    ).sum().backward()
    assert torch.isfinite(tiny.grad).all()


def test_kl_both_directions_and_tv_closed_forms():
    p, q = np.array([0.5, 0.25, 0.25]), np.array([0.25, 0.25, 0.5])
    kl_pq = float(kl_divergence(logp([p]), logp([q]))[0])
    kl_qp = float(kl_divergence(logp([q]), logp([p]))[0])
    assert math.isclose(kl_pq, np.sum(p * np.log(p / q)), rel_tol=1e-12)
    assert math.isclose(kl_qp, np.sum(q * np.log(q / p)), rel_tol=1e-12)
    assert float(total_variation(logp([p]), logp([q]))[0]) == 0.25
    rev = make_distance("kl-reverse", 3)
    assert math.isclose(float(rev(logp([p]), logp([q]))), kl_qp, rel_tol=1e-12)
    with pytest.raises(ValueError, match="unknown distance"):
        make_distance("l2", 3)


def _regularised_ot(a, b, cost, gamma):
    plan = ot.sinkhorn(a, b, cost, gamma, numItermax=100000, stopThr=1e-13)
    return float((plan * cost).sum() + gamma * (plan * np.log(plan / np.outer(a, b))).sum())


@pytest.mark.parametrize("trial", range(3))
def test_wasserstein_dual_matches_optimal_transport(trial):
    rng = np.random.default_rng(trial)
    x, y = rng.random((4, 3)), rng.random((5, 3))
    a, b = rng.dirichlet(np.ones(4)), rng.dirichlet(np.ones(5))
    cost = ot.dist(x, y)  # squared Euclidean
    wd = WassersteinDual(3, features=64, sigma=0.3, gamma=0.1, lr=0.1, steps=0, seed=trial,
                         dtype=torch.float64)  # fmt: skip
    tx, ty, ta, tb = (torch.tensor(v) for v in (x, y, a, b))
    wd.fit(tx, ty, 2000, ta, tb)
    est = float(wd.objective(tx, ty, wd.p_mu, wd.p_nu, ta, tb))
    assert math.isclose(est, _regularised_ot(a, b, cost, 0.1), rel_tol=2e-3)
    exact = ot.emd2(a, b, cost)  # entropic smoothing only adds a little
    assert exact <= est + 1e-9 and est < exact + 0.15


def test_wasserstein_one_hot_actions_twice_total_variation():
    # one-hot embeddings: squared cost 2 between different actions, so W = 2·TV
    p, q = np.array([0.6, 0.3, 0.1]), np.array([0.2, 0.3, 0.5])
    eye = torch.eye(3, dtype=torch.float64)
    wd = WassersteinDual(3, features=64, sigma=0.5, gamma=0.02, lr=0.02, steps=0, seed=1,
                         dtype=torch.float64)  # fmt: skip
    wd.fit(eye, eye, 3000, torch.tensor(p), torch.tensor(q))
    est = float(wd.objective(eye, eye, wd.p_mu, wd.p_nu, torch.tensor(p), torch.tensor(q)))
    assert math.isclose(est, 2 * 0.5 * np.abs(p - q).sum(), abs_tol=0.03)


def test_wasserstein_call_gradient_flows_to_task_only_and_state_roundtrip():
    wd = make_distance("wd", 9, seed=0, features=32, steps=3)
    gen = torch.Generator().manual_seed(0)
    task_logits = torch.randn(16, 9, generator=gen, requires_grad=True)
    safe_logits = torch.randn(16, 9, generator=gen, requires_grad=True)
    value = wd(torch.log_softmax(task_logits, -1), torch.log_softmax(safe_logits, -1))
    value.backward()
    assert torch.isfinite(task_logits.grad).all() and task_logits.grad.abs().sum() > 0
    assert safe_logits.grad is None
    other = make_distance("wd", 9, seed=5, features=32)
    other.load_state_dict(wd.state_dict())
    assert all(torch.equal(other.state_dict()[k], wd.state_dict()[k]) for k in wd.state_dict())
    with pytest.raises(ValueError, match="p_mu"):
        other.load_state_dict({**wd.state_dict(), "p_mu": torch.zeros(3)})


def test_wasserstein_at_training_settings_is_a_lower_bound_that_warm_start_tightens():
    """Training's settings (64 features, σ 1, γ 0.1, 5 dual steps of 0.05 per call, 64
    states of 9 action probabilities, warm start); benchmarks/wd_accuracy.py prints the
    full table. The dual value never exceeds POT's exact smoothed OT value (weak duality:
    a sign error in the ascent breaks it) and the gap shrinks as calls accumulate."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from wd_accuracy import run

    from sarl_marl.trainers.config import TrainConfig

    rows = run(450, 1.0, 0, TrainConfig())
    errors = {k: (est - exact) / exact for k, est, exact, _w2 in rows}
    assert all(est <= exact + 1e-6 for _k, est, exact, _w2 in rows)
    assert -0.45 < errors[15] < 0  # one training iteration in: within 45 %
    assert errors[450] > errors[15] + 0.03  # warm start closes part of the gap
