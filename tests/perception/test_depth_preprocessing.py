"""Depth and RGB preprocessing: holes filled, one normalisation for training and inference."""


import numpy as np
import pytest

from perception import depth_preprocessing, network_input
from perception.depth_preprocessing import (DEPTH_CLIP_M, fill_missing_depth, preprocess_depth,
                                            preprocess_rgb)
from perception.exceptions import DepthPreprocessingError
from perception.image_crop import crop_and_resize, crop_and_resize_depth


def tilted_plane(h=224, w=224):
    v, u = np.mgrid[0:h, 0:w]
    return (0.8 + 0.0005 * u + 0.0002 * v).astype(np.float32)


def test_holes_of_zeros_and_nans_are_filled_close_to_the_surrounding_surface():
    truth = tilted_plane()
    depth = truth.copy()
    depth[50:60, 70:90] = 0.0
    depth[100:103, :] = np.nan
    filled = fill_missing_depth(depth)
    assert np.all(np.isfinite(filled)) and np.all(filled > 0)
    assert np.abs(filled - truth).max() < 0.01  # within 1 cm on a 0.8 m plane
    valid = np.isfinite(depth) & (depth > 0)
    np.testing.assert_array_equal(filled[valid], depth[valid])  # measured pixels are kept


def test_preprocessed_depth_is_centred_on_the_median_and_scaled_by_the_clip():
    depth = np.full((64, 64), 1.0, np.float32)
    depth[20:30, 20:30] = 1.0 - 0.1  # a 10 cm tall object
    depth[0, 0] = 0.0
    out = preprocess_depth(depth)
    assert out.dtype == np.float32 and np.all(np.isfinite(out))
    assert out[40, 40] == pytest.approx(0.0)
    assert out[25, 25] == pytest.approx(-0.1 / DEPTH_CLIP_M, abs=1e-6)
    far = depth.copy()
    far[5, 5] = 3.0
    assert preprocess_depth(far)[5, 5] == 1.0  # clipped


def test_a_depth_image_without_any_valid_pixel_is_an_error():
    with pytest.raises(DepthPreprocessingError, match="no valid pixel"):
        preprocess_depth(np.zeros((8, 8), np.float32))


def test_depth_in_millimetres_is_an_error_naming_the_unit():
    with pytest.raises(DepthPreprocessingError, match="must be in metres"):
        preprocess_depth(np.full((8, 8), 800, np.uint16))
    assert preprocess_depth(np.full((8, 8), 19.0, np.float32)).max() == 0.0  # far, but metres


def test_rgb_is_scaled_to_minus_one_one_channels_first():
    rgb = np.zeros((4, 5, 3), np.uint8)
    rgb[..., 0] = 255
    out = preprocess_rgb(rgb)
    assert out.shape == (3, 4, 5) and out.dtype == np.float32
    assert out[0].min() == 1.0 and out[1].max() == -1.0


def test_training_and_inference_inputs_go_through_the_one_depth_function(monkeypatch):
    calls = []
    original = depth_preprocessing.preprocess_depth
    monkeypatch.setattr(depth_preprocessing, "preprocess_depth", lambda d: calls.append(d.shape) or original(d))
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (240, 320, 3), dtype=np.uint8)
    depth = tilted_plane(240, 320)
    depth[rng.random(depth.shape) < 0.05] = 0.0
    net = network_input.prepare_network_input(rgb, depth, center_uv=(160, 120), crop_px=200, out_px=224)
    assert calls == [(224, 224)]
    crop, _ = crop_and_resize_depth(depth, center_uv=(160, 120), crop_px=200, out_px=224)
    np.testing.assert_array_equal(net.depth[0], original(crop))
    rgb_crop, _ = crop_and_resize(rgb, center_uv=(160, 120), crop_px=200, out_px=224)
    np.testing.assert_array_equal(net.rgb, preprocess_rgb(rgb_crop))
    assert net.depth.shape == (1, 224, 224) and net.rgb.shape == (3, 224, 224)


