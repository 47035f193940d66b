"""Where and in what precision the networks run: device, autocast, thread layout.

:class:`Compute` is one learner's choice of device and precision. The env always runs
on the CPU; a learner moves observations to its device for inference and keeps its
network, optimiser and rollout buffers there.

* ``fp32``: float32 everywhere. On a CUDA device matmuls and convolutions may use TF32
  (``torch.backends.{cuda.matmul,cudnn}.allow_tf32``), which :meth:`Compute.create`
  turns on for a CUDA fp32 learner.
* ``bf16``: the network's forward runs inside ``torch.autocast(device, bfloat16)``
  and autograd's backward follows it in bfloat16; weights, gradients and the Adam
  state stay float32 (autocast casts a bfloat16 copy of each weight for each
  forward). What bf16 would hurt stays float32: the policy/value heads and the
  log-softmax (:class:`~.policies.SafeLifeCNN`), sampling, the losses, distances,
  advantages and returns (:mod:`.learner`, :mod:`.ppo`). On CPUs with AMX or
  AVX-512-BF16 the bf16 products run on those units.

Thread layout: every worker thread does its torch work with ``TrainConfig.threads``
intra-op threads (1 by default). Independent work (the task and safe agents' updates)
runs in one worker thread each instead of one op spread over OpenMP threads, which
wait on each other at every op when another job holds a core.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .config import DEVICES, PRECISIONS


def resolve_device(name: str) -> torch.device:
    """``cpu``, ``cuda`` (ValueError when none is usable) or ``auto`` (cuda if usable)."""
    if name not in DEVICES:
        raise ValueError(f"device must be one of {', '.join(DEVICES)}; got {name!r}")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        build = f"CUDA {torch.version.cuda}" if torch.version.cuda else "a CPU-only build"
        raise ValueError(f"device 'cuda' asked for, but torch sees no usable GPU ({build})")
    return torch.device(name)


def compute_dtype(device_type: str) -> torch.dtype:
    """The dtype a network computes in here: autocast's while it is on, else float32."""
    if torch.is_autocast_enabled(device_type):
        return torch.get_autocast_dtype(device_type)
    return torch.float32


@dataclass(frozen=True)
class Compute:
    """Device and precision of one learner's network (see the module docstring)."""

    device: torch.device
    precision: str

    @classmethod
    def create(cls, precision: str = "fp32", device: str = "cpu") -> Compute:
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}; got {precision!r}")
        dev = resolve_device(device)
        if dev.type == "cuda":
            if precision == "bf16" and not torch.cuda.is_bf16_supported():
                raise ValueError("precision 'bf16' asked for, but this GPU has no bfloat16")
            if precision == "fp32":
                torch.backends.cuda.matmul.allow_tf32 = True
                torch.backends.cudnn.allow_tf32 = True
        return cls(dev, precision)

    def autocast(self) -> torch.autocast:
        """Context for the network's forward: bfloat16 autocast for bf16, off for fp32."""
        return torch.autocast(
            self.device.type, dtype=torch.bfloat16, enabled=self.precision == "bf16"
        )
