"""The dataset parts that training and evaluation share: one seeded `evaluation_split` of a dataset root."""

from __future__ import annotations

from pathlib import Path

from tqdm import tqdm

from perception.exceptions import DatasetError, EmptyDatasetError
from perception.formats.autodetect import LazySamples
from perception.formats.sample import GraspSample
from perception.splits import evaluation_split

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


def read_part(samples: LazySamples, indices: list[int], *, what: str, progress: bool = True) -> list[GraspSample]:
    """The samples of `indices` read into memory, with a progress bar."""
    return [samples[i] for i in tqdm(indices, desc=f"reading {what}", unit="scene", disable=not progress, leave=False)]
