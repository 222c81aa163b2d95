"""Metal cans: a revolved profile with a tapered bottom, a necked top and a lid rim.

Collision: one faceted (16-gon) hull; rest poses upright and lying on a facet. A fifth of the cans are
slightly crushed (flattened across y by 5-20 %), which keeps the hull convex and the +x facet flat.
"""

from __future__ import annotations

import numpy as np

from cell.waste.categories import CategoryProperties
from cell.waste.collision_shapes import hull_part, revolved_hull_part
from cell.waste.lofting import LoftedMesh, profile_v_coords, revolve_profile
from cell.waste.rotations import IDENTITY_QUAT_WXYZ, quat_turning_to_down
from cell.waste.shape_build import ShapeBuild, fraction_in, from_loft, maybe_soil, pick_colour, rgba_of, uniform
from cell.waste.textures import add_noise, paint_label_band, solid

N_SEGMENTS = 32
TEXTURE_HW = (128, 256)
METAL_RGB = (200, 200, 205)


def can_profile(radius_m: float, height_m: float) -> tuple[np.ndarray, tuple[int, int]]:
    """(r, z) profile from the bottom pole to the top pole, and the indices of the label's body section."""
    r, h = radius_m, height_m
    pts = np.array([
        (0.0, 0.0), (r - 0.005, 0.0), (r - 0.001, 0.004), (r, 0.007),
        (r, h - 0.014), (r - 0.004, h - 0.005), (r - 0.0045, h - 0.001), (r - 0.0055, h), (0.0, h),
    ])
    return pts, (3, 4)


def build_can(rng: np.random.Generator, props: CategoryProperties) -> ShapeBuild:
    """A drink or food can with a random size, printed wrap-around label and dirt."""
    sz = props.size_ranges_m
    radius = uniform(rng, sz["radius"])
    height = uniform(rng, sz["height"])
    variant = "slim_can" if radius < 0.029 else ("food_can" if height < 0.105 else "soda_can")
    prof, (i0, i1) = can_profile(radius, height)
    loft = revolve_profile(prof, n_segments=N_SEGMENTS)
    part = revolved_hull_part(prof)
    squash = 1.0
    if rng.random() < 0.2:
        squash = uniform(rng, (0.80, 0.95))
    vertices = loft.vertices * [1.0, squash, 1.0]

    img = solid(TEXTURE_HW, METAL_RGB)
    add_noise(img, rng, 8.0)
    base = pick_colour(rng, props)
    v = profile_v_coords(prof)
    if rng.random() < props.label_probability:
        bg = paint_label_band(img, v[i0], v[i1], rng)
        r0, r1 = int(round((1 - v[i1]) * TEXTURE_HW[0])), int(round((1 - v[i0]) * TEXTURE_HW[0]))
        # wrap-around print: the label colour is the can colour
        img[r0:r1][np.all(img[r0:r1] == bg, axis=-1)] = base
    maybe_soil(img, rng, props)

    loft = LoftedMesh(vertices, loft.faces, loft.texcoords_uv, loft.face_texcoords)
    lying = quat_turning_to_down(np.array([1.0, 0.0, 0.0]))
    return from_loft(
        loft,
        img,
        name_hint=variant if squash == 1.0 else f"crushed_{variant}",
        rgba=rgba_of(base, props.opacity),
        collision_parts=(hull_part(part.vertices_m * [1.0, squash, 1.0]),),
        rest_quats_wxyz=(np.array(IDENTITY_QUAT_WXYZ), lying),
        rest_pose_names=("upright", "lying"),
        size_fraction=0.5 * (fraction_in(radius, sz["radius"]) + fraction_in(height, sz["height"])),
        shell_inner_scale=0.95,
    )
