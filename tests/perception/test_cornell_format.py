"""Cornell layout: export then import gives back the same images and rectangles."""

import math

import numpy as np
import pytest

from perception.camera_geometry import CameraIntrinsics
from perception.exceptions import DatasetError, EmptyDatasetError
from perception.formats import cornell
from perception.formats.image_files import read_depth_tiff, write_depth_tiff
from perception.grasp_rectangle import GraspRectangle

H, W = 48, 64


def scene(seed=0):
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    depth = (0.6 + 0.05 * rng.random((H, W))).astype(np.float32)
    rects = [GraspRectangle(tuple(rng.uniform(10, 40, 2)), rng.uniform(-math.pi / 2, math.pi / 2),
                            rng.uniform(10, 40), rng.uniform(5, 15)) for _ in range(5)]
    return rgb, depth, rects


def assert_same_rectangles(got, expected, atol_px=1.0):
    assert len(got) == len(expected)
    for g, e in zip(got, expected):
        np.testing.assert_allclose(g.corners(), e.corners(), atol=atol_px)


def test_export_then_import_gives_identical_images_and_the_same_rectangles(tmp_path):
    rgb, depth, rects = scene()
    cornell.write_cornell_sample(tmp_path / "01", "pcd0100", rgb=rgb, depth_m=depth, rectangles=rects)
    (sample,) = list(cornell.iter_cornell(tmp_path))
    assert sample.image_id == "pcd0100"
    np.testing.assert_array_equal(sample.rgb, rgb)
    np.testing.assert_array_equal(sample.depth_m, depth)
    assert_same_rectangles(sample.rectangles, rects, atol_px=1e-5)


def test_float32_depth_tiffs_round_trip_bit_for_bit_nan_included(tmp_path):
    depth = np.random.default_rng(3).random((17, 23)).astype(np.float32)
    depth[2, 3] = np.nan
    write_depth_tiff(tmp_path / "d.tiff", depth)
    back = read_depth_tiff(tmp_path / "d.tiff")
    assert back.dtype == np.float32
    np.testing.assert_array_equal(back.view(np.uint32), depth.view(np.uint32))


def test_rectangles_with_nan_corners_are_skipped(tmp_path):
    rgb, depth, rects = scene()
    paths = cornell.write_cornell_sample(tmp_path, "pcd0101", rgb=rgb, depth_m=depth, rectangles=rects[:2])
    with open(paths["rectangles"], "a") as f:
        f.write("NaN NaN\n1 2\n3 4\n5 6\n")
    assert_same_rectangles(cornell.read_cornell_sample(tmp_path, "pcd0101").rectangles, rects[:2], 1e-5)


def test_the_point_cloud_gives_range_in_metres_with_holes_inpainted(tmp_path):
    rgb, depth, rects = scene()
    depth[10:13, 20:25] = 0.0  # no points there
    K = CameraIntrinsics.from_fovy(fovy_deg=45, width_px=W, height_px=H)
    paths = cornell.write_cornell_sample(tmp_path, "pcd0102", rgb=rgb, depth_m=depth, rectangles=rects, intrinsics=K)
    header = paths["pointcloud"].read_text().splitlines()[:9]
    assert header[1] == "FIELDS x y z rgb index" and header[-1] == "DATA ascii"
    raw = cornell.pointcloud_to_depth(paths["pointcloud"], (H, W), inpaint=False)
    valid = depth > 0
    assert np.all(raw[~valid] == 0)
    v, u = np.mgrid[0:H, 0:W]
    ray = np.sqrt(1 + ((u - K.cx_px) / K.fx_px) ** 2 + ((v - K.cy_px) / K.fy_px) ** 2)
    np.testing.assert_allclose(raw[valid], (depth * ray)[valid], atol=1e-6)  # Euclidean range, not z
    np.testing.assert_allclose(cornell.range_to_z_depth(raw, K)[valid], depth[valid], atol=1e-6)
    # Without the TIFF the reader falls back to the cloud, inpainted.
    paths["depth"].unlink()
    sample = cornell.read_cornell_sample(tmp_path, "pcd0102")
    assert np.all(sample.depth_m > 0)
    np.testing.assert_allclose(sample.depth_m[valid], raw[valid])


@pytest.mark.parametrize("key", ["rgb", "depth", "rectangles"])
def test_a_missing_file_is_an_error_naming_it(tmp_path, key):
    rgb, depth, rects = scene()
    paths = cornell.write_cornell_sample(tmp_path, "pcd0103", rgb=rgb, depth_m=depth, rectangles=rects)
    paths[key].unlink()
    with pytest.raises(DatasetError, match=paths[key].name) as info:
        cornell.read_cornell_sample(tmp_path, "pcd0103")
    assert info.value.path == paths[key]


@pytest.mark.parametrize("key", ["rgb", "depth"])
def test_a_corrupt_image_is_an_error_naming_it(tmp_path, key):
    rgb, depth, rects = scene()
    paths = cornell.write_cornell_sample(tmp_path, "pcd0104", rgb=rgb, depth_m=depth, rectangles=rects)
    paths[key].write_bytes(b"not an image at all")
    with pytest.raises(DatasetError, match="corrupt") as info:
        cornell.read_cornell_sample(tmp_path, "pcd0104")
    assert info.value.path == paths[key]


def test_a_malformed_rectangle_line_is_an_error_naming_file_and_line(tmp_path):
    path = tmp_path / "pcd0105cpos.txt"
    path.write_text("1 2\n3 4\n5 six\n7 8\n")
    with pytest.raises(DatasetError, match=r"pcd0105cpos.txt, line 3"):
        cornell.read_cornell_rectangles(path)
    path.write_text("1 2\n3 4\n5 6\n")
    with pytest.raises(DatasetError, match="multiple of 4"):
        cornell.read_cornell_rectangles(path)


def test_a_corrupt_point_cloud_line_is_an_error_naming_file_and_line(tmp_path):
    path = tmp_path / "pcd0106.txt"
    path.write_text("# .PCD v.7\nFIELDS x y z rgb index\nDATA ascii\n1 2 3 0 0\n1 2 3 0\n")
    with pytest.raises(DatasetError, match=r"pcd0106.txt, line 5"):
        cornell.pointcloud_to_depth(path, (4, 4))
    path.write_text("DATA ascii\n1 2 3 0 99\n")
    with pytest.raises(DatasetError, match="pixel index"):
        cornell.pointcloud_to_depth(path, (4, 4))


def test_an_empty_dataset_directory_is_a_clear_error(tmp_path):
    with pytest.raises(EmptyDatasetError, match="no Cornell sample"):
        list(cornell.iter_cornell(tmp_path))
    with pytest.raises(DatasetError, match="not a directory"):
        list(cornell.iter_cornell(tmp_path / "nowhere"))
