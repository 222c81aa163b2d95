"""Grasp planners behind one contract (`cell.planners.base.Planner`)."""

from __future__ import annotations

from cell.exceptions import ConfigError
from cell.planners.base import Planner, PlanOutput
from cell.planners.oracle import OraclePlanner

PLANNERS = {"oracle": OraclePlanner}
COMING_PLANNERS = ("cegrnet", "grconvnet")


def make_planner(name: str) -> Planner:
    """A planner by name; a clear error for names that do not exist (yet)."""
    if name in PLANNERS:
        return PLANNERS[name]()
    if name in COMING_PLANNERS:
        raise ConfigError(f"planner {name!r} is not available yet (it needs trained perception weights); "
                          f"available: {', '.join(PLANNERS)}")
    raise ConfigError(f"unknown planner {name!r}; available: {', '.join(PLANNERS)}")


__all__ = ["PLANNERS", "PlanOutput", "Planner", "make_planner", "OraclePlanner"]
