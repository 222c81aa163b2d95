"""Ground-truth maps: the centre third of a rectangle carries quality, angle, width and class."""

import math

import numpy as np
import pytest

from perception.grasp_maps import (IGNORE_CLASS, WIDTH_NORMALISER_PX, covering_label_maps, map_to_width,
                                   rectangles_to_maps, width_to_map)
from perception.grasp_rectangle import GraspRectangle


def pixel_coordinates_in_rectangle_frame(rect: GraspRectangle, shape_hw):
    """Per pixel centre: offset along the opening axis (s) and along the jaw (t), px."""
    v, u = np.mgrid[0:shape_hw[0], 0:shape_hw[1]]
    d = np.stack([u - rect.u_px, v - rect.v_px], axis=-1)
    return d @ rect.opening_axis_uv, d @ rect.jaw_axis_uv


def test_an_axis_aligned_rectangle_fills_exactly_its_centre_third():
    rect = GraspRectangle((50.0, 40.0), 0.0, 60.0, 20.0, category=7)
    maps = rectangles_to_maps([rect], (100, 120))
    expected = np.zeros((100, 120), bool)
    expected[30:51, 40:61] = True  # u in [40, 60] (third of 60 px), v in [30, 50] (full 20 px jaw)
    np.testing.assert_array_equal(maps.quality == 1.0, expected)
    assert maps.quality[~expected].max() == 0.0


@pytest.mark.parametrize("theta_deg", [-80.0, -30.0, 17.0, 45.0, 89.0])
def test_a_rotated_rectangle_carries_quality_angle_width_and_class_only_on_its_centre_third(theta_deg):
    rect = GraspRectangle((64.3, 60.7), math.radians(theta_deg), 90.0, 24.0, category=5)
    shape = (128, 140)
    maps = rectangles_to_maps([rect], shape)
    s, t = pixel_coordinates_in_rectangle_frame(rect, shape)
    inside = (np.abs(s) < 15.0 - 0.5) & (np.abs(t) < 12.0 - 0.5)
    outside = (np.abs(s) > 15.0 + 0.5) | (np.abs(t) > 12.0 + 0.5)
    filled = maps.quality > 0
    assert np.all(filled[inside]) and not np.any(filled[outside])
    np.testing.assert_allclose(maps.cos2[filled], math.cos(2 * rect.theta_rad), atol=1e-6)
    np.testing.assert_allclose(maps.sin2[filled], math.sin(2 * rect.theta_rad), atol=1e-6)
    np.testing.assert_allclose(maps.width[filled], 90.0 / WIDTH_NORMALISER_PX, atol=1e-6)
    assert np.all(maps.class_id[filled] == 5) and np.all(maps.class_id[~filled] == 0)
    assert np.all(maps.cos2[~filled] == 0) and np.all(maps.width[~filled] == 0)
    np.testing.assert_allclose(maps.angle_rad()[filled], rect.theta_rad, atol=1e-5)
    assert maps.quality.dtype == np.float32 and maps.class_id.dtype == np.uint8


def test_width_is_normalised_and_recovered_with_the_same_constant():
    widths = np.array([0.0, 10.0, 75.0, 150.0])
    np.testing.assert_allclose(map_to_width(width_to_map(widths)), widths, rtol=1e-6)
    assert width_to_map(300.0) == pytest.approx(1.0)  # beyond W_max is clipped


def test_a_rectangle_of_unknown_category_is_marked_ignore_in_the_class_map():
    maps = rectangles_to_maps([GraspRectangle((20.0, 20.0), 0.3, 30.0, 10.0)], (40, 40))
    assert set(np.unique(maps.class_id)) == {0, IGNORE_CLASS}


def test_the_higher_quality_rectangle_wins_where_rectangles_overlap():
    good = GraspRectangle((30.0, 30.0), 0.0, 30.0, 10.0, quality=1.0, category=2)
    weak = GraspRectangle((30.0, 30.0), 1.0, 30.0, 10.0, quality=0.4, category=3)
    maps = rectangles_to_maps([good, weak], (60, 60))
    assert maps.quality[30, 30] == 1.0 and maps.class_id[30, 30] == 2
    assert maps.cos2[30, 30] == pytest.approx(1.0)


def test_rectangles_partly_outside_the_image_are_clipped():
    maps = rectangles_to_maps([GraspRectangle((0.0, 0.0), 0.0, 30.0, 10.0)], (20, 20))
    assert maps.quality[:6, :6].all() and maps.quality.sum() == 36


def test_the_overlap_rule_gives_shared_pixels_to_the_later_or_the_narrower_label():
    narrow = GraspRectangle((30.0, 30.0), 0.0, 24.0, 12.0, category=2)  # cos2 = +1
    wide = GraspRectangle((30.0, 30.0), np.pi / 2, 45.0, 12.0, category=2)  # perpendicular: cos2 = -1
    for order in ([narrow, wide], [wide, narrow]):
        later = rectangles_to_maps(order, (60, 60))
        assert later.cos2[30, 30] == pytest.approx(np.cos(2 * order[-1].theta_rad), abs=1e-6)
        narrowest = rectangles_to_maps(order, (60, 60), overlap="narrowest")
        assert narrowest.cos2[30, 30] == pytest.approx(1.0)
        assert narrowest.width[30, 30] == pytest.approx(width_to_map(24.0))
    # Pixels that only the wide label covers keep its angle.
    assert rectangles_to_maps([wide, narrow], (60, 60), overlap="narrowest").cos2[30, 30 - 6] == pytest.approx(-1.0)
    with pytest.raises(ValueError, match="overlap"):
        rectangles_to_maps([narrow], (60, 60), overlap="first")


def test_covering_maps_hold_every_label_that_covers_a_pixel_up_to_the_cap():
    along = GraspRectangle((30.0, 30.0), 0.0, 30.0, 12.0, category=2)
    across = GraspRectangle((30.0, 30.0), np.pi / 2, 24.0, 12.0, category=2)
    apart = GraspRectangle((50.0, 50.0), 0.5, 12.0, 6.0, category=2)
    unlabelled = GraspRectangle((10.0, 10.0), 0.0, 12.0, 6.0, quality=0.0)
    rects = [along, across, apart, unlabelled]
    covering = covering_label_maps(rects, (60, 60))
    assert covering.valid.shape == (8, 60, 60)
    # The same pixels as the maps' labelled ones (quality > 0), each label in its own slot, in list order.
    np.testing.assert_array_equal(covering.valid.any(axis=0), rectangles_to_maps(rects, (60, 60)).quality > 0)
    assert covering.valid[:, 30, 30].tolist() == [True, True] + [False] * 6
    assert covering.cos2[:2, 30, 30] == pytest.approx([1.0, -1.0], abs=1e-6)
    assert covering.width[:2, 30, 30] == pytest.approx([width_to_map(30.0), width_to_map(24.0)])
    assert covering.cos2[0, 50, 50] == pytest.approx(np.cos(1.0)) and covering.valid[:, 50, 50].sum() == 1
    assert not covering.valid[:, 10, 10].any()
    # More labels than slots: the first ones are kept.
    capped = covering_label_maps([along, across, along.with_(theta_rad=0.3)], (60, 60), max_labels=2)
    assert capped.valid[:, 30, 30].all() and capped.cos2[:, 30, 30] == pytest.approx([1.0, -1.0], abs=1e-6)
    with pytest.raises(ValueError, match="max_labels"):
        covering_label_maps(rects, (60, 60), max_labels=0)
