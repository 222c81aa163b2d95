"""What a category shape builder returns, before mass properties and recentring.

Builders (in `cell.waste.shapes`) work in a build frame: +z up, the object standing in its first rest
pose on z = 0. `procedural.make_waste_object` then computes the centre of mass from the visual mesh and
moves everything so that the object frame origin is the centre of mass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from cell.waste.categories import CategoryProperties
from cell.waste.lofting import LoftedMesh
from cell.waste.textures import add_soiling, finish
from cell.waste.uv_mapping import box_projection_uv
from cell.waste.waste_object import CollisionPart


@dataclass(frozen=True, eq=False)
class ShapeBuild:
    """Geometry and appearance of one procedural object (build frame, metres).

    Attributes:
        name_hint: variant name, e.g. "soda_can".
        vertices_m, faces: watertight visual mesh.
        texcoords_uv, face_texcoords, texture_rgb: texture (see `WasteObject`), all None or all given.
        rgba: main colour and opacity (0..1).
        collision_parts: collision primitives in the build frame.
        rest_quats_wxyz, rest_pose_names: named rest orientations; empty tuples = find them from the
            convex hull of the collision parts (`stable_poses`).
        size_fraction: where the sampled size lies in the category's range (0 smallest .. 1 largest);
            sets the mass within the category's mass range.
        mass_hint_kg: mass from a density (solid materials), clipped to the category range; or None.
        shell_inner_scale: see `mass_properties`; None for solids and open objects with real walls.
    """

    name_hint: str
    vertices_m: np.ndarray
    faces: np.ndarray
    texcoords_uv: np.ndarray | None
    face_texcoords: np.ndarray | None
    texture_rgb: np.ndarray | None
    rgba: tuple[float, float, float, float]
    collision_parts: tuple[CollisionPart, ...]
    rest_quats_wxyz: tuple[np.ndarray, ...]
    rest_pose_names: tuple[str, ...]
    size_fraction: float
    mass_hint_kg: float | None = None
    shell_inner_scale: float | None = None


def uniform(rng: np.random.Generator, rng_range: tuple[float, float]) -> float:
    """A float drawn uniformly from (low, high)."""
    return float(rng.uniform(rng_range[0], rng_range[1]))


def fraction_in(value: float, rng_range: tuple[float, float]) -> float:
    """Where `value` lies in (low, high), clipped to 0..1."""
    lo, hi = rng_range
    return float(np.clip((value - lo) / (hi - lo), 0.0, 1.0)) if hi > lo else 0.5


def pick_colour(rng: np.random.Generator, props: CategoryProperties) -> tuple[int, int, int]:
    """One colour of the category palette."""
    return props.palette_rgb[int(rng.integers(len(props.palette_rgb)))]


def rgba_of(rgb: tuple[int, int, int], opacity: float) -> tuple[float, float, float, float]:
    """8-bit RGB plus opacity as an rgba tuple in 0..1."""
    return (rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0, float(opacity))


def maybe_soil(img: np.ndarray, rng: np.random.Generator, props: CategoryProperties) -> bool:
    """Add dirt blotches with the category's soiling probability (in place); True if soiled."""
    if rng.random() < props.soiling_probability:
        add_soiling(img, rng)
        return True
    return False


def from_loft(
    loft: LoftedMesh, texture: np.ndarray, **fields
) -> ShapeBuild:
    """A ShapeBuild with the loft's mesh and texture coordinates and the float `texture` image."""
    return ShapeBuild(
        vertices_m=loft.vertices,
        faces=loft.faces,
        texcoords_uv=loft.texcoords_uv,
        face_texcoords=loft.face_texcoords,
        texture_rgb=finish(texture),
        **fields,
    )


def from_mesh_box_projected(mesh: trimesh.Trimesh, texture: np.ndarray, **fields) -> ShapeBuild:
    """A ShapeBuild of a mesh textured by box projection into the 2 x 3 atlas (see `uv_mapping`)."""
    v = np.asarray(mesh.vertices, dtype=float)
    f = np.asarray(mesh.faces, dtype=np.int64)
    tex, ftex = box_projection_uv(v, f)
    return ShapeBuild(
        vertices_m=v, faces=f, texcoords_uv=tex, face_texcoords=ftex, texture_rgb=finish(texture), **fields
    )
