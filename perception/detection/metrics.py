"""Detection metrics per class: precision, recall, AP50, AP50-95 and their means (mAP).

Matching (COCO style), per image and class, detections in descending score: a detection is a true positive
at IoU threshold t when its best-IoU still unmatched ground-truth box of its class has IoU >= t; that box
is then taken. Ground truth marked "ignore" (too little visible, see `DetectorConfig.min_visible_px`) is
never a miss, and an unmatched detection with IoU >= 0.5 to an ignored box (any class) is left out
(neither true nor false positive).

AP: area under the precision envelope sampled at 101 recall points 0, 0.01, .., 1 (COCO interpolation).
AP50-95: mean AP over IoU thresholds 0.50, 0.55, .., 0.95. Precision and recall are those at IoU 0.5 of
the detections scoring at least `score_threshold` (the operating point of `Detector.detect`).
Classes without ground truth in the evaluated images have AP NaN and are left out of the means.
Boxes are inclusive pixel boxes (x0, y0, x1, y1) as in boxes.json; IoU uses their pixel edges (x1 + 1).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from perception.detection.boxes import box_iou_np

IOU_THRESHOLDS = np.round(np.arange(0.5, 0.96, 0.05), 2)
RECALL_POINTS = np.linspace(0.0, 1.0, 101)


@dataclass(frozen=True)
class ImageDetections:
    """Detections of one image: inclusive camera-pixel boxes (N, 4), category ids (N,), scores (N,)."""

    boxes_xyxy_px: np.ndarray
    categories: np.ndarray
    scores: np.ndarray


@dataclass(frozen=True)
class ImageTruth:
    """Ground truth of one image: inclusive boxes (N, 4), category ids (N,), ignore flags (N,) bool."""

    boxes_xyxy_px: np.ndarray
    categories: np.ndarray
    ignore: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if self.ignore is None:
            object.__setattr__(self, "ignore", np.zeros(len(self.categories), dtype=bool))


def _edges(b: np.ndarray) -> np.ndarray:
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4).copy()
    b[:, 2:] += 1.0
    return b


def average_precision(tp: np.ndarray, scores: np.ndarray, n_gt: int) -> float:
    """101-point interpolated AP of detections with true-positive flags `tp` and `scores`; NaN if n_gt == 0."""
    if n_gt == 0:
        return float("nan")
    if len(tp) == 0:
        return 0.0
    order = np.argsort(-scores, kind="stable")
    tp = np.asarray(tp, dtype=np.float64)[order]
    ctp = np.cumsum(tp)
    cfp = np.cumsum(1.0 - tp)
    recall = ctp / n_gt
    precision = ctp / np.maximum(ctp + cfp, 1e-12)
    envelope = np.maximum.accumulate(precision[::-1])[::-1]
    idx = np.searchsorted(recall, RECALL_POINTS, side="left")
    sampled = np.where(idx < len(envelope), envelope[np.minimum(idx, len(envelope) - 1)], 0.0)
    return float(sampled.mean())


def _match_image(det: ImageDetections, gt: ImageTruth) -> tuple[np.ndarray, np.ndarray]:
    """(tp (N, T) bool, counted (N,) bool) for one image's detections."""
    n = len(det.scores)
    tp = np.zeros((n, len(IOU_THRESHOLDS)), dtype=bool)
    counted = np.ones(n, dtype=bool)
    if n == 0:
        return tp, counted
    d_boxes = _edges(det.boxes_xyxy_px)
    g_boxes = _edges(gt.boxes_xyxy_px)
    iou = box_iou_np(d_boxes, g_boxes) if len(g_boxes) else np.zeros((n, 0))
    order = np.argsort(-np.asarray(det.scores), kind="stable")
    valid = ~gt.ignore
    for ti, t in enumerate(IOU_THRESHOLDS):
        taken = np.zeros(len(g_boxes), dtype=bool)
        for d in order:
            cand = valid & ~taken & (gt.categories == det.categories[d])
            if cand.any():
                ious = np.where(cand, iou[d], -1.0)
                g = int(np.argmax(ious))
                if ious[g] >= t:
                    tp[d, ti] = True
                    taken[g] = True
    if gt.ignore.any():
        near_ignored = (iou[:, gt.ignore] >= 0.5).any(1)
        counted = tp[:, 0] | ~near_ignored
    return tp, counted


def detection_metrics(detections: list[ImageDetections], truths: list[ImageTruth], *, num_classes: int = 13,
                      score_threshold: float = 0.25, class_names: tuple[str, ...] | None = None) -> dict:
    """Per-class and mean precision, recall, AP50 and AP50-95 (see the module docstring).

    Returns {"classes": [{"id", "name", "n_gt", "n_det", "precision", "recall", "ap50", "ap50_95"}...],
    "mean": {"precision", "recall", "map50", "map50_95"}, "images": N}.
    """
    if len(detections) != len(truths):
        raise ValueError(f"{len(detections)} detection lists for {len(truths)} images")
    all_tp, all_scores, all_cats = [], [], []
    n_gt = np.zeros(num_classes + 1, dtype=int)
    for det, gt in zip(detections, truths):
        tp, counted = _match_image(det, gt)
        all_tp.append(tp[counted])
        all_scores.append(np.asarray(det.scores, dtype=np.float64)[counted])
        all_cats.append(np.asarray(det.categories, dtype=int)[counted])
        n_gt += np.bincount(np.asarray(gt.categories, dtype=int)[~gt.ignore], minlength=num_classes + 1)[: num_classes + 1]
    tp = np.concatenate(all_tp) if all_tp else np.zeros((0, len(IOU_THRESHOLDS)), dtype=bool)
    scores = np.concatenate(all_scores) if all_scores else np.zeros(0)
    cats = np.concatenate(all_cats) if all_cats else np.zeros(0, dtype=int)
    rows = []
    for c in range(1, num_classes + 1):
        sel = cats == c
        aps = [average_precision(tp[sel, ti], scores[sel], int(n_gt[c])) for ti in range(len(IOU_THRESHOLDS))]
        op = sel & (scores >= score_threshold)
        n_tp = int(tp[op, 0].sum())
        n_op = int(op.sum())
        rows.append({
            "id": c, "name": class_names[c - 1] if class_names else str(c), "n_gt": int(n_gt[c]), "n_det": n_op,
            "precision": n_tp / n_op if n_op else (float("nan") if n_gt[c] == 0 else 0.0),
            "recall": n_tp / n_gt[c] if n_gt[c] else float("nan"),
            "ap50": aps[0], "ap50_95": float(np.mean(aps)) if n_gt[c] else float("nan"),
        })

    def mean(key: str) -> float:
        vals = [r[key] for r in rows if r["n_gt"] > 0 and not np.isnan(r[key])]
        return float(np.mean(vals)) if vals else float("nan")

    return {"classes": rows, "images": len(truths), "score_threshold": score_threshold,
            "mean": {"precision": mean("precision"), "recall": mean("recall"), "map50": mean("ap50"),
                     "map50_95": mean("ap50_95")}}


def format_table(metrics: dict, *, title: str = "") -> str:
    """Markdown table of per-class precision, recall, AP50 and AP50-95 and the mean row."""
    lines = [title] if title else []
    lines += ["| class | objects | precision | recall | AP50 | AP50-95 |", "|---|---:|---:|---:|---:|---:|"]
    for r in metrics["classes"]:
        lines.append(f"| {r['name']} | {r['n_gt']} | {r['precision']:.3f} | {r['recall']:.3f} | {r['ap50']:.3f} | "
                     f"{r['ap50_95']:.3f} |")
    m = metrics["mean"]
    lines.append(f"| **mean** | {sum(r['n_gt'] for r in metrics['classes'])} | {m['precision']:.3f} | "
                 f"{m['recall']:.3f} | {m['map50']:.3f} | {m['map50_95']:.3f} |")
    return "\n".join(lines)
