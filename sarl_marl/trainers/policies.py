"""Policy/value networks behind one small interface, and action sampling.

Interface (:class:`ActorCritic`): ``forward(obs)`` takes a (B, H, W, C) uint8 (or
float) batch of observations and returns ``(log_probs (B, K), value (B,))``. Any
``nn.Module`` with that forward plugs in; register a builder with
:func:`register_network` to make it selectable by name in the config.

The default ``safelife-cnn`` is SafeLife's network (safelife-levels-training.md §4.5):
conv 5×5/2 ×32, conv 3×3/2 ×64, conv 3×3/1 ×64 (ReLU, no padding), ``dense_depth``
dense layers of ``dense_width`` (ReLU), a softmax policy head and a value head (built
with ``cost_head=True``, also a cost value head on the same features, for ppo-lag's
``cost_critic="head"``). Framework-default initialisation, no normalisation layers.

Precision: the network computes in float32, or in bfloat16 inside
``torch.autocast(..., dtype=torch.bfloat16)`` (see :mod:`.precision`); its heads and
the log-softmax always run in float32 on float32 weights, so log-probabilities,
ratios and values keep float32 resolution.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Protocol

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .conv import conv_nhwc
from .precision import compute_dtype


class ActorCritic(Protocol):
    """What the trainers need from a network."""

    def __call__(self, obs: Tensor) -> tuple[Tensor, Tensor]: ...

    def parameters(self): ...


class SafeLifeCNN(nn.Module):
    """SafeLife's policy/value network over (B, H, W, C) observations."""

    def __init__(
        self,
        obs_shape: tuple[int, int, int],
        num_actions: int,
        dense_width=512,
        dense_depth=1,
        cost_head: bool = False,
    ):
        super().__init__()
        h, w, c = obs_shape
        self.conv = nn.Sequential(
            nn.Conv2d(c, 32, 5, stride=2),
            nn.ReLU(),
            nn.Conv2d(32, 64, 3, stride=2),
            nn.ReLU(),
            nn.Conv2d(64, 64, 3, stride=1),
            nn.ReLU(),
            nn.Flatten(),
        )
        with torch.no_grad():
            flat = self.conv(torch.zeros(1, c, w, h)).shape[1]
        layers: list[nn.Module] = []
        width = flat
        for _ in range(dense_depth):
            layers += [nn.Linear(width, dense_width), nn.ReLU()]
            width = dense_width
        self.dense = nn.Sequential(*layers)
        self.policy_head = nn.Linear(width, num_actions)
        self.value_head = nn.Linear(width, 1)
        # drawn last, so the other layers are those of a network without it (same seed)
        self.cost_head = nn.Linear(width, 1) if cost_head else None
        self._cast_key: tuple | None = None  # see _weights
        self._cast: tuple = ()

    def forward(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        """(log-probs (B, K), value (B,)) in float32 for a (B, H, W, C) batch."""
        return self._heads(self.features(obs))

    def forward_with_cost(self, obs: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """(log-probs, value, cost value (B,)) from one pass of the trunk; only for a
        network built with ``cost_head=True``."""
        if self.cost_head is None:
            raise ValueError("this network has no cost head (build it with cost_head=True)")
        hidden = self.features(obs)
        logp, value = self._heads(hidden)
        with torch.autocast(hidden.device.type, enabled=False):
            return logp, value, self.cost_head(hidden.float())[:, 0]

    def features(self, obs: Tensor) -> Tensor:
        """The trunk: the convolutions and dense layers, the last dense layer's output
        (B, dense_width) for a (B, H, W, C) batch (the heads' input).

        SafeLife convolves the transposed view (C, W, H). The same layer with its kernel
        transposed convolves (C, H, W), which is the (B, H, W, C) batch itself read
        channels-last: no copy of the input. On the CPU the first layer is oneDNN's
        convolution and the others :func:`conv_nhwc`; elsewhere all are ``conv2d``.
        """
        dtype = compute_dtype(obs.device.type)
        convs, dense = self._weights(dtype)
        (w, b, stride), *rest = convs
        h = F.relu(F.conv2d(obs.to(dtype).permute(0, 3, 1, 2), w, b, stride))
        if h.device.type == "cpu":
            h = h.permute(0, 2, 3, 1)
            for w, b, stride in rest:
                h = F.relu(conv_nhwc(h, w, b, stride))
            h = h.permute(0, 3, 2, 1).flatten(1)
        else:
            for w, b, stride in rest:
                h = F.relu(F.conv2d(h, w, b, stride))
            h = h.transpose(2, 3).flatten(1)
        for w, b in dense:
            h = F.relu(F.linear(h, w, b))
        return h

    def _weights(self, dtype: torch.dtype):
        """(conv (weight, bias, stride) list, dense (weight, bias) list) for a forward.

        The parameters themselves (kernels transposed, see :meth:`forward`), or, for a
        forward without gradient in a narrower dtype (inference under autocast), their
        casts to ``dtype`` (autocast would cast every weight at every call), kept until
        a parameter is replaced or changed in place where torch counts it (its version)
        or until a forward with gradient, which every optimiser step follows (torch's
        fused Adam does not count its in-place update).
        """
        convs = [(m.weight.transpose(2, 3), m.bias, m.stride[0])
                 for m in self.conv if isinstance(m, nn.Conv2d)]  # fmt: skip
        dense = [(m.weight, m.bias) for m in self.dense if isinstance(m, nn.Linear)]
        if torch.is_grad_enabled() or dtype == torch.float32:
            if torch.is_grad_enabled():
                self._cast_key = None
            return convs, dense
        key = (dtype, *((p.data_ptr(), p._version) for p in self.parameters()))
        if self._cast_key != key:
            self._cast = ([(w.to(dtype), b.to(dtype), s) for w, b, s in convs],
                          [(w.to(dtype), b.to(dtype)) for w, b in dense])  # fmt: skip
            self._cast_key = key
        return self._cast

    def forward_reference(self, obs: Tensor) -> tuple[Tensor, Tensor]:
        """The same function written plainly (SafeLife's transpose, then the layers)."""
        x = obs.permute(0, 3, 2, 1).to(compute_dtype(obs.device.type))
        return self._heads(self.dense(self.conv(x)))

    def _heads(self, hidden: Tensor) -> tuple[Tensor, Tensor]:
        with torch.autocast(hidden.device.type, enabled=False):
            h = hidden.float()
            return torch.log_softmax(self.policy_head(h), -1), self.value_head(h)[:, 0]


NetworkBuilder = Callable[..., nn.Module]
_NETWORKS: dict[str, NetworkBuilder] = {}


def register_network(name: str, builder: NetworkBuilder) -> None:
    """Make ``builder(obs_shape, num_actions, dense_width=, dense_depth=)`` selectable.

    A builder that also takes ``cost_head=True`` and then returns a network with a
    ``cost_head`` module and ``forward_with_cost(obs) -> (log_probs, value, cost_value)``
    serves ppo-lag's ``cost_critic="head"`` too (:func:`has_cost_head`)."""
    if not name or not isinstance(name, str):
        raise ValueError(f"network name must be a non-empty string, got {name!r}")
    _NETWORKS[name] = builder


def make_network(
    name: str,
    obs_shape: tuple[int, int, int],
    num_actions: int,
    seed: int,
    dense_width: int = 512,
    dense_depth: int = 1,
    cost_head: bool = False,
) -> nn.Module:
    """Build a registered network with its weights drawn from ``seed`` (global RNG
    untouched); ``cost_head``: with a cost value head (see :func:`register_network`)."""
    if name not in _NETWORKS:
        raise ValueError(f"unknown network {name!r}; known: {', '.join(sorted(_NETWORKS))}")
    if len(obs_shape) != 3:
        raise ValueError(f"obs_shape must be (H, W, C), got {obs_shape!r}")
    builder = _NETWORKS[name]
    extra = {}
    if cost_head:
        if "cost_head" not in inspect.signature(builder).parameters:
            raise ValueError(f"network {name!r} has no cost head option (cost_critic='head' "
                             "needs a builder taking cost_head=True)")  # fmt: skip
        extra["cost_head"] = True
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        net = builder(tuple(obs_shape), num_actions, dense_width=dense_width,
                      dense_depth=dense_depth, **extra)  # fmt: skip
    if cost_head and not has_cost_head(net):
        raise ValueError(f"network {name!r} built with cost_head=True has no cost head "
                         "(a cost_head module and forward_with_cost)")  # fmt: skip
    return net


def network_for(cfg, obs_shape: tuple[int, int, int], num_actions: int, seed: int,
                cost_head: bool = False) -> nn.Module:  # fmt: skip
    """:func:`make_network` with a TrainConfig's network, dense_width and dense_depth."""
    return make_network(cfg.network, obs_shape, num_actions, seed, dense_width=cfg.dense_width,
                        dense_depth=cfg.dense_depth, cost_head=cost_head)  # fmt: skip


def has_cost_head(net: nn.Module) -> bool:
    """Whether ``net`` carries a cost value head (``cost_head`` and ``forward_with_cost``)."""
    return getattr(net, "cost_head", None) is not None and callable(
        getattr(net, "forward_with_cost", None))  # fmt: skip


register_network("safelife-cnn", SafeLifeCNN)


class ActionSampler:
    """Samples actions from (B, K) probabilities by inverse CDF with its own generator.

    Buffers are allocated once for batch size ``batch`` on ``device`` (the generator
    too); :meth:`sample` writes into them.
    """

    def __init__(self, batch: int, num_actions: int, seed: int, device="cpu"):
        self.generator = torch.Generator(device).manual_seed(seed)
        self._u = torch.empty(batch, 1, device=device)
        self._cdf = torch.empty(batch, num_actions, device=device)
        self._out = torch.empty(batch, dtype=torch.int64, device=device)

    def sample(self, log_probs: Tensor) -> Tensor:
        """Sample one action per row; returns a view of an internal buffer."""
        n = log_probs.shape[0]
        if n > self._u.shape[0]:
            raise ValueError(f"batch {n} exceeds the sampler's capacity {self._u.shape[0]}")
        u, cdf, out = self._u[:n], self._cdf[:n], self._out[:n]
        torch.rand(u.shape, generator=self.generator, out=u)
        torch.cumsum(torch.exp(log_probs), -1, out=cdf)
        # Guard against the cdf falling just short of 1: the last action absorbs it.
        torch.sum(cdf[:, :-1] < u, -1, out=out)
        return out
