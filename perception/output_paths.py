"""Output paths of the command-line tools, checked when the arguments are read.

`writable_directory` and `writable_file` are argparse types: a path that cannot be written is a usage error
before any work starts, not a traceback at the last write of a long run. The check writes and removes one
temporary file in the nearest folder of the path that exists; the path's own folders are made later, when the
results are written.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path


def _check_folder(folder: Path, shown: Path) -> None:
    """Raise ArgumentTypeError unless `folder` is, or can be made as, a folder this process can write into."""
    base = folder.absolute()
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise argparse.ArgumentTypeError(f"cannot write {shown}: {base} is not a folder")
    try:
        with tempfile.TemporaryFile(dir=base):
            pass
    except OSError:
        raise argparse.ArgumentTypeError(f"cannot write {shown}: no file can be made in {base}") from None


def writable_directory(text: str) -> Path:
    """An output folder: one that exists and can be written into, or one that can be made."""
    path = Path(text)
    _check_folder(path, path)
    return path


def writable_file(text: str) -> Path:
    """An output file: a new or existing file in a folder that can be written into, or made."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"cannot write the file {path}: it is a folder")
    _check_folder(path.parent, path)
    return path
