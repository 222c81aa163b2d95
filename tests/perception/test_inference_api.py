"""The inference API: one call from an RGB-D image of any size to maps and to grasps in camera pixels and metres."""

import json

import numpy as np
import pytest

from perception.camera_geometry import CameraIntrinsics
from perception.exceptions import DepthPreprocessingError
from perception.formats.autodetect import LazySamples
from perception.grasp_network import GraspNetwork, median_depth_m
from perception.rectangle_metric import is_correct

SHIPPED = "perception/weights/cegrnet.pt"


@pytest.fixture(scope="module")
def scene(tiny_dataset):
    sample = LazySamples(tiny_dataset)[0]
    scene_json = json.loads((sample.directory / "scene.json").read_text())
    K = np.asarray(scene_json["K"])
    h, w = sample.depth_m.shape
    return sample, CameraIntrinsics(w, h, K[0, 0], K[1, 1], K[0, 2], K[1, 2])


@pytest.fixture(scope="module")
def net():
    return GraspNetwork.load(SHIPPED, precision="fp32")


def test_one_call_gives_maps_and_grasps_in_camera_pixels_and_metres(scene, net):
    sample, K = scene
    prediction = net.predict(sample.rgb, sample.depth_m)
    assert prediction.maps.quality.shape == (224, 224)
    grasps = prediction.grasps(intrinsics=K, max_grasps=5)
    assert 1 <= len(grasps) <= 5
    qualities = [g.rectangle.quality for g in grasps]
    for g in grasps:
        u, v = g.rectangle.center_uv_px
        assert 0 <= u < K.width_px and 0 <= v < K.height_px
        assert g.depth_m == median_depth_m(sample.depth_m, u, v)
        assert g.width_m == pytest.approx(g.rectangle.width_px * g.depth_m / K.fx_px)
        assert 0.005 < g.width_m < 0.15  # an opening of the cell's 85 mm gripper, give or take the network's error
    assert max(qualities) > 0.5
    # The shipped network finds a labelled grasp among its five best on a cell scene.
    assert any(is_correct(g.rectangle, sample.rectangles) for g in grasps)


def test_a_crop_about_a_given_centre_keeps_the_grasps_inside_it(scene, net):
    sample, K = scene
    centre, side = (200.0, 130.0), 160
    for g in net.predict(sample.rgb, sample.depth_m, center_uv=centre, crop_px=side).grasps():
        u, v = g.rectangle.center_uv_px
        assert abs(u - centre[0]) <= side / 2 + 1 and abs(v - centre[1]) <= side / 2 + 1


def test_bad_images_are_refused_with_errors_that_name_the_problem(scene, net):
    sample, _ = scene
    with pytest.raises(ValueError, match="uint8"):
        net.predict(sample.rgb.astype(np.float32) / 255, sample.depth_m)
    with pytest.raises(ValueError, match="not aligned"):
        net.predict(sample.rgb, sample.depth_m[:100])
    with pytest.raises(ValueError, match="finite"):
        net.predict(sample.rgb, sample.depth_m, center_uv=(float("nan"), 10.0))
    with pytest.raises(DepthPreprocessingError, match="millimetres"):
        net.predict(sample.rgb, (sample.depth_m * 1000).astype(np.uint16))
