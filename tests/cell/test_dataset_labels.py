"""Geometric grasp labels: what the camera should see for objects of known shape."""

from __future__ import annotations

import dataclasses
import math
from collections import Counter

import numpy as np
import pytest

from cell.dataset.labels import (MAX_LABEL_WIDTH_M, WIDTH_MARGIN_M, ObjectLabels, antipodal_grasps,
                                 scene_labels)
from cell.waste import CollisionPart, category_id, make_waste_object
from cell.waste.rotations import quat_to_matrix
from perception.camera_geometry import CameraExtrinsics, CameraIntrinsics
from perception.grasp_rectangle import wrap_angle_rad

BELT_Z = 0.75
CAM_Z = BELT_Z + 0.80


def _yaw_quat(yaw):
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def _camera():
    intr = CameraIntrinsics.from_fovy(fovy_deg=45.0, width_px=640, height_px=480)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # looking down: world +x is image +u, world +y is image -v
    T[:3, 3] = [0.0, 0.0, CAM_Z]
    return intr, CameraExtrinsics(T)


def _object(category, part):
    base = make_waste_object(category, np.random.default_rng(0))
    return dataclasses.replace(base, collision_parts=(part,))


def _labels(obj, yaw, half_height):
    intr, extr = _camera()
    quat = _yaw_quat(yaw)
    pos = np.array([0.02, -0.01, BELT_Z + half_height])
    mask = np.full((480, 640), 7, np.int32)  # the object covers the view (visibility is not under test here)
    objs = [{"id": 7, "category": obj.category, "obj": obj, "pos_m": pos, "quat_wxyz": quat}]
    (lab,) = scene_labels(objs, mask, intr, extr, belt_top_z_m=BELT_Z)
    return lab, intr, pos, quat


def test_a_box_is_grasped_across_its_short_side_with_its_projected_width():
    half = (0.06, 0.025, 0.02)  # 120 x 50 x 40 mm: only the 50 mm side fits the gripper
    yaw = math.radians(30.0)
    obj = _object("paper_box", CollisionPart("box", half, np.zeros(3), np.array([1.0, 0, 0, 0])))
    lab, intr, pos, quat = _labels(obj, yaw, half[2])
    assert lab.rectangles, "a 50 mm wide box must get labels"
    depth_top = CAM_Z - (BELT_Z + 2 * half[2])
    expected_w = (2 * half[1] + WIDTH_MARGIN_M) * intr.fx_px / depth_top
    # The short side is along the box's local y: world angle yaw + 90 deg; seen from above theta equals it.
    expected_theta = wrap_angle_rad(yaw + math.pi / 2)
    for r, g in zip(lab.rectangles, lab.world_grasps):
        assert r.width_px == pytest.approx(expected_w, rel=0.02)
        assert abs(wrap_angle_rad(r.theta_rad - expected_theta)) < math.radians(1.0)
        assert g.width_m == pytest.approx(2 * half[1], abs=1e-4)
        closing = np.array([math.sin(g.yaw_rad), -math.cos(g.yaw_rad)])
        assert abs(closing @ quat_to_matrix(quat)[:2, 1]) == pytest.approx(1.0, abs=1e-3)  # along local y
        assert r.category == category_id("paper_box")
        assert g.position_m[2] >= BELT_Z + 0.014 - 1e-9  # the pads clear the belt
    # Several centres along the box's long side, all near its middle.
    assert len({round(r.u_px, 1) for r in lab.rectangles}) >= 2


def test_a_box_turned_off_its_face_normal_gets_no_corner_grasps():
    half = (0.06, 0.025, 0.02)
    obj = _object("paper_box", CollisionPart("box", half, np.zeros(3), np.array([1.0, 0, 0, 0])))
    grasps = antipodal_grasps(obj, np.array([0, 0, BELT_Z + half[2]]), _yaw_quat(0.3), belt_top_z_m=BELT_Z)
    angles = {round(math.degrees(wrap_angle_rad(g.info["closing_angle_rad"] - 0.3 - math.pi / 2)), 1) for g in grasps}
    assert angles == {0.0}  # only square to the faces: a 10 deg tilt would touch the pads at two corners


def test_an_upright_can_is_grasped_across_its_diameter_at_every_angle():
    radius, half_len = 0.03, 0.06
    obj = _object("metal_can", CollisionPart("cylinder", (radius, half_len), np.zeros(3), np.array([1.0, 0, 0, 0])))
    lab, intr, pos, _ = _labels(obj, 0.4, half_len)
    thetas = sorted({round(math.degrees(r.theta_rad)) for r in lab.rectangles})
    assert len(thetas) >= 18  # every 10 deg of the half turn
    depth_top = CAM_Z - (BELT_Z + 2 * half_len)
    for r in lab.rectangles:
        assert r.width_px == pytest.approx((2 * radius + WIDTH_MARGIN_M) * intr.fx_px / depth_top, rel=0.02)
    # Centred on the axis along the closing direction, so each centre is near the can's centre.
    u0 = intr.fx_px * pos[0] / depth_top + intr.cx_px
    v0 = -intr.fy_px * pos[1] / depth_top + intr.cy_px
    assert max(math.hypot(r.u_px - u0, r.v_px - v0) for r in lab.rectangles) < 0.031 * intr.fx_px / depth_top


def test_an_object_wider_than_the_gripper_gets_no_labels():
    obj = _object("paper_box", CollisionPart("box", (0.06, 0.045, 0.02), np.zeros(3), np.array([1.0, 0, 0, 0])))
    assert 0.09 + WIDTH_MARGIN_M > MAX_LABEL_WIDTH_M
    rejected = Counter()
    assert antipodal_grasps(obj, np.array([0, 0, BELT_Z + 0.02]), _yaw_quat(0.0), belt_top_z_m=BELT_Z,
                            rejected=rejected) == []
    assert set(rejected) == {"opening"} and rejected["opening"] >= 18  # every closing direction, for the opening
    labels = ObjectLabels(1, "paper_box", 3, None, 100, rejected=rejected)
    assert labels.main_rejection() == "opening"


def test_a_neighbour_under_a_finger_removes_the_grasps_it_blocks():
    radius, half_len = 0.03, 0.06
    can = _object("metal_can", CollisionPart("cylinder", (radius, half_len), np.zeros(3), np.array([1.0, 0, 0, 0])))
    pos = np.array([0.0, 0.0, BELT_Z + half_len])
    alone = antipodal_grasps(can, pos, _yaw_quat(0), belt_top_z_m=BELT_Z)
    neighbour = (can, np.array([0.075, 0.0, BELT_Z + half_len]), _yaw_quat(0))  # touching along +x
    rejected = Counter()
    crowded = antipodal_grasps(can, pos, _yaw_quat(0), belt_top_z_m=BELT_Z, neighbours=[neighbour], rejected=rejected)
    assert 0 < len(crowded) < len(alone)
    assert rejected == {"finger_clearance": len(alone) - len(crowded)}
    for g in crowded:  # closing along x would put a finger on the neighbour
        assert abs(math.cos(g.info["closing_angle_rad"])) < 0.95
