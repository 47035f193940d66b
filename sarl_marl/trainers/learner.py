"""One learning agent: network, optimiser, rollout storage, sampler, PPO update.

The update reads top-down: targets (SafeLife or GAE), flatten the active
transitions, then epochs × minibatches of PPO loss (+ β·distance to a fixed target
distribution when one is given).

Device and precision (:mod:`.precision`): the network, optimiser, rollout and sampler
live on ``cfg.device``; observations are moved there for inference. With
``cfg.precision == "bf16"`` every forward runs under bfloat16 autocast; the network
returns float32 log-probabilities and values, so everything after it (sampling, PPO
losses, the distance term, advantages) is float32, and backward runs outside autocast.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch import Tensor, nn

from . import ppo
from .config import TrainConfig
from .policies import ActionSampler
from .precision import Compute
from .rollout import Batch, Rollout


@dataclass
class UpdateStats:
    loss: float
    policy_loss: float
    value_loss: float
    entropy: float
    value: float
    advantage: float
    distance: float
    transitions: int
    approx_kl: float
    """Mean KL(acting policy ‖ updated policy) over the minibatches, estimated from the
    ratios ρ as E[(ρ − 1) − log ρ]: how far each update moved the policy."""
    clip_fraction: float
    """Share of transitions whose ratio left [1 − ε, 1 + ε]."""
    explained_variance: float
    """1 − Var(returns − values) / Var(returns) of the batch before the update."""

    def as_dict(self, prefix: str) -> dict[str, float]:
        return {f"{prefix}/{k}": float(v) for k, v in self.__dict__.items()}


def explained_variance(values: Tensor, returns: Tensor) -> float:
    """1 − Var(returns − values) / Var(returns); NaN-free (0 when returns are constant)."""
    var = float(returns.float().var(unbiased=False)) if returns.numel() > 1 else 0.0
    if var == 0.0:
        return 0.0
    return 1.0 - float((returns - values).float().var(unbiased=False)) / var


class Learner:
    """Network + Adam + rollout + sampler + minibatch RNG of one agent."""

    def __init__(
        self,
        policy: nn.Module,
        cfg: TrainConfig,
        num_envs: int,
        obs_shape: tuple[int, ...],
        num_actions: int,
        sample_seed: int,
        shuffle_seed: int,
        trainable: bool = True,
    ):
        self.compute = Compute.create(cfg.precision, cfg.device)
        device = self.compute.device
        self.policy = policy.to(device)
        self.cfg = cfg
        self.trainable = trainable
        self.optimizer = (
            torch.optim.Adam(policy.parameters(), lr=cfg.lr, fused=True) if trainable else None
        )
        self.rollout = (
            Rollout(cfg.steps_per_env, num_envs, obs_shape, device) if trainable else None
        )
        self.sampler = ActionSampler(num_envs, num_actions, sample_seed, device)
        self.shuffle_rng = np.random.default_rng(shuffle_seed)
        if not trainable:
            policy.requires_grad_(False)

    @classmethod
    def build(cls, cfg: TrainConfig, obs_shape: tuple[int, ...], num_actions: int,
              init_seed: int, sample_seed: int, shuffle_seed: int,
              trainable: bool = True) -> Learner:  # fmt: skip
        """A learner with ``cfg``'s network, its weights drawn from ``init_seed``."""
        from .policies import network_for

        net = network_for(cfg, obs_shape, num_actions, init_seed)
        return cls(net, cfg, cfg.envs, obs_shape, num_actions, sample_seed, shuffle_seed,
                   trainable=trainable)  # fmt: skip

    # --- acting ---------------------------------------------------------------------
    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        """The network on a batch (moved to the device), in the learner's precision."""
        with self.compute.autocast():
            return self.policy(obs.to(self.compute.device, non_blocking=True))

    @torch.inference_mode()
    def act(self, obs: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """(actions, log-prob of each action, value) for a (N, H, W, C) batch, on the
        learner's device."""
        logp, value = self.forward(obs)
        actions = self.sampler.sample(logp)
        return actions, logp.gather(1, actions[:, None])[:, 0], value

    @torch.inference_mode()
    def value(self, obs: Tensor) -> Tensor:
        return self.forward(obs)[1]

    def record_act(self, t: int, obs: Tensor) -> Tensor:
        """Act on a (N, H, W, C) batch and store row ``t`` of the rollout (observation,
        action, its log-probability, value); returns the actions."""
        a, lp, v = self.act(obs)
        r = self.rollout
        r.obs[t].copy_(obs)
        r.actions[t].copy_(a)
        r.logp[t].copy_(lp)
        r.values[t].copy_(v)
        return a

    def record_outcome(self, t: int, rewards: np.ndarray, active: np.ndarray, ended: np.ndarray,
                       truncated: np.ndarray, final_obs: np.ndarray | None) -> None:  # fmt: skip
        """Store the outcome of row ``t`` ((N,) arrays): the reward of live rows, the flags,
        and the bootstrap V(final observation) of live truncated rows under
        ``truncation == "bootstrap"`` (``final_obs`` (N, H, W, C), needed only then)."""
        r = self.rollout
        r.rewards[t].copy_(torch.from_numpy(rewards * active))
        r.active[t].copy_(torch.from_numpy(active))
        r.ended[t].copy_(torch.from_numpy(ended & active))
        r.bootstrap[t].zero_()
        cut = truncated & active
        if self.cfg.truncation == "bootstrap" and cut.any():
            idx = np.flatnonzero(cut)
            r.bootstrap[t, torch.from_numpy(idx)] = self.value(torch.from_numpy(final_obs[idx]))

    @torch.inference_mode()
    def log_probs(self, obs: Tensor, chunk: int = 512) -> Tensor:
        """Log-probabilities on a batch, detached (used as a fixed target)."""
        parts = [self.forward(obs[i : i + chunk])[0] for i in range(0, obs.shape[0], chunk)]
        return torch.cat(parts) if parts else torch.zeros(0, device=self.compute.device)

    # --- learning -------------------------------------------------------------------
    def targets(self) -> tuple[Tensor, Tensor]:
        r, cfg = self.rollout, self.cfg
        fn = ppo.safelife_targets if cfg.advantage == "safelife" else ppo.gae_targets
        values = r.values * r.active
        return fn(r.rewards, values, r.ended, r.bootstrap, r.next_value, cfg.gamma, cfg.lam)

    def prepare(self) -> Batch | None:
        """Targets of the current window and its active transitions (None if none)."""
        if not self.trainable:
            raise ValueError("this learner is frozen (zero-shot safe agent)")
        adv, ret = self.targets()
        batch = self.rollout.batch(adv, ret)
        return batch if len(batch) > 0 else None

    def optimize(
        self,
        batch: Batch,
        fixed: Tensor | None = None,
        distance: Callable[[Tensor, Tensor], Tensor] | None = None,
        beta: float = 0.0,
    ) -> UpdateStats:
        """Epochs × minibatches of the PPO loss (+ β·D to the fixed ``fixed`` log-probs)."""
        totals = torch.zeros(7, device=self.compute.device)
        count = 0
        for _ in range(self.cfg.epochs):
            for idx in ppo.minibatch_splits(
                len(batch),
                self.cfg.num_minibatches,
                self.shuffle_rng,
                self.cfg.safelife_minibatches,
            ):
                mb = torch.from_numpy(idx).to(self.compute.device)
                totals += self._step(batch, mb, fixed, distance, beta)
                count += 1
        m = (totals / max(count, 1)).tolist()
        return UpdateStats(
            loss=m[0],
            policy_loss=m[1],
            value_loss=m[2],
            entropy=m[3],
            value=float(batch.values.mean()),
            advantage=float(batch.advantages.mean()),
            distance=m[4],
            transitions=len(batch),
            approx_kl=m[5],
            clip_fraction=m[6],
            explained_variance=explained_variance(batch.values, batch.returns),
        )

    def loss(
        self,
        batch: Batch,
        mb: Tensor,
        fixed: Tensor | None = None,
        distance: Callable[[Tensor, Tensor], Tensor] | None = None,
        beta: float = 0.0,
    ) -> tuple[Tensor, Tensor]:
        """The minibatch ``mb`` loss (float32, differentiable) and its detached parts
        (loss, policy, value, entropy, distance, approximate KL to the acting policy,
        fraction of clipped ratios)."""
        logp_all, value = self.forward(batch.obs.index_select(0, mb))
        return self.ppo_loss(logp_all, value, batch, mb, fixed, distance, beta)

    def ppo_loss(
        self,
        logp_all: Tensor,
        value: Tensor,
        batch: Batch,
        mb: Tensor,
        fixed: Tensor | None = None,
        distance: Callable[[Tensor, Tensor], Tensor] | None = None,
        beta: float = 0.0,
    ) -> tuple[Tensor, Tensor]:
        """:meth:`loss` on the network's outputs for the minibatch ``mb``."""
        cfg = self.cfg
        logp = logp_all.gather(1, batch.actions[mb, None])[:, 0]
        adv = batch.advantages[mb]
        if cfg.normalize_value:
            adv = ppo.normalize(adv)
        pol = ppo.policy_loss(logp, batch.logp[mb], adv, cfg.policy_clip)
        val = ppo.value_loss(value, batch.values[mb], batch.returns[mb], cfg.value_clip)
        ent_term, mean_h = ppo.entropy_term(logp_all.exp(), cfg.entropy_coef, cfg.entropy_clip)
        loss = pol + cfg.value_coef * val + ent_term
        dist = torch.zeros((), device=loss.device)
        if fixed is not None:
            dist = distance(logp_all, fixed[mb])
            loss = loss + beta * dist
        with torch.no_grad():
            log_ratio = logp - batch.logp[mb]
            approx_kl = ((log_ratio.exp() - 1) - log_ratio).mean()  # k3: unbiased, >= 0
            clipped = ((log_ratio.exp() - 1).abs() > cfg.policy_clip).float().mean()
        return loss, torch.stack([loss, pol, val, mean_h, dist, approx_kl, clipped]).detach()

    def _step(self, batch: Batch, mb: Tensor, fixed, distance, beta: float) -> Tensor:
        loss, parts = self.loss(batch, mb, fixed, distance, beta)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        return parts

    # --- state ------------------------------------------------------------------------
    def state_dict(self) -> dict:
        state = {
            "policy": self.policy.state_dict(),
            "sampler": self.sampler.generator.get_state(),
            "shuffle_rng": self.shuffle_rng.bit_generator.state,
        }
        if self.optimizer is not None:
            state["optimizer"] = self.optimizer.state_dict()
        return state

    def load_state_dict(self, state: dict) -> None:
        from .checkpoint import restore_generator

        self.policy.load_state_dict(state["policy"])
        try:
            self.sampler.generator.set_state(state["sampler"])
        except RuntimeError as exc:
            raise ValueError(
                f"checkpoint sampler state does not fit a {self.compute.device} generator "
                f"(saved on another device type?): {exc}"
            ) from exc
        self.shuffle_rng = restore_generator(state["shuffle_rng"])
        if self.optimizer is not None:
            if "optimizer" not in state:
                raise ValueError("checkpoint lacks the optimiser state of a trainable agent")
            self.optimizer.load_state_dict(state["optimizer"])
