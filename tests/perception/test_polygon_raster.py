"""Rasterising convex polygons: many at once gives the pixels of one at a time, last polygon on top."""

import numpy as np
import pytest

from perception.grasp_rectangle import GraspRectangle
from perception.polygon_raster import convex_polygon_mask_indices, convex_polygons_owner


def owner_one_at_a_time(polygons, shape_hw):
    owner = np.full(shape_hw, -1, dtype=np.int64)
    for k, poly in enumerate(polygons):
        rows, cols = convex_polygon_mask_indices(poly, shape_hw)
        owner[rows, cols] = k
    return owner


def random_rectangles(rng, n):
    return [GraspRectangle((float(rng.uniform(-20, 90)), float(rng.uniform(-20, 70))), float(rng.uniform(-3, 3)),
                           float(rng.uniform(0.3, 120)), float(rng.uniform(0.3, 30))).corners() for _ in range(n)]


@pytest.mark.parametrize("seed", range(5))
def test_many_rectangles_at_once_give_the_pixels_and_overlaps_of_a_loop(seed):
    rng = np.random.default_rng(seed)
    polygons = random_rectangles(rng, 30)
    polygons.append(np.array([[10.0, 10.0], [30.0, 10.0], [30.0, 20.0], [10.0, 20.0]]))  # edges through pixel centres
    polygons.append(np.array([[200.0, 200.0], [210.0, 200.0], [210.0, 210.0], [200.0, 210.0]]))  # outside the image
    expected = owner_one_at_a_time(polygons, (60, 80))
    np.testing.assert_array_equal(convex_polygons_owner(np.stack(polygons), (60, 80)), expected)
    assert (expected >= 0).any() and len(np.unique(expected)) > 10  # the case is not trivial


def test_small_groups_give_the_same_owner_as_one_group():
    polygons = np.stack(random_rectangles(np.random.default_rng(7), 25))
    np.testing.assert_array_equal(convex_polygons_owner(polygons, (60, 80), max_elements=50),
                                  convex_polygons_owner(polygons, (60, 80)))


def test_triangles_with_either_winding_and_a_repeated_vertex():
    tri = np.array([[5.0, 5.0], [40.0, 8.0], [12.0, 35.0]])
    polygons = np.stack([tri, tri[::-1] + 10.0, np.array([[1.0, 1.0], [1.0, 1.0], [20.0, 3.0]])])
    np.testing.assert_array_equal(convex_polygons_owner(polygons, (50, 50)), owner_one_at_a_time(polygons, (50, 50)))


def test_no_polygon_covers_nothing_and_bad_shapes_are_refused():
    assert (convex_polygons_owner(np.zeros((0, 4, 2)), (5, 6)) == -1).all()
    with pytest.raises(ValueError, match="vertices must be"):
        convex_polygons_owner(np.zeros((3, 2)), (5, 5))
