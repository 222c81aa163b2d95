"""Jacquard layout: 1024 px images, 'x;y;theta_deg;opening;jaw' grasps with a clockwise angle."""

import math

import numpy as np
import pytest

from perception.exceptions import DatasetError, EmptyDatasetError
from perception.formats import jacquard
from perception.grasp_rectangle import GraspRectangle


def smooth_scene(h, w, seed=0):
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:h, 0:w]
    rgb = np.stack([(127 + 100 * np.sin(u / 40.0 + k) * np.cos(v / 50.0)) for k in range(3)], -1).astype(np.uint8)
    depth = (0.7 + 0.05 * np.sin(u / 60.0) * np.cos(v / 45.0)).astype(np.float32)
    rects = [GraspRectangle((rng.uniform(50, w - 50), rng.uniform(50, h - 50)),
                            rng.uniform(-math.pi / 2, math.pi / 2), rng.uniform(20, 80), rng.uniform(8, 30))
             for _ in range(6)]
    return rgb, depth, rects


def assert_same_rectangles(got, expected, atol_px):
    assert len(got) == len(expected)
    for g, e in zip(got, expected):
        np.testing.assert_allclose(g.corners(), e.corners(), atol=atol_px)


def test_a_1024_px_sample_round_trips_with_identical_images(tmp_path):
    rgb, depth, rects = smooth_scene(1024, 1024)
    jacquard.write_jacquard_sample(tmp_path / "obj_a", "0_obj_a", rgb=rgb, depth_m=depth, rectangles=rects)
    (sample,) = list(jacquard.iter_jacquard(tmp_path))
    assert sample.image_id == "0_obj_a" and sample.object_key == "obj_a"
    np.testing.assert_array_equal(sample.rgb, rgb)
    np.testing.assert_array_equal(sample.depth_m, depth)
    assert_same_rectangles(sample.rectangles, rects, atol_px=1e-3)


def test_a_640x480_sample_is_exported_at_1024_and_imported_back_at_640x480(tmp_path):
    rgb, depth, rects = smooth_scene(480, 640)
    jacquard.write_jacquard_sample(tmp_path, "1_obj", rgb=rgb, depth_m=depth, rectangles=rects)
    raw = jacquard.read_jacquard_sample(tmp_path, "1_obj", restore_original_size=False)
    assert raw.rgb.shape == (1024, 1024, 3) and raw.depth_m.shape == (1024, 1024)
    scale = 1024 / 640
    assert_same_rectangles(raw.rectangles, [r.scaled(scale, offset_uv_px=(0.5 * scale - 0.5,) * 2) for r in rects], 1e-3)
    back = jacquard.read_jacquard_sample(tmp_path, "1_obj")
    assert back.rgb.shape == (480, 640, 3) and back.depth_m.shape == (480, 640)
    assert_same_rectangles(back.rectangles, rects, atol_px=1.0)
    assert np.abs(back.rgb.astype(int) - rgb).max() <= 3
    np.testing.assert_allclose(back.depth_m, depth, atol=1e-3)


def test_a_positive_jacquard_angle_turns_the_opening_clockwise_on_screen(tmp_path):
    path = tmp_path / "0_x_grasps.txt"
    path.write_text("512;400;30;100;20\n")
    (rect,) = jacquard.read_jacquard_grasps(path)
    assert rect.theta_rad == pytest.approx(-math.radians(30))
    edge = rect.corners()[1] - rect.corners()[0]  # along the opening
    np.testing.assert_allclose(edge / np.linalg.norm(edge), [math.cos(math.radians(30)), 0.5], atol=1e-9)
    assert (rect.width_px, rect.jaw_px) == (100.0, 20.0)
    jacquard.write_jacquard_grasps(path, [rect])
    assert path.read_text().split(";")[2].startswith("30.0")


def test_a_malformed_grasp_line_is_an_error_naming_file_and_line(tmp_path):
    path = tmp_path / "0_x_grasps.txt"
    path.write_text("1;2;3;4;5\n1;2;3;4\n")
    with pytest.raises(DatasetError, match=r"0_x_grasps.txt, line 2"):
        jacquard.read_jacquard_grasps(path)


@pytest.mark.parametrize("key", ["rgb", "depth", "grasps"])
def test_a_missing_or_corrupt_file_is_an_error_naming_it(tmp_path, key):
    rgb, depth, rects = smooth_scene(1024, 1024)
    paths = jacquard.write_jacquard_sample(tmp_path, "2_obj", rgb=rgb, depth_m=depth, rectangles=rects)
    paths[key].unlink()
    with pytest.raises(DatasetError, match=paths[key].name):
        jacquard.read_jacquard_sample(tmp_path, "2_obj")
    if key != "grasps":
        paths[key].write_bytes(b"\x00garbage")
        with pytest.raises(DatasetError, match="corrupt") as info:
            jacquard.read_jacquard_sample(tmp_path, "2_obj")
        assert info.value.path == paths[key]


def test_an_empty_dataset_directory_is_a_clear_error(tmp_path):
    with pytest.raises(EmptyDatasetError, match="no Jacquard sample"):
        list(jacquard.iter_jacquard(tmp_path))
