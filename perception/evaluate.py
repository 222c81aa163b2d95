"""Evaluate grasp-network weights on a dataset split: grasp accuracy, class accuracy, inference time.

    python -m perception.evaluate --weights perception/weights/cegrnet.pt perception/weights/grconvnet.pt \
        --data data/cell2000 --split image --json out/eval_image.json

--data D1 D2 ... scores the chosen split of each dataset as one pool (the JSON's "data" lists them). --split
image / object read the image-wise / object-wise test parts of the split that training used
(`perception.splits.evaluation_split`, same --split-seed): images never used in training. --split all scores
every scene under --data (for a dataset made only for testing). --split train scores the training part itself:
near the test figures, the network underfits (more optimisation may help, more data alone not); far above them,
it overfits. Grasp accuracy is the rectangle metric on the top-1 grasp; class accuracy compares the top grasp's
class with the class of the nearest ground-truth grasp (`perception.grasp_evaluation`), which also sorts the
wrong top-1 grasps by where they went wrong ("misses": far from every label, near one but for its angle or
opening, ...). Each grasp accuracy comes with its 95 % Wilson interval; with several weights, each after the
first is compared with the first on the same images (`perception.paired_comparison`: the images right with one
of the two only, and a sign test on them; "paired" in the JSON). ms_median is one batch-1 forward pass at
224x224 (with --views N, the N passes of one image's views together).

--views N averages the maps over N turned and mirrored copies of each image (`perception.test_time_views`):
test-time augmentation, N forward passes per image. The default, 1, is the paper's single pass.

--ranking chooses the top-1 grasp among the quality peaks (`perception.grasp_decoding`): "quality" is the
paper's (the highest quality); "angle_confidence", the default, weighs each peak's quality by how firmly the
angle head commits to one angle there.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import torch

from perception import fast_path
from perception.exceptions import PerceptionError
from perception.experiment_data import SPLIT_PARTS, dataset_parts, read_part
from perception.grasp_dataset import GraspDataset
from perception.grasp_decoding import DEFAULT_RANKING, RANKINGS
from perception.grasp_evaluation import NEAR_LABEL_PX, evaluate_network, time_inference
from perception.grasp_network import GraspNetwork
from perception.output_paths import writable_file
from perception.paired_comparison import accuracy_interval, paired_sign_test
from perception.weights_io import read_weights_file


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m perception.evaluate", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--weights", nargs="+", required=True, type=Path, help="one or more weights files")
    p.add_argument("--data", required=True, nargs="+", type=Path,
                   help="dataset root; several roots are scored as one pool (--split of each)")
    p.add_argument("--split", choices=("image", "object", "all", "val", "train"), default="image",
                   help="which images to score (default: image)")
    p.add_argument("--split-seed", type=int, default=0, help="seed of the split used in training (default: 0)")
    p.add_argument("--json", type=writable_file, default=None, help="write the results here")
    p.add_argument("--precision", choices=fast_path.PRECISIONS, default="auto", help="inference precision")
    p.add_argument("--convolution", choices=fast_path.CONVOLUTIONS, default="auto",
                   help="the last 9x9 layer by direct convolution or by FFT (perception.fft_convolution; the same fp32 "
                        "result up to rounding); default auto: FFT in fp32, direct on the bf16 fast path")
    p.add_argument("--views", type=int, choices=(1, 2, 4, 8), default=1,
                   help="test-time views averaged per image (default: 1, a single pass; see perception.test_time_views)")
    p.add_argument("--ranking", choices=RANKINGS, default=DEFAULT_RANKING,
                   help=f"how the top-1 grasp is chosen among the quality peaks (default: {DEFAULT_RANKING})")
    p.add_argument("--max-images", type=int, default=None, help="score at most N images of the split")
    p.add_argument("--timing-images", type=int, default=30, help="images timed for ms_median (default: 30)")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    if len(set(args.data)) < len(args.data):
        p.error("--data names a dataset twice")
    if args.max_images is not None and args.max_images < 1:
        p.error("--max-images must be >= 1")
    if args.split_seed < 0:
        p.error("--split-seed must be >= 0")
    if args.timing_images < 1:
        p.error("--timing-images must be >= 1")
    if args.threads is not None and args.threads < 1:
        p.error("--threads must be >= 1")
    return args


def split_images(args: argparse.Namespace) -> list:
    """The samples of --split of every --data root, in order, at most --max-images in all. With several roots, each
    image id is prefixed by its root ("data/cell_fresh40/scene_00012"), so that ids stay unique in the pool."""
    samples = []
    for root in args.data:
        lazy, parts = dataset_parts(root, split_seed=args.split_seed)
        indices = list(range(len(lazy))) if args.split == "all" else parts[SPLIT_PARTS[args.split]]
        if not indices:
            raise PerceptionError(f"{root}: the {args.split!r} split is empty (no held-out "
                                  f"{'objects' if args.split == 'object' else 'images'}); try --split all")
        if args.max_images:
            indices = indices[: args.max_images - len(samples)]
        part = read_part(lazy, indices, what=f"{args.split} split of {root}", progress=not args.quiet)
        if len(args.data) > 1:
            part = [dataclasses.replace(sample, image_id=f"{root}/{sample.image_id}") for sample in part]
        samples += part
        if args.max_images and len(samples) >= args.max_images:
            break
    return samples


def evaluate_weights(path: Path, dataset: GraspDataset, args: argparse.Namespace) -> dict:
    net = GraspNetwork.load(path, precision=args.precision, views=args.views, convolution=args.convolution)
    scores = evaluate_network(net, dataset, progress=not args.quiet, desc=f"evaluate {path.name}", ranking=args.ranking)
    timing = time_inference(net, dataset, images=args.timing_images)
    entry = {"weights": str(path), "model": net.config.name, "parameters": net.parameter_count,
             "split": args.split, "views": args.views, "ranking": args.ranking, "images": scores["images"],
             "images_without_truth": scores["images_without_truth"],
             "grasp_accuracy": scores["grasp_accuracy"],
             "grasp_accuracy_interval": (accuracy_interval(sum(scores["per_image"].values()), scores["images"])
                                         if scores["images"] else None),
             "class_accuracy": scores["class_accuracy"],
             "misses": scores["misses"], "wrong_on_unlabelled_objects": scores["wrong_on_unlabelled_objects"],
             "right_off_unlabelled_objects": scores["right_off_unlabelled_objects"], "by_clutter": scores["by_clutter"],
             **timing}
    if hasattr(net.model, "exchange_report"):
        entry["exchange"] = net.model.exchange_report()
    entry["per_image"] = scores["per_image"]
    return entry


def table(entries: list[dict]) -> str:
    rows = [("weights", "model", "split", "views", "ranking", "images", "grasp acc", "95 % interval", "class acc",
             "ms median", "precision")]
    for e in entries:
        interval = e.get("grasp_accuracy_interval")
        rows.append((Path(e["weights"]).name, e["model"], e["split"], str(e.get("views", 1)), e["ranking"], str(e["images"]),
                     f"{100 * e['grasp_accuracy']:.1f} %" if e["grasp_accuracy"] is not None else "-",
                     f"[{100 * interval[0]:.1f}, {100 * interval[1]:.1f}]" if interval else "-",
                     f"{100 * e['class_accuracy']:.1f} %" if e["class_accuracy"] is not None else "-",
                     f"{e['ms_median']:.1f}", e["precision"] + (" (FFT)" if e.get("convolution") == "fft" else "")
                     + (", fused" if e.get("fused") else "")))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    fast_path.keep_freed_memory()  # ms per inference as the cell runs it
    try:
        for path in args.weights:
            read_weights_file(path)  # fail fast on a bad file, before reading the data
        dataset = GraspDataset(split_images(args), train=False)
        entries = [evaluate_weights(path, dataset, args) for path in args.weights]
    except PerceptionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    first = entries[0]
    paired = [{"first": e["weights"], "second": first["weights"], **paired_sign_test(e["per_image"], first["per_image"])}
              for e in entries[1:] if e["images"] and first["images"]]
    print(table(entries))
    for c in paired:
        print(f"{c['first']} against {c['second']}: right on {c['only_first']} of {c['images']} images only with the "
              f"first, on {c['only_second']} only with the second (two-sided sign test on those, p = {c['p_value']:.3f})")
    for e in entries:
        m = e["misses"]
        print(f"{Path(e['weights']).name} wrong top-1 grasps: {sum(m.values())} of {e['images']}: "
              f"{m['far_from_labels']} farther than {NEAR_LABEL_PX:g} px from every label, "
              f"{m['near_label_angle']} near a label but for its angle, {m['near_label_opening']} but for its "
              f"opening, {m['near_label_other']} near a label otherwise, {m['no_grasp']} without a grasp; "
              f"{e['wrong_on_unlabelled_objects']} of them on an object without labels, where the best grasp off "
              f"such objects would be right {e['right_off_unlabelled_objects']} times")
        if e["by_clutter"]:
            print(f"{Path(e['weights']).name} grasp accuracy by clutter: " + ", ".join(
                f"{level} {100 * c['grasp_accuracy']:.1f} % of {c['images']}" for level, c in e["by_clutter"].items()))
        for i, r in enumerate(e.get("exchange") or []):
            print(f"{Path(e['weights']).name} exchange layer {i + 1}: {r['rgb_under_threshold']}/{r['channels'] // 2} RGB "
                  f"and {r['depth_under_threshold']}/{r['channels'] // 2} depth own-half gammas under the threshold; "
                  f"{r['rgb_from_depth']} RGB channels take depth, {r['depth_from_rgb']} depth channels take RGB")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        report = {"split": args.split, "data": [str(d) for d in args.data], "results": entries, "paired": paired}
        args.json.write_text(json.dumps(report, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
