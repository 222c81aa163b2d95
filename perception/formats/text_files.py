"""Reading the text files of the dataset layouts (grasp lists, point clouds) with errors that name them."""

from __future__ import annotations

from pathlib import Path

from perception.exceptions import DatasetError


def read_text(path: str | Path, what: str) -> str:
    """The text of `path`; a DatasetError naming the file if it is missing or unreadable."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(path, f"missing {what} file")
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise DatasetError(path, f"unreadable {what} file: {exc}") from exc
