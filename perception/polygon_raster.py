"""Rasterising convex polygons on the pixel grid with numpy.

Pixel (row v, column u) has its centre at the integer point (u, v). A pixel belongs to a polygon when
its centre lies inside or on the boundary (within 1e-9 px) of the polygon. Only the polygon's bounding
box is tested, so the cost grows with the polygon's area, not the image's.
"""

from __future__ import annotations

import numpy as np

_ON_EDGE_TOLERANCE_PX = 1e-9


def convex_polygon_mask_indices(
    vertices_uv_px: np.ndarray, shape_hw: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Row (v) and column (u) indices of the pixels whose centres lie in a convex polygon.

    Args:
        vertices_uv_px: (N, 2) polygon vertices as (u, v) pixels, N >= 3, in either winding order.
        shape_hw: (H, W) of the image; pixels outside it are dropped.

    Returns:
        (rows, cols) integer index arrays, usable as `image[rows, cols]`.
    """
    p = np.asarray(vertices_uv_px, dtype=float)
    h, w = int(shape_hw[0]), int(shape_hw[1])
    empty = (np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp))
    if p.ndim != 2 or p.shape[0] < 3 or p.shape[1] != 2:
        raise ValueError(f"vertices must be (N>=3, 2) (u, v) pixels, got shape {p.shape}")
    u0 = max(int(np.ceil(p[:, 0].min() - _ON_EDGE_TOLERANCE_PX)), 0)
    u1 = min(int(np.floor(p[:, 0].max() + _ON_EDGE_TOLERANCE_PX)), w - 1)
    v0 = max(int(np.ceil(p[:, 1].min() - _ON_EDGE_TOLERANCE_PX)), 0)
    v1 = min(int(np.floor(p[:, 1].max() + _ON_EDGE_TOLERANCE_PX)), h - 1)
    if u1 < u0 or v1 < v0:
        return empty
    vv, uu = np.mgrid[v0:v1 + 1, u0:u1 + 1]
    uu = uu.astype(float)
    vv = vv.astype(float)
    # Signed area gives the winding; a point is inside when it is on the inner side of every edge.
    area2 = np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
    sign = 1.0 if area2 >= 0 else -1.0
    inside = np.ones(uu.shape, dtype=bool)
    for a, b in zip(p, np.roll(p, -1, axis=0)):
        edge = b - a
        length = float(np.hypot(edge[0], edge[1]))
        if length == 0.0:
            continue
        cross = (edge[0] * (vv - a[1]) - edge[1] * (uu - a[0])) / length  # signed distance, px
        inside &= sign * cross >= -_ON_EDGE_TOLERANCE_PX
    rows, cols = np.nonzero(inside)
    return rows + v0, cols + u0


def convex_polygon_mask(vertices_uv_px: np.ndarray, shape_hw: tuple[int, int]) -> np.ndarray:
    """Boolean (H, W) mask of the pixels whose centres lie in a convex polygon."""
    mask = np.zeros((int(shape_hw[0]), int(shape_hw[1])), dtype=bool)
    rows, cols = convex_polygon_mask_indices(vertices_uv_px, shape_hw)
    mask[rows, cols] = True
    return mask
