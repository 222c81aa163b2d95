"""An inference-only copy of a grasp network with fewer, larger operations: the same maps up to rounding.

`fuse_for_inference(model)` returns a copy in which

- each BatchNorm (its running statistics, eval mode) is folded into the convolution before it, as a scale
  on the kernel's output channels and a bias: conv-BN-ReLU becomes conv-ReLU. In a channel-exchange layer the
  shared kernel becomes one kernel per branch (each with its own BatchNorm folded in), and the exchange is a
  fixed choice of channels, for the gammas no longer change;
- the five 2x2 heads run as one convolution with all their output channels, split afterwards;
- each folded convolution's output channels are scaled by positive factors near 1 that make its bias a bfloat16
  number, and the layers that read them divide their kernels by the same factors (`make_biases_bf16`). ReLU
  commutes with a positive scale, so the maps stay the same up to rounding; on the bf16 fast path the folded biases
  then enter the convolution exactly, where rounding them to bf16 would shift every pixel of a channel the same way.

The weights file, the training and the fp32 reference stay as they are; the CPU fast path
(`perception.grasp_network.GraspNetwork` with precision "fast") runs the fused copy, where the BatchNorms and
the single-channel heads are a sizeable part of a pass that is otherwise bound by arithmetic.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from perception.models.channel_exchange import SharedConvExchange, exchange_masks
from perception.models.layers import GraspHeads

Convolution = nn.Conv2d | nn.ConvTranspose2d


def fold_batchnorm(conv: Convolution, bn: nn.BatchNorm2d) -> Convolution:
    """A copy of `conv` with `bn` (eval mode: its running statistics) applied to its output: bn(conv(x))."""
    scale = bn.weight.detach() / torch.sqrt(bn.running_var + bn.eps)
    shift = bn.bias.detach() - bn.running_mean * scale
    # Output channels are dim 0 of a Conv2d kernel (C_out, C_in, k, k), dim 1 of a transposed one (C_in, C_out, k, k).
    shape = (1, -1, 1, 1) if isinstance(conv, nn.ConvTranspose2d) else (-1, 1, 1, 1)
    folded = copy.deepcopy(conv)
    bias = conv.bias.detach() if conv.bias is not None else torch.zeros_like(scale)
    folded.weight = nn.Parameter(conv.weight.detach() * scale.view(shape))
    folded.bias = nn.Parameter(bias * scale + shift)
    return folded


def fold_sequential(seq: nn.Sequential) -> nn.Sequential:
    """`seq` with every convolution that a BatchNorm follows replaced by the two folded into one."""
    layers, out = list(seq), []
    i = 0
    while i < len(layers):
        if (isinstance(layers[i], (nn.Conv2d, nn.ConvTranspose2d)) and i + 1 < len(layers)
                and isinstance(layers[i + 1], nn.BatchNorm2d)):
            out.append(fold_batchnorm(layers[i], layers[i + 1]))
            i += 2
        else:
            out.append(layers[i])
            i += 1
    return nn.Sequential(*out)


class FoldedConvExchange(nn.Module):
    """`SharedConvExchange` in eval mode: one convolution per branch with its BatchNorm folded in, then the
    exchange of the channels its gammas chose (Algorithm 1; none when exchange is off), ReLU."""

    def __init__(self, layer: SharedConvExchange):
        super().__init__()
        self.conv_rgb = fold_batchnorm(layer.conv, layer.bn_rgb)
        self.conv_depth = fold_batchnorm(layer.conv, layer.bn_depth)
        rgb_from_depth, depth_from_rgb = exchange_masks(layer.bn_rgb.weight.detach(), layer.bn_depth.weight.detach(),
                                                        layer.threshold)
        self.exchange = layer.exchange
        self._report = layer.exchanged_channels()
        self.register_buffer("rgb_from_depth", rgb_from_depth.view(1, -1, 1, 1))
        self.register_buffer("depth_from_rgb", depth_from_rgb.view(1, -1, 1, 1))

    def forward(self, x_rgb: torch.Tensor, x_depth: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        y_rgb, y_depth = self.conv_rgb(x_rgb), self.conv_depth(x_depth)
        if self.exchange:
            y_rgb, y_depth = torch.where(self.rgb_from_depth, y_depth, y_rgb), torch.where(self.depth_from_rgb, y_rgb, y_depth)
        return torch.relu(y_rgb), torch.relu(y_depth)

    def exchanged_channels(self) -> dict[str, int]:
        """`SharedConvExchange.exchanged_channels` of the layer this was folded from."""
        return dict(self._report)


class MergedHeads(nn.Module):
    """`GraspHeads` as one convolution whose output channels are the heads' in order, split into the same
    dict of maps (in fp32, as the heads)."""

    def __init__(self, heads: GraspHeads):
        super().__init__()
        convs = list(heads.values())
        self.names = tuple(heads.keys())
        self.sizes = tuple(c.out_channels for c in convs)
        self.conv = nn.Conv2d(convs[0].in_channels, sum(self.sizes), convs[0].kernel_size)
        self.conv.weight = nn.Parameter(torch.cat([c.weight.detach() for c in convs]))
        self.conv.bias = nn.Parameter(torch.cat([c.bias.detach() for c in convs]))

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        with torch.autocast(x.device.type, enabled=False):
            maps = torch.split(self.conv(x.float()), self.sizes, dim=1)
        return dict(zip(self.names, maps))


def _fuse_children(module: nn.Module) -> None:
    for name, child in module.named_children():
        if isinstance(child, SharedConvExchange):
            setattr(module, name, FoldedConvExchange(child))
        elif isinstance(child, GraspHeads):
            setattr(module, name, MergedHeads(child))
        else:
            if isinstance(child, nn.Sequential):
                child = fold_sequential(child)
                setattr(module, name, child)
            _fuse_children(child)


def _output_dim(conv: Convolution) -> int:
    return 1 if isinstance(conv, nn.ConvTranspose2d) else 0


def _along(dim: int, factor: torch.Tensor) -> torch.Tensor:
    """`factor` (C,) shaped to multiply dimension `dim` of a kernel (4-D)."""
    shape = [1, 1, 1, 1]
    shape[dim] = -1
    return factor.view(shape)


def _scale_outputs(conv: Convolution, factor: torch.Tensor, bias: torch.Tensor | None = None) -> None:
    """Multiply `conv`'s output channels by `factor` (C_out,), its bias too (or set the bias to `bias`)."""
    conv.weight.data.mul_(_along(_output_dim(conv), factor))
    conv.bias.data.copy_(conv.bias.data * factor if bias is None else bias)


def _unscale_inputs(conv: Convolution, factor: torch.Tensor) -> None:
    """Divide `conv`'s input channels by `factor` (C_in,): it reads an input that was scaled by it."""
    conv.weight.data.div_(_along(1 - _output_dim(conv), factor))


def _bias_to_bf16(conv: Convolution) -> torch.Tensor:
    """Scale `conv`'s output channels so that its bias is its bf16 rounding, exactly; return the factors
    (C_out,): bf16(b) / b, positive and within 0.2 % of 1 (1 where b is 0)."""
    bias = conv.bias.detach()
    rounded = bias.to(torch.bfloat16).float()
    factor = torch.where(bias != 0, rounded / bias, torch.ones_like(bias))
    _scale_outputs(conv, factor, bias=rounded)
    return factor


def make_biases_bf16(fused: nn.Module) -> None:
    """In place, on a fused CE-GR-NET (with or without the exchange) or GR-ConvNet: make every folded bias a
    bf16 number by scaling its convolution's output channels (`_bias_to_bf16`), and divide the kernels that
    read those channels by the same factors. Through a channel exchange a channel keeps the factor of the branch
    it was taken from. The residual blocks' sums keep one factor per channel, that of the encoder's last layer:
    each block's second convolution is scaled by it, and its own bias stays rounded to bf16 by autocast."""
    if hasattr(fused, "exchange_layers"):
        first, second = fused.exchange_layers
        _unscale_inputs(first.conv_rgb, _bias_to_bf16(fused.rgb_stem[0]))
        _unscale_inputs(first.conv_depth, _bias_to_bf16(fused.depth_stem[0]))
        for layer, reader in ((first, second), (second, None)):
            f_rgb, f_depth = _bias_to_bf16(layer.conv_rgb), _bias_to_bf16(layer.conv_depth)
            if layer.exchange:
                f_rgb, f_depth = (torch.where(layer.rgb_from_depth.view(-1), f_depth, f_rgb),
                                  torch.where(layer.depth_from_rgb.view(-1), f_rgb, f_depth))
            if reader is not None:
                _unscale_inputs(reader.conv_rgb, f_rgb)
                _unscale_inputs(reader.conv_depth, f_depth)
        trunk = torch.cat([f_rgb, f_depth])
    else:
        convs = [block[0] for block in fused.encoder]
        for conv, reader in zip(convs, convs[1:]):
            _unscale_inputs(reader, _bias_to_bf16(conv))
        trunk = _bias_to_bf16(convs[-1])
    for block in fused.decoder.residual:
        first, second = block.body[0], block.body[2]
        _unscale_inputs(first, trunk)
        _unscale_inputs(second, _bias_to_bf16(first))
        _scale_outputs(second, trunk)
    up = fused.decoder.up
    _unscale_inputs(up[0], trunk)
    _unscale_inputs(up[2], _bias_to_bf16(up[0]))
    _unscale_inputs(up[4], _bias_to_bf16(up[2]))
    _unscale_inputs(fused.decoder.heads.conv, _bias_to_bf16(up[4]))


def fuse_for_inference(model: nn.Module) -> nn.Module:
    """An eval-mode copy of a grasp network with its BatchNorms folded, its heads merged and its biases made
    bf16 numbers (the module docstring); `model` itself is left unchanged. The copy is for inference only: it
    has no gradients and BatchNorm statistics no longer exist in it."""
    fused = copy.deepcopy(model).eval()
    _fuse_children(fused)
    make_biases_bf16(fused)
    for p in fused.parameters():
        p.requires_grad_(False)
    return fused
