"""The rectangle metric (Jiang et al. / Redmon and Angelova) and an evaluation harness over images.

A predicted rectangle is correct when, for at least one ground-truth rectangle of the same image,
    - the exact polygon IoU (shapely, in pixels) is strictly greater than `iou_threshold` (0.25), and
    - the grasp angles differ by at most `max_angle_rad` (30 deg), taken modulo pi.
An image is correct when any of its top-n predictions (by quality) is correct.

The IoU is computed on the exact polygons, not on rasterised pixels, so it does not depend on the
image resolution or on rounding the corners to integers.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Hashable, Mapping, Sequence
from typing import Any

from perception.exceptions import EvaluationError
from perception.grasp_rectangle import UNKNOWN_CATEGORY, GraspRectangle, wrap_angle_rad

#: IoU a prediction must exceed (strictly) to match a ground-truth rectangle.
IOU_THRESHOLD = 0.25
#: Largest angle difference (rad, modulo pi) a matching prediction may have: 30 deg.
MAX_ANGLE_RAD = math.radians(30.0)


def rectangle_iou(a: GraspRectangle, b: GraspRectangle) -> float:
    """Exact intersection over union of two rectangles' polygons, in [0, 1]."""
    pa, pb = a.to_polygon(), b.to_polygon()
    union = pa.union(pb).area
    if union <= 0.0:
        return 0.0
    return float(pa.intersection(pb).area / union)


def angle_difference_rad(a_rad: float, b_rad: float) -> float:
    """Unsigned difference of two grasp angles modulo pi, in [0, pi/2] (theta and theta + pi are equal)."""
    return abs(wrap_angle_rad(a_rad - b_rad))


def is_correct(
    pred: GraspRectangle,
    truths: Sequence[GraspRectangle],
    *,
    iou_threshold: float = IOU_THRESHOLD,
    max_angle_rad: float = MAX_ANGLE_RAD,
) -> bool:
    """True when `pred` has IoU > `iou_threshold` and angle difference <= `max_angle_rad` with some truth."""
    for truth in truths:
        if angle_difference_rad(pred.theta_rad, truth.theta_rad) <= max_angle_rad + 1e-12:
            if rectangle_iou(pred, truth) > iou_threshold:
                return True
    return False


def rank_by_quality(preds: Sequence[GraspRectangle]) -> list[GraspRectangle]:
    """Predictions ordered by decreasing quality; equal qualities keep their input order."""
    return sorted(preds, key=lambda g: -g.quality)


def top_n_correct(
    preds: Sequence[GraspRectangle],
    truths: Sequence[GraspRectangle],
    n: int = 1,
    *,
    iou_threshold: float = IOU_THRESHOLD,
    max_angle_rad: float = MAX_ANGLE_RAD,
) -> bool:
    """True when any of the `n` best predictions (by quality, see `rank_by_quality`) is correct.

    The predictions are ranked here, so the caller's order only breaks ties of equal quality.
    """
    if n < 1:
        raise EvaluationError(f"n must be >= 1, got {n}")
    return any(is_correct(p, truths, iou_threshold=iou_threshold, max_angle_rad=max_angle_rad)
               for p in rank_by_quality(preds)[:n])


def _accuracy_block(flags: list[bool]) -> dict[str, Any]:
    n = len(flags)
    k = int(sum(flags))
    return {"n_images": n, "n_correct": k, "accuracy": k / n if n else None}


def evaluate(
    predictions: Mapping[Hashable, Sequence[GraspRectangle]],
    truths: Mapping[Hashable, Sequence[GraspRectangle]],
    *,
    object_of: Mapping[Hashable, Hashable] | None = None,
    category_of: Mapping[Hashable, Hashable] | None = None,
    top_n: int = 1,
    iou_threshold: float = IOU_THRESHOLD,
    max_angle_rad: float = MAX_ANGLE_RAD,
) -> dict[str, Any]:
    """Rectangle-metric accuracy over a set of images.

    Args:
        predictions: image id -> predicted rectangles (any order; ranked by quality here). An image of
            `truths` missing here counts as wrong (no grasp found).
        truths: image id -> ground-truth rectangles. Its keys define the evaluated images; each must
            have at least one rectangle.
        object_of: image id -> object key. When given, the object-wise accuracy is the mean over
            objects of each object's image accuracy (every object weighs the same, however many images
            it has). Note: the paper's "object-wise" result is about the train/test split (no object in
            both); this number is a per-object average and is reported next to the image-wise one.
        category_of: image id -> category (id or name) for the per-category breakdown.
        top_n: an image is correct when any of its `top_n` best predictions is correct.

    Returns:
        A JSON-ready dict: `n_images`, `n_correct`, `image_wise_accuracy`, `n_objects`,
        `object_wise_accuracy`, `per_object`, `per_category` (keys as str), `classification_accuracy`
        (fraction of images whose best prediction's category is one of the ground-truth categories,
        over images whose truths carry known categories; None if none do), `per_image` (id -> bool),
        and the thresholds used.

    Raises:
        EvaluationError: no images, an image without ground truth, a prediction for an image that
            has no ground truth entry, or an image missing from `object_of` / `category_of`.
    """
    if not truths:
        raise EvaluationError("nothing to evaluate: the ground truth holds no image")
    unknown = [k for k in predictions if k not in truths]
    if unknown:
        raise EvaluationError(f"predictions for images without ground truth entries: {unknown[:5]!r}"
                              f"{' ...' if len(unknown) > 5 else ''}")
    empty = [k for k, v in truths.items() if len(v) == 0]
    if empty:
        raise EvaluationError(f"images with no ground-truth rectangle cannot be scored: {empty[:5]!r}")
    for name, mapping in (("object_of", object_of), ("category_of", category_of)):
        if mapping is not None:
            missing = [k for k in truths if k not in mapping]
            if missing:
                raise EvaluationError(f"{name} has no entry for images {missing[:5]!r}")

    per_image: dict[Hashable, bool] = {}
    class_hits: list[bool] = []
    for image_id, gt in truths.items():
        preds = list(predictions.get(image_id, ()))
        per_image[image_id] = top_n_correct(preds, gt, top_n, iou_threshold=iou_threshold,
                                            max_angle_rad=max_angle_rad)
        known = {g.category for g in gt if g.category != UNKNOWN_CATEGORY}
        if known:
            best = rank_by_quality(preds)[:1]
            class_hits.append(bool(best) and best[0].category in known)

    flags = list(per_image.values())
    result: dict[str, Any] = {
        "n_images": len(flags),
        "n_correct": int(sum(flags)),
        "image_wise_accuracy": sum(flags) / len(flags),
        "top_n": top_n,
        "iou_threshold": iou_threshold,
        "max_angle_deg": math.degrees(max_angle_rad),
        "n_objects": None,
        "object_wise_accuracy": None,
        "per_object": None,
        "per_category": None,
        "classification_accuracy": (sum(class_hits) / len(class_hits)) if class_hits else None,
        "per_image": {str(k): v for k, v in per_image.items()},
    }
    if object_of is not None:
        groups: dict[Hashable, list[bool]] = defaultdict(list)
        for image_id, ok in per_image.items():
            groups[object_of[image_id]].append(ok)
        per_object = {str(k): _accuracy_block(v) for k, v in groups.items()}
        result["n_objects"] = len(per_object)
        result["per_object"] = per_object
        result["object_wise_accuracy"] = sum(b["accuracy"] for b in per_object.values()) / len(per_object)
    if category_of is not None:
        cats: dict[Hashable, list[bool]] = defaultdict(list)
        for image_id, ok in per_image.items():
            cats[category_of[image_id]].append(ok)
        result["per_category"] = {str(k): _accuracy_block(v) for k, v in sorted(cats.items(), key=lambda kv: str(kv[0]))}
    return result
