"""Convolution as one matrix product on (B, H, W, C) tensors, with its own backward.

For the small layers of SafeLife's CNN (5×5 and 11×11 maps, 32–64 channels, batches
of 16–100) oneDNN's convolution *weight* gradient ran 3–5× slower on the project's
AMX cores (one thread) than the same product written as one matrix multiplication.
:func:`conv_nhwc` keeps the ``im2col`` matrix of its forward (``im2col`` + ``addmm``)
and computes the weight gradient as ``gᵀ·cols``; the input gradient, for which oneDNN
is fast, is torch's convolution backward (input only).

:func:`conv_nhwc` computes ``F.conv2d(x.permute(0, 3, 1, 2), weight, bias, stride)``
(no padding, no dilation) with its output in (B, H', W', C') order, for inputs and
outputs that stay channels-last from layer to layer. It works in the input's dtype
(float32, or bfloat16 under autocast, whatever the weight's dtype): the weight and
bias are cast to it, products accumulate in float32 inside the matrix unit, and the
bias gradient is summed in float32 (or the input's wider dtype). Gradients come back
in the dtype of the tensor they belong to. ``benchmarks/network.py`` times the network
with and without it.
"""

from __future__ import annotations

import torch
from torch import Tensor


def _out_size(size: int, kernel: int, stride: int) -> int:
    return (size - kernel) // stride + 1


def _patches(x: Tensor, kh: int, kw: int, stride: int) -> Tensor:
    """(B, H', W', kh, kw, C) view of every receptive field of a contiguous (B, H, W, C)."""
    b, h, w, c = x.shape
    sb, sh, sw, sc = x.stride()
    ho, wo = _out_size(h, kh, stride), _out_size(w, kw, stride)
    return x.as_strided((b, ho, wo, kh, kw, c), (sb, sh * stride, sw * stride, sh, sw, sc))


def _conv(x: Tensor, weight: Tensor, bias: Tensor, stride: int) -> tuple[Tensor, Tensor, Tensor]:
    """(output, im2col matrix, weight matrix), all in the dtype of the contiguous ``x``."""
    b, h, w, c = x.shape
    co, ci, kh, kw = weight.shape
    if ci != c:
        raise ValueError(f"conv_nhwc: input has {c} channels, weight expects {ci}")
    ho, wo = _out_size(h, kh, stride), _out_size(w, kw, stride)
    wm = weight.permute(2, 3, 1, 0).reshape(kh * kw * ci, co).to(x.dtype)
    cols = _patches(x, kh, kw, stride).reshape(b * ho * wo, kh * kw * ci)
    return torch.addmm(bias.to(x.dtype), cols, wm).view(b, ho, wo, co), cols, wm


class _MatmulConv(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: Tensor, weight: Tensor, bias: Tensor, stride: int) -> Tensor:
        with torch.autocast(x.device.type, enabled=False):  # the input's dtype decides
            out, cols, wm = _conv(x.contiguous(), weight, bias, stride)
        ctx.save_for_backward(cols, wm)
        ctx.meta = (x.shape, x.dtype, weight.shape, weight.dtype, bias.dtype, stride)
        return out

    @staticmethod
    def backward(ctx, grad: Tensor):
        cols, wm = ctx.saved_tensors
        (b, h, w, c), x_dtype, (co, ci, kh, kw), w_dtype, b_dtype, stride = ctx.meta
        g = grad.reshape(-1, co).to(cols.dtype)
        acc = torch.promote_types(cols.dtype, torch.float32)  # sums in float32 or wider
        gx = gw = gb = None
        if ctx.needs_input_grad[1]:
            gw = (g.t() @ cols).view(co, kh, kw, ci).permute(0, 3, 1, 2)
            gw = gw.to(w_dtype, memory_format=torch.contiguous_format)
        if ctx.needs_input_grad[2]:
            gb = g.sum(0, dtype=acc).to(b_dtype)
        if ctx.needs_input_grad[0]:
            # all channels-last, as oneDNN wants them; ``shape`` only gives the input size
            gy = grad.to(cols.dtype).permute(0, 3, 1, 2)
            shape = torch.empty((b, h, w, c), dtype=g.dtype, device=g.device).permute(0, 3, 1, 2)
            kernel = wm.view(kh, kw, ci, co).permute(3, 2, 0, 1)
            gx = torch.ops.aten.convolution_backward(
                gy,
                shape,
                kernel,
                None,
                [stride, stride],
                [0, 0],
                [1, 1],
                False,
                [0, 0],
                1,
                [True, False, False],
            )[0]
            gx = gx.permute(0, 2, 3, 1).to(x_dtype)
        return gx, gw, gb, None


def conv_nhwc(x: Tensor, weight: Tensor, bias: Tensor, stride: int = 1) -> Tensor:
    """Unpadded convolution of a (B, H, W, C) batch; (C', C, kh, kw) weight -> (B, H', W', C')."""
    if x.ndim != 4 or weight.ndim != 4:
        raise ValueError(f"conv_nhwc needs 4-d x and weight, got {x.ndim}-d and {weight.ndim}-d")
    if x.shape[1] < weight.shape[2] or x.shape[2] < weight.shape[3]:
        raise ValueError(
            f"conv_nhwc: kernel {tuple(weight.shape[2:])} exceeds the map {tuple(x.shape[1:3])}"
        )
    if torch.is_grad_enabled() and (x.requires_grad or weight.requires_grad or bias.requires_grad):
        return _MatmulConv.apply(x, weight, bias, stride)
    with torch.autocast(x.device.type, enabled=False):  # no graph: skip the Function
        return _conv(x.contiguous(), weight, bias, stride)[0]
