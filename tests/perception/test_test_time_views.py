"""Test-time views: the geometry matches the training augmentation, and 8 views symmetrise exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from perception.grasp_dataset import flip_rectangle, rotate_rectangle
from perception.grasp_maps import rectangles_to_maps
from perception.grasp_network import GraspNetwork
from perception.grasp_rectangle import GraspRectangle
from perception.models import ModelConfig, build_model
from perception.test_time_views import VIEW_SETS, View, average_views, stack_views, views_for

SIDE_PX = 64
ALL_VIEWS = VIEW_SETS[8]


def view_of_rectangle(rect: GraspRectangle, view: View) -> GraspRectangle:
    """The rectangle as the training augmentation would move it: flip, then the quarter turns."""
    if view.flip:
        rect = flip_rectangle(rect, SIDE_PX)
    centre = np.array([(SIDE_PX - 1) / 2.0, (SIDE_PX - 1) / 2.0])
    return rotate_rectangle(rect, centre, view.quarter_turns * math.pi / 2)


def maps_tensor(rects: list[GraspRectangle]) -> dict[str, torch.Tensor]:
    m = rectangles_to_maps(rects, (SIDE_PX, SIDE_PX))
    return {name: torch.from_numpy(getattr(m, name))[None, None] for name in ("quality", "cos2", "sin2", "width")}


RECTS = [GraspRectangle((20.0, 25.0), 0.4, 24.0, 8.0, category=3),
         GraspRectangle((44.0, 40.0), -1.1, 18.0, 6.0, category=5)]


@pytest.mark.parametrize("view", ALL_VIEWS, ids=lambda v: f"flip{int(v.flip)}_turns{v.quarter_turns}")
def test_views_move_pixels_and_angles_as_the_training_augmentation_moves_rectangles(view):
    original = maps_tensor(RECTS)
    seen = maps_tensor([view_of_rectangle(r, view) for r in RECTS])
    # The image transform moves the labelled pixels where the rectangle transform moves the rectangles ...
    assert torch.equal(view.apply(original["quality"]), seen["quality"])
    # ... and undoing the view, with its angle signs, gives back the original maps.
    back = average_views(seen, (view,))
    for name in original:
        assert torch.allclose(back[name], original[name], atol=1e-5), name


def test_undo_inverts_apply_and_bad_counts_are_refused():
    x = torch.randn(2, 3, 8, 8)
    for view in ALL_VIEWS:
        assert torch.equal(view.undo(view.apply(x)), x)
    assert [len(views_for(n)) for n in (1, 2, 4, 8)] == [1, 2, 4, 8]
    with pytest.raises(ValueError, match="one of"):
        views_for(3)
    with pytest.raises(ValueError, match="square"):
        stack_views(torch.zeros(1, 4, 8, 6), ALL_VIEWS)


def test_eight_views_make_the_maps_of_a_turned_image_the_turned_maps():
    torch.manual_seed(0)
    model = build_model(ModelConfig("cegrnet", channels=8)).eval()
    config = ModelConfig("cegrnet", channels=8, input_px=SIDE_PX)
    x = torch.rand(2, 4, SIDE_PX, SIDE_PX) * 2 - 1
    single, averaged = (GraspNetwork(model, config, precision="fp32", views=n) for n in (1, 8))
    plain = single.forward(x)
    with torch.inference_mode():
        direct = {k: v.numpy() for k, v in model(x).items()}
    for name in plain:
        np.testing.assert_allclose(plain[name], direct[name], rtol=1e-5, atol=1e-5)
    base = averaged.forward(x)
    turned_view = View(True, 1)
    turned = averaged.forward(turned_view.apply(x))
    cos_sign, sin_sign = turned_view.angle_signs()
    for name, expected in base.items():
        expected = turned_view.apply(torch.from_numpy(expected))
        expected = expected * {"cos2": cos_sign, "sin2": sin_sign}.get(name, 1.0)
        np.testing.assert_allclose(turned[name], expected.numpy(), rtol=1e-4, atol=1e-5, err_msg=name)
    # A single pass is not symmetric: the test above could fail.
    one_turned = single.forward(turned_view.apply(x))["quality"]
    assert not np.allclose(one_turned, turned_view.apply(torch.from_numpy(plain["quality"])).numpy(), atol=1e-5)
