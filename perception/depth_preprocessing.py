"""The one depth and RGB preprocessing used both to build training samples and at inference.

GR-ConvNet normalises depth one way in training and another at inference (REFERENCE.md, bug b); here
both paths call `preprocess_depth` and `preprocess_rgb` (through `perception.network_input`).

Depth input: z-depth in metres (H, W), 0 or NaN where missing. Output: float32 (H, W) in [-1, 1]:
    1. missing pixels are filled (`fill_missing_depth`): each takes the value of the nearest valid
       pixel (Euclidean distance transform), then the filled pixels (only those) are replaced by a
       Gaussian-smoothed version of the filled image (sigma FILL_SMOOTHING_SIGMA_PX) so that the fill
       has no staircase edges; valid pixels keep their measured value;
    2. the median of the *valid* pixels is subtracted (so the dominant surface, belt or table, is 0
       and closer objects are negative);
    3. the result is clipped to +-DEPTH_CLIP_M and divided by DEPTH_CLIP_M.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from perception.exceptions import DepthPreprocessingError
from perception.image_crop import crop_and_resize, crop_and_resize_depth  # noqa: F401  (shared crop, re-exported)

#: Half range of the normalised depth, metres: +-0.25 m about the median covers objects up to 25 cm tall.
DEPTH_CLIP_M = 0.25
#: Gaussian sigma (px) of the smoothing applied to filled (formerly missing) pixels.
FILL_SMOOTHING_SIGMA_PX = 1.0
#: RGB normalisation: value / 127.5 - 1 maps 0..255 to [-1, 1], the same range as the depth input.
RGB_SCALE = 127.5
#: Largest median depth (m) taken as metres: a grasp camera is not this far from its scene, so a larger median is
#: depth in millimetres (the raw unit of many RGB-D sensors), which would be clipped into a flat image.
MAX_MEDIAN_DEPTH_M = 20.0


def missing_depth_mask(depth_m: np.ndarray) -> np.ndarray:
    """True where a depth image (m) has no measurement: 0, negative, NaN or infinite."""
    d = np.asarray(depth_m)
    return ~(np.isfinite(d) & (d > 0))


def _fill(d: np.ndarray, missing: np.ndarray) -> np.ndarray:
    if not missing.any():
        return d.copy()
    if missing.all():
        raise DepthPreprocessingError("depth image has no valid pixel (all 0 or NaN): check the sensor or crop")
    iv, iu = ndimage.distance_transform_edt(missing, return_distances=False, return_indices=True)
    nearest = d[iv, iu]
    smoothed = ndimage.gaussian_filter(nearest, sigma=FILL_SMOOTHING_SIGMA_PX, mode="nearest")
    nearest[missing] = smoothed[missing]
    return nearest


def _median(values: np.ndarray) -> float:
    """Median of a 1-D array (np.partition is several times faster than np.median here)."""
    n = values.size
    k = n // 2
    if n % 2:
        return float(np.partition(values, k)[k])
    part = np.partition(values, [k - 1, k])
    return 0.5 * (float(part[k - 1]) + float(part[k]))


def _as_depth_image(depth_m: np.ndarray) -> np.ndarray:
    d = np.asarray(depth_m, dtype=np.float32)
    if d.ndim != 2:
        raise DepthPreprocessingError(f"depth must be an (H, W) image in metres, got shape {d.shape}")
    return d


def fill_missing_depth(depth_m: np.ndarray) -> np.ndarray:
    """Depth (H, W) in metres with every missing pixel filled (see module docstring); float32.

    Raises:
        DepthPreprocessingError: not a 2-D image, or not a single valid pixel.
    """
    d = _as_depth_image(depth_m)
    return _fill(d, missing_depth_mask(d))


def preprocess_depth(depth_m: np.ndarray) -> np.ndarray:
    """Network depth input: filled, median-centred, clipped to +-DEPTH_CLIP_M and scaled to [-1, 1].

    Args:
        depth_m: (H, W) z-depth in metres, 0 or NaN where missing.

    Returns:
        float32 (H, W) in [-1, 1], no NaN.

    Raises:
        DepthPreprocessingError: not a 2-D image, not a single valid pixel, or a median over
            MAX_MEDIAN_DEPTH_M (depth in millimetres).
    """
    d = _as_depth_image(depth_m)
    missing = missing_depth_mask(d)
    filled = _fill(d, missing)
    median_m = np.float32(_median(d[~missing]))
    if median_m > MAX_MEDIAN_DEPTH_M:
        raise DepthPreprocessingError(f"the median depth is {median_m:g}, more than {MAX_MEDIAN_DEPTH_M:g} m: depth "
                                      "must be in metres (divide a depth image in millimetres by 1000)")
    filled -= median_m
    filled *= np.float32(1.0 / DEPTH_CLIP_M)
    return np.clip(filled, -1.0, 1.0, out=filled)


def preprocess_rgb(rgb: np.ndarray) -> np.ndarray:
    """Network RGB input: uint8 (H, W, 3) to float32 (3, H, W) in [-1, 1] (value / 127.5 - 1)."""
    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f"rgb must be a uint8 (H, W, 3) image, got {img.dtype} {img.shape}")
    return (img.astype(np.float32) / np.float32(RGB_SCALE) - 1.0).transpose(2, 0, 1).copy()
