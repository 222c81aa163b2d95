"""The YOLOv5 (v6.x) network, read top to bottom as its figure.

    backbone  Conv 6x6/2 (stem) - Conv 3x3/2 - C3 - Conv/2 - C3 (P3/8) - Conv/2 - C3 (P4/16) - Conv/2 - C3 - SPPF (P5/32)
    neck      FPN: 1x1 Conv, upsample, concat P4, C3, 1x1 Conv, upsample, concat P3, C3 -> out P3
              PAN: Conv/2, concat, C3 -> out P4; Conv/2, concat, C3 -> out P5
    heads     one 1x1 conv per level: anchors x (4 box + 1 objectness + classes) channels

Channels are 64/128/256/512/1024 x `width`, C3 repeats 3/6/9/3 x `depth` (YOLOv5n: 0.25 / 0.33).
`forward` returns raw head maps, one (B, A, H, W, 5 + C) tensor per stride 8, 16, 32; `decode` turns them
into boxes (x0, y0, x1, y1) in network-input pixels, objectness and class probabilities.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from perception.detection.config import STRIDES, DetectorConfig


def _channels(c: float, width: float) -> int:
    return max(8, int(math.ceil(c * width / 8) * 8))


def _repeats(n: int, depth: float) -> int:
    return max(round(n * depth), 1)


class Conv(nn.Module):
    """Conv2d (no bias) + BatchNorm + SiLU, 'same' padding for odd kernels."""

    def __init__(self, c_in: int, c_out: int, k: int = 1, s: int = 1, p: int | None = None) -> None:
        super().__init__()
        self.conv = nn.Conv2d(c_in, c_out, k, s, k // 2 if p is None else p, bias=False)
        self.bn = nn.BatchNorm2d(c_out, eps=1e-3, momentum=0.03)
        self.act = nn.SiLU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.bn(self.conv(x)))


class Bottleneck(nn.Module):
    """1x1 then 3x3 conv, with a residual connection when `shortcut`."""

    def __init__(self, c: int, shortcut: bool = True) -> None:
        super().__init__()
        self.cv1 = Conv(c, c, 1)
        self.cv2 = Conv(c, c, 3)
        self.add = shortcut

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.cv2(self.cv1(x))
        return x + y if self.add else y


class C3(nn.Module):
    """CSP bottleneck with 3 convs: half the channels through `n` bottlenecks, half straight, then fused."""

    def __init__(self, c_in: int, c_out: int, n: int = 1, shortcut: bool = True) -> None:
        super().__init__()
        c_ = c_out // 2
        self.cv1 = Conv(c_in, c_, 1)
        self.cv2 = Conv(c_in, c_, 1)
        self.cv3 = Conv(2 * c_, c_out, 1)
        self.m = nn.Sequential(*(Bottleneck(c_, shortcut) for _ in range(n)))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.cv3(torch.cat((self.m(self.cv1(x)), self.cv2(x)), 1))


class SPPF(nn.Module):
    """Spatial pyramid pooling (fast): three chained 5x5 max pools, concatenated with their input."""

    def __init__(self, c_in: int, c_out: int, k: int = 5) -> None:
        super().__init__()
        c_ = c_in // 2
        self.cv1 = Conv(c_in, c_, 1)
        self.cv2 = Conv(c_ * 4, c_out, 1)
        self.m = nn.MaxPool2d(k, 1, k // 2)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.cv1(x)
        y1 = self.m(x)
        y2 = self.m(y1)
        return self.cv2(torch.cat((x, y1, y2, self.m(y2)), 1))


class YoloDetector(nn.Module):
    """YOLOv5-style detector; see the module docstring for the layout."""

    def __init__(self, config: DetectorConfig) -> None:
        super().__init__()
        self.config = config
        w, d = config.width, config.depth
        c1, c2, c3, c4, c5 = (_channels(c, w) for c in (64, 128, 256, 512, 1024))
        self.num_classes = config.num_classes
        self.num_anchors = config.anchors_per_level
        self.num_outputs = 5 + config.num_classes
        # backbone
        self.stem = Conv(config.input_channels, c1, 6, 2, 2)
        self.down2 = Conv(c1, c2, 3, 2)
        self.c3_2 = C3(c2, c2, _repeats(3, d))
        self.down3 = Conv(c2, c3, 3, 2)
        self.c3_3 = C3(c3, c3, _repeats(6, d))
        self.down4 = Conv(c3, c4, 3, 2)
        self.c3_4 = C3(c4, c4, _repeats(9, d))
        self.down5 = Conv(c4, c5, 3, 2)
        self.c3_5 = C3(c5, c5, _repeats(3, d))
        self.sppf = SPPF(c5, c5)
        # FPN (top-down)
        self.lat5 = Conv(c5, c4, 1)
        self.up = nn.Upsample(scale_factor=2, mode="nearest")
        self.fpn4 = C3(2 * c4, c4, _repeats(3, d), shortcut=False)
        self.lat4 = Conv(c4, c3, 1)
        self.fpn3 = C3(2 * c3, c3, _repeats(3, d), shortcut=False)
        # PAN (bottom-up)
        self.pan_down3 = Conv(c3, c3, 3, 2)
        self.pan4 = C3(2 * c3, c4, _repeats(3, d), shortcut=False)
        self.pan_down4 = Conv(c4, c4, 3, 2)
        self.pan5 = C3(2 * c4, c5, _repeats(3, d), shortcut=False)
        # heads
        self.heads = nn.ModuleList(nn.Conv2d(c, self.num_anchors * self.num_outputs, 1) for c in (c3, c4, c5))
        self.register_buffer("anchors_px", torch.tensor(config.anchors_px, dtype=torch.float32), persistent=False)
        self.strides = STRIDES
        self._init_biases()

    def _init_biases(self) -> None:
        """YOLOv5 prior: about 8 objects per 640x640 image for objectness, 1/num_classes for classes."""
        for head, stride in zip(self.heads, STRIDES):
            b = head.bias.view(self.num_anchors, -1).detach()
            b[:, 4] += math.log(8 / (640 / stride) ** 2)
            b[:, 5:] += math.log(0.6 / (self.num_classes - 0.99))
            head.bias = nn.Parameter(b.reshape(-1))

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        """Raw head maps for a (B, 3, H, W) float input in [0, 1] (H, W multiples of 32).

        Returns one (B, A, H/s, W/s, 5 + C) tensor per stride s in 8, 16, 32: (tx, ty, tw, th, objectness
        logit, class logits); decode with `decode`.
        """
        if x.shape[-1] % 32 or x.shape[-2] % 32:
            raise ValueError(f"input height and width must be multiples of 32, got {tuple(x.shape[-2:])}")
        x = self.c3_2(self.down2(self.stem(x)))
        p3 = self.c3_3(self.down3(x))
        p4 = self.c3_4(self.down4(p3))
        p5 = self.sppf(self.c3_5(self.down5(p4)))
        l5 = self.lat5(p5)
        f4 = self.fpn4(torch.cat((self.up(l5), p4), 1))
        l4 = self.lat4(f4)
        out3 = self.fpn3(torch.cat((self.up(l4), p3), 1))
        out4 = self.pan4(torch.cat((self.pan_down3(out3), l4), 1))
        out5 = self.pan5(torch.cat((self.pan_down4(out4), l5), 1))
        maps = []
        for head, feat in zip(self.heads, (out3, out4, out5)):
            y = head(feat)
            b, _, h, w = y.shape
            maps.append(y.view(b, self.num_anchors, self.num_outputs, h, w).permute(0, 1, 3, 4, 2))
        return maps

    def decode(self, maps: list[torch.Tensor]) -> torch.Tensor:
        """(B, N, 5 + C) float32: boxes (x0, y0, x1, y1) in input pixels, objectness and class probabilities."""
        out = []
        for level, (y, stride) in enumerate(zip(maps, STRIDES)):
            y = y.float().sigmoid()
            b, a, h, w, _ = y.shape
            gy, gx = torch.meshgrid(torch.arange(h, dtype=torch.float32), torch.arange(w, dtype=torch.float32),
                                    indexing="ij")
            grid = torch.stack((gx, gy), -1).view(1, 1, h, w, 2)
            xy = (y[..., :2] * 2 - 0.5 + grid) * stride
            wh = (y[..., 2:4] * 2) ** 2 * self.anchors_px[level].view(1, a, 1, 1, 2)
            boxes = torch.cat((xy - wh / 2, xy + wh / 2), -1)
            out.append(torch.cat((boxes, y[..., 4:]), -1).view(b, -1, self.num_outputs))
        return torch.cat(out, 1)


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


def fuse_batchnorm(model: YoloDetector) -> YoloDetector:
    """`model` with every Conv's BatchNorm folded into its convolution (inference only; same outputs in eval)."""
    for m in model.modules():
        if isinstance(m, Conv) and isinstance(m.bn, nn.BatchNorm2d):
            conv, bn = m.conv, m.bn
            fused = nn.Conv2d(conv.in_channels, conv.out_channels, conv.kernel_size, conv.stride, conv.padding,
                              bias=True)
            scale = bn.weight.detach() / torch.sqrt(bn.running_var + bn.eps)
            fused.weight.data = conv.weight.detach() * scale.view(-1, 1, 1, 1)
            fused.bias.data = bn.bias.detach() - bn.running_mean * scale
            m.conv = fused
            m.bn = nn.Identity()
    return model
