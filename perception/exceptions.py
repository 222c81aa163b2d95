"""Errors raised by the perception package.

Every error says what is wrong and, where a file is involved, names it, so that a user can fix the
dataset or the call without reading the code. All errors derive from `PerceptionError`.
"""

from __future__ import annotations

from pathlib import Path


class PerceptionError(Exception):
    """Base class of every error raised by `perception`."""


class InvalidGraspError(PerceptionError, ValueError):
    """A grasp rectangle with impossible values (non-finite centre, non-positive size, bad category)."""


class DatasetError(PerceptionError):
    """A dataset file is missing, unreadable or malformed.

    `path` is the offending file (or directory); `line` is the 1-based line number for text files when
    the problem is on one line, else None.
    """

    def __init__(self, path: str | Path, reason: str, *, line: int | None = None, hint: str | None = None):
        self.path = Path(path)
        self.line = line
        self.reason = reason
        where = f"{self.path}" if line is None else f"{self.path}, line {line}"
        message = f"{where}: {reason}"
        if hint:
            message += f" ({hint})"
        super().__init__(message)


class EmptyDatasetError(DatasetError):
    """A dataset directory holds no sample of the expected layout."""


class EvaluationError(PerceptionError, ValueError):
    """An evaluation that cannot be computed (no images, images without ground truth, unknown ids)."""


class DepthPreprocessingError(PerceptionError, ValueError):
    """A depth image that cannot be preprocessed (wrong shape, no valid pixel at all)."""
