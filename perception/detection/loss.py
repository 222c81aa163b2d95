"""The detector loss (YOLOv5): CIoU box loss on positives, objectness BCE against the CIoU of the positives
(everywhere else 0), class BCE on positives. Level objectness weights 4.0 / 1.0 / 0.4 for strides 8/16/32.

Gains follow YOLOv5's defaults for 3 levels: box 0.05, objectness 1.0 x (input area / 640^2), class
0.5 x (classes / 80); the total is multiplied by the batch size, as YOLOv5 does.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from perception.detection.boxes import ciou
from perception.detection.targets import build_targets, ignore_mask

LEVEL_BALANCE = (4.0, 1.0, 0.4)


@dataclass(frozen=True)
class LossGains:
    box: float = 0.05
    obj: float = 1.0
    cls: float = 0.5


class DetectionLoss(nn.Module):
    """Callable loss: (head maps, targets, ignore boxes) -> (total, dict of the parts as floats)."""

    def __init__(self, anchors_px: torch.Tensor, strides: tuple[int, ...], num_classes: int, input_hw: tuple[int, int],
                 gains: LossGains = LossGains()) -> None:
        super().__init__()
        self.anchors_px = anchors_px.float()
        self.strides = strides
        self.num_classes = num_classes
        h, w = input_hw
        self.box_gain = gains.box
        self.obj_gain = gains.obj * (h * w) / 640 ** 2 * 1.0
        self.cls_gain = gains.cls * num_classes / 80
        self.bce = nn.BCEWithLogitsLoss(reduction="none")

    def forward(self, maps: list[torch.Tensor], targets: torch.Tensor,
                ignore_boxes: torch.Tensor | None = None) -> tuple[torch.Tensor, dict[str, float]]:
        """maps: raw head outputs (B, A, H, W, 5 + C); targets (M, 6) = (image, class 0-based, cx, cy, w, h)
        in input pixels; ignore_boxes (K, 5) = (image, x0, y0, x1, y1): cells with centres inside them get
        no objectness loss unless they are positives."""
        batch = maps[0].shape[0]
        shapes = [(m.shape[2], m.shape[3]) for m in maps]
        level_targets = build_targets(targets, self.anchors_px, self.strides, shapes)
        l_box = torch.zeros(())
        l_obj = torch.zeros(())
        l_cls = torch.zeros(())
        for level, (pred, lt) in enumerate(zip(maps, level_targets)):
            pred = pred.float()
            tobj = torch.zeros(pred.shape[:4])
            weight = torch.ones(pred.shape[:4])
            if ignore_boxes is not None and ignore_boxes.shape[0]:
                weight = weight * (~ignore_mask(ignore_boxes, batch, self.strides[level], shapes[level]))[:, None].float()
            n = lt.image.shape[0]
            if n:
                ps = pred[lt.image, lt.anchor, lt.row, lt.col]
                pxy = ps[:, :2].sigmoid() * 2 - 0.5
                pwh = (ps[:, 2:4].sigmoid() * 2) ** 2 * lt.anchor_cells
                iou = ciou(torch.cat((pxy, pwh), 1), lt.box_cells)
                l_box = l_box + (1.0 - iou).mean()
                tobj[lt.image, lt.anchor, lt.row, lt.col] = iou.detach().clamp(min=0).to(tobj.dtype)
                weight[lt.image, lt.anchor, lt.row, lt.col] = 1.0
                if self.num_classes > 1:
                    tcls = torch.zeros(n, self.num_classes)
                    tcls[torch.arange(n), lt.cls] = 1.0
                    l_cls = l_cls + self.bce(ps[:, 5:], tcls).mean()
            obj = (self.bce(pred[..., 4], tobj) * weight).sum() / weight.numel()
            l_obj = l_obj + obj * LEVEL_BALANCE[level]
        l_box = l_box * self.box_gain
        l_obj = l_obj * self.obj_gain
        l_cls = l_cls * self.cls_gain
        total = (l_box + l_obj + l_cls) * batch
        return total, {"box": float(l_box.detach()), "obj": float(l_obj.detach()), "cls": float(l_cls.detach()),
                       "total": float(total.detach())}
