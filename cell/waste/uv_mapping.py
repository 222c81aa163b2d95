"""Texture coordinates for meshes without a natural parametrisation (box projection into an atlas).

The atlas is a texture of 2 x 3 cells: column = dominant axis of the face normal (x, y, z), top row for
faces pointing along +axis, bottom row for -axis. Inside a cell the face is projected on the plane of
the other two axes, scaled by the mesh bounding box and oriented so that a face seen from outside reads
left-to-right and bottom-to-top (prints are not mirrored). Texture v = 0 is the bottom image row.
"""

from __future__ import annotations

import numpy as np

_INSET = 0.02  # margin inside each cell (fraction of the cell) against texture bleeding


def atlas_cell_pixels(shape_hw: tuple[int, int], axis: int, positive: bool) -> tuple[slice, slice]:
    """(row slice, column slice) of the atlas cell of faces whose normal points along +/- `axis`."""
    h, w = shape_hw
    row = 0 if positive else 1
    return slice(row * h // 2, (row + 1) * h // 2), slice(axis * w // 3, (axis + 1) * w // 3)


def box_projection_uv(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-corner texture coordinates (3F, 2) and their indices (F, 3) by box projection into the atlas."""
    tri = vertices[faces]  # (F, 3, 3)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    axis = np.argmax(np.abs(normal), axis=1)
    positive = normal[np.arange(len(faces)), axis] > 0
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    span = np.maximum(hi - lo, 1e-9)
    t = (tri - lo) / span  # (F, 3, 3) in 0..1
    # (right, up) in-cell coordinates for each (axis, sign), looking at the face from outside
    x, y, z = t[..., 0], t[..., 1], t[..., 2]
    right = np.select(
        [(axis == 0) & positive, (axis == 0) & ~positive, (axis == 1) & positive, (axis == 1) & ~positive,
         axis == 2],
        [y.T, 1 - y.T, 1 - x.T, x.T, x.T],
    ).T
    up = np.select([axis == 0, axis == 1, (axis == 2) & positive, (axis == 2) & ~positive],
                   [z.T, z.T, y.T, 1 - y.T]).T
    col = axis[:, None].astype(float)
    row_v0 = np.where(positive, 0.5, 0.0)[:, None]  # top image row <-> high v
    u = (col + _INSET + (1 - 2 * _INSET) * right) / 3.0
    v = row_v0 + (_INSET + (1 - 2 * _INSET) * up) / 2.0
    texcoords = np.stack([u.reshape(-1), v.reshape(-1)], axis=1)
    return texcoords, np.arange(3 * len(faces)).reshape(-1, 3)
