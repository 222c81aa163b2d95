"""Detector weight files: state dict + `DetectorConfig` dict + metadata, read with `torch.load(weights_only=True)`.

The format tag differs from the grasp networks' (`perception.weights_io`), so a grasp-network file given as
detector weights (or any other file) is refused with a `WeightsError` that says what the file is.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from perception.detection.config import DetectorConfig
from perception.detection.model import YoloDetector
from perception.weights_io import FORMAT as GRASP_FORMAT
from perception.weights_io import WeightsError, load_state_into

FORMAT = "waste-cell-detector/1"


def save_detector(path: str | Path, model: YoloDetector, metadata: dict[str, Any] | None = None) -> None:
    """Write `model`'s state dict, its config and JSON-able `metadata` to `path` (atomically)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}
    tmp = path.with_suffix(path.suffix + ".tmp")
    torch.save({"format": FORMAT, "config": model.config.to_dict(), "state_dict": state,
                "metadata": metadata or {}}, tmp)
    tmp.replace(path)


def load_detector(path: str | Path) -> tuple[YoloDetector, dict[str, Any]]:
    """(model in eval mode, metadata) from a detector weights file; `WeightsError` if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise WeightsError(f"{path}: no such detector weights file (train one with python -m "
                           "perception.train_detector --weights-out PATH)")
    try:
        record = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many kinds for corrupt or unsafe files
        raise WeightsError(f"{path}: not a readable weights file ({type(exc).__name__}: {exc})") from exc
    if isinstance(record, dict) and record.get("format") == GRASP_FORMAT:
        raise WeightsError(f"{path}: holds grasp-network weights, not detector weights (format {FORMAT})")
    if not isinstance(record, dict) or record.get("format") != FORMAT or "state_dict" not in record:
        raise WeightsError(f"{path}: not a detector weights file of this project (format {FORMAT})")
    try:
        config = DetectorConfig.from_dict(record["config"])
    except (TypeError, ValueError, KeyError) as exc:
        raise WeightsError(f"{path}: bad detector config in the file: {exc}") from exc
    model = YoloDetector(config)
    load_state_into(model, record["state_dict"], source=str(path))
    model.eval()
    return model, dict(record.get("metadata", {}))
