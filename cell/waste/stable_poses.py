"""Stable rest orientations of a rigid object on a horizontal plane, from its convex hull.

A rigid body on a plane touches it with its convex hull, so the candidate rest poses are the hull
facets (coplanar hull triangles merged). A facet is a quasi-static rest pose when the centre of mass
projects inside it; it is ranked by its tipping angle atan(margin / height): how far the object must be
tilted before it falls over the nearest facet edge. Deterministic (no sampling), unlike Monte-Carlo pose
estimators such as trimesh's `compute_stable_poses`.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from cell.waste.errors import ShapeError
from cell.waste.rotations import quat_turning_to_down


def stable_rest_quats(
    points_m: np.ndarray,
    *,
    com_m: np.ndarray | None = None,
    max_poses: int = 3,
    min_tipping_angle_rad: float = np.deg2rad(12.0),
) -> list[tuple[np.ndarray, float]]:
    """Rest orientations (quat_wxyz, tipping angle rad) of the hull of `points_m`, most stable first.

    Args:
        points_m: (N, 3) points (object frame) whose convex hull is the object's contact shape.
        com_m: centre of mass (object frame); default the origin.
        max_poses: keep at most this many.
        min_tipping_angle_rad: drop facets on which the object balances too precariously.
    """
    pts = np.asarray(points_m, dtype=float)
    com = np.zeros(3) if com_m is None else np.asarray(com_m, dtype=float)
    try:
        hull = trimesh.convex.convex_hull(pts)
    except Exception as exc:  # qhull raises on flat or degenerate point sets
        raise ShapeError(f"cannot build the convex hull for rest poses: {exc}") from exc
    vertices, faces, normals = hull.vertices, hull.faces, hull.face_normals
    groups = [np.asarray(f) for f in hull.facets]
    single = np.ones(len(faces), dtype=bool)
    for f in groups:
        single[f] = False

    candidates: list[tuple[float, np.ndarray]] = []
    # single triangles, vectorised: signed distance of the projected COM to the three edges
    idx = np.flatnonzero(single)
    if len(idx):
        tri = vertices[faces[idx]]
        n = normals[idx]
        height = np.einsum("ij,ij->i", tri[:, 0] - com, n)
        proj = com - (np.einsum("ij,ij->i", com - tri[:, 0], n))[:, None] * n
        margin = np.full(len(idx), np.inf)
        for a, b in ((0, 1), (1, 2), (2, 0)):
            inward = np.cross(n, tri[:, b] - tri[:, a])
            inward /= np.linalg.norm(inward, axis=1, keepdims=True)
            margin = np.minimum(margin, np.einsum("ij,ij->i", proj - tri[:, a], inward))
        ok = (height > 0) & (margin > 0)
        for k in np.flatnonzero(ok):
            candidates.append((float(np.arctan2(margin[k], height[k])), n[k]))
    for g in groups:
        n = normals[g].mean(axis=0)
        n /= np.linalg.norm(n)
        verts = vertices[np.unique(faces[g])]
        height = float(np.dot(verts[0] - com, n))
        if height <= 0:
            continue
        u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        w = np.cross(n, u)
        margin = _inside_margin(np.stack([verts @ u, verts @ w], axis=1), np.array([com @ u, com @ w]))
        if margin > 0:
            candidates.append((float(np.arctan2(margin, height)), n))
    if not candidates:  # cannot happen for a closed hull around its centre of mass
        raise ShapeError("no hull facet holds the centre of mass: is the centre of mass inside the points?")
    candidates.sort(key=lambda an: -an[0])
    # the most stable facet always counts (a real object rests somewhere), others only if not tippy
    kept = candidates[:1] + [c for c in candidates[1:] if c[0] >= min_tipping_angle_rad]
    return [(quat_turning_to_down(n), a) for a, n in kept[:max_poses]]


def _inside_margin(poly_xy: np.ndarray, point_xy: np.ndarray) -> float:
    """Signed distance of `point_xy` inside the convex hull of `poly_xy` (negative: outside)."""
    if len(poly_xy) < 3:
        return -1.0
    try:
        h = ConvexHull(poly_xy)
    except QhullError:
        return -1.0
    # equations: a x + b y + c <= 0 inside, (a, b) unit normals
    return float(-(h.equations[:, :2] @ point_xy + h.equations[:, 2]).max())
