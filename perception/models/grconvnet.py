"""GR-ConvNet: the early-fused RGB-D generative residual network (Kumra et al.), in this code base.

    RGB-D (4) - conv 9x9 -> c - conv 4x4/2 -> 2c - conv 4x4/2 -> 4c (each BN, ReLU) - decoder

With c = 32 this has about 1.9 M parameters.
"""

from __future__ import annotations

import torch
from torch import nn

from perception.models.layers import GraspDecoder, conv_bn_relu, init_weights


class GRConvNet(nn.Module):
    """Input (B, 4, S, S): RGB (3) then depth (1), each in [-1, 1]; S divisible by 4. Output: decoder maps."""

    def __init__(self, channels: int = 32, num_classes: int = 14, *, dropout: float = 0.0):
        super().__init__()
        c = channels
        self.encoder = nn.Sequential(conv_bn_relu(4, c, 9, padding=4), conv_bn_relu(c, 2 * c, 4, 2, 1),
                                     conv_bn_relu(2 * c, 4 * c, 4, 2, 1))
        self.decoder = GraspDecoder(channels=c, num_classes=num_classes, dropout=dropout)
        init_weights(self)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.decoder(self.encoder(x))
