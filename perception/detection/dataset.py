"""Detection data: cell scenes read into an in-memory cache of network inputs, and batch augmentation.

`SceneCache` holds every scene of a part resized once to the network input (uint8, about 0.25 MB a scene
at 320x256; with the height channel of a `height_channel` detector, a fourth channel from depth.tiff) with
its boxes in input pixels, so a training step does no disk or PNG work.
`augment_batch` applies, in torch on a whole batch: horizontal and vertical flips (inside the image
content, so the padding stays at the bottom as at inference), a small random scale and translation,
brightness / contrast / saturation / per-channel colour gains (to survive the cell's randomised lighting)
and a little pixel noise, on the RGB channels only. Boxes follow every geometric change.

Scene index -> directory: `perception.formats.cell_format.find_cell_scenes(root)`, the same sorted list
that `perception.formats.autodetect.LazySamples` indexes (so `dataset_parts` indices apply).
Objects with visible_px < `min_visible_px` become "ignore" boxes (see `DetectorConfig.min_visible_px`).
"""

from __future__ import annotations

import json
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from perception.detection.letterbox import PAD_VALUE, Letterbox, network_input
from perception.exceptions import DatasetError
from perception.formats.cell_format import BOXES_FILE, DEPTH_FILE, RGB_FILE, find_cell_scenes
from perception.formats.image_files import read_depth_tiff, read_rgb_png


@dataclass(frozen=True)
class SceneBoxes:
    """Ground truth of one scene in inclusive camera pixels: boxes (N, 4), category ids 1..13 (N,), visible px (N,)."""

    boxes_xyxy_px: np.ndarray
    categories: np.ndarray
    visible_px: np.ndarray


def read_scene_boxes(scene_dir: str | Path, *, num_classes: int = 13) -> SceneBoxes:
    """The boxes.json of one cell scene, checked (DatasetError names the file and what is wrong)."""
    path = Path(scene_dir) / BOXES_FILE
    if not path.is_file():
        raise DatasetError(path, "no boxes.json in this scene", hint="detection needs scenes made by "
                           "python -m perception.make_dataset")
    try:
        objects = json.loads(path.read_text())["objects"]
        boxes = np.array([o["bbox_xyxy_px"] for o in objects], dtype=np.float32).reshape(-1, 4)
        cats = np.array([o["category_id"] for o in objects], dtype=np.int64)
        vis = np.array([o.get("visible_px", 1 << 30) for o in objects], dtype=np.int64)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise DatasetError(path, f"malformed boxes file: {exc}") from exc
    if len(cats) and (cats.min() < 1 or cats.max() > num_classes):
        raise DatasetError(path, f"category ids must be 1..{num_classes}, got {sorted(set(cats.tolist()))}")
    if len(boxes) and np.any(boxes[:, 2:] < boxes[:, :2]):
        raise DatasetError(path, "a box with x1 < x0 or y1 < y0")
    return SceneBoxes(boxes, cats, vis)


def scene_dirs(root: str | Path) -> list[Path]:
    """Scene directories of a cell dataset root, in the index order of `dataset_parts`."""
    return list(find_cell_scenes(root))


@dataclass
class SceneCache:
    """Network inputs (N, H_in, W_in, 3 or 4) uint8 and, per scene, kept and ignored boxes in input pixels.

    boxes[i]: (n, 4) float32 continuous-edge input-pixel boxes; classes[i]: (n,) 0-based; ignore[i]: (k, 4).
    letterboxes[i]: the resize of scene i; names[i]: its directory name; gt[i]: the camera-pixel ground truth.
    """

    images: np.ndarray
    boxes: list[np.ndarray]
    classes: list[np.ndarray]
    ignore: list[np.ndarray]
    letterboxes: list[Letterbox]
    names: list[str]
    gt: list[SceneBoxes]

    def __len__(self) -> int:
        return len(self.images)


def _load_one(scene_dir: Path, input_wh: tuple[int, int], min_visible_px: int, num_classes: int,
              height_channel: bool):
    rgb = read_rgb_png(scene_dir / RGB_FILE)
    depth = read_depth_tiff(scene_dir / DEPTH_FILE) if height_channel else None
    gt = read_scene_boxes(scene_dir, num_classes=num_classes)
    lb = Letterbox.fit(rgb.shape[1], rgb.shape[0], *input_wh)
    try:
        img = network_input(rgb, lb, depth)
    except ValueError as exc:
        raise DatasetError(scene_dir / DEPTH_FILE, str(exc)) from exc
    keep = gt.visible_px >= min_visible_px
    boxes = lb.boxes_to_input(gt.boxes_xyxy_px)
    return img, boxes[keep], (gt.categories[keep] - 1), boxes[~keep], lb, scene_dir.name, gt


def load_scene_cache(dirs: list[Path], *, input_wh: tuple[int, int], min_visible_px: int, num_classes: int = 13,
                     height_channel: bool = False, what: str = "scenes", progress: bool = True,
                     threads: int = 2) -> SceneCache:
    """Read and resize the scenes `dirs` (rgb.png + boxes.json, and depth.tiff for the height channel) into a
    `SceneCache`."""
    if not dirs:
        raise ValueError(f"no scenes to read for {what}")
    with ThreadPoolExecutor(max_workers=max(1, threads)) as pool:
        items = list(tqdm(pool.map(lambda d: _load_one(d, input_wh, min_visible_px, num_classes, height_channel), dirs),
                          total=len(dirs), desc=f"reading {what}", unit="scene", disable=not progress, leave=False))
    imgs, boxes, classes, ignore, lbs, names, gts = zip(*items)
    return SceneCache(np.stack(imgs), list(boxes), list(classes), list(ignore), list(lbs), list(names), list(gts))


@dataclass(frozen=True)
class Augmentation:
    """Ranges of the training augmentation (probabilities, +- fractions and gain ranges)."""

    flip_lr: float = 0.5
    flip_ud: float = 0.5
    scale: float = 0.2           # scale factor in [1 - scale, 1 + scale]
    translate: float = 0.1       # shift up to this fraction of the input side
    brightness: float = 0.4      # value gain in [1 - b, 1 + b]
    contrast: float = 0.25
    saturation: float = 0.5
    channel_gain: float = 0.1    # per-channel (white balance / hue-like) gain in [1 - g, 1 + g]
    noise_std: float = 0.02      # pixel noise, in [0, 1] units
    min_box_fraction: float = 0.3  # boxes keeping less of their area inside the image are dropped

    @classmethod
    def none(cls) -> "Augmentation":
        return cls(0, 0, 0, 0, 0, 0, 0, 0, 0)


def make_batch(cache: SceneCache, indices: np.ndarray | list[int], rng: np.random.Generator | None = None,
               aug: Augmentation | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(images (B, C, H, W) float in [0, 1], targets (M, 6) = (image, class, cx, cy, w, h), ignore (K, 5)).

    With `rng` and `aug` the batch is augmented (see the module docstring); else returned as cached.
    """
    imgs = torch.from_numpy(cache.images[np.asarray(indices)]).permute(0, 3, 1, 2).float().div_(255.0)
    boxes = [torch.from_numpy(cache.boxes[i]).clone() for i in indices]
    classes = [torch.from_numpy(cache.classes[i]) for i in indices]
    ignore = [torch.from_numpy(cache.ignore[i]).clone() for i in indices]
    if rng is not None and aug is not None:
        imgs, boxes, classes, ignore = _augment(imgs, boxes, classes, ignore,
                                                [cache.letterboxes[i] for i in indices], rng, aug)
    t_rows, i_rows = [], []
    for b, (bx, cl, ig) in enumerate(zip(boxes, classes, ignore)):
        if len(bx):
            cxcywh = torch.stack(((bx[:, 0] + bx[:, 2]) / 2, (bx[:, 1] + bx[:, 3]) / 2, bx[:, 2] - bx[:, 0],
                                  bx[:, 3] - bx[:, 1]), 1)
            t_rows.append(torch.cat((torch.full((len(bx), 1), float(b)), cl[:, None].float(), cxcywh), 1))
        if len(ig):
            i_rows.append(torch.cat((torch.full((len(ig), 1), float(b)), ig), 1))
    targets = torch.cat(t_rows) if t_rows else torch.zeros(0, 6)
    ignores = torch.cat(i_rows) if i_rows else torch.zeros(0, 5)
    return imgs, targets, ignores


def _augment(imgs: torch.Tensor, boxes: list[torch.Tensor], classes: list[torch.Tensor], ignore: list[torch.Tensor],
             lbs: list[Letterbox], rng: np.random.Generator, aug: Augmentation):
    bsz, _, h, w = imgs.shape
    pad = PAD_VALUE / 255.0
    out_boxes, out_classes, out_ignore = [], [], []
    thetas = []
    for b in range(bsz):
        rw, rh = lbs[b].resized_width_px, lbs[b].resized_height_px
        bx, ig = boxes[b], ignore[b]
        if rng.random() < aug.flip_lr:
            imgs[b, :, :rh, :rw] = imgs[b, :, :rh, :rw].flip(-1)
            for t in (bx, ig):
                t[:, [0, 2]] = rw - t[:, [2, 0]]
        if rng.random() < aug.flip_ud:
            imgs[b, :, :rh, :rw] = imgs[b, :, :rh, :rw].flip(-2)
            for t in (bx, ig):
                t[:, [1, 3]] = rh - t[:, [3, 1]]
        s = 1.0 + rng.uniform(-aug.scale, aug.scale)
        tx = rng.uniform(-aug.translate, aug.translate) * w
        ty = rng.uniform(-aug.translate, aug.translate) * h
        # output pixel p comes from input pixel (p - c - t) / s + c, c = input centre
        cx, cy = w / 2, h / 2
        thetas.append([[1 / s, 0, -tx / s * 2 / w], [0, 1 / s, -ty / s * 2 / h]])

        def move(t: torch.Tensor) -> torch.Tensor:
            t = t.clone()
            t[:, [0, 2]] = (t[:, [0, 2]] - cx) * s + cx + tx
            t[:, [1, 3]] = (t[:, [1, 3]] - cy) * s + cy + ty
            return t

        bx_m, ig_m = move(bx), move(ig)
        area = (bx_m[:, 2] - bx_m[:, 0]) * (bx_m[:, 3] - bx_m[:, 1])
        clipped = bx_m.clone()
        clipped[:, [0, 2]] = clipped[:, [0, 2]].clamp(0, w)
        clipped[:, [1, 3]] = clipped[:, [1, 3]].clamp(0, h)
        c_area = (clipped[:, 2] - clipped[:, 0]).clamp(min=0) * (clipped[:, 3] - clipped[:, 1]).clamp(min=0)
        keep = (c_area >= aug.min_box_fraction * area) & ((clipped[:, 2] - clipped[:, 0]) >= 2) & \
               ((clipped[:, 3] - clipped[:, 1]) >= 2)
        # boxes mostly cut off become ignore regions, not background
        ig_all = torch.cat((ig_m, clipped[~keep & (c_area > 0)]))
        out_boxes.append(clipped[keep])
        out_classes.append(classes[b][keep])
        out_ignore.append(ig_all)
    theta = torch.tensor(thetas, dtype=torch.float32)
    if aug.scale or aug.translate:
        grid = F.affine_grid(theta, list(imgs.shape), align_corners=False)
        imgs = F.grid_sample(imgs - pad, grid, mode="bilinear", padding_mode="zeros", align_corners=False) + pad
    imgs, extra = imgs[:, :3], imgs[:, 3:]  # the height channel is geometry, not colour
    # photometric
    def gains(r: float, size=(bsz, 1, 1, 1)) -> torch.Tensor:
        return torch.from_numpy(rng.uniform(1 - r, 1 + r, size=size).astype(np.float32))

    if aug.saturation:
        gray = imgs.mean(1, keepdim=True)
        imgs = gray + (imgs - gray) * gains(aug.saturation)
    if aug.contrast:
        mean = imgs.mean((1, 2, 3), keepdim=True)
        imgs = mean + (imgs - mean) * gains(aug.contrast)
    if aug.brightness:
        imgs = imgs * gains(aug.brightness)
    if aug.channel_gain:
        imgs = imgs * gains(aug.channel_gain, (bsz, 3, 1, 1))
    if aug.noise_std:
        gen = torch.Generator().manual_seed(int(rng.integers(1 << 62)))
        imgs = imgs + torch.randn(imgs.shape, generator=gen) * aug.noise_std
    return torch.cat((imgs.clamp_(0, 1), extra), 1), out_boxes, out_classes, out_ignore
