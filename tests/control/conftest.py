"""Shared fixtures for the control tests: the cell's arm mount and an independent full robot model."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import robots
from control import TopDownIK, mount_transform

#: The cell's arm mount: base at world (0, -0.45, 0.75), turned +90 deg (base +x = world +y).
CELL_T_WORLD_BASE = mount_transform(position_m=[0.0, -0.45, 0.75], yaw_rad=np.pi / 2)


@pytest.fixture(scope="session")
def ik() -> TopDownIK:
    return TopDownIK(arm="ur5e")


class FullRobot:
    """The arm-only model *with* the gripper (8 qpos), used to check control's results independently."""

    def __init__(self) -> None:
        self.model = robots.build_arm_only_spec(arm="ur5e", with_gripper=True).compile()
        self.data = mujoco.MjData(self.model)
        self.tcp = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
        self.arm_range_rad = self.model.jnt_range[:6].copy()

    def tcp_world(self, q_arm, qd_arm=None, T_world_base=CELL_T_WORLD_BASE):
        """(p_world, R_world, v_world) of the TCP with the fingers at 0 (open)."""
        self.data.qpos[:] = 0.0
        self.data.qpos[:6] = q_arm
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        R_wb, p_wb = T_world_base[:3, :3], T_world_base[:3, 3]
        p = R_wb @ self.data.site_xpos[self.tcp] + p_wb
        R = R_wb @ self.data.site_xmat[self.tcp].reshape(3, 3)
        v = None
        if qd_arm is not None:
            jacp = np.zeros((3, self.model.nv))
            mujoco.mj_jacSite(self.model, self.data, jacp, None, self.tcp)
            v = R_wb @ (jacp[:, :6] @ np.asarray(qd_arm))
        return p, R, v


@pytest.fixture(scope="session")
def full_robot() -> FullRobot:
    return FullRobot()
