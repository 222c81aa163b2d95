"""Scoring a grasp network on a dataset: rectangle-metric grasp accuracy and class accuracy.

For each image the best decoded grasp (top-1, network-input pixels) is compared with the ground-truth
rectangles inside the crop:
    grasp accuracy: the rectangle metric (IoU > 0.25 and angle within 30 deg of some ground truth);
    class accuracy: the grasp's class equals the class of the ground-truth rectangle whose centre is
                    nearest to the grasp centre (images whose ground truth has no known class are left out).
An image without a decoded grasp counts as wrong for both. Images with no ground truth inside the
crop cannot be scored and are skipped (their number is reported).

Each wrong top-1 grasp is also sorted by where it went wrong (`MISS_KINDS`, see `classify_miss`): no grasp;
farther than `NEAR_LABEL_PX` from every label centre (on an object without labels, or off the objects);
near a label and right with that label's angle; right with its opening; or wrong for another reason.
Separately, `wrong_on_unlabelled_objects` counts the wrong top-1 grasps whose centre pixel lies on an object
without labels (the dataset's "ungraspable" map; 0 for layouts that have no instance masks), and
`right_off_unlabelled_objects` how many of those the best-ranked candidate off such objects would get right:
what a perfect filter of the objects without labels would gain, a bound, not a method.
`by_clutter` gives the grasp accuracy per clutter level, for datasets whose samples record one.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np
import torch
from tqdm import tqdm

from perception.grasp_dataset import GraspDataset, collate_grasp_batch
from perception.grasp_decoding import CANDIDATE_PEAKS, DEFAULT_RANKING, decode_grasps, postprocess
from perception.grasp_network import GraspNetwork
from perception.grasp_rectangle import UNKNOWN_CATEGORY, GraspRectangle
from perception.rectangle_metric import is_correct


#: A wrong grasp whose centre is this close to a label's centre (network-input px, 224 side) is "near" it.
NEAR_LABEL_PX = 6.0
#: The kinds of wrong top-1 grasps, in the order `classify_miss` tests them.
MISS_KINDS = ("no_grasp", "far_from_labels", "near_label_angle", "near_label_opening", "near_label_other")


def in_crop(rects: Sequence[GraspRectangle], side_px: int) -> list[GraspRectangle]:
    """Rectangles whose centre lies inside a square image of `side_px` pixels."""
    return [r for r in rects if 0 <= r.u_px <= side_px - 1 and 0 <= r.v_px <= side_px - 1]


def nearest_truth(pred: GraspRectangle, truths: Sequence[GraspRectangle]) -> GraspRectangle:
    c = np.asarray(pred.center_uv_px)
    return min(truths, key=lambda t: float(np.sum((np.asarray(t.center_uv_px) - c) ** 2)))


def classify_miss(pred: GraspRectangle | None, truths: Sequence[GraspRectangle]) -> str:
    """Where a wrong grasp went wrong (one of `MISS_KINDS`): "near_label_angle" when, for some label within
    `NEAR_LABEL_PX`, the grasp with that label's angle would be correct; "near_label_opening" likewise with
    the label's opening."""
    if pred is None:
        return "no_grasp"
    c = np.asarray(pred.center_uv_px)
    near = [t for t in truths if float(np.hypot(*(np.asarray(t.center_uv_px) - c))) <= NEAR_LABEL_PX]
    if not near:
        return "far_from_labels"
    if any(is_correct(pred.with_(theta_rad=t.theta_rad), [t]) for t in near):
        return "near_label_angle"
    if any(is_correct(pred.with_(width_px=t.width_px), [t]) for t in near):
        return "near_label_opening"
    return "near_label_other"


def on_map(mask: torch.Tensor, grasp: GraspRectangle) -> bool:
    """Whether the (S, S) 0/1 map `mask` is set at the grasp centre's nearest pixel (False outside it)."""
    u, v = (int(round(c)) for c in grasp.center_uv_px)
    return 0 <= v < mask.shape[0] and 0 <= u < mask.shape[1] and bool(mask[v, u] > 0)


def best_off_map_is_right(candidates: Sequence[GraspRectangle], mask: torch.Tensor,
                          truths: Sequence[GraspRectangle]) -> bool:
    """Whether the first of `candidates` (best first) whose centre is off the 0/1 map `mask` is a right grasp
    (False when every candidate is on it)."""
    off = next((g for g in candidates if not on_map(mask, g)), None)
    return off is not None and is_correct(off, truths)


def score_image(pred: GraspRectangle | None, truths: Sequence[GraspRectangle]) -> tuple[bool, bool | None]:
    """(grasp correct, class correct or None when the truths carry no class) for one image."""
    known = [t for t in truths if t.category != UNKNOWN_CATEGORY]
    if pred is None:
        return False, (False if known else None)
    grasp_ok = is_correct(pred, truths)
    class_ok = (pred.category == nearest_truth(pred, known).category) if known else None
    return grasp_ok, class_ok


def evaluate_network(net: GraspNetwork, dataset: GraspDataset, *, batch_size: int = 8, progress: bool = True,
                     desc: str = "evaluate", ranking: str = DEFAULT_RANKING) -> dict:
    """Accuracy of `net` on `dataset` (built with train=False): see the module docstring for the rules; the
    top-1 grasp is the first of `decode_grasps` with `ranking`."""
    grasp_flags: list[bool] = []
    class_flags: list[bool] = []
    per_image: dict[str, bool] = {}
    misses = dict.fromkeys(MISS_KINDS, 0)
    on_unlabelled = 0
    right_off_unlabelled = 0
    by_clutter: dict[str, list[int]] = {}
    skipped = 0
    side = dataset.out_px
    batches = range(0, len(dataset), batch_size)
    bar = tqdm(batches, desc=desc, unit="batch", disable=not progress, leave=False)
    for start in bar:
        batch = collate_grasp_batch([dataset[i] for i in range(start, min(start + batch_size, len(dataset)))])
        raw = net.forward(batch["input"])
        for b, (image_id, rects) in enumerate(zip(batch["image_id"], batch["rectangles"])):
            truths = in_crop(rects, side)
            if not truths:
                skipped += 1
                continue
            candidates = decode_grasps(postprocess(raw, index=b), max_grasps=CANDIDATE_PEAKS, ranking=ranking)
            top = candidates[0] if candidates else None
            grasp_ok, class_ok = score_image(top, truths)
            grasp_flags.append(grasp_ok)
            if not grasp_ok:
                misses[classify_miss(top, truths)] += 1
                unlabelled = batch["targets"]["ungraspable"][b]
                if top is not None and on_map(unlabelled, top):
                    on_unlabelled += 1
                    right_off_unlabelled += int(best_off_map_is_right(candidates, unlabelled, truths))
            per_image[str(image_id)] = grasp_ok
            clutter = batch["clutter"][b]
            if clutter is not None:
                counts = by_clutter.setdefault(clutter, [0, 0])
                counts[0] += int(grasp_ok)
                counts[1] += 1
            if class_ok is not None:
                class_flags.append(class_ok)
    return {
        "images": len(grasp_flags),
        "images_without_truth": skipped,
        "grasp_accuracy": float(np.mean(grasp_flags)) if grasp_flags else None,
        "class_accuracy": float(np.mean(class_flags)) if class_flags else None,
        "misses": misses,
        "wrong_on_unlabelled_objects": on_unlabelled,
        "right_off_unlabelled_objects": right_off_unlabelled,
        "by_clutter": {level: {"images": n, "grasp_accuracy": right / n} for level, (right, n) in sorted(by_clutter.items())},
        "per_image": per_image,
    }


def time_inference(net: GraspNetwork, dataset: GraspDataset, *, images: int = 30, warmup: int = 3) -> dict:
    """Median and p90 ms of one batch-1 forward pass, and of post-processing plus decoding, over `images`."""
    forward_ms, decode_ms = [], []
    n = min(images, len(dataset))
    for i in range(warmup + n):
        x = dataset[i % len(dataset)]["input"][None]
        t0 = time.perf_counter()
        raw = net.forward(x)
        t1 = time.perf_counter()
        decode_grasps(postprocess(raw, index=0), max_grasps=5)
        t2 = time.perf_counter()
        if i >= warmup:
            forward_ms.append((t1 - t0) * 1e3)
            decode_ms.append((t2 - t1) * 1e3)
    return {"ms_median": float(np.median(forward_ms)), "ms_p90": float(np.percentile(forward_ms, 90)),
            "decode_ms_median": float(np.median(decode_ms)), "threads": torch.get_num_threads(),
            "precision": net.precision, "convolution": net.convolution, "fused": net.fused,
            "timed_images": n}
