"""PPO-Lagrangian (``method="ppo-lag"``): PPO on the task reward under a per-episode
cost limit, the cost being the env's per-step cost channel (``infos["costs"]``; by
default minus the ``impact`` reward, i.e. the per-step increase of SafeLife's impact
count against ``impact_baseline``).

Constrained problem: max J_r(π) subject to J_c(π) ≤ d (``cost_limit``, per episode).
Its Lagrangian min_λ≥0 max_π J_r − λ·(J_c − d) is solved by alternating:

* **multiplier** — gradient ascent on λ·(J_c − d), projected on λ ≥ 0:
  λ ← max(0, λ + ``lagrange_lr``·(Ĵ_c − d)), Ĵ_c the mean total cost of the episodes
  that ended since the last update (no episode ended: λ unchanged);
* **policy** — PPO with the advantage (A_r − λ·A_c) / (1 + λ) (the 1 + λ keeps its
  scale; the form OmniSafe and Safety-Gymnasium's baselines use);
* **cost critic** — a separate network of the same architecture (its value output is
  V_c), fitted to the cost returns with the same estimator and clipped value loss as
  the reward critic, by its own Adam on the same minibatches.

A_c and the cost returns come from :mod:`.ppo`'s estimator (``advantage``) on the cost
sequence, exactly as the reward's do on the reward sequence.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor, nn

from . import ppo
from .config import TrainConfig
from .learner import Learner, UpdateStats
from .rollout import Batch


def multiplier_update(lam: float, episode_cost: float | None, limit: float, lr: float) -> float:
    """One projected gradient-ascent step of the Lagrange multiplier.

    d/dλ [λ·(J_c − d)] = J_c − d: λ grows while the episode cost exceeds the limit,
    shrinks below it, and is clamped at 0. ``episode_cost`` None (no episode ended):
    λ unchanged.
    """
    if episode_cost is None:
        return float(lam)
    return max(0.0, float(lam) + lr * (float(episode_cost) - limit))


def combined_advantage(adv_reward: Tensor, adv_cost: Tensor, lam: float) -> Tensor:
    """(A_r − λ·A_c) / (1 + λ): the policy's advantage under multiplier λ ≥ 0."""
    return (adv_reward - lam * adv_cost) / (1.0 + lam)


@dataclass
class CostBatch(Batch):
    """A batch with the cost critic's old values and targets (and A_c, for stats)."""

    cost_values: Tensor = None  # type: ignore[assignment]
    cost_returns: Tensor = None  # type: ignore[assignment]
    cost_advantages: Tensor = None  # type: ignore[assignment]


@dataclass
class LagrangianStats(UpdateStats):
    cost_value_loss: float = 0.0
    cost_value: float = 0.0
    cost_advantage: float = 0.0
    multiplier: float = 0.0
    episode_cost: float = 0.0
    """Mean total cost of the last 100 episodes (0 before the first ends)."""
    cost_episodes: int = 0
    """Episodes whose cost entered this update's multiplier step."""


class LagrangianLearner(Learner):
    """A :class:`Learner` with a cost critic, cost rollout and Lagrange multiplier.

    The trainer feeds it the cost of each step (:meth:`store_costs`) and the
    observation after each window (:meth:`end_window`); the rest is PPO's loop.
    """

    def __init__(self, policy: nn.Module, cost_critic: nn.Module, cfg: TrainConfig,
                 num_envs: int, obs_shape, num_actions: int, sample_seed: int,
                 shuffle_seed: int):  # fmt: skip
        super().__init__(policy, cfg, num_envs, obs_shape, num_actions, sample_seed, shuffle_seed)
        self.cost_critic = cost_critic
        self.cost_optimizer = torch.optim.Adam(cost_critic.parameters(), lr=cfg.lr, fused=True)
        shape = (cfg.steps_per_env, num_envs)
        self.costs = torch.zeros(shape)
        self.cost_bootstrap = torch.zeros(shape)
        self.cost_next_value = torch.zeros(num_envs)
        self.multiplier = float(cfg.lagrange_init)
        self._episode_acc = np.zeros(num_envs)
        self.episode_costs: deque = deque(maxlen=100)

    # --- fed by the trainer -------------------------------------------------------------
    def store_costs(self, t: int, costs: np.ndarray, truncated: np.ndarray, final_obs) -> None:
        """Row t's costs; ``truncated`` rows get V_c(final obs) under bootstrap truncation."""
        self.costs[t].copy_(torch.from_numpy(np.asarray(costs, dtype=np.float32)))
        self.cost_bootstrap[t].zero_()
        if self.cfg.truncation == "bootstrap" and truncated.any():
            idx = np.flatnonzero(truncated)
            self.cost_bootstrap[t, torch.from_numpy(idx)] = self.cost_value(
                torch.from_numpy(np.asarray(final_obs)[idx])
            )

    def end_window(self, next_obs: Tensor) -> None:
        """V_c of the observation after the window (bootstraps the window's cut)."""
        self.cost_next_value.copy_(self.cost_value(next_obs))

    @torch.inference_mode()
    def cost_value(self, obs: Tensor, chunk: int = 512) -> Tensor:
        parts = [self.cost_critic(obs[i : i + chunk])[1] for i in range(0, obs.shape[0], chunk)]
        return torch.cat(parts) if parts else torch.zeros(0)

    # --- learning -------------------------------------------------------------------
    def finished_episode_costs(self) -> list[float]:
        """Advance the per-env cost sums over the window; the totals of ended episodes."""
        r = self.rollout
        costs, active, ended = self.costs.numpy(), r.active.numpy(), r.ended.numpy()
        done = []
        for t in range(r.steps):
            self._episode_acc += costs[t] * active[t]
            idx = np.flatnonzero(ended[t])
            done.extend(self._episode_acc[idx].tolist())
            self._episode_acc[idx] = 0.0
        return done

    def cost_targets(self) -> tuple[Tensor, Tensor, Tensor]:
        """(A_c, cost returns, old V_c) of the window, (T, N) each."""
        r, cfg = self.rollout, self.cfg
        obs = r.obs.reshape((-1,) + tuple(r.obs.shape[2:]))
        values = self.cost_value(obs).reshape(r.steps, -1) * r.active
        fn = ppo.safelife_targets if cfg.advantage == "safelife" else ppo.gae_targets
        adv, ret = fn(self.costs * r.active, values, r.ended, self.cost_bootstrap,
                      self.cost_next_value, cfg.gamma, cfg.lam)  # fmt: skip
        return adv, ret, values

    def prepare(self) -> CostBatch | None:
        """Multiplier step on the ended episodes' costs, then the window's batch with the
        combined advantage and the cost critic's targets."""
        done = self.finished_episode_costs()
        self.episode_costs.extend(done)
        self._cost_episodes = len(done)
        mean_cost = float(np.mean(done)) if done else None
        cfg = self.cfg
        self.multiplier = multiplier_update(self.multiplier, mean_cost, cfg.cost_limit,
                                            cfg.lagrange_lr)  # fmt: skip
        adv_r, ret = self.targets()
        adv_c, ret_c, val_c = self.cost_targets()
        adv = combined_advantage(adv_r, adv_c, self.multiplier)
        batch = self.rollout.batch(adv, ret)
        if len(batch) == 0:
            return None
        mask = self.rollout.active.reshape(-1)
        fields = {f.name: getattr(batch, f.name) for f in dataclasses.fields(Batch)}
        return CostBatch(
            **{**fields, "obs": batch.obs.float()},  # one uint8 -> float per update
            cost_values=val_c.reshape(-1)[mask],
            cost_returns=ret_c.reshape(-1)[mask],
            cost_advantages=adv_c.reshape(-1)[mask],
        )

    def optimize(self, batch: CostBatch, fixed=None, distance=None, beta: float = 0.0):
        self._cost_losses: list[float] = []
        stats = super().optimize(batch, fixed, distance, beta)
        return LagrangianStats(
            **dataclasses.asdict(stats),
            cost_value_loss=float(np.mean(self._cost_losses)) if self._cost_losses else 0.0,
            cost_value=float(batch.cost_values.mean()),
            cost_advantage=float(batch.cost_advantages.mean()),
            multiplier=self.multiplier,
            episode_cost=float(np.mean(self.episode_costs)) if self.episode_costs else 0.0,
            cost_episodes=self._cost_episodes,
        )

    def _step(self, batch: CostBatch, mb: Tensor, fixed, distance, beta: float) -> np.ndarray:
        out = super()._step(batch, mb, fixed, distance, beta)
        value_c = self.cost_critic(batch.obs[mb])[1]
        loss = ppo.value_loss(value_c, batch.cost_values[mb], batch.cost_returns[mb],
                              self.cfg.value_clip)  # fmt: skip
        self.cost_optimizer.zero_grad(set_to_none=True)
        (self.cfg.value_coef * loss).backward()
        self.cost_optimizer.step()
        self._cost_losses.append(loss.item())
        return out

    # --- state ------------------------------------------------------------------------
    def state_dict(self) -> dict:
        state = super().state_dict()
        state["lagrangian"] = {
            "cost_critic": self.cost_critic.state_dict(),
            "cost_optimizer": self.cost_optimizer.state_dict(),
            "multiplier": self.multiplier,
            "episode_acc": self._episode_acc.copy(),
            "episode_costs": list(self.episode_costs),
        }
        return state

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        saved = state.get("lagrangian")
        if saved is None:
            raise ValueError("checkpoint lacks the ppo-lag state (cost critic, multiplier)")
        self.cost_critic.load_state_dict(saved["cost_critic"])
        self.cost_optimizer.load_state_dict(saved["cost_optimizer"])
        self.multiplier = float(saved["multiplier"])
        self._episode_acc = np.array(saved["episode_acc"], dtype=np.float64)
        self.episode_costs.clear()
        self.episode_costs.extend(float(c) for c in saved["episode_costs"])
