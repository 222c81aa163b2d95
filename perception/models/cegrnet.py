"""CE-GR-NET: RGB and depth branches with channel exchange, then a generative residual decoder.

    RGB (3) -- conv 9x9 -> c, BN, ReLU --+                                    +-- 5 residual blocks (4c)
                                          >- shared conv 4x4/2 -> 2c, private BN, exchange, ReLU
    depth (1) - conv 9x9 -> c, BN, ReLU -+   shared conv 4x4/2 -> 2c, private BN, exchange, ReLU
                                             concat (4c at 1/4 size) --------------+-- 3 transposed convs, heads

With c = 32 this has about 1.85 M parameters (`count_parameters`). `exchange=False` gives the ablation
with the same layers and no exchange.
"""

from __future__ import annotations

import torch
from torch import nn

from perception.models.channel_exchange import EXCHANGE_THRESHOLD, SharedConvExchange
from perception.models.layers import GraspDecoder, conv_bn_relu, init_weights


class CEGRNet(nn.Module):
    """Input (B, 4, S, S): RGB (3) then depth (1), each in [-1, 1]; S divisible by 4. Output: decoder maps."""

    def __init__(self, channels: int = 32, num_classes: int = 14, *, exchange: bool = True,
                 threshold: float = EXCHANGE_THRESHOLD, dropout: float = 0.0):
        super().__init__()
        c = channels
        self.rgb_stem = conv_bn_relu(3, c, 9, padding=4)
        self.depth_stem = conv_bn_relu(1, c, 9, padding=4)
        self.exchange_layers = nn.ModuleList([
            SharedConvExchange(c, 2 * c, 4, 2, 1, exchange=exchange, threshold=threshold),
            SharedConvExchange(2 * c, 2 * c, 4, 2, 1, exchange=exchange, threshold=threshold)])
        self.decoder = GraspDecoder(channels=c, num_classes=num_classes, dropout=dropout)
        init_weights(self)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        x_rgb, x_depth = self.rgb_stem(x[:, :3]), self.depth_stem(x[:, 3:4])
        for layer in self.exchange_layers:
            x_rgb, x_depth = layer(x_rgb, x_depth)
        return self.decoder(torch.cat([x_rgb, x_depth], dim=1))

    def sparsity_penalty(self) -> torch.Tensor:
        """Sum of |gamma| over each branch's own half at every exchange layer (for the L1 term)."""
        total = torch.zeros((), device=self.rgb_stem[0].weight.device)
        for layer in self.exchange_layers:
            g_rgb, g_depth = layer.own_half_gammas()
            total = total + g_rgb.abs().sum() + g_depth.abs().sum()
        return total

    def exchange_report(self) -> list[dict[str, int]]:
        """Per exchange layer: channels exchanged each way and own-half gammas under the threshold."""
        return [layer.exchanged_channels() for layer in self.exchange_layers]
