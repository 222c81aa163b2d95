"""Grasp planners behind one contract (`cell.planners.base.Planner`).

`oracle` plans from ground truth; `cegrnet` (the default of the episode) and `grconvnet` from the camera,
with the shipped detector and grasp-network weights (`cell.planners.network_planner`); `cegrnet_nofit`
is CE-GR-NET's grasps as decoded, without the planner's depth fit (an ablation).
"""

from __future__ import annotations

from cell.exceptions import ConfigError
from cell.planners.base import Planner, PlanOutput
from cell.planners.oracle import OraclePlanner

NETWORK_PLANNERS = ("cegrnet", "grconvnet", "cegrnet_nofit")
PLANNER_NAMES = ("oracle", *NETWORK_PLANNERS)
DEFAULT_PLANNER = "cegrnet"


def make_planner(name: str) -> Planner:
    """A planner by name; a clear error for a name that does not exist or weights that are missing."""
    if name == "oracle":
        return OraclePlanner()
    if name in NETWORK_PLANNERS:
        from cell.planners.network_planner import make_network_planner

        return make_network_planner(name)
    raise ConfigError(f"unknown planner {name!r}; available: {', '.join(PLANNER_NAMES)}")


__all__ = ["DEFAULT_PLANNER", "NETWORK_PLANNERS", "PLANNER_NAMES", "PlanOutput", "Planner", "make_planner",
           "OraclePlanner"]
