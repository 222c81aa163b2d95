"""Sorting wrong top-1 grasps by where they went wrong."""

import math

from perception.grasp_evaluation import MISS_KINDS, NEAR_LABEL_PX, classify_miss
from perception.grasp_rectangle import GraspRectangle
from perception.rectangle_metric import is_correct

LABEL = GraspRectangle((50.0, 50.0), 0.0, 40.0, 12.0, category=3)


def test_a_miss_is_sorted_by_what_would_have_made_it_right():
    turned = GraspRectangle((52.0, 50.0), math.radians(60), 40.0, 12.0)
    narrow = GraspRectangle((52.0, 50.0), 0.0, 8.0, 12.0)  # IoU 0.2
    far = GraspRectangle((50.0 + NEAR_LABEL_PX + 1.0, 50.0), 0.0, 40.0, 12.0)
    turned_and_narrow = GraspRectangle((52.0, 50.0), math.radians(60), 8.0, 12.0)
    for pred in (turned, narrow, turned_and_narrow):
        assert not is_correct(pred, [LABEL])
    assert classify_miss(turned, [LABEL]) == "near_label_angle"
    assert classify_miss(narrow, [LABEL]) == "near_label_opening"
    assert classify_miss(far, [LABEL]) == "far_from_labels"
    assert classify_miss(turned_and_narrow, [LABEL]) == "near_label_other"
    assert classify_miss(None, [LABEL]) == "no_grasp"
    assert {"no_grasp", "far_from_labels", "near_label_angle", "near_label_opening", "near_label_other"} == set(MISS_KINDS)


def test_a_grasp_is_on_the_map_only_where_its_centre_pixel_is_set():
    import torch

    from perception.grasp_evaluation import on_map

    mask = torch.zeros(10, 10)
    mask[2:4, 6:9] = 1
    assert on_map(mask, GraspRectangle((7.4, 2.6), 0.0, 4.0, 2.0))
    assert not on_map(mask, GraspRectangle((5.4, 2.0), 0.0, 4.0, 2.0))
    assert not on_map(mask, GraspRectangle((12.0, 2.0), 0.0, 4.0, 2.0))   # outside the map
