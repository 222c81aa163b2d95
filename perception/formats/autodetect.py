"""Which dataset layout a directory holds ("cornell", "jacquard" or "cell"), and reading any of them.

Detection looks for each layout's grasp-label files below the root:
    cell      scene_XXXXX/grasps.txt
    cornell   pcdXXXXcpos.txt
    jacquard  <stem>_grasps.txt
A root holding files of more than one layout is refused (it is ambiguous), as is a root holding none.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Literal

from perception.exceptions import DatasetError, EmptyDatasetError
from perception.formats import cell_format, cornell, jacquard
from perception.formats.sample import GraspSample

Layout = Literal["cornell", "jacquard", "cell"]
LAYOUTS: tuple[str, ...] = ("cornell", "jacquard", "cell")

_FINDERS = {
    "cell": cell_format.find_cell_scenes,
    "cornell": cornell.find_cornell_samples,
    "jacquard": jacquard.find_jacquard_samples,
}


def detect_layout(root: str | Path) -> Layout:
    """The layout of the dataset under `root`.

    Raises:
        DatasetError: `root` is not a directory, or it holds samples of several layouts.
        EmptyDatasetError: no sample of any layout under `root`.
    """
    root = Path(root)
    if not root.is_dir():
        raise DatasetError(root, "dataset root is not a directory")
    found = []
    for name, finder in _FINDERS.items():
        try:
            finder(root)
        except EmptyDatasetError:
            continue
        found.append(name)
    if not found:
        raise EmptyDatasetError(root, "no sample of any known layout found",
                                hint="expected Cornell pcdXXXXcpos.txt, Jacquard <stem>_grasps.txt or "
                                     "cell scene_XXXXX/grasps.txt files")
    if len(found) > 1:
        raise DatasetError(root, f"holds samples of several layouts ({', '.join(found)})",
                           hint="point at a directory with one layout")
    return found[0]  # type: ignore[return-value]


def iter_layout(root: str | Path, layout: str) -> Iterator[GraspSample]:
    """Every sample under `root` read as `layout`."""
    if layout == "cornell":
        return cornell.iter_cornell(root)
    if layout == "jacquard":
        return jacquard.iter_jacquard(root)
    if layout == "cell":
        return cell_format.iter_cell(root)
    raise ValueError(f"unknown layout {layout!r}, expected one of {', '.join(LAYOUTS)}")


def count_samples(root: str | Path, layout: str | None = None) -> int:
    """Number of samples under `root` (layout detected when None), without reading images."""
    layout = detect_layout(root) if layout is None else layout
    if layout not in _FINDERS:
        raise ValueError(f"unknown layout {layout!r}, expected one of {', '.join(LAYOUTS)}")
    return len(_FINDERS[layout](root))


def iter_samples(root: str | Path) -> Iterator[GraspSample]:
    """Every sample under `root`, whatever its layout (detected first; see `detect_layout`)."""
    return iter_layout(root, detect_layout(root))


class LazySamples(Sequence):
    """The samples under `root` as a sequence that reads each sample from disk when indexed.

    Listing reads no image, so large datasets need not fit in memory; `object_keys` gives every
    sample's object key (for `perception.splits.object_wise_split`) from the paths and, for the cell
    layout, the small scene.json files. Order: sorted path order, as `iter_samples`.
    """

    def __init__(self, root: str | Path, layout: str | None = None) -> None:
        self.root = Path(root)
        self.layout = detect_layout(self.root) if layout is None else layout
        if self.layout not in _FINDERS:
            raise ValueError(f"unknown layout {self.layout!r}, expected one of {', '.join(LAYOUTS)}")
        self._refs = list(_FINDERS[self.layout](self.root))

    def __len__(self) -> int:
        return len(self._refs)

    def __getitem__(self, index):  # type: ignore[override]
        if isinstance(index, slice):
            return [self[i] for i in range(*index.indices(len(self)))]
        ref = self._refs[index]
        if self.layout == "cornell":
            return cornell.read_cornell_sample(*ref)
        if self.layout == "jacquard":
            return jacquard.read_jacquard_sample(*ref)
        return cell_format.read_cell_sample(ref)

    def object_keys(self) -> list[str | None]:
        """Object key of every sample, as the readers set it (Cornell: None), without reading images."""
        if self.layout == "cornell":
            return [None] * len(self._refs)
        if self.layout == "jacquard":
            return [directory.name for directory, _ in self._refs]
        return [cell_format.record_text(record, "object_key") or scene_dir.name
                for scene_dir, record in zip(self._refs, self._scene_records())]

    def clutter_levels(self) -> list[str | None]:
        """Clutter level of every sample as its scene.json records it (cell layout; otherwise None), without
        reading images."""
        if self.layout != "cell":
            return [None] * len(self._refs)
        return [cell_format.record_text(record, "clutter") for record in self._scene_records()]

    def _scene_records(self) -> list[dict]:
        return [cell_format.read_scene_record(cell_format.sample_paths(d)["scene"]) for d in self._refs]


def load_samples(root: str | Path) -> list[GraspSample]:
    """All samples under `root` in memory (see `iter_samples`)."""
    return list(iter_samples(root))


__all__ = ["LAYOUTS", "LazySamples", "Layout", "count_samples", "detect_layout", "iter_layout", "iter_samples", "load_samples"]
