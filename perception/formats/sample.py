"""One labelled RGB-D image of a grasp dataset, whatever layout it was read from."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from perception.grasp_rectangle import GraspRectangle


@dataclass(frozen=True)
class GraspSample:
    """A labelled image.

    Attributes:
        image_id: unique id of the image within its dataset (the file stem, e.g. "pcd0100").
        object_key: id of the object shown (for object-wise splits and metrics), None if the layout has none.
        rgb: uint8 (H, W, 3) colour image.
        depth_m: float32 (H, W) depth in metres, aligned with `rgb`; 0 or NaN where missing.
        rectangles: ground-truth grasp rectangles in (u, v) pixels of this image.
        directory: directory the sample was read from.
        ungraspable_mask: bool (H, W), the pixels of objects on which the labeller found no grasp (so a grasp
            there is wrong by the metric); None when the layout does not tell (every layout but the cell's).
        clutter: how the scene's objects lie as its layout records it (the cell's "isolated", "touching" or
            "overlapping"), None when it does not.
    """

    image_id: str
    object_key: str | None
    rgb: np.ndarray
    depth_m: np.ndarray
    rectangles: tuple[GraspRectangle, ...]
    directory: Path
    ungraspable_mask: np.ndarray | None = None
    clutter: str | None = None

    @property
    def shape_hw(self) -> tuple[int, int]:
        return tuple(self.rgb.shape[:2])  # type: ignore[return-value]
