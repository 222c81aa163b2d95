"""The training dataset: maps stay on the labelled pixels under augmentation, seeds fix the batches."""

import math

import numpy as np
import pytest
import torch

from perception.exceptions import EmptyDatasetError
from perception.formats.sample import GraspSample
from perception.grasp_dataset import (NO_AUGMENTATION, Augmentation, AugmentationConfig, GraspDataset, channel_means,
                                      collate_grasp_batch, jitter_colour, make_data_loader, rotate_image,
                                      rotate_rectangle)
from perception.grasp_maps import IGNORE_CLASS, covering_label_maps, filled_region, rectangles_to_maps
from perception.grasp_rectangle import GraspRectangle
from perception.network_input import prepare_network_input
from perception.polygon_raster import convex_polygon_mask_indices

H, W = 120, 160
PAINT = np.array([255, 0, 255], np.uint8)  # magenta: absent from the grey background
OUT = 64  # a small network input keeps the tests fast; the geometry is the same at 224


def labelled_sample(seed=0, n_rects=2):
    """A grey noisy image whose labelled grasps' filled regions (+2 px) are magenta and 0.2 m closer."""
    rng = np.random.default_rng(seed)
    rgb = rng.integers(60, 180, (H, W, 1), dtype=np.uint8).repeat(3, axis=2)
    depth = np.full((H, W), 0.7, np.float32)
    rects = []
    for k in range(n_rects):
        rect = GraspRectangle((W / 2 + rng.uniform(-20, 20), H / 2 + rng.uniform(-15, 15)),
                              rng.uniform(-math.pi / 2, math.pi / 2), 90.0, 10.0, category=k + 1)
        rects.append(rect)
        grown = filled_region(rect)
        grown = grown.with_(width_px=grown.width_px + 4, jaw_px=grown.jaw_px + 4)
        rows, cols = convex_polygon_mask_indices(grown.corners(), (H, W))
        rgb[rows, cols] = PAINT
        depth[rows, cols] = 0.5
    return GraspSample(f"img{seed}", f"obj{seed}", rgb, depth, tuple(rects), directory=None)


def as_uint8(rgb_input):
    return np.rint((rgb_input.numpy() + 1.0) * 127.5).transpose(1, 2, 0)


def test_the_quality_map_covers_only_painted_pixels_after_rotation_zoom_and_flip():
    geometric = AugmentationConfig(brightness=0.0, contrast=0.0, saturation=0.0, flip_probability=0.5,
                                   zoom_min=0.8, zoom_max=1.3)
    samples = [labelled_sample(s) for s in range(6)]
    ds = GraspDataset(samples, train=True, seed=3, out_px=OUT, augmentation=geometric)
    flips = set()
    for i in range(len(ds)):
        aug = ds.augmentation_for(i)
        flips.add(aug.flip)
        item = ds[i]
        q = item["targets"]["quality"].numpy() > 0
        assert q.sum() > 20, "the grasps left the crop"
        rgb = as_uint8(item["rgb"])
        close = np.abs(rgb[q].astype(int) - PAINT.astype(int)).max(axis=1) <= 8
        assert close.mean() == 1.0, f"item {i} ({aug}): {100 * (1 - close.mean()):.1f}% of Q pixels not painted"
        assert np.all(item["depth"].numpy()[0][q] < -0.5)  # 0.2 m closer than the belt: -0.8 after scaling
        assert set(np.unique(item["targets"]["class_id"].numpy()[q])) <= {1, 2}
    assert flips == {True, False}


def test_colour_jitter_changes_rgb_but_never_depth_nor_maps():
    colour_only = AugmentationConfig(max_rotation_rad=0.0, zoom_min=1.0, zoom_max=1.0, flip_probability=0.0,
                                     brightness=0.4, contrast=0.4, saturation=0.4)
    sample = labelled_sample(1)
    jittered = GraspDataset([sample], train=True, seed=5, out_px=OUT, augmentation=colour_only)[0]
    plain = GraspDataset([sample], train=False, out_px=OUT)[0]
    assert not torch.equal(jittered["rgb"], plain["rgb"])
    assert torch.equal(jittered["depth"], plain["depth"])
    for key in plain["targets"]:
        assert torch.equal(jittered["targets"][key], plain["targets"][key])


def test_validation_items_are_exactly_the_inference_input_without_augmentation():
    sample = labelled_sample(2)
    ds = GraspDataset([sample], train=False, seed=9, out_px=OUT)
    item = ds[0]
    net = prepare_network_input(sample.rgb, sample.depth_m, center_uv=((W - 1) / 2, (H - 1) / 2), crop_px=H, out_px=OUT)
    np.testing.assert_array_equal(item["rgb"].numpy(), net.rgb)
    np.testing.assert_array_equal(item["depth"].numpy(), net.depth)
    assert item["input"].shape == (4, OUT, OUT) and item["input"].dtype == torch.float32
    for epoch in (0, 7):
        ds.set_epoch(epoch)
        assert torch.equal(ds[0]["input"], item["input"])


def test_the_default_item_is_a_224_px_four_channel_input_with_maps_in_range():
    item = GraspDataset([labelled_sample(4)], train=True, seed=0)[0]
    assert item["input"].shape == (4, 224, 224)
    t = item["targets"]
    assert all(t[k].shape == (224, 224) for k in t) and t["class_id"].dtype == torch.int64
    assert float(t["quality"].max()) == 1.0 and 0.0 < float(t["width"].max()) <= 1.0
    q = t["quality"] > 0
    np.testing.assert_allclose((t["cos2"][q] ** 2 + t["sin2"][q] ** 2).numpy(), 1.0, atol=1e-5)
    assert float(item["input"].abs().max()) <= 1.0


def test_the_grasp_centre_crop_is_centred_on_the_mean_grasp_centre():
    sample = labelled_sample(0, n_rects=1)
    item = GraspDataset([sample], train=False, out_px=OUT, crop_px=80, crop_center="grasps")[0]
    (rect,) = item["rectangles"]
    assert abs(rect.u_px - (OUT - 1) / 2) < 1.0 and abs(rect.v_px - (OUT - 1) / 2) < 1.0


def batches(seed, epoch=0):
    ds = GraspDataset([labelled_sample(s) for s in range(4)], train=True, seed=seed, out_px=OUT)
    return list(make_data_loader(ds, batch_size=2, epoch=epoch))


def test_the_same_seed_gives_identical_batches_and_another_seed_or_epoch_different_ones():
    a, b = batches(seed=11), batches(seed=11)
    for x, y in zip(a, b):
        assert torch.equal(x["input"], y["input"]) and x["image_id"] == y["image_id"]
        assert all(torch.equal(x["targets"][k], y["targets"][k]) for k in x["targets"])
    c = batches(seed=12)
    assert any(not torch.equal(x["input"], z["input"]) for x, z in zip(a, c))
    d = batches(seed=11, epoch=1)
    assert any(not torch.equal(x["input"], z["input"]) for x, z in zip(a, d))


def test_the_collated_batch_stacks_maps_and_keeps_rectangles_per_image():
    ds = GraspDataset([labelled_sample(0, 1), labelled_sample(1, 2)], train=False, out_px=OUT)
    batch = collate_grasp_batch([ds[0], ds[1]])
    assert batch["input"].shape == (2, 4, OUT, OUT) and batch["targets"]["quality"].shape == (2, OUT, OUT)
    assert [len(r) for r in batch["rectangles"]] == [1, 2] and batch["image_id"] == ["img0", "img1"]


def test_unknown_categories_are_ignored_by_the_class_map():
    s = labelled_sample(0, 1)
    s = GraspSample(s.image_id, s.object_key, s.rgb, s.depth_m, tuple(r.with_(category=-1) for r in s.rectangles), None)
    cls = GraspDataset([s], train=False, out_px=OUT, augmentation=NO_AUGMENTATION)[0]["targets"]["class_id"]
    assert set(np.unique(cls.numpy())) == {0, IGNORE_CLASS}


def test_a_rotated_image_point_lands_where_the_rotated_rectangle_says():
    img = np.zeros((H, W), np.float32)
    img[30, 100] = 1.0
    rect = GraspRectangle((100.0, 30.0), 0.0, 10.0, 5.0)
    center = np.array([80.0, 60.0])
    out = rotate_image(img, center, math.radians(90), order=0)
    moved = rotate_rectangle(rect, center, math.radians(90))
    v, u = np.unravel_index(np.nanargmax(out), out.shape)
    assert (u, v) == (round(moved.u_px), round(moved.v_px)) == (50, 40)  # +u turns to -v (up) on screen
    assert moved.theta_rad == pytest.approx(-math.pi / 2)  # 0 + 90 deg wraps to -90 deg (same axis)


def test_the_label_overlap_rule_reaches_the_maps_and_a_bad_rule_is_refused():
    sample = labelled_sample(2, 3)
    item = GraspDataset([sample], train=False, out_px=OUT, label_overlap="narrowest")[0]
    expected = rectangles_to_maps(item["rectangles"], (OUT, OUT), overlap="narrowest")
    np.testing.assert_array_equal(item["targets"]["cos2"].numpy(), expected.cos2)
    with pytest.raises(ValueError, match="label_overlap"):
        GraspDataset([sample], train=False, label_overlap="widest")


def test_covering_labels_come_with_the_items_only_when_asked_for():
    sample = labelled_sample(2, 3)
    assert not any(k.startswith("covering_") for k in GraspDataset([sample], train=False, out_px=OUT)[0]["targets"])
    item = GraspDataset([sample], train=False, out_px=OUT, covering_labels=True)[0]
    t = item["targets"]
    expected = covering_label_maps(item["rectangles"], (OUT, OUT))
    np.testing.assert_array_equal(t["covering_valid"].numpy(), expected.valid)
    np.testing.assert_array_equal(t["covering_cos2"].numpy(), expected.cos2)
    # The owner's angle is one of the covering labels' wherever there is a label.
    covered = t["covering_valid"].any(0)
    match = (t["covering_valid"] & (t["covering_cos2"] == t["cos2"]) & (t["covering_sin2"] == t["sin2"])).any(0)
    assert bool(covered.any()) and bool(match[covered].all())


def test_an_empty_dataset_is_refused_with_a_clear_error():
    with pytest.raises(EmptyDatasetError, match="no sample"):
        GraspDataset([], train=True)


def jitter_step_by_step(rgb, aug):
    """The definition: brightness, then contrast about the mean grey, then saturation toward each pixel's grey."""
    luma = np.array([0.299, 0.587, 0.114])
    x = rgb.astype(np.float64) * aug.brightness
    mean_grey = (x @ luma).mean()
    x = (x - mean_grey) * aug.contrast + mean_grey
    grey = (x @ luma)[..., None]
    x = grey + (x - grey) * aug.saturation
    return np.clip(np.rint(x), 0, 255).astype(np.uint8)


def test_colour_jitter_is_brightness_then_contrast_then_saturation():
    rng = np.random.default_rng(4)
    rgb = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    for b, c, s in [(1.2, 1.0, 1.0), (1.0, 0.8, 1.0), (1.0, 1.0, 1.2), (0.85, 1.15, 0.8), (1.2, 0.8, 1.2)]:
        aug = Augmentation(brightness=b, contrast=c, saturation=s)
        got = jitter_colour(rgb, aug).astype(int)
        expected = jitter_step_by_step(rgb, aug).astype(int)
        assert np.abs(got - expected).max() <= 1 and (got != expected).mean() < 0.01
        assert not np.array_equal(got, rgb)
    assert jitter_colour(rgb, Augmentation()) is rgb


def test_channel_means_are_exact():
    rgb = np.random.default_rng(1).integers(0, 256, (37, 53, 3), dtype=np.uint8)
    np.testing.assert_array_equal(channel_means(rgb), rgb.reshape(-1, 3).astype(np.float64).mean(axis=0))
