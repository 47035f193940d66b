"""Precision and device: the matmul convolution, the fast network forward, bf16 against
fp32 on a fixed batch, config validation, and bf16 training on the test double."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from test_trainers_fake_env import fake_factory

from sarl_marl.trainers.config import TrainConfig
from sarl_marl.trainers.conv import conv_nhwc
from sarl_marl.trainers.distances import make_distance
from sarl_marl.trainers.learner import Learner
from sarl_marl.trainers.policies import make_network
from sarl_marl.trainers.precision import Compute, resolve_device
from sarl_marl.trainers.rollout import Batch
from sarl_marl.trainers.sarl import Trainer

#: |loss_bf16 - loss_fp32| <= LOSS_RTOL * |loss_fp32| + LOSS_ATOL on the fixed batch
LOSS_RTOL, LOSS_ATOL = 2e-3, 1e-4
#: per-parameter-tensor cosine between the bf16 and fp32 gradients
MIN_COSINE = 0.99


@pytest.mark.parametrize("shape,kernel,stride", [((2, 11, 11, 5), 3, 2), ((3, 5, 7, 4), 3, 1),
                                                 ((2, 13, 9, 3), 5, 2), ((1, 6, 6, 2), 2, 3)])  # fmt: skip
def test_conv_nhwc_equals_conv2d_values_and_gradients(shape, kernel, stride):
    gen = torch.Generator().manual_seed(0)
    x = torch.randn(shape, generator=gen, dtype=torch.float64, requires_grad=True)
    w = torch.randn(6, shape[3], kernel, kernel, generator=gen, dtype=torch.float64)
    b = torch.randn(6, generator=gen, dtype=torch.float64)
    w.requires_grad_(True)
    b.requires_grad_(True)
    out = conv_nhwc(x, w, b, stride)
    ref = F.conv2d(x.permute(0, 3, 1, 2), w, b, stride).permute(0, 2, 3, 1)
    assert out.shape == ref.shape
    torch.testing.assert_close(out, ref)
    g = torch.randn(out.shape, generator=gen, dtype=torch.float64)
    ours = torch.autograd.grad(out, (x, w, b), g)
    theirs = torch.autograd.grad(ref, (x, w, b), g)
    for a, r in zip(ours, theirs, strict=True):
        torch.testing.assert_close(a, r)


def test_conv_nhwc_bf16_returns_grads_in_each_tensors_dtype():
    x = torch.randn(2, 7, 7, 4, dtype=torch.bfloat16, requires_grad=True)
    w = torch.randn(8, 4, 3, 3, requires_grad=True)
    b = torch.randn(8, requires_grad=True)
    out = conv_nhwc(x, w, b, 2)
    assert out.dtype == torch.bfloat16
    out.float().sum().backward()
    assert x.grad.dtype == torch.bfloat16 and w.grad.dtype == torch.float32
    assert b.grad.dtype == torch.float32


def test_conv_nhwc_rejects_bad_input():
    w, b = torch.zeros(4, 3, 3, 3), torch.zeros(4)
    with pytest.raises(ValueError, match="4-d"):
        conv_nhwc(torch.zeros(5, 5, 3), w, b)
    with pytest.raises(ValueError, match="channels"):
        conv_nhwc(torch.zeros(1, 5, 5, 2), w, b)
    with pytest.raises(ValueError, match="exceeds"):
        conv_nhwc(torch.zeros(1, 2, 5, 3), w, b)


@pytest.mark.parametrize("shape", [(25, 25, 15), (21, 27, 4)])
def test_fast_forward_equals_plain_forward(shape):
    net = make_network("safelife-cnn", shape, 9, seed=3, dense_width=64, dense_depth=2)
    obs = (torch.rand(12, *shape, generator=torch.Generator().manual_seed(1)) < 0.05).byte()
    fast, plain = net(obs), net.forward_reference(obs)
    for a, r in zip(fast, plain, strict=True):
        assert a.dtype == torch.float32
        torch.testing.assert_close(a, r, rtol=1e-5, atol=1e-6)
    g_fast = torch.autograd.grad(fast[0][:, 2].sum() + fast[1].sum(), list(net.parameters()))
    g_plain = torch.autograd.grad(plain[0][:, 2].sum() + plain[1].sum(), list(net.parameters()))
    for a, r in zip(g_fast, g_plain, strict=True):
        torch.testing.assert_close(a, r, rtol=1e-4, atol=1e-6)


def _fixed_batch(n: int = 64):
    """Real prune-still observations (random play) and a plausible PPO batch on them."""
    from sarl_marl.vector import SafeLifeVectorEnv

    env = SafeLifeVectorEnv(num_envs=16, task="prune-still", seed=4, agents=("task",))
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=4)
    frames = []
    while len(frames) * 16 < n:
        frames.append(np.asarray(obs)[:, 0].copy())
        obs, *_ = env.step(rng.integers(0, 9, (16, 1)))
    obs = torch.from_numpy(np.concatenate(frames)[:n])
    gen = torch.Generator().manual_seed(5)
    return obs, torch.randint(0, 9, (n,), generator=gen), torch.randn(n, generator=gen)


@pytest.mark.parametrize("distance", [None, "js"])
def test_bf16_loss_and_gradients_agree_with_fp32(distance):
    obs, actions, noise = _fixed_batch()
    shape, losses, grads = (25, 25, 15), {}, {}
    target = make_network("safelife-cnn", shape, 9, seed=8)
    with torch.no_grad():
        fixed = target(obs)[0]
    for precision in ("fp32", "bf16"):
        cfg = TrainConfig(precision=precision, beta=1.0)  # a distance term that matters
        learner = Learner(make_network("safelife-cnn", shape, 9, seed=7), cfg, 16, shape, 9, 1, 2)
        with torch.no_grad():  # old policy = the fp32 network, nudged (ratios near 1)
            logp_all, value = learner.policy(obs)
        batch = Batch(obs=obs, actions=actions,
                      logp=logp_all.gather(1, actions[:, None])[:, 0] + 0.05 * noise,
                      values=value, advantages=noise, returns=value + noise.flip(0))  # fmt: skip
        dist = make_distance(distance, 9) if distance else None
        loss, parts = learner.loss(batch, torch.arange(len(batch)), fixed if dist else None, dist,
                                   cfg.beta_value)  # fmt: skip
        assert loss.dtype == torch.float32 and torch.isfinite(parts).all()
        losses[precision] = float(loss.detach())
        grads[precision] = torch.autograd.grad(loss, list(learner.policy.parameters()))
    assert abs(losses["bf16"] - losses["fp32"]) <= LOSS_RTOL * abs(losses["fp32"]) + LOSS_ATOL
    for g16, g32 in zip(grads["bf16"], grads["fp32"], strict=True):
        cos = F.cosine_similarity(g16.flatten(), g32.flatten(), dim=0)
        assert cos >= MIN_COSINE, f"gradient cosine {float(cos):.4f} < {MIN_COSINE}"


def test_precision_and_device_are_validated():
    with pytest.raises(ValueError, match="precision"):
        TrainConfig(precision="fp16").validate()
    with pytest.raises(ValueError, match="device"):
        TrainConfig(device="tpu").validate()
    with pytest.raises(ValueError, match="precision"):
        Compute.create("half")
    if not torch.cuda.is_available():
        assert resolve_device("auto") == torch.device("cpu")
        with pytest.raises(ValueError, match="cuda"):
            Compute.create("fp32", "cuda")
        with pytest.raises(ValueError, match="cuda"):
            Trainer(TrainConfig(device="cuda", envs=2, tensorboard=False), fake_factory)


def test_bf16_training_is_deterministic_and_close_to_fp32():
    def run(precision):
        cfg = TrainConfig(method="sarl-js", precision=precision, envs=3, steps_per_env=6,
                          tensorboard=False, progress=False, dense_width=32, seed=2)  # fmt: skip
        tr = Trainer(cfg, fake_factory)
        stats = [tr.iterate() for _ in range(3)]
        return stats, [p.detach().clone() for p in tr.task.policy.parameters()]

    a, pa = run("bf16")
    b, pb = run("bf16")
    assert a == b and all(torch.equal(x, y) for x, y in zip(pa, pb, strict=True))
    c, _ = run("fp32")
    assert a[0]["task/loss"] == pytest.approx(c[0]["task/loss"], rel=0.05, abs=1e-2)


def test_evaluation_runs_the_network_on_unfinished_levels_only():
    from sarl_marl.trainers.champions import evaluate
    from sarl_marl.trainers.envs import EnvRequest

    net = make_network("safelife-cnn", (25, 25, 15), 9, seed=0, dense_width=16)
    sizes = []

    def policy(obs):
        sizes.append(obs.shape[0])
        return net(obs)

    policy.parameters = net.parameters
    req = EnvRequest(num_envs=6, agents=("task",), seed=3, levels=[0, 1, 2, 3, 4, 0],
                     training=False)  # fmt: skip
    res = evaluate(policy, fake_factory, req, seed=1, compute=Compute.create("bf16"))
    assert len(set(res.per_level["length"])) > 1  # levels end at different steps
    assert sizes[0] == 6 and sizes == sorted(sizes, reverse=True) and sizes[-1] >= 1
    assert sum(sizes) == res.per_level["length"].sum()  # one row per level per step played
    again = evaluate(policy, fake_factory, req, seed=1, compute=Compute.create("bf16"))
    assert np.array_equal(again.per_level["length"], res.per_level["length"])


def test_bf16_inference_weights_follow_parameter_updates():
    import copy

    net = make_network("safelife-cnn", (25, 25, 15), 9, seed=1, dense_width=32)
    obs = (torch.rand(4, 25, 25, 15, generator=torch.Generator().manual_seed(2)) < 0.05).byte()
    opt = torch.optim.Adam(net.parameters(), lr=0.1, fused=True)
    bf16 = Compute.create("bf16")

    def infer(module):
        with torch.inference_mode(), bf16.autocast():
            return module(obs)[0]

    before = infer(net)
    with bf16.autocast():
        loss = net(obs)[0][:, 1].sum()
    loss.backward()
    opt.step()  # in-place update: the cached bf16 weights must be remade
    after = infer(net)
    assert not torch.equal(before, after)
    torch.testing.assert_close(after, infer(copy.deepcopy(net)), rtol=0, atol=0)
    net.load_state_dict(make_network("safelife-cnn", (25, 25, 15), 9, seed=1,
                                     dense_width=32).state_dict())  # fmt: skip
    torch.testing.assert_close(infer(net), before, rtol=0, atol=0)
