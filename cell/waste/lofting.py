"""Watertight meshes lofted through rings of points (revolved profiles, rounded-rectangle tubs).

A loft connects K rings of M points each (counter-clockwise seen from +z) in profile order, optionally
closed by a pole point before the first and after the last ring, or closed into a torus. It also makes a
texture-coordinate grid: u runs once around the rings (0..1, with a seam column), v along the profile.
Faces index vertices (shared, so the mesh stays watertight) and, separately, texture coordinates.

Orientation: walk the profile so that the material is on the left of the walking direction when seen
with +phi pointing into the page; e.g. a solid of revolution goes bottom pole -> outer wall -> top pole.
The result is checked by its signed volume and flipped if needed, so the caller cannot get it wrong.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import trimesh

from cell.waste.errors import ShapeError


@dataclass(frozen=True, eq=False)
class LoftedMesh:
    """Vertices (N, 3) m, faces (F, 3), texture coordinates (T, 2) and per-corner texcoord indices (F, 3)."""

    vertices: np.ndarray
    faces: np.ndarray
    texcoords_uv: np.ndarray
    face_texcoords: np.ndarray

    def to_trimesh(self) -> trimesh.Trimesh:
        """The geometry as a trimesh (no processing, so vertex order is kept)."""
        return trimesh.Trimesh(vertices=self.vertices, faces=self.faces, process=False)


def loft_rings(
    rings: Sequence[np.ndarray],
    *,
    v_coords: np.ndarray,
    start_pole: np.ndarray | None = None,
    end_pole: np.ndarray | None = None,
    closed: bool = False,
    u_coords: np.ndarray | None = None,
) -> LoftedMesh:
    """Loft through `rings` (each (M, 3)) in order.

    Args:
        rings: K rings of the same point count M >= 3.
        v_coords: texture v of each ring (K,), plus one more (K + 1,) for a closed loft (the closing row),
            plus one at each end for the poles that are given (pole rows come first / last).
        start_pole, end_pole: optional (3,) points closing the first / last ring with a fan.
        closed: connect the last ring back to the first (torus topology); no poles then.
        u_coords: optional (M + 1,) texture u of the ring columns (default evenly spaced 0..1).
    """
    rings = [np.asarray(r, dtype=float) for r in rings]
    k, m = len(rings), len(rings[0])
    if m < 3 or any(r.shape != (m, 3) for r in rings):
        raise ShapeError("loft rings must all be (M, 3) arrays with M >= 3")
    if closed and (start_pole is not None or end_pole is not None):
        raise ShapeError("a closed loft has no poles")
    n_pole_rows = int(start_pole is not None) + int(end_pole is not None)
    expected_v = k + (1 if closed else 0) + n_pole_rows
    v_coords = np.asarray(v_coords, dtype=float)
    if v_coords.shape != (expected_v,):
        raise ShapeError(f"loft needs {expected_v} v coordinates, got {v_coords.shape}")
    u = np.linspace(0.0, 1.0, m + 1) if u_coords is None else np.asarray(u_coords, dtype=float)

    # vertices: [start pole] rings [end pole]
    parts = []
    off = 0
    if start_pole is not None:
        parts.append(np.asarray(start_pole, dtype=float).reshape(1, 3))
        off = 1
    parts.extend(rings)
    if end_pole is not None:
        parts.append(np.asarray(end_pole, dtype=float).reshape(1, 3))
    vertices = np.vstack(parts)

    # texcoords: pole rows have M entries (centred u), ring rows M + 1 entries
    vi = 0
    tex_rows = []
    if start_pole is not None:
        tex_rows.append(np.stack([0.5 * (u[:-1] + u[1:]), np.full(m, v_coords[0])], axis=1))
        vi = 1
    ring_v = v_coords[vi : vi + k + (1 if closed else 0)]
    for v in ring_v:
        tex_rows.append(np.stack([u, np.full(m + 1, v)], axis=1))
    if end_pole is not None:
        tex_rows.append(np.stack([0.5 * (u[:-1] + u[1:]), np.full(m, v_coords[-1])], axis=1))
    texcoords = np.vstack(tex_rows)
    t_off = m if start_pole is not None else 0
    n_tex_ring_rows = len(ring_v)

    j = np.arange(m)
    jn = (j + 1) % m
    faces, ftex = [], []
    n_bands = k if closed else k - 1
    for i in range(n_bands):
        i2 = (i + 1) % k
        a, b = off + i * m + j, off + i * m + jn
        c, d = off + i2 * m + jn, off + i2 * m + j
        ta, tb = t_off + i * (m + 1) + j, t_off + i * (m + 1) + j + 1
        tc, td = t_off + (i + 1) * (m + 1) + j + 1, t_off + (i + 1) * (m + 1) + j
        faces += [np.stack([a, b, c], 1), np.stack([a, c, d], 1)]
        ftex += [np.stack([ta, tb, tc], 1), np.stack([ta, tc, td], 1)]
    if start_pole is not None:
        p = np.zeros(m, dtype=int)
        faces.append(np.stack([p, off + jn, off + j], 1))
        ftex.append(np.stack([j, t_off + j + 1, t_off + j], 1))
    if end_pole is not None:
        p = np.full(m, len(vertices) - 1)
        last = off + (k - 1) * m
        faces.append(np.stack([last + j, last + jn, p], 1))
        t_last = t_off + (n_tex_ring_rows - 1) * (m + 1)
        t_pole = t_off + n_tex_ring_rows * (m + 1)
        ftex.append(np.stack([t_last + j, t_last + j + 1, t_pole + j], 1))
    faces_arr = np.vstack(faces).astype(np.int64)
    ftex_arr = np.vstack(ftex).astype(np.int64)

    if signed_volume(vertices, faces_arr) < 0:
        faces_arr = faces_arr[:, ::-1].copy()
        ftex_arr = ftex_arr[:, ::-1].copy()
    return LoftedMesh(vertices, faces_arr, texcoords, ftex_arr)


def signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    """Signed volume of a closed triangle mesh (positive when faces point outward)."""
    tri = vertices[faces]
    return float(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0)


def circle_ring(radius_m: float, z_m: float, n: int, *, phase_rad: float = 0.0) -> np.ndarray:
    """(n, 3) points of a horizontal circle, counter-clockwise from +z, first at angle `phase_rad`."""
    a = phase_rad + 2.0 * np.pi * np.arange(n) / n
    return np.stack([radius_m * np.cos(a), radius_m * np.sin(a), np.full(n, z_m)], axis=1)


def profile_v_coords(profile_rz: np.ndarray) -> np.ndarray:
    """Texture v of each profile point: cumulative arc length in the (r, z) plane, scaled to 0..1."""
    seg = np.linalg.norm(np.diff(profile_rz, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    return s / s[-1]


def revolve_profile(
    profile_rz: np.ndarray, *, n_segments: int, closed: bool = False, phase_rad: float = 0.0
) -> LoftedMesh:
    """Solid of revolution of an (r, z) profile about the z axis.

    A first or last profile point with r == 0 becomes a pole. `closed=True` revolves a closed loop of
    points (all with r > 0; e.g. an annulus cross-section), the last point joining the first.
    """
    prof = np.asarray(profile_rz, dtype=float)
    if closed:
        loop = np.vstack([prof, prof[:1]])
        v = profile_v_coords(loop)
        rings = [circle_ring(r, z, n_segments, phase_rad=phase_rad) for r, z in prof]
        return loft_rings(rings, v_coords=v, closed=True)
    v = profile_v_coords(prof)
    start = end = None
    lo, hi = 0, len(prof)
    if prof[0, 0] <= 1e-12:
        start, lo = np.array([0.0, 0.0, prof[0, 1]]), 1
    if prof[-1, 0] <= 1e-12:
        end, hi = np.array([0.0, 0.0, prof[-1, 1]]), len(prof) - 1
    rings = [circle_ring(r, z, n_segments, phase_rad=phase_rad) for r, z in prof[lo:hi]]
    return loft_rings(rings, v_coords=v, start_pole=start, end_pole=end)


def rounded_rect_ring(
    half_x_m: float, half_y_m: float, corner_radius_m: float, z_m: float, *, n_per_corner: int
) -> np.ndarray:
    """(4 * n_per_corner, 3) points of a horizontal rounded rectangle, counter-clockwise from +z.

    The corner radius is clamped below the smaller half-size so no two points coincide. Every call with
    the same `n_per_corner` gives the same point count, so rings of different sizes can be lofted.
    """
    rc = min(corner_radius_m, 0.97 * min(half_x_m, half_y_m))
    pts = []
    centres = [(half_x_m - rc, half_y_m - rc), (-half_x_m + rc, half_y_m - rc),
               (-half_x_m + rc, -half_y_m + rc), (half_x_m - rc, -half_y_m + rc)]
    for q, (cx, cy) in enumerate(centres):
        a = q * np.pi / 2 + np.linspace(0.0, np.pi / 2, n_per_corner)
        pts.append(np.stack([cx + rc * np.cos(a), cy + rc * np.sin(a)], axis=1))
    xy = np.vstack(pts)
    return np.column_stack([xy, np.full(len(xy), z_m)])


def ring_u_coords(ring: np.ndarray) -> np.ndarray:
    """(M + 1,) texture u of a ring's columns by arc length (0 at the first point, 1 back at it)."""
    closed = np.vstack([ring, ring[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    return s / s[-1]
