"""Foam pieces: broken chunks of expanded polystyrene packaging.

Visual and collision: a block (flat top and bottom, like moulded or sheet foam) with 3-7 of its corners
and edges broken off by plane cuts; convex, with exactly planar faces. Cut planes are kept at least
15 degrees from every other face: a piece resting on two nearly coplanar faces rocks between them, and
very light pieces then jitter forever. Texture: white beads (speckle) and dirt. Mass from a density of
12-30 kg/m^3, clipped to the category range. Rest poses: found from the hull (`stable_poses`).
"""

from __future__ import annotations

import manifold3d
import numpy as np

from cell.waste.booleans import box_solid, to_trimesh
from cell.waste.categories import CategoryProperties
from cell.waste.collision_shapes import hull_part
from cell.waste.shape_build import ShapeBuild, fraction_in, from_mesh_box_projected, maybe_soil, pick_colour, rgba_of, uniform
from cell.waste.textures import add_noise, paint_speckle, solid

ATLAS_HW = (128, 192)
MIN_THICKNESS_M = 0.015
MIN_FACE_ANGLE_RAD = np.deg2rad(15.0)


def _broken_block(rng: np.random.Generator, dims_m: np.ndarray) -> manifold3d.Manifold:
    """A box of full size `dims_m` with some corners cut off by planes (centred at the origin)."""
    half = 0.5 * dims_m
    solid = box_solid(np.zeros(3), dims_m)
    normals = [np.array(v, dtype=float) for v in np.vstack([np.eye(3), -np.eye(3)])]
    n_cuts = int(rng.integers(3, 8))
    for _ in range(n_cuts):
        for _attempt in range(10):
            corner = half * rng.choice([-1.0, 1.0], size=3)
            n = np.sign(corner) * rng.uniform(0.2, 1.0, size=3) / half  # leans to the corner's faces
            n /= np.linalg.norm(n)
            if all(np.arccos(np.clip(n @ m, -1, 1)) >= MIN_FACE_ANGLE_RAD for m in normals):
                break
        else:
            continue
        depth = rng.uniform(0.15, 0.4) * float(np.abs(n) @ half)  # how far in from the corner
        offset = float(n @ corner) - depth
        solid = solid.trim_by_plane((-n).tolist(), -offset)
        normals.append(n)
    return solid


def build_foam(rng: np.random.Generator, props: CategoryProperties) -> ShapeBuild:
    """An irregular convex foam chunk."""
    sz = props.size_ranges_m
    size = uniform(rng, sz["size"])
    dims = np.array([size, size * uniform(rng, (0.4, 1.0)), max(size * uniform(rng, (0.2, 0.6)), MIN_THICKNESS_M)])
    mesh = to_trimesh(_broken_block(rng, dims))
    mesh.vertices[:, 2] += 0.5 * dims[2]

    base = pick_colour(rng, props)
    img = solid(ATLAS_HW, base)
    paint_speckle(img, rng, fraction=0.15, amount=0.12)
    add_noise(img, rng, 3.0)
    maybe_soil(img, rng, props)

    return from_mesh_box_projected(
        mesh,
        img,
        name_hint="foam_chunk",
        rgba=rgba_of(base, props.opacity),
        collision_parts=(hull_part(np.asarray(mesh.vertices)),),
        rest_quats_wxyz=(),
        rest_pose_names=(),
        size_fraction=fraction_in(size, sz["size"]),
        mass_hint_kg=uniform(rng, (12.0, 30.0)) * float(mesh.volume),
    )
