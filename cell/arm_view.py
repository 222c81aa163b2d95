"""Whether the arm is in the overhead camera's view, and which pixels it covers.

Perception must never mistake the arm for waste. The arm knows its own shape and pose: a cheap test
projects each of its geoms' bounding spheres into the image; only when one of them reaches the image is
the arm's exact pixel mask rendered (from its geoms, not from any knowledge of the objects).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from perception.camera_geometry import project_points

if TYPE_CHECKING:
    from cell.world import Cell


def arm_geom_ids(cell: "Cell") -> np.ndarray:
    """Ids of every geom of the arm and gripper (the body tree under the arm's base)."""
    m = cell.model
    root = m.body_rootid[m.body(cell.robot.base_body).id]
    return np.flatnonzero(m.body_rootid[m.geom_bodyid] == root)


def arm_in_view(cell: "Cell") -> bool:
    """True when a bounding sphere of an arm geom reaches into the camera image (conservative)."""
    m, d = cell.model, cell.data
    geoms = arm_geom_ids(cell)
    K = cell.camera.intrinsics
    from cell.camera import camera_extrinsics

    uv, z = project_points(d.geom_xpos[geoms], K, camera_extrinsics(m, d))
    r_px = m.geom_rbound[geoms] * K.fx_px / np.maximum(z, 1e-6)
    visible = ((z > 0) & (uv[:, 0] + r_px >= 0) & (uv[:, 0] - r_px <= K.width_px - 1)
               & (uv[:, 1] + r_px >= 0) & (uv[:, 1] - r_px <= K.height_px - 1))
    return bool(visible.any())


def arm_mask(cell: "Cell") -> np.ndarray:
    """Bool (H, W) image, True where the camera sees the arm (renders the camera; state after mj_forward)."""
    ids = cell.camera.render_geom_ids(cell.data)
    is_arm = np.zeros(cell.model.ngeom + 1, dtype=bool)
    is_arm[arm_geom_ids(cell) + 1] = True
    return is_arm[ids + 1]
