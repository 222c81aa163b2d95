"""Assignment of ground-truth boxes to head cells and anchors (the YOLOv5 rule).

A box is a positive for an anchor of a level when the width and height ratios box/anchor are all within
[1/anchor_ratio, anchor_ratio] (default 4). It is assigned to the cell holding its centre and to the two
neighbouring cells whose shared edges are nearest to the centre (predicted centres span -0.5..1.5 cells),
so each matched anchor gets up to three positive cells.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

ANCHOR_RATIO = 4.0


@dataclass
class LevelTargets:
    """Positives of one level: indices (image, anchor, row, col), box (cx, cy, w, h) in *cells* relative to the
    cell's corner, anchor (w, h) in cells, class index (0-based)."""

    image: torch.Tensor
    anchor: torch.Tensor
    row: torch.Tensor
    col: torch.Tensor
    box_cells: torch.Tensor
    anchor_cells: torch.Tensor
    cls: torch.Tensor


def build_targets(targets: torch.Tensor, anchors_px: torch.Tensor, strides: tuple[int, ...],
                  grid_shapes: list[tuple[int, int]], *, anchor_ratio: float = ANCHOR_RATIO) -> list[LevelTargets]:
    """Positives per level for `targets` (M, 6) = (image index, class 0-based, cx, cy, w, h in input pixels).

    anchors_px: (levels, A, 2) anchor sizes in input pixels; grid_shapes: (H, W) cells of each level.
    """
    out = []
    num_anchors = anchors_px.shape[1]
    g = 0.5
    offsets = torch.tensor([[0, 0], [1, 0], [0, 1], [-1, 0], [0, -1]], dtype=torch.float32) * g
    for level, (stride, (h, w)) in enumerate(zip(strides, grid_shapes)):
        anchors = anchors_px[level] / stride  # (A, 2) cells
        if targets.shape[0] == 0:
            empty = torch.zeros(0, dtype=torch.long)
            out.append(LevelTargets(empty, empty, empty, empty, torch.zeros(0, 4), torch.zeros(0, 2), empty))
            continue
        t = targets.clone()
        t[:, 2:6] /= stride
        # (A, M, 7): target + anchor index
        ai = torch.arange(num_anchors, dtype=torch.float32).view(-1, 1).repeat(1, t.shape[0])
        t = torch.cat((t.unsqueeze(0).repeat(num_anchors, 1, 1), ai[..., None]), 2)
        r = t[..., 4:6] / anchors[:, None]
        match = torch.maximum(r, 1 / r).max(2).values < anchor_ratio
        t = t[match]
        gxy = t[:, 2:4]
        gxi = torch.tensor([w, h], dtype=torch.float32) - gxy
        j, k = ((gxy % 1 < g) & (gxy > 1)).T
        l, m = ((gxi % 1 < g) & (gxi > 1)).T
        sel = torch.stack((torch.ones_like(j), j, k, l, m))
        t = t.unsqueeze(0).repeat(5, 1, 1)[sel]
        off = (torch.zeros_like(gxy)[None] + offsets[:, None])[sel]
        cells = (t[:, 2:4] - off).long()
        col = cells[:, 0].clamp(0, w - 1)
        row = cells[:, 1].clamp(0, h - 1)
        a = t[:, 6].long()
        box = torch.cat((t[:, 2:4] - torch.stack((col, row), 1).float(), t[:, 4:6]), 1)
        out.append(LevelTargets(t[:, 0].long(), a, row, col, box, anchors[a], t[:, 1].long()))
    return out


def ignore_mask(ignore_boxes: torch.Tensor, batch_size: int, stride: int, grid_shape: tuple[int, int]) -> torch.Tensor:
    """(B, H, W) bool: cells whose centre lies inside an ignored box (K, 5) = (image, x0, y0, x1, y1) input px."""
    h, w = grid_shape
    mask = torch.zeros(batch_size, h, w, dtype=torch.bool)
    if ignore_boxes.shape[0] == 0:
        return mask
    cx = (torch.arange(w, dtype=torch.float32) + 0.5) * stride
    cy = (torch.arange(h, dtype=torch.float32) + 0.5) * stride
    for b, x0, y0, x1, y1 in ignore_boxes.tolist():
        inside = ((cy >= y0) & (cy <= y1))[:, None] & ((cx >= x0) & (cx <= x1))[None, :]
        mask[int(b)] |= inside
    return mask
