"""What the camera planner remembers of objects between looks: each object's class scores, summed.

Objects ride the belt, so a detection seen at time t0 at world point p is expected at
p + v (t - t0) later. Each new look matches its detections to the remembered objects by that prediction
(nearest within `MATCH_RADIUS_M`) and adds the detection's score to its class. The class with the
largest sum is the object's class: one unsure look does not decide the bin alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MATCH_RADIUS_M = 0.04
"""A detection this close to where a remembered object should be now is the same object."""
FORGET_AFTER_S = 3.0
"""An object not seen for this long is forgotten (it left the view or was picked)."""


@dataclass
class RememberedObject:
    position_m: np.ndarray
    """Belt-plane point (m, world) where it was at `time_s`."""
    time_s: float
    scores: dict[int, float] = field(default_factory=dict)
    """Summed detection scores per class id."""

    def predicted_m(self, time_s: float, belt_velocity_mps: np.ndarray) -> np.ndarray:
        return self.position_m + belt_velocity_mps * (time_s - self.time_s)

    @property
    def category(self) -> int:
        return max(self.scores, key=self.scores.get)


class ObjectMemory:
    """Class votes of the objects seen in recent looks, moved along with the belt."""

    def __init__(self) -> None:
        self.objects: list[RememberedObject] = []

    def clear(self) -> None:
        self.objects.clear()

    def update(self, points_m: list[np.ndarray | None], categories: list[int], scores: list[float], *,
               time_s: float, belt_velocity_mps: np.ndarray) -> list[tuple[int, float]]:
        """Add one look's detections (world points, None where unknown); for each, the voted class and the
        share of its object's votes that class has (1 when every look agreed)."""
        v = np.asarray(belt_velocity_mps, float)
        self.objects = [o for o in self.objects if time_s - o.time_s <= FORGET_AFTER_S]
        predicted = [o.predicted_m(time_s, v)[:2] for o in self.objects]
        taken: set[int] = set()
        voted = []
        for p, c, s in zip(points_m, categories, scores):
            if p is None:
                voted.append((int(c), 1.0))
                continue
            best, best_d = None, MATCH_RADIUS_M
            for i, q in enumerate(predicted):
                d = float(np.linalg.norm(q - np.asarray(p)[:2]))
                if i not in taken and d <= best_d:
                    best, best_d = i, d
            if best is None:
                obj = RememberedObject(np.asarray(p, float), time_s)
                self.objects.append(obj)
                predicted.append(obj.position_m[:2])
                best = len(self.objects) - 1
            taken.add(best)
            obj = self.objects[best]
            obj.position_m, obj.time_s = np.asarray(p, float), time_s
            obj.scores[int(c)] = obj.scores.get(int(c), 0.0) + float(s)
            voted.append((obj.category, obj.scores[obj.category] / sum(obj.scores.values())))
        return voted
