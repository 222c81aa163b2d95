"""A grasp in the world (paper Eq. 3): where the TCP goes, how it turns and how far it opens."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from robots import MAX_OPENING_M

OPENING_MARGIN_M = 0.02
"""The gripper opens this much wider than the object before it descends."""


def gripper_opening_m(width_m: float) -> float:
    """How far the gripper opens for an object `width_m` wide (m): the width plus a margin, capped."""
    return min(float(width_m) + OPENING_MARGIN_M, MAX_OPENING_M)


@dataclass(frozen=True)
class WorldGrasp:
    """A top-down grasp at simulated time `time_s`.

    position_m: TCP target in the world at `time_s` (metres); the object moves with the belt after that.
    yaw_rad: rotation of the TCP about world z; the TCP rotation is Rz(yaw) @ diag(1, -1, -1), so the
    fingers close along (sin yaw, -cos yaw, 0). Grasps at yaw and yaw + pi are the same.
    width_m: the object's width across the closing direction (the gripper opens wider than this).
    quality: in [0, 1]. category: the planner's class for the object. object_id: the instance it targets,
    when the planner knows it (-1 otherwise). image_rect: (u, v, theta, width_px, height_px) for display.
    """

    position_m: np.ndarray
    yaw_rad: float
    width_m: float
    quality: float
    category: str
    time_s: float
    object_id: int = -1
    image_rect: tuple[float, float, float, float, float] | None = None
    info: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"position_m": [round(float(x), 5) for x in self.position_m], "yaw_rad": round(float(self.yaw_rad), 5),
                "width_m": round(float(self.width_m), 5), "quality": round(float(self.quality), 4),
                "category": self.category, "time_s": round(float(self.time_s), 4), "object_id": int(self.object_id),
                **({"info": _json_info(self.info)} if _json_info(self.info) else {})}


def _json_info(info: dict) -> dict:
    """The scalar entries of a grasp's `info` (numbers rounded to 4 decimals, strings as they are)."""
    out = {}
    for k, v in info.items():
        if isinstance(v, str):
            out[k] = v
        elif isinstance(v, (bool, np.bool_)):
            out[k] = bool(v)
        elif isinstance(v, (int, float, np.integer, np.floating)):
            out[k] = round(float(v), 4)
    return out
