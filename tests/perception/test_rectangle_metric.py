"""The rectangle metric (IoU > 0.25 and angle <= 30 deg) and the evaluation harness."""

import math

import pytest

from perception.exceptions import EvaluationError
from perception.grasp_rectangle import GraspRectangle
from perception.rectangle_metric import angle_difference_rad, evaluate, is_correct, rectangle_iou, top_n_correct

TRUTH = GraspRectangle((100.0, 100.0), 0.2, 40.0, 30.0)


def shifted_along_opening(rect: GraspRectangle, shift_px: float, **kw) -> GraspRectangle:
    c = rect.opening_axis_uv * shift_px + rect.center_uv_px
    return rect.with_(center_uv_px=tuple(c), **kw)


def test_an_identical_rectangle_is_correct():
    assert rectangle_iou(TRUTH, TRUTH) == pytest.approx(1.0)
    assert is_correct(TRUTH, [TRUTH])


def test_a_rectangle_31_degrees_off_is_wrong_even_with_a_large_overlap():
    pred = TRUTH.with_(theta_rad=TRUTH.theta_rad + math.radians(31))
    assert rectangle_iou(pred, TRUTH) > 0.25
    assert not is_correct(pred, [TRUTH])


def test_a_rectangle_29_or_exactly_30_degrees_off_is_correct():
    assert is_correct(TRUTH.with_(theta_rad=TRUTH.theta_rad + math.radians(29)), [TRUTH])
    assert is_correct(TRUTH.with_(theta_rad=TRUTH.theta_rad - math.radians(30)), [TRUTH])


def test_a_rectangle_with_iou_0_2_is_wrong_and_with_iou_0_3_correct():
    # Shift s along the opening of a w-wide rectangle: IoU = (w - s) / (w + s).
    low = shifted_along_opening(TRUTH, 40.0 * 2 / 3)
    high = shifted_along_opening(TRUTH, 40.0 * 0.7 / 1.3)
    assert rectangle_iou(low, TRUTH) == pytest.approx(0.2)
    assert rectangle_iou(high, TRUTH) == pytest.approx(0.3)
    assert not is_correct(low, [TRUTH])
    assert is_correct(high, [TRUTH])


def test_theta_and_theta_plus_pi_are_the_same_grasp_angle():
    assert angle_difference_rad(0.1, 0.1 + math.pi) == pytest.approx(0.0, abs=1e-12)
    assert angle_difference_rad(-math.pi / 2 + 0.05, math.pi / 2 - 0.05) == pytest.approx(0.1)
    near_vertical = GraspRectangle((50, 50), math.pi / 2 - 0.05, 40, 20)
    assert is_correct(near_vertical.with_(theta_rad=-math.pi / 2 + 0.05), [near_vertical])


def test_one_matching_ground_truth_among_several_is_enough():
    other = GraspRectangle((300.0, 300.0), -1.0, 40.0, 20.0)
    assert is_correct(TRUTH, [other, TRUTH])
    assert not is_correct(TRUTH, [other])


def test_top_n_ranks_by_quality_and_counts_only_the_n_best():
    wrong = GraspRectangle((400.0, 10.0), 0.0, 40.0, 20.0, quality=0.9)
    right = TRUTH.with_(quality=0.5)
    assert not top_n_correct([right, wrong], [TRUTH], n=1)
    assert top_n_correct([right, wrong], [TRUTH], n=2)


def test_evaluation_gives_image_object_and_category_accuracies():
    wrong = GraspRectangle((400.0, 10.0), 0.0, 40.0, 20.0)
    truths = {"a": [TRUTH], "b": [TRUTH], "c": [TRUTH], "d": [TRUTH]}
    preds = {"a": [TRUTH], "b": [TRUTH], "c": [wrong]}  # d has no prediction: wrong
    result = evaluate(preds, truths, object_of={"a": "mug", "b": "mug", "c": "mug", "d": "can"},
                      category_of={"a": 1, "b": 1, "c": 2, "d": 2})
    assert result["n_images"] == 4 and result["n_correct"] == 2
    assert result["image_wise_accuracy"] == pytest.approx(0.5)
    assert result["n_objects"] == 2
    assert result["object_wise_accuracy"] == pytest.approx((2 / 3 + 0.0) / 2)  # mean over objects
    assert result["per_category"]["1"]["accuracy"] == 1.0
    assert result["per_category"]["2"]["accuracy"] == 0.0
    assert result["per_image"] == {"a": True, "b": True, "c": False, "d": False}


def test_classification_accuracy_compares_the_best_prediction_category_with_the_truth():
    truths = {"a": [TRUTH.with_(category=4)], "b": [TRUTH.with_(category=5)]}
    preds = {"a": [TRUTH.with_(category=4)], "b": [TRUTH.with_(category=6)]}
    assert evaluate(preds, truths)["classification_accuracy"] == pytest.approx(0.5)


def test_an_empty_evaluation_is_an_error():
    with pytest.raises(EvaluationError, match="no image"):
        evaluate({}, {})


def test_predictions_for_unknown_images_and_images_without_truth_are_errors():
    with pytest.raises(EvaluationError, match="without ground truth"):
        evaluate({"x": [TRUTH]}, {"a": [TRUTH]})
    with pytest.raises(EvaluationError, match="no ground-truth rectangle"):
        evaluate({}, {"a": []})
    with pytest.raises(EvaluationError, match="object_of"):
        evaluate({}, {"a": [TRUTH]}, object_of={})
