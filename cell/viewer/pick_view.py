"""What the 3D view shows of the pick under way: the planned TCP path and the grasp pose it aims at."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cell.waste.rotations import matrix_to_quat
from control import ArmKinematics, PickPlan

PATH_SAMPLES = 80


@dataclass
class PickView:
    """World frame, metres. `tcp_path_m` (N, 3): the TCP along the plan from its start to its end;
    `target_position_m`, `target_wxyz`: the TCP pose where the fingers close (TCP +z points down, the
    approach direction); `opening_m`: how far the fingers open before closing."""

    time_s: float
    object_id: int
    category: str
    tcp_path_m: np.ndarray
    target_position_m: np.ndarray
    target_wxyz: np.ndarray
    opening_m: float

    def to_dict(self) -> dict:
        return {"time_s": self.time_s, "object_id": self.object_id, "category": self.category,
                "tcp_path_m": np.round(self.tcp_path_m, 4).tolist(),
                "target_position_m": np.round(self.target_position_m, 5).tolist(),
                "target_wxyz": np.round(self.target_wxyz, 6).tolist(), "opening_m": round(self.opening_m, 5)}

    @classmethod
    def from_dict(cls, d: dict) -> "PickView":
        return cls(float(d["time_s"]), int(d["object_id"]), d["category"], np.asarray(d["tcp_path_m"], float),
                   np.asarray(d["target_position_m"], float), np.asarray(d["target_wxyz"], float), float(d["opening_m"]))


def pick_view(plan: PickPlan, *, object_id: int, category: str, kinematics: ArmKinematics,
              T_world_base: np.ndarray) -> PickView:
    """Sample the plan's joint trajectory and run it through the arm's forward kinematics."""
    times = np.linspace(plan.t_start, plan.t_end, PATH_SAMPLES)
    path = np.array([kinematics.tcp_pose(plan.at(t)[0], T_world_base=T_world_base)[:3, 3] for t in times])
    T_grasp = kinematics.tcp_pose(plan.at(plan.t_grasp)[0], T_world_base=T_world_base)
    return PickView(float(plan.t_start), int(object_id), category, path, T_grasp[:3, 3].copy(),
                    matrix_to_quat(T_grasp[:3, :3]), float(plan.request.opening_m))
