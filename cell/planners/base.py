"""The planner contract: every grasp planner (oracle, CE-GR-NET, GR-ConvNet, ...) looks at the cell
and returns world grasps, so that all are measured by the same closed-loop episode.

Besides the grasps a planner may hand the browser view what it saw and thought (all optional, the
oracle gives none of it). Pixel coordinates are camera pixels of `observation` (u right, v down, pixel
centres at integers); without an observation, of the camera image at the configured camera size.

- `observation`: the camera frame the planner planned on (`cell.camera.Observation`);
- `quality_map`: (H, W) grasp quality in [0, 1] covering `quality_map_box_px` (u_min, v_min, u_max, v_max)
  of the camera image, the whole image when that is None: a network's crop can be shown as it is;
- `detections`: boxes with category and score;
- per grasp, `WorldGrasp.image_rect = (u, v, theta_rad, width_px, jaw_px)` in the conventions of
  `perception.grasp_rectangle` (the viewer draws it; without one it projects the world grasp itself).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import numpy as np

from cell.grasp import WorldGrasp

if TYPE_CHECKING:
    from cell.camera import Observation
    from cell.world import Cell


@dataclass(frozen=True)
class Detection:
    """An object found in the image: its box (u_min, v_min, u_max, v_max) in camera pixels."""

    box_px: tuple[float, float, float, float]
    category: str
    score: float


@dataclass
class PlanOutput:
    """Grasps found in one planning call, best first, with the time each stage took (ms, wall clock),
    and optionally what the planner saw (see the module docstring)."""

    grasps: list[WorldGrasp]
    timing_ms: dict[str, float] = field(default_factory=dict)
    observation: "Observation | None" = None
    quality_map: np.ndarray | None = None
    quality_map_box_px: tuple[float, float, float, float] | None = None
    detections: list[Detection] = field(default_factory=list)


class Planner(Protocol):
    name: str
    replan_period_s: float
    """Simulated seconds between planning calls while the arm waits for something to pick."""

    def calibrate(self, cell: "Cell") -> None:
        """Called once by the episode before the first object enters the belt (the view is empty)."""
        ...

    def plan(self, cell: "Cell", *, targets: tuple[str, ...]) -> PlanOutput:
        """Grasps on objects of the `targets` categories as the cell is now (its simulated time)."""
        ...
