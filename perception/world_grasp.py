"""Image grasps to top-down grasps in the world (paper Eq. 3), from depth, K and T_world_cam.

A grasp rectangle (camera pixels) becomes:
- `top_point_m`: the point of the object's top surface under the rectangle's centre, in the world. Its
  depth is a robust statistic of the valid depths over the middle of the rectangle (the jaw's extent
  across, the central `TOP_SPAN_FRACTION` of the opening along): the `TOP_PERCENTILE`-th percentile,
  so the rim of a cup counts as its top even though the centre pixel sees the cup's floor;
- `yaw_rad`: the TCP yaw of a top-down grasp whose fingers close along the rectangle's opening axis,
  in the convention of the cell (fingers close along (sin yaw, -cos yaw, 0) in the world);
- `width_m`: the object's width across the closing direction: the opening at the top's depth, less the
  labelling margin, clamped to [0, `max_width_m`].

Pure numpy: the camera may be a simulated or a real one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from perception.camera_geometry import CameraExtrinsics, CameraIntrinsics, deproject_pixels
from perception.grasp_rectangle import GraspRectangle

TOP_PERCENTILE = 10.0
"""Percentile of the depths under a rectangle that counts as the object's top (low = nearest the camera)."""
TOP_SPAN_FRACTION = 0.6
"""Part of the opening, about the centre, whose depths are read (the ends of a rectangle lie beside the object)."""
OPENING_MARGIN_M = 0.010
"""Opening of a labelled rectangle beyond the object's width (the dataset's labelling margin)."""
SAMPLES_PER_AXIS = 9


@dataclass(frozen=True)
class GraspInWorld:
    """A top-down grasp read from an image: metres and radians in the world frame."""

    top_point_m: np.ndarray
    yaw_rad: float
    width_m: float
    depth_m: float
    """Camera z-depth of the top (m)."""
    rectangle: GraspRectangle


def top_depth_m(rect: GraspRectangle, depth_m: np.ndarray) -> float | None:
    """Robust depth (m) of the object's top under `rect`; None when no valid depth lies there."""
    h, w = depth_m.shape
    a = np.linspace(-0.5, 0.5, SAMPLES_PER_AXIS) * TOP_SPAN_FRACTION * rect.width_px
    j = np.linspace(-0.5, 0.5, SAMPLES_PER_AXIS) * rect.jaw_px
    aa, jj = np.meshgrid(a, j)
    uv = (np.asarray(rect.center_uv_px)[None, :] + aa.reshape(-1, 1) * rect.opening_axis_uv[None, :]
          + jj.reshape(-1, 1) * rect.jaw_axis_uv[None, :])
    ui = np.rint(uv[:, 0]).astype(int)
    vi = np.rint(uv[:, 1]).astype(int)
    inside = (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
    d = depth_m[vi[inside], ui[inside]]
    d = d[np.isfinite(d) & (d > 0)]
    if d.size == 0:
        return None
    return float(np.percentile(d, TOP_PERCENTILE))


def yaw_from_image_angle(theta_rad: float, extrinsics: CameraExtrinsics) -> float:
    """TCP yaw (rad, wrapped to [-pi/2, pi/2)) that closes the fingers along an image opening axis theta."""
    d_cam = np.array([math.cos(theta_rad), -math.sin(theta_rad), 0.0])  # (u, v) axis in the optical frame
    d = extrinsics.T_world_cam[:3, :3] @ d_cam
    yaw = math.atan2(d[0], -d[1])  # (sin yaw, -cos yaw) = d
    return (yaw + math.pi / 2) % math.pi - math.pi / 2


def grasp_in_world(rect: GraspRectangle, depth_m: np.ndarray, intrinsics: CameraIntrinsics,
                   extrinsics: CameraExtrinsics, *, max_width_m: float) -> GraspInWorld | None:
    """The world grasp of an image rectangle (camera pixels); None when its depth is missing."""
    z = top_depth_m(rect, np.asarray(depth_m))
    if z is None:
        return None
    top = deproject_pixels(np.array([rect.center_uv_px]), np.array([z]), intrinsics, extrinsics)[0]
    width = rect.width_px * z / intrinsics.fx_px - OPENING_MARGIN_M
    return GraspInWorld(top, yaw_from_image_angle(rect.theta_rad, extrinsics),
                        float(np.clip(width, 0.0, max_width_m)), z, rect)



MIN_OBJECT_HEIGHT_M = 0.005
"""A surface point this far above the background (the empty support's depth) belongs to an object."""
MAX_GAP_M = 0.006
"""Missing depth or background this long inside an object's profile does not end it (noise, holes)."""


def _line_pixels(center_uv_px: np.ndarray, axis_uv: np.ndarray, offsets_m: np.ndarray, pixel_scale_m: float,
                 across_uv: np.ndarray | None, across_m: np.ndarray | None) -> np.ndarray:
    """(N, A, 2) pixel positions at `offsets_m` along `axis_uv` (and `across_m` along `across_uv`)."""
    across = np.zeros(1) if across_m is None else np.asarray(across_m, float)
    across_uv = np.zeros(2) if across_uv is None else np.asarray(across_uv, float)
    return (np.asarray(center_uv_px, float)[None, None, :] + (np.asarray(offsets_m)[:, None, None] * axis_uv[None, None, :]
            + across[None, :, None] * across_uv[None, None, :]) / pixel_scale_m)


def _sample(image: np.ndarray, uv: np.ndarray, fill) -> np.ndarray:
    h, w = image.shape
    ui, vi = np.rint(uv[..., 0]).astype(int), np.rint(uv[..., 1]).astype(int)
    inside = (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
    return np.where(inside, image[vi.clip(0, h - 1), ui.clip(0, w - 1)], fill)


def height_profile_m(center_uv_px: np.ndarray, axis_uv: np.ndarray, offsets_m: np.ndarray, depth_m: np.ndarray,
                     intrinsics: CameraIntrinsics, extrinsics: CameraExtrinsics, *, pixel_scale_m: float,
                     across_uv: np.ndarray | None = None, across_m: np.ndarray | None = None) -> np.ndarray:
    """World z (m) of the surface at `offsets_m` (m) along the image direction `axis_uv` from a pixel, the
    highest over the `across_m` offsets along `across_uv` when given; NaN where no depth is there.
    `pixel_scale_m`: metres per pixel at the depth of interest."""
    uv = _line_pixels(center_uv_px, axis_uv, offsets_m, pixel_scale_m, across_uv, across_m)
    d = _sample(depth_m, uv, 0.0)
    valid = np.isfinite(d) & (d > 0)
    pts = deproject_pixels(uv.reshape(-1, 2), np.where(valid, d, 1.0).reshape(-1), intrinsics, extrinsics)
    z = np.where(valid, pts[:, 2].reshape(valid.shape), -np.inf).max(axis=1)
    return np.where(np.isfinite(z), z, np.nan)


def nearest_depth_profile_m(center_uv_px: np.ndarray, axis_uv: np.ndarray, offsets_m: np.ndarray,
                            depth_m: np.ndarray, *, pixel_scale_m: float, across_uv: np.ndarray | None = None,
                            across_m: np.ndarray | None = None) -> np.ndarray:
    """Camera z-depth (m) nearest the camera at each offset (see `height_profile_m`); NaN where none."""
    uv = _line_pixels(center_uv_px, axis_uv, offsets_m, pixel_scale_m, across_uv, across_m)
    d = _sample(depth_m, uv, 0.0)
    d = np.where(np.isfinite(d) & (d > 0), d, np.inf).min(axis=1)
    return np.where(np.isfinite(d), d, np.nan)


def mask_profile(center_uv_px: np.ndarray, axis_uv: np.ndarray, offsets_m: np.ndarray, mask: np.ndarray, *,
                 pixel_scale_m: float, across_uv: np.ndarray | None = None,
                 across_m: np.ndarray | None = None) -> np.ndarray:
    """Bool (N,): whether a bool image is True at any of the `across_m` points at each offset (see
    `height_profile_m`)."""
    uv = _line_pixels(center_uv_px, axis_uv, offsets_m, pixel_scale_m, across_uv, across_m)
    return _sample(np.asarray(mask, bool), uv, False).any(axis=1)


def object_mask(depth_m: np.ndarray, background_depth_m: np.ndarray) -> np.ndarray:
    """Bool (H, W): pixels whose surface lies at least `MIN_OBJECT_HEIGHT_M` nearer the camera than the
    background (depth of the empty support, e.g. a belt with its rails) at that pixel, with enclosed
    holes filled: the floor seen inside an open tub or a tape roll belongs to the object's outline."""
    d = np.asarray(depth_m)
    valid = np.isfinite(d) & (d > 0)
    above = valid & (np.asarray(background_depth_m) - np.where(valid, d, np.inf) >= MIN_OBJECT_HEIGHT_M)
    return ndimage.binary_fill_holes(above)


def object_extent_m(is_object: np.ndarray, offsets_m: np.ndarray) -> tuple[float, float] | None:
    """(start, end) offsets (m) of the run of object samples about offset 0 (gaps up to `MAX_GAP_M`
    bridged), or None when no object sample lies within 3 samples of it."""
    is_obj = np.asarray(is_object, bool)
    step = float(offsets_m[1] - offsets_m[0])
    c0 = int(np.argmin(np.abs(offsets_m)))
    lo = max(c0 - 3, 0)
    near = np.flatnonzero(is_obj[lo:c0 + 4]) + lo
    if near.size == 0:
        return None
    c = int(near[np.argmin(np.abs(near - c0))])
    max_gap = int(round(MAX_GAP_M / step))
    ends = []
    for direction in (-1, 1):
        i, last, gap = c, c, 0
        while 0 <= i + direction < len(is_obj):
            i += direction
            if is_obj[i]:
                last, gap = i, 0
            else:
                gap += 1
                if gap > max_gap:
                    break
        ends.append(last)
    return float(offsets_m[ends[0]] - step / 2), float(offsets_m[ends[1]] + step / 2)
