"""Mesh booleans with manifold3d (exact, deterministic), for shapes that are unions of simple solids."""

from __future__ import annotations

from typing import Sequence

import manifold3d
import numpy as np
import trimesh

from cell.waste.errors import ShapeError


def to_manifold(vertices_m: np.ndarray, faces: np.ndarray) -> manifold3d.Manifold:
    """A manifold3d solid from a watertight, outward-oriented triangle mesh."""
    mesh = manifold3d.Mesh(
        vert_properties=np.ascontiguousarray(vertices_m, dtype=np.float32),
        tri_verts=np.ascontiguousarray(faces, dtype=np.uint32),
    )
    solid = manifold3d.Manifold(mesh)
    if solid.status() != manifold3d.Error.NoError:
        raise ShapeError(f"mesh is not a closed manifold: {solid.status()}")
    return solid


def to_trimesh(solid: manifold3d.Manifold) -> trimesh.Trimesh:
    """The triangle mesh of a manifold3d solid (float64 vertices, metres)."""
    out = solid.to_mesh()
    return trimesh.Trimesh(
        vertices=np.asarray(out.vert_properties[:, :3], dtype=float),
        faces=np.asarray(out.tri_verts, dtype=np.int64),
        process=False,
    )


def union(solids: Sequence[manifold3d.Manifold]) -> trimesh.Trimesh:
    """Union of solids as a watertight trimesh."""
    if not solids:
        raise ShapeError("union of no solids")
    result = manifold3d.Manifold.batch_boolean(list(solids), manifold3d.OpType.Add)
    if result.is_empty():
        raise ShapeError("union is empty")
    return to_trimesh(result)


def box_solid(centre_m: np.ndarray, size_m: np.ndarray, rot: np.ndarray | None = None) -> manifold3d.Manifold:
    """A box of full edge lengths `size_m`, centred at `centre_m`, axes = columns of `rot`."""
    solid = manifold3d.Manifold.cube(list(map(float, size_m)), True)
    return _placed(solid, centre_m, rot)


def sphere_solid(centre_m: np.ndarray, radius_m: float, segments: int = 24) -> manifold3d.Manifold:
    """A faceted sphere."""
    return manifold3d.Manifold.sphere(float(radius_m), segments).translate(list(map(float, centre_m)))


def prism_solid(vertices_m: np.ndarray) -> manifold3d.Manifold:
    """The convex hull of points as a solid."""
    return manifold3d.Manifold.hull_points(np.ascontiguousarray(vertices_m, dtype=np.float64))


def _placed(solid: manifold3d.Manifold, centre_m: np.ndarray, rot: np.ndarray | None) -> manifold3d.Manifold:
    r = np.eye(3) if rot is None else np.asarray(rot, dtype=float)
    affine = np.column_stack([r, np.asarray(centre_m, dtype=float)])  # 3x4
    return solid.transform(affine.tolist())
