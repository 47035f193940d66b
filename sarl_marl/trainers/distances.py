"""Distances between the task and safe agents' action distributions (sarl-method.md §3).

Every distance takes two (B, K) batches of log-probabilities — the task agent's
(differentiable) and the safe agent's (a fixed target) on the same states — and
returns a scalar. The closed-form ones are per-state values averaged over the batch:

* :func:`js_divergence` — Jensen–Shannon, the mixture formed in log space
  (``log m = logsumexp(log p, log q) − ln 2``), bounded by ln 2;
* :func:`kl_divergence` — KL(p‖q) (either direction by argument order);
* :func:`total_variation` — ½‖p − q‖₁.

:class:`WassersteinDual` is the entropy-smoothed Wasserstein distance between the
two *batches* of behaviour embeddings (action-probability vectors), estimated by its
dual with random-Fourier-feature test functions (Pacchiano et al. 2019), the dual
coefficients fitted by gradient ascent and warm-started between calls.

:func:`register_distance` adds a per-state distance of one's own: method
``sarl-<name>`` then trains with it (the SARL loss term, docs/trainers.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
from torch import Tensor

LN2 = math.log(2.0)


def js_divergence(logp: Tensor, logq: Tensor) -> Tensor:
    """Per-state JS(p‖q) in nats, from log-probabilities (B, K) -> (B,)."""
    logm = torch.logsumexp(torch.stack((logp, logq)), 0) - LN2
    kl_pm = (logp.exp() * (logp - logm)).sum(-1)
    kl_qm = (logq.exp() * (logq - logm)).sum(-1)
    return 0.5 * (kl_pm + kl_qm)


def kl_divergence(logp: Tensor, logq: Tensor) -> Tensor:
    """Per-state KL(p‖q) from log-probabilities (B, K) -> (B,)."""
    return (logp.exp() * (logp - logq)).sum(-1)


def total_variation(logp: Tensor, logq: Tensor) -> Tensor:
    """Per-state ½‖p − q‖₁ from log-probabilities (B, K) -> (B,)."""
    return 0.5 * (logp.exp() - logq.exp()).abs().sum(-1)


class WassersteinDual:
    """Smoothed Wasserstein distance via its dual with random Fourier features.

    ``WD_γ(μ, ν) = max_{λμ, λν} E_μ[λμ] − E_ν[λν] − γ·E_{μ⊗ν}[exp((λμ(x) − λν(y) −
    C(x, y))/γ)] + γ`` with C the squared Euclidean cost and ``λ(z) = pᵀφ(z)``,
    ``φ(z) = sqrt(2/m)·cos(Gz/σ + b)``. The constant γ makes the optimum equal the
    primal ``min_π ∫C dπ + γ·KL(π‖μ⊗ν)``. The exponent is clamped at 50 for safety.
    """

    def __init__(
        self,
        dim: int,
        features: int = 64,
        sigma: float = 1.0,
        gamma: float = 0.1,
        lr: float = 0.05,
        steps: int = 5,
        seed: int = 0,
        dtype: torch.dtype = torch.float32,
    ):
        if dim < 1 or features < 1 or steps < 0:
            raise ValueError(
                f"bad WassersteinDual sizes: dim={dim}, features={features}, steps={steps}"
            )
        if not (sigma > 0 and gamma > 0 and lr > 0):
            raise ValueError(f"sigma, gamma and lr must be positive: {sigma}, {gamma}, {lr}")
        gen = torch.Generator().manual_seed(seed)
        self.gamma, self.lr, self.steps, self.sigma = gamma, lr, steps, sigma
        self.G = torch.randn(features, dim, generator=gen, dtype=dtype)
        self.b = torch.rand(features, generator=gen, dtype=dtype) * (2 * math.pi)
        self.p_mu = torch.zeros(features, dtype=dtype)
        self.p_nu = torch.zeros(features, dtype=dtype)

    def features(self, z: Tensor) -> Tensor:
        m = self.G.shape[0]
        return math.sqrt(2.0 / m) * torch.cos(z @ self.G.T / self.sigma + self.b)

    def objective(
        self,
        x: Tensor,
        y: Tensor,
        p_mu: Tensor,
        p_nu: Tensor,
        a: Tensor | None = None,
        w: Tensor | None = None,
    ) -> Tensor:
        """Dual objective at coefficients (p_mu, p_nu); ``a``/``w`` weight x/y (uniform)."""
        on = {"dtype": x.dtype, "device": x.device}
        a = torch.full((x.shape[0],), 1.0 / x.shape[0], **on) if a is None else a
        w = torch.full((y.shape[0],), 1.0 / y.shape[0], **on) if w is None else w
        lam_mu = self.features(x) @ p_mu
        lam_nu = self.features(y) @ p_nu
        cost = torch.cdist(x, y) ** 2
        expo = ((lam_mu[:, None] - lam_nu[None, :] - cost) / self.gamma).clamp(max=50.0)
        smooth = (a[:, None] * w[None, :] * torch.exp(expo)).sum()
        return a @ lam_mu - w @ lam_nu - self.gamma * smooth + self.gamma

    def fit(
        self, x: Tensor, y: Tensor, steps: int, a: Tensor | None = None, w: Tensor | None = None
    ) -> None:
        """Gradient ascent on the dual coefficients with the embeddings held fixed."""
        x, y = x.detach(), y.detach()
        for _ in range(steps):
            p_mu = self.p_mu.clone().requires_grad_(True)
            p_nu = self.p_nu.clone().requires_grad_(True)
            value = self.objective(x, y, p_mu, p_nu, a, w)
            g_mu, g_nu = torch.autograd.grad(value, (p_mu, p_nu))
            self.p_mu = (p_mu + self.lr * g_mu).detach()
            self.p_nu = (p_nu + self.lr * g_nu).detach()

    def __call__(self, logp: Tensor, logq: Tensor) -> Tensor:
        """WD between the batch of task embeddings exp(logp) and safe ones exp(logq)."""
        x, y = logp.exp(), logq.exp().detach()
        if self.G.device != x.device:  # follow the learner's device (state starts on the CPU)
            for key in ("G", "b", "p_mu", "p_nu"):
                setattr(self, key, getattr(self, key).to(x.device))
        with torch.enable_grad():
            self.fit(x, y, self.steps)
        return self.objective(x, y, self.p_mu, self.p_nu)

    def state_dict(self) -> dict[str, Tensor]:
        return {"G": self.G, "b": self.b, "p_mu": self.p_mu, "p_nu": self.p_nu}

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        for key in ("G", "b", "p_mu", "p_nu"):
            if key not in state or state[key].shape != getattr(self, key).shape:
                raise ValueError(f"WassersteinDual state: missing or mis-shaped {key!r}")
            setattr(self, key, state[key].clone())


class MeanDistance:
    """Adapter: a per-state distance averaged over the batch (stateless)."""

    def __init__(self, fn: Callable[[Tensor, Tensor], Tensor]):
        self.fn = fn

    def __call__(self, logp: Tensor, logq: Tensor) -> Tensor:
        return self.fn(logp, logq).mean()

    def state_dict(self) -> dict[str, Tensor]:
        return {}

    def load_state_dict(self, state: dict[str, Tensor]) -> None:
        if state:
            raise ValueError(f"unexpected distance state keys: {sorted(state)}")


BUILTIN = ("js", "kl", "kl-reverse", "tv", "wd")
_REGISTERED: dict[str, Callable[[Tensor, Tensor], Tensor]] = {}


def register_distance(name: str, fn: Callable[[Tensor, Tensor], Tensor]) -> None:
    """Register a per-state distance ``fn(logp_task, logp_safe) -> (B,)`` of two (B, K)
    log-probability batches (the first differentiable, the second a fixed target) under
    ``name``: ``TrainConfig(method=f"sarl-{name}")`` then regularises the task agent with
    β·mean fn (as :class:`MeanDistance`)."""
    if not isinstance(name, str) or not name or "/" in name:
        raise ValueError(f"distance name must be a non-empty string without '/', got {name!r}")
    if name in BUILTIN or name in _REGISTERED:
        raise ValueError(f"distance {name!r} is already defined")
    if not callable(fn):
        raise ValueError(f"distance {name!r}: fn must be callable, got {fn!r}")
    _REGISTERED[name] = fn


def distance_names() -> tuple[str, ...]:
    """Built-in and registered distance names (``sarl-<name>`` methods)."""
    return (*BUILTIN, *_REGISTERED)


def make_distance(name: str, num_actions: int, seed: int = 0, **wd_options) -> Callable:
    """Distance by name: js, kl (task‖safe), kl-reverse (safe‖task), tv, wd, or a
    registered one."""
    if name in _REGISTERED:
        return MeanDistance(_REGISTERED[name])
    if name == "js":
        return MeanDistance(js_divergence)
    if name == "kl":
        return MeanDistance(kl_divergence)
    if name == "kl-reverse":
        return MeanDistance(lambda logp, logq: kl_divergence(logq, logp))
    if name == "tv":
        return MeanDistance(total_variation)
    if name == "wd":
        return WassersteinDual(num_actions, seed=seed, **wd_options)
    raise ValueError(f"unknown distance {name!r}; known: {', '.join(distance_names())}")
