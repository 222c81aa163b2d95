"""Pixel-wise ground-truth maps from labelled grasp rectangles (the training targets of CE-GR-NET).

For every rectangle, the *filled region* is the centre third of the rectangle along the opening axis
(width_px / 3 wide) with the full jaw size across; pixels whose centres (integer coordinates) lie in it
get:
    quality  = the rectangle's quality (1.0 for labelled ground truth), 0 elsewhere
    cos2     = cos(2 theta), sin2 = sin(2 theta) (theta as in `grasp_rectangle`), 0 elsewhere
    width    = width_to_map(width_px) = clip(width_px / WIDTH_NORMALISER_PX, 0, 1), 0 elsewhere
    class_id = the rectangle's category (uint8); BACKGROUND_CLASS (0) elsewhere; IGNORE_CLASS (255)
               for rectangles of unknown category (-1), to be ignored by the class loss.
Where rectangles overlap, the one of higher quality wins; among equal qualities `overlap` decides:
    "later"     the later rectangle in the list wins (the order the labeller wrote them in);
    "narrowest" the rectangle with the smaller opening wins, then the later one. The labeller's order
                follows world yaw, which the image does not show, so with "later" the short-side and the
                long-side grasp of a box win the box's centre by turns; "narrowest" makes that choice a
                function of what the camera sees.

Maps are built at the resolution the network sees (224 x 224 after `crop_and_resize`), which is the
resolution `WIDTH_NORMALISER_PX` refers to.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from perception.grasp_rectangle import BACKGROUND_CLASS, UNKNOWN_CATEGORY, GraspRectangle
from perception.polygon_raster import convex_polygons_owner, convex_polygons_pixels

#: The one width normaliser (px at the 224 px network input): width map = width_px / this, and back.
#: It is also the largest representable opening W_max; wider grasps are clipped to it.
WIDTH_NORMALISER_PX = 150.0
#: Class-map label of pixels covered by a rectangle whose category is unknown (ignored by the loss).
IGNORE_CLASS = 255
#: Fraction of the opening that the filled region covers, centred on the grasp.
FILLED_FRACTION_OF_WIDTH = 1.0 / 3.0
#: Rules for the owner of a pixel that several rectangles of equal quality cover (see the module doc).
OVERLAP_RULES = ("later", "narrowest")


def width_to_map(width_px: np.ndarray | float) -> np.ndarray | float:
    """Opening in pixels to the normalised width-map value in [0, 1]."""
    return np.clip(np.asarray(width_px, dtype=np.float32) / np.float32(WIDTH_NORMALISER_PX), 0.0, 1.0)


def map_to_width(width_map: np.ndarray | float) -> np.ndarray | float:
    """Normalised width-map value to the opening in pixels (inverse of `width_to_map` below W_max)."""
    return np.asarray(width_map, dtype=np.float32) * np.float32(WIDTH_NORMALISER_PX)


@dataclass(frozen=True)
class GraspMaps:
    """Ground-truth maps of one image, each (H, W).

    quality, cos2, sin2, width: float32; class_id: uint8 (0 background, 1..13 categories, 255 ignore).
    """

    quality: np.ndarray
    cos2: np.ndarray
    sin2: np.ndarray
    width: np.ndarray
    class_id: np.ndarray

    @property
    def shape_hw(self) -> tuple[int, int]:
        return tuple(self.quality.shape)  # type: ignore[return-value]

    def angle_rad(self) -> np.ndarray:
        """Grasp angle (rad, in [-pi/2, pi/2]) decoded from the cos2/sin2 maps: 0.5 * atan2(sin2, cos2)."""
        return 0.5 * np.arctan2(self.sin2, self.cos2)


def filled_region(rect: GraspRectangle) -> GraspRectangle:
    """The rectangle's centre third along the opening axis, full jaw size across."""
    return rect.with_(width_px=rect.width_px * FILLED_FRACTION_OF_WIDTH)


def rectangles_to_maps(rects: Sequence[GraspRectangle], shape_hw: tuple[int, int], *,
                       overlap: str = "later") -> GraspMaps:
    """Rasterise ground-truth rectangles (u, v pixels of an (H, W) image) into `GraspMaps`.

    `overlap` ("later" or "narrowest") picks the owner among overlapping rectangles of equal quality.
    """
    h, w = int(shape_hw[0]), int(shape_hw[1])
    if h <= 0 or w <= 0:
        raise ValueError(f"shape_hw must be positive (H, W), got {shape_hw!r}")
    if overlap not in OVERLAP_RULES:
        raise ValueError(f"overlap must be one of {OVERLAP_RULES}, got {overlap!r}")
    if overlap == "narrowest":  # stable: among equal widths the later still wins
        rects = sorted(rects, key=lambda r: -r.width_px)
    quality = np.zeros((h, w), np.float32)
    cos2 = np.zeros((h, w), np.float32)
    sin2 = np.zeros((h, w), np.float32)
    width = np.zeros((h, w), np.float32)
    class_id = np.full((h, w), BACKGROUND_CLASS, np.uint8)
    order = sorted(range(len(rects)), key=lambda i: rects[i].quality)  # stable: later wins ties
    ranked = [rects[i] for i in order]
    if not ranked:
        return GraspMaps(quality, cos2, sin2, width, class_id)
    owner = convex_polygons_owner(np.stack([filled_region(r).corners() for r in ranked]), (h, w))
    covered = owner >= 0
    winner = owner[covered]
    theta = np.array([r.theta_rad for r in ranked])
    quality[covered] = np.array([r.quality for r in ranked], np.float32)[winner]
    cos2[covered] = np.cos(2.0 * theta).astype(np.float32)[winner]
    sin2[covered] = np.sin(2.0 * theta).astype(np.float32)[winner]
    width[covered] = width_to_map(np.array([r.width_px for r in ranked]))[winner]
    classes = np.array([IGNORE_CLASS if r.category == UNKNOWN_CATEGORY else r.category for r in ranked], np.uint8)
    class_id[covered] = classes[winner]
    return GraspMaps(quality, cos2, sin2, width, class_id)


#: Most labels that `covering_label_maps` keeps per pixel (the first ones in the list; more are rare).
MAX_COVERING_LABELS = 8


@dataclass(frozen=True)
class CoveringLabelMaps:
    """Every label whose filled region covers a pixel, up to K per pixel, each (K, H, W).

    cos2, sin2: float32 cos(2 theta), sin(2 theta) of slot k's label; width: float32 normalised opening
    (`width_to_map`); valid: bool, slot k holds a label. Slots are filled in list order; empty slots are 0.
    """

    cos2: np.ndarray
    sin2: np.ndarray
    width: np.ndarray
    valid: np.ndarray


def covering_label_maps(rects: Sequence[GraspRectangle], shape_hw: tuple[int, int], *,
                        max_labels: int = MAX_COVERING_LABELS) -> CoveringLabelMaps:
    """The angle and opening of every rectangle (quality > 0) whose filled region covers each pixel of an
    (H, W) image, up to `max_labels` per pixel: the targets among which the "nearest" angle target of
    `perception.losses` chooses (any label that covers a pixel is a right answer there)."""
    h, w = int(shape_hw[0]), int(shape_hw[1])
    if h <= 0 or w <= 0:
        raise ValueError(f"shape_hw must be positive (H, W), got {shape_hw!r}")
    if max_labels < 1:
        raise ValueError(f"max_labels must be >= 1, got {max_labels}")
    cos2 = np.zeros((max_labels, h, w), np.float32)
    sin2 = np.zeros((max_labels, h, w), np.float32)
    width = np.zeros((max_labels, h, w), np.float32)
    valid = np.zeros((max_labels, h, w), bool)
    labels = [r for r in rects if r.quality > 0]
    if not labels:
        return CoveringLabelMaps(cos2, sin2, width, valid)
    label, rows, cols = convex_polygons_pixels(np.stack([filled_region(r).corners() for r in labels]), (h, w))
    # Slot of each (label, pixel): how many earlier labels cover the same pixel (a stable sort by pixel
    # keeps the labels' order within a pixel).
    pixel = rows * w + cols
    order = np.argsort(pixel, kind="stable")
    run_start = np.r_[0, np.flatnonzero(np.diff(pixel[order])) + 1]
    slot = np.empty_like(order)
    slot[order] = np.arange(len(order)) - np.repeat(run_start, np.diff(np.r_[run_start, len(order)]))
    keep = slot < max_labels
    label, rows, cols, slot = label[keep], rows[keep], cols[keep], slot[keep]
    theta = np.array([r.theta_rad for r in labels])
    cos2[slot, rows, cols] = np.cos(2.0 * theta)[label]
    sin2[slot, rows, cols] = np.sin(2.0 * theta)[label]
    width[slot, rows, cols] = width_to_map(np.array([r.width_px for r in labels]))[label]
    valid[slot, rows, cols] = True
    return CoveringLabelMaps(cos2, sin2, width, valid)
