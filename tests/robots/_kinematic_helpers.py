"""Test helpers: a small damped-least-squares IK on the TCP site and a smooth joint-space path.

Not part of the product (control/ uses mink); just enough to compute pregrasp / grasp / lift joint
configurations for the physics tests.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray


def top_down_rotation(yaw_rad: float) -> NDArray[np.float64]:
    """World rotation of a TCP pointing down (+z = world -z) at yaw ``yaw_rad``: Rz(yaw) @ diag(1, -1, -1)."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.diag([1.0, -1.0, -1.0])


def rotation_error_rad(R_a: NDArray[np.float64], R_b: NDArray[np.float64]) -> float:
    """Angle (rad) of the rotation between ``R_a`` and ``R_b``."""
    cos = (np.trace(R_a.T @ R_b) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


def solve_site_ik(
    model: mujoco.MjModel,
    *,
    site: str,
    joint_names: tuple[str, ...],
    p_world_target_m: NDArray[np.float64],
    R_world_target: NDArray[np.float64],
    q_init_rad: NDArray[np.float64],
    damping: float = 1e-3,
    iterations: int = 200,
    tol_m: float = 1e-5,
) -> NDArray[np.float64]:
    """Joint angles (rad) that put ``site`` at the target pose, by damped least squares from ``q_init_rad``.

    Other joints stay at qpos0. Raises ``RuntimeError`` if it does not converge to ``tol_m`` / ``tol_m`` rad.
    """
    data = mujoco.MjData(model)
    qadr = np.array([model.joint(j).qposadr[0] for j in joint_names])
    dadr = np.array([model.joint(j).dofadr[0] for j in joint_names])
    site_id = model.site(site).id
    q = np.array(q_init_rad, dtype=float)
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    for _ in range(iterations):
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        p = data.site_xpos[site_id]
        R = data.site_xmat[site_id].reshape(3, 3)
        err_p = p_world_target_m - p
        quat_err = np.zeros(4)
        mujoco.mju_mat2Quat(quat_err, (R_world_target @ R.T).flatten())
        err_r = np.zeros(3)
        mujoco.mju_quat2Vel(err_r, quat_err, 1.0)
        err = np.concatenate([err_p, err_r])
        if np.max(np.abs(err)) < tol_m:
            return q
        mujoco.mj_jacSite(model, data, jacp, jacr, site_id)
        J = np.vstack([jacp[:, dadr], jacr[:, dadr]])
        dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(6), err)
        q = q + dq
    raise RuntimeError(f"IK did not converge: residual {np.max(np.abs(err)):.2e}")


def smooth_joint_path(
    q_start_rad: NDArray[np.float64], q_end_rad: NDArray[np.float64], *, duration_s: float, t_s: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Joint position (rad) and velocity (rad/s) at ``t_s`` on a smoothstep (cubic) path of ``duration_s``."""
    tau = float(np.clip(t_s / duration_s, 0.0, 1.0))
    s = 3 * tau**2 - 2 * tau**3
    ds_dt = (6 * tau - 6 * tau**2) / duration_s if 0.0 < tau < 1.0 else 0.0
    dq = q_end_rad - q_start_rad
    return q_start_rad + s * dq, ds_dt * dq
