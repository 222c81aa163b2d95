"""Square crop and resize of images, with the pixel transform that maps grasps back to the original.

Pixel centres are at integer coordinates (u right, v down). A crop of `crop_px` pixels starting at the
integer pixel `origin_uv_px` and resized to `out_px` pixels maps a point as

    uv_out = (uv_in - origin + 0.5) * scale - 0.5,    scale = out_px / crop_px

(the pixel-area convention of PIL's resampling, which is what `resize_image` uses). The same functions
are used when building training samples and at inference, so a grasp found in the network input maps
back to the camera image exactly as a label was mapped in.

Float images may hold NaN for missing values: resampling is then normalised by the valid weight, and an
output pixel with less than half valid weight is NaN. Parts of the crop outside the image are NaN for
float images and 0 for integer images.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from PIL import Image

from perception.grasp_rectangle import GraspRectangle

Interpolation = Literal["bilinear", "nearest"]
_PIL_RESAMPLE = {"bilinear": Image.Resampling.BILINEAR, "nearest": Image.Resampling.NEAREST}
#: Smallest fraction of valid (non-NaN) resampling weight for a float output pixel to be valid.
MIN_VALID_WEIGHT = 0.5


@dataclass(frozen=True)
class CropTransform:
    """Maps pixels between an original image and its square crop-and-resize (see module docstring)."""

    origin_uv_px: tuple[int, int]
    crop_px: int
    out_px: int

    @property
    def scale(self) -> float:
        """Output pixels per original pixel."""
        return self.out_px / self.crop_px

    @property
    def offset_uv_px(self) -> np.ndarray:
        """Offset (2,) in output pixels: uv_out = uv_in * scale + offset."""
        return (0.5 - np.asarray(self.origin_uv_px, dtype=float)) * self.scale - 0.5

    def to_crop(self, uv_px: np.ndarray) -> np.ndarray:
        """Original-image (u, v) pixels (..., 2) to crop pixels."""
        return np.asarray(uv_px, dtype=float) * self.scale + self.offset_uv_px

    def to_original(self, uv_px: np.ndarray) -> np.ndarray:
        """Crop (u, v) pixels (..., 2) to original-image pixels."""
        return (np.asarray(uv_px, dtype=float) - self.offset_uv_px) / self.scale

    def width_to_original(self, width_px: float) -> float:
        """A length in crop pixels to original pixels."""
        return float(width_px) / self.scale

    def width_to_crop(self, width_px: float) -> float:
        """A length in original pixels to crop pixels."""
        return float(width_px) * self.scale

    def rectangle_to_crop(self, rect: GraspRectangle) -> GraspRectangle:
        """A grasp rectangle of the original image in crop pixels (theta is unchanged)."""
        return rect.scaled(self.scale, offset_uv_px=tuple(self.offset_uv_px))

    def rectangle_to_original(self, rect: GraspRectangle) -> GraspRectangle:
        """A grasp rectangle of the crop in original-image pixels (theta is unchanged)."""
        inv = 1.0 / self.scale
        return rect.scaled(inv, offset_uv_px=tuple(-self.offset_uv_px * inv))


def _resize_channel(channel: np.ndarray, out_hw: tuple[int, int], interpolation: Interpolation) -> np.ndarray:
    size_wh = (int(out_hw[1]), int(out_hw[0]))
    channel = np.ascontiguousarray(channel)
    resample = _PIL_RESAMPLE[interpolation]
    if channel.dtype == np.uint8:
        return np.asarray(Image.fromarray(channel).resize(size_wh, resample))
    x = channel.astype(np.float32, copy=False)
    valid = np.isfinite(x)
    if interpolation == "nearest" or valid.all():
        return np.asarray(Image.fromarray(np.where(valid, x, np.nan).astype(np.float32))
                          .resize(size_wh, resample), dtype=np.float32)
    num = np.asarray(Image.fromarray(np.where(valid, x, 0.0).astype(np.float32)).resize(size_wh, resample))
    den = np.asarray(Image.fromarray(valid.astype(np.float32)).resize(size_wh, resample))
    with np.errstate(invalid="ignore", divide="ignore"):
        out = num / den
    out[~(den >= MIN_VALID_WEIGHT)] = np.nan
    return out.astype(np.float32)


def resize_image(image: np.ndarray, out_hw: tuple[int, int], *, interpolation: Interpolation = "bilinear") -> np.ndarray:
    """Resize an (H, W) or (H, W, C) uint8 or float image to `out_hw` (float images come back float32)."""
    img = np.asarray(image)
    if img.dtype != np.uint8 and not np.issubdtype(img.dtype, np.floating):
        raise TypeError(f"images must be uint8 or float, got {img.dtype}")
    if tuple(img.shape[:2]) == tuple(out_hw):
        return img.copy() if img.dtype == np.uint8 else img.astype(np.float32)
    if img.ndim == 2:
        return _resize_channel(img, out_hw, interpolation)
    if img.ndim == 3 and img.dtype == np.uint8 and img.shape[2] == 3:
        return np.asarray(Image.fromarray(np.ascontiguousarray(img)).resize((int(out_hw[1]), int(out_hw[0])),
                                                                  _PIL_RESAMPLE[interpolation]))
    if img.ndim == 3:
        return np.stack([_resize_channel(img[..., c], out_hw, interpolation) for c in range(img.shape[2])], axis=-1)
    raise ValueError(f"images must be (H, W) or (H, W, C), got shape {img.shape}")


def crop_square(
    image: np.ndarray, *, origin_uv_px: tuple[int, int], crop_px: int, out_px: int,
    interpolation: Interpolation = "bilinear",
) -> tuple[np.ndarray, CropTransform]:
    """The `crop_px` square starting at integer pixel `origin_uv_px`, resized to `out_px`, and its transform."""
    img = np.asarray(image)
    if crop_px < 1 or out_px < 1:
        raise ValueError(f"crop_px and out_px must be >= 1, got {crop_px}, {out_px}")
    u0, v0 = int(origin_uv_px[0]), int(origin_uv_px[1])
    h, w = img.shape[:2]
    fill = 0 if img.dtype == np.uint8 else np.nan
    out_dtype = np.uint8 if img.dtype == np.uint8 else np.float32
    crop = np.full((crop_px, crop_px) + img.shape[2:], fill, dtype=out_dtype)
    su0, su1 = max(u0, 0), min(u0 + crop_px, w)
    sv0, sv1 = max(v0, 0), min(v0 + crop_px, h)
    if su1 > su0 and sv1 > sv0:
        crop[sv0 - v0:sv1 - v0, su0 - u0:su1 - u0] = img[sv0:sv1, su0:su1]
    out = resize_image(crop, (out_px, out_px), interpolation=interpolation)
    return out, CropTransform((u0, v0), int(crop_px), int(out_px))


def crop_and_resize(
    image: np.ndarray, *, center_uv: tuple[float, float], crop_px: int, out_px: int = 224,
    interpolation: Interpolation = "bilinear",
) -> tuple[np.ndarray, CropTransform]:
    """A `crop_px` square centred (to the nearest pixel) on `center_uv` (u, v px), resized to `out_px`.

    Returns the resized crop and the `CropTransform` that maps its pixels back to `image`
    (`to_original`, `width_to_original`, `rectangle_to_original`).
    """
    u0 = int(round(float(center_uv[0]) - (crop_px - 1) / 2.0))
    v0 = int(round(float(center_uv[1]) - (crop_px - 1) / 2.0))
    return crop_square(image, origin_uv_px=(u0, v0), crop_px=crop_px, out_px=out_px, interpolation=interpolation)


def crop_and_resize_depth(
    depth_m: np.ndarray, *, center_uv: tuple[float, float], crop_px: int, out_px: int = 224,
) -> tuple[np.ndarray, CropTransform]:
    """`crop_and_resize` of a depth image (m) whose missing pixels are 0 or NaN; missing comes back NaN."""
    d = np.asarray(depth_m, dtype=np.float32)
    d = np.where(np.isfinite(d) & (d > 0), d, np.nan).astype(np.float32)
    return crop_and_resize(d, center_uv=center_uv, crop_px=crop_px, out_px=out_px, interpolation="bilinear")
