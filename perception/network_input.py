"""Camera images to the network input, the single path shared by training and inference.

`prepare_network_input` crops a square around a point of interest, resizes it to the network size and
applies `depth_preprocessing.preprocess_depth` / `preprocess_rgb`. The returned `CropTransform` maps
grasps found in the network input back to the camera image; for training, `transform.rectangle_to_crop`
maps labels in.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception import depth_preprocessing
from perception.image_crop import CropTransform, crop_and_resize, crop_and_resize_depth


@dataclass(frozen=True)
class NetworkInput:
    """rgb: float32 (3, S, S) in [-1, 1]; depth: float32 (1, S, S) in [-1, 1]; transform: crop -> camera."""

    rgb: np.ndarray
    depth: np.ndarray
    transform: CropTransform


def prepare_network_input(
    rgb: np.ndarray, depth_m: np.ndarray, *, center_uv: tuple[float, float], crop_px: int, out_px: int = 224,
) -> NetworkInput:
    """Crop, resize and normalise an aligned RGB (uint8 (H, W, 3)) and depth (m, (H, W)) pair."""
    if np.asarray(rgb).shape[:2] != np.asarray(depth_m).shape[:2]:
        raise ValueError(f"rgb {np.asarray(rgb).shape} and depth {np.asarray(depth_m).shape} are not aligned")
    rgb_crop, transform = crop_and_resize(rgb, center_uv=center_uv, crop_px=crop_px, out_px=out_px)
    depth_crop, _ = crop_and_resize_depth(depth_m, center_uv=center_uv, crop_px=crop_px, out_px=out_px)
    return NetworkInput(
        rgb=depth_preprocessing.preprocess_rgb(rgb_crop),
        depth=depth_preprocessing.preprocess_depth(depth_crop)[None],
        transform=transform,
    )
