"""TCP Jacobian helpers: a requested TCP velocity is produced without rotating the tool."""

from __future__ import annotations

import numpy as np

import robots
from control import arm_kinematics, joint_velocity_for_tcp_velocity, top_down_rotation
from tests.control.conftest import CELL_T_WORLD_BASE


def test_the_joint_velocity_moves_the_tcp_at_the_requested_world_velocity_without_turning_it(full_robot):
    import mujoco

    rng = np.random.default_rng(11)
    for _ in range(20):
        q = robots.HOME_Q_RAD + rng.uniform(-0.5, 0.5, 6)
        v_world = rng.uniform(-0.3, 0.3, 3)
        qd = joint_velocity_for_tcp_velocity(q, v_world, T_world_base=CELL_T_WORLD_BASE)
        _, _, v_tcp = full_robot.tcp_world(q, qd)
        np.testing.assert_allclose(v_tcp, v_world, atol=1e-6)
        jacr = np.zeros((3, full_robot.model.nv))
        mujoco.mj_jacSite(full_robot.model, full_robot.data, None, jacr, full_robot.tcp)
        np.testing.assert_allclose(jacr[:, :6] @ qd, 0.0, atol=1e-6)


def test_tcp_pose_at_home_points_down_at_yaw_minus_90_deg():
    T_base_tcp = arm_kinematics().tcp_pose(robots.HOME_Q_RAD)
    # robots.ur5e: flange at (0.4919, 0.1333, 0.4879) with R = Rz(-pi/2) diag(1,-1,-1); TCP 0.15 m below.
    np.testing.assert_allclose(T_base_tcp[:3, 3], [0.4919, 0.1333, 0.4879 - 0.15], atol=1e-4)
    np.testing.assert_allclose(T_base_tcp[:3, :3], top_down_rotation(-np.pi / 2), atol=1e-9)
