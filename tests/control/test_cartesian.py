"""Straight vertical TCP lines in the frame that rides the belt: on the axis, continuous, exact at the ends."""

from __future__ import annotations

import numpy as np
import pytest

import robots
from control import (
    AxialLimits,
    IKFailedError,
    belt_frame_hold,
    belt_frame_line,
    belt_tracking_state,
    plan_segment,
    solve_top_down_exact,
)
from tests.control.conftest import CELL_T_WORLD_BASE

BELT_VELOCITY_MPS = np.array([0.1, 0.0, 0.0])


@pytest.mark.parametrize("p_start, yaw, dz", [((-0.2, 0.0, 0.88), 0.0, -0.10), ((0.15, 0.12, 0.78), 1.1, +0.10),
                                               ((0.0, -0.15, 0.90), -2.5, -0.12)])
def test_a_belt_frame_line_stays_on_the_vertical_axis_that_rides_the_belt_within_0_1mm(
        ik, full_robot, p_start, yaw, dz):
    p0 = np.array(p_start)
    q0, yaw_used = solve_top_down_exact(ik, position_m=p0, yaw_rad=yaw, q_start_rad=robots.HOME_Q_RAD,
                                        T_world_base=CELL_T_WORLD_BASE)
    line = belt_frame_line(ik=ik, q_start=q0, p_start_world=p0, yaw_rad=yaw_used, dz_m=dz,
                           belt_velocity_mps=BELT_VELOCITY_MPS, T_world_base=CELL_T_WORLD_BASE,
                           limits=AxialLimits(0.5, 3.0, 30.0))
    times = np.arange(0.0, line.duration_s, 0.0007)  # between the 2 ms samples too
    p_belt = []
    for t in times:
        q, qd, _ = line.at(t)
        p, R, v = full_robot.tcp_world(q, qd)
        p_belt.append(p - BELT_VELOCITY_MPS * t)  # the TCP seen from the belt
        assert R[2, 2] < -0.99999  # pointing straight down
        assert np.linalg.norm((v - BELT_VELOCITY_MPS)[:2]) < 1e-3  # no sideways motion in the belt frame
    p_belt = np.array(p_belt)
    assert np.max(np.linalg.norm(p_belt[:, :2] - p0[:2], axis=1)) < 1e-4
    assert np.min(np.sign(dz) * np.diff(p_belt[:, 2])) > -1e-7  # monotonic along the axis
    p_end, _, v_end = full_robot.tcp_world(*line.end_state[:2])
    assert np.linalg.norm(p_end - (p0 + BELT_VELOCITY_MPS * line.duration_s + [0, 0, dz])) < 1e-6
    assert np.linalg.norm(v_end - BELT_VELOCITY_MPS) < 1e-6  # at rest in the belt frame


def test_a_line_with_an_end_speed_arrives_exactly_at_its_end_still_moving_along_the_axis(ik, full_robot):
    p0 = np.array([-0.2, 0.0, 0.80])
    q0, yaw = solve_top_down_exact(ik, position_m=p0, yaw_rad=0.4, q_start_rad=robots.HOME_Q_RAD,
                                   T_world_base=CELL_T_WORLD_BASE)
    kwargs = dict(ik=ik, q_start=q0, p_start_world=p0, yaw_rad=yaw, dz_m=0.1, belt_velocity_mps=BELT_VELOCITY_MPS,
                  T_world_base=CELL_T_WORLD_BASE)
    to_rest = belt_frame_line(**kwargs)
    moving_on = belt_frame_line(**kwargs, end_speed_mps=0.4)
    assert moving_on.duration_s < to_rest.duration_s - 0.03  # no braking at the end
    p_end, _, v_end = full_robot.tcp_world(*moving_on.end_state[:2])
    assert np.linalg.norm(p_end - (p0 + BELT_VELOCITY_MPS * moving_on.duration_s + [0, 0, 0.1])) < 1e-6
    assert np.linalg.norm(v_end - (BELT_VELOCITY_MPS + [0, 0, 0.4])) < 1e-4
    with pytest.raises(ValueError, match="end_speed_mps"):
        belt_frame_line(**kwargs, end_speed_mps=-0.1)


def test_a_ruckig_segment_that_arrives_riding_the_belt_joins_the_line_in_position_velocity_and_acceleration(ik):
    p0 = np.array([-0.15, 0.05, 0.88])
    q0, yaw = solve_top_down_exact(ik, position_m=p0, yaw_rad=0.3, q_start_rad=robots.HOME_Q_RAD,
                                   T_world_base=CELL_T_WORLD_BASE)
    qd0, qdd0 = belt_tracking_state(q0, tcp_velocity_mps=BELT_VELOCITY_MPS, T_world_base=CELL_T_WORLD_BASE)
    arrive = plan_segment(q_start=robots.HOME_Q_RAD, qd_start=np.zeros(6), q_target=q0, qd_target=qd0,
                          qdd_target=qdd0)
    line = belt_frame_line(ik=ik, q_start=q0, p_start_world=p0, yaw_rad=yaw, dz_m=-0.1,
                           belt_velocity_mps=BELT_VELOCITY_MPS, T_world_base=CELL_T_WORLD_BASE)
    q_a, qd_a, qdd_a = arrive.at(arrive.duration_s)
    q_l, qd_l, qdd_l = line.start_state
    assert np.max(np.abs(q_a - q_l)) < 1e-9
    assert np.max(np.abs(qd_a - qd_l)) < 1e-9
    assert np.max(np.abs(qdd_a - qdd_l)) < 1e-6
    # and the line's own samples are consistent: qd is the derivative of q
    q, qd = line.q_rad, line.qd_rad_s
    finite = np.diff(q, axis=0) / np.diff(line.times_s)[:, None]
    assert np.max(np.abs(finite - 0.5 * (qd[1:] + qd[:-1]))) < 1e-3


def test_holding_on_the_belt_moves_the_tcp_exactly_at_the_belt_velocity(ik, full_robot):
    p0 = np.array([0.05, -0.05, 0.78])
    q0, yaw = solve_top_down_exact(ik, position_m=p0, yaw_rad=-0.4, q_start_rad=robots.HOME_Q_RAD,
                                   T_world_base=CELL_T_WORLD_BASE)
    hold = belt_frame_hold(ik=ik, q_start=q0, p_start_world=p0, yaw_rad=yaw, duration_s=0.5,
                           belt_velocity_mps=BELT_VELOCITY_MPS, T_world_base=CELL_T_WORLD_BASE)
    assert hold.duration_s == pytest.approx(0.5)
    for t in (0.0, 0.123, 0.37, 0.5):
        p, _, v = full_robot.tcp_world(*hold.at(t)[:2])
        assert np.linalg.norm(p - (p0 + BELT_VELOCITY_MPS * t)) < 1e-6
        assert np.linalg.norm(v - BELT_VELOCITY_MPS) < 1e-6


def test_a_line_that_leaves_the_workspace_raises_instead_of_bending(ik):
    p0 = np.array([0.45, 0.25, 0.80])  # near the far edge of the reach: 0.1 m/s for 6 s runs out of it
    q0, yaw = solve_top_down_exact(ik, position_m=p0, yaw_rad=0.0, q_start_rad=robots.HOME_Q_RAD,
                                   T_world_base=CELL_T_WORLD_BASE)
    with pytest.raises(IKFailedError):
        belt_frame_hold(ik=ik, q_start=q0, p_start_world=p0, yaw_rad=yaw, duration_s=6.0,
                        belt_velocity_mps=BELT_VELOCITY_MPS, T_world_base=CELL_T_WORLD_BASE)


def test_a_start_configuration_away_from_the_start_point_is_refused(ik):
    q0, yaw = solve_top_down_exact(ik, position_m=[-0.1, 0.0, 0.88], yaw_rad=0.0, q_start_rad=robots.HOME_Q_RAD,
                                   T_world_base=CELL_T_WORLD_BASE)
    with pytest.raises(ValueError, match="mm from p_start_world"):
        belt_frame_line(ik=ik, q_start=q0, p_start_world=[-0.1, 0.02, 0.88], yaw_rad=yaw, dz_m=-0.1,
                        belt_velocity_mps=BELT_VELOCITY_MPS, T_world_base=CELL_T_WORLD_BASE)
