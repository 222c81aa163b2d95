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


def test_the_bound_of_a_perfect_filter_takes_the_first_candidate_off_the_unlabelled_objects():
    import torch

    from perception.grasp_evaluation import best_off_map_is_right

    unlabelled = torch.zeros(100, 100)
    unlabelled[10:30, 10:30] = 1                                      # an object without labels
    on_it = GraspRectangle((20.0, 20.0), 0.0, 40.0, 12.0)
    right = GraspRectangle((51.0, 50.0), 0.0, 40.0, 12.0)
    wrong = GraspRectangle((51.0, 50.0), math.radians(60), 40.0, 12.0)
    assert is_correct(right, [LABEL]) and not is_correct(wrong, [LABEL])
    assert best_off_map_is_right([on_it, right, wrong], unlabelled, [LABEL])
    assert not best_off_map_is_right([on_it, wrong, right], unlabelled, [LABEL])   # the first off it, not any
    assert not best_off_map_is_right([on_it], unlabelled, [LABEL])                 # none off it


def test_the_cell_reader_gives_each_sample_the_clutter_level_its_scene_records(tmp_path):
    import numpy as np

    from perception.formats import cell_format

    def scene(name: str, record: dict):
        cell_format.write_cell_sample(tmp_path / name, rgb=np.zeros((8, 8, 3), np.uint8), depth_m=np.ones((8, 8)),
                                      rectangles=[LABEL], scene_record=record)
        return cell_format.read_cell_sample(tmp_path / name)

    assert scene("scene_00000", {"clutter": "touching"}).clutter == "touching"
    assert scene("scene_00001", {}).clutter is None
    assert scene("scene_00002", {"clutter": 3}).clutter is None          # not a level: not made up
