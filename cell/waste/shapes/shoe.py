"""Shoes: a rough closed shoe made of a sole, a low toe box and a high heel/ankle part.

Visual: union (manifold3d) of three convex solids: the extruded footprint (sole), the hull of the front
footprint and a low toe outline (toe box), the hull of the rear footprint and a collar outline
(ankle). The union is concave along the instep. Length along x (toe at +x), width along y.
Collision: the same three convex hulls as convex_mesh parts.
Rest poses: found from the hull (upright on the sole first, then on a side).
"""

from __future__ import annotations

import numpy as np

from cell.waste.booleans import prism_solid, union
from cell.waste.categories import CategoryProperties
from cell.waste.collision_shapes import hull_part
from cell.waste.shape_build import ShapeBuild, fraction_in, from_mesh_box_projected, maybe_soil, pick_colour, rgba_of, uniform
from cell.waste.textures import add_noise, solid
from cell.waste.uv_mapping import atlas_cell_pixels

ATLAS_HW = (128, 192)
SOLE_RGB = ((30, 30, 30), (235, 235, 230), (150, 110, 70))


def footprint(length_m: float, width_m: float, n: int = 24) -> np.ndarray:
    """(n, 2) convex outline of a foot: a superellipse narrowing towards the heel (-x)."""
    t = 2 * np.pi * np.arange(n) / n
    c, s = np.cos(t), np.sin(t)
    x = 0.5 * length_m * np.sign(c) * np.abs(c) ** (2 / 2.6)
    y = 0.5 * width_m * np.sign(s) * np.abs(s) ** (2 / 2.6)
    y *= 0.78 + 0.22 * np.clip((x / (0.5 * length_m) + 1) / 1.4, 0, 1)  # heel narrower than the ball
    return np.stack([x, y], axis=1)


def _at(xy: np.ndarray, z: float) -> np.ndarray:
    return np.column_stack([xy, np.full(len(xy), z)])


def build_shoe(rng: np.random.Generator, props: CategoryProperties) -> ShapeBuild:
    """A shoe with a random length, width, height, sole thickness and colours."""
    sz = props.size_ranges_m
    length = uniform(rng, sz["length"])
    width = uniform(rng, sz["width"])
    height = uniform(rng, sz["height"])
    sole_t = uniform(rng, (0.018, 0.03))
    toe_h = uniform(rng, (0.035, 0.05))
    foot = footprint(length, width)
    inner = footprint(length - 0.006, width - 0.006)

    sole_pts = np.vstack([_at(foot * 0.985, 0.0), _at(foot, 0.004), _at(foot, sole_t)])
    front = inner[inner[:, 0] > -0.1 * length]
    toe_top = footprint(0.55 * length, 0.7 * width)
    toe_top = toe_top[toe_top[:, 0] > -0.05 * length] + [0.18 * length, 0.0]
    toe_pts = np.vstack([_at(front, sole_t - 0.002), _at(toe_top, sole_t + toe_h)])
    rear = inner[inner[:, 0] < 0.12 * length]
    collar = footprint(0.3 * length, 0.72 * width) + [-0.28 * length, 0.0]
    instep = footprint(0.25 * length, 0.6 * width) + [0.05 * length, 0.0]
    ankle_pts = np.vstack([_at(rear, sole_t - 0.002), _at(instep, sole_t + 0.55 * (height - sole_t)), _at(collar, height)])
    mesh = union([prism_solid(p) for p in (sole_pts, toe_pts, ankle_pts)])

    upper = pick_colour(rng, props)
    sole_rgb = SOLE_RGB[int(rng.integers(len(SOLE_RGB)))]
    img = solid(ATLAS_HW, upper)
    add_noise(img, rng, 6.0)
    sole_frac = sole_t / height
    for axis in (0, 1):
        for positive in (True, False):
            rows, cols = atlas_cell_pixels(ATLAS_HW, axis, positive)
            n_rows = rows.stop - rows.start
            img[rows.stop - int(round(sole_frac * n_rows)) : rows.stop, cols] = sole_rgb
            if rng.random() < 0.5:  # a stripe on the side panel
                stripe = (int(rng.integers(0, 256)), int(rng.integers(0, 256)), int(rng.integers(0, 256)))
                r0 = rows.start + int(rng.uniform(0.35, 0.6) * n_rows)
                img[r0 : r0 + 5, cols] = stripe
    rows, cols = atlas_cell_pixels(ATLAS_HW, 2, False)
    img[rows, cols] = sole_rgb
    maybe_soil(img, rng, props)

    return from_mesh_box_projected(
        mesh,
        img,
        name_hint="sneaker" if sole_rgb == SOLE_RGB[1] else "shoe",
        rgba=rgba_of(upper, props.opacity),
        collision_parts=tuple(hull_part(p) for p in (sole_pts, toe_pts, ankle_pts)),
        rest_quats_wxyz=(),
        rest_pose_names=(),
        size_fraction=float(np.mean([fraction_in(length, sz["length"]), fraction_in(width, sz["width"]),
                                     fraction_in(height, sz["height"])])),
        shell_inner_scale=0.8,
    )
