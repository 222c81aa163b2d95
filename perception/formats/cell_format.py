"""The project's own "cell" dataset layout (scenes rendered by the simulated cell): read and write.

One directory per scene, `scene_XXXXX/` (any depth below the dataset root), holding
    rgb.png        RGB image, uint8
    depth.tiff     float32 z-depth in metres (0 or NaN where missing)
    grasps.txt     one grasp rectangle per line "u v theta_rad width_px jaw_px category" (pixels of this
                   image, theta as in `perception.grasp_rectangle`: opening axis from +u, counter-clockwise
                   on screen; category 0..13, or -1 when unknown); blank lines and lines starting with '#'
                   are ignored
    boxes.json     detection boxes (not read here: the grasp sample does not need them)
    instances.png  instance segmentation, uint16 (0 background, else the object's id in scene.json)
    scene.json     scene metadata (optional for this reader)

Only rgb.png, depth.tiff and grasps.txt are required to read a grasp sample. When instances.png and
scene.json's "objects" (each with its "id" and its number of "rectangles") are there too, the sample's
`ungraspable_mask` marks the pixels of the objects without a single label (`ungraspable_mask`).

Object key (for object-wise splits): every scene of the cell holds its own procedurally generated objects,
so no object appears in two scenes and grouping by object is grouping by scene. The object key is
therefore the scene id (the directory name), unless `scene.json` holds a string "object_key" (written by
`write_cell_sample` when a sample converted from another layout carries one, e.g. a Jacquard object name).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
from PIL import Image

from perception.exceptions import DatasetError, EmptyDatasetError, InvalidGraspError
from perception.formats.image_files import read_depth_tiff, read_rgb_png, write_depth_tiff, write_rgb_png
from perception.formats.sample import GraspSample
from perception.formats.text_files import read_text
from perception.grasp_rectangle import GraspRectangle

RGB_FILE = "rgb.png"
DEPTH_FILE = "depth.tiff"
GRASPS_FILE = "grasps.txt"
BOXES_FILE = "boxes.json"
INSTANCES_FILE = "instances.png"
SCENE_FILE = "scene.json"
SCENE_PATTERN = re.compile(r"scene_\d+")


def scene_dir_name(index: int) -> str:
    """Directory name of scene `index`: 'scene_00012'."""
    return f"scene_{int(index):05d}"


def sample_paths(scene_dir: str | Path) -> dict[str, Path]:
    """Paths of the files of one scene: keys 'rgb', 'depth', 'grasps', 'boxes', 'instances', 'scene'."""
    d = Path(scene_dir)
    return {"rgb": d / RGB_FILE, "depth": d / DEPTH_FILE, "grasps": d / GRASPS_FILE, "boxes": d / BOXES_FILE,
            "instances": d / INSTANCES_FILE, "scene": d / SCENE_FILE}


def read_cell_grasps(path: str | Path) -> list[GraspRectangle]:
    """Grasp rectangles of a `grasps.txt` file ("u v theta_rad width_px jaw_px category" per line)."""
    path = Path(path)
    text = read_text(path, "grasp")
    rects: list[GraspRectangle] = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        tokens = stripped.split()
        if len(tokens) != 6:
            raise DatasetError(path, f"expected 6 fields 'u v theta_rad width_px jaw_px category', "
                                     f"found {len(tokens)}", line=number)
        try:
            u, v, theta, width, jaw = (float(t) for t in tokens[:5])
            category_f = float(tokens[5])
        except ValueError as exc:
            raise DatasetError(path, f"not a number in {stripped!r}", line=number) from exc
        if category_f != math.floor(category_f):
            raise DatasetError(path, f"category must be an integer, got {tokens[5]!r}", line=number)
        try:
            rects.append(GraspRectangle((u, v), theta, width, jaw, category=int(category_f)))
        except InvalidGraspError as exc:
            raise DatasetError(path, f"invalid grasp: {exc}", line=number) from exc
    return rects


def write_cell_grasps(path: str | Path, rectangles: Sequence[GraspRectangle]) -> None:
    """Write rectangles as a `grasps.txt` file."""
    lines = [f"{r.u_px:.6f} {r.v_px:.6f} {r.theta_rad:.9f} {r.width_px:.6f} {r.jaw_px:.6f} {r.category:d}"
             for r in rectangles]
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text("\n".join(lines) + ("\n" if lines else ""))


def read_scene_record(path: Path) -> dict:
    """A scene's scene.json as a dict ({} where there is none); DatasetError where it is corrupt."""
    if not path.is_file():
        return {}
    try:
        record = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise DatasetError(path, f"corrupt scene record: {exc}") from exc
    if not isinstance(record, dict):
        raise DatasetError(path, f"scene record must be a JSON object, got {type(record).__name__}")
    return record


def record_text(record: dict, key: str) -> str | None:
    """`record[key]` where it is a non-empty string, else None."""
    value = record.get(key)
    return value if isinstance(value, str) and value else None


def ungraspable_mask(instances: np.ndarray, objects: Sequence[dict]) -> np.ndarray:
    """bool (H, W): the pixels of `instances` (uint16 ids) that belong to objects with no rectangle."""
    ids = [int(o["id"]) for o in objects if int(o.get("rectangles", 0)) == 0]
    return np.isin(instances, np.asarray(ids, dtype=np.int64)) if ids else np.zeros(instances.shape, dtype=bool)


def _read_ungraspable_mask(paths: dict[str, Path], record: dict, shape_hw: tuple[int, int]) -> np.ndarray | None:
    objects = record.get("objects")
    if not paths["instances"].is_file() or not isinstance(objects, list):
        return None
    try:
        instances = np.asarray(Image.open(paths["instances"]))
        mask = ungraspable_mask(instances, objects)
    except (OSError, KeyError, TypeError, ValueError) as exc:
        raise DatasetError(paths["instances"], f"unreadable instance mask or scene objects: {exc}") from exc
    if mask.shape != tuple(shape_hw):
        raise DatasetError(paths["instances"], f"instances are {mask.shape[::-1]} px, RGB is {shape_hw[::-1]} px")
    return mask


def read_cell_sample(scene_dir: str | Path) -> GraspSample:
    """One scene of the cell layout as a `GraspSample` (image_id = directory name; object key: module doc)."""
    scene_dir = Path(scene_dir)
    paths = sample_paths(scene_dir)
    rgb = read_rgb_png(paths["rgb"])
    depth = read_depth_tiff(paths["depth"])
    if depth.shape != rgb.shape[:2]:
        raise DatasetError(paths["depth"], f"depth is {depth.shape[::-1]} px, RGB is {rgb.shape[1::-1]} px")
    rects = read_cell_grasps(paths["grasps"])
    record = read_scene_record(paths["scene"])
    return GraspSample(image_id=scene_dir.name, object_key=record_text(record, "object_key") or scene_dir.name,
                       rgb=rgb, depth_m=depth,
                       rectangles=tuple(rects), directory=scene_dir,
                       ungraspable_mask=_read_ungraspable_mask(paths, record, rgb.shape[:2]),
                       clutter=record_text(record, "clutter"))


def find_cell_scenes(root: str | Path) -> list[Path]:
    """Every `scene_XXXXX/` directory holding a `grasps.txt` under `root` (root itself included), sorted.

    Raises:
        DatasetError: `root` is not a directory.
        EmptyDatasetError: no scene under `root`.
    """
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(root, "cell dataset root is not a directory")
    candidates = [root / GRASPS_FILE] if (root / GRASPS_FILE).is_file() else []
    candidates += list(root.rglob(f"scene_*/{GRASPS_FILE}"))
    found = sorted({p.parent for p in candidates if SCENE_PATTERN.fullmatch(p.parent.name)})
    if not found:
        raise EmptyDatasetError(root, "no cell scene found",
                                hint=f"expected scene_XXXXX/ directories with {RGB_FILE}, {DEPTH_FILE} and {GRASPS_FILE}")
    return found


def iter_cell(root: str | Path) -> Iterator[GraspSample]:
    """Every scene under `root` as a `GraspSample`, in sorted path order."""
    for scene_dir in find_cell_scenes(root):
        yield read_cell_sample(scene_dir)


def write_cell_sample(
    scene_dir: str | Path, *, rgb: np.ndarray, depth_m: np.ndarray, rectangles: Sequence[GraspRectangle],
    object_key: str | None = None, scene_record: dict | None = None,
) -> dict[str, Path]:
    """Write one scene in the cell layout (rgb.png, depth.tiff, grasps.txt, scene.json); returns the paths.

    `scene.json` holds `scene_record` (default {}) plus "object_key" when given. boxes.json and
    instances.png belong to the simulator's export and are not written here.
    """
    scene_dir = Path(scene_dir)
    if not SCENE_PATTERN.fullmatch(scene_dir.name):
        raise ValueError(f"cell scene directories look like 'scene_00012', got {scene_dir.name!r}")
    rgb = np.asarray(rgb)
    depth = np.asarray(depth_m, dtype=np.float32)
    if rgb.shape[:2] != depth.shape:
        raise ValueError(f"rgb {rgb.shape} and depth {depth.shape} are not aligned")
    paths = sample_paths(scene_dir)
    write_rgb_png(paths["rgb"], rgb)
    write_depth_tiff(paths["depth"], depth)
    write_cell_grasps(paths["grasps"], rectangles)
    record = dict(scene_record or {})
    if object_key is not None:
        record["object_key"] = str(object_key)
    paths["scene"].write_text(json.dumps(record, indent=1, sort_keys=True))
    return {k: paths[k] for k in ("rgb", "depth", "grasps", "scene")}


__all__ = [
    "find_cell_scenes", "iter_cell", "read_cell_grasps", "read_cell_sample", "sample_paths", "scene_dir_name",
    "ungraspable_mask",
    "write_cell_grasps", "write_cell_sample",
]
