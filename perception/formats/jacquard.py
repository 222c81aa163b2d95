"""The Jacquard dataset layout: read and write.

Files of one sample with stem `<i>_<object>` (usually in a directory named after the object):
    <stem>_RGB.png              RGB image, 1024 x 1024
    <stem>_perfect_depth.tiff   float32 depth in metres, 1024 x 1024
    <stem>_grasps.txt           one grasp per line "x;y;theta_deg;opening;jaw_size" in pixels of the
                                1024 x 1024 image (x right, y down)

Angle sign: Jacquard's theta is measured in the y-down image frame, i.e. positive *clockwise* on screen
(the opening axis is (cos t, sin t) in (x, y)). Ours is positive counter-clockwise on screen, so
    theta_rad = -radians(theta_deg)      and      theta_deg = -degrees(theta_rad).
`opening` is our `width_px` and `jaw_size` our `jaw_px`.

Images of another size are exported to 1024 x 1024 without distortion: padded at the right and bottom
to a square of side S = max(H, W) (RGB by repeating the edge pixels, depth with 0 = missing), then resized by 1024 / S with the pixel
transform of `perception.image_crop`; the grasps are mapped with the same transform. The original size
is recorded in a side file `<stem>_export.json` (not part of the Jacquard layout; other readers ignore
it); `read_jacquard_sample` uses it to map images and grasps back, unless told not to.

The object key of a sample is the name of its directory.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from perception.exceptions import DatasetError, EmptyDatasetError, InvalidGraspError
from perception.formats.image_files import read_depth_tiff, read_rgb_png, write_depth_tiff, write_rgb_png
from perception.formats.sample import GraspSample
from perception.formats.text_files import read_text
from perception.grasp_rectangle import GraspRectangle
from perception.image_crop import CropTransform, crop_square

#: Side of Jacquard images, px.
JACQUARD_SIZE_PX = 1024
RGB_SUFFIX = "_RGB.png"
DEPTH_SUFFIX = "_perfect_depth.tiff"
GRASPS_SUFFIX = "_grasps.txt"
EXPORT_SUFFIX = "_export.json"


def sample_paths(directory: str | Path, stem: str) -> dict[str, Path]:
    """Paths of the files of one sample: keys 'rgb', 'depth', 'grasps', 'export'."""
    d = Path(directory)
    return {"rgb": d / f"{stem}{RGB_SUFFIX}", "depth": d / f"{stem}{DEPTH_SUFFIX}",
            "grasps": d / f"{stem}{GRASPS_SUFFIX}", "export": d / f"{stem}{EXPORT_SUFFIX}"}


# --- grasps -----------------------------------------------------------------------------------------

def read_jacquard_grasps(path: str | Path) -> list[GraspRectangle]:
    """Grasps of a `_grasps.txt` file, in pixels of the file's own (1024 x 1024) image."""
    path = Path(path)
    text = read_text(path, "grasp")
    rects: list[GraspRectangle] = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        fields = line.strip().split(";")
        if len(fields) != 5:
            raise DatasetError(path, f"expected 5 fields 'x;y;theta_deg;opening;jaw_size', found {len(fields)}",
                               line=number)
        try:
            x, y, theta_deg, opening, jaw = (float(f) for f in fields)
        except ValueError as exc:
            raise DatasetError(path, f"not a number in {line.strip()!r}", line=number) from exc
        try:
            rects.append(GraspRectangle((x, y), -math.radians(theta_deg), opening, jaw))
        except InvalidGraspError as exc:
            raise DatasetError(path, f"invalid grasp: {exc}", line=number) from exc
    return rects


def write_jacquard_grasps(path: str | Path, rectangles: Sequence[GraspRectangle]) -> None:
    """Write grasps as a `_grasps.txt` file (pixels of the image they belong to)."""
    lines = [f"{r.u_px:.4f};{r.v_px:.4f};{-math.degrees(r.theta_rad):.6f};{r.width_px:.4f};{r.jaw_px:.4f}"
             for r in rectangles]
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text("\n".join(lines) + ("\n" if lines else ""))


# --- size conversion --------------------------------------------------------------------------------

def export_transform(shape_hw: tuple[int, int]) -> CropTransform:
    """Transform from an (H, W) image to its 1024 x 1024 Jacquard export (pad right/bottom, resize)."""
    side = max(int(shape_hw[0]), int(shape_hw[1]))
    return CropTransform(origin_uv_px=(0, 0), crop_px=side, out_px=JACQUARD_SIZE_PX)


def _depth_missing_as_nan(depth_m: np.ndarray) -> np.ndarray:
    d = np.asarray(depth_m, dtype=np.float32)
    return np.where(np.isfinite(d) & (d > 0), d, np.nan).astype(np.float32)


def _to_size(image: np.ndarray, *, origin_side: int, out_side: int) -> np.ndarray:
    out, _ = crop_square(image, origin_uv_px=(0, 0), crop_px=origin_side, out_px=out_side)
    return out


# --- samples ----------------------------------------------------------------------------------------

def write_jacquard_sample(
    directory: str | Path, stem: str, *, rgb: np.ndarray, depth_m: np.ndarray, rectangles: Sequence[GraspRectangle],
) -> dict[str, Path]:
    """Write one sample in the Jacquard layout, converted to 1024 x 1024 if needed; returns the paths.

    Missing depth (0 or NaN) is written as 0.
    """
    rgb = np.asarray(rgb)
    depth = _depth_missing_as_nan(depth_m)
    if rgb.shape[:2] != depth.shape:
        raise ValueError(f"rgb {rgb.shape} and depth {depth.shape} are not aligned")
    paths = sample_paths(directory, stem)
    h, w = depth.shape
    transform = export_transform((h, w))
    if (h, w) != (JACQUARD_SIZE_PX, JACQUARD_SIZE_PX):
        side = transform.crop_px
        # Edge-replicated RGB padding keeps the border pixels from blending with black when resized.
        rgb = np.pad(rgb, ((0, side - h), (0, side - w), (0, 0)), mode="edge")
        rgb = _to_size(rgb, origin_side=side, out_side=JACQUARD_SIZE_PX)
        depth = _to_size(depth, origin_side=transform.crop_px, out_side=JACQUARD_SIZE_PX)
        rectangles = [transform.rectangle_to_crop(r) for r in rectangles]
        paths["export"].parent.mkdir(parents=True, exist_ok=True)
        paths["export"].write_text(json.dumps({"original_hw": [h, w], "square_px": transform.crop_px,
                                               "jacquard_px": JACQUARD_SIZE_PX}, indent=1))
    elif paths["export"].exists():
        paths["export"].unlink()
    write_rgb_png(paths["rgb"], rgb)
    write_depth_tiff(paths["depth"], np.nan_to_num(depth, nan=0.0))
    write_jacquard_grasps(paths["grasps"], rectangles)
    return {k: p for k, p in paths.items() if p.exists()}


def _read_export_record(path: Path) -> tuple[int, int, int] | None:
    if not path.is_file():
        return None
    try:
        record = json.loads(path.read_text())
        h, w = (int(x) for x in record["original_hw"])
        side = int(record["square_px"])
        if int(record["jacquard_px"]) != JACQUARD_SIZE_PX or side != max(h, w) or min(h, w) < 1:
            raise ValueError("inconsistent sizes")
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DatasetError(path, f"corrupt export record: {exc}") from exc
    return h, w, side


def read_jacquard_sample(
    directory: str | Path, stem: str, *, object_key: str | None = None, restore_original_size: bool = True,
) -> GraspSample:
    """One Jacquard sample; the object key defaults to the directory name.

    With an export record beside it (written by `write_jacquard_sample` for a non-1024 image) and
    `restore_original_size`, images and grasps are mapped back to the original size.
    """
    directory = Path(directory)
    paths = sample_paths(directory, stem)
    rgb = read_rgb_png(paths["rgb"])
    depth = read_depth_tiff(paths["depth"])
    if depth.shape != rgb.shape[:2]:
        raise DatasetError(paths["depth"], f"depth is {depth.shape[::-1]} px, RGB is {rgb.shape[1::-1]} px")
    rects = read_jacquard_grasps(paths["grasps"])
    record = _read_export_record(paths["export"]) if restore_original_size else None
    if record is not None:
        h, w, side = record
        if rgb.shape[:2] != (JACQUARD_SIZE_PX, JACQUARD_SIZE_PX):
            raise DatasetError(paths["rgb"], f"export record says {JACQUARD_SIZE_PX} px, image is {rgb.shape[1::-1]}")
        transform = export_transform((h, w))
        rgb = _to_size(rgb, origin_side=JACQUARD_SIZE_PX, out_side=side)[:h, :w].copy()
        depth = np.nan_to_num(_to_size(_depth_missing_as_nan(depth), origin_side=JACQUARD_SIZE_PX, out_side=side)[:h, :w],
                              nan=0.0).astype(np.float32)
        rects = [transform.rectangle_to_original(r) for r in rects]
    return GraspSample(image_id=stem, object_key=object_key if object_key is not None else directory.name,
                       rgb=rgb, depth_m=depth, rectangles=tuple(rects), directory=directory)


def find_jacquard_samples(root: str | Path) -> list[tuple[Path, str]]:
    """(directory, stem) of every `<stem>_grasps.txt` under `root`, sorted by path.

    Raises:
        DatasetError: `root` is not a directory.
        EmptyDatasetError: no Jacquard grasp file under `root`.
    """
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(root, "Jacquard dataset root is not a directory")
    found = sorted(root.rglob(f"*{GRASPS_SUFFIX}"))
    if not found:
        raise EmptyDatasetError(root, "no Jacquard sample found",
                                hint=f"expected <stem>{GRASPS_SUFFIX} files with <stem>{RGB_SUFFIX} and "
                                     f"<stem>{DEPTH_SUFFIX} beside them")
    return [(p.parent, p.name[:-len(GRASPS_SUFFIX)]) for p in found]


def iter_jacquard(root: str | Path, *, restore_original_size: bool = True) -> Iterator[GraspSample]:
    """Every Jacquard sample under `root`, in sorted path order (see `find_jacquard_samples`)."""
    for directory, stem in find_jacquard_samples(root):
        yield read_jacquard_sample(directory, stem, restore_original_size=restore_original_size)
