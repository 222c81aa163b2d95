"""Reading and writing the image files of the dataset layouts: RGB PNG and float32 TIFF depth (metres).

Depth TIFFs are single-channel 32-bit float (PIL mode 'F'); they round-trip float32 values, NaN
included, bit for bit.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, UnidentifiedImageError

from perception.exceptions import DatasetError


def _open_image(path: Path, what: str) -> Image.Image:
    if not path.is_file():
        raise DatasetError(path, f"missing {what} file")
    try:
        image = Image.open(path)
        image.load()
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError) as exc:
        raise DatasetError(path, f"corrupt or unreadable {what} file: {exc}") from exc
    return image


def read_rgb_png(path: str | Path) -> np.ndarray:
    """An RGB image as uint8 (H, W, 3); grey or RGBA images are converted to RGB."""
    image = _open_image(Path(path), "RGB image")
    return np.asarray(image.convert("RGB"), dtype=np.uint8).copy()


def write_rgb_png(path: str | Path, rgb: np.ndarray) -> None:
    """Write a uint8 (H, W, 3) RGB image as PNG."""
    arr = np.asarray(rgb)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] != 3:
        raise ValueError(f"rgb must be uint8 (H, W, 3), got {arr.dtype} {arr.shape}")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.ascontiguousarray(arr)).save(path, format="PNG")


def read_depth_tiff(path: str | Path) -> np.ndarray:
    """A float32 (H, W) depth image in metres from a single-channel 32-bit float TIFF."""
    path = Path(path)
    image = _open_image(path, "depth TIFF")
    if image.mode != "F":
        raise DatasetError(path, f"depth TIFF has mode {image.mode!r}, expected 32-bit float metres (mode 'F')")
    return np.asarray(image, dtype=np.float32).copy()


def write_depth_tiff(path: str | Path, depth_m: np.ndarray) -> None:
    """Write an (H, W) depth image in metres as a single-channel float32 TIFF (lossless)."""
    arr = np.asarray(depth_m)
    if arr.ndim != 2 or not np.issubdtype(arr.dtype, np.floating):
        raise ValueError(f"depth must be a float (H, W) image in metres, got {arr.dtype} {arr.shape}")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.ascontiguousarray(arr, dtype=np.float32)).save(path, format="TIFF")
