"""The perception planners: the arm never spoils an observation, grasps found in the camera image land on
the objects the oracle would grasp, and missing weights give a clear error.

The grasp network here is the shipped CE-GR-NET; the detector is replaced by boxes read from the
segmentation (`GroundTruthBoxes`), so that these tests check the grasp path alone.
"""

import numpy as np
import pytest
import mujoco

from cell.arm_view import arm_in_view, arm_mask
from cell.config import CellConfig
from cell.episode import Episode, EpisodeConfig
from cell.exceptions import ConfigError
from cell.planners.network_planner import GRASP_WEIGHTS, NetworkPlanner
from cell.planners.oracle import OraclePlanner
from cell.waste import CATEGORIES
from cell.world import OBSERVE_Q_RAD, build_cell
from perception.algorithm2 import Detection


class GroundTruthBoxes:
    """A stand-in detector: the box and category of every object with at least 50 visible pixels."""

    def __init__(self, cell):
        self.cell = cell

    def detect(self, rgb, **options):
        instance, category = self.cell.camera.render_segmentation(self.cell.data)
        out = []
        for i in np.unique(instance[instance >= 0]):
            vs, us = np.nonzero(instance == i)
            if len(vs) >= 50:
                c = int(np.bincount(category[instance == i]).argmax())
                out.append(Detection((float(us.min()), float(vs.min()), float(us.max()), float(vs.max())), c, 1.0))
        return out


@pytest.fixture(scope="module")
def scene():
    cfg = CellConfig(seed=2)
    cfg.bins.targets = CATEGORIES
    cell = build_cell(cfg)
    planner = NetworkPlanner("cegrnet", grasp_weights=GRASP_WEIGHTS["cegrnet"], detector=GroundTruthBoxes(cell))
    planner.calibrate(cell)  # the belt is still empty
    cell.populate_view(7)
    cell.settle(1.0)
    yield cell, planner
    cell.close()


def test_the_arm_is_out_of_view_at_the_observe_pose_and_the_quick_test_never_misses_it():
    cell = build_cell(CellConfig(seed=0))
    try:
        mujoco.mj_forward(cell.model, cell.data)
        assert not arm_in_view(cell) and not arm_mask(cell).any()
        rng = np.random.default_rng(0)
        seen = 0
        for _ in range(40):
            q = OBSERVE_Q_RAD + rng.uniform(-1.2, 1.2, 6)
            for name, value in zip(cell.robot.arm_joints, q):
                cell.data.joint(name).qpos = value
            mujoco.mj_forward(cell.model, cell.data)
            if arm_mask(cell).any():
                seen += 1
                assert arm_in_view(cell)
        assert seen >= 5  # the check above was exercised
    finally:
        cell.close()


def test_grasps_from_the_camera_land_where_the_oracle_grasps(scene):
    cell, planner = scene
    out = planner.plan(cell, targets=CATEGORIES)
    assert out.observation is not None and out.quality_map is not None and out.detections
    assert set(out.timing_ms) >= {"render", "detect", "grasp_net", "decode"}
    episode = Episode(cell, planner, EpisodeConfig(planner="cegrnet", targets=CATEGORIES))
    grasps = [g for g in episode._identify(out.grasps) if "no_grasp" not in g.info]
    oracle = {g.object_id: g for g in OraclePlanner().plan(cell, targets=CATEGORIES).grasps}
    assert len({g.object_id for g in grasps}) >= 3
    close = 0
    for g in grasps:
        assert g.object_id >= 0, "every grasp is on an object"
        assert g.width_m <= 0.08 and g.position_m[2] >= cell.layout.top_z_m + 0.01
        # What decided the bin travels into the events: the detection's score and the looks' agreement.
        info = g.to_dict()["info"]
        assert 0.0 < info["vote_share"] <= 1.0 and info["detection_score"] == 1.0
        o = oracle.get(g.object_id)
        if o is not None and "no_grasp" not in o.info:
            close += np.linalg.norm(g.position_m[:2] - o.position_m[:2]) < 0.03
    assert close >= 0.7 * len(grasps)


def test_an_unknown_or_missing_weights_file_is_a_clear_error(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        NetworkPlanner("cegrnet", grasp_weights=tmp_path / "missing.pt", detector=object())
    with pytest.raises(ConfigError, match="detector weights"):
        NetworkPlanner("cegrnet", grasp_weights=GRASP_WEIGHTS["cegrnet"], detector_weights=tmp_path / "missing.pt")


def test_planning_before_calibration_is_refused():
    cell = build_cell(CellConfig(seed=0))
    try:
        planner = NetworkPlanner("cegrnet", grasp_weights=GRASP_WEIGHTS["cegrnet"], detector=GroundTruthBoxes(cell))
        cell.populate_view(2)
        cell.settle(0.5)
        with pytest.raises(ConfigError, match="calibrate"):
            planner.plan(cell, targets=CATEGORIES)
    finally:
        cell.close()


def _box_by_a_rail(rail_height_m: float | None):
    """A synthetic top-down view (camera 1 m above the belt at z = 0): a 60 x 150 x 60 mm box and, 12 mm
    beyond its +x side, a rail of `rail_height_m` (part of the background, like the belt's rails)."""
    from cell.camera import Observation
    from perception.camera_geometry import CameraExtrinsics, CameraIntrinsics

    K = CameraIntrinsics(320, 240, 400.0, 400.0, 159.5, 119.5)
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # optical axis down, image u along world +x
    T[2, 3] = 1.0
    v, u = np.mgrid[0:240, 0:320].astype(float)

    def ground_xy(depth):
        return (u - K.cx_px) * depth / K.fx_px, -(v - K.cy_px) * depth / K.fy_px

    def depth_with(parts):
        depth = np.ones((240, 320), np.float32)
        for (x0, x1, y0, y1, h) in sorted(parts, key=lambda p: p[4]):  # higher surfaces hide lower ones
            x, y = ground_xy(1.0 - h)
            depth[(x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)] = 1.0 - h
        return depth

    rail = [(0.042, 0.2, -1.0, 1.0, rail_height_m)] if rail_height_m else []
    background = depth_with(rail)
    depth = depth_with(rail + [(-0.03, 0.03, -0.075, 0.075, 0.06)])
    obs = Observation(0.0, np.zeros((240, 320, 3), np.uint8), depth, np.full(depth.shape, -1, np.int32),
                      np.zeros(depth.shape, np.uint8), K, CameraExtrinsics(T))
    return obs, background


@pytest.mark.parametrize("rail_height_m, tcp_z_m", [(None, 0.030), (0.035, 0.047), (0.040, None), (0.050, None)])
def test_a_grasp_beside_a_rail_is_raised_to_clear_it_or_refused(rail_height_m, tcp_z_m):
    from cell.planners.network_planner import fit_to_depth
    from perception.grasp_rectangle import GraspRectangle
    from perception.world_grasp import grasp_in_world, object_mask

    obs, background = _box_by_a_rail(rail_height_m)
    rect = GraspRectangle(center_uv_px=(159.5, 119.5), theta_rad=0.0, width_px=30.0, jaw_px=8.0, quality=1.0, category=3)
    gw = grasp_in_world(rect, obs.depth_m, obs.intrinsics, obs.extrinsics, max_width_m=0.08)
    fit = fit_to_depth(gw, obs, object_mask(obs.depth_m, background), belt_z_m=0.0, max_width_m=0.08)
    if tcp_z_m is None:  # raised to clear it, the pads would reach too little of the box (its top 60 mm up)
        assert fit == "a finger would land on something"
    else:
        position, width, top_z = fit
        assert position[2] == pytest.approx(tcp_z_m, abs=2e-3)
        assert width == pytest.approx(0.06, abs=4e-3) and top_z == pytest.approx(0.06, abs=1e-3)


def test_the_views8_planners_average_eight_views_and_compare_leaves_them_out_by_default():
    from cell.planners import COMPARED_BY_DEFAULT, PLANNER_NAMES, make_planner

    for name, fit in (("cegrnet_views8", True), ("cegrnet_nofit_views8", False)):
        planner = make_planner(name)
        assert planner.name == name and len(planner.net.views) == 8 and planner.depth_fit is fit
    assert len(make_planner("cegrnet").net.views) == 1
    assert set(COMPARED_BY_DEFAULT) < set(PLANNER_NAMES)
    assert not any(name.endswith("_views8") for name in COMPARED_BY_DEFAULT)
