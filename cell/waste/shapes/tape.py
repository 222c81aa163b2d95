"""Adhesive tape rolls: an annulus (tape wound on a cardboard core) with a through hole.

Visual: a revolved closed loop (bottom face, outer face, top face, inner face), slightly chamfered.
Collision (hollow): a ring of 12 boxes, as thick as the roll, outer faces on the roll's outer surface;
the hole stays open, so a small object can fall through it.
Rest poses: flat; on its edge (resting on an outer facet) when the roll is wide enough to stand.
"""

from __future__ import annotations

import numpy as np

from cell.waste.categories import CategoryProperties
from cell.waste.collision_shapes import circumscribed_polygon, wall_ring_boxes
from cell.waste.lofting import profile_v_coords, revolve_profile
from cell.waste.rotations import IDENTITY_QUAT_WXYZ, quat_turning_to_down
from cell.waste.shape_build import ShapeBuild, fraction_in, from_loft, maybe_soil, pick_colour, rgba_of, uniform
from cell.waste.textures import add_noise, solid
from cell.waste.waste_object import CollisionPart

N_SEGMENTS = 40
N_WALL_BOXES = 12
TEXTURE_HW = (128, 256)
CORE_RGB = (150, 115, 75)
MIN_EDGE_TIPPING_RAD = np.deg2rad(12.0)
SHORTEN_M = 0.0005


def _shortened(part: CollisionPart, by_m: float) -> CollisionPart:
    """A wall box `by_m` shorter at both ends of its z axis (same centre)."""
    hx, hy, hz = part.size
    return CollisionPart("box", (hx, hy, hz - by_m), part.pos_m, part.quat_wxyz)


def tape_profile(inner_radius_m: float, outer_radius_m: float, width_m: float, chamfer_m: float) -> np.ndarray:
    """Closed (r, z) loop of the roll cross-section, starting at the inner bottom corner."""
    ri, ro, w, c = inner_radius_m, outer_radius_m, width_m, chamfer_m
    return np.array([(ri, 0.0), (ro - c, 0.0), (ro, c), (ro, w - c), (ro - c, w), (ri, w)])


def build_tape(rng: np.random.Generator, props: CategoryProperties) -> ShapeBuild:
    """A tape roll with a random core size, remaining tape thickness, width and tape colour."""
    sz = props.size_ranges_m
    ri = uniform(rng, sz["inner_radius"])
    thickness = uniform(rng, sz["roll_thickness"])
    w = uniform(rng, sz["width"])
    ro = ri + thickness
    prof = tape_profile(ri, ro, w, chamfer_m=0.0008)
    loft = revolve_profile(prof, n_segments=N_SEGMENTS, closed=True)

    tape_rgb = pick_colour(rng, props)
    img = solid(TEXTURE_HW, tape_rgb)
    add_noise(img, rng, 4.0)
    h = TEXTURE_HW[0]
    v = profile_v_coords(np.vstack([prof, prof[:1]]))
    core_frac = min(0.003 / thickness, 0.5)  # 3 mm of cardboard core on the end faces
    rows = lambda va, vb: slice(int(round((1 - vb) * h)), int(round((1 - va) * h)))  # noqa: E731
    img[rows(v[5], v[6])] = CORE_RGB  # inner face
    img[rows(v[0], v[0] + core_frac * (v[1] - v[0]))] = CORE_RGB  # bottom face, next to the hole
    img[rows(v[5] - core_frac * (v[5] - v[4]), v[5])] = CORE_RGB  # top face, next to the hole
    for k in range(int(rng.integers(3, 8))):  # wound layers: faint rings on the end faces
        f = rng.uniform(core_frac, 1.0)
        img[rows(v[0] + f * (v[1] - v[0]), v[0] + f * (v[1] - v[0]) + 0.004)] *= 0.9
        img[rows(v[5] - f * (v[5] - v[4]), v[5] - f * (v[5] - v[4]) + 0.004)] *= 0.9
    maybe_soil(img, rng, props)

    poly = circumscribed_polygon(ro, N_WALL_BOXES)
    parts = wall_ring_boxes(poly, 0.0, poly, w, thickness)
    # Only boxes 0, 4 and 8 reach the end faces; the others are 0.5 mm shorter at each end. A flat roll
    # then stands on a tripod of 3 boxes (12 contacts instead of 48) and looks the same.
    parts = [p if k % 4 == 0 else _shortened(p, SHORTEN_M) for k, p in enumerate(parts)]
    quats, names = [np.array(IDENTITY_QUAT_WXYZ)], ["flat"]
    # A roll on its edge rolls away like a wheel: only wide rolls stand on edge, and only when the category
    # allows it.
    if "on_edge" in props.rest_poses and np.arctan2(0.5 * w, ro) >= MIN_EDGE_TIPPING_RAD:
        quats.append(quat_turning_to_down(np.array([1.0, 0.0, 0.0])))
        names.append("on_edge")
    kind = "packing_tape" if w > 0.04 else ("masking_tape" if ri > 0.02 else "office_tape")
    return from_loft(
        loft,
        img,
        name_hint=kind,
        rgba=rgba_of(tape_rgb, props.opacity),
        collision_parts=tuple(parts),
        rest_quats_wxyz=tuple(quats),
        rest_pose_names=tuple(names),
        size_fraction=(fraction_in(ri, sz["inner_radius"]) + fraction_in(thickness, sz["roll_thickness"])
                       + fraction_in(w, sz["width"])) / 3.0,
    )
