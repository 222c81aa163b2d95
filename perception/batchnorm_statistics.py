"""Re-estimate a network's BatchNorm running statistics from many images (`perception.train --bn-images`).

During training each BatchNorm layer keeps a running mean and variance with momentum 0.1: at batch 8 they
describe the last ten or so batches, about 80 images, and they move with every step. Evaluation normalises
with them, so two checkpoints a few steps apart can score differently for their statistics alone. This
replaces them with the plain average over the batches given, with the weights fixed: the statistics of the
network as it is, measured on a fixed set of images, the same on every call.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch

from perception import fast_path


def batchnorm_layers(model: torch.nn.Module) -> list[torch.nn.modules.batchnorm._BatchNorm]:
    """The BatchNorm layers of `model` that keep running statistics."""
    return [m for m in model.modules()
            if isinstance(m, torch.nn.modules.batchnorm._BatchNorm) and m.track_running_stats]


@torch.no_grad()
def reestimate_batchnorm(model: torch.nn.Module, batches: Iterable[torch.Tensor], *, precision: str = "fp32",
                         device: torch.device | str = "cpu") -> int:
    """Set every BatchNorm layer's running mean and variance to their average over `batches` (network input
    batches (B, C, H, W), as in training); the weights are not changed. Returns the number of images used.

    Each batch counts equally (BatchNorm's cumulative average), so give batches of one size. The model's
    train/eval mode and each layer's momentum are restored afterwards.
    """
    layers = batchnorm_layers(model)
    was_training = model.training
    momenta = [m.momentum for m in layers]
    saved = [(m.running_mean.clone(), m.running_var.clone(), m.num_batches_tracked.clone()) for m in layers]
    for m in layers:
        m.reset_running_stats()
        m.momentum = None  # cumulative average over the batches
    model.train()
    images = 0
    try:
        for batch in batches:
            with fast_path.autocast(precision, device):
                model(fast_path.prepare_input(batch.to(device)))
            images += batch.shape[0]
    finally:
        for m, momentum in zip(layers, momenta):
            m.momentum = momentum
        model.train(was_training)
    if images == 0:
        for m, (mean, var, count) in zip(layers, saved):
            m.running_mean.copy_(mean)
            m.running_var.copy_(var)
            m.num_batches_tracked.copy_(count)
        raise ValueError("reestimate_batchnorm: no batches given")
    return images
