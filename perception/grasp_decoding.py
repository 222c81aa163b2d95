"""Network outputs to grasps: smoothing, peak finding, angle, width and class read at the peaks.

Post-processing as in the reference implementations (REFERENCE.md section 2): Gaussian smoothing with
sigma 2 px on the quality and angle maps and 1 px on the width map, then local maxima of the quality
above a threshold, at least `min_distance_px` apart. All pixels here are of the network input (crop).

Ranking of the peaks (`RANKINGS`): "quality", the paper's, orders them by the quality map alone;
"angle_confidence" orders the best `CANDIDATE_PEAKS` of them by quality times the angle confidence to the power
`ANGLE_CONFIDENCE_EXPONENT`. The angle confidence is the length of the smoothed (cos 2θ, sin 2θ) vector, 1
where the angle head commits to one angle and near 0 where it averages contradicting ones, so that the angle
read there is close to arbitrary. A grasp is only right with a right angle, so a peak whose angle is a guess
ranks lower. "angle_confidence" is the default, chosen by a rule on fresh scenes written before they were made
(README, "Grasp networks").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from perception.grasp_maps import map_to_width
from perception.grasp_rectangle import BACKGROUND_CLASS, GraspRectangle

QUALITY_SIGMA_PX = 2.0
ANGLE_SIGMA_PX = 2.0
WIDTH_SIGMA_PX = 1.0
#: Defaults of `decode_grasps` for cluttered belt scenes at 224 px (objects are 20-60 px there).
MIN_DISTANCE_PX = 10
QUALITY_THRESHOLD = 0.2
#: Peak rankings of `decode_grasps` (see the module docstring) and the default one.
RANKINGS = ("quality", "angle_confidence")
DEFAULT_RANKING = "angle_confidence"
ANGLE_CONFIDENCE_EXPONENT = 0.2
#: Peaks found, best quality first, before the "angle_confidence" ranking reorders them.
CANDIDATE_PEAKS = 10
#: Jaw size of a decoded rectangle as a fraction of its opening (the reference convention).
JAW_FRACTION_OF_WIDTH = 0.5


@dataclass(frozen=True)
class PredictedMaps:
    """Post-processed maps of one image, each (S, S) in network-input pixels.

    quality in [0, 1]; angle_rad in [-pi/2, pi/2]; angle_confidence in [0, ~1], the length of the smoothed
    (cos 2θ, sin 2θ) vector; width_px opening in pixels; class_id the most likely class (0 background);
    object_class_id the most likely of the 13 object classes (1..13); class_probability the softmax
    probability of class_id.
    """

    quality: np.ndarray
    angle_rad: np.ndarray
    angle_confidence: np.ndarray
    width_px: np.ndarray
    class_id: np.ndarray
    object_class_id: np.ndarray
    class_probability: np.ndarray


def _softmax(logits: np.ndarray) -> np.ndarray:
    z = logits - logits.max(axis=0, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=0, keepdims=True)


def postprocess(outputs: dict[str, np.ndarray], *, index: int | None = None) -> PredictedMaps:
    """Smooth and decode the raw maps of one image: "quality", "cos2", "sin2", "width" (S, S) or (1, S, S),
    "class_logits" (K, S, S); with `index`, image `index` of a batch of such maps ((B, ...) each)."""
    if index is not None:
        outputs = {k: v[index] for k, v in outputs.items()}
    def plane(name: str) -> np.ndarray:
        a = np.asarray(outputs[name], dtype=np.float32)
        return a[0] if a.ndim == 3 else a

    quality = ndimage.gaussian_filter(np.clip(plane("quality"), 0.0, 1.0), QUALITY_SIGMA_PX)
    cos2 = ndimage.gaussian_filter(plane("cos2"), ANGLE_SIGMA_PX)
    sin2 = ndimage.gaussian_filter(plane("sin2"), ANGLE_SIGMA_PX)
    width = ndimage.gaussian_filter(map_to_width(np.clip(plane("width"), 0.0, 1.0)), WIDTH_SIGMA_PX)
    logits = np.asarray(outputs["class_logits"], dtype=np.float32)
    prob = _softmax(logits)
    class_id = prob.argmax(axis=0)
    object_class = prob[1:].argmax(axis=0) + 1
    return PredictedMaps(quality=quality.astype(np.float32), angle_rad=(0.5 * np.arctan2(sin2, cos2)).astype(np.float32),
                         angle_confidence=np.hypot(cos2, sin2).astype(np.float32),
                         width_px=width.astype(np.float32), class_id=class_id.astype(np.int64),
                         object_class_id=object_class.astype(np.int64),
                         class_probability=np.take_along_axis(prob, class_id[None], 0)[0].astype(np.float32))


def find_peaks(quality: np.ndarray, *, min_distance_px: int = MIN_DISTANCE_PX, threshold: float = QUALITY_THRESHOLD,
               max_peaks: int | None = None, mask: np.ndarray | None = None) -> np.ndarray:
    """(N, 2) integer (v, u) local maxima of `quality` above `threshold`, best first.

    A peak is the largest value within `min_distance_px` (Chebyshev) of itself; among peaks closer than
    that (plateaus), only the best-ranked is kept. `mask` (bool, same shape) limits where peaks may be.
    """
    q = np.asarray(quality, dtype=np.float32)
    size = 2 * int(min_distance_px) + 1
    is_max = (q == ndimage.maximum_filter(q, size=size, mode="constant", cval=-np.inf)) & (q > threshold)
    if mask is not None:
        is_max &= np.asarray(mask, dtype=bool)
    vs, us = np.nonzero(is_max)
    order = np.argsort(-q[vs, us], kind="stable")
    kept: list[tuple[int, int]] = []
    for i in order:
        v, u = int(vs[i]), int(us[i])
        if all(max(abs(v - kv), abs(u - ku)) > min_distance_px for kv, ku in kept):
            kept.append((v, u))
            if max_peaks is not None and len(kept) >= max_peaks:
                break
    return np.array(kept, dtype=np.int64).reshape(-1, 2)


def grasp_at(maps: PredictedMaps, v: int, u: int, *, jaw_fraction: float = JAW_FRACTION_OF_WIDTH) -> GraspRectangle:
    """The grasp rectangle read at pixel (v, u): angle, width, quality and class (an object class; when the
    class map says background there, the most likely object class)."""
    width = max(float(maps.width_px[v, u]), 1.0)
    category = int(maps.class_id[v, u])
    if category == BACKGROUND_CLASS:
        category = int(maps.object_class_id[v, u])
    return GraspRectangle(center_uv_px=(float(u), float(v)), theta_rad=float(maps.angle_rad[v, u]), width_px=width,
                          jaw_px=max(width * jaw_fraction, 1.0), quality=float(np.clip(maps.quality[v, u], 0.0, 1.0)),
                          category=category)


def ranking_scores(maps: PredictedMaps, peaks: np.ndarray, ranking: str) -> np.ndarray:
    """(N,) the score by which `ranking` (one of `RANKINGS`) orders `peaks` ((N, 2) (v, u)), higher first:
    the quality, or the quality times the angle confidence to the power `ANGLE_CONFIDENCE_EXPONENT`."""
    if ranking not in RANKINGS:
        raise ValueError(f"ranking must be one of {RANKINGS}, got {ranking!r}")
    v, u = peaks[:, 0], peaks[:, 1]
    if ranking == "quality":
        return maps.quality[v, u]
    confidence = np.maximum(maps.angle_confidence[v, u], 1e-6)
    return maps.quality[v, u] * confidence ** ANGLE_CONFIDENCE_EXPONENT


def rank_peaks(maps: PredictedMaps, peaks: np.ndarray, ranking: str) -> np.ndarray:
    """`peaks` ((N, 2) (v, u), best quality first) in the order of `ranking` (one of `RANKINGS`)."""
    score = ranking_scores(maps, peaks, ranking)
    if ranking == "quality":
        return peaks  # already best quality first; kept as found, ties included
    return peaks[np.argsort(-score, kind="stable")]


def decode_grasps(maps: PredictedMaps, *, max_grasps: int = 5, min_distance_px: int = MIN_DISTANCE_PX,
                  threshold: float = QUALITY_THRESHOLD, mask: np.ndarray | None = None,
                  ranking: str = DEFAULT_RANKING) -> list[GraspRectangle]:
    """Up to `max_grasps` grasp rectangles (network-input pixels), best first by `ranking` (see the module
    docstring; each rectangle's quality is the quality map's value at its centre either way)."""
    candidates = max(max_grasps, CANDIDATE_PEAKS) if ranking == "angle_confidence" else max_grasps
    peaks = find_peaks(maps.quality, min_distance_px=min_distance_px, threshold=threshold, max_peaks=candidates,
                       mask=mask)
    return [grasp_at(maps, int(v), int(u)) for v, u in rank_peaks(maps, peaks, ranking)[:max_grasps]]
