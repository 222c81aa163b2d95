"""Unit-quaternion helpers (scalar first: w, x, y, z, the MuJoCo convention).

A quaternion q maps object-frame vectors into the parent frame: v_parent = R(q) @ v_object.
"""

from __future__ import annotations

import numpy as np

IDENTITY_QUAT_WXYZ = (1.0, 0.0, 0.0, 0.0)


def normalize_quat(q_wxyz: np.ndarray) -> np.ndarray:
    """`q` scaled to unit length, with w >= 0 (the two signs are the same rotation)."""
    q = np.asarray(q_wxyz, dtype=float)
    q = q / np.linalg.norm(q)
    return -q if q[0] < 0 else q


def quat_to_matrix(q_wxyz: np.ndarray) -> np.ndarray:
    """3x3 rotation matrix of a unit quaternion."""
    w, x, y, z = normalize_quat(q_wxyz)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quat(rot: np.ndarray) -> np.ndarray:
    """Unit quaternion (w >= 0) of a 3x3 rotation matrix (Shepperd's method)."""
    m = np.asarray(rot, dtype=float)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    return normalize_quat(np.array(q))


def quat_multiply(a_wxyz: np.ndarray, b_wxyz: np.ndarray) -> np.ndarray:
    """Hamilton product a * b (apply b first, then a)."""
    aw, ax, ay, az = np.asarray(a_wxyz, dtype=float)
    bw, bx, by, bz = np.asarray(b_wxyz, dtype=float)
    return normalize_quat(
        np.array(
            [
                aw * bw - ax * bx - ay * by - az * bz,
                aw * bx + ax * bw + ay * bz - az * by,
                aw * by - ax * bz + ay * bw + az * bx,
                aw * bz + ax * by - ay * bx + az * bw,
            ]
        )
    )


def quat_from_axis_angle(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rotation of `angle_rad` about `axis` (any non-zero length)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    half = 0.5 * angle_rad
    return normalize_quat(np.concatenate([[np.cos(half)], np.sin(half) * a]))


def yaw_quat(yaw_rad: float) -> np.ndarray:
    """Rotation about the world +z axis."""
    return quat_from_axis_angle(np.array([0.0, 0.0, 1.0]), yaw_rad)


def quat_turning_to_down(normal: np.ndarray) -> np.ndarray:
    """Smallest rotation that turns the object-frame direction `normal` into world -z.

    Used for rest poses: `normal` is the outward normal of the face the object rests on.
    """
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    down = np.array([0.0, 0.0, -1.0])
    c = float(np.dot(n, down))
    if c > 1.0 - 1e-12:
        return np.array(IDENTITY_QUAT_WXYZ)
    if c < -1.0 + 1e-12:  # upside down: half turn about x
        return np.array([0.0, 1.0, 0.0, 0.0])
    axis = np.cross(n, down)
    return quat_from_axis_angle(axis, float(np.arccos(np.clip(c, -1.0, 1.0))))
