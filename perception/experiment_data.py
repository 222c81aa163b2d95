"""The dataset parts that training and evaluation share: one seeded `evaluation_split` of a dataset root."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from tqdm import tqdm

from perception.detection.dataset import scene_dirs
from perception.exceptions import DatasetError, EmptyDatasetError
from perception.formats.autodetect import LazySamples
from perception.formats.sample import GraspSample
from perception.splits import evaluation_split
from perception.training_run import dataset_seed

#: `--split` choices of the evaluation command and the parts they read.
SPLIT_PARTS = {"image": "test_image", "object": "test_object", "val": "val", "train": "train"}


def dataset_parts(root: str | Path, *, split_seed: int = 0) -> tuple[LazySamples, dict[str, list[int]]]:
    """The lazily read samples under `root` and their index parts (train, val, test_image, test_object)."""
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(root, "no such dataset directory", hint="make one with python -m perception.make_dataset")
    samples = LazySamples(root)
    if len(samples) == 0:
        raise EmptyDatasetError(root, "no labelled scene found")
    return samples, evaluation_split(samples.object_keys(), seed=split_seed)


def read_part(samples: Sequence[GraspSample], indices: list[int], *, what: str, progress: bool = True) -> list[GraspSample]:
    """The samples of `indices` read into memory, with a progress bar."""
    return [samples[i] for i in tqdm(indices, desc=f"reading {what}", unit="scene", disable=not progress, leave=False)]


class SamplesOnDisk(Sequence):
    """The samples of several (dataset, indices) parts, read from disk at each access, in order.

    The same samples as `read_part` of each part, concatenated, but only the one being read is in memory (a
    640 x 480 cell image with its depth and mask is about 2.5 MB), for training sets that do not fit in RAM.
    Reading one cell scene takes about 30 ms on one core."""

    def __init__(self, parts: Sequence[tuple[LazySamples, Sequence[int]]]) -> None:
        self._refs = [(samples, int(i)) for samples, indices in parts for i in indices]  # (dataset, index) pairs

    def __len__(self) -> int:
        return len(self._refs)

    def __getitem__(self, index: int | slice) -> GraspSample | SamplesOnDisk:  # type: ignore[override]
        if isinstance(index, slice):  # a part of them, still on disk
            return SamplesOnDisk([(samples, [i]) for samples, i in self._refs[index]])
        samples, i = self._refs[index]
        return samples[i]


class RepeatedSamples(Sequence):
    """`samples` with sample i appearing `counts[i]` times in a row (0: left out), read through on access.

    Each copy has its own index, so a `GraspDataset` over them draws each copy its own augmentation."""

    def __init__(self, samples: Sequence[GraspSample], counts: Sequence[int]) -> None:
        if len(counts) != len(samples):
            raise ValueError(f"{len(counts)} counts for {len(samples)} samples")
        if any(int(c) < 0 for c in counts):
            raise ValueError("repeat counts must be >= 0")
        self._samples = samples
        self._source = np.repeat(np.arange(len(samples)), np.asarray(counts, dtype=np.int64))

    def __len__(self) -> int:
        return len(self._source)

    def __getitem__(self, index):  # type: ignore[override]
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        return self._samples[int(self._source[index])]


def clutter_repeat_counts(levels: Sequence[str | None], repeat_by_level: dict[str, int]) -> list[int]:
    """How often each training sample appears per epoch: `repeat_by_level[level]` for its clutter level, 1 for
    levels not named. ValueError where a named level is in no sample, or where some sample records no level."""
    if not repeat_by_level:
        return [1] * len(levels)
    unknown = [i for i, level in enumerate(levels) if level is None]
    if unknown:
        raise ValueError(f"{len(unknown)} of {len(levels)} training samples record no clutter level "
                         "(only cell scenes made by perception.make_dataset do)")
    absent = sorted(set(repeat_by_level) - set(levels))
    if absent:
        raise ValueError(f"no training sample has clutter level {', '.join(map(repr, absent))} "
                         f"(the levels there: {', '.join(sorted(set(levels)))})")
    return [repeat_by_level.get(level, 1) for level in levels]


def extra_training_sets(data: Path, extra: list[Path], *, option: str = "--extra-train") -> list[dict]:
    """The extra datasets that `option` names: each one's root, scene directories, scene count and dataset seed.

    A dataset made with --data's own seed would repeat its scenes, held-out ones included: refused."""
    out = []
    own_seed = dataset_seed(data)
    for root in extra:
        if root.resolve() == data.resolve():
            raise DatasetError(root, f"is --data itself; {option} takes other datasets")
        dirs = scene_dirs(root)
        if not dirs:
            raise DatasetError(root, "no scene directory (scene_XXXXX/) found", hint="make one with python -m perception.make_dataset")
        seed = dataset_seed(root)
        if seed is not None and seed == own_seed:
            raise DatasetError(root, f"was made with --data's dataset seed ({seed}), so it repeats --data's scenes "
                               "(held-out ones included)", hint="make it with another --seed")
        out.append({"data": str(root), "scenes": len(dirs), "dataset_seed": seed, "dirs": dirs})
    return out


def validation_sets(data: Path, val_data: list[Path], extra: list[dict]) -> list[dict]:
    """The --val-data datasets (as `extra_training_sets` gives them), refused where they could hold training
    scenes: --data itself, an --extra-train set, or a set made with the dataset seed of either."""
    out = extra_training_sets(data, val_data, option="--val-data")
    for v in out:
        for e in extra:
            if Path(v["data"]).resolve() == Path(e["data"]).resolve():
                raise DatasetError(v["data"], "is also --extra-train data; validation must be held out")
            if v["dataset_seed"] is not None and v["dataset_seed"] == e["dataset_seed"]:
                raise DatasetError(v["data"], f"was made with the dataset seed of --extra-train {e['data']} "
                                   f"({e['dataset_seed']}), so it repeats training scenes", hint="make it with another --seed")
    return out


def extra_set_records(extra: list[dict]) -> list[dict]:
    """The extra training datasets as a run records them: root, scene count and dataset seed (no scene list)."""
    return [{k: v for k, v in e.items() if k != "dirs"} for e in extra]
