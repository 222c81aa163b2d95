"""Wood: sticks (laths, offcuts) and blocks with eased edges and grain.

Visual: a rounded box (see `boxes.rounded_box_mesh`) with wood grain along its length.
Collision: one box primitive. Mass from a density of 400-750 kg/m^3, clipped to the category range.
Rest poses: flat; on its side when that is not too tippy.
"""

from __future__ import annotations

import numpy as np

from cell.waste.categories import CategoryProperties
from cell.waste.collision_shapes import box_part
from cell.waste.shape_build import ShapeBuild, fraction_in, from_mesh_box_projected, maybe_soil, pick_colour, rgba_of, uniform
from cell.waste.shapes.boxes import box_rest_poses, rounded_box_mesh
from cell.waste.textures import add_noise, paint_wood_grain, solid

ATLAS_HW = (128, 192)


def build_wood(rng: np.random.Generator, props: CategoryProperties) -> ShapeBuild:
    """A stick or a block of wood."""
    sz = props.size_ranges_m
    if rng.random() < 0.6:
        variant = "stick"
        length = uniform(rng, (0.15, sz["length"][1]))
        width = uniform(rng, (sz["width"][0], 0.045))
        thick = min(uniform(rng, (sz["thickness"][0], 0.025)), width)
    else:
        variant = "block"
        length = uniform(rng, (sz["length"][0], 0.12))
        width = min(uniform(rng, (0.03, sz["width"][1])), length)
        thick = min(uniform(rng, (0.015, sz["thickness"][1])), width)
    size = np.array([length, width, thick])
    mesh = rounded_box_mesh(size, corner_radius_m=0.0015, bevel_m=0.001)
    density = uniform(rng, (400.0, 750.0))

    base = pick_colour(rng, props)
    img = solid(ATLAS_HW, base)
    paint_wood_grain(img, rng)
    add_noise(img, rng, 5.0)
    maybe_soil(img, rng, props)

    quats, names = box_rest_poses(size)
    return from_mesh_box_projected(
        mesh,
        img,
        name_hint=variant,
        rgba=rgba_of(base, props.opacity),
        collision_parts=(box_part(np.array([0.0, 0.0, 0.5 * thick]), 0.5 * size),),
        rest_quats_wxyz=quats,
        rest_pose_names=names,
        size_fraction=float(np.mean([fraction_in(length, sz["length"]), fraction_in(width, sz["width"])])),
        mass_hint_kg=density * float(mesh.volume),
    )
