"""Score detector weights on held-out scenes: per-class precision, recall, AP50, AP50-95 (Table 3) and ms/frame.

    python -m perception.evaluate_detector --weights perception/weights/detector.pt --data data/cell2000 \
        --split all --json runs/detector/test_metrics.json --card perception/weights/detector.md

--split image: the test_image part of `perception.experiment_data.dataset_parts` (held-out scenes of
objects also seen in training); object: test_object (held-out object pools); all: both, reported apart.
Neither part is ever read by training. Metrics: `perception.detection.metrics` (COCO-style matching, 101-point
AP, ignore rule of the weights' config). Precision / recall are at --score-threshold; AP uses all detections
above 0.001. Latency: `Detector.detect` on camera images (batch 1, resize + network + NMS), median over
--timing-frames frames, for the chosen precision and, when that is the fast path, also for fp32.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import torch

from perception import fast_path
from perception.detection.dataset import load_scene_cache, scene_dirs
from perception.detection.detector import SCORE_THRESHOLD, Detector
from perception.detection.evaluation import evaluate_detector_on, time_detect
from perception.detection.metrics import format_table
from perception.exceptions import DatasetError, PerceptionError
from perception.experiment_data import dataset_parts
from perception.formats.image_files import read_depth_tiff, read_rgb_png
from perception.output_paths import writable_file

SPLITS = {"image": ["test_image"], "object": ["test_object"], "all": ["test_image", "test_object"]}
CARD_MARK = "<!-- evaluate_detector -->"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m perception.evaluate_detector", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--weights", type=Path, default=Path("perception/weights/detector.pt"),
                   help="detector weights (default: perception/weights/detector.pt)")
    p.add_argument("--data", required=True, type=Path, help="cell dataset root")
    p.add_argument("--split", choices=sorted(SPLITS), default="all", help="held-out part(s) to score (default: all)")
    p.add_argument("--split-seed", type=int, default=0, help="seed of the split; must be the training one (default: 0)")
    p.add_argument("--seed", type=int, default=0, help="torch seed (evaluation is deterministic; kept for the CLI contract)")
    p.add_argument("--json", type=writable_file, default=None, help="write the metrics here as JSON")
    p.add_argument("--card", type=writable_file, default=None, help="add / replace the test tables in this model card")
    p.add_argument("--precision", choices=fast_path.PRECISIONS, default="auto", help="inference precision (default: auto)")
    p.add_argument("--score-threshold", type=float, default=SCORE_THRESHOLD,
                   help=f"operating point of precision / recall (default: {SCORE_THRESHOLD})")
    p.add_argument("--threads", type=int, default=2, help="torch threads (default: 2)")
    p.add_argument("--timing-frames", type=int, default=50, help="frames timed per precision (0: no timing; default: 50)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    if args.split_seed < 0:
        p.error("--split-seed must be >= 0")
    return args


def _card_section(results: dict) -> str:
    lines = [CARD_MARK, "## Measured on held-out test scenes", "",
             f"Command: `{results['command']}`", ""]
    for name, r in results["parts"].items():
        lines += [format_table(r, title=f"**{name}** ({r['images']} scenes, precision / recall at score "
                                        f">= {r['score_threshold']}, AP 101-point COCO-style):"), ""]
    if results.get("timing"):
        lines += ["Latency of `Detector.detect` (batch 1, resize + network + NMS, "
                  f"{results['threads']} torch threads, {results['machine']}):", "",
                  "| precision | median ms | mean ms | p90 ms |", "|---|---:|---:|---:|"]
        for prec, t in results["timing"].items():
            lines.append(f"| {prec} | {t['median_ms']:.1f} | {t['mean_ms']:.1f} | {t['p90_ms']:.1f} |")
        lines.append("")
    lines.append(CARD_MARK)
    return "\n".join(lines)


def update_card(path: Path, section: str) -> None:
    text = path.read_text() if path.is_file() else ""
    pattern = re.compile(re.escape(CARD_MARK) + r".*?" + re.escape(CARD_MARK), re.S)
    text = pattern.sub(lambda _: section, text) if pattern.search(text) else text.rstrip() + "\n\n" + section
    path.write_text(text.rstrip() + "\n")


def evaluate(args: argparse.Namespace) -> dict:
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    detector = Detector.load(args.weights, precision=args.precision)
    samples, parts = dataset_parts(args.data, split_seed=args.split_seed)
    dirs = scene_dirs(args.data)
    if len(dirs) != len(samples):
        raise DatasetError(args.data, f"{len(dirs)} scene directories but {len(samples)} grasp samples")
    cfg = detector.config
    results: dict = {"weights": str(args.weights), "data": str(args.data), "split": args.split,
                     "split_seed": args.split_seed, "precision": detector.precision, "threads": args.threads,
                     "machine": "x86_64 CPU" if sys.platform.startswith("linux") else sys.platform,
                     "command": "python -m perception.evaluate_detector " + " ".join(
                         a for a in (sys.argv[1:] if sys.argv and "evaluate_detector" in sys.argv[0] else [])),
                     "parts": {}}
    for part in SPLITS[args.split]:
        cache = load_scene_cache([dirs[i] for i in parts[part]], input_wh=(cfg.input_width_px, cfg.input_height_px),
                                 min_visible_px=cfg.min_visible_px, height_channel=cfg.height_channel, what=part,
                                 progress=not args.quiet)
        results["parts"][part] = evaluate_detector_on(detector, cache, progress=not args.quiet,
                                                      score_threshold=args.score_threshold)
    if args.timing_frames > 0:
        frames = [(read_rgb_png(dirs[i] / "rgb.png"), read_depth_tiff(dirs[i] / "depth.tiff") if cfg.height_channel
                   else None) for i in parts[SPLITS[args.split][0]][: args.timing_frames]]
        precisions = [detector.precision] + (["fp32"] if detector.precision == "fast" else [])
        results["timing"] = {}
        for prec in precisions:
            det = detector if prec == detector.precision else Detector.load(args.weights, precision=prec)
            results["timing"][prec] = time_detect(det, frames)
    return results


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    fast_path.keep_freed_memory()  # ms per frame as the cell runs it
    try:
        results = evaluate(args)
    except PerceptionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for name, r in results["parts"].items():
        print(format_table(r, title=f"{name}: {r['images']} scenes"))
        print()
    for prec, t in results.get("timing", {}).items():
        print(f"{prec}: {t['median_ms']:.1f} ms per frame (median of {t['frames']}, {args.threads} threads)")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=1))
    if args.card is not None:
        update_card(args.card, _card_section(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
