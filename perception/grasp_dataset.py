"""A torch `Dataset` of network inputs and ground-truth maps from labelled RGB-D samples.

One item, for a `GraspSample`:
    1. crop centre: the image centre (`crop_center="image"`, the default, which is what inference without
       a detection box has) or the mean of the grasp centres (`crop_center="grasps"`, as GR-ConvNet does
       for Cornell; it uses the labels and so is not available at inference). Crop side `crop_px`
       (default: the image's shorter side), resized to `out_px` (224);
    2. training only (`train=True`), with a generator seeded by (seed, epoch, index):
         horizontal flip (u -> W - 1 - u, theta -> -theta) of the whole image, crop centre included;
         rotation of the whole image about the crop centre by an arbitrary angle in +-max_rotation_rad
         (counter-clockwise on screen, theta -> theta + angle);
         zoom: the crop side is divided by a factor in [zoom_min, zoom_max] (> 1 zooms in);
         colour jitter of the RGB only (brightness, contrast, saturation), never the depth;
       images are transformed in the camera image (bilinear RGB, nearest depth; outside the image:
       black RGB, missing depth) and the rectangles with the same geometry, so the maps rebuilt from
       them are exactly aligned with the image;
    3. the network input comes from `perception.network_input.prepare_network_input`, the function
       inference uses (same crop, same `preprocess_rgb` / `preprocess_depth`); rectangles are mapped
       into the crop with its `CropTransform.rectangle_to_crop` and rasterised by
       `grasp_maps.rectangles_to_maps` at out_px x out_px (width normalised by WIDTH_NORMALISER_PX),
       with its `overlap` rule (`label_overlap`, default "later").
Validation (`train=False`) applies no augmentation at all (REFERENCE.md section 2, bug c).

Item (a dict): "input" float32 (4, S, S) = RGB (3) then depth (1), each in [-1, 1]; "rgb" (3, S, S);
"depth" (1, S, S); "targets" dict of float32 (S, S) "quality", "cos2", "sin2", "width" and int64 (S, S)
"class_id" (0 background, 1..13, 255 ignore) and float32 (S, S) "ungraspable" (1 on the pixels of objects
without labels, where the quality target is 0, from the sample's `ungraspable_mask` moved with the same
geometry as the depth; all 0 when the sample has no mask); "rectangles": the GraspRectangles in crop pixels;
"transform": the CropTransform (crop -> camera image of the *augmented* image); "image_id"; "clutter" (the
sample's, or None); "index".
`collate_grasp_batch` stacks tensors and keeps rectangles, transforms, ids and clutter levels as lists.

Determinism: `set_epoch(epoch)` chooses the augmentation of an epoch; an item's augmentation depends
only on (seed, epoch, index), not on worker processes or access order. `make_data_loader` also seeds
the shuffling with (seed, epoch), so the same seed gives the same batches.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from PIL import Image
from torch.utils.data import DataLoader, Dataset

from perception.exceptions import EmptyDatasetError
from perception.formats.sample import GraspSample
from perception.grasp_maps import OVERLAP_RULES, covering_label_maps, rectangles_to_maps
from perception.grasp_rectangle import GraspRectangle
from perception.image_crop import crop_and_resize
from perception.network_input import prepare_network_input

#: Side of the network input, px.
NETWORK_INPUT_PX = 224


@dataclass(frozen=True)
class AugmentationConfig:
    """Training augmentation ranges; set a range to its neutral value to switch that part off."""

    max_rotation_rad: float = math.pi
    zoom_min: float = 1.0
    zoom_max: float = 1.25
    flip_probability: float = 0.5
    brightness: float = 0.2   # factor in [1 - b, 1 + b]
    contrast: float = 0.2     # factor in [1 - c, 1 + c]
    saturation: float = 0.2   # factor in [1 - s, 1 + s]

    def __post_init__(self) -> None:
        if not 0 < self.zoom_min <= self.zoom_max:
            raise ValueError(f"need 0 < zoom_min <= zoom_max, got {self.zoom_min}, {self.zoom_max}")
        if not 0.0 <= self.flip_probability <= 1.0:
            raise ValueError(f"flip_probability must be in [0, 1], got {self.flip_probability}")
        for name in ("max_rotation_rad", "brightness", "contrast", "saturation"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")


#: No geometric or colour change (for tests and ablations; `train=False` skips augmentation anyway).
NO_AUGMENTATION = AugmentationConfig(max_rotation_rad=0.0, zoom_min=1.0, zoom_max=1.0, flip_probability=0.0,
                                     brightness=0.0, contrast=0.0, saturation=0.0)


@dataclass(frozen=True)
class Augmentation:
    """One drawn augmentation: flip, then rotation about the crop centre, then zoom; then colour factors."""

    flip: bool = False
    rotation_rad: float = 0.0
    zoom: float = 1.0
    brightness: float = 1.0
    contrast: float = 1.0
    saturation: float = 1.0

    @classmethod
    def draw(cls, config: AugmentationConfig, rng: np.random.Generator) -> "Augmentation":
        # Always draw every value, so that switching one part off does not change the others.
        flip = bool(rng.random() < config.flip_probability)
        rotation = float(rng.uniform(-config.max_rotation_rad, config.max_rotation_rad))
        zoom = float(rng.uniform(config.zoom_min, config.zoom_max))
        b, c, s = (float(rng.uniform(1.0 - r, 1.0 + r)) for r in (config.brightness, config.contrast, config.saturation))
        return cls(flip, rotation, zoom, b, c, s)


# --- geometry -----------------------------------------------------------------------------------------

def _rotation_uv(angle_rad: float) -> np.ndarray:
    """(2, 2) matrix turning (u, v) vectors counter-clockwise on screen (v down) by `angle_rad`."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, s], [-s, c]])


def flip_rectangle(rect: GraspRectangle, width_px: int) -> GraspRectangle:
    """A rectangle of an image of `width_px` columns after a horizontal flip (u -> W - 1 - u)."""
    return rect.with_(center_uv_px=(width_px - 1 - rect.u_px, rect.v_px), theta_rad=-rect.theta_rad)


def rotate_rectangle(rect: GraspRectangle, center_uv_px: np.ndarray, angle_rad: float) -> GraspRectangle:
    """A rectangle after the image is turned counter-clockwise on screen by `angle_rad` about `center_uv_px`."""
    c = np.asarray(center_uv_px, dtype=float)
    p = c + _rotation_uv(angle_rad) @ (np.asarray(rect.center_uv_px) - c)
    return rect.with_(center_uv_px=(float(p[0]), float(p[1])), theta_rad=rect.theta_rad + angle_rad)


def rotate_image(image: np.ndarray, center_uv_px: np.ndarray, angle_rad: float, *, order: int) -> np.ndarray:
    """An (H, W) or (H, W, 3) image turned counter-clockwise on screen by `angle_rad` about `center_uv_px`.

    Same geometry as `rotate_rectangle`. Outside the source: 0 for uint8, NaN for float images.
    `order` 1 is bilinear, 0 nearest. Uses PIL's affine warp (about 5x faster than scipy.ndimage here).
    """
    img = np.asarray(image)
    if order not in (0, 1):
        raise ValueError(f"order must be 0 (nearest) or 1 (bilinear), got {order}")
    cos, sin = math.cos(angle_rad), math.sin(angle_rad)
    # An output pixel p' samples the input at c + A (p' - c), A = R(-angle) in (u, v).
    a = np.array([[cos, -sin], [sin, cos]])
    c = np.asarray(center_uv_px, dtype=float)
    # PIL works in continuous coordinates with pixel centres at +0.5.
    offset = c - a @ c + 0.5 - a @ np.array([0.5, 0.5])
    coefficients = (a[0, 0], a[0, 1], offset[0], a[1, 0], a[1, 1], offset[1])
    resample = Image.Resampling.BILINEAR if order == 1 else Image.Resampling.NEAREST
    size = (img.shape[1], img.shape[0])
    if img.dtype == np.uint8:
        fill = 0 if img.ndim == 2 else (0,) * img.shape[2]
        warped = Image.fromarray(np.ascontiguousarray(img)).transform(
            size, Image.Transform.AFFINE, coefficients, resample=resample, fillcolor=fill)
        return np.asarray(warped).copy()
    if img.ndim != 2:
        return np.stack([rotate_image(img[..., k], center_uv_px, angle_rad, order=order)
                         for k in range(img.shape[2])], axis=-1)
    warped = Image.fromarray(np.ascontiguousarray(img, dtype=np.float32), mode="F").transform(
        size, Image.Transform.AFFINE, coefficients, resample=resample, fillcolor=float("nan"))
    return np.asarray(warped, dtype=np.float32).copy()


_LUMA = np.array([0.299, 0.587, 0.114])


def channel_means(rgb: np.ndarray) -> np.ndarray:
    """(3,) float64 mean of each channel of an (H, W, 3) uint8 image, exact (integer sums)."""
    columns = rgb.reshape(rgb.shape[0], -1).sum(axis=0, dtype=np.uint32)  # H * 255 fits in 32 bits
    return columns.reshape(-1, 3).sum(axis=0, dtype=np.int64) / (rgb.shape[0] * rgb.shape[1])


def jitter_colour(rgb: np.ndarray, aug: Augmentation) -> np.ndarray:
    """uint8 RGB after brightness, contrast (about the mean grey) and saturation factors.

    Brightness b, contrast c about the image's mean grey m and saturation s toward each pixel's grey
    compose to one affine map per pixel, y = c b (s I + (1 - s) 1 luma^T) x + (1 - c) b m, applied
    channel by channel in float32 (a 640 x 480 frame in about 10 ms).
    """
    if aug.brightness == 1.0 and aug.contrast == 1.0 and aug.saturation == 1.0:
        return rgb
    b, c, s = aug.brightness, aug.contrast, aug.saturation
    a = c * b * (s * np.eye(3) + (1.0 - s) * np.outer(np.ones(3), _LUMA))
    offset = np.float32((1.0 - c) * b * float(channel_means(rgb) @ _LUMA))
    x = [rgb[..., k].astype(np.float32) for k in range(3)]
    out = np.empty(rgb.shape, np.uint8)
    for k in range(3):
        y = x[0] * np.float32(a[k, 0])
        y += x[1] * np.float32(a[k, 1])
        y += x[2] * np.float32(a[k, 2])
        y += offset
        out[..., k] = np.clip(np.rint(y, out=y), 0, 255, out=y)
    return out


def crop_center_of(sample: GraspSample, mode: str) -> tuple[float, float]:
    """Crop centre (u, v) px: image centre ((W-1)/2, (H-1)/2) or mean of the grasp centres (see module doc)."""
    h, w = sample.shape_hw
    if mode == "image" or (mode == "grasps" and not sample.rectangles):
        return ((w - 1) / 2.0, (h - 1) / 2.0)
    if mode == "grasps":
        c = np.mean([r.center_uv_px for r in sample.rectangles], axis=0)
        return (float(c[0]), float(c[1]))
    raise ValueError(f"crop_center must be 'image' or 'grasps', got {mode!r}")


def augment_sample(
    rgb: np.ndarray, depth_m: np.ndarray, rectangles: Sequence[GraspRectangle], center_uv: tuple[float, float],
    crop_px: int, aug: Augmentation, mask: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, list[GraspRectangle], tuple[float, float], int, np.ndarray | None]:
    """Apply `aug` to the camera images and rectangles; returns (rgb, depth, rectangles, centre, crop side,
    mask). A bool (H, W) `mask` moves as the depth does (nearest; outside the image: False); None stays None."""
    h, w = depth_m.shape
    rects = list(rectangles)
    center = np.asarray(center_uv, dtype=float)
    mask_u8 = None if mask is None else np.asarray(mask, dtype=np.uint8)
    if aug.flip:
        rgb, depth_m = rgb[:, ::-1].copy(), depth_m[:, ::-1].copy()
        mask_u8 = None if mask_u8 is None else mask_u8[:, ::-1].copy()
        rects = [flip_rectangle(r, w) for r in rects]
        center = np.array([w - 1 - center[0], center[1]])
    if aug.rotation_rad != 0.0:
        rgb = rotate_image(rgb, center, aug.rotation_rad, order=1)
        depth = np.where(np.isfinite(depth_m) & (depth_m > 0), depth_m, np.nan).astype(np.float32)
        depth_m = rotate_image(depth, center, aug.rotation_rad, order=0)
        mask_u8 = None if mask_u8 is None else rotate_image(mask_u8, center, aug.rotation_rad, order=0)
        rects = [rotate_rectangle(r, center, aug.rotation_rad) for r in rects]
    crop = max(1, int(round(crop_px / aug.zoom)))
    rgb = jitter_colour(rgb, aug)
    return rgb, depth_m, rects, (float(center[0]), float(center[1])), crop, None if mask_u8 is None else mask_u8 > 0


# --- the dataset --------------------------------------------------------------------------------------

class GraspDataset(Dataset):
    """Network inputs and ground-truth maps of `samples` (see the module docstring).

    Args:
        samples: the labelled images (e.g. `autodetect.load_samples(root)`, indexed by a split).
        train: apply augmentation (training only; evaluation must use False).
        seed: seed of the augmentation generator.
        out_px: network input side.
        crop_px: crop side in camera pixels before resizing; None = the shorter image side.
        crop_center: "image" or "grasps".
        augmentation: ranges of the training augmentation.
        label_overlap: owner of pixels that overlapping labels share ("later" or "narrowest"; see
            `perception.grasp_maps`). Only the maps change; the rectangles the metric uses do not.
        covering_labels: also give every label that covers each pixel (targets "covering_cos2",
            "covering_sin2", "covering_width" float32 and "covering_valid" bool, each (K, S, S); see
            `grasp_maps.covering_label_maps`), for the "nearest" angle target of `perception.losses`.
    """

    def __init__(
        self, samples: Sequence[GraspSample], *, train: bool, seed: int = 0, out_px: int = NETWORK_INPUT_PX,
        crop_px: int | None = None, crop_center: str = "image", augmentation: AugmentationConfig = AugmentationConfig(),
        label_overlap: str = "later", covering_labels: bool = False,
    ) -> None:
        if len(samples) == 0:
            raise EmptyDatasetError("GraspDataset", "no sample given (an empty list of samples)",
                                    hint="check the dataset root and that the split part is not empty")
        if crop_center not in ("image", "grasps"):
            raise ValueError(f"crop_center must be 'image' or 'grasps', got {crop_center!r}")
        if label_overlap not in OVERLAP_RULES:
            raise ValueError(f"label_overlap must be one of {OVERLAP_RULES}, got {label_overlap!r}")
        self.samples = samples
        self.train = bool(train)
        self.seed = int(seed)
        self.out_px = int(out_px)
        self.crop_px = crop_px
        self.crop_center = crop_center
        self.augmentation = augmentation
        self.label_overlap = label_overlap
        self.covering_labels = bool(covering_labels)
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        """Choose the augmentation of `epoch` (call before each training epoch)."""
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.samples)

    def augmentation_for(self, index: int) -> Augmentation:
        """The augmentation of item `index` in the current epoch (none when not training)."""
        if not self.train:
            return Augmentation()
        rng = np.random.default_rng([self.seed, self.epoch, int(index)])
        return Augmentation.draw(self.augmentation, rng)

    def __getitem__(self, index: int) -> dict:
        if not 0 <= index < len(self.samples):
            raise IndexError(f"index {index} outside 0..{len(self.samples) - 1}")
        sample = self.samples[index]
        crop_px = self.crop_px if self.crop_px is not None else min(sample.shape_hw)
        center = crop_center_of(sample, self.crop_center)
        rgb, depth, rects = sample.rgb, sample.depth_m, list(sample.rectangles)
        mask = sample.ungraspable_mask
        if self.train:
            rgb, depth, rects, center, crop_px, mask = augment_sample(rgb, depth, rects, center, crop_px,
                                                                      self.augmentation_for(index), mask)
        net = prepare_network_input(rgb, depth, center_uv=center, crop_px=crop_px, out_px=self.out_px)
        crop_rects = [net.transform.rectangle_to_crop(r) for r in rects]
        maps = rectangles_to_maps(crop_rects, (self.out_px, self.out_px), overlap=self.label_overlap)
        if mask is None:
            ungraspable = np.zeros((self.out_px, self.out_px), dtype=np.float32)
        else:
            mask_crop, _ = crop_and_resize(mask.astype(np.uint8), center_uv=center, crop_px=crop_px,
                                           out_px=self.out_px, interpolation="nearest")
            ungraspable = ((mask_crop > 0) & (maps.quality == 0)).astype(np.float32)
        rgb_t = torch.from_numpy(np.ascontiguousarray(net.rgb))
        depth_t = torch.from_numpy(np.ascontiguousarray(net.depth))
        targets = {
            "quality": torch.from_numpy(maps.quality),
            "cos2": torch.from_numpy(maps.cos2),
            "sin2": torch.from_numpy(maps.sin2),
            "width": torch.from_numpy(maps.width),
            "class_id": torch.from_numpy(maps.class_id.astype(np.int64)),
            "ungraspable": torch.from_numpy(ungraspable),
        }
        if self.covering_labels:
            covering = covering_label_maps(crop_rects, (self.out_px, self.out_px))
            targets.update(covering_cos2=torch.from_numpy(covering.cos2), covering_sin2=torch.from_numpy(covering.sin2),
                           covering_width=torch.from_numpy(covering.width),
                           covering_valid=torch.from_numpy(covering.valid))
        return {
            "input": torch.cat([rgb_t, depth_t], dim=0),
            "rgb": rgb_t,
            "depth": depth_t,
            "targets": targets,
            "rectangles": crop_rects,
            "transform": net.transform,
            "image_id": sample.image_id,
            "clutter": sample.clutter,
            "index": int(index),
        }


def collate_grasp_batch(items: Sequence[dict]) -> dict:
    """Stack the tensors of `GraspDataset` items; rectangles, transforms, ids and clutter levels stay lists."""
    if not items:
        raise ValueError("cannot collate an empty batch")
    return {
        "input": torch.stack([it["input"] for it in items]),
        "rgb": torch.stack([it["rgb"] for it in items]),
        "depth": torch.stack([it["depth"] for it in items]),
        "targets": {k: torch.stack([it["targets"][k] for it in items]) for k in items[0]["targets"]},
        "rectangles": [it["rectangles"] for it in items],
        "transform": [it["transform"] for it in items],
        "image_id": [it["image_id"] for it in items],
        "clutter": [it["clutter"] for it in items],
        "index": torch.tensor([it["index"] for it in items], dtype=torch.int64),
    }


def make_data_loader(
    dataset: GraspDataset, *, batch_size: int = 8, epoch: int = 0, shuffle: bool | None = None,
    num_workers: int = 0, drop_last: bool = False,
) -> DataLoader:
    """A DataLoader for `epoch`: augmentation and shuffling (default: shuffle when training) seeded by
    (dataset.seed, epoch), so the same seed and epoch give the same batches."""
    dataset.set_epoch(epoch)
    shuffle = dataset.train if shuffle is None else shuffle
    generator = torch.Generator().manual_seed(int(np.random.SeedSequence([dataset.seed, epoch]).generate_state(1)[0]))
    return DataLoader(dataset, batch_size=batch_size, shuffle=shuffle, generator=generator, num_workers=num_workers,
                      collate_fn=collate_grasp_batch, drop_last=drop_last)


__all__ = [
    "NETWORK_INPUT_PX", "NO_AUGMENTATION", "Augmentation", "AugmentationConfig", "GraspDataset", "augment_sample",
    "channel_means", "collate_grasp_batch", "crop_center_of", "flip_rectangle", "jitter_colour", "make_data_loader",
    "rotate_image", "rotate_rectangle",
]
