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
