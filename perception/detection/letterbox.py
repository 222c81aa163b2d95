"""Camera image <-> network input geometry: one scale to fit the input, padding at the right and bottom.

A 640x480 camera image becomes 320x240 pixels at the top left of a 320x256 input (scale 0.5, 16 rows of
padding). Any image size works: scale = min(input_w / w, input_h / h).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from PIL import Image

#: Grey value of the padding (as YOLOv5), in every channel.
PAD_VALUE = 114
#: Height above the belt (m) that the height channel's 255 stands for (1.2 mm per level).
HEIGHT_RANGE_M = 0.30


@dataclass(frozen=True)
class Letterbox:
    """Geometry of one resize: `scale` (input px per camera px) and the resized size inside the input."""

    scale: float
    resized_width_px: int
    resized_height_px: int
    input_width_px: int
    input_height_px: int

    @classmethod
    def fit(cls, width_px: int, height_px: int, input_width_px: int, input_height_px: int) -> "Letterbox":
        if width_px < 1 or height_px < 1:
            raise ValueError(f"image size must be positive, got {width_px}x{height_px}")
        scale = min(input_width_px / width_px, input_height_px / height_px)
        rw = min(input_width_px, max(1, round(width_px * scale)))
        rh = min(input_height_px, max(1, round(height_px * scale)))
        return cls(scale, rw, rh, input_width_px, input_height_px)

    def boxes_to_input(self, boxes_inclusive_px: np.ndarray) -> np.ndarray:
        """Inclusive camera-pixel boxes (N, 4) -> continuous-edge input-pixel boxes (x1 + 1, y1 + 1 edges)."""
        b = np.asarray(boxes_inclusive_px, dtype=np.float32).reshape(-1, 4).copy()
        b[:, 2:] += 1.0
        return b * self.scale

    def boxes_to_camera(self, boxes_input_px: np.ndarray) -> np.ndarray:
        """Continuous-edge input-pixel boxes (N, 4) -> inclusive camera-pixel boxes (inverse of `boxes_to_input`)."""
        b = np.asarray(boxes_input_px, dtype=np.float64).reshape(-1, 4) / self.scale
        b[:, 2:] -= 1.0
        return b


def height_above_belt_uint8(depth_m: np.ndarray) -> np.ndarray:
    """(H, W) uint8 height above the belt: 255 * (belt depth - depth) / HEIGHT_RANGE_M, clipped to [0, 255].

    The belt's depth is the median of the valid pixels (the belt fills most of the view whatever the camera
    pose); missing pixels (0 or NaN) read as height 0.
    """
    d = np.asarray(depth_m, dtype=np.float32)
    if d.ndim != 2:
        raise ValueError(f"expected an (H, W) depth image in metres, got shape {d.shape}")
    valid = np.isfinite(d) & (d > 0)
    if not valid.any():
        return np.zeros(d.shape, dtype=np.uint8)
    belt_m = float(np.median(d[valid]))
    h = belt_m - d  # float32, in place from here on
    h /= HEIGHT_RANGE_M
    h[~valid] = 0.0
    np.clip(h, 0.0, 1.0, out=h)
    h *= 255.0
    return np.round(h).astype(np.uint8)


def network_input(rgb: np.ndarray, lb: Letterbox, depth_m: np.ndarray | None = None) -> np.ndarray:
    """(H_in, W_in, 3) uint8 from `rgb`, or (H_in, W_in, 4) with the height channel of `depth_m` (aligned
    with `rgb`), each channel resized and padded as by `resize_to_input`."""
    image = resize_to_input(rgb, lb)
    if depth_m is None:
        return image
    if np.shape(depth_m) != rgb.shape[:2]:
        raise ValueError(f"depth {np.shape(depth_m)} is not aligned with the RGB image {rgb.shape[:2]}")
    height = height_above_belt_uint8(depth_m)
    small = np.asarray(Image.fromarray(height).resize((lb.resized_width_px, lb.resized_height_px), Image.BILINEAR))
    channel = np.full((lb.input_height_px, lb.input_width_px, 1), PAD_VALUE, dtype=np.uint8)
    channel[: lb.resized_height_px, : lb.resized_width_px, 0] = small
    return np.concatenate([image, channel], axis=2)


def resize_to_input(rgb: np.ndarray, lb: Letterbox) -> np.ndarray:
    """(H_in, W_in, 3) uint8: `rgb` (H, W, 3) uint8 resized (bilinear, antialiased) and padded with PAD_VALUE."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3) uint8 RGB image, got {rgb.shape} {rgb.dtype}")
    if (rgb.shape[1], rgb.shape[0]) == (lb.resized_width_px, lb.resized_height_px):
        small = rgb
    else:
        small = np.asarray(Image.fromarray(rgb).resize((lb.resized_width_px, lb.resized_height_px), Image.BILINEAR))
    out = np.full((lb.input_height_px, lb.input_width_px, 3), PAD_VALUE, dtype=np.uint8)
    out[: lb.resized_height_px, : lb.resized_width_px] = small
    return out
