"""Pinhole camera geometry: intrinsics, extrinsics, projection and deprojection.

Pure numpy, no MuJoCo: the same code works on real RGB-D images.
The camera frame is the optical (OpenCV) frame: +x right in the image, +y down, +z along the
optical axis. Depth is z-depth in metres (distance along the optical axis), 0 where missing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of an image of `width_px` x `height_px` (pixel centres at integers)."""

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float

    @classmethod
    def from_fovy(cls, *, fovy_deg: float, width_px: int, height_px: int) -> "CameraIntrinsics":
        """Square pixels and a vertical field of view, principal point at the image centre."""
        fy = 0.5 * height_px / np.tan(np.deg2rad(fovy_deg) / 2.0)
        return cls(width_px, height_px, float(fy), float(fy), (width_px - 1) / 2.0, (height_px - 1) / 2.0)

    @property
    def K(self) -> np.ndarray:
        """3x3 intrinsic matrix."""
        return np.array([[self.fx_px, 0.0, self.cx_px], [0.0, self.fy_px, self.cy_px], [0.0, 0.0, 1.0]])

    def to_dict(self) -> dict:
        return {"width_px": self.width_px, "height_px": self.height_px, "fx_px": self.fx_px,
                "fy_px": self.fy_px, "cx_px": self.cx_px, "cy_px": self.cy_px, "K": self.K.tolist()}


@dataclass(frozen=True)
class CameraExtrinsics:
    """Pose of the optical frame in the world: p_world = T_world_cam @ p_cam (4x4, metres)."""

    T_world_cam: np.ndarray

    @property
    def T_cam_world(self) -> np.ndarray:
        R = self.T_world_cam[:3, :3]
        t = self.T_world_cam[:3, 3]
        T = np.eye(4)
        T[:3, :3] = R.T
        T[:3, 3] = -R.T @ t
        return T

    @property
    def position_m(self) -> np.ndarray:
        return self.T_world_cam[:3, 3].copy()

    def to_dict(self) -> dict:
        return {"T_world_cam": np.asarray(self.T_world_cam).tolist()}


def project_points(
    p_world: np.ndarray, intrinsics: CameraIntrinsics, extrinsics: CameraExtrinsics
) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) in metres to pixels (N, 2) as (u, v) and their z-depth (N,) in metres."""
    p_world = np.atleast_2d(np.asarray(p_world, dtype=float))
    T = extrinsics.T_cam_world
    p_cam = p_world @ T[:3, :3].T + T[:3, 3]
    z = p_cam[:, 2]
    u = intrinsics.fx_px * p_cam[:, 0] / z + intrinsics.cx_px
    v = intrinsics.fy_px * p_cam[:, 1] / z + intrinsics.cy_px
    return np.stack([u, v], axis=1), z


def deproject_pixels(
    uv_px: np.ndarray, depth_m: np.ndarray, intrinsics: CameraIntrinsics, extrinsics: CameraExtrinsics
) -> np.ndarray:
    """Pixels (N, 2) with z-depth (N,) in metres to world points (N, 3) in metres."""
    uv_px = np.atleast_2d(np.asarray(uv_px, dtype=float))
    z = np.asarray(depth_m, dtype=float).reshape(-1)
    x = (uv_px[:, 0] - intrinsics.cx_px) / intrinsics.fx_px * z
    y = (uv_px[:, 1] - intrinsics.cy_px) / intrinsics.fy_px * z
    p_cam = np.stack([x, y, z], axis=1)
    T = extrinsics.T_world_cam
    return p_cam @ T[:3, :3].T + T[:3, 3]


def depth_image_to_points(
    depth_m: np.ndarray, intrinsics: CameraIntrinsics, extrinsics: CameraExtrinsics
) -> np.ndarray:
    """A depth image (H, W) to world points (H, W, 3); pixels with depth 0 give NaN."""
    h, w = depth_m.shape
    v, u = np.mgrid[0:h, 0:w]
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    pts = deproject_pixels(uv, depth_m.ravel(), intrinsics, extrinsics).reshape(h, w, 3)
    pts[depth_m <= 0] = np.nan
    return pts
