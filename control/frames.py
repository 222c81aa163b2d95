"""Frames shared by the IK and trajectory code: the arm base pose and the top-down grasp rotation.

Conventions: ``T_a_b`` is the 4x4 homogeneous transform that maps coordinates in frame ``b`` to frame
``a`` (metres); ``R_a_b`` its 3x3 rotation. The arm's IK works in the arm ``base`` frame; the cell gives
world targets plus ``T_world_base`` (the arm's mounting pose).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

#: Flip that turns the world/base frame into a top-down TCP at yaw 0: TCP +z = -z (approach downwards),
#: TCP y (closing direction) = -y, TCP x = +x.
TOP_DOWN_FLIP: NDArray[np.float64] = np.diag([1.0, -1.0, -1.0])
TOP_DOWN_FLIP.setflags(write=False)


def rotation_z(angle_rad: float) -> NDArray[np.float64]:
    """Rotation matrix (3x3) about +z by ``angle_rad``."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def top_down_rotation(yaw_rad: float) -> NDArray[np.float64]:
    """``R = Rz(yaw) @ diag(1, -1, -1)``: a TCP approaching along -z with its closing axis at ``yaw``."""
    return rotation_z(yaw_rad) @ TOP_DOWN_FLIP


def mount_transform(*, position_m: ArrayLike, yaw_rad: float) -> NDArray[np.float64]:
    """``T_world_base`` of an upright arm base at ``position_m`` (world, m) turned ``yaw_rad`` about world +z."""
    T = np.eye(4)
    T[:3, :3] = rotation_z(yaw_rad)
    T[:3, 3] = vector3(position_m, name="position_m")
    return T


def wrap_angle(angle_rad: float) -> float:
    """``angle_rad`` wrapped into [-pi, pi)."""
    return float((angle_rad + np.pi) % (2.0 * np.pi) - np.pi)


def as_transform(T: ArrayLike | None, *, name: str = "T_world_base") -> NDArray[np.float64]:
    """Validate a 4x4 rigid transform (None = identity) and return it as a float array.

    Raises ``ValueError`` when the shape is wrong or the rotation block is not orthonormal.
    """
    if T is None:
        return np.eye(4)
    T_arr = np.asarray(T, dtype=float)
    if T_arr.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 homogeneous transform, got shape {T_arr.shape}")
    R = T_arr[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValueError(f"{name}[:3, :3] must be a rotation matrix (orthonormal, det +1); got {R.tolist()}")
    return T_arr


def invert_transform(T: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverse of a rigid transform (4x4)."""
    R, p = T[:3, :3], T[:3, 3]
    T_inv = np.eye(4)
    T_inv[:3, :3] = R.T
    T_inv[:3, 3] = -R.T @ p
    return T_inv


def vector3(value: ArrayLike, *, name: str) -> NDArray[np.float64]:
    """``value`` as a finite float vector of shape (3,); ``ValueError`` naming ``name`` otherwise."""
    v = np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be a finite 3-vector (metres or m/s), got {value!r}")
    return v


def joint_vector(value: ArrayLike, *, name: str, n: int = 6) -> NDArray[np.float64]:
    """``value`` as a finite float vector of shape (n,); ``ValueError`` naming ``name`` otherwise."""
    v = np.asarray(value, dtype=float)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be a finite vector of {n} joint values, got {value!r}")
    return v
