"""The uniform average of grasp-network weights files of one architecture (a "model soup").

    python -m perception.average_weights A.pt B.pt [C.pt ...] --out SOUP.pt

Every parameter and floating-point buffer (BatchNorm running statistics included) of the output is the mean
over the input files, computed in float64 and stored in the inputs' dtype; integer buffers (BatchNorm's batch
counters) are the first file's. The files must hold the same network (`ModelConfig`: name, width, classes,
threshold); it makes sense for fine-tunes that start from one file, which stay in one basin of the loss. The
output's metadata names the inputs and their SHA-256, so that its model card can say what it averages.
"""

from __future__ import annotations

import argparse
import hashlib
import sys
from pathlib import Path

import torch

from perception.exceptions import PerceptionError
from perception.models import ModelConfig
from perception.output_paths import writable_file
from perception.weights_io import load_weights, save_weights


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def average_state_dicts(states: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """The element-wise mean of state dicts of one architecture (floating tensors); integer tensors from the first."""
    return {key: torch.stack([s[key].to(torch.float64) for s in states]).mean(dim=0).to(value.dtype)
            if value.is_floating_point() else value.clone() for key, value in states[0].items()}


def average_weights_files(paths: list[Path], out: Path) -> ModelConfig:
    """Write the uniform average of the weights `paths` (at least two, one architecture) to `out`."""
    if len(paths) < 2:
        raise PerceptionError("give at least two weights files to average")
    if len(set(p.resolve() for p in paths)) != len(paths):
        raise PerceptionError("a weights file is named twice: a uniform average takes each once")
    loaded = [load_weights(p) for p in paths]
    model, config, _ = loaded[0]
    for path, (_, other, _) in zip(paths[1:], loaded[1:]):
        if other != config:
            raise PerceptionError(f"{path} holds {other}, {paths[0]} holds {config}: "
                                  "only weights of one architecture can be averaged")
    model.load_state_dict(average_state_dicts([m.state_dict() for m, _, _ in loaded]))
    save_weights(out, model, config, {"average_of": [{"weights": str(p), "sha256": file_sha256(p)}
                                                          for p in paths]})
    return config


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m perception.average_weights", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("weights", nargs="+", type=Path, help="weights files of one architecture (two or more)")
    p.add_argument("--out", type=writable_file, required=True, help="the averaged weights file to write")
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    args = p.parse_args(argv)
    if args.out.exists() and not args.force:
        p.error(f"--out {args.out} exists; give --force to overwrite it")
    if any(args.out.resolve() == w.resolve() for w in args.weights):
        p.error(f"--out {args.out} is one of the inputs")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        config = average_weights_files(args.weights, args.out)
    except PerceptionError as exc:  # WeightsError is one
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"{args.out}: the average of {len(args.weights)} {config.name} weights files")
    return 0


if __name__ == "__main__":
    sys.exit(main())
