"""Building blocks shared by the grasp networks: residual blocks and the decoder with its five heads."""

from __future__ import annotations

import torch
from torch import nn

#: Output maps of every grasp network, in order: quality, cos 2theta, sin 2theta, width, class logits.
MAP_NAMES = ("quality", "cos2", "sin2", "width", "class_logits")


def conv_bn_relu(in_ch: int, out_ch: int, kernel: int, stride: int = 1, padding: int = 0) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(in_ch, out_ch, kernel, stride, padding, bias=False), nn.BatchNorm2d(out_ch),
                         nn.ReLU(inplace=True))


class ResidualBlock(nn.Module):
    """conv 3x3 - BN - ReLU - conv 3x3 - BN, plus the input (GR-ConvNet's block), ReLU after the sum."""

    def __init__(self, channels: int):
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv2d(channels, channels, 3, padding=1, bias=False), nn.BatchNorm2d(channels), nn.ReLU(inplace=True),
            nn.Conv2d(channels, channels, 3, padding=1, bias=False), nn.BatchNorm2d(channels))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(x + self.body(x))


class GraspHeads(nn.ModuleDict):
    """The five 2x2 output heads by name (MAP_NAMES); called on features (B, c, S + 1, S + 1), they give the
    dict of maps. Computed in fp32 even under bf16 autocast: cos 2theta and sin 2theta are small where the
    network is unsure, and bf16's 8-bit mantissa would turn the angle read from them."""

    def __init__(self, channels: int, num_classes: int):
        super().__init__({name: nn.Conv2d(channels, num_classes if name == "class_logits" else 1, 2)
                          for name in MAP_NAMES})

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        with torch.autocast(x.device.type, enabled=False):
            x = x.float()
            return {name: head(x) for name, head in self.items()}


class GraspDecoder(nn.Module):
    """Residual blocks at 1/4 resolution, three transposed convolutions back to full size, five 2x2 heads.

    Input (B, 4c, S/4, S/4); output dict of (B, 1, S, S) maps "quality", "cos2", "sin2", "width" and
    (B, num_classes, S, S) "class_logits".
    """

    def __init__(self, channels: int = 32, num_residual: int = 5, num_classes: int = 14, dropout: float = 0.0):
        super().__init__()
        c4, c2, c1 = 4 * channels, 2 * channels, channels
        self.residual = nn.Sequential(*[ResidualBlock(c4) for _ in range(num_residual)])
        self.up = nn.Sequential(
            nn.ConvTranspose2d(c4, c2, 4, stride=2, padding=1, bias=False), nn.BatchNorm2d(c2), nn.ReLU(inplace=True),
            nn.ConvTranspose2d(c2, c1, 4, stride=2, padding=1, bias=False), nn.BatchNorm2d(c1), nn.ReLU(inplace=True),
            nn.ConvTranspose2d(c1, c1, 9, stride=1, padding=4))
        self.dropout = nn.Dropout(dropout) if dropout > 0 else nn.Identity()
        # 2x2 heads keep the size after one pixel of zero padding on the right and bottom.
        self.pad = nn.ZeroPad2d((0, 1, 0, 1))
        self.heads = GraspHeads(c1, num_classes)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.heads(self.pad(self.dropout(self.up(self.residual(x)))))


def init_weights(module: nn.Module) -> None:
    """Xavier-uniform convolution weights and zero biases (as the GR-ConvNet reference)."""
    for m in module.modules():
        if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
            nn.init.xavier_uniform_(m.weight)
            if m.bias is not None:
                nn.init.zeros_(m.bias)
