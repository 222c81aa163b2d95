"""Objects without labels: the cell reader marks their pixels, the dataset moves the mask with the image,
and the optional loss term averages the quality over them alone."""

import math

import numpy as np
import pytest
import torch
from PIL import Image

from perception.exceptions import DatasetError
from perception.formats import cell_format
from perception.formats.sample import GraspSample
from perception.grasp_dataset import AugmentationConfig, GraspDataset
from perception.grasp_rectangle import GraspRectangle
from perception.losses import LossWeights, grasp_loss, masked_mean_loss

H, W = 120, 160
CYAN = np.array([0, 255, 255], np.uint8)  # absent from the grey background


def scene_with_an_unlabelled_box(tmp_path, *, objects=None):
    """A cell scene: object 1 (labelled) at the left, object 2 (no labels) a square at the right, painted cyan
    with a 3 px margin (the RGB is resampled bilinearly, the mask nearest)."""
    rgb = np.full((H, W, 3), 120, np.uint8)
    depth = np.full((H, W), 0.8, np.float32)
    instances = np.zeros((H, W), np.uint16)
    instances[50:70, 30:60] = 1
    instances[40:80, 100:140] = 2
    rgb[37:83, 97:143] = CYAN
    depth[instances > 0] = 0.7
    rect = GraspRectangle((45.0, 60.0), 0.0, 30.0, 10.0, category=3)
    objects = objects if objects is not None else [{"id": 1, "rectangles": 1}, {"id": 2, "rectangles": 0}]
    scene = tmp_path / "scene_00000"
    cell_format.write_cell_sample(scene, rgb=rgb, depth_m=depth, rectangles=[rect], scene_record={"objects": objects})
    Image.fromarray(instances).save(scene / cell_format.INSTANCES_FILE)
    return scene, instances


def test_the_cell_reader_marks_exactly_the_pixels_of_objects_without_labels(tmp_path):
    scene, instances = scene_with_an_unlabelled_box(tmp_path)
    sample = cell_format.read_cell_sample(scene)
    assert sample.ungraspable_mask.dtype == bool
    assert np.array_equal(sample.ungraspable_mask, instances == 2)


def test_without_instances_or_objects_the_mask_is_none_and_a_bad_one_is_a_clear_error(tmp_path):
    scene, _ = scene_with_an_unlabelled_box(tmp_path)
    (scene / cell_format.INSTANCES_FILE).unlink()
    assert cell_format.read_cell_sample(scene).ungraspable_mask is None
    scene, _ = scene_with_an_unlabelled_box(tmp_path / "b", objects=[{"rectangles": 0}])
    with pytest.raises(DatasetError, match="scene objects"):
        cell_format.read_cell_sample(scene)
    assert not cell_format.ungraspable_mask(np.ones((4, 4), np.uint16), [{"id": 1, "rectangles": 3}]).any()


def test_the_ungraspable_target_stays_on_the_object_under_rotation_zoom_and_flip(tmp_path):
    scene, _ = scene_with_an_unlabelled_box(tmp_path)
    sample = cell_format.read_cell_sample(scene)
    geometric = AugmentationConfig(brightness=0.0, contrast=0.0, saturation=0.0, zoom_min=0.9, zoom_max=1.3)
    ds = GraspDataset([sample] * 8, train=True, seed=1, out_px=64, augmentation=geometric)
    for i in range(len(ds)):
        item = ds[i]
        marked = item["targets"]["ungraspable"].numpy() > 0
        assert marked.sum() > 20, "the object left the crop"
        rgb = np.rint((item["rgb"].numpy() + 1.0) * 127.5).transpose(1, 2, 0)
        r, g, b = rgb[marked].astype(int).T
        cyan = (g - r > 100) & (np.abs(g - b) <= 8)  # at least 40 % cyan (blends at the image's edge are darker)
        assert cyan.all(), f"item {i} ({ds.augmentation_for(i)}): marked pixels off the object"
        assert not (marked & (item["targets"]["quality"].numpy() > 0)).any()
    plain = GraspSample("x", "x", sample.rgb, sample.depth_m, sample.rectangles, None)
    assert not GraspDataset([plain], train=False, out_px=64)[0]["targets"]["ungraspable"].any()


def test_the_ungraspable_term_averages_the_quality_over_the_marked_pixels_only():
    target = torch.zeros(2, 10, 10)
    prediction = torch.zeros(2, 10, 10)
    mask = torch.zeros(2, 10, 10)
    mask[0, :2, :] = 1                      # 20 marked pixels
    prediction[0, 0, :] = 0.6               # 10 of them with a false peak
    prediction[1, 5, 5] = 0.9               # a false peak on an unmarked pixel: not this term's business
    expected = 10 * 0.5 * 0.6 ** 2 / 20
    assert math.isclose(float(masked_mean_loss(prediction, target, mask)), expected, rel_tol=1e-6)
    assert float(masked_mean_loss(prediction, target, torch.zeros_like(mask))) == 0.0
    outputs = {"quality": prediction[:, None], "cos2": target[:, None], "sin2": target[:, None], "width": target[:, None],
               "class_logits": torch.zeros(2, 14, 10, 10).scatter_(1, torch.zeros(2, 1, 10, 10, dtype=torch.int64), 20.0)}
    targets = {"quality": target, "cos2": target, "sin2": target, "width": target,
               "class_id": torch.zeros(2, 10, 10, dtype=torch.int64), "ungraspable": mask}
    off_total, off_parts = grasp_loss(outputs, targets)
    on_total, on_parts = grasp_loss(outputs, targets, LossWeights(ungraspable_quality=3.0))
    assert "ungraspable_quality" not in off_parts and math.isclose(on_parts["ungraspable_quality"], expected, rel_tol=1e-6)
    assert math.isclose(float(on_total - off_total), 3.0 * expected, rel_tol=1e-5)
