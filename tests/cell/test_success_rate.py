"""Headless success-rate tests: the cell sorts from its own camera images with the shipped weights.

Seeded episodes with the `cegrnet` planner (detector + CE-GR-NET, Algorithm 2). Run them alone with
`pytest -m success_rate`; they are part of the default run too.
"""

import pytest

from cell.api import CellConfig, EpisodeConfig, run_episode

pytestmark = pytest.mark.success_rate


def _episode(seed: int, *, objects: int = 20, depth_noise_m: float = 0.0, missing_depth: float = 0.0):
    cfg = CellConfig(seed=seed)
    cfg.conveyor.speed_mps = 0.1
    cfg.camera.depth_noise_std_m = depth_noise_m
    cfg.camera.missing_depth_fraction = missing_depth
    return run_episode(cfg, EpisodeConfig(planner="cegrnet", objects=objects))


@pytest.mark.parametrize("seed", [0, 1])
def test_the_cell_grasps_and_sorts_waste_it_sees_with_its_own_camera(seed):
    s = _episode(seed)
    assert s.attempts >= 8, f"only {s.attempts} attempts: {dict(s.failures)}"
    assert s.grasp_success_rate >= 0.90, s.table()
    assert s.sort_accuracy >= 0.95, s.table()
    assert {"render", "detect", "grasp_net", "decode"} <= set(s.timing_ms_median)


def test_grasping_survives_depth_noise_missing_depth_and_randomised_lighting():
    # Lighting, belt and object colours and the camera pose are randomised from the seed by default.
    s = _episode(2, depth_noise_m=0.002, missing_depth=0.02)
    assert s.attempts >= 8, f"only {s.attempts} attempts: {dict(s.failures)}"
    assert s.grasp_success_rate >= 0.90, s.table()
