"""A kinematically driven UR5e with the parallel gripper lifts a 350 g can by friction alone.

The arm follows joint-space paths with qpos AND qvel written before every mj_step (as the cell executes
it); the can is held only by pad contacts. This checks that armature, gravity compensation, pad placement
and the force-limited close work together.
"""

from __future__ import annotations

import mujoco
import numpy as np

from robots import (
    CLOSE_RAMP_MPS,
    FINGER_CTRL_MAX_M,
    HOME_Q_RAD,
    JOINT_NAMES,
    RobotNames,
    add_robot,
    apply_grasp_solver_options,
)
from tests.robots._kinematic_helpers import smooth_joint_path, solve_site_ik, top_down_rotation

CAN_RADIUS_M = 0.033
CAN_HALF_HEIGHT_M = 0.06
CAN_MASS_KG = 0.35
TABLE_TOP_Z_M = 0.10
CAN_XY_M = np.array([0.45, 0.15])  # a few cm in from the TCP at HOME_Q_RAD, (0.492, 0.133)
LIFT_M = 0.10
HOME_YAW_RAD = -np.pi / 2  # the TCP yaw at HOME_Q_RAD


def _scene() -> tuple[mujoco.MjModel, RobotNames]:
    spec = mujoco.MjSpec()
    apply_grasp_solver_options(spec)
    names = add_robot(spec, spec.worldbody)
    spec.worldbody.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.2, 0.2, 0.02],
                            pos=[*CAN_XY_M, TABLE_TOP_Z_M - 0.02], friction=[0.5, 0.005, 0.0001])
    can = spec.worldbody.add_body(name="can", pos=[*CAN_XY_M, TABLE_TOP_Z_M + CAN_HALF_HEIGHT_M])
    can.add_freejoint(name="can_free")
    can.add_geom(name="can", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[CAN_RADIUS_M, CAN_HALF_HEIGHT_M, 0],
                 mass=CAN_MASS_KG, condim=3, friction=[0.5, 0.005, 0.0001])
    return spec.compile(), names


def test_kinematic_arm_lifts_a_350g_can_10cm_by_friction_and_holds_it_half_a_second() -> None:
    model, names = _scene()
    data = mujoco.MjData(model)
    qadr = np.array([model.joint(j).qposadr[0] for j in names.arm_joints])
    dadr = np.array([model.joint(j).dofadr[0] for j in names.arm_joints])
    act = [model.actuator(a).id for a in names.finger_actuators]
    can_qadr = model.joint("can_free").qposadr[0]
    pads = {model.geom(p).id for p in names.pad_geoms}
    can_geom = model.geom("can").id

    grasp_p = np.array([*CAN_XY_M, TABLE_TOP_Z_M + CAN_HALF_HEIGHT_M])
    R_down = top_down_rotation(HOME_YAW_RAD)

    def ik(p: np.ndarray, q0: np.ndarray) -> np.ndarray:
        return solve_site_ik(model, site=names.tcp_site, joint_names=names.arm_joints,
                             p_world_target_m=p, R_world_target=R_down, q_init_rad=q0)

    q_pre = ik(grasp_p + [0, 0, LIFT_M], HOME_Q_RAD)
    q_grasp = ik(grasp_p, q_pre)
    q_lift = q_pre

    mujoco.mj_forward(model, data)  # the can settles on the table while the arm moves in
    data.qpos[qadr] = HOME_Q_RAD

    def drive(q_from: np.ndarray, q_to: np.ndarray, duration_s: float, *, close: bool = False) -> None:
        t0 = data.time
        while data.time - t0 < duration_s - 1e-9:
            q, qd = smooth_joint_path(q_from, q_to, duration_s=duration_s, t_s=data.time - t0)
            data.qpos[qadr] = q
            data.qvel[dadr] = qd
            if close:
                data.ctrl[act] = min(data.ctrl[act[0]] + CLOSE_RAMP_MPS * model.opt.timestep, FINGER_CTRL_MAX_M)
            mujoco.mj_step(model, data)

    drive(HOME_Q_RAD, q_pre, 0.8)
    drive(q_pre, q_grasp, 0.6)
    drive(q_grasp, q_grasp, FINGER_CTRL_MAX_M / CLOSE_RAMP_MPS + 0.1, close=True)
    z_before_m = data.qpos[can_qadr + 2]
    drive(q_grasp, q_lift, 0.4)  # peak acceleration about 3.8 m/s^2
    drive(q_lift, q_lift, 0.5)

    z_after_m = data.qpos[can_qadr + 2]
    assert abs((z_after_m - z_before_m) - LIFT_M) < 0.005, f"can rose {z_after_m - z_before_m:.3f} m"
    touching = set()
    for c in data.contact[: data.ncon]:
        if can_geom in (c.geom1, c.geom2):
            touching.add(c.geom2 if c.geom1 == can_geom else c.geom1)
    assert pads <= touching, "the can must touch both pads"
    # Still between the pads, near the TCP.
    tcp = data.site(names.tcp_site)
    p_tcp_can = tcp.xmat.reshape(3, 3).T @ (data.qpos[can_qadr:can_qadr + 3] - tcp.xpos)
    assert np.linalg.norm(p_tcp_can) < 0.01, p_tcp_can
