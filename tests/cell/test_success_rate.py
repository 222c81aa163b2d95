"""Headless success-rate tests: the cell sorts from its own camera images with the shipped weights.

Seeded episodes with the `cegrnet` planner (detector + CE-GR-NET, Algorithm 2, the depth fit), held to the
issue's targets: grasp success at least 90 % and sort accuracy at least 95 %. Each target is checked on
the picks of two seeded episodes together (10 to 20 picks an episode; one pick moves one episode's rate by
5 to 10 points). Run them alone with `pytest -m success_rate`; they are part of the default run too.
"""

import pytest

from cell.api import CellConfig, EpisodeConfig, run_episode
from cell.waste import CATEGORIES

pytestmark = pytest.mark.success_rate

GRASP_SUCCESS_TARGET = 0.90
SORT_ACCURACY_TARGET = 0.95


def _episode(seed: int, *, objects: int = 20, depth_noise_m: float = 0.0, missing_depth: float = 0.0,
             targets: tuple[str, ...] | None = None):
    cfg = CellConfig(seed=seed)
    cfg.conveyor.speed_mps = 0.1
    cfg.camera.depth_noise_std_m = depth_noise_m
    cfg.camera.missing_depth_fraction = missing_depth
    return run_episode(cfg, EpisodeConfig(planner="cegrnet", objects=objects, targets=targets))


def _report(summaries) -> str:
    return "\n".join(s.table() for s in summaries)


@pytest.fixture(scope="module")
def sorting_episodes():
    return [_episode(seed) for seed in (0, 1)]


def test_the_cell_grasps_and_sorts_waste_it_sees_with_its_own_camera(sorting_episodes):
    for s in sorting_episodes:
        assert s.attempts >= 6, f"only {s.attempts} attempts: {dict(s.failures)}"
        assert {"render", "detect", "grasp_net", "decode"} <= set(s.timing_ms_median)
    attempts = sum(s.attempts for s in sorting_episodes)
    assert sum(s.grasp_successes for s in sorting_episodes) / attempts >= GRASP_SUCCESS_TARGET, _report(sorting_episodes)
    placed = sum(s.placed for s in sorting_episodes)
    assert sum(s.sorted_correct for s in sorting_episodes) / placed >= SORT_ACCURACY_TARGET, _report(sorting_episodes)


def test_grasping_survives_depth_noise_missing_depth_and_randomised_lighting():
    # Lighting, belt and object colours and the camera pose are randomised from the seed by default. Every
    # category is a target, so that grasp success is measured on more picks than the recyclables give.
    episodes = [_episode(seed, depth_noise_m=0.002, missing_depth=0.02, targets=CATEGORIES) for seed in (2, 3)]
    for s in episodes:
        assert s.attempts >= 6, f"only {s.attempts} attempts: {dict(s.failures)}"
    rate = sum(s.grasp_successes for s in episodes) / sum(s.attempts for s in episodes)
    assert rate >= GRASP_SUCCESS_TARGET, _report(episodes)
