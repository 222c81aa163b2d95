"""The overhead camera's images and geometry are exact enough to grasp from."""

import json

import mujoco
import numpy as np
import pytest

from cell.config import CellConfig
from cell.inspect import main as inspect_main
from cell.world import build_cell
from perception.camera_geometry import deproject_pixels, project_points


@pytest.fixture(scope="module")
def scene():
    cfg = CellConfig(seed=11)
    cfg.randomization.camera_jitter_m = 0.002
    cell = build_cell(cfg)
    cell.populate_view(8)
    cell.settle(0.8)
    cell.appearance.apply(np.random.default_rng(0))
    obs = cell.observe()
    yield cell, obs
    cell.close()


def test_images_have_the_configured_size_and_types(scene):
    _, obs = scene
    assert obs.rgb.shape == (480, 640, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth_m.shape == (480, 640) and obs.depth_m.dtype == np.float32
    assert obs.instance_id.shape == (480, 640) and obs.category_id.dtype == np.uint8
    assert obs.rgb.std() > 5  # not blank


def test_a_world_point_projected_and_deprojected_with_rendered_depth_comes_back_within_2mm(scene):
    cell, obs = scene
    m, d = cell.model, cell.data
    K, ext = obs.intrinsics, obs.extrinsics
    rng = np.random.default_rng(1)
    geomgroup = np.array([1, 1, 1, 0, 0, 0], dtype=np.uint8)
    cam_pos = ext.position_m
    errors, on_objects = [], 0
    vs, us = np.nonzero(obs.instance_id[5:-6, 5:-6] >= 0)
    picks = rng.integers(len(us), size=200)
    pixels = [(int(us[i]) + 5, int(vs[i]) + 5) for i in picks]  # on objects
    pixels += [(int(rng.integers(5, K.width_px - 6)), int(rng.integers(5, K.height_px - 6))) for _ in range(100)]
    for u, v in pixels:
        ray_world = ext.T_world_cam[:3, :3] @ np.array([(u - K.cx_px) / K.fx_px, (v - K.cy_px) / K.fy_px, 1.0])
        ray_world /= np.linalg.norm(ray_world)
        geomid = np.zeros(1, np.int32)
        dist = mujoco.mj_ray(m, d, cam_pos, ray_world, geomgroup, 1, -1, geomid)
        if dist < 0:
            continue
        p_world = cam_pos + dist * ray_world  # the true surface point seen at pixel (u, v)
        uv, _ = project_points(p_world[None], K, ext)
        assert np.allclose(uv[0], [u, v], atol=1e-6)
        patch = obs.depth_m[v - 1:v + 2, u - 1:u + 2]
        if patch.max() - patch.min() > 0.003:
            continue  # a depth edge: one pixel further is another surface
        on_objects += obs.instance_id[v, u] >= 0
        back = deproject_pixels(uv, [obs.depth_m[v, u]], K, ext)[0]
        errors.append(np.linalg.norm(back - p_world))
    errors = np.array(errors)
    assert len(errors) > 150 and on_objects > 50
    assert np.max(errors) < 0.002, f"max error {np.max(errors) * 1e3:.2f} mm"


def test_the_belt_depth_equals_the_camera_height_above_the_belt_within_1mm():
    cfg = CellConfig(seed=0)
    cfg.randomization.camera_jitter_m = 0.0
    cell = build_cell(cfg)
    obs = cell.observe()
    h, w = obs.depth_m.shape
    centre = obs.depth_m[h // 2 - 20:h // 2 + 20, w // 2 - 20:w // 2 + 20]
    assert np.all(np.abs(centre - cfg.camera.height_above_belt_m) < 0.001)
    assert np.all(obs.instance_id == -1)
    cell.close()


def test_segmentation_labels_each_visible_object_with_its_instance_and_category(scene):
    cell, obs = scene
    from cell.camera import category_class_id

    for o in cell.objects():
        mask = obs.instance_id == o["id"]
        if mask.sum() == 0:
            continue
        assert np.all(obs.category_id[mask] == category_class_id(o["category"]))
    assert np.all(obs.category_id[obs.instance_id == -1] == 0)
    assert len(np.unique(obs.instance_id[obs.instance_id >= 0])) >= 5


def test_depth_noise_and_missing_pixels_are_applied_when_asked():
    cfg = CellConfig(seed=0)
    cfg.camera.width_px, cfg.camera.height_px = 224, 224
    cfg.camera.depth_noise_std_m = 0.002
    cfg.camera.missing_depth_fraction = 0.05
    cell = build_cell(cfg)
    obs = cell.observe()
    missing = (obs.depth_m == 0).mean()
    assert 0.03 < missing < 0.07
    perfect = cell.camera.render_depth(cell.data)
    valid = obs.depth_m > 0
    assert np.all(perfect > 0)
    assert 0.0018 < np.std(obs.depth_m[valid] - perfect[valid]) < 0.0022
    cell.close()


def test_the_same_seed_gives_identical_scene_json_and_images(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for out, seed in ((a, 7), (b, 7), (c, 8)):
        assert inspect_main(["--seed", str(seed), "--out", str(out), "--width", "320", "--height", "240"]) == 0
    assert (a / "scene.json").read_text() == (b / "scene.json").read_text()
    assert (a / "scene.json").read_text() != (c / "scene.json").read_text()
    for name in ("rgb.png", "depth.png", "segmentation.png", "depth.npy"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    scene = json.loads((a / "scene.json").read_text())
    assert len(scene["objects"]) >= 5 and np.array(scene["K"]).shape == (3, 3)
    assert all(o["bbox_xyxy_px"] is not None for o in scene["objects"] if o["visible_px"] > 0)
