"""Cardboard boxes: a box with rounded vertical edges and bevelled top and bottom edges.

Visual: rounded-rectangle rings lofted between two flat caps, textured by box projection: every face
gets its own print (retail boxes) or brown board with a tape strip and a shipping label.
Collision: one box primitive (exact apart from the 1-3 mm edge rounding).
Rest poses: flat on the largest face; on its side; on its end when that is not too tippy.
"""

from __future__ import annotations

import numpy as np
import trimesh

from cell.waste.categories import CategoryProperties
from cell.waste.collision_shapes import box_part
from cell.waste.lofting import loft_rings, rounded_rect_ring
from cell.waste.rotations import IDENTITY_QUAT_WXYZ, quat_turning_to_down
from cell.waste.shape_build import ShapeBuild, fraction_in, from_mesh_box_projected, maybe_soil, pick_colour, rgba_of, uniform
from cell.waste.textures import add_noise, paint_print, solid
from cell.waste.uv_mapping import atlas_cell_pixels

ATLAS_HW = (192, 288)
BROWN_BOARD_RGB = (190, 150, 100)
MIN_TIPPING_RAD = np.deg2rad(15.0)


def rounded_box_mesh(size_m: np.ndarray, corner_radius_m: float, bevel_m: float) -> trimesh.Trimesh:
    """Closed box of full size (x, y, z) standing on z = 0, rounded vertical edges, bevelled rims."""
    lx, ly, lz = (float(s) for s in size_m)
    hx, hy = 0.5 * lx, 0.5 * ly
    b = min(bevel_m, 0.3 * lz, 0.3 * hx, 0.3 * hy)

    def ring(inset: float, z: float) -> np.ndarray:
        return rounded_rect_ring(hx - inset, hy - inset, max(corner_radius_m - inset, 5e-4), z, n_per_corner=4)

    rings = [ring(b, 0.0), ring(0.0, b), ring(0.0, lz - b), ring(b, lz)]
    loft = loft_rings(rings, v_coords=np.linspace(0, 1, 6), start_pole=np.zeros(3),
                      end_pole=np.array([0.0, 0.0, lz]))
    return loft.to_trimesh()


def box_rest_poses(size_m: np.ndarray) -> tuple[tuple[np.ndarray, ...], tuple[str, ...]]:
    """Rest poses of a box with full size (x, y, z), x >= y >= z: flat, on side, on end."""
    lx, ly, lz = size_m
    quats, names = [np.array(IDENTITY_QUAT_WXYZ)], ["flat"]
    if np.arctan2(lz, ly) >= MIN_TIPPING_RAD:  # resting on the y face: tips over the z edge
        quats.append(quat_turning_to_down(np.array([0.0, 1.0, 0.0])))
        names.append("on_side")
    if np.arctan2(min(ly, lz), lx) >= MIN_TIPPING_RAD:
        quats.append(quat_turning_to_down(np.array([1.0, 0.0, 0.0])))
        names.append("on_end")
    return tuple(quats), tuple(names)


def build_paper_box(rng: np.random.Generator, props: CategoryProperties) -> ShapeBuild:
    """A shipping box (brown board, tape, label) or a printed retail box."""
    sz = props.size_ranges_m
    length = uniform(rng, sz["length"])
    width = min(uniform(rng, sz["width"]), length)
    height = min(uniform(rng, sz["height"]), width)
    size = np.array([length, width, height])
    mesh = rounded_box_mesh(size, corner_radius_m=uniform(rng, (0.001, 0.003)), bevel_m=0.001)

    shipping = rng.random() < 0.35
    board = BROWN_BOARD_RGB if shipping else pick_colour(rng, props)
    img = solid(ATLAS_HW, board)
    add_noise(img, rng, 5.0)
    if shipping:
        tape_rgb = (205, 175, 120) if rng.random() < 0.5 else (230, 230, 225)
        rows, cols = atlas_cell_pixels(ATLAS_HW, 2, True)  # top face: tape along x
        mid = (rows.start + rows.stop) // 2
        img[mid - 8 : mid + 8, cols] = tape_rgb
        lr, lc = atlas_cell_pixels(ATLAS_HW, 1, False)  # a white shipping label on a side
        paint_print(img, slice(lr.start + 15, lr.start + 60), slice(lc.start + 20, lc.start + 70), rng, (245, 245, 240))
    else:
        for axis in range(3):
            for positive in (True, False):
                rows, cols = atlas_cell_pixels(ATLAS_HW, axis, positive)
                paint_print(img, rows, cols, rng, board)
    maybe_soil(img, rng, props)

    quats, names = box_rest_poses(size)
    return from_mesh_box_projected(
        mesh,
        img,
        name_hint="shipping_box" if shipping else "retail_box",
        rgba=rgba_of(board, props.opacity),
        collision_parts=(box_part(np.array([0.0, 0.0, 0.5 * height]), 0.5 * size),),
        rest_quats_wxyz=quats,
        rest_pose_names=names,
        size_fraction=float(np.mean([fraction_in(length, sz["length"]), fraction_in(width, sz["width"]),
                                     fraction_in(height, sz["height"])])),
        shell_inner_scale=0.9,
    )
