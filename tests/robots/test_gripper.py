"""Gripper facts: an 85 mm stroke centred on the TCP, and fingers that stop at 40 N on an object."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from robots import (
    CLOSE_RAMP_MPS,
    FINGER_CTRL_MAX_M,
    GRIP_FORCE_LIMIT_N,
    GRIPPER_LENGTH_M,
    MAX_OPENING_M,
    GripperNames,
    add_parallel_gripper,
    apply_grasp_solver_options,
    build_arm_only_spec,
    finger_ctrl_for_opening,
    opening_from_finger_q,
)


def _gripper_pointing_down(*, box_width_m: float | None) -> tuple[mujoco.MjModel, GripperNames]:
    """A gripper fixed 0.5 m above the origin, approach axis down; optionally a static box at the TCP.

    The box is ``box_width_m`` wide along the closing direction (the TCP y axis).
    """
    spec = mujoco.MjSpec()
    apply_grasp_solver_options(spec)
    mount = spec.worldbody.add_body(name="mount", pos=[0, 0, 0.5], quat=[0, 1, 0, 0])  # Rx(pi): +z down
    names = add_parallel_gripper(spec, mount)
    if box_width_m is not None:
        tcp_z_world = 0.5 - GRIPPER_LENGTH_M
        spec.worldbody.add_geom(name="box", type=mujoco.mjtGeom.mjGEOM_BOX,
                                size=[0.02, box_width_m / 2, 0.03], pos=[0, 0, tcp_z_world])
    return spec.compile(), names


def _close(model: mujoco.MjModel, names: GripperNames, *, settle_s: float = 0.3) -> mujoco.MjData:
    """Ramp both finger targets at CLOSE_RAMP_MPS to the end of the control range, then settle."""
    data = mujoco.MjData(model)
    ramp_s = FINGER_CTRL_MAX_M / CLOSE_RAMP_MPS
    act_ids = [model.actuator(a).id for a in names.finger_actuators]
    while data.time < ramp_s + settle_s:
        data.ctrl[act_ids] = min(CLOSE_RAMP_MPS * data.time, FINGER_CTRL_MAX_M)
        mujoco.mj_step(model, data)
    return data


def _opening_m(model: mujoco.MjModel, data: mujoco.MjData, names: GripperNames) -> float:
    q_l, q_r = (data.qpos[model.joint(j).qposadr[0]] for j in names.finger_joints)
    return opening_from_finger_q(q_l, q_r)


def test_pads_open_85_mm_apart_at_q0_and_the_tcp_is_midway_between_them() -> None:
    model = build_arm_only_spec().compile()
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    p_left = data.geom("left_pad").xpos
    p_right = data.geom("right_pad").xpos
    half_thickness_m = model.geom("left_pad").size[1]
    inner_gap_m = np.linalg.norm(p_left - p_right) - 2 * half_thickness_m
    assert abs(inner_gap_m - MAX_OPENING_M) < 0.5e-3
    tcp = data.site("tcp")
    np.testing.assert_allclose(tcp.xpos, (p_left + p_right) / 2, atol=1e-9)
    # The closing direction is the TCP y axis.
    y_tcp = tcp.xmat.reshape(3, 3)[:, 1]
    assert np.isclose(abs(y_tcp @ (p_left - p_right)) / np.linalg.norm(p_left - p_right), 1.0)
    # The TCP is GRIPPER_LENGTH_M along the flange +z, same orientation as the flange.
    flange = data.body("flange")
    np.testing.assert_allclose(tcp.xpos, flange.xpos + GRIPPER_LENGTH_M * flange.xmat.reshape(3, 3)[:, 2], atol=1e-9)
    np.testing.assert_allclose(tcp.xmat, flange.xmat, atol=1e-12)


def test_opening_helpers_invert_each_other() -> None:
    for opening_m in (0.0, 0.03, 0.066, MAX_OPENING_M):
        ctrl = finger_ctrl_for_opening(opening_m)
        assert np.isclose(opening_from_finger_q(ctrl, ctrl), opening_m)
    assert finger_ctrl_for_opening(0.2) == 0.0
    assert finger_ctrl_for_opening(-1.0) == FINGER_CTRL_MAX_M


def test_fingers_closing_on_a_fixed_40mm_box_stop_at_it_with_the_force_saturated_at_40N() -> None:
    model, names = _gripper_pointing_down(box_width_m=0.040)
    data = _close(model, names)
    assert _opening_m(model, data, names) == pytest.approx(0.040, abs=1e-3)
    forces_n = data.actuator_force[[model.actuator(a).id for a in names.finger_actuators]]
    np.testing.assert_allclose(np.abs(forces_n), GRIP_FORCE_LIMIT_N, atol=0.1)
    # Both pads touch the box.
    box = model.geom("box").id
    pads = {model.geom(p).id for p in names.pad_geoms}
    touching = {c.geom1 if c.geom2 == box else c.geom2 for c in data.contact[: data.ncon] if box in (c.geom1, c.geom2)}
    assert pads <= touching


def test_fingers_close_fully_with_nothing_between_them() -> None:
    model, names = _gripper_pointing_down(box_width_m=None)
    data = _close(model, names)
    assert abs(_opening_m(model, data, names)) < 0.5e-3  # at the joint limits, not past them
    assert data.ncon == 0  # palm-finger and finger-finger contacts are excluded
