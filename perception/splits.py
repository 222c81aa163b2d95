"""Train/validation/test splits of a grasp dataset as index lists (REFERENCE.md section 2).

Image-wise: the image indices are shuffled with a generator seeded by `seed`, then cut by `fractions`.
Object-wise: the distinct object keys are sorted, shuffled with the seeded generator and cut by
`fractions` of the *object count*; each image goes to the part of its object, so no object is in two
parts (the image fractions then only approximate `fractions`).

Both are deterministic for a seed (numpy PCG64 via `np.random.default_rng(seed)`), independent of the
order in which keys first appear. Parts are returned in `fractions` order, each sorted ascending.
Cut points: part k ends at round(n * cumulative_fraction_k); the last part takes the remainder.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence

import numpy as np

#: Default (train, test) fractions of the paper's evaluation (90 / 10 as in GR-ConvNet's Cornell protocol).
DEFAULT_FRACTIONS = (0.9, 0.1)


def _check_fractions(fractions: Sequence[float]) -> np.ndarray:
    f = np.asarray(fractions, dtype=float)
    if f.ndim != 1 or f.size < 1 or np.any(f < 0) or not np.isclose(f.sum(), 1.0):
        raise ValueError(f"fractions must be >= 0 and sum to 1, got {tuple(fractions)!r}")
    return f


def _cut(order: np.ndarray, fractions: np.ndarray) -> list[np.ndarray]:
    n = len(order)
    ends = np.round(np.cumsum(fractions) * n).astype(int)
    ends[-1] = n
    starts = np.concatenate([[0], ends[:-1]])
    return [order[s:e] for s, e in zip(starts, ends)]


def image_wise_split(n_images: int, *, fractions: Sequence[float] = DEFAULT_FRACTIONS, seed: int = 0) -> list[list[int]]:
    """Indices 0..n_images-1 shuffled with `seed` and cut into parts of `fractions`."""
    if n_images < 0:
        raise ValueError(f"n_images must be >= 0, got {n_images}")
    f = _check_fractions(fractions)
    order = np.random.default_rng(seed).permutation(n_images)
    return [sorted(int(i) for i in part) for part in _cut(order, f)]


def object_wise_split(
    object_keys: Sequence[Hashable | None], *, fractions: Sequence[float] = DEFAULT_FRACTIONS, seed: int = 0,
) -> list[list[int]]:
    """Image indices grouped by object key, objects shuffled with `seed` and cut into parts of `fractions`.

    Raises:
        ValueError: an image has no object key (None): object-wise splits need one for every image
            (e.g. Cornell needs its object-id mapping; Jacquard and cell samples have keys).
    """
    f = _check_fractions(fractions)
    missing = [i for i, k in enumerate(object_keys) if k is None]
    if missing:
        raise ValueError(f"{len(missing)} images have no object key (first: index {missing[0]}); "
                         "object-wise splits need an object key for every image")
    distinct = sorted(set(object_keys), key=repr)  # sorted by repr: independent of first-seen order
    order = np.random.default_rng(seed).permutation(len(distinct))
    part_of = {}
    for part, objects in enumerate(_cut(order, f)):
        for o in objects:
            part_of[distinct[int(o)]] = part
    parts: list[list[int]] = [[] for _ in f]
    for i, key in enumerate(object_keys):
        parts[part_of[key]].append(i)
    return parts


#: Parts of `evaluation_split`.
EVALUATION_PARTS = ("train", "val", "test_image", "test_object")


def evaluation_split(
    object_keys: Sequence[Hashable | None], *, seed: int = 0, object_test_fraction: float = 0.1,
    image_test_fraction: float = 0.1, val_fraction: float = 0.05,
) -> dict[str, list[int]]:
    """One split that serves both test protocols with a single training run.

    First the objects of `object_test_fraction` are held out ("test_object": objects never seen in
    training); of the remaining images, `image_test_fraction` ("test_image": new images of objects seen in
    training) and `val_fraction` ("val", for model selection) are drawn image-wise; the rest is "train".
    No image is in two parts. When no image has an object key, "test_object" is empty; "val" holds at
    least one image when `val_fraction` > 0 and training keeps at least one.
    """
    n = len(object_keys)
    if any(k is None for k in object_keys) or n == 0:
        rest, test_object = list(range(n)), []
    else:
        rest, test_object = object_wise_split(object_keys, fractions=(1.0 - object_test_fraction, object_test_fraction),
                                              seed=seed)
    train_frac = 1.0 - image_test_fraction - val_fraction
    if train_frac <= 0:
        raise ValueError(f"image_test_fraction + val_fraction must be < 1, got {image_test_fraction + val_fraction}")
    parts = image_wise_split(len(rest), fractions=(train_frac, val_fraction, image_test_fraction), seed=seed + 1)
    train, val, test_image = ([rest[i] for i in part] for part in parts)
    if val_fraction > 0 and not val and len(train) > 1:  # tiny datasets: still one validation image
        val = [train.pop()]
    return {"train": sorted(train), "val": sorted(val), "test_image": sorted(test_image), "test_object": sorted(test_object)}


__all__ = ["DEFAULT_FRACTIONS", "EVALUATION_PARTS", "evaluation_split", "image_wise_split", "object_wise_split"]
