"""Inference benchmark of the grasp networks at 224x224, batch 1: fp32 eager against the fast path and the FFT form.

    python -m perception.benchmark --weights perception/weights/cegrnet.pt perception/weights/grconvnet.pt \
        --data data/cell2000

For each weights file: median and p90 ms of one forward pass in fp32 eager, in fp32 with the last 9x9 layer
computed by FFT (`perception.fft_convolution`, what precision "auto" runs on a CPU without bf16) and on the
fast path (bf16 autocast + channels_last, the BatchNorms folded with bf16 biases and the heads merged, as the
cell runs it; also unfused, and with the FFT layers where bf16 runs in hardware), and, on --images test
images (the test part of --data that --split names, image-wise by default), how far the top grasp decoded by
each lies from the fp32 eager one (centre px, angle deg, same class). Each image outside 2 px and 5 deg is a
miss of one of two kinds: "peak order", where the two precisions rank different peaks first
(given with fp32's gap between its two best ranking scores: a near-tie turns on rounding), or "angle", the
same peak with another angle (given with fp32's angle confidence there: where the angle head is unsure, a
small change of cos 2theta and sin 2theta turns the angle). Without --data, random inputs are timed and the
agreement check is skipped.

To tell the CPU's limit from the network's: the GFLOP of one pass (`perception.model_flops`), the rate
each precision reaches, and the rate of a large matmul in fp32 and bf16 on this CPU (a reference for
what its cores sustain; tuned convolutions may come near it, rarely far above), with the pass time that
rate would give. Timings depend on the machine and its load: run it on an idle machine.

On a CPU without bf16 in hardware the fast path is emulated and tens of times slower than fp32 (about 6 s a
pass on a 2-core AVX2 CPU), so it is timed with 5 passes (EMULATED_REPEATS) unless --repeats is given; the
agreement check still decodes every image on it. Progress bars show how far each part is.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from perception import fast_path
from perception.exceptions import PerceptionError
from perception.experiment_data import SPLIT_PARTS, dataset_parts, read_part
from perception.grasp_dataset import GraspDataset
from perception.grasp_decoding import DEFAULT_RANKING, decode_grasps, postprocess, ranking_scores
from perception.grasp_network import GraspNetwork
from perception.grasp_rectangle import GraspRectangle
from perception.model_flops import convolution_flops
from perception.output_paths import writable_file
from perception.rectangle_metric import angle_difference_rad
from perception.weights_io import load_weights

#: Agreement the issue asks for between the fast path and fp32 on the top grasp.
MAX_CENTRE_PX = 2.0
MAX_ANGLE_DEG = 5.0

#: How the output names each setting (JSON key).
SETTING_NAMES = {"fp32": "fp32 eager", "fp32_fft": "fp32, the last layer by FFT",
                 "fast": "fast path (fused, as the cell runs it)", "fast_unfused": "fast path unfused",
                 "fast_fft": "fast path, the last layer by FFT"}

#: JSON key of each setting's top-grasp agreement with fp32 eager.
AGREEMENT_KEYS = {"fast": "agreement", "fast_unfused": "agreement_fast_unfused", "fp32_fft": "agreement_fft",
                  "fast_fft": "agreement_fast_fft"}

#: Side of the square matmul that measures the CPU's arithmetic rate.
MATMUL_SIZE = 2048

#: Default number of timed passes: on a fast path in hardware bf16, and on an emulated one.
REPEATS = 30
EMULATED_REPEATS = 5


def matmul_gflops(dtype: torch.dtype, size: int, repeats: int = 5) -> float:
    """GFLOP/s of a (size x size) @ (size x size) matmul in `dtype` on this CPU (median of `repeats`)."""
    g = torch.Generator().manual_seed(0)
    a, b = (torch.rand(size, size, generator=g).to(dtype) for _ in range(2))
    torch.matmul(a, b)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        torch.matmul(a, b)
        times.append(time.perf_counter() - t0)
    return 2 * size ** 3 / float(np.median(times)) / 1e9


def rate_text(gflops: float) -> str:
    """A GFLOP/s figure for print: whole numbers from 10 on, three significant digits below (never "0")."""
    return f"{gflops:.0f}" if gflops >= 10 else f"{gflops:.3g}"


def time_forward(net: GraspNetwork, inputs: list[torch.Tensor], repeats: int, desc: str = "time",
                 progress: bool = False) -> dict:
    """Median and p90 ms of `repeats` forward passes, after up to 3 warm-up passes."""
    warmup = min(3, len(inputs))
    bar = tqdm(total=warmup + repeats, desc=desc, unit="pass", disable=not progress, leave=False)
    for x in inputs[:warmup]:
        net.forward(x)
        bar.update(1)
    times = []
    for i in range(repeats):
        x = inputs[i % len(inputs)]
        t0 = time.perf_counter()
        net.forward(x)
        times.append((time.perf_counter() - t0) * 1e3)
        bar.update(1)
    bar.close()
    return {"ms_median": float(np.median(times)), "ms_p90": float(np.percentile(times, 90)), "runs": repeats}


@dataclass(frozen=True)
class TopGrasp:
    """The top decoded grasp of an image (the default decoding), with what tells how firmly it is on top:
    score_gap, its ranking score less the second peak's (None when there is one peak), and the angle
    confidence at its centre (`perception.grasp_decoding.PredictedMaps.angle_confidence`)."""

    rectangle: GraspRectangle
    score_gap: float | None
    angle_confidence: float


def top_grasp(raw: dict[str, np.ndarray]) -> TopGrasp | None:
    """The `TopGrasp` of one image's raw maps (batch of one), None where no grasp is found."""
    maps = postprocess(raw, index=0)
    grasps = decode_grasps(maps, max_grasps=2)  # the same candidates, and so the same first, as max_grasps=1
    if not grasps:
        return None
    peaks = np.array([[int(g.v_px), int(g.u_px)] for g in grasps])
    scores = ranking_scores(maps, peaks, DEFAULT_RANKING)
    gap = float(scores[0] - scores[1]) if len(scores) > 1 else None
    return TopGrasp(grasps[0], gap, float(maps.angle_confidence[peaks[0, 0], peaks[0, 1]]))


def top_grasps(net: GraspNetwork, inputs: list[torch.Tensor], desc: str = "decode", progress: bool = False):
    """The `TopGrasp` of each input (None where none is found)."""
    return [top_grasp(net.forward(x)) for x in tqdm(inputs, desc=desc, unit="image", disable=not progress, leave=False)]


def agreement(a: list[TopGrasp | None], reference: list[TopGrasp | None]) -> dict:
    """Centre distance (px), angle difference (deg) and class agreement of paired top grasps, and each miss
    (outside MAX_CENTRE_PX or MAX_ANGLE_DEG) with its kind and the reference's score gap and angle confidence."""
    d_px, d_deg, same_class, misses, missing = [], [], [], [], 0
    for i, (ta, tr) in enumerate(zip(a, reference)):
        if ta is None or tr is None:
            missing += int((ta is None) != (tr is None))
            continue
        ga, gr = ta.rectangle, tr.rectangle
        px = float(np.hypot(ga.u_px - gr.u_px, ga.v_px - gr.v_px))
        deg = math.degrees(angle_difference_rad(ga.theta_rad, gr.theta_rad))
        d_px.append(px)
        d_deg.append(deg)
        same_class.append(ga.category == gr.category)
        if px > MAX_CENTRE_PX or deg > MAX_ANGLE_DEG:
            misses.append({"image": i, "kind": "peak order" if px > MAX_CENTRE_PX else "angle", "centre_px": px,
                           "angle_deg": deg, "reference_score_gap": tr.score_gap,
                           "reference_angle_confidence": tr.angle_confidence})
    return {"images": len(a), "compared": len(d_px), "one_side_missing": missing,
            "within_2px_5deg": len(d_px) - len(misses), "max_centre_px": max(d_px, default=0.0),
            "max_angle_deg": max(d_deg, default=0.0), "same_class": int(sum(same_class)), "misses": misses}


def miss_text(miss: dict) -> str:
    """A miss of `agreement` in a few words: its kind, with fp32's score gap or angle confidence."""
    if miss["kind"] == "angle":
        return (f"angle, {miss['angle_deg']:.1f} deg off where fp32's angle confidence is "
                f"{miss['reference_angle_confidence']:.2f}")
    gap = miss["reference_score_gap"]
    where = f"{miss['centre_px']:.1f} px away"
    return f"peak order, {where}; fp32's two best scores {gap:.4f} apart" if gap is not None else f"peak order, {where}"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m perception.benchmark", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--weights", nargs="+", type=Path, default=[Path("perception/weights/cegrnet.pt"),
                                                                 Path("perception/weights/grconvnet.pt")])
    p.add_argument("--data", type=Path, default=None, help="dataset root for real test images (optional)")
    p.add_argument("--split", choices=("image", "object", "all"), default="image",
                   help="which images of --data the agreement check takes: the image-wise or object-wise test "
                        "part (as perception.evaluate) or every scene (default: image)")
    p.add_argument("--images", type=int, default=50, help="test images for the agreement check (default: 50)")
    p.add_argument("--repeats", type=int, default=None,
                   help=f"timed forward passes per setting (default: {REPEATS}; an emulated fast path: "
                        f"{EMULATED_REPEATS})")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    p.add_argument("--keep-freed-memory", action=argparse.BooleanOptionalAction, default=True,
                   help="let malloc keep freed blocks for the next pass, as the cell and perception.evaluate do "
                        "(fast_path.keep_freed_memory; default: on; --no-keep-freed-memory times the "
                        "C library's default)")
    p.add_argument("--json", type=writable_file, default=None, help="write the figures here")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    if args.images < 1 or (args.repeats is not None and args.repeats < 1):
        p.error("--images and --repeats must be >= 1")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    try:
        models = [(path, *load_weights(path)[:2]) for path in args.weights]
        if args.data is not None:
            lazy, parts = dataset_parts(args.data)
            indices = list(range(len(lazy))) if args.split == "all" else parts[SPLIT_PARTS[args.split]]
            if not indices:
                raise PerceptionError(f"{args.data}: the {args.split!r} split is empty; try --split all")
            samples = read_part(lazy, indices[: args.images], what="test images", progress=False)
            dataset = GraspDataset(samples, train=False)
            inputs = [dataset[i]["input"][None] for i in range(len(dataset))]
        else:
            g = torch.Generator().manual_seed(0)
            inputs = [torch.rand(1, 4, 224, 224, generator=g) * 2 - 1 for _ in range(5)]
    except PerceptionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    native = fast_path.bf16_supported()
    kept = fast_path.keep_freed_memory() if args.keep_freed_memory else False
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, bf16 in hardware: {native}"
          + ("" if native else " (the fast path below emulates bf16; precision 'auto' picks fp32 on this CPU)")
          + f", freed memory kept: {kept}")
    repeats = {"fp32": args.repeats or REPEATS, "fast": args.repeats or (REPEATS if native else EMULATED_REPEATS)}
    if repeats["fast"] < repeats["fp32"]:
        print(f"the emulated fast path is timed with {repeats['fast']} passes (--repeats sets both)")
    bf16_size = MATMUL_SIZE if native else MATMUL_SIZE // 4  # emulated at 2048: under 0.5 GFLOP/s, over 30 s a matmul
    matmul = {"fp32": matmul_gflops(torch.float32, MATMUL_SIZE), "bf16": matmul_gflops(torch.bfloat16, bf16_size)}
    print(f"a {MATMUL_SIZE}x{MATMUL_SIZE} matmul here: fp32 {rate_text(matmul['fp32'])} GFLOP/s, bf16 "
          f"{rate_text(matmul['bf16'])} GFLOP/s" + ("" if native else f" (bf16 at {bf16_size}x{bf16_size})"))
    progress = not args.quiet
    # (JSON key, precision, convolution, fused): fp32 eager is the reference; the FFT form of the large-kernel
    # layers (`perception.fft_convolution`) in fp32, and on the fast path where bf16 runs in hardware; the fast
    # path as the cell runs it (BatchNorms folded, heads merged: `perception.models.inference_fusion`) and
    # unfused, the network as trained.
    settings = [("fp32", "fp32", "direct", False), ("fp32_fft", "fp32", "fft", False), ("fast", "fast", "direct", True),
                ("fast_unfused", "fast", "direct", False)]
    if native:
        settings.append(("fast_fft", "fast", "fft", True))
    results = []
    for path, model, config in models:
        gflop = sum(convolution_flops(model, tuple(inputs[0].shape)).values()) / 1e9
        entry = {"weights": str(path), "model": config.name, "gflop_per_pass": gflop, "matmul_gflops": matmul,
                 "matmul_size": {"fp32": MATMUL_SIZE, "bf16": bf16_size}, "bf16_in_hardware": native,
                 "freed_memory_kept": kept}
        nets = {}
        for key, precision, convolution, fused in settings:
            nets[key] = GraspNetwork(copy.deepcopy(model), config, precision=precision, convolution=convolution,
                                     fused=fused)
            entry[key] = time_forward(nets[key], inputs, repeats[precision], desc=f"{path.name} {key}",
                                      progress=progress)
            entry[key]["gflops"] = gflop / entry[key]["ms_median"] * 1e3
        lines = [f"{path.name} ({config.name}, {gflop:.1f} GFLOP per pass; at the bf16 matmul rate "
                 f"{gflop / matmul['bf16'] * 1e3:.1f} ms):"]
        for key in nets:
            t = entry[key]
            lines.append(f"  {SETTING_NAMES[key]:<38} {t['ms_median']:6.1f} ms median (p90 {t['ms_p90']:.1f}; "
                         f"{t['gflops']:.0f} GFLOP/s)")
        if args.data is not None:
            reference = top_grasps(nets["fp32"], inputs, desc=f"{path.name} top grasp, fp32", progress=progress)
            lines.append(f"  top grasp against fp32 eager's on {len(inputs)} test images ({args.split} split):")
            for key in nets:
                if key == "fp32":
                    continue
                a = entry[AGREEMENT_KEYS[key]] = agreement(
                    top_grasps(nets[key], inputs, desc=f"{path.name} top grasp, {key}", progress=progress), reference)
                lines.append(f"    {SETTING_NAMES[key]:<38} {a['within_2px_5deg']} within 2 px and 5 deg (max "
                             f"{a['max_centre_px']:.1f} px / {a['max_angle_deg']:.1f} deg), same class "
                             f"{a['same_class']}/{a['compared']}")
                lines += [f"      miss on image {m['image']}: {miss_text(m)}" for m in a["misses"]]
        print("\n".join(lines))
        results.append(entry)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
