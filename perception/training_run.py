"""What a training run leaves behind, the same for every network: metrics, history, the model card, and
with `--weights-out` the shipped weights with their card beside them (`model_card_path`)."""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

#: The fields every model card states, in order (DESIGN.md: command, data seed, steps, metrics, date).
CARD_FIELDS = ("command", "data", "data_seed", "steps", "metrics", "date")


def model_card_path(weights: Path) -> Path:
    """The model card of a weights file, beside it: cegrnet.pt -> cegrnet.md."""
    return Path(weights).with_suffix(".md")


def card_json_path(weights: Path) -> Path:
    """The machine-readable card of a weights file, beside it: its fields as JSON (cegrnet.pt -> cegrnet.json)."""
    return Path(weights).with_suffix(".json")


def card_fields(*, command: str, data: str, data_seed: int | None, steps: int, metrics: str,
                date: str | None = None) -> dict:
    """A model card's fields (`CARD_FIELDS`); the date defaults to today."""
    return {"command": command, "data": data, "data_seed": data_seed, "steps": int(steps), "metrics": metrics,
            "date": date or time.strftime("%Y-%m-%d")}


def write_card_fields(weights: Path, fields: dict) -> None:
    """State `fields` in the card of `weights`, machine-readably: as YAML front matter at the top of its
    markdown card (replacing any there) and as the JSON card beside it."""
    unknown = set(fields) ^ set(CARD_FIELDS)
    if unknown:
        raise ValueError(f"card fields must be exactly {CARD_FIELDS}, got {sorted(fields)}")
    md = model_card_path(weights)
    text = md.read_text() if md.is_file() else ""
    if text.startswith("---\n") and "\n---\n" in text[4:]:
        text = text[text.index("\n---\n", 4) + 5:].lstrip("\n")
    front = ["---", *(f"{k}: {json.dumps(fields[k])}" for k in CARD_FIELDS), "---", ""]
    md.write_text("\n".join(front) + "\n" + text)
    card_json_path(weights).write_text(json.dumps({k: fields[k] for k in CARD_FIELDS}, indent=1) + "\n")


def card_summary(*, command: str, data: str, data_seed: int | None, steps: int, metrics: str,
                 date: str | None = None) -> list[str]:
    """The model card's first table: the command that made the weights, the data and its seed, the steps,
    the headline metrics and, when given, the date (markdown lines)."""
    return ["| card | |", "|---|---|", f"| command | `{command}` |",
            f"| data seed | {data_seed if data_seed is not None else 'unknown (no dataset card)'} (`{data}`) |",
            f"| steps | {steps} |", f"| metrics | {metrics} |", *([f"| date | {date} |"] if date else []), ""]


def dataset_seed(root: Path) -> int | None:
    """The seed a dataset was made with (from its dataset_card.json), None when it does not say."""
    try:
        return int(json.loads((Path(root) / "dataset_card.json").read_text())["config"]["seed"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def write_run_outputs(out: Path, *, metrics: dict, history: list, card: str, weights_out: Path | None,
                      fields: dict | None = None) -> None:
    """OUT/metrics.json, OUT/history.json and OUT/MODEL_CARD.md; with `weights_out`, OUT/best.pt copied there
    and the card beside it, with `fields` (`card_fields`) stated by `write_card_fields`."""
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    (out / "history.json").write_text(json.dumps(history))
    (out / "MODEL_CARD.md").write_text(card)
    if weights_out is not None:
        weights_out.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(out / "best.pt", weights_out)
        model_card_path(weights_out).write_text(card)
        if fields is not None:
            write_card_fields(weights_out, fields)
