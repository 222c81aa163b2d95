"""The Cornell grasping dataset layout: read and write.

Files of one sample with stem `pcdXXXX` (any sub-directory of the dataset root, e.g. `01/`..`10/`):
    pcdXXXXr.png      RGB image (640 x 480 in the original data)
    pcdXXXXd.tiff     float32 depth in metres (the usual pre-computed form, made from the point cloud)
    pcdXXXXcpos.txt   positive grasp rectangles: 4 lines "x y" (u, v pixels, floats) per rectangle;
                      a rectangle with a NaN coordinate is skipped on read
    pcdXXXX.txt       the point cloud (optional): a PCD-like ASCII header, then data lines of 5 tokens
                      "x y z rgb index" (millimetres, packed colour, pixel index = v * W + u)

Corner order: the edge from the rectangle's first to its second point runs along the gripper opening
axis (as read by GR-ConvNet and GG-CNN); `GraspRectangle.from_corners` / `corners()` use that order.

Depth from the point cloud (`pointcloud_to_depth`) follows the reference implementations: the value at a
pixel is the Euclidean range sqrt(x^2 + y^2 + z^2) / 1000 (mm to m) of its point, which is independent of
the cloud's axis convention, and pixels without a point (or with range 0) are inpainted with
`depth_preprocessing.fill_missing_depth`. Note that this is range, not z-depth: off the optical axis it
is larger by the factor sqrt(1 + ((u - cx)/fx)^2 + ((v - cy)/fy)^2).
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from perception.camera_geometry import CameraIntrinsics
from perception.depth_preprocessing import fill_missing_depth
from perception.exceptions import DatasetError, EmptyDatasetError, InvalidGraspError
from perception.formats.image_files import read_depth_tiff, read_rgb_png, write_depth_tiff, write_rgb_png
from perception.formats.sample import GraspSample
from perception.formats.text_files import read_text
from perception.grasp_rectangle import GraspRectangle

RGB_SUFFIX = "r.png"
DEPTH_SUFFIX = "d.tiff"
RECTANGLES_SUFFIX = "cpos.txt"
POINTCLOUD_SUFFIX = ".txt"
_STEM_PATTERN = re.compile(r"pcd\d+")
_POINTCLOUD_FIELDS = ["x", "y", "z", "rgb", "index"]


def sample_paths(directory: str | Path, stem: str) -> dict[str, Path]:
    """Paths of the files of one sample: keys 'rgb', 'depth', 'rectangles', 'pointcloud'."""
    d = Path(directory)
    return {"rgb": d / f"{stem}{RGB_SUFFIX}", "depth": d / f"{stem}{DEPTH_SUFFIX}",
            "rectangles": d / f"{stem}{RECTANGLES_SUFFIX}", "pointcloud": d / f"{stem}{POINTCLOUD_SUFFIX}"}


# --- rectangles -------------------------------------------------------------------------------------

def read_cornell_rectangles(path: str | Path) -> list[GraspRectangle]:
    """Grasp rectangles of a `cpos.txt` file (4 lines "x y" each); NaN rectangles are skipped.

    Degenerate rectangles (zero opening or jaw size) are skipped with a warning naming the file and line.
    """
    path = Path(path)
    text = read_text(path, "grasp rectangle")
    points: list[tuple[int, float, float]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        tokens = line.split()
        if not tokens:
            continue
        if len(tokens) != 2:
            raise DatasetError(path, f"expected 2 numbers 'x y', found {len(tokens)} tokens", line=number)
        try:
            points.append((number, float(tokens[0]), float(tokens[1])))
        except ValueError as exc:
            raise DatasetError(path, f"not a number in {line.strip()!r}", line=number) from exc
    if len(points) % 4:
        raise DatasetError(path, f"{len(points)} corner lines is not a multiple of 4 (4 corners per rectangle)")
    rects: list[GraspRectangle] = []
    for k in range(0, len(points), 4):
        corners = np.array([[x, y] for _, x, y in points[k:k + 4]])
        if np.isnan(corners).any():
            continue
        try:
            rects.append(GraspRectangle.from_corners(corners))
        except InvalidGraspError as exc:
            warnings.warn(f"{path}, line {points[k][0]}: skipped rectangle: {exc}", stacklevel=2)
    return rects


def write_cornell_rectangles(path: str | Path, rectangles: Sequence[GraspRectangle]) -> None:
    """Write rectangles as a `cpos.txt` file: their `corners()`, one "x y" line each."""
    lines = [f"{u:.6f} {v:.6f}" for rect in rectangles for u, v in rect.corners()]
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text("\n".join(lines) + ("\n" if lines else ""))


# --- point cloud ------------------------------------------------------------------------------------

def write_cornell_pointcloud(
    path: str | Path, depth_m: np.ndarray, intrinsics: CameraIntrinsics, rgb: np.ndarray | None = None
) -> None:
    """Write a z-depth image (m) as a Cornell point cloud text file.

    Points are in the camera optical frame (x right, y down, z forward) in millimetres, one per pixel
    with valid depth; `index` = v * W + u; `rgb` is the packed integer r * 65536 + g * 256 + b (0 if no
    colour image is given).
    """
    d = np.asarray(depth_m, dtype=np.float64)
    h, w = d.shape
    if (intrinsics.height_px, intrinsics.width_px) != (h, w):
        raise ValueError(f"intrinsics are for {intrinsics.width_px}x{intrinsics.height_px}, depth is {w}x{h}")
    v, u = np.nonzero(np.isfinite(d) & (d > 0))
    z_mm = d[v, u] * 1000.0
    x_mm = (u - intrinsics.cx_px) / intrinsics.fx_px * z_mm
    y_mm = (v - intrinsics.cy_px) / intrinsics.fy_px * z_mm
    if rgb is None:
        packed = np.zeros(len(u))
    else:
        c = np.asarray(rgb, dtype=np.int64)[v, u]
        packed = (c[:, 0] << 16 | c[:, 1] << 8 | c[:, 2]).astype(np.float64)
    index = v * w + u
    n = len(u)
    header = ("# .PCD v.7 - Point Cloud Data file format\n"
              "FIELDS x y z rgb index\nSIZE 4 4 4 4 4\nTYPE F F F F U\nCOUNT 1 1 1 1 1\n"
              f"WIDTH {n}\nHEIGHT 1\nPOINTS {n}\nDATA ascii\n")
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as f:
        f.write(header)
        np.savetxt(f, np.column_stack([x_mm, y_mm, z_mm, packed, index]), fmt=["%.6f", "%.6f", "%.6f", "%.0f", "%d"])


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def pointcloud_to_depth(path: str | Path, shape_hw: tuple[int, int], *, inpaint: bool = True) -> np.ndarray:
    """Depth (m, float32 (H, W)) of a Cornell point cloud: range / 1000 at each point's pixel index.

    Pixels without a point are 0, or inpainted when `inpaint` (the reference behaviour).
    """
    path = Path(path)
    h, w = int(shape_hw[0]), int(shape_hw[1])
    lines = read_text(path, "point cloud").splitlines()
    start = 0
    for number, line in enumerate(lines):
        tokens = line.split()
        if tokens and _is_number(tokens[0]):
            break  # first data line
        start = number + 1
        if tokens and tokens[0] == "FIELDS" and tokens[1:] != _POINTCLOUD_FIELDS:
            raise DatasetError(path, f"FIELDS {' '.join(tokens[1:])!r}, expected 'x y z rgb index'", line=number + 1)
        if tokens and tokens[0] == "DATA" and tokens[1:] != ["ascii"]:
            raise DatasetError(path, f"only 'DATA ascii' point clouds are supported, found {line.strip()!r}",
                               line=number + 1)
    rows: list[list[str]] = []
    for number, line in enumerate(lines[start:], start=start + 1):
        tokens = line.split()
        if not tokens:
            continue
        if len(tokens) != 5:
            raise DatasetError(path, f"point line has {len(tokens)} tokens, expected 5 'x y z rgb index'", line=number)
        rows.append(tokens)
    if not rows:
        raise DatasetError(path, "point cloud holds no point")
    try:
        data = np.array(rows, dtype=np.float64)
    except ValueError as exc:
        bad = next(i for i, r in enumerate(rows) if not all(_is_number(t) for t in r))
        raise DatasetError(path, f"not a number in point line {' '.join(rows[bad])!r}") from exc
    index = data[:, 4]
    if np.any(index != np.round(index)) or index.min() < 0 or index.max() >= h * w:
        raise DatasetError(path, f"pixel index outside 0..{h * w - 1} of a {w}x{h} image",
                           hint="pass the shape of the matching RGB image")
    depth = np.zeros(h * w, dtype=np.float32)
    depth[index.astype(np.int64)] = np.sqrt(np.sum(data[:, :3] ** 2, axis=1)) / 1000.0
    depth = depth.reshape(h, w)
    if inpaint and (depth > 0).any():
        depth = fill_missing_depth(depth)
    return depth


# --- samples ----------------------------------------------------------------------------------------

def read_cornell_sample(directory: str | Path, stem: str) -> GraspSample:
    """One Cornell sample. Depth comes from `d.tiff`, or from the point cloud when there is no TIFF."""
    paths = sample_paths(directory, stem)
    rgb = read_rgb_png(paths["rgb"])
    if paths["depth"].is_file():
        depth = read_depth_tiff(paths["depth"])
        if depth.shape != rgb.shape[:2]:
            raise DatasetError(paths["depth"], f"depth is {depth.shape[::-1]} px, RGB is {rgb.shape[1::-1]} px")
    elif paths["pointcloud"].is_file():
        depth = pointcloud_to_depth(paths["pointcloud"], rgb.shape[:2])
    else:
        raise DatasetError(paths["depth"], "missing depth TIFF", hint=f"and no point cloud {paths['pointcloud'].name}")
    rects = read_cornell_rectangles(paths["rectangles"])
    return GraspSample(image_id=stem, object_key=None, rgb=rgb, depth_m=depth, rectangles=tuple(rects),
                       directory=Path(directory))


def find_cornell_samples(root: str | Path) -> list[tuple[Path, str]]:
    """(directory, stem) of every `pcdXXXXcpos.txt` under `root`, sorted by path.

    Raises:
        DatasetError: `root` is not a directory.
        EmptyDatasetError: no Cornell rectangle file under `root`.
    """
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(root, "Cornell dataset root is not a directory")
    found = sorted(p for p in root.rglob(f"pcd*{RECTANGLES_SUFFIX}")
                   if _STEM_PATTERN.fullmatch(p.name[:-len(RECTANGLES_SUFFIX)]))
    if not found:
        raise EmptyDatasetError(root, "no Cornell sample found",
                                hint=f"expected pcdXXXX{RECTANGLES_SUFFIX} files with pcdXXXX{RGB_SUFFIX} "
                                     f"and pcdXXXX{DEPTH_SUFFIX} beside them")
    return [(p.parent, p.name[:-len(RECTANGLES_SUFFIX)]) for p in found]


def iter_cornell(root: str | Path) -> Iterator[GraspSample]:
    """Every Cornell sample under `root`, in sorted path order (see `find_cornell_samples`)."""
    for directory, stem in find_cornell_samples(root):
        yield read_cornell_sample(directory, stem)


def write_cornell_sample(
    directory: str | Path, stem: str, *, rgb: np.ndarray, depth_m: np.ndarray,
    rectangles: Sequence[GraspRectangle], intrinsics: CameraIntrinsics | None = None,
) -> dict[str, Path]:
    """Write one sample in the Cornell layout; with `intrinsics`, also its point cloud text file.

    `depth_m` is z-depth in metres, written unchanged (float32) to `d.tiff`. Returns the written paths.
    """
    if not _STEM_PATTERN.fullmatch(stem):
        raise ValueError(f"Cornell stems look like 'pcd0100', got {stem!r}")
    rgb = np.asarray(rgb)
    depth = np.asarray(depth_m, dtype=np.float32)
    if rgb.shape[:2] != depth.shape:
        raise ValueError(f"rgb {rgb.shape} and depth {depth.shape} are not aligned")
    paths = sample_paths(directory, stem)
    write_rgb_png(paths["rgb"], rgb)
    write_depth_tiff(paths["depth"], depth)
    write_cornell_rectangles(paths["rectangles"], rectangles)
    written = {k: paths[k] for k in ("rgb", "depth", "rectangles")}
    if intrinsics is not None:
        write_cornell_pointcloud(paths["pointcloud"], depth, intrinsics, rgb)
        written["pointcloud"] = paths["pointcloud"]
    return written


def range_to_z_depth(range_m: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """Convert a per-pixel range image (m, as `pointcloud_to_depth` gives) to z-depth (m)."""
    h, w = np.asarray(range_m).shape
    v, u = np.mgrid[0:h, 0:w]
    ray = np.sqrt(1.0 + ((u - intrinsics.cx_px) / intrinsics.fx_px) ** 2 + ((v - intrinsics.cy_px) / intrinsics.fy_px) ** 2)
    return (np.asarray(range_m, dtype=np.float64) / ray).astype(np.float32)


__all__ = [
    "find_cornell_samples", "iter_cornell", "pointcloud_to_depth", "range_to_z_depth", "read_cornell_rectangles",
    "read_cornell_sample", "sample_paths", "write_cornell_pointcloud", "write_cornell_rectangles",
    "write_cornell_sample",
]
