"""Builders of collision primitives from shape parameters (object frame, metres).

MuJoCo collides every mesh as its convex hull, so a concave object (cup, tub, tape roll) gets a set of
convex pieces built from the same parameters as its visual mesh: a base prism and a ring of thin wall
boxes standing on it. Convex objects get one hull part (faceted, so lying cans do not roll forever).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull

from cell.waste.errors import ShapeError
from cell.waste.rotations import IDENTITY_QUAT_WXYZ, matrix_to_quat
from cell.waste.waste_object import CollisionPart

MIN_WALL_THICKNESS_M = 0.004  # thinner walls let small objects and fingers tunnel through


def hull_part(vertices_m: np.ndarray) -> CollisionPart:
    """One convex_mesh part: the convex hull of `vertices_m` (N, 3), object frame."""
    v = np.asarray(vertices_m, dtype=float)
    return CollisionPart("convex_mesh", (), np.zeros(3), np.array(IDENTITY_QUAT_WXYZ), v.copy())


def box_part(centre_m: np.ndarray, half_extents_m: np.ndarray, rot: np.ndarray | None = None) -> CollisionPart:
    """A box with half extents (3,) centred at `centre_m`, axes = columns of `rot` (identity if None)."""
    q = np.array(IDENTITY_QUAT_WXYZ) if rot is None else matrix_to_quat(rot)
    return CollisionPart("box", tuple(float(h) for h in half_extents_m), np.asarray(centre_m, float), q)


def sphere_part(centre_m: np.ndarray, radius_m: float) -> CollisionPart:
    """A sphere."""
    return CollisionPart("sphere", (float(radius_m),), np.asarray(centre_m, float), np.array(IDENTITY_QUAT_WXYZ))


def capsule_between(p0_m: np.ndarray, p1_m: np.ndarray, radius_m: float) -> CollisionPart:
    """A capsule whose segment runs from `p0_m` to `p1_m`."""
    p0, p1 = np.asarray(p0_m, float), np.asarray(p1_m, float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    if length < 1e-9:
        raise ShapeError("capsule end points coincide")
    z = axis / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    rot = np.column_stack([x, np.cross(z, x), z])
    return CollisionPart("capsule", (float(radius_m), 0.5 * length), 0.5 * (p0 + p1), matrix_to_quat(rot))


def circumscribed_polygon(radius_m: float, n: int, *, phase_rad: float = 0.0) -> np.ndarray:
    """(n, 2) vertices of the regular n-gon whose edge midpoints lie on the circle of `radius_m`.

    Edge k faces the direction at angle phase + 2 pi k / n, so with phase 0 an edge faces +x: the
    object can rest on that face with a rest rotation about y.
    """
    a = phase_rad + 2.0 * np.pi * (np.arange(n) - 0.5) / n
    r = radius_m / np.cos(np.pi / n)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)


def prism_part(bottom_xy: np.ndarray, z_bottom_m: float, top_xy: np.ndarray, z_top_m: float) -> CollisionPart:
    """Convex hull of a bottom polygon at `z_bottom_m` and a top polygon at `z_top_m` (a frustum)."""
    b = np.column_stack([bottom_xy, np.full(len(bottom_xy), z_bottom_m)])
    t = np.column_stack([top_xy, np.full(len(top_xy), z_top_m)])
    return hull_part(np.vstack([b, t]))


def wall_ring_boxes(
    bottom_xy: np.ndarray, z_bottom_m: float, top_xy: np.ndarray, z_top_m: float, thickness_m: float
) -> list[CollisionPart]:
    """Thin boxes along each edge of a (possibly tapered) polygonal wall, grown inward.

    `bottom_xy` and `top_xy` are (K, 2) counter-clockwise polygons of the outer wall surface at the two
    heights (same K, vertex k of one matching vertex k of the other). Box k's outer face contains the
    mid-lines of edge k; its bottom outer edge lies at `z_bottom_m` (put that on top of the base so the
    walls never reach the floor), and the inner side is `thickness_m` in from the outer face.
    """
    if thickness_m < MIN_WALL_THICKNESS_M - 1e-12:
        raise ShapeError(f"wall thickness {thickness_m * 1e3:.1f} mm is under {MIN_WALL_THICKNESS_M * 1e3:.0f} mm")
    b = np.column_stack([bottom_xy, np.full(len(bottom_xy), z_bottom_m)])
    t = np.column_stack([top_xy, np.full(len(top_xy), z_top_m)])
    parts = []
    for k in range(len(b)):
        k2 = (k + 1) % len(b)
        eb, et = b[k2] - b[k], t[k2] - t[k]
        mb, mt = 0.5 * (b[k] + b[k2]), 0.5 * (t[k] + t[k2])
        tangent = eb + et
        tangent /= np.linalg.norm(tangent)
        rise = mt - mb
        rise -= np.dot(rise, tangent) * tangent
        height = float(np.linalg.norm(rise))
        rise /= height
        normal = np.cross(tangent, rise)  # outward for counter-clockwise polygons
        length = 0.5 * (np.linalg.norm(eb) + np.linalg.norm(et))
        centre = 0.5 * (mb + mt) - 0.5 * thickness_m * normal
        rot = np.column_stack([normal, tangent, rise])
        parts.append(box_part(centre, np.array([0.5 * thickness_m, 0.5 * length, 0.5 * height]), rot))
    return parts


def revolved_hull_part(profile_rz: np.ndarray, *, n_facets: int = 16) -> CollisionPart:
    """Faceted convex hull of a solid of revolution: circumscribed n-gons at each (r, z) profile point.

    A facet faces +x, so "lying" is a rotation of +x to -z. Sixteen facets keep a lying can or bottle
    from rolling (a roll over an edge lifts it by 2 % of its radius) while staying within 2 % of round.
    """
    prof = np.asarray(profile_rz, dtype=float)
    # only profile points on the hull of the mirrored profile can be hull vertices (fewer points, faster
    # MuJoCo compile: about 5 us per hull vertex)
    mirrored = np.vstack([prof, prof * [-1.0, 1.0]])
    keep = ConvexHull(mirrored).vertices
    keep = np.unique(keep[keep < len(prof)])
    pts = []
    for r, z in prof[keep]:
        if r <= 1e-9:
            pts.append(np.array([[0.0, 0.0, z]]))
        else:
            poly = circumscribed_polygon(r, n_facets)
            pts.append(np.column_stack([poly, np.full(n_facets, z)]))
    return hull_part(np.vstack(pts))
