"""Weight files: a state dict plus the model config and a small metadata record, in one torch file.

Files are read with `torch.load(..., weights_only=True)`, so loading never runs code. A file whose
tensors do not fit the architecture it names gives a `WeightsError` that says what differs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from perception.exceptions import PerceptionError
from perception.models import ModelConfig, build_model

FORMAT = "waste-cell-grasp-net/1"


class WeightsError(PerceptionError, ValueError):
    """A weights file that is missing, unreadable or does not match the architecture."""


def save_weights(path: str | Path, model: nn.Module, config: ModelConfig, metadata: dict[str, Any] | None = None) -> None:
    """Write `model`'s state dict with its config and JSON-able `metadata` to `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save({"format": FORMAT, "config": config.to_dict(), "state_dict": state, "metadata": metadata or {}}, tmp)
    tmp.replace(path)


def read_weights_file(path: str | Path) -> dict[str, Any]:
    """The raw record of a weights file (format, config, state_dict, metadata), read without running code."""
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"{path}: no such weights file")
    try:
        record = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many kinds for corrupt or unsafe files
        raise WeightsError(f"{path}: not a readable weights file ({type(exc).__name__}: {exc})") from exc
    if not isinstance(record, dict) or record.get("format") != FORMAT or "state_dict" not in record:
        raise WeightsError(f"{path}: not a grasp-network weights file of this project (format {FORMAT})")
    return record


def load_state_into(model: nn.Module, state_dict: dict[str, torch.Tensor], *, source: str = "weights") -> None:
    """Load `state_dict` into `model`, or raise `WeightsError` naming the missing, extra or misshapen tensors."""
    own = model.state_dict()
    missing = sorted(set(own) - set(state_dict))
    extra = sorted(set(state_dict) - set(own))
    shapes = [k for k in own if k in state_dict and tuple(own[k].shape) != tuple(state_dict[k].shape)]
    if missing or extra or shapes:
        details = []
        if missing:
            details.append(f"{len(missing)} tensors missing (e.g. {missing[0]})")
        if extra:
            details.append(f"{len(extra)} unexpected tensors (e.g. {extra[0]})")
        if shapes:
            k = shapes[0]
            details.append(f"{len(shapes)} of another shape (e.g. {k}: file {tuple(state_dict[k].shape)}, "
                           f"model {tuple(own[k].shape)})")
        raise WeightsError(f"{source} do not fit the {type(model).__name__} architecture: " + "; ".join(details))
    model.load_state_dict(state_dict)


def load_weights(path: str | Path, *, expect: str | None = None) -> tuple[nn.Module, ModelConfig, dict[str, Any]]:
    """(model in eval mode, config, metadata) from a weights file; `expect` checks the model name."""
    record = read_weights_file(path)
    try:
        config = ModelConfig.from_dict(record["config"])
    except (TypeError, ValueError) as exc:
        raise WeightsError(f"{path}: bad model config in the file: {exc}") from exc
    if expect is not None and config.name != expect:
        raise WeightsError(f"{path}: holds a {config.name!r} network, expected {expect!r}")
    model = build_model(config)
    load_state_into(model, record["state_dict"], source=f"{path}")
    model.eval()
    return model, config, dict(record.get("metadata", {}))
