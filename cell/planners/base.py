"""The planner contract: every grasp planner (oracle, CE-GR-NET, GR-ConvNet, ...) looks at the cell
and returns world grasps, so that all are measured by the same closed-loop episode."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

from cell.grasp import WorldGrasp

if TYPE_CHECKING:
    from cell.world import Cell


@dataclass
class PlanOutput:
    """Grasps found in one planning call, best first, with the time each stage took (ms, wall clock)."""

    grasps: list[WorldGrasp]
    timing_ms: dict[str, float] = field(default_factory=dict)


class Planner(Protocol):
    name: str

    def plan(self, cell: "Cell", *, targets: tuple[str, ...]) -> PlanOutput:
        """Grasps on objects of the `targets` categories as the cell is now (its simulated time)."""
        ...
