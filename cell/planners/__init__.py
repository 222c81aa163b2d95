"""Grasp planners behind one contract (`cell.planners.base.Planner`).

`oracle` plans from ground truth; `cegrnet` (the default of the episode) and `grconvnet` from the camera,
with the shipped detector and grasp-network weights (`cell.planners.network_planner`); `cegrnet_nofit`
is CE-GR-NET's grasps as decoded, without the planner's depth fit (an ablation); `cegrnet_views8` and
`cegrnet_nofit_views8` average CE-GR-NET's maps over 8 turned and mirrored views (`perception.test_time_views`).
"""

from __future__ import annotations

from cell.exceptions import ConfigError
from cell.planners.base import Planner, PlanOutput
from cell.planners.oracle import OraclePlanner

NETWORK_PLANNERS = ("cegrnet", "grconvnet", "cegrnet_nofit", "cegrnet_views8", "cegrnet_nofit_views8")
PLANNER_NAMES = ("oracle", *NETWORK_PLANNERS)
#: What `cell.compare` runs by default: every planner with a single forward pass per look.
COMPARED_BY_DEFAULT = ("oracle", "cegrnet", "grconvnet", "cegrnet_nofit")
DEFAULT_PLANNER = "cegrnet"


def make_planner(name: str) -> Planner:
    """A planner by name; a clear error for a name that does not exist or weights that are missing."""
    if name == "oracle":
        return OraclePlanner()
    if name in NETWORK_PLANNERS:
        from cell.planners.network_planner import make_network_planner

        return make_network_planner(name)
    raise ConfigError(f"unknown planner {name!r}; available: {', '.join(PLANNER_NAMES)}")


__all__ = ["COMPARED_BY_DEFAULT", "DEFAULT_PLANNER", "NETWORK_PLANNERS", "PLANNER_NAMES", "PlanOutput", "Planner", "make_planner",
           "OraclePlanner"]
