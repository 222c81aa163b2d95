"""Intercepting a grasp target that rides the belt: the TCP meets it with the belt's velocity."""

from __future__ import annotations

import numpy as np
import pytest

import robots
from control import (
    InterceptNotConvergedError,
    JointLimits,
    intercept_segment,
    joint_velocity_for_tcp_velocity,
)
from tests.control.conftest import CELL_T_WORLD_BASE

BELT_VELOCITY_MPS = np.array([0.1, 0.0, 0.0])  # 0.1 m/s along world +x


@pytest.mark.parametrize("start_xyz, yaw", [((-0.25, 0.05, 0.80), 0.4), ((-0.1, -0.15, 0.77), -2.0),
                                             ((0.0, 0.18, 0.90), 3.0)])
def test_the_tcp_meets_a_target_moving_at_0_1_mps_within_3mm_and_2cm_per_s(ik, full_robot, start_xyz, yaw):
    p0 = np.array(start_xyz)
    warm = [robots.HOME_Q_RAD.copy()]
    calls: list[float] = []

    def target_fn(T: float):
        calls.append(T)
        result = ik.solve(position_m=p0 + BELT_VELOCITY_MPS * T, yaw_rad=yaw, q_start_rad=warm[0],
                          T_world_base=CELL_T_WORLD_BASE)
        assert result.converged, result
        warm[0] = result.q_rad
        qd = joint_velocity_for_tcp_velocity(result.q_rad, BELT_VELOCITY_MPS, T_world_base=CELL_T_WORLD_BASE)
        return result.q_rad, qd

    segment, T = intercept_segment(q_start=robots.HOME_Q_RAD, qd_start=np.zeros(6), target_fn=target_fn)
    assert T == pytest.approx(segment.duration_s)
    assert len(calls) <= 6  # the fixed point settles in a few iterations
    q, qd, _ = segment.at(T)
    p_tcp, R_tcp, v_tcp = full_robot.tcp_world(q, qd)
    assert np.linalg.norm(p_tcp - (p0 + BELT_VELOCITY_MPS * T)) < 3e-3
    assert np.linalg.norm(v_tcp - BELT_VELOCITY_MPS) < 0.02
    assert R_tcp[2, 2] < -0.9998  # still pointing straight down (within 1 deg)


def test_a_target_that_outruns_the_arm_raises_instead_of_looping():
    q0 = robots.HOME_Q_RAD

    def runaway(T: float):  # a joint target moving at 10 rad/s: far faster than the arm's pi rad/s
        return q0 + np.array([0.5 + 10.0 * T, 0, 0, 0, 0, 0]), np.zeros(6)

    with pytest.raises(InterceptNotConvergedError, match="too fast"):
        intercept_segment(q_start=q0, qd_start=np.zeros(6), target_fn=runaway, max_iters=8,
                          limits=JointLimits.uniform(joint_range_rad=None))
