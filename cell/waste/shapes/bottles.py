"""Plastic and glass bottles: a revolved profile with body, shoulder, neck and cap or lip.

Collision: one faceted (16-gon) hull of the profile. A bottle is convex apart from the neck, and the hull
of the neck region never touches a plane the bottle rests on (its radius shrinks towards the top).
Rest poses: upright, lying on a facet.
"""

from __future__ import annotations

import numpy as np

from cell.waste.categories import CategoryProperties
from cell.waste.collision_shapes import revolved_hull_part
from cell.waste.lofting import profile_v_coords, revolve_profile
from cell.waste.rotations import IDENTITY_QUAT_WXYZ, quat_turning_to_down
from cell.waste.shape_build import ShapeBuild, fraction_in, from_loft, maybe_soil, pick_colour, rgba_of, uniform
from cell.waste.textures import add_noise, paint_label_band, solid

N_SEGMENTS = 32
TEXTURE_HW = (128, 256)


def bottle_profile(
    *, body_radius_m: float, height_m: float, neck_radius_m: float, shoulder_frac: float, neck_frac: float,
    cap_height_m: float, cap_radius_m: float, base_fillet_m: float,
) -> tuple[np.ndarray, dict[str, int]]:
    """(r, z) profile from the bottom pole to the top pole, and indices of its key points."""
    r, h = body_radius_m, height_m
    z_cap = h - cap_height_m
    z_neck = z_cap - neck_frac * h
    z_shoulder = z_neck - shoulder_frac * h
    pts = [(0.0, 0.0), (r - base_fillet_m, 0.0), (r - 0.3 * base_fillet_m, 0.3 * base_fillet_m), (r, base_fillet_m)]
    key = {"body_bottom": len(pts) - 1}
    pts.append((r, z_shoulder))
    key["body_top"] = len(pts) - 1
    for t in np.linspace(0.0, 1.0, 7)[1:]:  # smooth shoulder: cosine blend of the radius
        pts.append((neck_radius_m + (r - neck_radius_m) * 0.5 * (1 + np.cos(np.pi * t)), z_shoulder + t * (z_neck - z_shoulder)))
    pts.append((neck_radius_m, z_cap))
    key["cap_bottom"] = len(pts)
    pts += [(cap_radius_m, z_cap), (cap_radius_m, h - 0.0015), (cap_radius_m - 0.0015, h), (0.0, h)]
    return np.array(pts), key


def build_bottle(rng: np.random.Generator, props: CategoryProperties, *, glass: bool) -> ShapeBuild:
    """A plastic (glass=False) or glass bottle with a random size, colour, label and dirt."""
    sz = props.size_ranges_m
    radius = uniform(rng, sz["body_radius"])
    height = uniform(rng, sz["height"])
    neck = uniform(rng, sz["neck_radius"])
    if glass:
        variant = "beer_bottle" if rng.random() < 0.6 else "wine_bottle"
        shoulder_frac = uniform(rng, (0.08, 0.14) if variant == "beer_bottle" else (0.05, 0.09))
        neck_frac = uniform(rng, (0.14, 0.24))
        cap_h, cap_r = uniform(rng, (0.006, 0.012)), neck + 0.002  # glass lip
    else:
        variant = "water_bottle" if rng.random() < 0.6 else "soda_bottle"
        shoulder_frac = uniform(rng, (0.12, 0.22))
        neck_frac = uniform(rng, (0.03, 0.07))
        cap_h, cap_r = uniform(rng, (0.010, 0.018)), neck + 0.0025
    fillet = uniform(rng, (0.003, 0.006))
    prof, key = bottle_profile(
        body_radius_m=radius, height_m=height, neck_radius_m=neck, shoulder_frac=shoulder_frac,
        neck_frac=neck_frac, cap_height_m=cap_h, cap_radius_m=cap_r, base_fillet_m=fillet,
    )
    loft = revolve_profile(prof, n_segments=N_SEGMENTS)

    base = pick_colour(rng, props)
    img = solid(TEXTURE_HW, base)
    add_noise(img, rng, 6.0)
    v = profile_v_coords(prof)
    cap_rgb = (int(rng.integers(0, 256)), int(rng.integers(0, 256)), int(rng.integers(0, 256)))
    cap_row = int(round((1 - v[key["cap_bottom"]]) * TEXTURE_HW[0]))
    if not glass:
        img[: max(cap_row, 1)] = cap_rgb
    if rng.random() < props.label_probability:
        v0, v1 = v[key["body_bottom"]], v[key["body_top"]]
        span = v1 - v0
        lo = v0 + uniform(rng, (0.1, 0.35)) * span
        hi = lo + uniform(rng, (0.3, 0.55)) * span
        paint_label_band(img, lo, min(hi, v1), rng)
    maybe_soil(img, rng, props)

    lying = quat_turning_to_down(np.array([1.0, 0.0, 0.0]))
    return from_loft(
        loft,
        img,
        name_hint=variant,
        rgba=rgba_of(base, props.opacity),
        collision_parts=(revolved_hull_part(prof),),
        rest_quats_wxyz=(np.array(IDENTITY_QUAT_WXYZ), lying),
        rest_pose_names=("upright", "lying"),
        size_fraction=0.5 * (fraction_in(radius, sz["body_radius"]) + fraction_in(height, sz["height"])),
        shell_inner_scale=0.9 if glass else 0.95,
    )
