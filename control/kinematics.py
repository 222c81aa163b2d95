"""Forward kinematics and the TCP Jacobian of the arm-only model (no gripper joints, base = world origin).

The model is ``robots.build_arm_only_spec(arm=..., with_gripper=False)``: its qpos is exactly the arm's
joints, and its ``tcp`` site sits where the gripper's TCP would (``GRIPPER_LENGTH_M`` along the flange +z),
so poses and Jacobians equal those of the full robot with the fingers at any opening. Everything the
model computes is in the arm ``base`` frame; pass ``T_world_base`` to get world quantities.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

import robots
from control.frames import as_transform, joint_vector, vector3

#: Damping (m/s per rad/s, i.e. metres) of the damped least-squares inverse of the TCP Jacobian. Small
#: enough that away from singularities the TCP velocity is reproduced to < 1e-6 relative error.
DLS_DAMPING_M: float = 1e-4


class ArmKinematics:
    """TCP pose and Jacobian of one arm type. Not thread-safe: it owns one ``MjData`` scratch buffer."""

    def __init__(self, *, arm: str = "ur5e") -> None:
        self.arm = arm
        self.model: mujoco.MjModel = robots.build_arm_only_spec(arm=arm, with_gripper=False).compile()
        self.data = mujoco.MjData(self.model)
        self.tcp_site_id: int = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
        self.n_joints: int = self.model.nq
        #: Joint position limits of the compiled model (rad), shape (n, 2).
        self.joint_range_rad: NDArray[np.float64] = self.model.jnt_range.copy()
        self._jacp = np.zeros((3, self.model.nv))
        self._jacr = np.zeros((3, self.model.nv))

    def _set_q(self, q_rad: ArrayLike) -> None:
        self.data.qpos[:] = joint_vector(q_rad, name="q_rad", n=self.n_joints)
        mujoco.mj_kinematics(self.model, self.data)

    def tcp_pose(self, q_rad: ArrayLike, *, T_world_base: ArrayLike | None = None) -> NDArray[np.float64]:
        """``T_world_tcp`` (4x4, metres) at joint angles ``q_rad``; ``T_world_base`` defaults to identity."""
        self._set_q(q_rad)
        T_base_tcp = np.eye(4)
        T_base_tcp[:3, :3] = self.data.site_xmat[self.tcp_site_id].reshape(3, 3)
        T_base_tcp[:3, 3] = self.data.site_xpos[self.tcp_site_id]
        return as_transform(T_world_base) @ T_base_tcp

    def tcp_jacobian(self, q_rad: ArrayLike) -> NDArray[np.float64]:
        """Geometric TCP Jacobian in the base frame (6 x n): rows 0-2 linear (m/s), 3-5 angular (rad/s)."""
        self._set_q(q_rad)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.tcp_site_id)
        return np.vstack([self._jacp, self._jacr])

    def tcp_velocity(
        self, q_rad: ArrayLike, qd_rad_s: ArrayLike, *, T_world_base: ArrayLike | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """TCP (linear m/s, angular rad/s) velocity in the world frame for joint velocity ``qd_rad_s``."""
        J = self.tcp_jacobian(q_rad)
        twist_base = J @ joint_vector(qd_rad_s, name="qd_rad_s", n=self.n_joints)
        R_world_base = as_transform(T_world_base)[:3, :3]
        return R_world_base @ twist_base[:3], R_world_base @ twist_base[3:]

    def joint_velocity_for_tcp_velocity(
        self,
        q_rad: ArrayLike,
        v_tcp_world_mps: ArrayLike,
        *,
        T_world_base: ArrayLike | None = None,
    ) -> NDArray[np.float64]:
        """Joint velocity (rad/s, (n,)) that moves the TCP at ``v_tcp_world_mps`` without rotating it.

        Damped least squares ``qd = J^T (J J^T + lambda^2 I)^-1 [R_base_world v; 0]`` on the 6-row TCP
        Jacobian, ``lambda`` = :data:`DLS_DAMPING_M`. Near a singularity the result is the bounded
        least-squares compromise rather than an exact match.
        """
        v_world = vector3(v_tcp_world_mps, name="v_tcp_world_mps")
        R_world_base = as_transform(T_world_base)[:3, :3]
        twist_base = np.concatenate([R_world_base.T @ v_world, np.zeros(3)])
        J = self.tcp_jacobian(q_rad)
        JJt = J @ J.T + (DLS_DAMPING_M**2) * np.eye(6)
        return J.T @ np.linalg.solve(JJt, twist_base)


@functools.lru_cache(maxsize=None)
def arm_kinematics(arm: str = "ur5e") -> ArmKinematics:
    """A shared :class:`ArmKinematics` per arm type, built on first use (not thread-safe)."""
    return ArmKinematics(arm=arm)


def joint_velocity_for_tcp_velocity(
    q_rad: ArrayLike,
    v_tcp_world_mps: ArrayLike,
    *,
    T_world_base: ArrayLike | None = None,
    arm: str = "ur5e",
) -> NDArray[np.float64]:
    """Joint velocity (rad/s) that gives the TCP linear velocity ``v_tcp_world_mps`` (world frame, m/s)
    and zero angular velocity at configuration ``q_rad``. See :meth:`ArmKinematics.joint_velocity_for_tcp_velocity`.
    """
    return arm_kinematics(arm).joint_velocity_for_tcp_velocity(q_rad, v_tcp_world_mps, T_world_base=T_world_base)
