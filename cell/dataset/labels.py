"""Grasp labels from geometry: antipodal top-down grasps on every visible object, as the camera sees them.

For each object (its pose in the pool and its collision parts) the labeller samples closing directions
(every `ANGLE_STEP_DEG` about world z, plus the exact local minima of the width, where the faces of a box
lie flat against the pads) and, for each, positions along the perpendicular. A candidate is kept when

1. width: the object's extent across the closing axis (support functions h(+u) + h(-u)) plus
   `WIDTH_MARGIN_M` is at most `MAX_LABEL_WIDTH_M` (80 mm: the 85 mm gripper less a margin);
2. friction (antipodal) check: flat pads push along +-u, so the contact normals are +-u and the grasp is
   antipodal when some line between the two contact regions lies within the friction cone
   (`FRICTION_CONE_DEG` about u, a conservative atan(mu)). The contact region on each side is the set of
   collision-hull points within `CONTACT_TOL_M` of that side's supporting plane; the check is that the
   regions' extents along the perpendicular p overlap, allowing a lateral shift of w * tan(cone), and that
   the pad's centre (the grasp offset along p) lies inside the overlap. A box turned 10 deg from its face
   normal touches the pads at two opposite corners far apart along p: rejected. A cylinder touches along
   generators on both sides: accepted at every angle;
3. height: the TCP starts at the oracle's height (centre of mass, no deeper than the palm allows below the
   top) and moves so that the 20 mm pads reach both contact regions (a tapered cup is touched only at its
   rim), never above 5 mm under the top and never so low that the pads touch the belt
   (`PAD_CLEARANCE_ABOVE_BELT_M`);
4. finger clearance: `cell.planners.oracle.fingers_blocked` against the neighbouring objects;
5. visibility: the grasp centre, seen at the object's top, falls on the object's instance mask.

Each object's `ObjectLabels.rejected` counts, per check (`REJECTION_CHECKS`), the candidates it turned down
first (the checks run in the order 1, 3, 2, 4, 5; 1-3 count closing directions, 4-5 grasp centres), so an
object without labels tells why.

Each kept world grasp becomes an image rectangle (`perception.grasp_rectangle` conventions): centre =
projection of the grasp point raised to the object's top (the surface the camera sees there), theta from
the projected closing axis, width_px = projected opening (width + `WIDTH_MARGIN_M`), jaw_px = projected
pad (`PAD_WIDTH_M`), category = `cell.waste.category_id` (-1 for user objects of category "other").
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from cell.grasp import WorldGrasp
from cell.planners.oracle import MAX_GRASP_DEPTH_BELOW_TOP_M, PAD_CLEARANCE_ABOVE_BELT_M, fingers_blocked
from cell.waste import CATEGORIES, category_id
from cell.waste.rotations import quat_to_matrix
from perception.camera_geometry import CameraExtrinsics, CameraIntrinsics, project_points
from perception.grasp_rectangle import UNKNOWN_CATEGORY, GraspRectangle, wrap_angle_rad

ANGLE_STEP_DEG = 10.0
"""Closing directions sampled about world z (deg), in [0, 180)."""
MAX_LABEL_WIDTH_M = 0.080
"""Widest opening a label may ask for (m): the 85 mm gripper minus a margin."""
WIDTH_MARGIN_M = 0.010
"""Opening of a rectangle beyond the object's width (m)."""
FRICTION_CONE_DEG = 15.0
"""Half-angle of the friction cone used by the antipodal check (deg); atan(0.8) would be 39 deg."""
CONTACT_TOL_M = 0.0015
"""Hull points within this of a supporting plane belong to that side's contact region (m)."""
PAD_WIDTH_M = 0.020
"""Pad size across the closing axis (m): the jaw side of a rectangle."""
PAD_HALF_OVERLAP_M = 0.005
"""The pad centre may lie this far beyond a contact region and still press on it (m)."""
MAX_OFFSET_FROM_COM_M = 0.030
"""Grasp centres at most this far from the centre of mass along the perpendicular (m): less gravity torque."""
OFFSET_SPACING_M = 0.012
"""Spacing of grasp centres along the perpendicular (m)."""
MAX_OFFSETS = 3
"""Grasp centres per closing direction."""
NEIGHBOUR_RADIUS_M = 0.35
PAD_REACH_M = 0.008
"""The pad band (TCP +- 10 mm) must overlap each contact region by at least 2 mm."""
REJECTION_CHECKS = ("opening", "pad_height", "friction", "finger_clearance", "centre_hidden", "too_few_visible_px")
"""Names of the checks above (1-5), and of an object too little of which is visible to be labelled at all."""


@dataclass(frozen=True)
class ObjectLabels:
    """Labels of one object in one scene."""

    instance_id: int
    category: str
    category_id: int
    bbox_xyxy_px: tuple[int, int, int, int] | None
    visible_px: int
    rectangles: list[GraspRectangle] = field(default_factory=list)
    world_grasps: list[WorldGrasp] = field(default_factory=list)
    rejected: Counter = field(default_factory=Counter)
    """Candidates turned down per check (`REJECTION_CHECKS`)."""

    def main_rejection(self) -> str | None:
        """The check that turned down most candidates of an object without labels; None when it has labels."""
        if self.rectangles or not self.rejected:
            return None
        return max(REJECTION_CHECKS, key=lambda check: self.rejected.get(check, 0))


def label_category_id(category: str) -> int:
    return category_id(category) if category in CATEGORIES else UNKNOWN_CATEGORY


def candidate_angles_rad(obj, R: np.ndarray, step_deg: float = ANGLE_STEP_DEG) -> np.ndarray:
    """Closing-direction angles (rad, [0, pi)): a regular grid plus the refined local minima of the width."""
    fine = np.deg2rad(np.arange(0.0, 180.0, 1.0))
    w = horizontal_widths(obj, R, fine)
    is_min = (w <= np.roll(w, 1)) & (w <= np.roll(w, -1)) & ((w < np.roll(w, 1) - 1e-6) | (w < np.roll(w, -1) - 1e-6))
    minima = []
    for a in fine[is_min]:
        ref = a + np.deg2rad(np.linspace(-1.0, 1.0, 41))
        minima.append(float(ref[int(np.argmin(horizontal_widths(obj, R, ref)))]) % np.pi)
    grid = list(np.deg2rad(np.arange(0.0, 180.0, step_deg)))
    out = list(minima)
    for a in grid:
        if all(abs(wrap_angle_rad(a - m)) > np.deg2rad(step_deg / 3) for m in minima):
            out.append(float(a))
    return np.array(sorted(out))


def horizontal_widths(obj, R: np.ndarray, angles_rad: np.ndarray) -> np.ndarray:
    d = np.stack([np.cos(angles_rad), np.sin(angles_rad), np.zeros_like(angles_rad)], axis=1) @ R
    return obj.support_m(d) + obj.support_m(-d)


def grasp_height_m(obj, pos_m: np.ndarray, R: np.ndarray, belt_top_z_m: float) -> tuple[float, float]:
    """(TCP z, object top z) in metres, as the oracle chooses them."""
    top_z = float(pos_m[2] + obj.support_m(np.array([[0.0, 0.0, 1.0]]) @ R)[0])
    z = min(max(float(pos_m[2]), top_z - MAX_GRASP_DEPTH_BELOW_TOP_M), top_z - 0.005)
    return max(z, belt_top_z_m + PAD_CLEARANCE_ABOVE_BELT_M), top_z


def antipodal_grasps(obj, pos_m: np.ndarray, quat_wxyz: np.ndarray, *, belt_top_z_m: float,
                     object_id: int = -1, category: str = "", time_s: float = 0.0,
                     neighbours: list | None = None, rejected: Counter | None = None) -> list[WorldGrasp]:
    """World grasps on one object that pass the width, friction, belt and finger-clearance checks.

    `rejected`, when given, counts the candidates each check turned down (see the module doc).
    """
    rejected = Counter() if rejected is None else rejected
    pos_m = np.asarray(pos_m, dtype=float)
    R = quat_to_matrix(np.asarray(quat_wxyz, dtype=float))
    pts = obj.collision_hull_points_m() @ R.T + pos_m
    z_default, top_z = grasp_height_m(obj, pos_m, R, belt_top_z_m)
    tan_cone = math.tan(math.radians(FRICTION_CONE_DEG))
    out = []
    for a in candidate_angles_rad(obj, R):
        u = np.array([math.cos(a), math.sin(a), 0.0])
        p = np.array([-math.sin(a), math.cos(a), 0.0])
        h_plus = float(obj.support_m((u @ R)[None])[0])
        h_minus = float(obj.support_m((-u @ R)[None])[0])
        width = h_plus + h_minus
        if width + WIDTH_MARGIN_M > MAX_LABEL_WIDTH_M:
            rejected["opening"] += 1
            continue
        su = (pts - pos_m) @ u
        sp = (pts - pos_m) @ p
        regions, z_lo, z_hi = [], -np.inf, np.inf
        for mask in (su >= h_plus - CONTACT_TOL_M, su <= -h_minus + CONTACT_TOL_M):
            regions.append((float(sp[mask].min()), float(sp[mask].max())))
            z_lo, z_hi = max(z_lo, float(pts[mask, 2].min())), min(z_hi, float(pts[mask, 2].max()))
        # The pads (TCP +- 10 mm) must reach both contact regions (a cup touches only at its rim): move the
        # TCP from its default height into [z_lo - 8 mm, z_hi + 8 mm], under the top, above the belt.
        z = float(np.clip(z_default, z_lo - PAD_REACH_M, z_hi + PAD_REACH_M))
        z = max(min(z, top_z - 0.005), belt_top_z_m + PAD_CLEARANCE_ABOVE_BELT_M)
        if not z_lo - PAD_REACH_M - 1e-9 <= z <= z_hi + PAD_REACH_M + 1e-9:
            rejected["pad_height"] += 1
            continue  # a contact region lies above or below the pads
        slack = 0.5 * width * tan_cone + PAD_HALF_OVERLAP_M
        lo = max(regions[0][0], regions[1][0]) - slack
        hi = min(regions[0][1], regions[1][1]) + slack
        lo, hi = max(lo, -MAX_OFFSET_FROM_COM_M), min(hi, MAX_OFFSET_FROM_COM_M)
        if lo > hi:
            rejected["friction"] += 1
            continue  # no line between the contact regions inside the friction cone
        n = int(min(MAX_OFFSETS, 1 + (hi - lo) // OFFSET_SPACING_M))
        offsets = lo + (np.arange(n) + 0.5) * (hi - lo) / n  # centres of n equal parts of [lo, hi]
        centre_u = 0.5 * (h_plus - h_minus)
        for c in offsets:
            g_pos = pos_m + centre_u * u + c * p
            g_pos[2] = z
            yaw = wrap_angle_rad(a + math.pi / 2)  # the fingers close along (sin yaw, -cos yaw) = +-u
            g = WorldGrasp(g_pos, yaw, width, 1.0, category, time_s, object_id,
                           info={"top_z_m": top_z, "closing_angle_rad": float(a)})
            if neighbours and fingers_blocked(g, neighbours):
                rejected["finger_clearance"] += 1
                continue
            out.append(g)
    return out


def world_grasp_to_rectangle(g: WorldGrasp, intrinsics: CameraIntrinsics, extrinsics: CameraExtrinsics,
                             *, category: int) -> GraspRectangle:
    """The image rectangle of a world grasp (centre seen at the object's top)."""
    a = float(g.info["closing_angle_rad"])
    u = np.array([math.cos(a), math.sin(a), 0.0])
    p = np.array([-math.sin(a), math.cos(a), 0.0])
    c = np.array(g.position_m, dtype=float)
    c[2] = float(g.info.get("top_z_m", c[2]))
    half_open = 0.5 * (g.width_m + WIDTH_MARGIN_M)
    pts = np.stack([c, c + half_open * u, c - half_open * u, c + 0.5 * PAD_WIDTH_M * p, c - 0.5 * PAD_WIDTH_M * p])
    uv, _ = project_points(pts, intrinsics, extrinsics)
    d = uv[1] - uv[2]
    theta = math.atan2(-d[1], d[0])  # v is down: counter-clockwise on screen is toward -v
    return GraspRectangle((float(uv[0, 0]), float(uv[0, 1])), theta, float(np.linalg.norm(d)),
                          float(np.linalg.norm(uv[3] - uv[4])), 1.0, category)


def mask_bbox(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    vs, us = np.nonzero(mask)
    if not len(us):
        return None
    return int(us.min()), int(vs.min()), int(us.max()), int(vs.max())


def scene_labels(objects: list[dict], instance_id: np.ndarray, intrinsics: CameraIntrinsics,
                 extrinsics: CameraExtrinsics, *, belt_top_z_m: float, min_visible_px: int = 30) -> list[ObjectLabels]:
    """Labels of every object in a scene.

    objects: dicts with "id" (instance id as in `instance_id`), "category", "obj" (WasteObject), "pos_m",
    "quat_wxyz". instance_id: (H, W) int image, -1 background.
    """
    h, w = instance_id.shape
    out = []
    for o in objects:
        mask = instance_id == o["id"]
        visible = int(mask.sum())
        cat_id = label_category_id(o["category"])
        labels = ObjectLabels(int(o["id"]), o["category"], cat_id, mask_bbox(mask), visible)
        out.append(labels)
        if visible < min_visible_px:
            labels.rejected["too_few_visible_px"] += 1
            continue
        pos = np.asarray(o["pos_m"], float)
        neighbours = [(n["obj"], np.asarray(n["pos_m"], float), np.asarray(n["quat_wxyz"], float)) for n in objects
                      if n is not o and np.linalg.norm(np.asarray(n["pos_m"])[:2] - pos[:2]) < NEIGHBOUR_RADIUS_M]
        grasps = antipodal_grasps(o["obj"], pos, o["quat_wxyz"], belt_top_z_m=belt_top_z_m, object_id=int(o["id"]),
                                  category=o["category"], neighbours=neighbours, rejected=labels.rejected)
        for g in grasps:
            rect = world_grasp_to_rectangle(g, intrinsics, extrinsics, category=cat_id)
            u, v = int(round(rect.u_px)), int(round(rect.v_px))
            if not (0 <= u < w and 0 <= v < h) or instance_id[v, u] != o["id"]:
                labels.rejected["centre_hidden"] += 1
                continue  # the grasp centre is hidden (under another object) or outside the image
            labels.rectangles.append(rect)
            labels.world_grasps.append(g)
    return out
