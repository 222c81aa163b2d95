"""Rasterising convex polygons on the pixel grid with numpy.

Pixel (row v, column u) has its centre at the integer point (u, v). A pixel belongs to a polygon when
its centre lies inside or on the boundary (within 1e-9 px) of the polygon. Only the polygon's bounding
box is tested, so the cost grows with the polygon's area, not the image's. `convex_polygons_owner`
rasterises many polygons at once (one numpy pass instead of a Python loop) and tells, per pixel, the
last polygon that covers it.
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
    if p.ndim != 2 or p.shape[0] < 3 or p.shape[1] != 2:
        raise ValueError(f"vertices must be (N>=3, 2) (u, v) pixels, got shape {p.shape}")
    u0, u1, v0, v1 = _bounding_boxes(p[None], shape_hw)
    if u1[0] < u0[0] or v1[0] < v0[0]:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
    _, rows, cols = _pixels_inside(p[None], u0, u1, v0, v1)
    return rows, cols


def convex_polygons_pixels(vertices_uv_px: np.ndarray, shape_hw: tuple[int, int], *,
                           max_elements: int = 4_000_000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(polygon index, row, column) of every pixel centre inside each of N convex polygons, polygon by polygon
    in index order (the inside test of `convex_polygon_mask_indices`).

    Args:
        vertices_uv_px: (N, M, 2) vertices of N convex polygons with M >= 3 vertices each, (u, v) pixels.
        shape_hw: (H, W) of the image; pixels outside it are dropped.
        max_elements: the polygons are tested in groups of at most about this many window pixels (memory).
    """
    p = np.asarray(vertices_uv_px, dtype=float)
    if p.ndim != 3 or p.shape[1] < 3 or p.shape[2] != 2:
        raise ValueError(f"vertices must be (N, M>=3, 2) (u, v) pixels, got shape {p.shape}")
    empty = np.zeros(0, dtype=np.int64)
    if p.shape[0] == 0:
        return empty, empty, empty
    u0, u1, v0, v1 = _bounding_boxes(p, shape_hw)
    index = np.flatnonzero((u1 >= u0) & (v1 >= v0))
    if not len(index):
        return empty, empty, empty
    window = int((u1 - u0)[index].max() + 1) * int((v1 - v0)[index].max() + 1)
    group = max(1, max_elements // window)
    found = []
    for start in range(0, len(index), group):
        k = index[start:start + group]
        n, rows, cols = _pixels_inside(p[k], u0[k], u1[k], v0[k], v1[k])
        found.append((k[n], rows, cols))
    return tuple(np.concatenate(part).astype(np.int64) for part in zip(*found))  # type: ignore[return-value]


def convex_polygons_owner(vertices_uv_px: np.ndarray, shape_hw: tuple[int, int], *,
                          max_elements: int = 4_000_000) -> np.ndarray:
    """Per pixel, the index of the last of N convex polygons whose inside (as above) holds its centre.

    Args: as `convex_polygons_pixels`.

    Returns:
        (H, W) int64: the highest polygon index covering the pixel, -1 where none does. The inside test is
        the one `convex_polygon_mask_indices` uses, so the pixels are the same.
    """
    h, w = int(shape_hw[0]), int(shape_hw[1])
    owner = np.full(h * w, -1, dtype=np.int64)
    polygon, rows, cols = convex_polygons_pixels(vertices_uv_px, (h, w), max_elements=max_elements)
    np.maximum.at(owner, rows * w + cols, polygon)
    return owner.reshape(h, w)


def _bounding_boxes(p: np.ndarray, shape_hw: tuple[int, int]) -> tuple[np.ndarray, ...]:
    """Inclusive pixel bounds (u0, u1, v0, v1), each (N,), of polygons (N, M, 2), clipped to the image."""
    h, w = int(shape_hw[0]), int(shape_hw[1])
    u0 = np.maximum(np.ceil(p[:, :, 0].min(axis=1) - _ON_EDGE_TOLERANCE_PX).astype(np.int64), 0)
    u1 = np.minimum(np.floor(p[:, :, 0].max(axis=1) + _ON_EDGE_TOLERANCE_PX).astype(np.int64), w - 1)
    v0 = np.maximum(np.ceil(p[:, :, 1].min(axis=1) - _ON_EDGE_TOLERANCE_PX).astype(np.int64), 0)
    v1 = np.minimum(np.floor(p[:, :, 1].max(axis=1) + _ON_EDGE_TOLERANCE_PX).astype(np.int64), h - 1)
    return u0, u1, v0, v1


def _pixels_inside(p: np.ndarray, u0: np.ndarray, u1: np.ndarray, v0: np.ndarray,
                   v1: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(polygon, row, column) of every pixel centre inside polygons (n, M, 2) with non-empty bounds."""
    du, dv = int((u1 - u0).max() + 1), int((v1 - v0).max() + 1)
    uu = (u0[:, None, None] + np.arange(du)[None, None, :]).astype(float)  # (n, 1, du)
    vv = (v0[:, None, None] + np.arange(dv)[None, :, None]).astype(float)  # (n, dv, 1)
    inside = (uu <= u1[:, None, None]) & (vv <= v1[:, None, None])         # (n, dv, du)
    # Signed area gives the winding; a point is inside when it is on the inner side of every edge.
    area2 = np.sum(p[:, :, 0] * np.roll(p[:, :, 1], -1, axis=1) - np.roll(p[:, :, 0], -1, axis=1) * p[:, :, 1], axis=1)
    sign = np.where(area2 >= 0, 1.0, -1.0)[:, None, None]
    nxt = np.roll(p, -1, axis=1)
    for m in range(p.shape[1]):
        a, edge = p[:, m], nxt[:, m] - p[:, m]
        length = np.hypot(edge[:, 0], edge[:, 1])
        safe = np.where(length == 0.0, 1.0, length)[:, None, None]
        cross = (edge[:, 0, None, None] * (vv - a[:, 1, None, None])
                 - edge[:, 1, None, None] * (uu - a[:, 0, None, None])) / safe  # signed distance, px
        inside &= (sign * cross >= -_ON_EDGE_TOLERANCE_PX) | (length == 0.0)[:, None, None]
    n, rows, cols = np.nonzero(inside)
    return n, rows + v0[n], cols + u0[n]


def convex_polygon_mask(vertices_uv_px: np.ndarray, shape_hw: tuple[int, int]) -> np.ndarray:
    """Boolean (H, W) mask of the pixels whose centres lie in a convex polygon."""
    mask = np.zeros((int(shape_hw[0]), int(shape_hw[1])), dtype=bool)
    rows, cols = convex_polygon_mask_indices(vertices_uv_px, shape_hw)
    mask[rows, cols] = True
    return mask
