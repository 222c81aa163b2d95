"""Grasp networks: shapes, sizes, Algorithm 1, the loss, weights files, decoding, training and evaluation."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from cell.dataset.generate import DatasetConfig, run
from perception import evaluate, fast_path, train
from perception.formats.autodetect import LazySamples
from perception.grasp_dataset import GraspDataset
from perception.grasp_decoding import RANKINGS, PredictedMaps, decode_grasps, find_peaks, postprocess
from perception.grasp_evaluation import in_crop, score_image
from perception.grasp_maps import IGNORE_CLASS, covering_label_maps, rectangles_to_maps, width_to_map
from perception.grasp_network import GraspNetwork, median_depth_m
from perception.grasp_rectangle import BACKGROUND_CLASS, NUM_CLASSES, GraspRectangle
from perception.losses import (TOP1_MARGIN_PX, LossWeights, gaussian_smooth, grasp_loss, hard_pixel_loss,
                               nearest_label_targets, top1_loss)
from perception.models import MODEL_NAMES, ModelConfig, build_model, count_parameters
from perception.models.channel_exchange import SharedConvExchange, exchange_channels, exchange_masks
from perception.weights_io import WeightsError, load_weights, save_weights

PAPER_PARAMETERS = 1.9e6


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_output_shapes_and_parameter_count(name):
    model = build_model(ModelConfig(name))
    out = model(torch.zeros(2, 4, 224, 224))
    assert {k: tuple(v.shape) for k, v in out.items()} == {
        "quality": (2, 1, 224, 224), "cos2": (2, 1, 224, 224), "sin2": (2, 1, 224, 224),
        "width": (2, 1, 224, 224), "class_logits": (2, 14, 224, 224)}
    n = count_parameters(model)
    print(f"{name}: {n:,} parameters")
    assert abs(n - PAPER_PARAMETERS) <= 0.1 * PAPER_PARAMETERS


def test_algorithm_1_swaps_exactly_the_expected_channels():
    # 8 channels: C1 = 0..3, C2 = 4..7.
    g_rgb = torch.tensor([0.001, 1.0, 0.001, 0.5, 0.001, 1.0, 1.0, 0.001])
    g_depth = torch.tensor([1.0, 1.0, 0.001, 0.001, 1.0, 0.001, 0.001, 0.001])
    rgb_from_depth, depth_from_rgb = exchange_masks(g_rgb, g_depth, 0.02)
    # C1: RGB 0 is small and depth 0 is not -> swapped; RGB 2 small but depth 2 small too -> kept.
    assert rgb_from_depth.tolist() == [True, False, False, False, False, False, False, False]
    # C2: depth 5, 6 small with RGB large -> swapped; 7 both small -> kept; 4 depth large -> kept.
    assert depth_from_rgb.tolist() == [False, False, False, False, False, True, True, False]
    x_rgb = torch.arange(8.0).view(1, 8, 1, 1)
    x_depth = -torch.arange(8.0).view(1, 8, 1, 1) - 100
    y_rgb, y_depth = exchange_channels(x_rgb, x_depth, g_rgb, g_depth, 0.02)
    assert y_rgb.flatten().tolist() == [-100.0, 1, 2, 3, 4, 5, 6, 7]
    assert y_depth.flatten().tolist() == [-100.0, -101, -102, -103, -104, 5, 6, -107]


def test_exchange_layer_reports_and_ablation_exchanges_nothing():
    layer = SharedConvExchange(4, 8, 3, 1, 1)
    with torch.no_grad():
        layer.bn_rgb.weight[:] = torch.tensor([0.0, 1, 1, 1, 1, 1, 1, 1])
        layer.bn_depth.weight[:] = torch.tensor([1.0, 1, 1, 1, 0, 0, 1, 1])
    assert layer.exchanged_channels() == {"rgb_from_depth": 1, "depth_from_rgb": 2, "rgb_under_threshold": 1,
                                          "depth_under_threshold": 2, "channels": 8}
    x = torch.randn(1, 4, 5, 5)
    layer.eval()
    y_rgb, _ = layer(x, 2 * x)
    expected = torch.relu(layer.bn_depth(layer.conv(2 * x)))[:, 0]
    assert torch.allclose(y_rgb[:, 0], expected)
    off = build_model(ModelConfig("cegrnet_noexchange"))
    assert not any(layer.exchange for layer in off.exchange_layers)
    off_layer = off.exchange_layers[0]
    with torch.no_grad():
        off_layer.bn_rgb.weight[0] = 0.0
        off_layer.bn_depth.weight[-1] = 0.0
    report = off_layer.exchanged_channels()
    assert (report["rgb_from_depth"], report["depth_from_rgb"]) == (0, 0)
    assert (report["rgb_under_threshold"], report["depth_under_threshold"]) == (1, 1)
    off_layer.eval()
    x = torch.randn(1, off_layer.conv.in_channels, 5, 5)
    y_rgb, y_depth = off_layer(x, 2 * x)
    assert torch.allclose(y_rgb, torch.relu(off_layer.bn_rgb(off_layer.conv(x))))
    assert torch.allclose(y_depth, torch.relu(off_layer.bn_depth(off_layer.conv(2 * x))))


def test_sparsity_penalty_covers_each_branch_own_half():
    model = build_model(ModelConfig("cegrnet"))
    # 2 exchange layers of 64 channels: 32 RGB + 32 depth gammas each, all initialised to 1.
    assert float(model.sparsity_penalty().detach()) == pytest.approx(2 * 64)
    model.sparsity_penalty().backward()
    g = model.exchange_layers[0].bn_rgb.weight.grad
    assert torch.all(g[:32] == 1) and torch.all(g[32:] == 0)


def test_loss_is_zero_for_perfect_maps_and_ignores_unknown_class():
    rect = GraspRectangle((30.0, 30.0), 0.3, 30.0, 10.0, category=4)
    unknown = GraspRectangle((10.0, 50.0), 0.0, 12.0, 6.0, category=-1)
    maps = rectangles_to_maps([rect, unknown], (64, 64))
    targets = {k: torch.from_numpy(getattr(maps, k))[None] for k in ("quality", "cos2", "sin2", "width")}
    targets["class_id"] = torch.from_numpy(maps.class_id.astype(np.int64))[None]
    logits = torch.full((1, 14, 64, 64), -20.0)
    logits.scatter_(1, targets["class_id"].clamp(max=13)[:, None], 20.0)
    outputs = {k: v[:, None] for k, v in targets.items() if k != "class_id"}
    outputs["class_logits"] = logits
    total, parts = grasp_loss(outputs, targets)
    assert float(total) < 1e-6 and set(parts) == {"quality", "cos2", "sin2", "width", "class"}
    wrong = dict(outputs, quality=outputs["quality"] + 0.5)
    assert float(grasp_loss(wrong, targets)[0]) > 0.1


def test_the_hard_pixel_term_averages_only_the_worst_quality_pixels():
    target = torch.zeros(2, 10, 10)
    prediction = torch.zeros(2, 10, 10)
    prediction[0, 0, :5] = 0.8        # image 0: five false peaks
    prediction[1, 3, 3] = 0.4         # image 1: one
    # 5 % of 100 pixels = 5 per image: all five of image 0, and image 1's one with four zeros.
    expected = (5 * 0.5 * 0.8 ** 2 + 0.5 * 0.4 ** 2) / 10
    assert math.isclose(float(hard_pixel_loss(prediction, target, 0.05)), expected, rel_tol=1e-6)
    assert float(hard_pixel_loss(prediction, target, 0.05)) > 10 * float(torch.nn.functional.smooth_l1_loss(prediction, target))
    with pytest.raises(ValueError):
        hard_pixel_loss(prediction, target, 0.0)
    outputs = {"quality": prediction[:, None], "cos2": target[:, None], "sin2": target[:, None], "width": target[:, None],
               "class_logits": torch.zeros(2, 14, 10, 10).scatter_(1, torch.zeros(2, 1, 10, 10, dtype=torch.int64), 20.0)}
    targets = {"quality": target, "cos2": target, "sin2": target, "width": target,
               "class_id": torch.zeros(2, 10, 10, dtype=torch.int64)}
    off_total, off_parts = grasp_loss(outputs, targets)
    on_total, on_parts = grasp_loss(outputs, targets, LossWeights(hard_quality=2.0, hard_quality_fraction=0.05))
    assert "hard_quality" not in off_parts and math.isclose(on_parts["hard_quality"], expected, rel_tol=1e-6)
    assert math.isclose(float(on_total - off_total), 2.0 * expected, rel_tol=1e-5)


def test_the_top1_term_is_the_softmax_cross_entropy_of_the_peak_against_the_labels():
    target = torch.zeros(3, 20, 20)
    target[:, 5:8, 5:8] = 1.0                      # a label in images 0 and 1
    target[2] = 0.0                                # image 2 has none: left out of the mean
    prediction = torch.zeros(3, 20, 20)
    prediction[0, 6, 6] = 0.3                      # image 0: the peak on the label
    prediction[1, 6, 6] = 0.3
    prediction[1, 15, 15] = 0.3                    # image 1: an equal peak far from it
    prediction[2, 15, 15] = 5.0
    loss = lambda p, t: float(top1_loss(p, t, 0.05, sigma_px=0.0))
    labelled = (3 + 2 * TOP1_MARGIN_PX) ** 2       # the 3 x 3 label widened by the margin
    on = labelled - 1 + math.exp(0.3 / 0.05)       # softmax masses (unnormalised) on and off the widened label
    expected_0 = math.log((on + 400 - labelled) / on)
    expected_1 = math.log((on + 400 - labelled - 1 + math.exp(0.3 / 0.05)) / on)
    assert math.isclose(loss(prediction[:1], target[:1]), expected_0, rel_tol=1e-5)
    assert math.isclose(loss(prediction, target), (expected_0 + expected_1) / 2, rel_tol=1e-5)
    assert expected_1 > expected_0 + 0.3          # an equal wrong peak costs log(1 + share)
    assert loss(prediction[2:], target[2:]) == 0.0
    # The gradient lowers the wrong peak and raises the labelled one.
    p = prediction[1:2].clone().requires_grad_()
    top1_loss(p, target[1:2], 0.05).backward()
    assert p.grad[0, 15, 15] > 0 > p.grad[0, 6, 6]
    with pytest.raises(ValueError):
        top1_loss(prediction, target, 0.0)
    outputs = {"quality": prediction[:, None], "cos2": target[:, None], "sin2": target[:, None], "width": target[:, None],
               "class_logits": torch.zeros(3, 14, 20, 20)}
    targets = {"quality": target, "cos2": target, "sin2": target, "width": target,
               "class_id": torch.zeros(3, 20, 20, dtype=torch.int64)}
    off_total, off_parts = grasp_loss(outputs, targets)
    on_total, on_parts = grasp_loss(outputs, targets, LossWeights(top1=0.5))
    assert "top1" not in off_parts and on_parts["top1"] > 0
    assert math.isclose(float(on_total - off_total), 0.5 * on_parts["top1"], rel_tol=1e-5)


def test_the_top1_term_smooths_the_quality_as_the_decoder_does():
    from scipy import ndimage
    maps = torch.rand(2, 30, 30, dtype=torch.float64)
    expected = np.stack([ndimage.gaussian_filter(m, 2.0, mode="mirror") for m in maps.numpy()])
    np.testing.assert_allclose(gaussian_smooth(maps, 2.0).numpy(), expected, atol=1e-6)


def test_the_background_weights_scale_unlabelled_pixels_in_the_angle_and_width_terms():
    target = torch.zeros(1, 10, 10)
    quality = target.clone()
    quality[0, 2, 2:6] = 1.0                          # four labelled pixels, cos2 target 1
    cos2_target = quality.clone()
    prediction = torch.zeros(1, 1, 10, 10)
    prediction[0, 0, 2, 2:6] = 0.5                    # error 0.5 on each labelled pixel
    prediction[0, 0, 8, :] = 0.2                      # and 0.2 on ten unlabelled ones
    outputs = {"quality": quality[:, None], "cos2": prediction, "sin2": target[:, None], "width": target[:, None],
               "class_logits": torch.zeros(1, 14, 10, 10).scatter_(1, torch.zeros(1, 1, 10, 10, dtype=torch.int64), 20.0)}
    targets = {"quality": quality, "cos2": cos2_target, "sin2": target, "width": target,
               "class_id": torch.zeros(1, 10, 10, dtype=torch.int64)}
    labelled, unlabelled = 4 * 0.5 * 0.5 ** 2, 10 * 0.5 * 0.2 ** 2
    _, eq9 = grasp_loss(outputs, targets)
    assert math.isclose(eq9["cos2"], (labelled + unlabelled) / 100, rel_tol=1e-6)
    _, only = grasp_loss(outputs, targets, LossWeights(angle_background=0.0))
    assert math.isclose(only["cos2"], labelled / 4, rel_tol=1e-6)
    _, some = grasp_loss(outputs, targets, LossWeights(angle_background=0.5))
    assert math.isclose(some["cos2"], (labelled + 0.5 * unlabelled) / (4 + 0.5 * 96), rel_tol=1e-6)
    assert eq9["quality"] == only["quality"] == some["quality"] == 0.0   # the quality term keeps every pixel
    outputs["width"] = prediction                      # the width weight acts on the width term alone
    _, width_only = grasp_loss(outputs, dict(targets, width=cos2_target), LossWeights(width_background=0.0))
    assert math.isclose(width_only["width"], labelled / 4, rel_tol=1e-6)
    assert math.isclose(width_only["cos2"], eq9["cos2"], rel_tol=1e-6)


def test_the_nearest_angle_target_measures_against_the_covering_label_nearest_the_prediction():
    along = GraspRectangle((30.0, 30.0), 0.0, 30.0, 12.0, category=4)           # cos2 = +1
    across = GraspRectangle((30.0, 30.0), math.pi / 2, 24.0, 12.0, category=4)  # cos2 = -1, owns the centre
    alone = GraspRectangle((10.0, 52.0), 0.4, 12.0, 6.0, category=4)
    rects = [along, across, alone]
    maps = rectangles_to_maps(rects, (64, 64))
    covering = covering_label_maps(rects, (64, 64))
    owner = {k: torch.from_numpy(getattr(maps, k))[None] for k in ("quality", "cos2", "sin2", "width")}
    owner["class_id"] = torch.from_numpy(maps.class_id.astype(np.int64))[None]
    both = dict(owner, **{f"covering_{k}": torch.from_numpy(getattr(covering, k))[None]
                          for k in ("cos2", "sin2", "width", "valid")})
    # A network that predicts `along` (angle and opening) wherever it is a label, the owner's maps elsewhere.
    along_region = torch.from_numpy(rectangles_to_maps([along], (64, 64)).quality > 0)
    outputs = {k: owner[k].clone()[:, None] for k in ("quality", "cos2", "sin2", "width")}
    for name, value in (("cos2", 1.0), ("sin2", 0.0), ("width", float(width_to_map(30.0)))):
        outputs[name][0, 0][along_region] = value
    outputs["class_logits"] = torch.zeros(1, 14, 64, 64).scatter_(1, owner["class_id"][:, None], 20.0)
    shared = int((along_region & (owner["cos2"][0] < 0)).sum())
    assert shared > 0  # the centre, where `across` owns the maps
    _, owner_parts = grasp_loss(outputs, owner)
    _, nearest_parts = grasp_loss(outputs, both)
    assert owner_parts["cos2"] > 0.01 and owner_parts["width"] > 0
    assert nearest_parts["cos2"] < 1e-9 and nearest_parts["sin2"] < 1e-9 and nearest_parts["width"] < 1e-9
    # Off the shared pixels, the targets are the owner's.
    chosen = nearest_label_targets(outputs, both)
    only = ~(along_region | (owner["cos2"][0] < 0))
    assert torch.equal(chosen["cos2"][0][only], owner["cos2"][0][only])


def test_weights_round_trip_and_wrong_architecture(tmp_path):
    torch.manual_seed(0)
    model = build_model(ModelConfig("grconvnet"))
    model.eval()
    x = torch.randn(1, 4, 64, 64)
    path = tmp_path / "g.pt"
    save_weights(path, model, ModelConfig("grconvnet"), {"note": "test"})
    loaded, config, meta = load_weights(path)
    assert config.name == "grconvnet" and meta == {"note": "test"}
    with torch.no_grad():
        assert torch.equal(model(x)["quality"], loaded(x)["quality"])
    # The file names its architecture; forcing it into another one is refused with a clear error.
    record = torch.load(path, weights_only=True)
    record["config"]["name"] = "cegrnet"
    bad = tmp_path / "bad.pt"
    torch.save(record, bad)
    with pytest.raises(WeightsError, match="do not fit the CEGRNet architecture"):
        load_weights(bad)
    with pytest.raises(WeightsError, match="expected 'cegrnet'"):
        load_weights(path, expect="cegrnet")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a torch file")
    with pytest.raises(WeightsError, match="not a readable weights file"):
        load_weights(junk)


def test_peaks_and_decoded_grasp_read_the_maps():
    q = np.zeros((64, 64), np.float32)
    q[20, 30], q[50, 10], q[21, 31] = 0.9, 0.6, 0.8  # (21, 31) is within 10 px of the best peak
    peaks = find_peaks(q, min_distance_px=10, threshold=0.2)
    assert peaks.tolist() == [[20, 30], [50, 10]]
    assert find_peaks(q, mask=np.zeros_like(q, bool)).shape == (0, 2)
    theta = 0.4
    maps = PredictedMaps(quality=q, angle_rad=np.full_like(q, theta), angle_confidence=np.ones_like(q), width_px=np.full_like(q, 40.0),
                         class_id=np.full(q.shape, 5), object_class_id=np.full(q.shape, 5),
                         class_probability=np.ones_like(q))
    best = decode_grasps(maps, max_grasps=1)[0]
    assert best.center_uv_px == (30.0, 20.0) and best.theta_rad == pytest.approx(theta)
    assert best.width_px == pytest.approx(40.0) and best.category == 5 and best.quality == pytest.approx(0.9)


def test_angle_confidence_ranking_demotes_a_peak_whose_angle_is_a_guess():
    q = np.zeros((64, 64), np.float32)
    q[20, 20], q[40, 40] = 0.9, 0.8
    confidence = np.ones_like(q)
    confidence[20, 20] = 0.01  # the best quality peak: the angle head averages contradicting angles there
    maps = PredictedMaps(quality=q, angle_rad=np.zeros_like(q), angle_confidence=confidence,
                         width_px=np.full_like(q, 20.0), class_id=np.ones(q.shape, int),
                         object_class_id=np.ones(q.shape, int), class_probability=np.ones_like(q))
    by_quality = decode_grasps(maps, max_grasps=2, ranking="quality")
    by_confidence = decode_grasps(maps, max_grasps=2, ranking="angle_confidence")
    assert [g.center_uv_px for g in by_quality] == [(20.0, 20.0), (40.0, 40.0)]
    assert [g.center_uv_px for g in by_confidence] == [(40.0, 40.0), (20.0, 20.0)]
    # 0.9 * 0.01 ** 0.2 = 0.36 < 0.8; each rectangle keeps the quality map's value.
    assert by_confidence[1].quality == pytest.approx(0.9)
    # One candidate only: the ranking still searches the best CANDIDATE_PEAKS peaks.
    assert decode_grasps(maps, max_grasps=1, ranking="angle_confidence")[0].center_uv_px == (40.0, 40.0)
    with pytest.raises(ValueError, match="ranking"):
        decode_grasps(maps, ranking="best")


def test_postprocess_recovers_angle_and_width_from_raw_maps():
    s = 64
    raw = {"quality": np.zeros((1, s, s), np.float32), "cos2": np.full((1, s, s), math.cos(2 * -0.7), np.float32),
           "sin2": np.full((1, s, s), math.sin(2 * -0.7), np.float32),
           "width": np.full((1, s, s), float(width_to_map(60.0)), np.float32),
           "class_logits": np.zeros((14, s, s), np.float32)}
    raw["quality"][0, 28:36, 28:36] = 1.0
    raw["class_logits"][7] = 3.0
    maps = postprocess(raw)
    g = decode_grasps(maps, max_grasps=1)[0]
    assert abs(g.u_px - 31.5) <= 1 and abs(g.v_px - 31.5) <= 1
    assert g.theta_rad == pytest.approx(-0.7, abs=1e-5) and g.width_px == pytest.approx(60.0, rel=1e-4)
    assert g.category == 7
    assert float(maps.angle_confidence[31, 31]) == pytest.approx(1.0, abs=1e-5)


@pytest.mark.parametrize("overlap", ["later", "narrowest"])
def test_the_training_targets_decoded_as_network_output_score_as_right(tiny_dataset, overlap):
    """The maps a network is trained to draw, read out by the evaluator's decoding, give right top-1 grasps and
    classes: the maps, the decoding and the rectangle metric agree on their conventions. (Transposed maps or a
    doubled opening fail here; a wrong angle often does not, since round objects are labelled at every angle.)"""
    dataset = GraspDataset(list(LazySamples(tiny_dataset)), train=False, label_overlap=overlap)
    scored = {r: [] for r in RANKINGS}
    for i in range(len(dataset)):
        item = dataset[i]
        truths = in_crop(item["rectangles"], dataset.out_px)
        if not truths:
            continue
        t = {k: v.numpy() for k, v in item["targets"].items()}
        class_id = np.where(t["class_id"] == IGNORE_CLASS, BACKGROUND_CLASS, t["class_id"])
        logits = 10.0 * np.eye(NUM_CLASSES, dtype=np.float32)[class_id].transpose(2, 0, 1)
        maps = postprocess({"quality": t["quality"], "cos2": t["cos2"], "sin2": t["sin2"], "width": t["width"],
                            "class_logits": logits})
        for ranking in RANKINGS:
            top = decode_grasps(maps, max_grasps=1, ranking=ranking)
            scored[ranking].append(score_image(top[0] if top else None, truths))
    for ranking, results in scored.items():
        assert len(results) >= 6
        assert sum(grasp_ok for grasp_ok, _ in results) >= len(results) - 1, ranking
        assert all(class_ok is not False for _, class_ok in results), ranking


def test_median_depth_ignores_missing_pixels():
    d = np.full((20, 20), 0.7, np.float32)
    d[8:12, 8:12] = 0.0
    d[10, 10] = np.nan
    assert median_depth_m(d, 10, 10) == pytest.approx(0.7)
    assert median_depth_m(np.zeros((5, 5), np.float32), 2, 2) is None


def test_fast_path_matches_fp32_on_random_input():
    torch.manual_seed(1)
    model = build_model(ModelConfig("cegrnet"))
    model.eval()
    x = torch.randn(1, 4, 96, 96)
    fp32 = GraspNetwork(model, ModelConfig("cegrnet"), precision="fp32").forward(x)
    fast = GraspNetwork(model, ModelConfig("cegrnet"), precision="fast").forward(x)
    assert fast["quality"].dtype == np.float32
    scale = np.abs(fp32["quality"]).max() + 1e-6
    assert np.abs(fast["quality"] - fp32["quality"]).max() < 0.1 * scale
    with pytest.raises(ValueError, match="precision"):
        fast_path.resolve_precision("fp16")


#: The tests of the training machinery train a network this many channels wide (`--channels`): about ten times
#: faster than the paper's 32 on a CPU, and the same code. The twenty-step test trains the paper's width.
NARROW_CHANNELS = 8


def _train(tiny_dataset, out, steps, seed=0, extra=(), channels=NARROW_CHANNELS):
    return train.main(["--model", "cegrnet", "--data", str(tiny_dataset), "--out", str(out), "--steps", str(steps),
                       "--batch-size", "2", "--val-every", str(steps), "--seed", str(seed), "--workers", "0",
                       "--channels", str(channels), "--quiet", *extra])


def test_twenty_training_steps_lower_the_loss(tiny_dataset, tmp_path):
    assert _train(tiny_dataset, tmp_path / "run", 20, channels=ModelConfig().channels) == 0
    history = json.loads((tmp_path / "run" / "history.json").read_text())
    losses = [h["loss"] for h in history]
    assert len(losses) == 20
    assert np.mean(losses[-5:]) < 0.7 * np.mean(losses[:5])
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["steps"] == 20 and metrics["best"]["images"] >= 1
    assert (tmp_path / "run" / "training_curves.png").stat().st_size > 10_000
    assert "python -m perception.train" in (tmp_path / "run" / "MODEL_CARD.md").read_text()


def test_same_seed_same_weights_and_resume_continues_exactly(tiny_dataset, tmp_path):
    assert _train(tiny_dataset, tmp_path / "a", 4) == 0
    assert _train(tiny_dataset, tmp_path / "b", 4) == 0
    assert _train(tiny_dataset, tmp_path / "c", 4, seed=1) == 0
    # Resume: 2 steps, then continue to 4 from last.pt.
    assert _train(tiny_dataset, tmp_path / "r", 2) == 0
    assert _train(tiny_dataset, tmp_path / "r", 4, extra=("--resume",)) == 0
    a, b, c, r = (torch.load(tmp_path / d / "last.pt", weights_only=True)["state_dict"] for d in "abcr")
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert all(torch.equal(a[k], r[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)
    # An existing run is not overwritten silently.
    assert _train(tiny_dataset, tmp_path / "a", 4) == 2


def test_the_network_width_is_kept_in_the_weights_and_the_card_and_resume_needs_it(tiny_dataset, tmp_path, capsys):
    assert _train(tiny_dataset, tmp_path / "n", 1) == 0
    model, config, _ = load_weights(tmp_path / "n" / "best.pt")
    assert config.channels == NARROW_CHANNELS
    assert count_parameters(model) < count_parameters(build_model(ModelConfig("cegrnet"))) / 10
    assert json.loads((tmp_path / "n" / "metrics.json").read_text())["channels"] == NARROW_CHANNELS
    assert f"`cegrnet`, {NARROW_CHANNELS} channels wide" in (tmp_path / "n" / "MODEL_CARD.md").read_text()
    assert _train(tiny_dataset, tmp_path / "n", 2, extra=("--resume",), channels=32) == 2
    assert f"a run {NARROW_CHANNELS} channels wide, not --channels 32" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        _train(tiny_dataset, tmp_path / "z", 1, channels=0)


def test_init_starts_a_new_run_from_given_weights(tiny_dataset, tmp_path, capsys):
    assert _train(tiny_dataset, tmp_path / "a", 2) == 0
    start = tmp_path / "a" / "best.pt"
    assert _train(tiny_dataset, tmp_path / "f", 1, seed=5, extra=("--init", str(start), "--lr", "1e-12",
                                                                  "--label-overlap", "narrowest",
                                                                  "--angle-target", "nearest")) == 0
    assert _train(tiny_dataset, tmp_path / "s", 1, seed=5, extra=("--lr", "1e-12")) == 0
    given = torch.load(start, weights_only=True)["state_dict"]
    tuned, seeded = (torch.load(tmp_path / d / "last.pt", weights_only=True)["state_dict"] for d in "fs")
    learned = [k for k in given if "running" not in k and "num_batches" not in k]  # BN statistics move in training
    assert all(torch.allclose(given[k], tuned[k], atol=1e-6) for k in learned)
    assert not all(torch.allclose(given[k], seeded[k], atol=1e-6) for k in learned)
    stage = json.loads((tmp_path / "f" / "metrics.json").read_text())["stages"][0]
    assert stage["init"] == str(start) and stage["label_overlap"] == "narrowest"
    assert stage["angle_target"] == "nearest"
    assert f"`{start}` (`--init`" in (tmp_path / "f" / "MODEL_CARD.md").read_text()
    # Weights of another architecture, or --init with --resume: clear errors.
    other = tmp_path / "g.pt"
    save_weights(other, build_model(ModelConfig("grconvnet")), ModelConfig("grconvnet"))
    assert _train(tiny_dataset, tmp_path / "x", 1, extra=("--init", str(other))) == 2
    assert "holds a 'grconvnet' network" in capsys.readouterr().err
    assert _train(tiny_dataset, tmp_path / "w", 1, extra=("--init", str(start)), channels=16) == 2
    assert f"holds a network {NARROW_CHANNELS} channels wide, not --channels 16" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        _train(tiny_dataset, tmp_path / "f", 2, extra=("--init", str(start), "--resume"))


def test_train_only_changes_the_named_heads_and_nothing_else(tiny_dataset, tmp_path):
    assert _train(tiny_dataset, tmp_path / "a", 2) == 0
    start = tmp_path / "a" / "best.pt"
    assert _train(tiny_dataset, tmp_path / "h", 3, extra=("--init", str(start), "--train-only", "width", "cos2",
                                                          "--width-background-weight", "0")) == 0
    given = torch.load(start, weights_only=True)["state_dict"]
    tuned = torch.load(tmp_path / "h" / "last.pt", weights_only=True)["state_dict"]
    named = [k for k in given if k.startswith(("decoder.heads.width.", "decoder.heads.cos2."))]
    assert len(named) == 4 and all(not torch.equal(given[k], tuned[k]) for k in named)
    assert all(torch.equal(given[k], tuned[k]) for k in given if k not in named)   # BN statistics too
    stage = json.loads((tmp_path / "h" / "metrics.json").read_text())["stages"][0]
    assert stage["train_only"] == ["width", "cos2"] and stage["loss_weights"]["width_background"] == 0.0
    with pytest.raises(SystemExit):   # nothing to start from
        _train(tiny_dataset, tmp_path / "n", 2, extra=("--train-only", "width"))


def test_the_ungraspable_term_reaches_training_from_the_cell_instance_masks(tiny_dataset, tmp_path):
    from perception.formats.autodetect import LazySamples
    masks = [s.ungraspable_mask for s in LazySamples(tiny_dataset)]
    assert all(m is not None for m in masks) and sum(int(m.sum()) for m in masks) > 0, "no object without labels"
    assert _train(tiny_dataset, tmp_path / "u", 2, extra=("--ungraspable-weight", "2")) == 0
    history = json.loads((tmp_path / "u" / "history.json").read_text())
    assert all("ungraspable_quality" in h for h in history)
    stage = json.loads((tmp_path / "u" / "metrics.json").read_text())["stages"][0]
    assert stage["loss_weights"]["ungraspable_quality"] == 2.0
    with pytest.raises(SystemExit):
        _train(tiny_dataset, tmp_path / "n", 2, extra=("--ungraspable-weight", "-1"))


def test_the_top1_term_reaches_training_and_its_record(tiny_dataset, tmp_path):
    assert _train(tiny_dataset, tmp_path / "t", 2, extra=("--top1-weight", "0.05", "--top1-temperature", "0.1")) == 0
    history = json.loads((tmp_path / "t" / "history.json").read_text())
    assert all(h["top1"] > 0 for h in history)
    stage = json.loads((tmp_path / "t" / "metrics.json").read_text())["stages"][0]
    assert stage["loss_weights"]["top1"] == 0.05 and stage["loss_weights"]["top1_temperature"] == 0.1
    for bad in (("--top1-weight", "-1"), ("--top1-temperature", "0")):
        with pytest.raises(SystemExit):
            _train(tiny_dataset, tmp_path / "n", 2, extra=bad)


def test_evaluate_writes_the_json_the_issue_names(tiny_dataset, tmp_path, capsys):
    torch.manual_seed(0)
    weights = tmp_path / "w.pt"
    narrow = ModelConfig("grconvnet", channels=NARROW_CHANNELS)
    save_weights(weights, build_model(narrow), narrow)
    torch.manual_seed(1)
    other = tmp_path / "other.pt"
    save_weights(other, build_model(narrow), narrow)
    out = tmp_path / "eval.json"
    assert evaluate.main(["--weights", str(weights), str(other), "--data", str(tiny_dataset), "--split", "all",
                          "--json", str(out), "--timing-images", "2", "--quiet"]) == 0
    results = json.loads(out.read_text())["results"]
    assert len(results) == 2
    for key in ("weights", "split", "images", "grasp_accuracy", "class_accuracy", "ms_median"):
        assert key in results[0]
    assert results[0]["split"] == "all" and results[0]["images"] >= 1
    assert results[0]["ranking"] == "angle_confidence"  # the default
    wrong = round(results[0]["images"] * (1 - results[0]["grasp_accuracy"]))
    assert sum(results[0]["misses"].values()) == wrong
    assert 0 <= results[0]["right_off_unlabelled_objects"] <= results[0]["wrong_on_unlabelled_objects"] <= wrong
    by_clutter = results[0]["by_clutter"]                # the tiny dataset's scenes mix the cell's clutter levels
    assert set(by_clutter) <= {"isolated", "touching", "overlapping"}
    assert sum(c["images"] for c in by_clutter.values()) == results[0]["images"]
    assert round(sum(c["images"] * c["grasp_accuracy"] for c in by_clutter.values())) == results[0]["images"] - wrong
    low, high = results[0]["grasp_accuracy_interval"]
    assert 0.0 <= low <= results[0]["grasp_accuracy"] <= high <= 1.0
    paired = json.loads(out.read_text())["paired"]                 # the second file against the first
    assert len(paired) == 1 and paired[0]["first"] == str(other) and paired[0]["images"] == results[0]["images"]
    a, b = results[1]["per_image"], results[0]["per_image"]
    assert paired[0]["only_first"] == sum(a[k] and not b[k] for k in a)
    assert paired[0]["only_second"] == sum(b[k] and not a[k] for k in a)
    assert 0.0 < paired[0]["p_value"] <= 1.0
    printed = capsys.readouterr().out
    assert "grasp acc" in printed and "wrong top-1 grasps" in printed and "sign test" in printed
    assert evaluate.main(["--weights", str(tmp_path / "missing.pt"), "--data", str(tiny_dataset)]) == 2
    assert "no such weights file" in capsys.readouterr().err
    # --split train scores training images (to tell underfitting from overfitting), none of the test images.
    scored = {}
    for split in ("train", "image"):
        assert evaluate.main(["--weights", str(weights), "--data", str(tiny_dataset), "--split", split, "--json",
                              str(out), "--timing-images", "1", "--max-images", "4", "--quiet"]) == 0
        scored[split] = set(json.loads(out.read_text())["results"][0]["per_image"])
    assert scored["train"] and scored["image"] and not scored["train"] & scored["image"]
    # Several datasets are scored as one pool, each image id prefixed by its dataset; none may be named twice.
    copy = tmp_path / "copy"
    shutil.copytree(tiny_dataset, copy)
    assert evaluate.main(["--weights", str(weights), "--data", str(tiny_dataset), str(copy), "--split", "all", "--json",
                          str(out), "--timing-images", "1", "--quiet"]) == 0
    pooled = json.loads(out.read_text())
    assert pooled["data"] == [str(tiny_dataset), str(copy)] and pooled["results"][0]["images"] == 2 * results[0]["images"]
    assert {k.rsplit("/", 1)[0] for k in pooled["results"][0]["per_image"]} == {str(tiny_dataset), str(copy)}
    with pytest.raises(SystemExit):
        evaluate.main(["--weights", str(weights), "--data", str(copy), str(copy)])


def test_cosine_decay_lowers_the_learning_rate_to_a_hundredth(tiny_dataset, tmp_path):
    assert _train(tiny_dataset, tmp_path / "cos", 5, extra=("--cosine-decay",)) == 0
    lrs = [h["lr"] for h in json.loads((tmp_path / "cos" / "history.json").read_text())]
    assert lrs[0] == pytest.approx(1e-3) and all(a > b for a, b in zip(lrs, lrs[1:]))
    assert lrs[-1] == pytest.approx(1e-5 + (1e-3 - 1e-5) * 0.5 * (1 + math.cos(math.pi * 4 / 5)))
    stages = json.loads((tmp_path / "cos" / "metrics.json").read_text())["stages"]
    assert len(stages) == 1 and stages[0]["cosine_decay"] is True


def test_a_resumed_stage_can_add_extra_training_data_and_the_card_names_it(tiny_dataset, tmp_path):
    extra = tmp_path / "extra"
    run(DatasetConfig(out=str(extra), scenes=4, seed=12, width_px=320, height_px=240), progress=False)
    assert _train(tiny_dataset, tmp_path / "r", 2) == 0
    assert _train(tiny_dataset, tmp_path / "r", 4, extra=("--resume", "--extra-train", str(extra))) == 0
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    first, second = metrics["stages"]
    assert first["extra_train"] == [] and [e["data"] for e in second["extra_train"]] == [str(extra)]
    assert second["training_images"] == first["training_images"] + 4
    card = (tmp_path / "r" / "MODEL_CARD.md").read_text()
    assert f"python -m perception.make_dataset --out {extra} --scenes 4 --seed 12" in card
    assert "--extra-train" in card
    # The dataset itself is not extra data: a clear error, no traceback.
    assert _train(tiny_dataset, tmp_path / "x", 2, extra=("--extra-train", str(tiny_dataset))) == 2


def test_training_images_read_from_disk_give_the_same_weights_as_images_held_in_memory(tiny_dataset, tmp_path):
    extra = tmp_path / "extra"
    run(DatasetConfig(out=str(extra), scenes=2, seed=13, width_px=320, height_px=240), progress=False)
    both = ("--extra-train", str(extra))
    assert _train(tiny_dataset, tmp_path / "memory", 3, extra=both) == 0
    assert _train(tiny_dataset, tmp_path / "disk", 3, extra=(*both, "--samples-on-disk")) == 0
    assert _train(tiny_dataset, tmp_path / "no_extra", 3, extra=("--samples-on-disk",)) == 0
    memory, disk, no_extra = (torch.load(tmp_path / d / "last.pt", weights_only=True)["state_dict"]
                              for d in ("memory", "disk", "no_extra"))
    assert all(torch.equal(memory[k], disk[k]) for k in memory)
    assert not all(torch.equal(memory[k], no_extra[k]) for k in memory)  # the extra scenes are trained on


def test_val_data_validates_on_other_held_out_datasets_and_refuses_training_data(tiny_dataset, tmp_path):
    held_out, extra = tmp_path / "held_out", tmp_path / "extra"
    run(DatasetConfig(out=str(held_out), scenes=3, seed=14, width_px=320, height_px=240), progress=False)
    run(DatasetConfig(out=str(extra), scenes=2, seed=15, width_px=320, height_px=240), progress=False)
    assert _train(tiny_dataset, tmp_path / "v", 2, extra=("--val-data", str(held_out), "--samples-on-disk")) == 0
    metrics = json.loads((tmp_path / "v" / "metrics.json").read_text())
    assert metrics["val_data"] == [str(held_out)] and metrics["validation_images"] == 3
    assert metrics["best"]["images"] <= 3
    # --data itself, an --extra-train set, or a set of --extra-train's seed: a clear error, no traceback.
    assert _train(tiny_dataset, tmp_path / "d", 2, extra=("--val-data", str(tiny_dataset))) == 2
    assert _train(tiny_dataset, tmp_path / "e", 2, extra=("--extra-train", str(extra), "--val-data", str(extra))) == 2
    same_seed = tmp_path / "same_seed"
    run(DatasetConfig(out=str(same_seed), scenes=1, seed=15, width_px=320, height_px=240), progress=False)
    assert _train(tiny_dataset, tmp_path / "s", 2, extra=("--extra-train", str(extra), "--val-data", str(same_seed))) == 2


def test_a_stopped_stage_is_reproduced_by_its_command():
    from perception.train import stage_command

    constant = {"command": "python -m perception.train --steps 3000 --resume", "ended_at_step": 1750}
    assert stage_command(constant) == "python -m perception.train --steps 1750 --resume"
    # A cosine schedule is set by --steps: the same command, stopped at the step it ended.
    cosine = {**constant, "cosine_decay": True}
    assert stage_command(cosine) == "python -m perception.train --steps 3000 --resume  # stopped at step 1750"
    assert stage_command({"command": "python -m perception.train --steps 3000"}) == "python -m perception.train --steps 3000"
    # A stage that ran to its end and was then resumed is its command as it was.
    done = {"command": "python -m perception.train --steps 3000 --cosine-decay", "ended_at_step": 3000, "cosine_decay": True}
    assert stage_command(done) == done["command"]


def test_auto_precision_needs_bf16_in_hardware():
    avx512_only = "processor\t: 0\nflags\t\t: fpu sse2 avx avx2 avx512f avx512bw avx512vl\n"
    sapphire = "processor\t: 0\nflags\t\t: fpu avx2 avx512f avx512_bf16 amx_bf16 amx_tile\n"
    arm = "processor\t: 0\nFeatures\t: fp asimd sve bf16 i8mm\n"
    assert not fast_path.bf16_supported(avx512_only)  # oneDNN would emulate bf16 there: slower than fp32
    assert fast_path.bf16_supported(sapphire)
    assert fast_path.bf16_supported(arm)
    assert not fast_path.bf16_supported("")


FAULTS_PER_PASS = """
import resource, sys, torch
from perception import fast_path
kept = fast_path.keep_freed_memory() if sys.argv[1] == "keep" else False
conv = torch.nn.Conv2d(4, 32, 3, padding=1)
x = torch.rand(1, 4, 224, 224)
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
with torch.inference_mode():
    for _ in range(3):
        torch.relu(conv(x)).sum()
    before = faults()
    for _ in range(10):
        torch.relu(conv(x)).sum()  # 6.4 MB of output a pass, freed at once
print(kept, (faults() - before) / 10)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc")
def test_keeping_freed_memory_stops_the_page_faults_of_each_pass():
    runs = {}
    for mode in ("default", "keep"):
        out = subprocess.run([sys.executable, "-c", FAULTS_PER_PASS, mode], capture_output=True, text=True, check=True,
                             cwd=Path(__file__).parents[2]).stdout.split()
        runs[mode] = (out[0] == "True", float(out[1]))
    assert runs["keep"][0] and not runs["default"][0]
    assert runs["default"][1] > 1000  # the output's pages, faulted in again every pass
    assert runs["keep"][1] < 50
    assert fast_path.keep_freed_memory() and fast_path.keep_freed_memory()  # idempotent


def test_the_fp32_path_in_channels_last_computes_what_plain_fp32_does():
    torch.manual_seed(2)
    model = build_model(ModelConfig("cegrnet")).eval()
    x = torch.randn(1, 4, 96, 96)
    with torch.inference_mode():
        plain = model(x.contiguous())["quality"].numpy().copy()
    fp32 = GraspNetwork(model, ModelConfig("cegrnet"), precision="fp32").forward(x)["quality"]
    np.testing.assert_allclose(fp32, plain, rtol=1e-4, atol=1e-5)


def test_devices_resolve_or_are_refused_clearly():
    assert fast_path.resolve_device("cpu") == torch.device("cpu")
    assert fast_path.resolve_device(torch.device("cpu")) == torch.device("cpu")
    assert fast_path.resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(ValueError, match="device must be"):
        fast_path.resolve_device("gpu")
    if not torch.cuda.is_available():
        with pytest.raises(RuntimeError, match="no CUDA GPU"):
            fast_path.resolve_device("cuda")
        assert fast_path.resolve_precision("auto", "cpu") == ("fast" if fast_path.bf16_supported() else "fp32")


def test_training_on_a_device_that_is_not_there_is_a_usage_error(tiny_dataset, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        _train(tiny_dataset, tmp_path / "run", 2, extra=("--device", "tpu"))
    assert exit_info.value.code == 2 and "--device" in capsys.readouterr().err


@pytest.mark.parametrize("module, args, message", [
    ("train", ["--model", "cegrnet", "--out", "x", "--seed", "-1"], "--seed must be >= 0"),
    ("train", ["--model", "cegrnet", "--out", "x", "--split-seed", "-2"], "--split-seed must be >= 0"),
    ("train", ["--model", "cegrnet", "--out", "x", "--sparsity", "-1"], "--sparsity must be >= 0"),
    ("train", ["--model", "cegrnet", "--out", "x", "--class-weight", "-1"], "--class-weight must be >= 0"),
    ("train_detector", ["--out", "x", "--seed", "-1"], "--seed must be >= 0"),
    ("train_detector", ["--out", "x", "--lr", "0"], "--lr must be > 0"),
    ("train_detector", ["--out", "x", "--ema-decay", "1"], "--ema-decay must be in [0, 1)"),
    ("evaluate", ["--weights", "x.pt", "--split", "all", "--split-seed", "-1"], "--split-seed must be >= 0"),
    ("evaluate_detector", ["--split", "all", "--split-seed", "-1"], "--split-seed must be >= 0"),
])
def test_a_negative_seed_or_a_meaningless_number_is_a_usage_error(tmp_path, capsys, module, args, message):
    import importlib

    with pytest.raises(SystemExit) as exit_info:
        importlib.import_module(f"perception.{module}").main(["--data", str(tmp_path), *args])
    assert exit_info.value.code == 2 and message in capsys.readouterr().err


def test_the_training_benchmark_times_loading_and_a_step_and_estimates_a_run(tiny_dataset, tmp_path, capsys):
    from perception import benchmark_training

    out = tmp_path / "bench.json"
    assert benchmark_training.main(["--data", str(tiny_dataset), "--batch-size", "2", "--items", "2", "--repeats", "1",
                                    "--steps", "100", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["loader"]["ms_median"] > 0 and result["precisions"]["fp32"]["s_median"] > 0
    fp32 = result["precisions"]["fp32"]
    per_step_s = max(fp32["s_median"], 2 * result["loader"]["ms_mean"] / 1e3)
    assert fp32["estimated_run_min"] == pytest.approx(100 * per_step_s / 60)
    assert result["fft_convolution"]["fp32"]["s_median"] > 0
    assert "s per step of 2" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        benchmark_training.main(["--data", str(tiny_dataset), "--device", "tpu"])


def test_the_lent_gpu_script_is_valid_bash_and_stops_before_training_when_the_budget_is_spent(tiny_dataset, tmp_path):
    script = Path(__file__).resolve().parents[2] / "perception" / "train_on_lent_gpu.sh"
    assert subprocess.run(["bash", "-n", str(script)]).returncode == 0
    env = {**os.environ, "OUT": str(tmp_path / "out"), "DATA": str(tiny_dataset), "DEVICE": "cpu", "BUDGET_S": "1",
           "PYTHON": sys.executable, "WHEELS": str(tmp_path / "no_wheels")}
    done = subprocess.run(["bash", str(script)], env=env, capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    log = (tmp_path / "out" / "log.txt").read_text()
    assert f"dataset {tiny_dataset} ready" in log and "no training" in log
    assert not (tmp_path / "out" / "cegrnet.pt").exists()


def test_evaluate_with_test_time_views_records_them(tiny_dataset, tmp_path, capsys):
    torch.manual_seed(0)
    weights = tmp_path / "w.pt"
    narrow = ModelConfig("grconvnet", channels=NARROW_CHANNELS)
    save_weights(weights, build_model(narrow), narrow)
    out = tmp_path / "eval.json"
    assert evaluate.main(["--weights", str(weights), "--data", str(tiny_dataset), "--split", "all", "--views", "2",
                          "--max-images", "2", "--json", str(out), "--timing-images", "1", "--quiet"]) == 0
    assert json.loads(out.read_text())["results"][0]["views"] == 2
    with pytest.raises(SystemExit):
        evaluate.main(["--weights", str(weights), "--data", str(tiny_dataset), "--views", "3"])
    assert "invalid choice" in capsys.readouterr().err


def test_evaluate_with_the_paper_quality_ranking_records_it(tiny_dataset, tmp_path):
    torch.manual_seed(0)
    weights = tmp_path / "w.pt"
    narrow = ModelConfig("grconvnet", channels=NARROW_CHANNELS)
    save_weights(weights, build_model(narrow), narrow)
    out = tmp_path / "eval.json"
    assert evaluate.main(["--weights", str(weights), "--data", str(tiny_dataset), "--split", "all", "--ranking",
                          "quality", "--max-images", "2", "--json", str(out), "--timing-images", "1",
                          "--quiet"]) == 0
    assert json.loads(out.read_text())["results"][0]["ranking"] == "quality"


def test_clutter_repeat_shows_a_levels_scenes_n_times_per_epoch_each_copy_augmented_anew(tiny_dataset, tmp_path):
    from perception.experiment_data import RepeatedSamples, dataset_parts

    samples, parts = dataset_parts(tiny_dataset)
    levels = samples.clutter_levels()
    train_levels = [levels[i] for i in parts["train"]]
    level = max(set(train_levels), key=train_levels.count)
    assert _train(tiny_dataset, tmp_path / "r", 1, extra=("--clutter-repeat", f"{level}=3")) == 0
    stage = json.loads((tmp_path / "r" / "metrics.json").read_text())["stages"][0]
    assert stage["clutter_repeat"] == {level: 3}
    assert stage["training_images"] == len(train_levels) + 2 * train_levels.count(level)
    # The copies of one scene are the same scene, each with its own augmentation.
    first = train_levels.index(level)
    repeated = RepeatedSamples([samples[i] for i in parts["train"]], [3 if lv == level else 1 for lv in train_levels])
    dataset = GraspDataset(repeated, train=True, seed=0)
    assert repeated[first] is repeated[first + 1] is repeated[first + 2]
    assert dataset.augmentation_for(first) != dataset.augmentation_for(first + 1)
    # A level no training scene has, and malformed counts, are refused clearly.
    assert _train(tiny_dataset, tmp_path / "x", 1, extra=("--clutter-repeat", "piled=2")) == 2
    for bad in (("touching=0",), ("touching",), ("touching=2", "touching=3")):
        with pytest.raises(SystemExit):
            _train(tiny_dataset, tmp_path / "y", 1, extra=("--clutter-repeat", *bad))
