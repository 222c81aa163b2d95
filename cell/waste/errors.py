"""Exceptions raised by the waste-object package.

Every error derives from `WasteError`; the ones a user can cause with bad input also derive from
`ValueError`, so ``except ValueError`` keeps working for callers that do not know this package.
"""

from __future__ import annotations


class WasteError(Exception):
    """Base class of every error raised by `cell.waste`."""


class UnknownCategoryError(WasteError, ValueError):
    """A category name that is not one of the 13 waste categories (the message lists the valid ones)."""


class CatalogError(WasteError, ValueError):
    """A user object catalog (``catalog.json`` plus mesh files) that cannot be loaded.

    The message names the catalog file, the entry index and the offending field or mesh file.
    """


class ShapeError(WasteError):
    """A procedural or user shape whose geometry is unusable (empty, degenerate, not a volume)."""
