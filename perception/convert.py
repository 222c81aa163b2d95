"""Convert a grasp dataset between the Cornell, Jacquard and cell layouts.

    python -m perception.convert --to cell data/cornell data/cornell_as_cell

The source layout is detected (`perception.formats.autodetect`). What each target keeps:
    cornell   rectangles as corners (category and object key are lost); stems `pcdXXXX` (the source
              id when it already is one, else `pcd` + the sample's index)
    jacquard  images resampled to 1024 x 1024 with an export record to map back (see
              `perception.formats.jacquard`); category lost; one directory per object key (or per image
              when the sample has none), stem = the source image id
    cell      `scene_XXXXX/` per sample (XXXXX = the sample's index in source order); all rectangle fields;
              the source image id and object key are kept in scene.json ("source_image_id", "object_key")
Depth is written as float32 metres unchanged (Jacquard: resampled, missing as 0).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from perception.exceptions import PerceptionError
from perception.formats import cell_format, cornell, jacquard
from perception.formats.autodetect import LAYOUTS, count_samples, detect_layout, iter_layout
from perception.formats.sample import GraspSample
from perception.output_paths import writable_directory, writable_file

_CORNELL_STEM = re.compile(r"pcd\d+")


class ConversionError(PerceptionError, ValueError):
    """A conversion that cannot run as asked (bad paths, unknown layout)."""


@dataclass(frozen=True)
class ConversionResult:
    source_layout: str
    target_layout: str
    samples: int
    rectangles: int


def write_sample(sample: GraspSample, dst: Path, layout: str, index: int) -> None:
    """Write one sample under `dst` in `layout` (naming rules in the module docstring)."""
    if layout == "cornell":
        stem = sample.image_id if _CORNELL_STEM.fullmatch(sample.image_id) else f"pcd{index:04d}"
        cornell.write_cornell_sample(dst, stem, rgb=sample.rgb, depth_m=sample.depth_m, rectangles=sample.rectangles)
    elif layout == "jacquard":
        folder = sample.object_key or sample.image_id
        jacquard.write_jacquard_sample(dst / folder, sample.image_id, rgb=sample.rgb, depth_m=sample.depth_m,
                                       rectangles=sample.rectangles)
    elif layout == "cell":
        cell_format.write_cell_sample(dst / cell_format.scene_dir_name(index), rgb=sample.rgb, depth_m=sample.depth_m,
                                      rectangles=sample.rectangles, object_key=sample.object_key,
                                      scene_record={"source_image_id": sample.image_id})
    else:
        raise ConversionError(f"unknown layout {layout!r}, expected one of {', '.join(LAYOUTS)}")


def _check_paths(src: Path, dst: Path) -> None:
    if not src.exists():
        raise ConversionError(f"source {src} does not exist")
    if not src.is_dir():
        raise ConversionError(f"source {src} is not a directory")
    src_r, dst_r = src.resolve(), dst.resolve()
    if src_r == dst_r:
        raise ConversionError(f"source and destination are the same directory ({src}): choose another destination")
    if src_r in dst_r.parents:
        raise ConversionError(f"destination {dst} is inside the source {src}: the output would be read as input")
    if dst.exists() and (not dst.is_dir() or any(dst.iterdir())):
        raise ConversionError(f"destination {dst} exists and is not an empty directory")


def convert(src: str | Path, dst: str | Path, *, to: str, progress: bool = True) -> ConversionResult:
    """Convert the dataset under `src` (layout detected) into `to` layout under `dst` (new or empty)."""
    src, dst = Path(src), Path(dst)
    if to not in LAYOUTS:
        raise ConversionError(f"unknown target layout {to!r}, expected one of {', '.join(LAYOUTS)}")
    _check_paths(src, dst)
    layout = detect_layout(src)
    total = count_samples(src, layout)
    dst.mkdir(parents=True, exist_ok=True)
    n_rects = 0
    n = 0
    for index, sample in enumerate(tqdm(iter_layout(src, layout), total=total, unit="sample",
                                        desc=f"{layout} -> {to}", disable=not progress)):
        write_sample(sample, dst, to, index)
        n_rects += len(sample.rectangles)
        n += 1
    return ConversionResult(layout, to, n, n_rects)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m perception.convert", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="The source layout is detected from its label files.")
    parser.add_argument("--to", required=True, choices=LAYOUTS, help="layout to write")
    parser.add_argument("src", type=Path, help="source dataset directory (Cornell, Jacquard or cell layout)")
    parser.add_argument("dst", type=writable_directory, help="destination directory (created; must be new or empty)")
    parser.add_argument("--summary-json", type=writable_file, default=None, help="also write the summary as JSON here")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        result = convert(args.src, args.dst, to=args.to, progress=not args.no_progress)
    except PerceptionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    summary = {"source_layout": result.source_layout, "target_layout": result.target_layout,
               "samples": result.samples, "rectangles": result.rectangles, "src": str(args.src), "dst": str(args.dst)}
    print(f"converted {result.samples} samples ({result.rectangles} rectangles) "
          f"from {result.source_layout} to {result.target_layout}: {args.dst}")
    if args.summary_json is not None:
        args.summary_json.write_text(json.dumps(summary, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
