"""Arithmetic of one forward pass: the multiply-adds of every convolution, counted on a real pass.

    flops = convolution_flops(model, (1, 4, 224, 224))   # {layer name: FLOPs}, 2 per multiply-add
    print(sum(flops.values()) / 1e9, "GFLOP")

Only convolutions and transposed convolutions are counted: in the grasp networks they are nearly all
of the arithmetic (BatchNorm, ReLU and the exchange are a few operations per activation). The count
says what a pass costs on any hardware; `perception.benchmark` divides it by the measured time.
"""

from __future__ import annotations

import torch
from torch import nn


def convolution_flops(model: nn.Module, input_shape: tuple[int, ...]) -> dict[str, int]:
    """FLOPs (2 per multiply-add) of each convolution in one pass of `model` on zeros of `input_shape`.

    A transposed convolution is counted as each input pixel scattering its kernel, which is the work a
    direct implementation does (pixels that fall into the cropped padding included).
    """
    flops: dict[str, int] = {}

    def counter(name: str):
        def hook(module: nn.Module, inputs: tuple[torch.Tensor, ...], output: torch.Tensor) -> None:
            kernel = module.kernel_size[0] * module.kernel_size[1]
            if isinstance(module, nn.ConvTranspose2d):
                macs = inputs[0].numel() * (module.out_channels // module.groups) * kernel
            else:
                macs = output.numel() * (module.in_channels // module.groups) * kernel
            flops[name] = flops.get(name, 0) + 2 * macs
        return hook

    handles = [m.register_forward_hook(counter(name)) for name, m in model.named_modules()
               if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d))]
    was_training = model.training
    try:
        model.eval()
        with torch.no_grad():
            model(torch.zeros(input_shape))
    finally:
        model.train(was_training)
        for handle in handles:
            handle.remove()
    return flops
