"""Image grasps become top-down world grasps: yaw, top depth, width and the object's extent in depth."""

import math

import numpy as np
import pytest

from perception.camera_geometry import CameraExtrinsics, CameraIntrinsics
from perception.grasp_rectangle import GraspRectangle
from perception.world_grasp import (
    grasp_in_world, height_profile_m, mask_profile, object_extent_m, object_mask, yaw_from_image_angle,
)

K = CameraIntrinsics.from_fovy(fovy_deg=45.0, width_px=320, height_px=240)
CAMERA_Z_M = 1.0
# Straight down, image +u along world +x, image +v along world -y (the cell's overhead camera).
T_DOWN = np.eye(4)
T_DOWN[:3, :3] = np.diag([1.0, -1.0, -1.0])
T_DOWN[:3, 3] = [0.0, 0.0, CAMERA_Z_M]
EXT = CameraExtrinsics(T_DOWN)


def box_scene(*, half_x_m=0.03, half_y_m=0.05, height_m=0.08):
    """Depth of a box standing on the z = 0 floor, centred under the camera."""
    depth = np.full((K.height_px, K.width_px), CAMERA_Z_M, np.float32)
    v, u = np.mgrid[0:K.height_px, 0:K.width_px]
    x = (u - K.cx_px) / K.fx_px * (CAMERA_Z_M - height_m)
    y = -(v - K.cy_px) / K.fy_px * (CAMERA_Z_M - height_m)
    depth[(np.abs(x) <= half_x_m) & (np.abs(y) <= half_y_m)] = CAMERA_Z_M - height_m
    return depth


def test_fingers_close_along_the_image_opening_axis_in_the_world():
    # theta 0: opening along +u = world +x; the fingers close along (sin yaw, -cos yaw) = +-x: yaw = +-pi/2.
    assert abs(abs(yaw_from_image_angle(0.0, EXT)) - math.pi / 2) < 1e-9
    # theta pi/2: opening along -v = world +y: yaw 0.
    assert abs(yaw_from_image_angle(math.pi / 2 - 1e-12, EXT)) < 1e-6
    yaw = yaw_from_image_angle(0.3, EXT)
    closing = np.array([math.sin(yaw), -math.cos(yaw)])
    assert abs(abs(closing @ np.array([math.cos(0.3), math.sin(0.3)])) - 1.0) < 1e-9


def test_a_rectangle_across_a_box_reads_its_top_and_width():
    depth = box_scene()
    scale = (CAMERA_Z_M - 0.08) / K.fx_px
    opening_px = (0.06 + 0.010) / scale  # the labelled opening: width + 10 mm
    rect = GraspRectangle((K.cx_px, K.cy_px), 0.0, opening_px, 20.0)
    g = grasp_in_world(rect, depth, K, EXT, max_width_m=0.08)
    assert g is not None
    assert abs(g.top_point_m[2] - 0.08) < 1e-6
    assert np.allclose(g.top_point_m[:2], 0.0, atol=2e-3)
    assert abs(g.width_m - 0.06) < 2e-3
    assert grasp_in_world(rect.with_(width_px=1000.0), depth, K, EXT, max_width_m=0.08).width_m == 0.08


def test_missing_depth_gives_no_grasp():
    rect = GraspRectangle((K.cx_px, K.cy_px), 0.0, 40.0, 20.0)
    assert grasp_in_world(rect, np.zeros((K.height_px, K.width_px), np.float32), K, EXT, max_width_m=0.08) is None


def test_the_extent_of_a_box_along_either_axis_is_its_size():
    depth = box_scene(half_x_m=0.03, half_y_m=0.05)
    background = np.full_like(depth, CAMERA_Z_M)
    objects = object_mask(depth, background)
    scale = (CAMERA_Z_M - 0.08) / K.fx_px
    offsets = np.arange(-0.09, 0.09 + 1e-9, 0.002)
    centre = np.array([K.cx_px + 0.01 / scale, K.cy_px])  # 1 cm off the middle along x
    lo, hi = object_extent_m(mask_profile(centre, np.array([1.0, 0.0]), offsets, objects, pixel_scale_m=scale), offsets)
    assert abs((hi - lo) - 0.06) <= 0.004 and abs(0.5 * (lo + hi) + 0.01) <= 0.002
    lo, hi = object_extent_m(mask_profile(centre, np.array([0.0, 1.0]), offsets, objects, pixel_scale_m=scale), offsets)
    assert abs((hi - lo) - 0.10) <= 0.004
    z = height_profile_m(centre, np.array([1.0, 0.0]), np.array([0.0, 0.08]), depth, K, EXT, pixel_scale_m=scale)
    assert abs(z[0] - 0.08) < 1e-6 and abs(z[1]) < 1e-6


def test_nothing_under_the_centre_has_no_extent():
    offsets = np.arange(-0.05, 0.05 + 1e-9, 0.002)
    assert object_extent_m(np.zeros(offsets.size, bool), offsets) is None
    is_obj = np.abs(offsets - 0.03) < 0.005
    assert object_extent_m(is_obj, offsets) is None


def test_small_gaps_do_not_split_an_object_but_a_wide_one_does():
    offsets = np.arange(-0.05, 0.05 + 1e-9, 0.002)
    is_obj = np.abs(offsets) < 0.03
    is_obj[np.abs(offsets - 0.01) < 0.002] = False  # a 4 mm hole (a missing-depth blob)
    lo, hi = object_extent_m(is_obj, offsets)
    assert hi - lo == pytest.approx(0.06, abs=0.004)
    is_obj[np.abs(offsets - 0.015) < 0.008] = False  # a 16 mm gap: a neighbour, not the same object
    lo, hi = object_extent_m(is_obj, offsets)
    assert hi < 0.01
