"""Algorithm 1 of CE-GR-NET: channel exchange between the RGB and depth branches at BatchNorm layers.

Both branches run the same convolution (shared kernel) and their own BatchNorm. The channels are split
into two disjoint halves: in the first half C1 an RGB channel whose BatchNorm scale |gamma| is below the
threshold theta is replaced by the depth branch's output of that channel, provided the depth gamma there
is at least theta; the depth branch keeps C1 unchanged. In the second half C2 the roles swap. An L1
penalty on the gammas of each branch's own half (RGB in C1, depth in C2) drives unimportant channels
under theta; without it nothing is exchanged (REFERENCE.md section 2).
"""

from __future__ import annotations

import torch
from torch import nn

#: Default |gamma| threshold below which a channel is replaced (the CEN reference value).
EXCHANGE_THRESHOLD = 2e-2


def exchange_masks(gamma_rgb: torch.Tensor, gamma_depth: torch.Tensor, threshold: float) -> tuple[torch.Tensor, torch.Tensor]:
    """Boolean (C,) masks: channels of the RGB output taken from depth, channels of the depth output taken from RGB."""
    c = gamma_rgb.shape[0]
    half = torch.arange(c, device=gamma_rgb.device) < c // 2
    small_rgb, small_depth = gamma_rgb.abs() < threshold, gamma_depth.abs() < threshold
    rgb_from_depth = half & small_rgb & ~small_depth
    depth_from_rgb = ~half & small_depth & ~small_rgb
    return rgb_from_depth, depth_from_rgb


def exchange_channels(x_rgb: torch.Tensor, x_depth: torch.Tensor, gamma_rgb: torch.Tensor, gamma_depth: torch.Tensor,
                      threshold: float = EXCHANGE_THRESHOLD) -> tuple[torch.Tensor, torch.Tensor]:
    """Algorithm 1 on BatchNorm outputs (B, C, H, W) of the two branches, given their gammas (C,)."""
    rgb_from_depth, depth_from_rgb = exchange_masks(gamma_rgb.detach(), gamma_depth.detach(), threshold)
    a = rgb_from_depth.view(1, -1, 1, 1)
    b = depth_from_rgb.view(1, -1, 1, 1)
    return torch.where(a, x_depth, x_rgb), torch.where(b, x_rgb, x_depth)


class SharedConvExchange(nn.Module):
    """Shared convolution, private BatchNorm per branch, channel exchange (optional), ReLU."""

    def __init__(self, in_ch: int, out_ch: int, kernel: int, stride: int, padding: int, *,
                 exchange: bool = True, threshold: float = EXCHANGE_THRESHOLD):
        super().__init__()
        self.conv = nn.Conv2d(in_ch, out_ch, kernel, stride, padding, bias=False)
        self.bn_rgb = nn.BatchNorm2d(out_ch)
        self.bn_depth = nn.BatchNorm2d(out_ch)
        self.exchange = bool(exchange)
        self.threshold = float(threshold)

    def forward(self, x_rgb: torch.Tensor, x_depth: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        y_rgb, y_depth = self.bn_rgb(self.conv(x_rgb)), self.bn_depth(self.conv(x_depth))
        if self.exchange:
            y_rgb, y_depth = exchange_channels(y_rgb, y_depth, self.bn_rgb.weight, self.bn_depth.weight, self.threshold)
        return torch.relu(y_rgb), torch.relu(y_depth)

    def own_half_gammas(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The gammas the sparsity penalty acts on: RGB's of the first half, depth's of the second."""
        half = self.bn_rgb.weight.shape[0] // 2
        return self.bn_rgb.weight[:half], self.bn_depth.weight[half:]

    def exchanged_channels(self) -> dict[str, int]:
        """How many channels are exchanged now, each way (none when exchange is off), and how many own-half
        gammas are under theta."""
        a, b = exchange_masks(self.bn_rgb.weight.detach(), self.bn_depth.weight.detach(), self.threshold)
        g_rgb, g_depth = self.own_half_gammas()
        exchanged = (int(a.sum()), int(b.sum())) if self.exchange else (0, 0)
        return {"rgb_from_depth": exchanged[0], "depth_from_rgb": exchanged[1],
                "rgb_under_threshold": int((g_rgb.detach().abs() < self.threshold).sum()),
                "depth_under_threshold": int((g_depth.detach().abs() < self.threshold).sum()),
                "channels": int(self.bn_rgb.weight.shape[0])}
