"""Plastic containers: open round tubs (yoghurt, margarine) and rounded-rectangle trays (food trays).

Visual: rounded-rectangle rings lofted into a thin-walled open vessel with a rim flange.
Collision (hollow): a base prism (the first part) and 12 tapered wall boxes standing on it, 4 mm thick,
grown inward; their top edge follows the flange, so the collision width includes it.
Rest pose: upright only (an upside-down tub would stand on its 12 wall boxes: many contacts).
"""

from __future__ import annotations

import numpy as np

from cell.waste.categories import CategoryProperties
from cell.waste.collision_shapes import MIN_WALL_THICKNESS_M, circumscribed_polygon, prism_part, wall_ring_boxes
from cell.waste.lofting import loft_rings, ring_u_coords, rounded_rect_ring
from cell.waste.rotations import IDENTITY_QUAT_WXYZ
from cell.waste.shape_build import ShapeBuild, fraction_in, from_loft, maybe_soil, pick_colour, rgba_of, uniform
from cell.waste.textures import add_noise, paint_label_band, solid

N_PER_CORNER = 8
TEXTURE_HW = (128, 256)
COLLISION_BASE_M = 0.004


def build_container(rng: np.random.Generator, props: CategoryProperties) -> ShapeBuild:
    """A round tub or a rectangular tray with a random size, taper, flange and colour."""
    sz = props.size_ranges_m
    hy = uniform(rng, sz["top_half_width"])
    tub = rng.random() < 0.5
    if tub:
        hx, corner, variant = hy, hy, "tub"
        height = uniform(rng, (0.045, sz["height"][1]))
    else:
        hx = max(hy, uniform(rng, sz["top_half_length"]))
        corner, variant = uniform(rng, (0.008, 0.018)), "tray"
        height = uniform(rng, (sz["height"][0], 0.055))
    taper = uniform(rng, sz["taper"])
    flange = uniform(rng, (0.0015, 0.003))
    wall, base = uniform(rng, (0.0008, 0.0012)), 0.0012
    lip = 0.002  # flange thickness

    def ring(inset: float, z: float) -> np.ndarray:
        return rounded_rect_ring(hx - inset, hy - inset, max(corner - inset, 0.002), z, n_per_corner=N_PER_CORNER)

    def taper_at(z: float) -> float:
        return taper * (1.0 - z / height)

    rings = [
        ring(taper, 0.0),
        ring(taper_at(height - lip), height - lip),
        ring(-flange, height - lip),
        ring(-flange, height),
        ring(wall, height),
        ring(taper_at(base) + wall, base),
    ]
    d = [np.linalg.norm(rings[i + 1] - rings[i], axis=1).mean() for i in range(len(rings) - 1)]
    s = np.concatenate([[0.0, hx], hx + np.cumsum(d), [hx + np.sum(d) + hx]])
    loft = loft_rings(rings, v_coords=s / s[-1], start_pole=np.zeros(3), end_pole=np.array([0.0, 0.0, base]),
                      u_coords=ring_u_coords(rings[0]))

    base_rgb = pick_colour(rng, props)
    img = solid(TEXTURE_HW, base_rgb)
    add_noise(img, rng, 4.0)
    v = s / s[-1]
    if rng.random() < props.label_probability:
        paint_label_band(img, v[1] + 0.2 * (v[2] - v[1]), v[1] + 0.8 * (v[2] - v[1]), rng)
    maybe_soil(img, rng, props)

    if tub:
        def poly(inset: float) -> np.ndarray:
            return circumscribed_polygon(hx - inset, 12)
    else:
        def poly(inset: float) -> np.ndarray:
            return rounded_rect_ring(hx - inset, hy - inset, max(corner - inset, 0.002), 0.0, n_per_corner=3)[:, :2]
    zb = COLLISION_BASE_M
    parts = [prism_part(poly(taper), 0.0, poly(taper_at(zb)), zb)]
    parts += wall_ring_boxes(poly(taper_at(zb)), zb, poly(-flange), height, MIN_WALL_THICKNESS_M)
    return from_loft(
        loft,
        img,
        name_hint=variant,
        rgba=rgba_of(base_rgb, props.opacity),
        collision_parts=tuple(parts),
        rest_quats_wxyz=(np.array(IDENTITY_QUAT_WXYZ),),
        rest_pose_names=("upright",),
        size_fraction=(fraction_in(hx, (sz["top_half_width"][0], sz["top_half_length"][1]))
                       + fraction_in(height, sz["height"])) / 2.0,
    )
