"""Perception planners: the cell sorts from its own camera images (detector + grasp network, Algorithm 2).

One planning call:
1. render: an RGB-D frame of the overhead camera (with the configured depth noise), stamped with the
   simulated time; the grasps it gives are where the objects were at that time, and the pick intercepts
   them further down the belt (`WorldGrasp.time_s` and the belt velocity);
2. arm mask: when a bounding sphere of the arm reaches into the image, the arm's own pixels are rendered
   from its geoms, their depth is dropped, and detections and grasps on them are discarded;
3. detect: the detector's boxes and classes (the primary class);
4. grasp net: one square crop of the image's height, about the most downstream target detection (objects
   further upstream come into the crop as the belt moves them), through the training preprocessing;
5. decode: Algorithm 2 (grasps inside each box, above tau, NMS, top-k), then to the world
   (`perception.world_grasp`): the TCP goes half the object's height below its top (at most
   `MAX_GRASP_DEPTH_BELOW_TOP_M`), never so low that the pads touch the belt.

A target detection that lies wholly in the crop but has no grasp above tau comes back as a grasp marked
`no_grasp`, so that the episode can say why the object was not picked. The planner does not know object
identities: `object_id` is -1 and the episode's referee finds which object a grasp was on.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from cell.arm_view import arm_in_view, arm_mask
from cell.camera import BACKGROUND_INSTANCE, Observation, camera_extrinsics
from cell.exceptions import ConfigError
from cell.grasp import WorldGrasp, gripper_opening_m
from cell.planners.base import Detection as ViewDetection
from cell.planners.base import PlanOutput
from cell.planners.object_memory import ObjectMemory
from cell.planners.oracle import MAX_GRASP_DEPTH_BELOW_TOP_M, PAD_CLEARANCE_ABOVE_BELT_M, WIDTH_MARGIN_M
from cell.waste import CATEGORIES
from robots import MAX_OPENING_M

if TYPE_CHECKING:
    from cell.world import Cell

WEIGHTS_DIR = Path(__file__).resolve().parents[2] / "perception" / "weights"
GRASP_WEIGHTS = {"cegrnet": WEIGHTS_DIR / "cegrnet.pt", "grconvnet": WEIGHTS_DIR / "grconvnet.pt"}
DETECTOR_WEIGHTS = WEIGHTS_DIR / "detector.pt"
TOP_K = 3
"""Grasps kept per detection (Algorithm 2)."""
CONFIDENT_DETECTION = 0.85
"""Below this detection score, a grasp is used only if the grasp network's class of the box (the mean class
probability over its object pixels) agrees with the detector's
(chosen on seed 1, 40 objects, with the class at the grasp centre as the check: sort accuracy 87.5 % at
0.7, 95.7 % at 0.85; recovery 84 % and 88 %. The box's class then replaced the centre's: on seed 3, sort
accuracy 81 % -> 88 %, recovery 59 % -> 64 %)."""
TAU = 0.1
"""Quality threshold of Algorithm 2 in the cell: the depth fit below rejects the grasps that would fail."""
MAX_ARM_FRACTION_OF_BOX = 0.05
"""A detection whose box is more than this fraction arm pixels is discarded (the arm hides or is the object)."""
ANGLE_ADJUSTMENTS_RAD = np.deg2rad([0.0, 15.0, -15.0, 30.0, -30.0, 45.0, -45.0, 60.0, -60.0])
"""Turns of the network's grasp angle tried, in order, when the grasp does not fit the depth profile."""
EDGE_MARGIN_PX = 60
"""Detections within this of the image's left or right edge (where the belt enters and leaves) wait: the
object may not be whole yet, and near the edge it is seen from the side, which the classes suffer from
most (measured: 9 picks of seed 0, sort accuracy 78 % at 3 px, 89 % at 60 px)."""
MIN_HEIGHT_ABOVE_BELT_M = 0.005
"""A grasp whose 'top' is lower than this above the belt is on the belt, not on an object."""
TOP_BELOW_GRASP_MIN_M = 0.005
"""The TCP stays at least this far below the object's top."""


def _tcp_height_m(top_z_m: float, belt_top_z_m: float) -> float:
    height = top_z_m - belt_top_z_m
    z = top_z_m - min(0.5 * height, MAX_GRASP_DEPTH_BELOW_TOP_M)
    z = min(z, top_z_m - TOP_BELOW_GRASP_MIN_M)
    return max(z, belt_top_z_m + PAD_CLEARANCE_ABOVE_BELT_M)


class NetworkPlanner:
    """Detector + grasp network (CE-GR-NET or GR-ConvNet) combined by Algorithm 2."""

    replan_period_s = 0.25
    """Simulated seconds between planning calls while the arm waits (a call costs tens of ms of wall time)."""

    def __init__(self, name: str, *, grasp_weights: Path | str, detector_weights: Path | str = DETECTOR_WEIGHTS,
                 precision: str = "auto", top_k: int = TOP_K, tau: float = TAU, depth_fit: bool = True,
                 detector=None, views: int = 1):
        from perception import fast_path
        from perception.grasp_network import GraspNetwork

        self.name = name
        for what, path in (("grasp network", grasp_weights), ("detector", detector_weights)):
            if detector is not None and what == "detector":
                continue
            if not Path(path).is_file():
                raise ConfigError(f"planner {name!r}: {what} weights {path} not found; train them with "
                                  f"{'python -m perception.train' if what == 'grasp network' else 'python -m perception.train_detector'}"
                                  f" (see the README)")
        fast_path.keep_freed_memory()  # each planning call then reuses the last call's memory
        self.net = GraspNetwork.load(grasp_weights, precision=precision, views=views)
        if detector is None:
            from perception.detection.detector import Detector

            detector = Detector.load(detector_weights, precision=precision)
        self.detector = detector
        self.top_k = top_k
        self.tau = tau
        self.depth_fit = depth_fit
        """False: grasps exactly as the network decodes them (centre, angle, width), no depth fit (an ablation)."""
        self.background_depth_m: np.ndarray | None = None
        self.memory = ObjectMemory()
        """Class votes of the objects seen in recent looks."""
        self.rejections: dict[str, int] = {}
        """Decoded grasps turned down so far, by reason (the depth fit's and the class check's)."""

    # --- calibration ----------------------------------------------------------------------------
    def calibrate(self, cell: "Cell") -> None:
        """Record the background: the depth of the empty belt (rails, edges and all) as the camera sees it.
        Call it with no object in view (the episode does, before the first object enters the belt)."""
        mujoco.mj_forward(cell.model, cell.data)
        self.background_depth_m = cell.camera.render_depth(cell.data)
        self.memory.clear()

    def _background(self, cell: "Cell") -> np.ndarray:
        if self.background_depth_m is None:
            raise ConfigError(f"planner {self.name!r} has no background depth: call calibrate(cell) with the belt "
                              f"empty before planning")
        return self.background_depth_m

    # --- stages ---------------------------------------------------------------------------------
    def _vote(self, detections: list, obs: Observation, cell: "Cell") -> tuple[list, list[float]]:
        """Each detection with the class voted over the looks at its object (`ObjectMemory`); where the
        votes overrule this look's class, its score times the votes' share. Also the share of each
        object's votes that its class has (1 when every look agreed)."""
        from perception.algorithm2 import Detection
        from perception.camera_geometry import deproject_pixels
        from perception.grasp_network import median_depth_m

        points = []
        for det in detections:
            x0, y0, x1, y1 = det.box_xyxy_px
            centre = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)])
            z = median_depth_m(obs.depth_m, *centre, half_px=5)
            points.append(None if z is None else deproject_pixels(centre[None], np.array([z]), obs.intrinsics,
                                                                  obs.extrinsics)[0])
        voted = self.memory.update(points, [d.category for d in detections], [d.score for d in detections],
                                   time_s=obs.time_s, belt_velocity_mps=np.array([cell.belt_speed_mps, 0.0, 0.0]))
        out = []
        for det, (c, share) in zip(detections, voted):
            # Where the votes overrule this look's class, its score counts only by the votes' share.
            score = float(det.score) * (share if c != det.category else 1.0)
            out.append(Detection(det.box_xyxy_px, int(c), score))
        return out, [float(share) for _, share in voted]

    def _render(self, cell: "Cell") -> Observation:
        m, d = cell.model, cell.data
        mujoco.mj_forward(m, d)
        cam = cell.camera
        rgb = cam.render_rgb(d)
        depth = cam.apply_depth_noise(cam.render_depth(d))
        empty_instance = np.full(depth.shape, BACKGROUND_INSTANCE, np.int32)
        return Observation(cell.time_s, rgb, depth, empty_instance, np.zeros(depth.shape, np.uint8),
                           cam.intrinsics, camera_extrinsics(m, d))

    def plan(self, cell: "Cell", *, targets: tuple[str, ...]) -> PlanOutput:
        from perception.algorithm2 import grasps_in_detections
        from perception.camera_geometry import deproject_pixels, project_points
        from perception.grasp_decoding import postprocess
        from perception.grasp_network import median_depth_m
        from perception.network_input import prepare_network_input
        from perception.image_crop import crop_and_resize
        from perception.world_grasp import grasp_in_world, object_mask

        timing: dict[str, float] = {}
        t = time.perf_counter()

        def lap(stage: str) -> None:
            nonlocal t
            now = time.perf_counter()
            timing[stage] = timing.get(stage, 0.0) + (now - t) * 1e3
            t = now

        obs = self._render(cell)
        lap("render")
        arm = None
        if arm_in_view(cell):
            arm = arm_mask(cell)
            obs.depth_m[arm] = 0.0
        lap("arm_mask")
        detections = self.detector.detect(obs.rgb, depth_m=obs.depth_m, class_agnostic=True)
        lap("detect")
        if arm is not None:
            detections = [det for det in detections if _arm_fraction(arm, det.box_xyxy_px) <= MAX_ARM_FRACTION_OF_BOX]
        detections, shares = self._vote(detections, obs, cell)
        vote_share = {id(det): share for det, share in zip(detections, shares)}
        width_px = obs.depth_m.shape[1]
        # Near the image's upstream or downstream edge an object is partly seen or seen from the side: wait.
        detections = [det for det in detections if det.box_xyxy_px[0] > EDGE_MARGIN_PX
                      and det.box_xyxy_px[2] < width_px - 1 - EDGE_MARGIN_PX]
        view_dets = [ViewDetection(tuple(float(b) for b in det.box_xyxy_px), CATEGORIES[det.category - 1],
                                   float(det.score)) for det in detections]
        wanted = [det for det in detections if CATEGORIES[det.category - 1] in targets]
        out = PlanOutput([], timing, observation=obs, detections=view_dets)
        if not wanted:
            return out

        h, w = obs.depth_m.shape
        crop_px = min(h, w)
        lead = max(wanted, key=lambda det: det.box_xyxy_px[0] + det.box_xyxy_px[2])
        cu = float(np.clip(0.5 * (lead.box_xyxy_px[0] + lead.box_xyxy_px[2]), (crop_px - 1) / 2, w - 1 - (crop_px - 1) / 2))
        cv = (h - 1) / 2.0
        net_in = prepare_network_input(obs.rgb, obs.depth_m, center_uv=(cu, cv), crop_px=crop_px,
                                       out_px=self.net.config.input_px)
        import torch

        x = torch.from_numpy(np.concatenate([net_in.rgb, net_in.depth], axis=0)[None].copy())
        raw = self.net.forward(x)
        lap("grasp_net")

        maps = postprocess(raw, index=0)
        half = (crop_px - 1) / 2.0
        crop_box = (cu - half, cv - half, cu + half, cv + half)
        out.quality_map, out.quality_map_box_px = maps.quality, crop_box
        objects = object_mask(obs.depth_m, self._background(cell))
        foreground, _ = crop_and_resize(objects.astype(np.float32), center_uv=(cu, cv), crop_px=crop_px,
                                        out_px=self.net.config.input_px)
        on_object = np.nan_to_num(foreground) > 0.5
        object_grasps = grasps_in_detections(maps, net_in.transform, wanted, top_k=self.top_k, tau=self.tau,
                                             allowed=on_object)
        box_classes = _box_classes(raw["class_logits"][0], wanted, net_in.transform, on_object)
        belt_z = cell.layout.top_z_m
        max_width = MAX_OPENING_M - WIDTH_MARGIN_M
        grasps_of: dict[int, list[WorldGrasp]] = {}
        for og in object_grasps:
            rect = og.rectangle
            if arm is not None and arm[int(np.clip(round(rect.v_px), 0, h - 1)), int(np.clip(round(rect.u_px), 0, w - 1))]:
                continue
            fit = None
            if not self.depth_fit:  # the network's grasp as decoded, at its top's depth
                gw = grasp_in_world(rect, obs.depth_m, obs.intrinsics, obs.extrinsics, max_width_m=max_width)
                if gw is None or gw.top_point_m[2] - belt_z < MIN_HEIGHT_ABOVE_BELT_M:
                    continue
                top_z = float(gw.top_point_m[2])
                fit = np.array([*gw.top_point_m[:2], _tcp_height_m(top_z, belt_z)]), gw.width_m, top_z
            for delta in ANGLE_ADJUSTMENTS_RAD if fit is None else ():  # the network's angle first, then the nearest that fits
                gw = grasp_in_world(rect.with_(theta_rad=rect.theta_rad + delta), obs.depth_m, obs.intrinsics,
                                    obs.extrinsics, max_width_m=max_width)
                if gw is None:
                    fit = "no depth under the grasp"
                    break
                fit = fit_to_depth(gw, obs, objects, belt_z_m=belt_z, max_width_m=max_width)
                if not isinstance(fit, str):
                    break
                self.rejections[fit] = self.rejections.get(fit, 0) + 1
            if isinstance(fit, str):
                continue
            position, width_m, top_z = fit
            # The rectangle of the fitted grasp, for display and for the referee: centred on its top.
            (u_fit, v_fit), z_fit = (a[0] for a in project_points(np.array([[*position[:2], top_z]]), obs.intrinsics,
                                                                  obs.extrinsics))
            opening_px = gripper_opening_m(width_m) * obs.intrinsics.fx_px / z_fit
            rect = gw.rectangle.with_(center_uv_px=(u_fit, v_fit), width_px=opening_px,
                                      jaw_px=PAD_WIDTH_M * obs.intrinsics.fx_px / z_fit)
            category = CATEGORIES[rect.category - 1]
            score = float(wanted[og.detection_index].score)
            if score < CONFIDENT_DETECTION and box_classes[og.detection_index] != rect.category:
                # The two stages disagree on an object the detector is unsure of: better to look again
                # as it comes closer than to drop it into the wrong bin.
                self.rejections["unsure class"] = self.rejections.get("unsure class", 0) + 1
                continue
            grasps_of.setdefault(og.detection_index, []).append(WorldGrasp(
                position, gw.yaw_rad, width_m, rect.quality, category, obs.time_s,
                image_rect=(rect.u_px, rect.v_px, rect.theta_rad, rect.width_px, rect.jaw_px),
                info={"top_z_m": top_z, "pixel_category": CATEGORIES[og.pixel_category - 1]
                      if og.pixel_category > 0 else "background", "detection_score": score,
                      "vote_share": vote_share[id(wanted[og.detection_index])]}))
        for index, det in enumerate(wanted):
            if index in grasps_of:
                continue
            x0, y0, x1, y1 = det.box_xyxy_px
            if x0 >= crop_box[0] and x1 <= crop_box[2]:  # seen whole by the network, and no grasp above tau
                centre = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)])
                z = median_depth_m(obs.depth_m, *centre, half_px=5)
                if z is None:
                    continue
                p = deproject_pixels(centre[None], np.array([z]), obs.intrinsics, obs.extrinsics)[0]
                grasps_of[index] = [WorldGrasp(p, 0.0, float("inf"), 0.0, CATEGORIES[det.category - 1], obs.time_s,
                                               info={"no_grasp": "no grasp above tau in the box that fits the depth (or whose class the two stages agree on)",
                                                     "image_uv_px": centre.tolist()})]
        # Most downstream object first (it leaves the pick zone soonest), each object's grasps best first.
        order = sorted(grasps_of, key=lambda i: -(wanted[i].box_xyxy_px[0] + wanted[i].box_xyxy_px[2]))
        for i in order:
            out.grasps.extend(sorted(grasps_of[i], key=lambda g: -g.quality))
        lap("decode")
        return out


PROFILE_HALF_LENGTH_M = 0.09
PROFILE_STEP_M = 0.002
PROFILE_ACROSS_M = np.array([-0.008, 0.0, 0.008])
"""Lines of the depth profile across the jaw (the pads are 20 mm wide)."""
FINGER_DEPTH_M = 0.020
"""Extent of a finger and its pad along the closing direction, beyond the opening."""
FINGER_ACROSS_M = np.array([-0.012, -0.006, 0.0, 0.006, 0.012])
FINGER_CLEARANCE_M = 0.012
"""What the fingers land on must lie this far below the TCP (the pads reach 10 mm below it)."""
MAX_RAISED_PAD_FRACTION_OF_HEIGHT = 0.67
"""A grasp raised to clear what a finger would land on keeps the pads' lowest point at most this fraction
of the object's height above the belt: on a round object lying down, the contact normal then tilts at most
20 deg from the horizontal (the pads' friction cone, mu 1.0, is 45 deg). On seeds 10-14, 0.75 (30 deg) lost
2 of 13 raised grasps, both with the pads' lowest point at 0.67-0.69 of the height."""


def fit_to_depth(gw, obs: Observation, objects: np.ndarray, *, belt_z_m: float,
                 max_width_m: float) -> tuple[np.ndarray, float, float] | str:
    """The grasp fitted to the depth image: (TCP position m, object width m, top z m), or why it does not fit.

    `objects` is the bool image of pixels above the background. The object's extent is measured along
    the jaw through the grasp centre and the grasp moved to its middle (for a grasp across a long object,
    the middle of its length), then along the closing axis (the network's width map is the least
    reliable of its outputs) and the grasp centred on it. It does not fit when no object is under the
    centre, the object is wider than the gripper there, or a finger would land on something (the real
    surface heights, rails included, under each finger's footprint).
    """
    from perception.camera_geometry import deproject_pixels, project_points
    from perception.world_grasp import height_profile_m, mask_profile, nearest_depth_profile_m, object_extent_m

    rect = gw.rectangle
    axis_uv, across_uv = rect.opening_axis_uv, rect.jaw_axis_uv
    offsets = np.arange(-PROFILE_HALF_LENGTH_M, PROFILE_HALF_LENGTH_M + 1e-9, PROFILE_STEP_M)
    args = (obs.depth_m, obs.intrinsics, obs.extrinsics)

    def measure(scale: float):
        centre_uv = np.array(rect.center_uv_px)
        along_jaw = object_extent_m(mask_profile(centre_uv, across_uv, offsets, objects, pixel_scale_m=scale), offsets)
        if along_jaw is None:
            return "no object under the grasp centre"
        centre_uv = centre_uv + across_uv * 0.5 * (along_jaw[0] + along_jaw[1]) / scale
        extent = object_extent_m(mask_profile(centre_uv, axis_uv, offsets, objects, pixel_scale_m=scale,
                                              across_uv=across_uv, across_m=PROFILE_ACROSS_M), offsets)
        if extent is None:
            return "no object under the grasp centre"
        lo, hi = extent
        inside = offsets[(offsets >= lo) & (offsets <= hi)]
        nearest = nearest_depth_profile_m(centre_uv, axis_uv, inside, obs.depth_m, pixel_scale_m=scale,
                                          across_uv=across_uv, across_m=PROFILE_ACROSS_M)
        if not np.isfinite(nearest).any():
            return "no object under the grasp centre"
        top_depth = float(np.nanpercentile(nearest, 10))  # the rim of a cup, not the floor seen inside it
        return centre_uv + axis_uv * 0.5 * (lo + hi) / scale, hi - lo, top_depth

    # Metres per pixel at the top's depth: measured once at the rectangle's depth, then at the top found.
    m = measure(gw.depth_m / obs.intrinsics.fx_px)
    if isinstance(m, str):
        return m
    m = measure(m[2] / obs.intrinsics.fx_px)
    if isinstance(m, str):
        return m
    centre_uv, width, top_depth = m
    scale = top_depth / obs.intrinsics.fx_px
    if width > max_width_m:
        return "wider than the gripper across the grasp"
    top = deproject_pixels(centre_uv[None], np.array([top_depth]), obs.intrinsics, obs.extrinsics)[0]
    top_z = float(top[2])
    if top_z - belt_z_m < MIN_HEIGHT_ABOVE_BELT_M:
        return "no object under the grasp centre"
    z_tcp = _tcp_height_m(top_z, belt_z_m)
    if top_z - belt_z_m > TALL_OBJECT_M:
        refit = _centre_on_top(top, axis_uv, across_uv, obs, objects, band_m=top_z - z_tcp + PAD_HALF_HEIGHT_M)
        if refit is not None:
            top, width = refit
            centre_uv = project_points(top[None], obs.intrinsics, obs.extrinsics)[0][0]
            if width > max_width_m:
                return "wider than the gripper across the grasp"
    half_open = 0.5 * gripper_opening_m(width)
    landing_z = -np.inf  # the highest surface under either finger's footprint
    for side in (-1.0, 1.0):
        finger = side * (half_open + np.linspace(0.0, FINGER_DEPTH_M, 6))
        z = height_profile_m(centre_uv, axis_uv, finger, *args, pixel_scale_m=scale,
                             across_uv=across_uv, across_m=FINGER_ACROSS_M)
        landing_z = max(landing_z, float(np.nanmax(np.append(z, -np.inf))))
    if landing_z > z_tcp - FINGER_CLEARANCE_M:
        # Over a low neighbour or a rail: grasp higher, if the pads still reach low enough on the object
        # (a round object's surface turns away from the pads above its middle).
        z_tcp = landing_z + FINGER_CLEARANCE_M
        lowest_pad_z = z_tcp - PAD_HALF_HEIGHT_M
        if (z_tcp > top_z - TOP_BELOW_GRASP_MIN_M
                or lowest_pad_z > belt_z_m + MAX_RAISED_PAD_FRACTION_OF_HEIGHT * (top_z - belt_z_m)):
            return "a finger would land on something"
    return np.array([top[0], top[1], z_tcp]), float(width), top_z


TALL_OBJECT_M = 0.08
"""Objects taller than this are re-centred on their top in the world (perspective shows their sides)."""
PAD_HALF_HEIGHT_M = 0.010
"""The pads reach this far below the TCP."""
PAD_WIDTH_M = 0.020
"""Width of a pad across the closing direction (the jaw of a displayed rectangle)."""
TOP_WINDOW_M = 0.07
"""Half size of the world square about the grasp in which the top's points are gathered."""


def _centre_on_top(top_m: np.ndarray, axis_uv: np.ndarray, across_uv: np.ndarray, obs: Observation,
                   objects: np.ndarray, *, band_m: float) -> tuple[np.ndarray, float] | None:
    """A tall object seen off the optical axis shows its side in the image, so image extents mix its top
    with its flank: re-centre on the world points of the part the fingers close around (down to `band_m`
    below its top). (top point m, width m along the closing axis), or None when too few points are there."""
    from perception.camera_geometry import deproject_pixels, project_points

    K, ext = obs.intrinsics, obs.extrinsics
    uv_top, z_cam = project_points(top_m[None], K, ext)
    u, v = uv_top[0]
    r_px = int(np.ceil(2 * TOP_WINDOW_M * K.fx_px / max(float(z_cam[0]), 1e-3)))
    h, w = objects.shape
    u0, u1 = max(int(u) - r_px, 0), min(int(u) + r_px + 1, w)
    v0, v1 = max(int(v) - r_px, 0), min(int(v) + r_px + 1, h)
    vs, us = np.nonzero(objects[v0:v1, u0:u1])
    if vs.size < 20:
        return None
    uv = np.stack([us + u0, vs + v0], axis=1).astype(float)
    pts = deproject_pixels(uv, obs.depth_m[vs + v0, us + u0], K, ext)
    near = (np.abs(pts[:, 0] - top_m[0]) < TOP_WINDOW_M) & (np.abs(pts[:, 1] - top_m[1]) < TOP_WINDOW_M)
    pts = pts[near & (pts[:, 2] >= top_m[2] - band_m)]
    if len(pts) < 20:
        return None
    R = ext.T_world_cam[:3, :3]
    closing = R @ np.array([axis_uv[0], axis_uv[1], 0.0])
    jaw = R @ np.array([across_uv[0], across_uv[1], 0.0])
    closing, jaw = closing[:2] / np.linalg.norm(closing[:2]), jaw[:2] / np.linalg.norm(jaw[:2])
    rel = pts[:, :2] - top_m[:2]
    a, b = rel @ closing, rel @ jaw
    a_lo, a_hi = np.percentile(a, [1, 99])
    b_lo, b_hi = np.percentile(b, [1, 99])
    centre = top_m.copy()
    centre[:2] += 0.5 * (a_lo + a_hi) * closing + 0.5 * (b_lo + b_hi) * jaw
    return centre, float(a_hi - a_lo)


def _box_classes(class_logits: np.ndarray, detections: list, transform, on_object: np.ndarray) -> list[int]:
    """The grasp network's class of each detection: the object class (1..13) of highest mean probability
    over the box's object pixels (0 when the box has none in the crop)."""
    from perception.algorithm2 import box_mask

    z = class_logits - class_logits.max(axis=0, keepdims=True)
    prob = np.exp(z)
    prob /= prob.sum(axis=0, keepdims=True)
    out = []
    for det in detections:
        mask = box_mask(det.box_xyxy_px, transform, on_object.shape[0]) & on_object
        out.append(int(prob[1:, mask].mean(axis=1).argmax()) + 1 if mask.any() else 0)
    return out


def _arm_fraction(arm: np.ndarray, box_xyxy_px) -> float:
    h, w = arm.shape
    x0, y0, x1, y1 = (int(round(float(b))) for b in box_xyxy_px)
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w - 1), min(y1, h - 1)
    if x1 < x0 or y1 < y0:
        return 0.0
    return float(arm[y0:y1 + 1, x0:x1 + 1].mean())


TEST_TIME_VIEWS_SUFFIX = "_views8"
"""A planner name ending in this averages the grasp maps over 8 turned and mirrored views
(`perception.test_time_views`): 8 forward passes per look instead of 1."""


def make_network_planner(name: str) -> NetworkPlanner:
    """`cegrnet` or `grconvnet` with the shipped weights; `cegrnet_nofit`: CE-GR-NET's grasps as decoded,
    without the depth fit (an ablation that shows what the fit adds); `..._views8`: the same with 8
    test-time views."""
    base, views = name, 1
    if name.endswith(TEST_TIME_VIEWS_SUFFIX):
        base, views = name[: -len(TEST_TIME_VIEWS_SUFFIX)], 8
    if base == "cegrnet_nofit":
        return NetworkPlanner(name, grasp_weights=GRASP_WEIGHTS["cegrnet"], depth_fit=False, views=views)
    return NetworkPlanner(name, grasp_weights=GRASP_WEIGHTS[base], views=views)
