"""The oracle planner grasps across an object's narrow side, with the gripper's closing axis there."""

import numpy as np
import pytest

from cell.planners.oracle import ground_truth_grasp, wrap_half_turn
from cell.waste import make_waste_object
from cell.waste.rotations import quat_multiply, yaw_quat


def _closing_direction(yaw_rad: float) -> np.ndarray:
    """The TCP's y axis for the top-down rotation Rz(yaw) @ diag(1, -1, -1)."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    Rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return (Rz @ np.diag([1.0, -1.0, -1.0]))[:, 1]


@pytest.mark.parametrize("yaw_deg", [0, 30, 75, 120])
def test_a_box_is_grasped_across_its_short_side_with_its_width(yaw_deg):
    rng = np.random.default_rng(0)
    obj = make_waste_object("paper_box", rng)
    quat = quat_multiply(yaw_quat(np.deg2rad(yaw_deg)), np.asarray(obj.rest_quats_wxyz[0]))
    lo, hi = obj.aabb_m(obj.rest_quats_wxyz[0])
    short = min(hi[0] - lo[0], hi[1] - lo[1])
    pos = np.array([0.1, 0.05, 0.75 - lo[2]])
    g = ground_truth_grasp(obj, pos, quat, belt_top_z_m=0.75, time_s=1.0, object_id=3, category="paper_box")
    assert g is not None and g.width_m == pytest.approx(short, abs=0.002)
    # The box's short axis in the world, and the gripper's closing axis, are parallel.
    short_axis_local = np.array([1.0, 0, 0]) if hi[0] - lo[0] < hi[1] - lo[1] else np.array([0, 1.0, 0])
    c, s = np.cos(np.deg2rad(yaw_deg)), np.sin(np.deg2rad(yaw_deg))
    short_axis_world = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ short_axis_local
    assert abs(abs(_closing_direction(g.yaw_rad) @ short_axis_world) - 1) < 1e-3
    assert 0.75 + 0.011 <= g.position_m[2] <= pos[2] + hi[2]
    assert np.allclose(g.position_m[:2], pos[:2], atol=0.003)
    assert -np.pi / 2 <= g.yaw_rad < np.pi / 2


def test_grasp_yaw_wraps_to_half_a_turn():
    assert wrap_half_turn(np.pi / 2) == pytest.approx(-np.pi / 2)
    assert wrap_half_turn(np.pi) == pytest.approx(0.0, abs=1e-12)
    assert wrap_half_turn(-0.3) == pytest.approx(-0.3)


def test_a_lying_can_is_grasped_across_its_diameter_near_its_axis_height():
    obj = make_waste_object("metal_can", np.random.default_rng(2))
    names = list(obj.rest_pose_names)
    quat = np.asarray(obj.rest_quats_wxyz[names.index("lying")])
    lo, hi = obj.aabb_m(quat)
    pos = np.array([0.0, 0.0, 0.75 - lo[2]])
    g = ground_truth_grasp(obj, pos, quat, belt_top_z_m=0.75, time_s=0.0, object_id=0, category="metal_can")
    diameter = hi[2] - lo[2]
    assert g.width_m == pytest.approx(diameter, abs=0.004)
    assert abs(g.position_m[2] - pos[2]) < 0.01


def test_a_grasp_whose_finger_would_land_on_a_neighbour_is_refused():
    from cell.planners.oracle import fingers_blocked

    box = make_waste_object("paper_box", np.random.default_rng(0))
    quat = np.asarray(box.rest_quats_wxyz[0])
    lo, hi = box.aabb_m(quat)
    pos = np.array([0.0, 0.0, 0.75 - lo[2]])
    g = ground_truth_grasp(box, pos, quat, belt_top_z_m=0.75, time_s=0.0, object_id=0, category="paper_box")
    c = np.array([np.sin(g.yaw_rad), -np.cos(g.yaw_rad), 0.0])
    can = make_waste_object("metal_can", np.random.default_rng(1))
    can_quat = np.asarray(can.rest_quats_wxyz[0])
    clo, chi = can.aabb_m(can_quat)
    half_open = 0.5 * min(g.width_m + 0.02, 0.085)
    on_finger = g.position_m + c * (half_open + 0.01 + chi[0])  # the can's near side under the finger
    far = g.position_m + c * 0.3
    assert fingers_blocked(g, [(can, on_finger, can_quat)])
    assert not fingers_blocked(g, [(can, far, can_quat)])
