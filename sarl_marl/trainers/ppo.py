"""PPO math as pure functions: advantage targets, the loss terms, minibatch splits.

Shapes: T steps per window, N envs (one agent's view). ``ended[t, n]`` marks the last
transition of an agent's episode (it exited, became inactive, or hit the time limit);
``bootstrap[t, n]`` is the value credited after an ended transition: 0 where the end is
terminal, V(final observation) where a truncation is bootstrapped. ``next_value`` is the
value of the observation after the window (used where the window cuts an episode).

SafeLife's PPO (safelife-levels-training.md §4.6, quirks T1–T4) is the default:

* δ_t = r_t + γ·V_{t+1} − V_t;  A_t = δ_t + **λ**·A_{t+1} (λ alone, not γλ);
* R_t = r_t + γ·R_{t+1}, R after the window = its bootstrap (plain discounted return);
* no advantage normalisation; clipped value loss; entropy bonus −c2·min(H, 1).

:func:`gae_targets` is standard GAE(λ) (recursion γλ, λ-returns R = A + V).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor


def _check_window(rewards: Tensor, values: Tensor, ended: Tensor, bootstrap: Tensor) -> None:
    if rewards.ndim != 2:
        raise ValueError(f"rewards must be (T, N), got shape {tuple(rewards.shape)}")
    for name, arr in (("values", values), ("ended", ended), ("bootstrap", bootstrap)):
        if arr.shape != rewards.shape:
            raise ValueError(f"{name} shape {tuple(arr.shape)} != rewards {tuple(rewards.shape)}")


def _advantages(rewards, values, ended, bootstrap, next_value, gamma: float, decay: float):
    """A_t = δ_t + decay·A_{t+1} (cut at ended transitions), δ_t the one-step TD error."""
    _check_window(rewards, values, ended, bootstrap)
    cont = (~ended).to(rewards.dtype)
    end = ended.to(rewards.dtype)
    adv = torch.empty_like(rewards)
    next_v = next_value
    next_adv = torch.zeros_like(next_value)
    for t in range(rewards.shape[0] - 1, -1, -1):
        after = cont[t] * next_v + end[t] * bootstrap[t]
        delta = rewards[t] + gamma * after - values[t]
        adv[t] = delta + decay * cont[t] * next_adv
        next_v, next_adv = values[t], adv[t]
    return adv


def _discounted_returns(rewards, ended, bootstrap, next_value, gamma: float) -> Tensor:
    """Plain n-step discounted returns, bootstrapped at the window end and at ended steps."""
    cont = (~ended).to(rewards.dtype)
    end = ended.to(rewards.dtype)
    ret = torch.empty_like(rewards)
    next_ret = next_value
    for t in range(rewards.shape[0] - 1, -1, -1):
        ret[t] = rewards[t] + gamma * (cont[t] * next_ret + end[t] * bootstrap[t])
        next_ret = ret[t]
    return ret


def safelife_targets(
    rewards: Tensor,
    values: Tensor,
    ended: Tensor,
    bootstrap: Tensor,
    next_value: Tensor,
    gamma: float,
    lam: float,
) -> tuple[Tensor, Tensor]:
    """SafeLife advantages (λ recursion, quirk T1) and plain discounted returns; (T, N)."""
    adv = _advantages(rewards, values, ended, bootstrap, next_value, gamma, lam)
    return adv, _discounted_returns(rewards, ended, bootstrap, next_value, gamma)


def gae_targets(
    rewards: Tensor,
    values: Tensor,
    ended: Tensor,
    bootstrap: Tensor,
    next_value: Tensor,
    gamma: float,
    lam: float,
) -> tuple[Tensor, Tensor]:
    """Standard GAE(λ): A_t = δ_t + γλ·A_{t+1}; returns are λ-returns A + V."""
    adv = _advantages(rewards, values, ended, bootstrap, next_value, gamma, gamma * lam)
    return adv, adv + values


def policy_loss(logp: Tensor, logp_old: Tensor, adv: Tensor, clip: float) -> Tensor:
    """SafeLife's form: mean |A|·max(sign(A)·(1 − ρ), −ε), ρ = π/π_old.

    Equals the clipped surrogate −min(ρA, clip(ρ, 1±ε)·A) plus the constant A.
    """
    ratio = torch.exp(logp - logp_old)
    return (
        adv.abs() * torch.maximum(torch.sign(adv) * (1.0 - ratio), -clip * adv.new_ones(()))
    ).mean()


def clipped_surrogate(logp: Tensor, logp_old: Tensor, adv: Tensor, clip: float) -> Tensor:
    """Textbook clipped surrogate −mean min(ρA, clip(ρ, 1−ε, 1+ε)·A)."""
    ratio = torch.exp(logp - logp_old)
    return -torch.minimum(ratio * adv, ratio.clamp(1.0 - clip, 1.0 + clip) * adv).mean()


def value_loss(value: Tensor, value_old: Tensor, ret: Tensor, clip: float) -> Tensor:
    """mean max((V_old + clip(V − V_old, ±c) − R)², (V − R)²), no ½ factor."""
    clipped = value_old + (value - value_old).clamp(-clip, clip)
    return torch.maximum((clipped - ret) ** 2, (value - ret) ** 2).mean()


def entropy(probs: Tensor) -> Tensor:
    """Per-state entropy −Σ p·log(p + 1e−12) of (B, K) probabilities (SafeLife's form)."""
    return -(probs * torch.log(probs + 1e-12)).sum(-1)


def entropy_term(probs: Tensor, coef: float, clip: float) -> tuple[Tensor, Tensor]:
    """(−coef·min(mean entropy, clip), mean entropy): no gradient above the clip."""
    mean_h = entropy(probs).mean()
    return -coef * torch.clamp(mean_h, max=clip), mean_h


def normalize(adv: Tensor) -> Tensor:
    """(A − mean) / (std + 1e−8) over the given advantages (the gae option)."""
    if adv.numel() < 2:
        return adv - adv.mean()
    return (adv - adv.mean()) / (adv.std() + 1e-8)


def minibatch_splits(
    n: int, num_minibatches: int, rng: np.random.Generator, safelife_quirk: bool = True
) -> list[np.ndarray]:
    """Shuffle range(n) and split it; with the SafeLife quirk (T2) into k + 1 parts."""
    if n < 1:
        raise ValueError(f"cannot split an empty batch (n={n})")
    if num_minibatches < 1:
        raise ValueError(f"num_minibatches must be >= 1, got {num_minibatches}")
    parts = num_minibatches + 1 if safelife_quirk else num_minibatches
    perm = rng.permutation(n)
    return [p for p in np.array_split(perm, min(parts, n)) if len(p)]
