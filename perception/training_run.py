"""What a training run leaves behind, the same for every network: metrics, history, the model card, and
with `--weights-out` the shipped weights with their card beside them (`model_card_path`)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path


def model_card_path(weights: Path) -> Path:
    """The model card of a weights file: the same name with `.md` (cegrnet.pt -> cegrnet.md)."""
    return Path(weights).with_suffix(".md")


def card_summary(*, command: str, data: str, data_seed: int | None, steps: int, metrics: str) -> list[str]:
    """The model card's first table: the command that made the weights, the data and its seed, the steps
    and the headline metrics (markdown lines)."""
    return ["| card | |", "|---|---|", f"| command | `{command}` |",
            f"| data seed | {data_seed if data_seed is not None else 'unknown (no dataset card)'} (`{data}`) |",
            f"| steps | {steps} |", f"| metrics | {metrics} |", ""]


def dataset_seed(root: Path) -> int | None:
    """The seed a dataset was made with (from its dataset_card.json), None when it does not say."""
    try:
        return int(json.loads((Path(root) / "dataset_card.json").read_text())["config"]["seed"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def write_run_outputs(out: Path, *, metrics: dict, history: list, card: str, weights_out: Path | None) -> None:
    """OUT/metrics.json, OUT/history.json and OUT/MODEL_CARD.md; with `weights_out`, OUT/best.pt copied there
    and the card beside it."""
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    (out / "history.json").write_text(json.dumps(history))
    (out / "MODEL_CARD.md").write_text(card)
    if weights_out is not None:
        weights_out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out / "best.pt", weights_out)
        model_card_path(weights_out).write_text(card)
