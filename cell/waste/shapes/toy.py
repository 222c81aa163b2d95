"""Discarded toys: stacked building bricks, a blocky figure, or a small car with faceted wheels.

Visual: union (manifold3d) of the pieces. Collision: the same pieces as primitives (boxes, a sphere
head, octagonal wheel prisms that cannot roll away). Rest poses: found from the hull.
"""

from __future__ import annotations

import numpy as np

from cell.waste.booleans import box_solid, prism_solid, sphere_solid, union
from cell.waste.categories import CategoryProperties
from cell.waste.collision_shapes import box_part, circumscribed_polygon, hull_part, sphere_part
from cell.waste.rotations import quat_to_matrix, yaw_quat
from cell.waste.shape_build import ShapeBuild, fraction_in, from_mesh_box_projected, maybe_soil, pick_colour, rgba_of, uniform
from cell.waste.textures import add_noise, solid
from cell.waste.uv_mapping import atlas_cell_pixels
from cell.waste.waste_object import CollisionPart

ATLAS_HW = (128, 192)


def _box(centre: np.ndarray, size: np.ndarray, yaw_rad: float = 0.0) -> tuple[object, CollisionPart]:
    rot = quat_to_matrix(yaw_quat(yaw_rad))
    return box_solid(centre, size, rot), box_part(centre, 0.5 * np.asarray(size), rot)


def _bricks(rng: np.random.Generator, size: float) -> tuple[list, list[CollisionPart]]:
    solids, parts = [], []
    z = 0.0
    prev = np.zeros(2)
    for k in range(int(rng.integers(2, 5))):
        dims = np.array([size * rng.uniform(0.5, 1.0), size * rng.uniform(0.3, 0.55), size * rng.uniform(0.18, 0.3)])
        yaw = 0.0 if rng.random() < 0.6 else np.pi / 2
        xy = prev + (rng.uniform(-0.2, 0.2, size=2) * size if k else 0.0)
        s, p = _box(np.array([xy[0], xy[1], z + 0.5 * dims[2]]), dims, yaw)
        solids.append(s)
        parts.append(p)
        z += dims[2] - 0.0005  # bricks clutch: a 0.5 mm overlap keeps the union one solid
        prev = xy
    return solids, parts


def _figure(size: float) -> tuple[list, list[CollisionPart]]:
    h = size
    pieces = [
        _box(np.array([0.0, 0.08 * h, 0.21 * h]), np.array([0.16 * h, 0.14 * h, 0.42 * h])),
        _box(np.array([0.0, -0.08 * h, 0.21 * h]), np.array([0.16 * h, 0.14 * h, 0.42 * h])),
        _box(np.array([0.0, 0.0, 0.58 * h]), np.array([0.18 * h, 0.34 * h, 0.33 * h])),
        _box(np.array([0.0, 0.215 * h, 0.59 * h]), np.array([0.11 * h, 0.09 * h, 0.3 * h])),
        _box(np.array([0.0, -0.215 * h, 0.59 * h]), np.array([0.11 * h, 0.09 * h, 0.3 * h])),
    ]
    solids = [s for s, _ in pieces]
    parts = [p for _, p in pieces]
    head_c, head_r = np.array([0.0, 0.0, 0.84 * h]), 0.12 * h
    solids.append(sphere_solid(head_c, head_r))
    parts.append(sphere_part(head_c, head_r))
    return solids, parts


def _car(rng: np.random.Generator, size: float) -> tuple[list, list[CollisionPart]]:
    length = size
    width = length * rng.uniform(0.45, 0.55)
    wheel_r, wheel_w = 0.13 * length, 0.1 * length
    body_z0 = 0.6 * wheel_r
    body_h = 0.22 * length
    pieces = [
        _box(np.array([0.0, 0.0, body_z0 + 0.5 * body_h]), np.array([length, width - 0.02 * length, body_h])),
        _box(np.array([-0.05 * length, 0.0, body_z0 + body_h + 0.08 * length - 0.0005]),
             np.array([0.5 * length, 0.8 * width, 0.16 * length])),
    ]
    solids = [s for s, _ in pieces]
    parts = [p for _, p in pieces]
    octagon = circumscribed_polygon(wheel_r, 8, phase_rad=-np.pi / 2)  # a flat faces -z
    for sx in (-0.32, 0.32):
        for sy in (-1, 1):
            yc = sy * (0.5 * width - 0.5 * wheel_w)
            pts = np.vstack([np.column_stack([octagon[:, 0] + sx * length, np.full(8, y), octagon[:, 1] + wheel_r])
                             for y in (yc - 0.5 * wheel_w, yc + 0.5 * wheel_w)])
            solids.append(prism_solid(pts))
            parts.append(hull_part(pts))
    return solids, parts


def build_toy(rng: np.random.Generator, props: CategoryProperties) -> ShapeBuild:
    """A random toy: bricks, a figure or a car, in a bright colour."""
    sz = props.size_ranges_m
    size = uniform(rng, sz["size"])
    kind = ("bricks", "figure", "car")[int(rng.integers(3))]
    if kind == "bricks":
        solids, parts = _bricks(rng, size)
    elif kind == "figure":
        solids, parts = _figure(size)
    else:
        solids, parts = _car(rng, size)
    mesh = union(solids)

    base = pick_colour(rng, props)
    accent = pick_colour(rng, props)
    img = solid(ATLAS_HW, base)
    rows, cols = atlas_cell_pixels(ATLAS_HW, 2, True)
    img[rows, cols] = accent
    add_noise(img, rng, 5.0)
    maybe_soil(img, rng, props)
    return from_mesh_box_projected(
        mesh,
        img,
        name_hint=f"toy_{kind}",
        rgba=rgba_of(base, props.opacity),
        collision_parts=tuple(parts),
        rest_quats_wxyz=(),
        rest_pose_names=(),
        size_fraction=fraction_in(size, sz["size"]),
        shell_inner_scale=0.75,
    )
