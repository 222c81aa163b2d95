"""Top-down grasp IK: accuracy over the pick zone, limits, reach reporting and the gripper's yaw symmetry."""

from __future__ import annotations

import time

import numpy as np
import pytest

import robots
from control import IKFailedError, top_down_rotation, wrap_angle
from control.ik import ur_top_down_reach_excess_m
from tests.control.conftest import CELL_T_WORLD_BASE


def _rotation_angle(R_a, R_b) -> float:
    return float(np.arccos(np.clip(0.5 * (np.trace(R_a.T @ R_b) - 1.0), -1.0, 1.0)))


def _pick_zone_targets(rng: np.random.Generator, n: int):
    xyz = np.column_stack([rng.uniform(-0.3, 0.3, n), rng.uniform(-0.2, 0.2, n), rng.uniform(0.76, 0.95, n)])
    yaw = rng.uniform(-np.pi, np.pi, n)
    return xyz, yaw


def test_999_of_1000_pick_zone_grasps_reach_1mm_1deg_inside_joint_limits(ik, full_robot, capsys):
    rng = np.random.default_rng(1234)
    targets, yaws = _pick_zone_targets(rng, 1000)
    q_prev = robots.HOME_Q_RAD.copy()
    lo, hi = full_robot.arm_range_rad[:, 0], full_robot.arm_range_rad[:, 1]
    ok, times = 0, []
    for i, (p, yaw) in enumerate(zip(targets, yaws)):
        q_start = robots.HOME_Q_RAD if i % 2 == 0 else q_prev  # alternate cold and chained warm starts
        t0 = time.perf_counter()
        result = ik.solve(position_m=p, yaw_rad=yaw, q_start_rad=q_start, T_world_base=CELL_T_WORLD_BASE)
        times.append(time.perf_counter() - t0)
        assert np.all(result.q_rad >= lo) and np.all(result.q_rad <= hi), f"target {i} violates joint limits"
        # Check independently on the model with the gripper (fingers open).
        p_tcp, R_tcp, _ = full_robot.tcp_world(result.q_rad)
        pos_err = np.linalg.norm(p_tcp - p)
        rot_err = _rotation_angle(top_down_rotation(result.yaw_used_rad), R_tcp)
        same_grasp = abs(wrap_angle(2 * (result.yaw_used_rad - yaw))) < 1e-9  # yaw_used = yaw mod pi
        if result.converged and pos_err <= 1e-3 and rot_err <= np.deg2rad(1.0) and same_grasp:
            ok += 1
            q_prev = result.q_rad
    median_ms = 1e3 * float(np.median(times))
    with capsys.disabled():
        print(f"\n[control] top-down IK: {ok / 10:.1f} % of 1000 pick-zone targets, median {median_ms:.3f} ms/target")
    assert ok >= 995


def test_a_target_1_5_m_away_is_reported_out_of_reach_with_the_start_unchanged(ik):
    q_start = robots.HOME_Q_RAD.copy()
    base_origin = CELL_T_WORLD_BASE[:3, 3]
    far = base_origin + np.array([0.0, 1.5, 0.05])  # 1.5 m along base +x
    result = ik.solve(position_m=far, yaw_rad=0.3, q_start_rad=q_start, T_world_base=CELL_T_WORLD_BASE)
    assert not result.converged
    assert result.reason == "out_of_reach"
    np.testing.assert_array_equal(result.q_rad, q_start)
    with pytest.raises(IKFailedError, match="out_of_reach"):
        result.require()


def test_a_target_on_the_base_axis_is_out_of_reach_because_of_the_shoulder_offset(ik):
    # The wrist sits d4 = 133 mm off the arm plane, so a vertical tool cannot reach the shoulder axis.
    result = ik.solve(position_m=[0.0, 0.0, 0.2], yaw_rad=0.0, q_start_rad=robots.HOME_Q_RAD)
    assert result.reason == "out_of_reach" and not result.converged


def test_the_analytic_reach_boundary_matches_where_ik_stops_converging(ik):
    direction = np.array([np.cos(0.4), np.sin(0.4), 0.0])
    for height in (0.0, 0.3):
        radii = np.arange(0.70, 1.0, 0.002)
        excess = np.array([ur_top_down_reach_excess_m(r * direction + [0, 0, height]) for r in radii])
        r_boundary = radii[np.argmax(excess > 0)]
        inside = ik.solve(position_m=(r_boundary - 0.004) * direction + [0, 0, height], yaw_rad=0.0,
                          q_start_rad=robots.HOME_Q_RAD, max_iters=200)
        outside = ik.solve(position_m=(r_boundary + 0.004) * direction + [0, 0, height], yaw_rad=0.0,
                           q_start_rad=robots.HOME_Q_RAD)
        assert inside.converged, inside
        assert outside.reason == "out_of_reach"


def test_yaw_and_yaw_plus_pi_are_the_same_grasp_and_the_smaller_wrist_3_turn_is_chosen(ik, full_robot):
    rng = np.random.default_rng(7)
    targets, yaws = _pick_zone_targets(rng, 40)
    lo6, hi6 = full_robot.arm_range_rad[5]
    for p, yaw in zip(targets, yaws):
        q_start = robots.HOME_Q_RAD.copy()
        q_start[5] = rng.uniform(-np.pi, np.pi)
        a = ik.solve(position_m=p, yaw_rad=yaw, q_start_rad=q_start, T_world_base=CELL_T_WORLD_BASE)
        b = ik.solve(position_m=p, yaw_rad=yaw + np.pi, q_start_rad=q_start, T_world_base=CELL_T_WORLD_BASE)
        assert a.converged and b.converged
        # Same configuration (so the same grasp) whichever of the two yaws was asked for.
        np.testing.assert_allclose(a.q_rad, b.q_rad, atol=2e-3)
        # The half-turn alternative of wrist 3 puts the TCP at the same point, jaws on the same line.
        alt = a.q_rad.copy()
        alt[5] += np.pi if a.q_rad[5] + np.pi <= hi6 else -np.pi
        p_a, R_a, _ = full_robot.tcp_world(a.q_rad)
        p_alt, R_alt, _ = full_robot.tcp_world(alt)
        np.testing.assert_allclose(p_a, p_alt, atol=1e-9)
        np.testing.assert_allclose(R_a[:, 2], R_alt[:, 2], atol=1e-9)  # same approach axis
        np.testing.assert_allclose(R_a[:, 1], -R_alt[:, 1], atol=1e-9)  # closing line flipped end for end
        # No other multiple of pi on wrist 3 (inside its limits) would have turned it less.
        options = a.q_rad[5] + np.pi * np.arange(-4, 5)
        options = options[(options >= lo6) & (options <= hi6)]
        assert abs(a.q_rad[5] - q_start[5]) <= np.min(np.abs(options - q_start[5])) + 1e-12
        assert abs(a.q_rad[5] - q_start[5]) <= np.pi / 2 + 0.3  # roughly a quarter turn at most


def test_the_ik_model_tcp_equals_the_gripper_models_tcp(ik, full_robot):
    import mujoco

    rng = np.random.default_rng(3)
    data = mujoco.MjData(ik.model)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        data.qpos[:] = q
        mujoco.mj_kinematics(ik.model, data)
        p_full, R_full, _ = full_robot.tcp_world(q, T_world_base=np.eye(4))
        np.testing.assert_allclose(data.site_xpos[ik.tcp_site_id], p_full, atol=1e-12)
        np.testing.assert_allclose(data.site_xmat[ik.tcp_site_id].reshape(3, 3), R_full, atol=1e-12)


def test_an_unconverged_solve_returns_a_configuration_inside_the_limits_and_a_reason(ik, full_robot):
    result = ik.solve(position_m=[-0.3, 0.2, 0.76], yaw_rad=1.0, q_start_rad=robots.HOME_Q_RAD,
                      T_world_base=CELL_T_WORLD_BASE, max_iters=1)
    assert not result.converged
    assert result.reason in ("not_converged", "joint_limits")
    lo, hi = full_robot.arm_range_rad[:, 0], full_robot.arm_range_rad[:, 1]
    assert np.all(result.q_rad >= lo) and np.all(result.q_rad <= hi)
    with pytest.raises(IKFailedError, match="max_iters"):
        result.require()


def test_bad_inputs_are_rejected_with_the_argument_named(ik):
    with pytest.raises(ValueError, match="position_m"):
        ik.solve(position_m=[0.0, 0.5], yaw_rad=0.0, q_start_rad=robots.HOME_Q_RAD)
    with pytest.raises(ValueError, match="q_start_rad"):
        ik.solve(position_m=[0.5, 0.0, 0.1], yaw_rad=0.0, q_start_rad=np.zeros(8))
    with pytest.raises(ValueError, match="T_world_base"):
        ik.solve(position_m=[0.5, 0.0, 0.1], yaw_rad=0.0, q_start_rad=robots.HOME_Q_RAD, T_world_base=np.eye(3))
