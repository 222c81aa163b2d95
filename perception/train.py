"""Train a grasp network (CE-GR-NET, its no-exchange ablation, or GR-ConvNet) on a grasp dataset.

    python -m perception.train --model cegrnet --data data/cell --out runs/cegrnet --steps 3000 \
        --weights-out perception/weights/cegrnet.pt

Protocol: the dataset is split once by `perception.splits.evaluation_split` (seeded by --split-seed):
held-out objects for the object-wise test, held-out images for the image-wise test, a validation part
for model selection and the training part; no image is in two parts. Adam (lr 1e-3), batch 8, the loss
of Eq. 9 (`perception.losses`), training augmentation on the training part only. Every --val-every
steps the model is scored on the validation part with the rectangle metric (no augmentation; the top-1 grasp
is the highest quality peak, the paper's ranking, as every stage of the shipped weights was chosen); the best
by validation grasp accuracy (ties: class accuracy) is kept as OUT/best.pt. OUT/last.pt holds the
optimiser state: `--resume` continues a run exactly where it stopped. At the end: OUT/metrics.json,
OUT/training_curves.png and OUT/MODEL_CARD.md; --weights-out copies best.pt there, with the card beside it as NAME.md (its fields as JSON in NAME.json).
With --keep last, best.pt is the last checkpoint instead. --bn-images N re-estimates the BatchNorm running
statistics over the first N training images before each validation (`perception.batchnorm_statistics`), so a
checkpoint is scored (and kept) with the statistics of its own weights rather than of the last few batches.
With --ema-decay D, validation scores and best.pt keeps a moving average of the weights
(`perception.weight_average`), and each validation also scores the trained weights (raw_grasp_accuracy).

The same command with the same seed gives the same weights (batch order, augmentation and
initialisation are seeded; torch CPU kernels are deterministic for a fixed thread count). `--device cuda`
trains on a GPU (data loading stays on the CPU, in --workers processes); GPU kernels are not bit-exact
across runs, so a GPU run is reproducible only up to their rounding.
"""

from __future__ import annotations

import argparse
import math
import platform
import re
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, Subset
from tqdm import tqdm

from perception import fast_path
from perception.batchnorm_statistics import reestimate_batchnorm
from perception.output_paths import writable_directory, writable_file
from perception.training_run import card_fields, card_summary, dataset_seed, write_run_outputs
from perception.exceptions import PerceptionError
from perception.experiment_data import (RepeatedSamples, SamplesOnDisk, clutter_repeat_counts, dataset_parts,
                                         extra_set_records, extra_training_sets, read_part, validation_sets)
from perception.formats.autodetect import LazySamples
from perception.grasp_dataset import GraspDataset, collate_grasp_batch
from perception.grasp_evaluation import evaluate_network
from perception.grasp_maps import OVERLAP_RULES
from perception.grasp_network import GraspNetwork
from perception.losses import ANGLE_TARGETS, LossWeights, grasp_loss
from perception.models import MODEL_NAMES, ModelConfig, build_model, count_parameters
from perception.weight_average import WeightAverage
from perception.weights_io import load_state_into, read_weights_file, save_weights

#: The output heads that `--train-only` may name (the keys of `GraspDecoder.heads`).
HEAD_NAMES = ("quality", "cos2", "sin2", "width", "class_logits")

#: `--ema-decay`'s ramp: the average's decay reaches 63 % of D after this many steps (`perception.weight_average`).
EMA_RAMP_UPDATES = 20


def level_repeat(text: str) -> tuple[str, int]:
    """`--clutter-repeat`'s LEVEL=N, N a whole number >= 1."""
    level, sep, count = text.partition("=")
    if not sep or not level or not count.isdigit() or int(count) < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: expected LEVEL=N with N a whole number >= 1, e.g. touching=2")
    return level, int(count)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m perception.train", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--model", choices=MODEL_NAMES, default="cegrnet", help="network to train (default: cegrnet)")
    p.add_argument("--channels", type=int, default=ModelConfig().channels,
                   help="network width: channels of the first convolutions (default: 32, the paper's; a narrower "
                        "network trains faster; --init and --resume need the width of their weights)")
    p.add_argument("--data", required=True, type=Path, help="dataset root (cell, Cornell or Jacquard layout)")
    p.add_argument("--out", type=writable_directory, default=None, help="run directory (default: runs/MODEL)")
    p.add_argument("--steps", type=int, default=3000, help="optimiser steps (default: 3000)")
    p.add_argument("--batch-size", type=int, default=8, help="images per step (default: 8, as the paper)")
    p.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate (default: 1e-3)")
    p.add_argument("--cosine-decay", action="store_true",
                   help="decay the learning rate along a half cosine from --lr at this run's (or resumed stage's) "
                        "first step to --lr / 100 at --steps (default: constant)")
    p.add_argument("--extra-train", type=Path, nargs="+", default=[], metavar="DIR",
                   help="more cell datasets whose every scene is training data (made with another dataset seed, so "
                        "that no scene or object of --data's held-out parts is in them); a --resume may add them "
                        "as a new stage")
    p.add_argument("--clutter-repeat", type=level_repeat, nargs="+", default=[], metavar="LEVEL=N",
                   help="show each training scene of clutter LEVEL (as its scene.json records it: isolated, touching "
                        "or overlapping) N times per epoch, each copy with its own augmentation; levels not named: "
                        "once (default: every scene once)")
    p.add_argument("--seed", type=int, default=0, help="seed of initialisation, batch order and augmentation")
    p.add_argument("--split-seed", type=int, default=0, help="seed of the train/val/test split (default: 0)")
    p.add_argument("--val-every", type=int, default=250, help="validate and checkpoint every N steps (default: 250)")
    p.add_argument("--val-data", type=Path, nargs="+", default=[], metavar="DIR",
                   help="validate on every scene of these cell datasets instead of --data's validation part (a "
                        "larger set chooses the best checkpoint with less noise); made with other dataset seeds "
                        "than --data and every --extra-train set, so that none of it is training data")
    p.add_argument("--val-images", type=int, default=None, help="score at most N validation images (default: all)")
    p.add_argument("--precision", choices=fast_path.PRECISIONS, default="auto",
                   help="fast = bf16 autocast + channels_last; auto uses it when the CPU supports bf16")
    p.add_argument("--convolution", choices=("direct", "fft"), default="direct",
                   help="the last 9x9 layer by direct convolution (default; in bf16 on the fast path, where it trains "
                        "fastest) or by FFT (perception.fft_convolution, always fp32: the same fp32 result up to "
                        "rounding, fewer FLOPs; the shipped CE-GR-NET stages' commands since the sixteenth use it)")
    p.add_argument("--sparsity", type=float, default=LossWeights().sparsity,
                   help="L1 weight on the own-half BatchNorm gammas (CE-GR-NET only; default: %(default)s)")
    p.add_argument("--class-weight", type=float, default=LossWeights().class_,
                   help="weight of the class term of Eq. 9 (default: %(default)s)")
    p.add_argument("--background-weight", type=float, default=LossWeights().background_class,
                   help="weight of background pixels inside the class cross entropy (default: %(default)s)")
    p.add_argument("--hard-quality-weight", type=float, default=LossWeights().hard_quality,
                   help="weight of a hard-pixel quality term: the mean smooth L1 of each image's worst quality pixels "
                        "(see perception.losses; default: %(default)s, off, Eq. 9 as the paper)")
    p.add_argument("--hard-quality-fraction", type=float, default=LossWeights().hard_quality_fraction,
                   help="share of each image's pixels in the hard-pixel term (default: %(default)s)")
    p.add_argument("--ungraspable-weight", type=float, default=LossWeights().ungraspable_quality,
                   help="weight of an ungraspable-object quality term: the mean smooth L1 of the quality on the pixels "
                        "of objects without labels (cell datasets; see perception.losses; default: %(default)s, off)")
    p.add_argument("--top1-weight", type=float, default=LossWeights().top1,
                   help="weight of a top-1 term: per image, -log of the softmax mass of the smoothed quality map on the "
                        "labelled pixels (see perception.losses; default: %(default)s, off)")
    p.add_argument("--top1-temperature", type=float, default=LossWeights().top1_temperature,
                   help="quality difference that the top-1 term's softmax weighs e times more (default: %(default)s)")
    p.add_argument("--angle-background-weight", type=float, default=LossWeights().angle_background,
                   help="weight of pixels outside every label in the cos 2theta and sin 2theta terms, in [0, 1] (0: "
                        "labelled pixels only; see perception.losses; default: %(default)s, the all-pixel mean of Eq. 9)")
    p.add_argument("--width-background-weight", type=float, default=LossWeights().width_background,
                   help="the same for the width term (default: %(default)s)")
    p.add_argument("--train-only", nargs="+", choices=HEAD_NAMES, default=None, metavar="HEAD",
                   help=f"train only these output heads ({', '.join(HEAD_NAMES)}); the rest of the network is "
                        "frozen, BatchNorm statistics included (use with --init; default: train everything)")
    p.add_argument("--device", type=fast_path.device_argument, default="cpu", metavar="{cpu,cuda,cuda:N,auto}",
                   help="where the network trains (default: cpu; auto: a CUDA GPU when there is one)")
    p.add_argument("--workers", type=int, default=1, help="data-loading processes (default: 1)")
    p.add_argument("--samples-on-disk", action="store_true",
                   help="read each training image from disk when a batch needs it instead of holding them all in "
                        "memory (about 2.5 MB per 640 x 480 image); the same batches, so the same weights")
    p.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's choice)")
    p.add_argument("--ema-decay", type=float, default=0.0, metavar="D",
                   help="validate and keep (best.pt) an exponential moving average of the weights with this decay, "
                        "e.g. 0.995 (perception.weight_average); each validation also scores the trained weights "
                        "themselves, as raw_grasp_accuracy (default: 0, off, the paper's)")
    p.add_argument("--bn-images", type=int, default=0, metavar="N",
                   help="before each validation, re-estimate the BatchNorm running statistics over the first N "
                        "training images, without augmentation (perception.batchnorm_statistics; default: 0, off, "
                        "the running statistics of training)")
    p.add_argument("--keep", choices=("best", "last"), default="best",
                   help="what best.pt (and --weights-out) keeps: the checkpoint with the best validation accuracy, "
                        "or the last one (default: best)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last.pt")
    p.add_argument("--init", type=Path, default=None, metavar="WEIGHTS",
                   help="start a new run from these weights (fine-tuning; a fresh optimiser) instead of a seeded "
                        "initialisation; the architecture must be --model's")
    p.add_argument("--label-overlap", choices=OVERLAP_RULES, default="later",
                   help="owner of training-map pixels that overlapping labels share: the later label, or the one "
                        "with the narrower opening (see perception.grasp_maps; default: later)")
    p.add_argument("--angle-target", choices=ANGLE_TARGETS, default="owner",
                   help="what the angle and width terms measure against: the label that owns the pixel in the maps, "
                        "or the covering label nearest the prediction (see perception.losses; default: owner)")
    p.add_argument("--weights-out", type=writable_file, default=None, help="copy the best weights here at the end")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    args = p.parse_args(argv)
    for name in ("steps", "batch_size", "val_every"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")
    if args.workers < 0:
        p.error("--workers must be >= 0")
    for name in ("seed", "split_seed"):
        if getattr(args, name) < 0:
            p.error(f"--{name.replace('_', '-')} must be >= 0")
    if args.val_images is not None and args.val_images < 1:
        p.error("--val-images must be >= 1")
    if not args.lr > 0:
        p.error("--lr must be > 0")
    if args.bn_images < 0:
        p.error("--bn-images must be >= 0 (0: off)")
    if args.bn_images % args.batch_size:
        p.error(f"--bn-images must be a multiple of --batch-size ({args.batch_size}): each batch counts equally")
    if args.bn_images and args.train_only:
        p.error("--bn-images re-estimates every BatchNorm layer; --train-only freezes them: use one of them")
    if not 0 <= args.ema_decay < 1:
        p.error("--ema-decay must be in [0, 1) (0: off)")
    for name in ("sparsity", "class_weight", "background_weight", "hard_quality_weight", "ungraspable_weight",
                 "top1_weight"):
        if not getattr(args, name) >= 0:
            p.error(f"--{name.replace('_', '-')} must be >= 0")
    if not args.top1_temperature > 0:
        p.error("--top1-temperature must be > 0")
    if not 0 < args.hard_quality_fraction <= 1:
        p.error("--hard-quality-fraction must be in (0, 1]")
    for name in ("angle_background_weight", "width_background_weight"):
        if not 0 <= getattr(args, name) <= 1:
            p.error(f"--{name.replace('_', '-')} must be in [0, 1]")
    if args.init is not None and args.resume:
        p.error("--init starts a new run; --resume continues one (its weights come from last.pt): use one of them")
    if args.train_only and args.init is None and not args.resume:
        p.error("--train-only trains heads of a network that is already trained: give --init WEIGHTS")
    if args.channels < 1:
        p.error(f"--channels {args.channels}: the width must be a whole number >= 1")
    if args.init is not None and not args.init.is_file():
        p.error(f"--init: {args.init} is not a file")
    levels = [level for level, _ in args.clutter_repeat]
    if len(set(levels)) != len(levels):
        p.error("--clutter-repeat names a level twice")
    args.clutter_repeat = dict(args.clutter_repeat)
    if args.out is None:
        args.out = Path("runs") / args.model
    return args


def epoch_order(n: int, seed: int, epoch: int) -> np.ndarray:
    """The shuffled order of the training images in `epoch` (seeded by seed and epoch)."""
    return np.random.default_rng([seed, epoch]).permutation(n)


def trainable_parameters(model: torch.nn.Module, heads: list[str] | None) -> list[torch.nn.Parameter]:
    """The parameters of the output `heads` (None: of the whole network); the others are frozen."""
    keep = ({id(p) for name in heads for p in model.decoder.heads[name].parameters()} if heads
            else {id(p) for p in model.parameters()})
    for param in model.parameters():
        param.requires_grad_(id(param) in keep)
    return [param for param in model.parameters() if id(param) in keep]


def set_training_mode(model: torch.nn.Module, heads: list[str] | None) -> None:
    """Training mode; with `heads`, the frozen rest stays in eval mode (BatchNorm statistics fixed)."""
    if heads:
        model.eval()   # the heads are plain convolutions: the mode changes nothing in them
    else:
        model.train()


def plot_curves(history: list[dict], validations: list[dict], path: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_loss, ax_acc) = plt.subplots(1, 2, figsize=(11, 4))
    steps = [h["step"] for h in history]
    loss = np.array([h["loss"] for h in history])
    ax_loss.plot(steps, loss, lw=0.5, alpha=0.4, label="per step")
    if len(loss) > 1:
        k = max(1, len(loss) // 50)
        smooth = np.convolve(loss, np.ones(k) / k, mode="valid")
        ax_loss.plot(steps[k - 1:], smooth, lw=1.5, label=f"mean of {k}")
    ax_loss.set_yscale("log")
    ax_loss.set_xlabel("step")
    added_terms = (("hard_quality", "hard-pixel"), ("ungraspable_quality", "ungraspable"), ("top1", "top-1"))
    added = [name for key, name in added_terms
             if history and key in history[-1]]
    ax_loss.set_ylabel("training loss (Eq. 9" + "".join(f" + {name}" for name in added) + (" terms)" if added else ")"))
    ax_loss.legend()
    if validations:
        vs = [v["step"] for v in validations]
        averaged = any("raw_grasp_accuracy" in v for v in validations)
        ax_acc.plot(vs, [100 * (v["grasp_accuracy"] or 0) for v in validations], "o-",
                    label="grasp (rectangle metric)" + (", moving average (kept)" if averaged else ""))
        ax_acc.plot(vs, [100 * (v["class_accuracy"] or 0) for v in validations], "s-", label="class")
        if averaged:
            raw = [(v["step"], 100 * (v["raw_grasp_accuracy"] or 0)) for v in validations if "raw_grasp_accuracy" in v]
            ax_acc.plot(*zip(*raw), "x--", alpha=0.7, label="grasp, trained weights (not averaged)")
    ax_acc.set_xlabel("step")
    ax_acc.set_ylabel("validation accuracy (%)")
    ax_acc.set_ylim(0, 100)
    ax_acc.legend(loc="best")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def stage_command(stage: dict) -> str:
    """A stage's command; for a stage that was stopped and resumed, with --steps set to where it ended
    (with a constant learning rate the run is the same up to that step whatever --steps said, so this
    command reproduces it). A cosine schedule depends on --steps: that command is kept, with a note of
    the step to stop it at."""
    end = stage.get("ended_at_step")
    if end is None:
        return stage["command"]
    planned = re.search(r"--steps[ =](\d+)", stage["command"])
    if planned is not None and int(planned.group(1)) == end:
        return stage["command"]  # it ran to its end
    if stage.get("cosine_decay"):
        return f"{stage['command']}  # stopped at step {end}"
    return re.sub(r"--steps[ =]\d+", f"--steps {end}", stage["command"])


def stage_epochs(metrics: dict) -> str:
    """How many epochs each stage ran over its own training images, e.g. "15.7 epochs of 1530 images"."""
    stages = metrics["stages"]
    parts = []
    for i, stage in enumerate(stages):
        end = stages[i + 1]["from_step"] if i + 1 < len(stages) else metrics["steps"]
        images = stage.get("training_images", metrics["split_sizes"]["train"])
        parts.append((end - stage["from_step"], images))
    merged: list[list[int]] = []  # consecutive stages on the same images count together
    for steps, images in parts:
        if merged and merged[-1][1] == images:
            merged[-1][0] += steps
        else:
            merged.append([steps, images])
    return ", then ".join(f"{steps * metrics['batch_size'] / images:.1f} epochs of {images} images"
                          for steps, images in merged if steps > 0)


def extra_sets(metrics: dict) -> list[dict]:
    """The --extra-train datasets of all stages of a run, each once, in the order they came in."""
    seen: dict[str, dict] = {}
    for stage in metrics["stages"]:
        for e in stage.get("extra_train", []):
            seen.setdefault(e["data"], e)
    return list(seen.values())


def card_headline(metrics: dict) -> dict:
    """The card's fields (`perception.training_run.card_fields`) of a run's metrics record."""
    best = metrics["best"] or {}
    return card_fields(command=stage_command(metrics["stages"][-1]), data=metrics["data"],
                       data_seed=metrics.get("dataset_seed"), steps=metrics["steps"],
                       metrics=f"validation grasp accuracy {100 * best.get('grasp_accuracy', 0):.1f} %, class "
                               f"accuracy {100 * (best.get('class_accuracy') or 0):.1f} % (best step "
                               f"{best.get('step')}); test figures below", date=metrics.get("date"))


def model_card(metrics: dict) -> str:
    """A markdown model card from the run's metrics record."""
    best = metrics["best"] or {}
    lines = [
        f"# {metrics['model']} weights", "",
        *card_summary(**card_headline(metrics)),
        "Trained by this project's own commands. The data:", "",
        "```bash",
        f"python -m perception.make_dataset --out {metrics['data']} --scenes {metrics['dataset_scenes']} "
        f"--seed {metrics['dataset_seed']}" if metrics.get("dataset_seed") is not None
        else f"# {metrics['data']}: not made by perception.make_dataset (no dataset card)",
        *(f"python -m perception.make_dataset --out {e['data']} --scenes {e['scenes']} --seed {e['dataset_seed']}"
          "  # --extra-train: all of it is training data" for e in extra_sets(metrics)),
        "```", "", "The training:", "",
        "```bash", *[stage_command(st) for st in metrics["stages"]], "```", "",
        *([f"The run was continued with `--resume` (stages start at steps "
           f"{', '.join(str(st['from_step']) for st in metrics['stages'])}); the commands above, run in order, "
           "give the same weights.", ""] if len(metrics["stages"]) > 1 else []),
        *([f"The first stage started from the weights `{metrics['stages'][0]['init']}` (`--init`, a fresh "
           "optimiser); their own card tells how they were made.", ""] if metrics["stages"][0].get("init") else []),
        "| field | value |", "|---|---|",
        f"| architecture | `{metrics['model']}`, {metrics['channels']} channels wide, "
        f"{metrics['parameters']:,} parameters |",
        f"| data | `{metrics['data']}`: {metrics['dataset_scenes']} scenes; dataset seed {metrics['dataset_seed']} |",
        f"| split (seed {metrics['split_seed']}) | train {metrics['split_sizes']['train']}, val {metrics['split_sizes']['val']}, "
        f"test image-wise {metrics['split_sizes']['test_image']}, test object-wise {metrics['split_sizes']['test_object']} |",
        *(f"| extra training data | `{e['data']}`: {e['scenes']} scenes; dataset seed {e['dataset_seed']} (other "
          "object shapes and scenes; all of it training data) |" for e in extra_sets(metrics)),
        f"| training | seed {metrics['seed']}, {metrics['steps']} steps of batch {metrics['batch_size']} "
        f"({stage_epochs(metrics)}), Adam lr {metrics['lr']} (the last stage's; see the commands), "
        f"precision {metrics['precision']}"
        + (f"; kept weights: their moving average, decay {metrics['ema_decay']}" if metrics.get("ema_decay") else "")
        + (f"; BatchNorm statistics re-estimated on {metrics['bn_images']} training images before each validation"
           if metrics.get("bn_images") else "")
        + ("; kept: the last checkpoint" if metrics.get("keep") == "last" else "")
        + " |",
        f"| wall time | {metrics['wall_seconds'] / 60:.1f} min on {metrics['machine']} |",
        f"| {'kept' if metrics.get('keep') == 'last' else 'best'} step | {best.get('step')} |",
        f"| validation grasp accuracy | {100 * best.get('grasp_accuracy', 0):.1f} % ({best.get('images')} images) |",
        f"| validation class accuracy | {100 * (best.get('class_accuracy') or 0):.1f} % |",
    ]
    if metrics.get("exchange"):
        per_layer = "; ".join(
            f"layer {i + 1}: RGB {r['rgb_under_threshold']}/{r['channels'] // 2} and depth "
            f"{r['depth_under_threshold']}/{r['channels'] // 2} own-half gammas under theta, "
            f"{r['rgb_from_depth']} + {r['depth_from_rgb']} channels exchanged"
            for i, r in enumerate(metrics["exchange"]))
        lines.append(f"| channel exchange (best weights) | {per_layer} |")
    lines += ["", "Test-split figures come from `python -m perception.evaluate` (see the README).", ""]
    return "\n".join(lines)



def machine_description(device: torch.device) -> str:
    """What trained: the CPU and its thread count, or the GPU's name."""
    if device.type == "cuda":
        return f"{torch.cuda.get_device_name(device)} GPU ({platform.machine()} host)"
    return f"{platform.machine()} CPU, {torch.get_num_threads()} threads"


def train(args: argparse.Namespace) -> dict:
    if args.threads:
        torch.set_num_threads(args.threads)
    device = fast_path.resolve_device(args.device)
    precision = fast_path.resolve_precision(args.precision, device)
    out: Path = args.out
    lazy, parts = dataset_parts(args.data, split_seed=args.split_seed)
    out.mkdir(parents=True, exist_ok=True)
    last_path = out / "last.pt"
    if last_path.exists() and not args.resume:
        raise PerceptionError(f"{out} already holds a run (last.pt); use --resume to continue it or another --out")
    if len(parts["train"]) < args.batch_size:
        raise PerceptionError(f"{args.data}: only {len(parts['train'])} training images, fewer than one batch")
    progress = not args.quiet
    extra = extra_training_sets(Path(args.data), args.extra_train)
    val_sets = validation_sets(Path(args.data), args.val_data, extra)  # checked before any image is read
    train_parts = [(lazy, parts["train"])] + [(more, range(len(more))) for more in
                                              (LazySamples(Path(e["data"])) for e in extra)]
    repeats = None  # how often each training scene appears per epoch (None: once), checked before reading images
    if args.clutter_repeat:
        levels = [samples.clutter_levels() for samples, _ in train_parts]
        try:
            repeats = clutter_repeat_counts([part_levels[i] for part_levels, (_, indices) in zip(levels, train_parts)
                                             for i in indices], args.clutter_repeat)
        except ValueError as exc:
            raise PerceptionError(f"--clutter-repeat: {exc}") from None
    if args.samples_on_disk:
        train_samples = SamplesOnDisk(train_parts)
    else:
        train_samples = [sample for samples, indices in train_parts for sample in
                         read_part(samples, list(indices), what=f"training scenes of {samples.root}", progress=progress)]
    epoch_samples = RepeatedSamples(train_samples, repeats) if repeats is not None else train_samples
    train_ds = GraspDataset(epoch_samples, train=True, seed=args.seed, label_overlap=args.label_overlap,
                            covering_labels=args.angle_target == "nearest")
    if args.val_data:
        val_parts = [(more, range(len(more))) for more in (LazySamples(Path(v["data"])) for v in val_sets)]
    else:
        val_parts = [(lazy, parts["val"])]
        if not parts["val"]:
            raise PerceptionError(f"{args.data}: the validation part is empty (too few scenes)")
    val_samples = SamplesOnDisk(val_parts)[: args.val_images]
    if not args.samples_on_disk:
        val_samples = read_part(val_samples, list(range(len(val_samples))), what="validation scenes", progress=progress)
    val_ds = GraspDataset(val_samples, train=False)
    if args.bn_images > len(train_samples):
        raise PerceptionError(f"--bn-images {args.bn_images}: there are only {len(train_samples)} training images")
    # The images that re-estimate BatchNorm's statistics: the first training images, as evaluation sees them.
    bn_ds = GraspDataset(train_samples[: args.bn_images], train=False) if args.bn_images else None

    torch.manual_seed(args.seed)
    config = ModelConfig(name=args.model, channels=args.channels)
    model = build_model(config)
    if args.init is not None:
        init = read_weights_file(args.init)
        init_config = init.get("config", {})
        if init_config.get("name") != args.model:
            raise PerceptionError(f"--init: {args.init} holds a {init_config.get('name')!r} network, "
                                  f"not --model {args.model}")
        init_channels = init_config.get("channels", ModelConfig().channels)
        if init_channels != args.channels:
            raise PerceptionError(f"--init: {args.init} holds a network {init_channels} channels wide, "
                                  f"not --channels {args.channels}")
        load_state_into(model, init["state_dict"], source=str(args.init))
    model = fast_path.prepare_model(model.to(device), args.convolution)
    optimizer = torch.optim.Adam(trainable_parameters(model, args.train_only), lr=args.lr)
    weights = LossWeights(sparsity=args.sparsity, class_=args.class_weight, background_class=args.background_weight,
                          hard_quality=args.hard_quality_weight, hard_quality_fraction=args.hard_quality_fraction,
                          angle_background=args.angle_background_weight, width_background=args.width_background_weight,
                          ungraspable_quality=args.ungraspable_weight, top1=args.top1_weight,
                          top1_temperature=args.top1_temperature)
    steps_per_epoch = len(train_ds) // args.batch_size
    state = {"step": 0, "history": [], "validations": [], "best": None, "wall_seconds": 0.0}
    if args.resume:
        if not last_path.exists():
            raise PerceptionError(f"--resume: {last_path} does not exist")
        ckpt = torch.load(last_path, map_location="cpu", weights_only=True)
        if ckpt["model"] != args.model:
            raise PerceptionError(f"--resume: {last_path} is a {ckpt['model']} run, not {args.model}")
        run_channels = ckpt.get("channels", ModelConfig().channels)  # runs from before --channels are 32 wide
        if run_channels != args.channels:
            raise PerceptionError(f"--resume: {last_path} is a run {run_channels} channels wide, "
                                  f"not --channels {args.channels}")
        load_state_into(model, ckpt["state_dict"], source=str(last_path))
        optimizer.load_state_dict(ckpt["optimizer"])
        torch.set_rng_state(ckpt["torch_rng"])
        state = ckpt["state"]
    # The average starts from the weights this stage starts from, or continues the checkpoint's.
    average = WeightAverage(model, args.ema_decay, ramp_updates=EMA_RAMP_UPDATES) if args.ema_decay else None
    if average is not None and args.resume and ckpt.get("weight_average") is not None:
        average.load_state_dict(ckpt["weight_average"])
        average.decay = args.ema_decay

    command = "python -m perception.train " + " ".join(shlex.quote(a) for a in sys.argv[1:]) \
        if sys.argv and sys.argv[0].endswith("train.py") else "python -m perception.train (called from Python)"
    # Each start (the first and every --resume) is a stage: its command and loss weights, from its step on.
    if state.get("stages"):  # a resumed run: the previous stage ended here
        state["stages"][-1]["ended_at_step"] = state["step"]
    state.setdefault("stages", []).append({"from_step": state["step"], "command": command,
                                           "loss_weights": weights.to_dict(), "cosine_decay": args.cosine_decay,
                                           "extra_train": extra_set_records(extra),
                                           "label_overlap": args.label_overlap,
                                           "angle_target": args.angle_target,
                                           "train_only": args.train_only,
                                           "ema_decay": args.ema_decay,
                                           "bn_images": args.bn_images, "keep": args.keep, "convolution": args.convolution,
                                           "init": str(args.init) if args.init is not None else None,
                                           "clutter_repeat": args.clutter_repeat,
                                           "training_images": len(train_ds)})
    stage_start = state["step"]

    def lr_at(step: int) -> float:
        if not args.cosine_decay or args.steps <= stage_start:
            return args.lr
        x = min(max((step - stage_start) / (args.steps - stage_start), 0.0), 1.0)
        return args.lr / 100 + (args.lr - args.lr / 100) * 0.5 * (1.0 + math.cos(math.pi * x))
    sparsity = getattr(model, "sparsity_penalty", None)
    t_start = time.perf_counter() - state["wall_seconds"]
    bar = tqdm(total=args.steps, initial=state["step"], desc=f"train {args.model}", unit="step", disable=not progress)

    kept = average.model if average is not None else model  # the weights validation scores and best.pt keeps

    def validate() -> dict:
        if bn_ds is not None:
            loader = DataLoader(bn_ds, batch_size=args.batch_size, shuffle=False, num_workers=0,
                                collate_fn=collate_grasp_batch)
            reestimate_batchnorm(kept, (batch["input"] for batch in loader), precision=precision, device=device)

        def score(network: torch.nn.Module) -> dict:
            # Unfused: the network trained (and the arithmetic that chose every shipped file's checkpoint).
            net = GraspNetwork(network, config, precision=precision, device=device, convolution=args.convolution,
                               fused=False)
            return evaluate_network(net, val_ds, progress=progress, desc="validate", ranking="quality")
        result = score(kept)
        record = {"step": state["step"], "images": result["images"], "grasp_accuracy": result["grasp_accuracy"],
                  "class_accuracy": result["class_accuracy"]}
        if average is not None:
            raw = score(model)
            record.update(raw_grasp_accuracy=raw["grasp_accuracy"], raw_class_accuracy=raw["class_accuracy"])
        set_training_mode(model, args.train_only)
        if hasattr(kept, "exchange_report"):
            record["exchange"] = kept.exchange_report()
        return record

    set_training_mode(model, args.train_only)
    while state["step"] < args.steps:
        epoch, position = divmod(state["step"], steps_per_epoch)
        order = epoch_order(len(train_ds), args.seed, epoch)[position * args.batch_size: steps_per_epoch * args.batch_size]
        train_ds.set_epoch(epoch)
        loader = DataLoader(Subset(train_ds, order.tolist()), batch_size=args.batch_size, shuffle=False,
                            num_workers=args.workers, collate_fn=collate_grasp_batch, drop_last=True,
                            persistent_workers=False, pin_memory=device.type == "cuda")
        for batch in loader:
            targets = {k: v.to(device, non_blocking=True) for k, v in batch["targets"].items()}
            with fast_path.autocast(precision, device):
                outputs = model(fast_path.prepare_input(batch["input"].to(device, non_blocking=True)))
            loss, parts_loss = grasp_loss(outputs, targets, weights,
                                          sparsity_penalty=sparsity() if sparsity is not None else None)
            if not math.isfinite(float(loss.detach())):
                raise PerceptionError(f"the loss became {float(loss)} at step {state['step']}; try a lower --lr")
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            for group in optimizer.param_groups:
                group["lr"] = lr_at(state["step"])
            optimizer.step()
            if average is not None:
                average.update(model)
            state["step"] += 1
            state["history"].append({"step": state["step"], "loss": float(loss.detach()), "lr": lr_at(state["step"] - 1),
                                     **parts_loss})
            bar.update(1)
            bar.set_postfix(loss=f"{float(loss.detach()):.4f}", epoch=epoch)
            if state["step"] % args.val_every == 0 or state["step"] == args.steps:
                record = validate()
                state["validations"].append(record)
                key = (record["grasp_accuracy"] or 0.0, record["class_accuracy"] or 0.0)
                best = state["best"]
                if args.keep == "last" or best is None or \
                        key > (best["grasp_accuracy"] or 0.0, best["class_accuracy"] or 0.0):
                    state["best"] = record
                    save_weights(out / "best.pt", kept, config, {"step": state["step"], "validation": record,
                                                                 "command": command})
                state["wall_seconds"] = time.perf_counter() - t_start
                torch.save({"model": args.model, "channels": args.channels, "state_dict": model.state_dict(),
                            "optimizer": optimizer.state_dict(), "torch_rng": torch.get_rng_state(), "state": state,
                            "weight_average": average.state_dict() if average is not None else None}, last_path)
                bar.write(f"step {state['step']}: val grasp {100 * (record['grasp_accuracy'] or 0):.1f} %, "
                          f"class {100 * (record['class_accuracy'] or 0):.1f} %"
                          + (f" (trained weights {100 * (record['raw_grasp_accuracy'] or 0):.1f} %)"
                             if "raw_grasp_accuracy" in record else "")
                          + (f", exchanged {[r['rgb_from_depth'] + r['depth_from_rgb'] for r in record['exchange']]}"
                             if "exchange" in record else ""))
            if state["step"] >= args.steps:
                break
    bar.close()
    state["wall_seconds"] = time.perf_counter() - t_start

    metrics = {
        "model": args.model, "channels": args.channels, "command": command, "stages": state["stages"],
        "parameters": count_parameters(model),
        "data": str(args.data), "dataset_scenes": len(lazy), "dataset_seed": dataset_seed(Path(args.data)),
        "split_seed": args.split_seed, "split_sizes": {k: len(v) for k, v in parts.items()},
        "val_data": [str(v) for v in args.val_data], "validation_images": len(val_ds),
        "seed": args.seed, "steps": state["step"], "batch_size": args.batch_size, "lr": args.lr,
        "epochs": state["step"] / steps_per_epoch, "training_images": len(train_ds), "precision": precision, "sparsity": args.sparsity,
        "ema_decay": args.ema_decay, "bn_images": args.bn_images, "keep": args.keep, "convolution": args.convolution,
        "loss_weights": weights.to_dict(), "wall_seconds": state["wall_seconds"],
        "machine": machine_description(device), "date": time.strftime("%Y-%m-%d"),
        "best": state["best"], "exchange": (state["best"] or {}).get("exchange"),
        "validations": state["validations"], "final_loss": state["history"][-1] if state["history"] else None,
    }
    plot_curves(state["history"], state["validations"], out / "training_curves.png",
                f"{args.model}: {state['step']} steps, batch {args.batch_size}")
    write_run_outputs(out, metrics=metrics, history=state["history"], card=model_card(metrics),
                      weights_out=args.weights_out, fields=card_headline(metrics))
    return metrics


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    fast_path.keep_freed_memory()  # each step reuses the last step's memory (the weights are the same)
    try:
        metrics = train(args)
    except PerceptionError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    best = metrics["best"] or {}
    print(f"{metrics['model']}: {metrics['steps']} steps in {metrics['wall_seconds'] / 60:.1f} min; best step "
          f"{best.get('step')}: val grasp {100 * (best.get('grasp_accuracy') or 0):.1f} %, class "
          f"{100 * (best.get('class_accuracy') or 0):.1f} %; run in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
