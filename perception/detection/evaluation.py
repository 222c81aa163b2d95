"""A detector scored on cached dataset scenes (`SceneCache`), and its per-frame latency.

Detections for the metrics use score threshold 0.001 (the whole precision-recall curve, as YOLOv5's
validation); precision and recall are reported at `Detector.detect`'s default 0.25.
"""

from __future__ import annotations

import time

import numpy as np
from tqdm import tqdm

from perception.detection.dataset import SceneCache
from perception.detection.detector import IOU_THRESHOLD, SCORE_THRESHOLD, Detector
from perception.detection.metrics import ImageDetections, ImageTruth, detection_metrics

EVAL_SCORE_THRESHOLD = 0.001


def detect_cache(detector: Detector, cache: SceneCache, *, batch_size: int = 16, progress: bool = False,
                 score_threshold: float = EVAL_SCORE_THRESHOLD, iou_threshold: float = IOU_THRESHOLD
                 ) -> list[ImageDetections]:
    """Detections (camera pixels) of every cached scene, batched forward passes."""
    out = []
    for start in tqdm(range(0, len(cache), batch_size), desc="detecting", unit="batch", disable=not progress,
                      leave=False):
        idx = list(range(start, min(start + batch_size, len(cache))))
        decoded = detector.forward_inputs(cache.images[idx])
        for k, i in enumerate(idx):
            lb = cache.letterboxes[i]
            wh = (round(lb.resized_width_px / lb.scale), round(lb.resized_height_px / lb.scale))
            dets = Detector.to_detections(decoded[k], lb, wh, score_threshold=score_threshold,
                                          iou_threshold=iou_threshold)
            out.append(ImageDetections(np.array([d.box_xyxy_px for d in dets], dtype=np.float64).reshape(-1, 4),
                                       np.array([d.category for d in dets], dtype=int),
                                       np.array([d.score for d in dets], dtype=np.float64)))
    return out


def truths_of(cache: SceneCache, min_visible_px: int) -> list[ImageTruth]:
    return [ImageTruth(g.boxes_xyxy_px, g.categories, g.visible_px < min_visible_px) for g in cache.gt]


def evaluate_detector_on(detector: Detector, cache: SceneCache, *, progress: bool = False,
                         score_threshold: float = SCORE_THRESHOLD) -> dict:
    """`perception.detection.metrics.detection_metrics` of `detector` on the scenes of `cache`."""
    dets = detect_cache(detector, cache, progress=progress)
    return detection_metrics(dets, truths_of(cache, detector.config.min_visible_px),
                             num_classes=detector.config.num_classes, score_threshold=score_threshold,
                             class_names=detector.config.category_names)


def time_detect(detector: Detector, frames: list[tuple[np.ndarray, np.ndarray | None]], *, warmup: int = 5,
                repeats: int = 1) -> dict:
    """Milliseconds per `detect` call on (rgb, depth_m or None) frames (batch 1, pre- and post-processing
    included): median, mean, p90."""
    for rgb, depth in frames[:warmup]:
        detector.detect(rgb, depth_m=depth)
    times = []
    for _ in range(repeats):
        for rgb, depth in frames:
            t0 = time.perf_counter()
            detector.detect(rgb, depth_m=depth)
            times.append((time.perf_counter() - t0) * 1000.0)
    t = np.array(times)
    return {"median_ms": float(np.median(t)), "mean_ms": float(t.mean()), "p90_ms": float(np.percentile(t, 90)),
            "frames": len(t), "precision": detector.precision}
