"""The oracle planner: grasps from ground-truth object poses and shapes.

For each object it finds the horizontal direction across which the object's collision geometry is
narrowest (the fingers close along it; among nearly equal widths the one closest to the belt direction,
which keeps the pads off the side rails), centres the grasp on that extent, and grasps at the height of
the centre of mass (no torque about the grip), but no deeper than the palm allows below the object's
top and never so low that the pads touch the belt.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from cell.grasp import WorldGrasp, gripper_opening_m
from cell.planners.base import PlanOutput
from cell.waste.rotations import quat_to_matrix
from robots import MAX_OPENING_M

if TYPE_CHECKING:
    from cell.world import Cell

MAX_GRASP_DEPTH_BELOW_TOP_M = 0.06
"""How far below the object's top the TCP (pad centre) may go: the palm face is 80 mm above the TCP."""
PAD_CLEARANCE_ABOVE_BELT_M = 0.014
"""Lowest TCP height above the belt: pads are 20 mm tall, so 4 mm stay between pad and belt."""
WIDTH_TIE_M = 0.003
"""Widths within this of the narrowest count as equal when choosing the closing direction."""
WIDTH_MARGIN_M = 0.005
"""A grasp needs this much opening beyond the object's width."""
_ANGLES_RAD = np.deg2rad(np.arange(0.0, 180.0, 2.0))
_DIRECTIONS = np.stack([np.cos(_ANGLES_RAD), np.sin(_ANGLES_RAD), np.zeros_like(_ANGLES_RAD)], axis=1)


def wrap_half_turn(angle_rad: float) -> float:
    """Wrap to [-pi/2, pi/2): a parallel gripper is symmetric under a half turn."""
    return float((angle_rad + np.pi / 2) % np.pi - np.pi / 2)


def ground_truth_grasp(obj, pos_m: np.ndarray, quat_wxyz: np.ndarray, *, belt_top_z_m: float,
                       time_s: float, object_id: int, category: str) -> WorldGrasp | None:
    """The oracle's grasp on one object, or None if it is wider than the gripper everywhere."""
    R = quat_to_matrix(np.asarray(quat_wxyz, dtype=float))
    coarse = obj.support_m(_DIRECTIONS @ R) + obj.support_m(-_DIRECTIONS @ R)
    # Refine around the coarse minimum (a long object's width grows fast with the angle error).
    fine_rad = _ANGLES_RAD[int(np.argmin(coarse))] + np.deg2rad(np.arange(-2.0, 2.0001, 0.05))
    dirs = np.stack([np.cos(fine_rad), np.sin(fine_rad), np.zeros_like(fine_rad)], axis=1)
    d_obj = dirs @ R  # world directions in the object frame (rows R^T u)
    h_plus, h_minus = obj.support_m(d_obj), obj.support_m(-d_obj)
    widths = h_plus + h_minus
    k = int(np.argmin(widths))
    # Round objects: any near-minimal direction will do; prefer closing along the belt (+x).
    coarse_ok = coarse <= coarse.min() + WIDTH_TIE_M
    k_coarse = int(np.argmax(np.where(coarse_ok, np.abs(_DIRECTIONS[:, 0]), -1.0)))
    if abs(_DIRECTIONS[k_coarse, 0]) > abs(np.cos(fine_rad[k])) + 0.05 and coarse[k_coarse] <= widths[k] + WIDTH_TIE_M:
        dirs = _DIRECTIONS[k_coarse:k_coarse + 1]
        fine_rad = _ANGLES_RAD[k_coarse:k_coarse + 1]
        d_obj = dirs @ R
        h_plus, h_minus = obj.support_m(d_obj), obj.support_m(-d_obj)
        widths = h_plus + h_minus
        k = 0
    width = float(widths[k])
    if width + WIDTH_MARGIN_M > MAX_OPENING_M:
        return None
    u = dirs[k]
    centre_u = 0.5 * (h_plus[k] - h_minus[k])  # offset of the extent's middle from the COM along u
    top_z = pos_m[2] + float(obj.support_m((np.array([0.0, 0.0, 1.0]) @ R)[None])[0])
    z = min(max(float(pos_m[2]), top_z - MAX_GRASP_DEPTH_BELOW_TOP_M), top_z - 0.005)
    z = max(z, belt_top_z_m + PAD_CLEARANCE_ABOVE_BELT_M)  # flat objects: the pads' lower half grips
    p = np.asarray(pos_m, dtype=float) + centre_u * u
    p[2] = z
    # Fingers close along (sin yaw, -cos yaw): yaw = angle(u) + pi/2.
    yaw = wrap_half_turn(float(fine_rad[k]) + np.pi / 2)
    quality = float(np.clip(1.0 - width / MAX_OPENING_M, 0.0, 1.0))
    return WorldGrasp(p, yaw, width, quality, category, time_s, object_id, info={"top_z_m": top_z})


FINGER_HALF_THICKNESS_M = 0.010
"""Half of a finger's footprint along the closing direction (pad + finger link + margin)."""
FINGER_HALF_WIDTH_M = 0.015
"""Half of a finger's footprint across the closing direction (20 mm finger + margin)."""


def fingers_blocked(grasp: WorldGrasp, neighbours: list[tuple[object, np.ndarray, np.ndarray]]) -> bool:
    """Whether either open finger would come down on a neighbouring object (its extent in the grasp frame)."""
    c = np.array([np.sin(grasp.yaw_rad), -np.cos(grasp.yaw_rad), 0.0])  # closing direction
    p = np.array([np.cos(grasp.yaw_rad), np.sin(grasp.yaw_rad), 0.0])
    half_open = 0.5 * gripper_opening_m(grasp.width_m) + FINGER_HALF_THICKNESS_M
    gc, gp = grasp.position_m @ c, grasp.position_m @ p
    for obj, pos, quat in neighbours:
        R = quat_to_matrix(np.asarray(quat, dtype=float))
        dirs = np.stack([c, -c, p, -p]) @ R
        h = obj.support_m(dirs)
        oc, op = pos @ c, pos @ p
        if oc + h[0] < gc - half_open - FINGER_HALF_THICKNESS_M or oc - h[1] > gc + half_open + FINGER_HALF_THICKNESS_M:
            continue  # beyond both fingers along the closing direction
        if op + h[2] < gp - FINGER_HALF_WIDTH_M or op - h[3] > gp + FINGER_HALF_WIDTH_M:
            continue  # beside the fingers
        # Inside the span between the fingers is fine only if clear of both fingers' footprints.
        lo, hi = oc - h[1], oc + h[0]
        left = (gc + half_open - FINGER_HALF_THICKNESS_M, gc + half_open + FINGER_HALF_THICKNESS_M)
        right = (gc - half_open - FINGER_HALF_THICKNESS_M, gc - half_open + FINGER_HALF_THICKNESS_M)
        if (lo < left[1] and hi > left[0]) or (lo < right[1] and hi > right[0]):
            return True
    return False


class OraclePlanner:
    """Grasps from ground truth: knows every object's pose and shape exactly."""

    name = "oracle"
    replan_period_s = 0.1

    def calibrate(self, cell: "Cell") -> None:
        """Ground truth needs no calibration."""

    def plan(self, cell: "Cell", *, targets: tuple[str, ...]) -> PlanOutput:
        t0 = time.perf_counter()
        grasps = []
        active = cell.pool.active_slots()
        poses = {s.index: cell.pool.pose(cell.data, s) for s in active}
        for slot in active:
            if slot.category not in targets:
                continue
            pos, quat = cell.pool.pose(cell.data, slot)
            if not cell.in_view(pos):
                continue
            g = ground_truth_grasp(slot.obj, pos, quat, belt_top_z_m=cell.layout.top_z_m, time_s=cell.time_s,
                                   object_id=slot.instance_id, category=slot.category)
            if g is None:
                grasps.append(WorldGrasp(pos, 0.0, float("inf"), 0.0, slot.category, cell.time_s, slot.instance_id,
                                         info={"no_grasp": "wider than the gripper"}))
                continue
            neighbours = [(o.obj, *poses[o.index]) for o in active if o is not slot
                          and np.linalg.norm(poses[o.index][0][:2] - pos[:2]) < 0.35]
            if fingers_blocked(g, neighbours):
                g = WorldGrasp(g.position_m, g.yaw_rad, g.width_m, 0.0, g.category, g.time_s, g.object_id,
                               info={**g.info, "no_grasp": "a finger would land on a neighbour"})
            grasps.append(g)
        grasps.sort(key=lambda g: -g.position_m[0])  # most downstream first: it leaves soonest
        return PlanOutput(grasps, {"plan": (time.perf_counter() - t0) * 1e3})
