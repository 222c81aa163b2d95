"""Algorithm 2 of CE-GR-NET: detection boxes and pixel-wise grasp maps combined into grasps per object.

For every detected box: the quality map inside the box, pixels above tau, non-maximum suppression
(local maxima at least `min_distance_px` apart), the top-k by quality; at each kept pixel the angle,
width and pixel class are read from the maps. The detector's class is the grasp's primary class and
the pixel class its secondary one, as in the paper. Grasps outside every box are dropped.

Boxes are in camera-image pixels (x0, y0, x1, y1), inclusive; maps are in network-input pixels and
`transform` maps between the two. Returned rectangles are in camera-image pixels.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from perception.grasp_decoding import MIN_DISTANCE_PX, QUALITY_THRESHOLD, PredictedMaps, find_peaks, grasp_at
from perception.grasp_rectangle import GraspRectangle
from perception.image_crop import CropTransform


@dataclass(frozen=True)
class Detection:
    """A detected object: box (x0, y0, x1, y1) in camera pixels, class id 1..13, confidence in [0, 1]."""

    box_xyxy_px: tuple[float, float, float, float]
    category: int
    score: float = 1.0


@dataclass(frozen=True)
class ObjectGrasp:
    """A grasp of one detection: rectangle in camera pixels whose category is the detector's class
    (primary), the class read from the class map at its centre (secondary), and the detection index."""

    rectangle: GraspRectangle
    pixel_category: int
    detection_index: int

    @property
    def category(self) -> int:
        return self.rectangle.category


def box_mask(box_xyxy_px: Sequence[float], transform: CropTransform, side_px: int) -> np.ndarray:
    """Bool (S, S) mask of the network-input pixels whose centres fall in a camera-pixel box."""
    x0, y0, x1, y1 = (float(b) for b in box_xyxy_px)
    (u0, v0), (u1, v1) = transform.to_crop(np.array([[x0, y0], [x1, y1]]))
    cols = np.arange(side_px)
    rows = np.arange(side_px)
    in_u = (cols >= np.ceil(u0 - 1e-9)) & (cols <= np.floor(u1 + 1e-9))
    in_v = (rows >= np.ceil(v0 - 1e-9)) & (rows <= np.floor(v1 + 1e-9))
    return in_v[:, None] & in_u[None, :]


def grasps_in_detections(
    maps: PredictedMaps, transform: CropTransform, detections: Sequence[Detection], *, tau: float = QUALITY_THRESHOLD,
    top_k: int = 3, min_distance_px: int = MIN_DISTANCE_PX, allowed: np.ndarray | None = None,
) -> list[ObjectGrasp]:
    """Algorithm 2: up to `top_k` grasps per detection, best first within each; detections in input order.

    `allowed` (bool, network-input pixels) further limits where grasp centres may be (e.g. on the depth
    foreground: a grasp centred on the belt inside a box grasps nothing)."""
    if top_k < 1:
        raise ValueError(f"top_k must be >= 1, got {top_k}")
    side = maps.quality.shape[0]
    out: list[ObjectGrasp] = []
    for index, det in enumerate(detections):
        mask = box_mask(det.box_xyxy_px, transform, side)
        if allowed is not None:
            mask &= allowed
        if not mask.any():
            continue
        for v, u in find_peaks(maps.quality, min_distance_px=min_distance_px, threshold=tau, max_peaks=top_k,
                               mask=mask):
            crop_rect = grasp_at(maps, int(v), int(u))
            rect = transform.rectangle_to_original(crop_rect).with_(category=int(det.category))
            out.append(ObjectGrasp(rect, crop_rect.category, index))
    return out
