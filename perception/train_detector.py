"""Train the YOLOv5-style detector (`perception.detection`) from scratch on a cell dataset.

    python -m perception.train_detector --data data/cell2000 --out runs/detector --steps 4000 --batch 32 \
        --seed 0 --weights-out perception/weights/detector.pt

Protocol: the split of `perception.experiment_data.dataset_parts` (seeded by --split-seed); training reads
only the train part, model selection only the val part; test_image and test_object stay unseen (score them
with python -m perception.evaluate_detector). The train and val scenes are resized once to the network input
and cached in memory (uint8). AdamW (weight decay on conv weights only), linear warm-up then a half cosine
to lr / 100, gradient-norm clip 10, an exponential moving average (EMA) of the weights as YOLOv5 (the EMA is
what is validated and saved). Loss: `perception.detection.loss`. Every --val-every steps and at the end the
EMA is scored on val (mAP50, mAP50-95); the best by YOLOv5's fitness 0.1 mAP50 + 0.9 mAP50-95 is OUT/best.pt.
OUT/last.pt holds the optimiser, EMA and random state for `--resume`. At the end: OUT/metrics.json,
OUT/training_curves.png, OUT/MODEL_CARD.md; --weights-out copies best.pt there with NAME.md (its model card) beside it.

Ignore rule: objects with visible_px < --min-visible-px (default 400 camera pixels) are neither targets nor
background in training, and neither misses nor false positives in evaluation.
Same command, same seed, same thread count: same weights.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from perception import fast_path
from perception.detection.config import MIN_VISIBLE_PX, STRIDES, DetectorConfig
from perception.detection.dataset import Augmentation, load_scene_cache, make_batch, scene_dirs
from perception.detection.detector import Detector
from perception.detection.evaluation import evaluate_detector_on
from perception.detection.loss import DetectionLoss
from perception.detection.model import YoloDetector, count_parameters
from perception.detection.weights import load_detector, save_detector
from perception.output_paths import writable_directory, writable_file
from perception.training_run import card_fields, card_summary, dataset_seed, write_run_outputs
from perception.exceptions import DatasetError, PerceptionError
from perception.experiment_data import dataset_parts, extra_set_records, extra_training_sets
from perception.weight_average import WeightAverage
from perception.weights_io import WeightsError


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m perception.train_detector", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--data", required=True, type=Path, help="cell dataset root (scene_XXXXX/ with rgb.png, boxes.json)")
    p.add_argument("--out", type=writable_directory, default=Path("runs/detector"),
                   help="run directory (default: runs/detector)")
    p.add_argument("--steps", type=int, default=4000, help="optimiser steps (default: 4000)")
    p.add_argument("--batch", "--batch-size", dest="batch", type=int, default=32, help="images per step (default: 32)")
    p.add_argument("--lr", type=float, default=2e-3, help="peak AdamW learning rate (default: 2e-3)")
    p.add_argument("--weight-decay", type=float, default=0.01, help="AdamW weight decay of conv weights (default: 0.01)")
    p.add_argument("--warmup", type=int, default=300, help="linear warm-up steps (default: 300)")
    p.add_argument("--ema-decay", type=float, default=0.998, help="EMA decay (ramped up over the first steps; default: 0.998)")
    p.add_argument("--seed", type=int, default=0, help="seed of initialisation, batch order and augmentation")
    p.add_argument("--split-seed", type=int, default=0, help="seed of the train/val/test split (default: 0)")
    p.add_argument("--val-every", type=int, default=500, help="validate and checkpoint every N steps (default: 500)")
    p.add_argument("--width", type=float, default=DetectorConfig.width, help="channel multiplier (default: 0.25)")
    p.add_argument("--depth", type=float, default=DetectorConfig.depth, help="C3 repeat multiplier (default: 0.33)")
    p.add_argument("--input-width", type=int, default=DetectorConfig.input_width_px, help="network input width px (default: 320)")
    p.add_argument("--input-height", type=int, default=DetectorConfig.input_height_px, help="network input height px (default: 256)")
    p.add_argument("--min-visible-px", type=int, default=MIN_VISIBLE_PX,
                   help=f"objects with fewer visible camera pixels are ignored (default: {MIN_VISIBLE_PX})")
    p.add_argument("--height-channel", action="store_true",
                   help="a fourth input channel: the height above the belt from depth.tiff")
    p.add_argument("--init-from", type=Path, default=None, metavar="WEIGHTS",
                   help="start from these detector weights (same architecture; an RGB detector's weights start a "
                        "--height-channel one, the height channel's stem weights at zero)")
    p.add_argument("--extra-train", type=Path, nargs="+", default=[], metavar="DIR",
                   help="more cell datasets whose every scene is training data (made with another dataset seed, so "
                        "that no scene or object of --data's held-out parts is in them)")
    p.add_argument("--no-augment", action="store_true", help="train without augmentation")
    p.add_argument("--max-train-scenes", type=int, default=None, help="use at most N training scenes (smoke runs)")
    p.add_argument("--precision", choices=fast_path.PRECISIONS, default="auto",
                   help="fast = bf16 autocast + channels_last; auto uses it when the CPU supports bf16")
    p.add_argument("--threads", type=int, default=2, help="torch threads (default: 2)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last.pt")
    p.add_argument("--weights-out", type=writable_file, default=None,
                   help="copy the best weights here at the end (+ model card)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    for name in ("steps", "batch", "val_every", "threads"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    if args.warmup < 0:
        p.error("--warmup must be >= 0")
    for name in ("seed", "split_seed"):
        if getattr(args, name) < 0:
            p.error(f"--{name.replace('_', '-')} must be >= 0")
    for name in ("lr", "width", "depth"):
        if not getattr(args, name) > 0:
            p.error(f"--{name.replace('_', '-')} must be > 0")
    if not args.weight_decay >= 0:
        p.error("--weight-decay must be >= 0")
    if not 0 <= args.ema_decay < 1:
        p.error("--ema-decay must be in [0, 1)")
    return args


def lr_factor(step: int, steps: int, warmup: int) -> float:
    """Learning-rate multiplier at `step` (0-based): linear warm-up, then half cosine from 1 to 0.01."""
    if warmup and step < warmup:
        return (step + 1) / warmup
    t = (step - warmup) / max(1, steps - warmup)
    return 0.01 + 0.99 * 0.5 * (1 + math.cos(math.pi * min(1.0, t)))


def make_optimizer(model: torch.nn.Module, lr: float, weight_decay: float) -> torch.optim.Optimizer:
    decay, no_decay = [], []
    for name, p in model.named_parameters():
        (decay if p.ndim == 4 and name.endswith("weight") else no_decay).append(p)
    return torch.optim.AdamW([{"params": decay, "weight_decay": weight_decay},
                              {"params": no_decay, "weight_decay": 0.0}], lr=lr, betas=(0.937, 0.999))


def plot_curves(history: list[dict], validations: list[dict], path: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_loss, ax_map) = plt.subplots(1, 2, figsize=(11, 4))
    steps = [h["step"] for h in history]
    for key in ("total", "box", "obj", "cls"):
        ax_loss.plot(steps, [h[key] for h in history], lw=1.2 if key == "total" else 0.8, label=key)
    ax_loss.set_yscale("log")
    ax_loss.set_xlabel("step")
    ax_loss.set_ylabel("training loss (mean over the logging interval)")
    ax_loss.legend()
    if validations:
        vs = [v["step"] for v in validations]
        ax_map.plot(vs, [v["map50"] for v in validations], "o-", label="val mAP50")
        ax_map.plot(vs, [v["map50_95"] for v in validations], "s-", label="val mAP50-95")
    ax_map.set_xlabel("step")
    ax_map.set_ylabel("validation mAP (EMA weights)")
    ax_map.set_ylim(0, 1)
    ax_map.grid(alpha=0.3)
    ax_map.legend(loc="lower right")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)



def card_headline(metrics: dict) -> dict:
    """The card's fields (`perception.training_run.card_fields`) of a run's metrics record."""
    best = metrics["best"] or {}
    return card_fields(command=metrics["commands"][-1], data=metrics["data"], data_seed=metrics["dataset_seed"],
                       steps=metrics["steps"],
                       metrics=f"validation mAP50 {best.get('map50', float('nan')):.3f}, mAP50-95 "
                               f"{best.get('map50_95', float('nan')):.3f} (best step {best.get('step')}); test "
                               "figures below", date=metrics.get("date"))


def model_card(metrics: dict) -> str:
    best = metrics["best"] or {}
    s = metrics["split_sizes"]
    lines = [
        "# Detector weights (YOLOv5-style, trained from scratch)" if not metrics.get("init_from") else
        f"# Detector weights (YOLOv5-style, started from `{metrics['init_from']}`)", "",
        *card_summary(**card_headline(metrics)),
        "Trained by this project's own commands. The data:", "", "```bash",
        f"python -m perception.make_dataset --out {metrics['data']} --scenes {metrics['dataset_scenes']} "
        f"--seed {metrics['dataset_seed']}",
        *(f"python -m perception.make_dataset --out {e['data']} --scenes {e['scenes']} --seed {e['dataset_seed']}"
          f"  # --extra-train: all of it is training data" for e in metrics.get("extra_train", [])),
        "```", "", "The training:", "", "```bash", *metrics["commands"], "```", "",
        "| field | value |", "|---|---|",
        f"| architecture | YOLOv5-style (6x6/2 stem, C3, SPPF, FPN+PAN, anchor heads at strides 8/16/32), width "
        f"{metrics['config']['width']}, depth {metrics['config']['depth']}, {metrics['parameters']:,} parameters |",
        f"| input | {metrics['config']['input_width_px']}x{metrics['config']['input_height_px']} "
        "(camera image scaled to fit, padded right/bottom with grey 114; 640x480 -> scale 0.5)"
        + ("; RGB + height above the belt from the depth image (0.3 m = 255)" if metrics["config"].get("height_channel")
           else "; RGB") + " |",
        f"| data | `{metrics['data']}`: {metrics['dataset_scenes']} scenes; dataset seed {metrics['dataset_seed']} |",
        f"| split (seed {metrics['split_seed']}) | train {s['train']}, val {s['val']}, test image-wise "
        f"{s['test_image']}, test object-wise {s['test_object']} (only train used for training, val for selection) |",
        *(f"| extra training data | `{e['data']}`: {e['scenes']} scenes; dataset seed {e['dataset_seed']} (other "
          "object shapes and scenes; all of it training data) |" for e in metrics.get("extra_train", [])),
        f"| ignore rule | objects with visible_px < {metrics['config']['min_visible_px']} camera pixels: no target and "
        "no objectness penalty in training; in evaluation neither a miss nor (detection with IoU >= 0.5 to one) a "
        "false positive |",
        f"| training | seed {metrics['seed']}, {metrics['steps']} steps of batch {metrics['batch']} "
        f"({metrics['epochs']:.1f} epochs), AdamW lr {metrics['lr']} (warm-up {metrics['warmup']}, cosine), "
        f"EMA {metrics['ema_decay']}, precision {metrics['precision']}, augmentation {metrics['augment']} |",
        f"| wall time | {metrics['wall_seconds'] / 60:.1f} min on {metrics['machine']} "
        f"({metrics['step_seconds']:.2f} s per step) |",
        f"| best step (val fitness 0.1 mAP50 + 0.9 mAP50-95) | {best.get('step')} |",
        f"| validation mAP50 / mAP50-95 | {best.get('map50', float('nan')):.3f} / {best.get('map50_95', float('nan')):.3f} "
        f"({s['val']} images) |",
        "", "Test-split figures: `python -m perception.evaluate_detector ... --card` adds them below.", "",
    ]
    return "\n".join(lines)


def init_from_weights(model: YoloDetector, path: Path) -> None:
    """Copy the weights of the detector file `path` into `model` (WeightsError unless the architectures match).

    The one difference allowed is the height channel: an RGB detector's stem starts a `height_channel`
    model with the height channel's weights at zero, so the new model begins as the RGB one.
    """
    source, _ = load_detector(path)
    a, b = source.config.to_dict(), model.config.to_dict()
    a.pop("height_channel"), b.pop("height_channel")
    if a != b:
        diff = sorted(k for k in a if a[k] != b.get(k))
        raise WeightsError(f"{path}: another detector architecture ({', '.join(diff)} differ); use the same "
                           "--width, --depth and input size as the run that made it")
    own = model.state_dict()
    for key, value in source.state_dict().items():
        target = own[key]
        if value.shape == target.shape:
            target.copy_(value)
        elif key == "stem.conv.weight" and value.shape[1] == 3 and target.shape[1] == 4:
            target.zero_()
            target[:, :3].copy_(value)
        else:
            raise WeightsError(f"{path}: {key} has shape {tuple(value.shape)}, the model needs {tuple(target.shape)}")


def _validate(ema_model: YoloDetector, val_cache, precision: str, step: int) -> dict:
    det = Detector(ema_model, precision=precision)
    m = evaluate_detector_on(det, val_cache)
    return {"step": step, "map50": m["mean"]["map50"], "map50_95": m["mean"]["map50_95"],
            "precision": m["mean"]["precision"], "recall": m["mean"]["recall"],
            "fitness": 0.1 * m["mean"]["map50"] + 0.9 * m["mean"]["map50_95"]}


def train(args: argparse.Namespace) -> dict:
    torch.set_num_threads(args.threads)
    samples, parts = dataset_parts(args.data, split_seed=args.split_seed)
    dirs = scene_dirs(args.data)
    if len(dirs) != len(samples):
        raise DatasetError(args.data, f"{len(dirs)} scene directories but {len(samples)} grasp samples",
                           hint="every scene needs rgb.png, depth.tiff, grasps.txt and boxes.json")
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    precision = fast_path.resolve_precision(args.precision)
    config = DetectorConfig(width=args.width, depth=args.depth, input_width_px=args.input_width,
                            input_height_px=args.input_height, min_visible_px=args.min_visible_px,
                            height_channel=args.height_channel)
    train_idx = parts["train"][: args.max_train_scenes] if args.max_train_scenes else parts["train"]
    extra = extra_training_sets(args.data, args.extra_train)
    wh = (config.input_width_px, config.input_height_px)
    train_cache = load_scene_cache([dirs[i] for i in train_idx] + [d for e in extra for d in e["dirs"]], input_wh=wh,
                                   min_visible_px=config.min_visible_px, height_channel=config.height_channel,
                                   what="train", progress=not args.quiet)
    val_cache = load_scene_cache([dirs[i] for i in parts["val"]], input_wh=wh, min_visible_px=config.min_visible_px,
                                 height_channel=config.height_channel, what="val", progress=not args.quiet)

    torch.manual_seed(args.seed)
    model = YoloDetector(config)
    if args.init_from is not None:
        init_from_weights(model, args.init_from)
    model = fast_path.prepare_model(model)
    optimizer = make_optimizer(model, args.lr, args.weight_decay)
    ema = WeightAverage(model, args.ema_decay, ramp_updates=200)  # YOLOv5's ramp
    loss_fn = DetectionLoss(model.anchors_px, STRIDES, config.num_classes, (config.input_height_px, config.input_width_px))
    rng = np.random.default_rng(args.seed)
    aug = Augmentation.none() if args.no_augment else Augmentation()
    command = "python -m perception.train_detector " + shlex.join(sys.argv[1:] if sys.argv[0].endswith(
        ("train_detector.py", "train_detector")) else [])
    state = {"step": 0, "history": [], "validations": [], "best": None, "wall_seconds": 0.0, "train_seconds": 0.0,
             "commands": []}
    if args.resume:
        last = out / "last.pt"
        if not last.is_file():
            raise WeightsError(f"{last}: nothing to resume (no last.pt in --out)")
        ck = torch.load(last, map_location="cpu", weights_only=True)
        if ck.get("config") != config.to_dict():
            raise WeightsError(f"{last}: run was made with another detector config; use the same options")
        model.load_state_dict(ck["model"])
        ema.model.load_state_dict(ck["ema"])
        ema.updates = int(ck["ema_updates"])
        optimizer.load_state_dict(ck["optimizer"])
        rng.bit_generator.state = json.loads(ck["rng"])
        state = json.loads(ck["state"])
        if state.get("extra_train", []) != [e["data"] for e in extra]:
            raise WeightsError(f"{last}: run was made with --extra-train {' '.join(state.get('extra_train', [])) or '(none)'}; "
                               "resume it with the same training data")
    state["extra_train"] = [e["data"] for e in extra]
    state["commands"].append(command)
    n = len(train_cache)
    order: list[int] = []
    epoch = state["step"] * args.batch // n
    t_start = time.perf_counter()
    wall0 = state["wall_seconds"]
    bar = tqdm(total=args.steps, initial=state["step"], desc="training", unit="step", disable=args.quiet,
               dynamic_ncols=True, mininterval=2.0)
    acc: dict[str, float] = {}
    acc_n = 0
    log_every = 25

    def checkpoint() -> None:
        state["wall_seconds"] = wall0 + time.perf_counter() - t_start
        save_detector(out / "last_ema.pt", ema.model, {"step": state["step"]})
        torch.save({"model": model.state_dict(), "ema": ema.model.state_dict(), "ema_updates": ema.updates,
                    "optimizer": optimizer.state_dict(), "rng": json.dumps(rng.bit_generator.state),
                    "state": json.dumps(state), "config": config.to_dict()}, out / "last.pt.tmp")
        (out / "last.pt.tmp").replace(out / "last.pt")

    model.train()
    while state["step"] < args.steps:
        step = state["step"]
        # epoch order from the step (so --resume gives the same batches)
        pos = step * args.batch
        idx = []
        for k in range(pos, pos + args.batch):
            e, r = divmod(k, n)
            if e != epoch or not order:
                epoch = e
                order = np.random.default_rng([args.seed, e]).permutation(n).tolist()
            idx.append(order[r])
        t0 = time.perf_counter()
        imgs, targets, ignores = make_batch(train_cache, idx, rng, aug)
        for g in optimizer.param_groups:
            g["lr"] = args.lr * lr_factor(step, args.steps, args.warmup)
        with fast_path.autocast(precision):
            maps = model(fast_path.prepare_input(imgs))
        loss, parts_ = loss_fn(maps, targets, ignores)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
        optimizer.step()
        ema.update(model)
        state["train_seconds"] += time.perf_counter() - t0
        state["step"] = step + 1
        for k, v in parts_.items():
            acc[k] = acc.get(k, 0.0) + v
        acc_n += 1
        if state["step"] % log_every == 0 or state["step"] == args.steps:
            state["history"].append({"step": state["step"], **{k: v / acc_n for k, v in acc.items()},
                                     "lr": optimizer.param_groups[0]["lr"]})
            acc, acc_n = {}, 0
        bar.update(1)
        bar.set_postfix(loss=f"{parts_['total']:.3f}", box=f"{parts_['box']:.3f}", obj=f"{parts_['obj']:.3f}",
                        cls=f"{parts_['cls']:.3f}")
        if state["step"] % args.val_every == 0 or state["step"] == args.steps:
            v = _validate(ema.model, val_cache, precision, state["step"])
            state["validations"].append(v)
            if state["best"] is None or v["fitness"] > state["best"]["fitness"]:
                state["best"] = v
                save_detector(out / "best.pt", ema.model, {"step": v["step"], "val": v})
            tqdm.write(f"step {v['step']}: val mAP50 {v['map50']:.4f} mAP50-95 {v['map50_95']:.4f} "
                       f"P {v['precision']:.3f} R {v['recall']:.3f} (best step {state['best']['step']})",
                       file=sys.stderr)
            checkpoint()
    bar.close()
    state["wall_seconds"] = wall0 + time.perf_counter() - t_start
    checkpoint()
    metrics = {
        "data": str(args.data), "dataset_scenes": len(samples), "dataset_seed": dataset_seed(args.data),
        "split_seed": args.split_seed, "split_sizes": {k: len(v) for k, v in parts.items()},
        "train_scenes": n, "config": config.to_dict(), "parameters": count_parameters(model),
        "seed": args.seed, "steps": state["step"], "batch": args.batch, "epochs": state["step"] * args.batch / n,
        "lr": args.lr, "warmup": args.warmup, "weight_decay": args.weight_decay, "ema_decay": args.ema_decay,
        "precision": precision, "augment": "none" if args.no_augment else str(aug),
        "wall_seconds": state["wall_seconds"], "step_seconds": state["train_seconds"] / max(1, state["step"]),
        "machine": f"{platform.machine()} CPU, {torch.get_num_threads()} threads",
        "date": time.strftime("%Y-%m-%d"), "commands": state["commands"], "best": state["best"],
        "init_from": None if args.init_from is None else str(args.init_from),
        "extra_train": extra_set_records(extra),
        "validations": state["validations"], "final_loss": state["history"][-1] if state["history"] else None,
    }
    plot_curves(state["history"], state["validations"], out / "training_curves.png",
                f"detector: {state['step']} steps, batch {args.batch}")
    write_run_outputs(out, metrics=metrics, history=state["history"], card=model_card(metrics),
                      weights_out=args.weights_out, fields=card_headline(metrics))
    return metrics


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    fast_path.keep_freed_memory()  # each step reuses the last step's memory, as perception.train does
    try:
        metrics = train(args)
    except PerceptionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    best = metrics["best"] or {}
    print(f"detector: {metrics['steps']} steps in {metrics['wall_seconds'] / 60:.1f} min; best step {best.get('step')}: "
          f"val mAP50 {best.get('map50', float('nan')):.4f}, mAP50-95 {best.get('map50_95', float('nan')):.4f}; "
          f"run in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
