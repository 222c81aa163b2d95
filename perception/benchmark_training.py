"""Training-cost benchmark of a grasp network: data loading per item, one optimiser step, and what a run
of --steps steps would take at those rates.

    python -m perception.benchmark_training --data data/cell2000 [--model cegrnet] [--device cpu]

Measures, on this machine:
    loader:  ms to build one augmented training item (`GraspDataset`, train=True) in this process, the work
             each --workers process of `perception.train` does;
    step:    seconds of one optimiser step (forward, Eq. 9 loss, backward, Adam) on a batch of real items,
             for each precision the device offers (fp32, and the fast path where bf16 runs natively), with
             the last 9x9 layer by direct convolution and by FFT (`perception.train --convolution`);
             The JSON holds the direct steps under "precisions" and the FFT ones under "fft_convolution".
    run:     --steps x max(step, batch x loader / workers): the wall time of a training run when the
             loaders keep up or not (an estimate from the two measured rates; it leaves out validation and
             that loader processes and the step may share the same cores).
Timings depend on the machine and its load: run it on an idle machine.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from perception import fast_path
from perception.exceptions import PerceptionError
from perception.experiment_data import dataset_parts, read_part
from perception.grasp_dataset import GraspDataset, collate_grasp_batch
from perception.losses import LossWeights, grasp_loss
from perception.models import MODEL_NAMES, ModelConfig, build_model
from perception.output_paths import writable_file


def time_loader(dataset: GraspDataset, items: int) -> dict:
    """ms per augmented item over `items` items (after two warm-up items)."""
    for i in range(min(2, len(dataset))):
        dataset[i]
    times = []
    for i in range(items):
        t0 = time.perf_counter()
        dataset[i % len(dataset)]
        times.append((time.perf_counter() - t0) * 1e3)
    return {"ms_median": float(np.median(times)), "ms_mean": float(np.mean(times)), "items": items}


def time_steps(model_name: str, batch: dict, precision: str, device: torch.device, steps: int,
               convolution: str = "direct") -> dict:
    """Seconds per optimiser step on `batch` (after one warm-up step), for a freshly built model."""
    torch.manual_seed(0)
    model = fast_path.prepare_model(build_model(ModelConfig(name=model_name)).to(device), convolution).train()
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    sparsity = getattr(model, "sparsity_penalty", None)
    x = fast_path.prepare_input(batch["input"].to(device))
    targets = {k: v.to(device) for k, v in batch["targets"].items()}
    times = []
    for i in range(steps + 1):
        t0 = time.perf_counter()
        with fast_path.autocast(precision, device):
            outputs = model(x)
        loss, _ = grasp_loss(outputs, targets, LossWeights(), sparsity_penalty=sparsity() if sparsity else None)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        float(loss.detach())  # waits for the device
        if i:
            times.append(time.perf_counter() - t0)
    return {"s_median": float(np.median(times)), "steps": steps}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m perception.benchmark_training", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--data", type=Path, required=True, help="dataset root (its training part is used)")
    p.add_argument("--model", choices=MODEL_NAMES, default="cegrnet", help="network (default: cegrnet)")
    p.add_argument("--device", type=fast_path.device_argument, default="cpu", metavar="{cpu,cuda,cuda:N,auto}",
                   help="where the steps run (default: cpu)")
    p.add_argument("--batch-size", type=int, default=8, help="images per step (default: 8)")
    p.add_argument("--items", type=int, default=40, help="training items timed for the loader (default: 40)")
    p.add_argument("--repeats", type=int, default=3, help="timed optimiser steps per precision (default: 3)")
    p.add_argument("--steps", type=int, default=6500, help="run length for the estimate (default: 6500, the card's)")
    p.add_argument("--workers", type=int, default=1, help="loader processes assumed for the estimate (default: 1)")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    p.add_argument("--json", type=writable_file, default=None, help="write the figures here")
    args = p.parse_args(argv)
    for name in ("batch_size", "items", "repeats", "steps", "workers"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.threads:
        torch.set_num_threads(args.threads)
    fast_path.keep_freed_memory()  # as perception.train does
    try:
        lazy, parts = dataset_parts(args.data)
        n = max(args.items, args.batch_size)
        samples = read_part(lazy, parts["train"][:n], what="training scenes", progress=False)
    except PerceptionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if len(samples) < args.batch_size:
        print(f"error: {args.data}: only {len(samples)} training images, fewer than one batch", file=sys.stderr)
        return 2
    dataset = GraspDataset(samples, train=True, seed=0)
    device = args.device
    native = fast_path.resolve_precision("auto", device) == "fast"
    print(f"torch {torch.__version__}, device {device}, {torch.get_num_threads()} threads, "
          f"bf16 natively: {native}")
    loader = time_loader(dataset, args.items)
    print(f"loader: {loader['ms_median']:.1f} ms per item median ({loader['ms_mean']:.1f} mean, "
          f"{loader['items']} items, one process)")
    batch = collate_grasp_batch([dataset[i] for i in range(args.batch_size)])
    result = {"model": args.model, "device": str(device), "threads": torch.get_num_threads(),
              "batch_size": args.batch_size, "loader": loader, "precisions": {}, "fft_convolution": {}}
    loader_s_per_batch = args.batch_size * loader["ms_mean"] / 1e3 / args.workers
    settings = [(p, c) for p in (("fp32", "fast") if native else ("fp32",)) for c in ("direct", "fft")]
    for precision, convolution in settings:
        step = time_steps(args.model, batch, precision, device, args.repeats, convolution)
        run_s = args.steps * max(step["s_median"], loader_s_per_batch)
        bound = "the step" if step["s_median"] >= loader_s_per_batch else "data loading"
        step["estimated_run_min"] = run_s / 60
        step["bound_by"] = bound
        result["precisions" if convolution == "direct" else "fft_convolution"][precision] = step
        print(f"{precision}, {convolution} convolution: {step['s_median']:.2f} s per step of {args.batch_size} median; {args.steps} steps "
              f"with {args.workers} loader process(es): about {run_s / 60:.0f} min, bound by {bound}")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
