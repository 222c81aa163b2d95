"""Inference API: `Detector.load(path).detect(rgb)` -> list of `perception.algorithm2.Detection`.

    detector = Detector.load("perception/weights/detector.pt")          # precision "auto": bf16 fast path if supported
    detections = detector.detect(rgb_uint8_hxwx3, score_threshold=0.25, iou_threshold=0.45)
    detections = detector.detect(rgb, depth_m=depth)   # a detector with the height channel needs the depth too

Any image size: the image is resized and padded exactly as in training (`perception.detection.letterbox`),
and boxes come back as inclusive (x0, y0, x1, y1) pixels of the given image, clipped to it; `category` is
1..13, `score` = objectness x class probability. Detections are sorted by score, at most `max_detections`.
"""

from __future__ import annotations

import copy
from pathlib import Path

import numpy as np
import torch

from perception import fast_path
from perception.algorithm2 import Detection
from perception.detection.boxes import batched_nms
from perception.detection.config import DetectorConfig
from perception.detection.letterbox import Letterbox, network_input
from perception.detection.model import YoloDetector, fuse_batchnorm
from perception.detection.weights import load_detector

SCORE_THRESHOLD = 0.25
IOU_THRESHOLD = 0.45
MAX_DETECTIONS = 100
MAX_CANDIDATES = 1000


def postprocess(decoded: torch.Tensor, *, score_threshold: float, iou_threshold: float,
                max_detections: int = MAX_DETECTIONS,
                class_agnostic: bool = False) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(boxes (K, 4) input px, category ids 1..C (K,), scores (K,)) of one image's decoded (N, 5 + C) output.

    score = objectness x best class probability; candidates above `score_threshold` (at most MAX_CANDIDATES,
    best first) go through per-class NMS at `iou_threshold` (with `class_agnostic`, one NMS over all classes:
    one box per object, of its most likely class, as a robot that acts on each object once needs).
    """
    obj = decoded[:, 4]
    cls_prob, cls = decoded[:, 5:].max(1)
    score = obj * cls_prob
    keep = score > score_threshold
    boxes, score, cls = decoded[keep, :4], score[keep], cls[keep]
    if score.numel() > MAX_CANDIDATES:
        top = torch.topk(score, MAX_CANDIDATES).indices
        boxes, score, cls = boxes[top], score[top], cls[top]
    kept = batched_nms(boxes, score, torch.zeros_like(cls) if class_agnostic else cls, iou_threshold)[:max_detections]
    return boxes[kept], cls[kept] + 1, score[kept]


class Detector:
    """A trained detector ready for inference (BatchNorm fused, eval mode, in the chosen precision)."""

    def __init__(self, model: YoloDetector, *, precision: str = "auto", metadata: dict | None = None) -> None:
        self.precision = fast_path.resolve_precision(precision)
        model = fuse_batchnorm(copy.deepcopy(model).eval())
        self.model = fast_path.prepare_model(model)
        self.config: DetectorConfig = model.config
        self.metadata = metadata or {}

    @classmethod
    def load(cls, path: str | Path, precision: str = "auto") -> "Detector":
        """A detector from a weights file of `perception.train_detector` (`WeightsError` if it is not one)."""
        model, metadata = load_detector(path)
        return cls(model, precision=precision, metadata=metadata)

    def letterbox(self, width_px: int, height_px: int) -> Letterbox:
        return Letterbox.fit(width_px, height_px, self.config.input_width_px, self.config.input_height_px)

    @torch.no_grad()
    def forward_inputs(self, inputs_uint8: np.ndarray) -> torch.Tensor:
        """Decoded outputs (B, N, 5 + C) for network inputs (B, H_in, W_in, 3 or 4) uint8 (already letterboxed)."""
        x = torch.from_numpy(np.ascontiguousarray(inputs_uint8)).permute(0, 3, 1, 2).float().div_(255.0)
        x = fast_path.prepare_input(x)
        with fast_path.autocast(self.precision):
            maps = self.model(x)
        return self.model.decode(maps)

    def detect(self, rgb: np.ndarray, *, depth_m: np.ndarray | None = None, score_threshold: float = SCORE_THRESHOLD,
               iou_threshold: float = IOU_THRESHOLD, max_detections: int = MAX_DETECTIONS,
               class_agnostic: bool = False) -> list[Detection]:
        """Detections in `rgb` ((H, W, 3) uint8), boxes in its inclusive pixels, best score first
        (`class_agnostic`: see `postprocess`). `depth_m` ((H, W) metres, aligned with `rgb`) is needed by a
        detector with the height channel and not used by one without."""
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"detect expects an (H, W, 3) uint8 RGB image, got {rgb.shape} {rgb.dtype}")
        if self.config.height_channel and depth_m is None:
            raise ValueError("this detector reads the height above the belt too: pass depth_m, the depth image "
                             "in metres aligned with rgb")
        lb = self.letterbox(rgb.shape[1], rgb.shape[0])
        image = network_input(rgb, lb, depth_m if self.config.height_channel else None)
        decoded = self.forward_inputs(image[None])[0]
        return self.to_detections(decoded, lb, (rgb.shape[1], rgb.shape[0]), score_threshold=score_threshold,
                                  iou_threshold=iou_threshold, max_detections=max_detections,
                                  class_agnostic=class_agnostic)

    @staticmethod
    def to_detections(decoded: torch.Tensor, lb: Letterbox, image_wh: tuple[int, int], *, score_threshold: float,
                      iou_threshold: float, max_detections: int = MAX_DETECTIONS,
                      class_agnostic: bool = False) -> list[Detection]:
        boxes, cats, scores = postprocess(decoded, score_threshold=score_threshold, iou_threshold=iou_threshold,
                                          max_detections=max_detections, class_agnostic=class_agnostic)
        cam = lb.boxes_to_camera(boxes.numpy())
        w, h = image_wh
        cam[:, [0, 2]] = cam[:, [0, 2]].clip(0, w - 1)
        cam[:, [1, 3]] = cam[:, [1, 3]].clip(0, h - 1)
        return [Detection((float(b[0]), float(b[1]), float(b[2]), float(b[3])), int(c), float(s))
                for b, c, s in zip(cam, cats.tolist(), scores.tolist())]
