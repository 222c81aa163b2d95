"""Readers and writers of grasp-dataset layouts, one module per layout (`cornell`, `jacquard`).

Every reader returns `GraspSample`s; every missing or malformed file raises
`perception.exceptions.DatasetError` naming it, and a directory without samples raises
`perception.exceptions.EmptyDatasetError`.
"""

from perception.formats.sample import GraspSample

__all__ = ["GraspSample"]
