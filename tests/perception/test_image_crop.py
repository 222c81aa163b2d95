"""Crop and resize: the returned transform maps network pixels back to the camera image."""

import math

import numpy as np
import pytest

from perception.grasp_rectangle import GraspRectangle
from perception.image_crop import crop_and_resize, crop_and_resize_depth


def blob(shape_hw, center_uv, sigma_px=3.0):
    v, u = np.mgrid[0:shape_hw[0], 0:shape_hw[1]]
    return np.exp(-((u - center_uv[0]) ** 2 + (v - center_uv[1]) ** 2) / (2 * sigma_px ** 2)).astype(np.float32)


def centroid_uv(image):
    v, u = np.mgrid[0:image.shape[0], 0:image.shape[1]]
    return np.array([(u * image).sum(), (v * image).sum()]) / image.sum()


@pytest.mark.parametrize("crop_px", [150, 224, 300, 333])
def test_a_feature_found_in_the_resized_crop_maps_back_within_half_a_pixel(crop_px):
    true_uv = np.array([287.3, 201.6])
    image = blob((480, 640), true_uv)
    out, tf = crop_and_resize(image, center_uv=(300.2, 210.9), crop_px=crop_px, out_px=224)
    assert out.shape == (224, 224)
    np.testing.assert_allclose(tf.to_original(centroid_uv(out)), true_uv, atol=0.5)
    np.testing.assert_allclose(tf.to_original(tf.to_crop(true_uv)), true_uv, atol=1e-9)


def test_a_rectangle_maps_into_the_crop_and_back_with_its_angle_unchanged():
    _, tf = crop_and_resize(np.zeros((480, 640, 3), np.uint8), center_uv=(320, 240), crop_px=300)
    rect = GraspRectangle((330.0, 250.0), 0.6, 60.0, 20.0)
    inside = tf.rectangle_to_crop(rect)
    assert inside.theta_rad == rect.theta_rad
    assert inside.width_px == pytest.approx(60.0 * 224 / 300)
    np.testing.assert_allclose(tf.rectangle_to_original(inside).corners(), rect.corners(), atol=1e-9)
    assert tf.width_to_original(tf.width_to_crop(37.0)) == pytest.approx(37.0)


def test_a_crop_of_the_output_size_is_an_exact_slice():
    rgb = np.random.default_rng(0).integers(0, 256, (100, 120, 3), dtype=np.uint8)
    out, tf = crop_and_resize(rgb, center_uv=(60, 50), crop_px=40, out_px=40)
    u0, v0 = tf.origin_uv_px
    np.testing.assert_array_equal(out, rgb[v0:v0 + 40, u0:u0 + 40])
    np.testing.assert_allclose(tf.to_original([0, 0]), [u0, v0])


def test_depth_outside_the_image_and_missing_depth_come_back_as_nan_without_bleeding_zeros():
    depth = np.full((50, 50), 1.0, np.float32)
    depth[20:30, 20:30] = 0.0
    out, _ = crop_and_resize_depth(depth, center_uv=(0, 0), crop_px=80, out_px=160)
    valid = np.isfinite(out)
    assert not valid[:40, :40].any()  # above/left of the image
    np.testing.assert_allclose(out[valid], 1.0, atol=1e-6)  # no value blended with the 0 holes
    assert math.isnan(out[(25 + 40) * 2, (25 + 40) * 2])  # a hole pixel stays missing
