"""The camera images of the view: RGB with detection boxes and grasp rectangles, colour-mapped depth and
the planner's quality map.

Pixel coordinates from a planner (`PlanOutput`, `WorldGrasp.image_rect`) are camera pixels of the
planner's observation or, without one, of the configured camera size (`source_size_px`); they are scaled
to the displayed image. A grasp without an image rectangle (the oracle's) is projected from the world:
a rectangle `opening` wide across the closing direction and `JAW_M` along the fingers, centred on the
TCP target, carried along by the belt from the grasp's time to the image's.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw

from cell.camera import Observation
from cell.grasp import WorldGrasp, gripper_opening_m
from cell.planners.base import Detection, PlanOutput
from cell.waste import CATEGORIES
from perception.camera_geometry import CameraExtrinsics, CameraIntrinsics, project_points

JAW_M = 0.02
"""Finger width along the jaw (m): the short side of a projected grasp rectangle."""
CHOSEN_RGB = (40, 230, 90)
CANDIDATE_RGB = (250, 210, 40)
REFUSED_RGB = (230, 60, 50)
_PALETTE = np.array([[230, 25, 75], [60, 180, 75], [255, 225, 25], [0, 130, 200], [245, 130, 48], [145, 30, 180],
                     [70, 240, 240], [240, 50, 230], [210, 245, 60], [250, 190, 212], [0, 128, 128],
                     [220, 190, 255], [170, 110, 40], [255, 250, 200]], np.uint8)


@dataclass
class CameraImages:
    """What the view shows of the camera at simulated time `time_s` (uint8 RGB images, same size)."""

    time_s: float
    rgb: np.ndarray
    depth: np.ndarray
    quality: np.ndarray | None = None


@functools.lru_cache(maxsize=None)
def _lut(name: str) -> np.ndarray:
    from matplotlib import colormaps

    return (colormaps[name](np.linspace(0.0, 1.0, 256))[:, :3] * 255).astype(np.uint8)


DEPTH_BEYOND_MEDIAN_M = 0.03
"""The depth colours span from the nearest percent of the pixels to this far beyond the median (the belt,
in the cell's view): objects on the belt get the whole colour range, bins and floor saturate."""


def depth_colormap(depth_m: np.ndarray) -> np.ndarray:
    """z-depth (H, W) in metres to RGB (turbo): near is bright red, far dark blue, missing black."""
    valid = depth_m > 0
    out = np.zeros((*depth_m.shape, 3), np.uint8)
    if not valid.any():
        return out
    near, median = np.percentile(depth_m[valid], [1, 50])
    hi = median + DEPTH_BEYOND_MEDIAN_M
    lo = min(near, hi - 0.05)
    t = np.clip((hi - depth_m) / max(hi - lo, 1e-6), 0.0, 1.0)
    out[valid] = _lut("turbo")[(t[valid] * 255).astype(np.uint8)]
    return out


def quality_colormap(quality: np.ndarray, box_px: tuple[float, float, float, float] | None, *,
                     source_size_px: tuple[int, int], display_size_px: tuple[int, int]) -> np.ndarray:
    """A quality map in [0, 1] (viridis) placed on its box of the camera image, at display size; black outside."""
    w, h = display_size_px
    sx, sy = w / source_size_px[0], h / source_size_px[1]
    u0, v0, u1, v1 = box_px if box_px is not None else (-0.5, -0.5, source_size_px[0] - 0.5, source_size_px[1] - 0.5)
    a, b = int(round((u0 + 0.5) * sx)), int(round((v0 + 0.5) * sy))
    c, d = int(round((u1 + 0.5) * sx)), int(round((v1 + 0.5) * sy))
    out = np.zeros((h, w, 3), np.uint8)
    if c <= a or d <= b:
        return out
    q = (np.clip(np.nan_to_num(np.asarray(quality, float)), 0.0, 1.0) * 255).astype(np.uint8)
    tile = Image.fromarray(_lut("viridis")[q]).resize((c - a, d - b), Image.BILINEAR)
    ca, cb, cc, cd = max(a, 0), max(b, 0), min(c, w), min(d, h)
    out[cb:cd, ca:cc] = np.asarray(tile)[cb - b:cd - b, ca - a:cc - a]
    return out


def grasp_world_corners(grasp: WorldGrasp, *, time_s: float, belt_velocity_mps: np.ndarray) -> np.ndarray:
    """(4, 3) world corners (m) of the grasp's footprint at `time_s`, carried by the belt since `grasp.time_s`."""
    closing = np.array([np.sin(grasp.yaw_rad), -np.cos(grasp.yaw_rad), 0.0])
    along = np.array([np.cos(grasp.yaw_rad), np.sin(grasp.yaw_rad), 0.0])
    half_open = 0.5 * gripper_opening_m(grasp.width_m) if np.isfinite(grasp.width_m) else 0.02
    centre = np.asarray(grasp.position_m, float) + np.asarray(belt_velocity_mps, float) * (time_s - grasp.time_s)
    return np.array([centre + sc * half_open * closing + sa * 0.5 * JAW_M * along
                     for sc, sa in ((-1, -1), (1, -1), (1, 1), (-1, 1))])


def image_rect_corners(rect: tuple[float, float, float, float, float]) -> np.ndarray:
    """(4, 2) pixel corners of `(u, v, theta_rad, width_px, jaw_px)` (perception.grasp_rectangle conventions)."""
    u, v, theta, width, jaw = rect
    a = np.array([np.cos(theta), -np.sin(theta)])
    j = np.array([np.sin(theta), np.cos(theta)])
    c = np.array([u, v])
    return np.array([c - a * width / 2 - j * jaw / 2, c + a * width / 2 - j * jaw / 2,
                     c + a * width / 2 + j * jaw / 2, c - a * width / 2 + j * jaw / 2])


def scaled_intrinsics(k: CameraIntrinsics, width_px: int, height_px: int) -> CameraIntrinsics:
    """The same camera imaged at another resolution."""
    sx, sy = width_px / k.width_px, height_px / k.height_px
    return CameraIntrinsics(width_px, height_px, k.fx_px * sx, k.fy_px * sy,
                            (k.cx_px + 0.5) * sx - 0.5, (k.cy_px + 0.5) * sy - 0.5)


def _to_display(uv_px: np.ndarray, source_size_px: tuple[int, int], display_size_px: tuple[int, int]) -> np.ndarray:
    s = np.array([display_size_px[0] / source_size_px[0], display_size_px[1] / source_size_px[1]])
    return (np.asarray(uv_px, float) + 0.5) * s - 0.5


def category_rgb(category: str) -> tuple[int, int, int]:
    i = CATEGORIES.index(category) if category in CATEGORIES else len(CATEGORIES)
    return tuple(int(c) for c in _PALETTE[i % len(_PALETTE)])


@dataclass
class GraspOverlay:
    """What to draw of one planning call on an image taken at `image_time_s`."""

    plan: PlanOutput
    chosen: WorldGrasp | None
    belt_velocity_mps: np.ndarray
    source_size_px: tuple[int, int]
    """The configured camera size, which the planner's pixels refer to when it gave no observation."""


def grasp_polygons(overlay: GraspOverlay, intrinsics: CameraIntrinsics, extrinsics: CameraExtrinsics, *,
                   image_time_s: float, source_size_px: tuple[int, int]) -> list[tuple[np.ndarray, tuple[int, int, int], int]]:
    """(corners (4, 2) in the displayed image's pixels, colour, line width) of every grasp of the plan."""
    display = (intrinsics.width_px, intrinsics.height_px)
    out = []
    for g in overlay.plan.grasps:
        is_chosen = g is overlay.chosen
        if g.image_rect is not None:
            corners = _to_display(image_rect_corners(g.image_rect), source_size_px, display)
        else:
            world = grasp_world_corners(g, time_s=image_time_s, belt_velocity_mps=overlay.belt_velocity_mps)
            corners, z = project_points(world, intrinsics, extrinsics)
            if np.any(z <= 0):
                continue
        if is_chosen:
            out.append((corners, CHOSEN_RGB, 3))
        else:
            out.append((corners, REFUSED_RGB if "no_grasp" in g.info else CANDIDATE_RGB, 1))
    out.sort(key=lambda p: p[2])  # the chosen grasp on top
    return out


def draw_overlays(rgb: np.ndarray, polygons, detections: list[Detection], *, source_size_px: tuple[int, int]) -> np.ndarray:
    """A copy of `rgb` with detection boxes (category colours, label and score) and grasp polygons."""
    img = Image.fromarray(np.ascontiguousarray(rgb))
    draw = ImageDraw.Draw(img)
    display = img.size
    for det in detections:
        (u0, v0), (u1, v1) = _to_display(np.reshape(det.box_px, (2, 2)), source_size_px, display)
        colour = category_rgb(det.category)
        draw.rectangle([u0, v0, u1, v1], outline=colour, width=2)
        draw.text((u0 + 2, max(v0 - 11, 0)), f"{det.category} {det.score:.2f}", fill=colour)
    for corners, colour, width in polygons:
        pts = [tuple(map(float, p)) for p in corners]
        draw.line([*pts, pts[0]], fill=colour, width=width)
        draw.line([pts[0], pts[1]], fill=(255, 255, 255), width=1)  # the opening side's edge, marked
    return np.asarray(img)


def compose_camera_images(frame: Observation, overlay: GraspOverlay | None) -> CameraImages:
    """The view's camera images from a camera frame (at display size) and what a planner found.

    A planner's own observation, when it gave one, replaces `frame`: it shows what the planner saw.
    """
    source = overlay.source_size_px if overlay is not None else None
    if overlay is not None and overlay.plan.observation is not None:
        seen = overlay.plan.observation
        source = (seen.rgb.shape[1], seen.rgb.shape[0])
        size = (frame.rgb.shape[1], frame.rgb.shape[0])
        rgb = np.asarray(Image.fromarray(seen.rgb).resize(size, Image.BILINEAR))
        depth = np.asarray(Image.fromarray(seen.depth_m).resize(size, Image.NEAREST))
        frame = Observation(seen.time_s, rgb, depth, frame.instance_id, frame.category_id,
                            scaled_intrinsics(seen.intrinsics, *size), seen.extrinsics)
    display = (frame.rgb.shape[1], frame.rgb.shape[0])
    quality = None
    rgb = frame.rgb
    if overlay is not None:
        polygons = grasp_polygons(overlay, frame.intrinsics, frame.extrinsics, image_time_s=frame.time_s,
                                  source_size_px=source)
        rgb = draw_overlays(frame.rgb, polygons, overlay.plan.detections, source_size_px=source)
        if overlay.plan.quality_map is not None:
            q = quality_colormap(overlay.plan.quality_map, overlay.plan.quality_map_box_px,
                                 source_size_px=source, display_size_px=display)
            quality = draw_overlays(q, [p for p in polygons if p[2] > 1], [], source_size_px=source)
    return CameraImages(frame.time_s, rgb, depth_colormap(frame.depth_m), quality)
