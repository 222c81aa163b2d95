"""Open cups: paper cups, drinking glasses and ceramic mugs with a handle.

Visual: a revolved closed profile with real walls (outer wall, rim, inner wall, inner floor), so the
mesh volume is the material and its centre of mass sits low, as in a real cup.
Collision (hollow, REFERENCE 3b): a 12-gon base prism (always the first part) plus a ring of 12 wall
boxes standing on the base, at least 4 mm thick and grown inward from the outer surface; a mug handle
is a chain of capsules.
Rest poses: upright; lying on a wall facet (the facet at +x; a mug's handle points up).
"""

from __future__ import annotations

import numpy as np

from cell.waste.booleans import to_manifold, union
from cell.waste.categories import CategoryProperties
from cell.waste.collision_shapes import (
    MIN_WALL_THICKNESS_M,
    capsule_between,
    circumscribed_polygon,
    prism_part,
    wall_ring_boxes,
)
from cell.waste.lofting import loft_rings, profile_v_coords, revolve_profile
from cell.waste.rotations import IDENTITY_QUAT_WXYZ, quat_turning_to_down
from cell.waste.shape_build import (
    ShapeBuild,
    fraction_in,
    from_loft,
    from_mesh_box_projected,
    maybe_soil,
    pick_colour,
    rgba_of,
    uniform,
)
from cell.waste.textures import add_noise, paint_label_band, solid
from cell.waste.waste_object import CollisionPart

N_SEGMENTS = 32
N_WALL_BOXES = 12
TEXTURE_HW = (128, 256)


def cup_profile(*, bottom_radius_m: float, top_radius_m: float, height_m: float, wall_m: float,
                base_m: float) -> np.ndarray:
    """Closed (r, z) profile: bottom pole, outer wall, rim, inner wall, inner floor pole."""
    rb, rt, h = bottom_radius_m, top_radius_m, height_m

    def r_out(z: float) -> float:
        return rb + (rt - rb) * z / h

    fillet = min(0.002, 0.5 * base_m + 0.001)
    return np.array([
        (0.0, 0.0), (rb - fillet, 0.0), (r_out(fillet), fillet), (rt, h),
        (rt - 0.5 * wall_m, h + 0.0), (rt - wall_m, h - 0.5 * wall_m),
        (r_out(base_m) - wall_m, base_m), (0.0, base_m),
    ])


def cup_collision(*, bottom_radius_m: float, top_radius_m: float, height_m: float, base_m: float,
                  wall_m: float) -> list[CollisionPart]:
    """Base prism (z 0..base_m) and 12 wall boxes on it, outer faces on the cup's outer surface."""
    rb, rt, h = bottom_radius_m, top_radius_m, height_m

    def poly(z: float) -> np.ndarray:
        return circumscribed_polygon(rb + (rt - rb) * z / h, N_WALL_BOXES)

    base = prism_part(poly(0.0), 0.0, poly(base_m), base_m)
    walls = wall_ring_boxes(poly(base_m), base_m, poly(h), h, max(wall_m, MIN_WALL_THICKNESS_M))
    return [base, *walls]


def lying_quat(bottom_radius_m: float, top_radius_m: float, height_m: float) -> np.ndarray:
    """Rest orientation on the wall facet facing +x (a tapered cup lies tilted by its taper)."""
    alpha = np.arctan2(top_radius_m - bottom_radius_m, height_m)
    return quat_turning_to_down(np.array([np.cos(alpha), 0.0, -np.sin(alpha)]))


def _cup_texture(rng: np.random.Generator, props: CategoryProperties, prof: np.ndarray, base_rgb) -> np.ndarray:
    img = solid(TEXTURE_HW, base_rgb)
    add_noise(img, rng, 5.0)
    if rng.random() < props.label_probability:
        v = profile_v_coords(prof)
        v0, v1 = v[2], v[3]  # outer wall
        lo = v0 + uniform(rng, (0.15, 0.35)) * (v1 - v0)
        paint_label_band(img, lo, lo + uniform(rng, (0.25, 0.45)) * (v1 - v0), rng)
    maybe_soil(img, rng, props)
    return img


def build_open_cup(rng: np.random.Generator, props: CategoryProperties, *, glass: bool) -> ShapeBuild:
    """A paper cup (glass=False) or a drinking glass (glass=True)."""
    sz = props.size_ranges_m
    rt = uniform(rng, sz["top_radius"])
    rb = rt * uniform(rng, sz["bottom_ratio"])
    h = uniform(rng, sz["height"])
    if glass:
        wall, base = uniform(rng, (0.002, 0.0035)), uniform(rng, sz["base_thickness"])
        variant = "tumbler"
        collision_base = base
    else:
        wall, base = uniform(rng, (0.0005, 0.0008)), 0.0012
        variant = "coffee_cup" if rt > 0.034 else "small_cup"
        collision_base = MIN_WALL_THICKNESS_M
    prof = cup_profile(bottom_radius_m=rb, top_radius_m=rt, height_m=h, wall_m=wall, base_m=base)
    loft = revolve_profile(prof, n_segments=N_SEGMENTS)
    base_rgb = pick_colour(rng, props)
    img = _cup_texture(rng, props, prof, base_rgb)
    parts = cup_collision(bottom_radius_m=rb, top_radius_m=rt, height_m=h, base_m=collision_base, wall_m=wall)
    return from_loft(
        loft,
        img,
        name_hint=variant,
        rgba=rgba_of(base_rgb, props.opacity),
        collision_parts=tuple(parts),
        rest_quats_wxyz=(np.array(IDENTITY_QUAT_WXYZ), lying_quat(rb, rt, h)),
        rest_pose_names=("upright", "lying"),
        size_fraction=0.5 * (fraction_in(rt, sz["top_radius"]) + fraction_in(h, sz["height"])),
    )


def handle_path(*, cup_radius_m: float, z_low_m: float, z_high_m: float, span_m: float, n: int) -> np.ndarray:
    """(n, 3) points of a D-shaped handle in the y = 0 plane on the -x side, from low to high."""
    theta = np.linspace(0.0, np.pi, n)
    zc, b = 0.5 * (z_low_m + z_high_m), 0.5 * (z_high_m - z_low_m)
    x = -(cup_radius_m + span_m * np.sin(theta))
    return np.stack([x, np.zeros(n), zc - b * np.cos(theta)], axis=1)


def _tube(path: np.ndarray, radius_m: float, n_around: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """Watertight tube (vertices, faces) of `radius_m` along a planar path in the y = 0 plane."""
    tangents = np.gradient(path, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    y = np.array([0.0, 1.0, 0.0])
    a = 2 * np.pi * np.arange(n_around) / n_around
    rings = []
    for p, t in zip(path, tangents):
        nrm = np.cross(y, t)
        rings.append(p + radius_m * (np.outer(np.cos(a), nrm) + np.outer(np.sin(a), y)))
    v = np.linspace(0.0, 1.0, len(rings) + 2)
    loft = loft_rings(rings, v_coords=v, start_pole=path[0], end_pole=path[-1])
    return loft.vertices, loft.faces


def build_mug(rng: np.random.Generator, props: CategoryProperties) -> ShapeBuild:
    """A ceramic mug: nearly straight thick walls and a D handle (visual union by manifold3d)."""
    sz = props.size_ranges_m
    r = uniform(rng, sz["radius"])
    rb = r * uniform(rng, (0.88, 1.0))
    h = uniform(rng, sz["height"])
    span = uniform(rng, sz["handle_span"])
    wall, base = uniform(rng, (0.004, 0.0055)), uniform(rng, (0.005, 0.008))
    tube_r = uniform(rng, (0.0045, 0.0065))
    z_lo, z_hi = h * uniform(rng, (0.18, 0.3)), h * uniform(rng, (0.72, 0.85))

    def r_out(z: float) -> float:
        return rb + (r - rb) * z / h

    prof = cup_profile(bottom_radius_m=rb, top_radius_m=r, height_m=h, wall_m=wall, base_m=base)
    body = revolve_profile(prof, n_segments=N_SEGMENTS)
    # the handle starts 2 mm inside the wall so the union is one solid
    path = handle_path(cup_radius_m=0.0, z_low_m=z_lo, z_high_m=z_hi, span_m=span, n=16)
    path[:, 0] -= np.array([r_out(z) for z in path[:, 2]]) - 0.002
    tv, tf = _tube(path, tube_r)
    mesh = union([to_manifold(body.vertices, body.faces), to_manifold(tv, tf)])

    base_rgb = pick_colour(rng, props)
    img = solid((128, 192), base_rgb)
    add_noise(img, rng, 4.0)
    if rng.random() < props.label_probability:  # a coloured band on the side cells of the atlas
        band = (int(rng.integers(0, 256)), int(rng.integers(0, 256)), int(rng.integers(0, 256)))
        r0 = int(rng.integers(10, 40))
        img[r0 : r0 + 8, :128] = band
        img[64 + r0 : 64 + r0 + 8, :128] = band
    maybe_soil(img, rng, props)

    parts = cup_collision(bottom_radius_m=rb, top_radius_m=r, height_m=h, base_m=base, wall_m=wall)
    knots = handle_path(cup_radius_m=0.0, z_low_m=z_lo, z_high_m=z_hi, span_m=span, n=5)
    knots[:, 0] -= np.array([r_out(z) for z in knots[:, 2]])
    parts += [capsule_between(knots[i], knots[i + 1], tube_r) for i in range(len(knots) - 1)]
    return from_mesh_box_projected(
        mesh,
        img,
        name_hint="mug",
        rgba=rgba_of(base_rgb, props.opacity),
        collision_parts=tuple(parts),
        rest_quats_wxyz=(np.array(IDENTITY_QUAT_WXYZ), lying_quat(rb, r, h)),
        rest_pose_names=("upright", "lying"),
        size_fraction=0.5 * (fraction_in(r, sz["radius"]) + fraction_in(h, sz["height"])),
    )
