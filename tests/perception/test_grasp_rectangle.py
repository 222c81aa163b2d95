"""Grasp rectangle conventions: corners, angle direction, wrapping."""

import math

import numpy as np
import pytest

from perception.exceptions import InvalidGraspError
from perception.grasp_rectangle import GraspRectangle, wrap_angle_rad


def test_corners_then_from_corners_return_the_same_rectangle():
    rng = np.random.default_rng(1)
    for _ in range(200):
        rect = GraspRectangle(tuple(rng.uniform(0, 640, 2)), rng.uniform(-math.pi / 2, math.pi / 2),
                              rng.uniform(5, 150), rng.uniform(5, 60), quality=rng.uniform(), category=3)
        back = GraspRectangle.from_corners(rect.corners(), quality=rect.quality, category=3)
        np.testing.assert_allclose(back.center_uv_px, rect.center_uv_px, atol=1e-9)
        assert abs(wrap_angle_rad(back.theta_rad - rect.theta_rad)) < 1e-9
        assert back.width_px == pytest.approx(rect.width_px, abs=1e-9)
        assert back.jaw_px == pytest.approx(rect.jaw_px, abs=1e-9)


def test_first_corner_edge_runs_along_the_opening_and_second_along_the_jaw():
    rect = GraspRectangle((100.0, 50.0), math.radians(30), 60.0, 20.0)
    c = rect.corners()
    assert np.linalg.norm(c[1] - c[0]) == pytest.approx(60.0)
    assert np.linalg.norm(c[2] - c[1]) == pytest.approx(20.0)


def test_positive_theta_turns_the_opening_axis_counter_clockwise_on_screen_toward_minus_v():
    rect = GraspRectangle((0.0, 0.0), math.radians(30), 10.0, 4.0)
    edge = rect.corners()[1] - rect.corners()[0]
    assert edge[0] > 0 and edge[1] < 0  # right and up on screen (v points down)
    np.testing.assert_allclose(edge / np.linalg.norm(edge), [math.cos(math.radians(30)), -0.5], atol=1e-12)


def test_zero_theta_corners_go_clockwise_from_top_left():
    c = GraspRectangle((10.0, 20.0), 0.0, 6.0, 2.0).corners()
    np.testing.assert_allclose(c, [[7, 19], [13, 19], [13, 21], [7, 21]])


def test_theta_and_theta_plus_pi_give_the_same_rectangle_with_theta_in_minus_half_pi_to_half_pi():
    a = GraspRectangle((5.0, 5.0), 0.3, 10.0, 4.0)
    b = GraspRectangle((5.0, 5.0), 0.3 + math.pi, 10.0, 4.0)
    assert b.theta_rad == pytest.approx(a.theta_rad)
    assert GraspRectangle((0, 0), math.pi / 2, 1, 1).theta_rad == pytest.approx(-math.pi / 2)
    for t in np.linspace(-10, 10, 1001):
        assert -math.pi / 2 <= wrap_angle_rad(t) < math.pi / 2


def test_polygon_area_is_width_times_jaw():
    assert GraspRectangle((50, 50), 0.7, 30.0, 12.0).to_polygon().area == pytest.approx(360.0)


@pytest.mark.parametrize("kwargs", [dict(width_px=0.0), dict(jaw_px=-1.0), dict(category=14),
                                    dict(quality=1.5), dict(center_uv_px=(np.nan, 1.0))])
def test_impossible_rectangles_are_refused(kwargs):
    fields = dict(center_uv_px=(1.0, 2.0), theta_rad=0.0, width_px=10.0, jaw_px=5.0) | kwargs
    with pytest.raises(InvalidGraspError):
        GraspRectangle(**fields)
