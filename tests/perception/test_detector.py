"""The YOLOv5-style detector: geometry of its outputs, boxes / NMS / AP facts, training, weight files.

Small configurations (width 0.125, 64-96 px inputs) keep every test on the CPU well under a second or two.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from perception.algorithm2 import Detection
from perception.detection.boxes import batched_nms, box_iou, ciou, nms
from perception.detection.config import STRIDES, DetectorConfig
from perception.detection.dataset import Augmentation, SceneBoxes, SceneCache, make_batch
from perception.detection.detector import Detector
from perception.detection.letterbox import Letterbox, resize_to_input
from perception.detection.loss import DetectionLoss
from perception.detection.metrics import ImageDetections, ImageTruth, average_precision, detection_metrics
from perception.detection.model import YoloDetector, fuse_batchnorm
from perception.detection.weights import load_detector, save_detector
from perception.weights_io import FORMAT as GRASP_FORMAT
from perception.weights_io import WeightsError

NAMES = ("red", "green", "blue")
ANCHORS = (((8.0, 8.0), (12.0, 12.0), (16.0, 10.0)), ((20.0, 20.0), (24.0, 16.0), (16.0, 24.0)),
           ((32.0, 32.0), (40.0, 28.0), (28.0, 40.0)))


@pytest.fixture(autouse=True)
def one_thread():
    """One torch thread: these tiny models gain nothing from more, and a busy machine makes threads wait."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def tiny_config(**kw) -> DetectorConfig:
    base = dict(num_classes=3, width=0.125, depth=0.33, input_width_px=64, input_height_px=64, anchors_px=ANCHORS,
                category_names=NAMES, min_visible_px=0)
    base.update(kw)
    return DetectorConfig(**base)


def synthetic_cache(n: int = 4, side: int = 64, seed: int = 0) -> SceneCache:
    """Grey images with one or two solid squares of class colours (red 0, green 1, blue 2)."""
    rng = np.random.default_rng(seed)
    images, boxes, classes, ignore, lbs, names, gts = [], [], [], [], [], [], []
    colours = np.array([[220, 30, 30], [30, 220, 30], [30, 30, 220]], dtype=np.uint8)
    for i in range(n):
        img = np.full((side, side, 3), 114, dtype=np.uint8)
        bx, cl = [], []
        for _ in range(int(rng.integers(1, 3))):
            s = int(rng.integers(10, 24))
            x0, y0 = (int(v) for v in rng.integers(0, side - s, size=2))
            c = int(rng.integers(0, 3))
            img[y0:y0 + s, x0:x0 + s] = colours[c]
            bx.append([x0, y0, x0 + s, y0 + s])
            cl.append(c)
        images.append(img)
        b = np.array(bx, dtype=np.float32)
        boxes.append(b)
        classes.append(np.array(cl, dtype=np.int64))
        ignore.append(np.zeros((0, 4), dtype=np.float32))
        lbs.append(Letterbox.fit(side, side, side, side))
        names.append(f"synthetic_{i}")
        inclusive = b.copy()
        inclusive[:, 2:] -= 1
        gts.append(SceneBoxes(inclusive, np.array(cl) + 1, np.full(len(cl), 10_000)))
    return SceneCache(np.stack(images), boxes, classes, ignore, lbs, names, gts)


def train_steps(cache: SceneCache, steps: int, *, seed: int = 0, augment: bool = False) -> tuple[YoloDetector, list[float]]:
    torch.manual_seed(seed)
    cfg = tiny_config()
    model = YoloDetector(cfg)
    loss_fn = DetectionLoss(model.anchors_px, STRIDES, cfg.num_classes, (64, 64))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    rng = np.random.default_rng(seed)
    losses = []
    for _ in range(steps):
        imgs, targets, ignores = make_batch(cache, list(range(len(cache))), rng if augment else None,
                                            Augmentation() if augment else None)
        loss, _ = loss_fn(model(imgs), targets, ignores)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    return model, losses


def test_heads_have_one_cell_per_8_16_32_input_pixels():
    model = YoloDetector(tiny_config()).eval()
    maps = model(torch.rand(2, 3, 64, 96))
    assert [tuple(m.shape) for m in maps] == [(2, 3, 8, 12, 8), (2, 3, 4, 6, 8), (2, 3, 2, 3, 8)]
    decoded = model.decode(maps)
    assert decoded.shape == (2, 3 * (96 + 24 + 6), 8)
    assert torch.all((decoded[..., 4:] >= 0) & (decoded[..., 4:] <= 1))


def test_input_not_a_multiple_of_32_is_refused():
    with pytest.raises(ValueError, match="multiples of 32"):
        YoloDetector(tiny_config())(torch.rand(1, 3, 60, 64))


def test_default_detector_is_small():
    n = sum(p.numel() for p in YoloDetector(DetectorConfig()).parameters())
    assert 1_000_000 < n < 2_000_000


def test_fused_batchnorm_gives_the_same_outputs():
    model = YoloDetector(tiny_config()).eval()
    with torch.no_grad():
        for m in model.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.5, 0.5)
                m.running_var.uniform_(0.5, 2.0)
        x = torch.rand(1, 3, 64, 64)
        a = model.decode(model(x))
        b = model.decode(fuse_batchnorm(model)(x))
    assert torch.allclose(a, b, atol=1e-4)


def test_iou_of_squares_shifted_by_half_a_side_is_one_third():
    a = torch.tensor([[0.0, 0.0, 2.0, 2.0]])
    b = torch.tensor([[1.0, 0.0, 3.0, 2.0], [5.0, 5.0, 6.0, 6.0], [0.0, 0.0, 2.0, 2.0]])
    assert torch.allclose(box_iou(a, b), torch.tensor([[1 / 3, 0.0, 1.0]]))


def test_ciou_is_one_for_identical_boxes_and_penalises_centre_distance():
    t = torch.tensor([[10.0, 10.0, 4.0, 6.0]])
    assert torch.allclose(ciou(t, t), torch.ones(1), atol=1e-5)
    far = torch.tensor([[30.0, 10.0, 4.0, 6.0]])  # disjoint: IoU 0, CIoU negative
    assert ciou(far, t).item() < 0


def test_nms_keeps_the_best_of_overlapping_boxes_and_separate_ones():
    boxes = torch.tensor([[0.0, 0.0, 10.0, 10.0], [1.0, 0.0, 11.0, 10.0], [50.0, 50.0, 60.0, 60.0],
                          [0.0, 0.0, 10.0, 9.0]])
    scores = torch.tensor([0.6, 0.9, 0.5, 0.3])
    assert nms(boxes, scores, 0.5).tolist() == [1, 2]
    assert nms(boxes, scores, 0.95).tolist() == [1, 0, 2, 3]
    # the same overlapping pair in two classes: both survive
    assert sorted(batched_nms(boxes[:2], scores[:2], torch.tensor([0, 1]), 0.5).tolist()) == [0, 1]
    assert nms(torch.zeros(0, 4), torch.zeros(0), 0.5).numel() == 0


def test_ap_of_perfect_predictions_is_one_and_of_none_is_zero():
    gt = [ImageTruth(np.array([[0, 0, 9, 9], [20, 20, 39, 29]], float), np.array([1, 2]))]
    perfect = [ImageDetections(gt[0].boxes_xyxy_px.copy(), np.array([1, 2]), np.array([0.9, 0.8]))]
    m = detection_metrics(perfect, gt, num_classes=3)
    assert m["mean"]["map50"] == pytest.approx(1.0)
    assert m["mean"]["map50_95"] == pytest.approx(1.0)
    assert m["classes"][2]["n_gt"] == 0 and np.isnan(m["classes"][2]["ap50"])  # no ground truth: not averaged
    none = [ImageDetections(np.zeros((0, 4)), np.zeros(0, int), np.zeros(0))]
    assert detection_metrics(none, gt, num_classes=3)["mean"]["map50"] == 0.0
    wrong_class = [ImageDetections(gt[0].boxes_xyxy_px.copy(), np.array([2, 1]), np.array([0.9, 0.8]))]
    assert detection_metrics(wrong_class, gt, num_classes=3)["mean"]["map50"] == 0.0


def test_a_confident_false_positive_lowers_ap_and_a_loose_box_lowers_only_ap50_95():
    assert average_precision(np.array([0, 1]), np.array([0.9, 0.8]), 1) == pytest.approx(0.5, abs=0.01)
    gt = [ImageTruth(np.array([[0, 0, 99, 99]], float), np.array([1]))]
    loose = [ImageDetections(np.array([[0, 0, 99, 79]], float), np.array([1]), np.array([0.9]))]  # IoU 0.8
    m = detection_metrics(loose, gt, num_classes=1)["mean"]
    assert m["map50"] == pytest.approx(1.0)
    assert m["map50_95"] == pytest.approx(0.7)  # true positive at 0.50 .. 0.80: 7 of 10 thresholds


def test_ignored_objects_are_neither_missed_nor_false_positives():
    boxes = np.array([[0, 0, 9, 9], [50, 50, 53, 53]], float)
    gt = [ImageTruth(boxes, np.array([1, 1]), np.array([False, True]))]
    found_both = [ImageDetections(boxes.copy(), np.array([1, 1]), np.array([0.5, 0.9]))]
    m = detection_metrics(found_both, gt, num_classes=1)
    assert m["classes"][0]["n_gt"] == 1
    assert m["mean"]["map50"] == pytest.approx(1.0) and m["mean"]["precision"] == pytest.approx(1.0)


def test_letterbox_of_a_camera_frame_halves_it_and_pads_the_bottom():
    lb = Letterbox.fit(640, 480, 320, 256)
    assert (lb.scale, lb.resized_width_px, lb.resized_height_px) == (0.5, 320, 240)
    img = resize_to_input(np.zeros((480, 640, 3), np.uint8), lb)
    assert img.shape == (256, 320, 3) and img[240:].min() == 114 and img[:240].max() == 0
    boxes = np.array([[10, 20, 109, 59]], float)
    assert np.allclose(lb.boxes_to_input(boxes), [[5, 10, 55, 30]])
    assert np.allclose(lb.boxes_to_camera(lb.boxes_to_input(boxes)), boxes)


@pytest.mark.parametrize("flip", ["lr", "ud"])
def test_flipped_boxes_still_cover_their_square(flip):
    cache = synthetic_cache(1)
    aug = Augmentation(flip_lr=float(flip == "lr"), flip_ud=float(flip == "ud"), scale=0, translate=0, brightness=0,
                       contrast=0, saturation=0, channel_gain=0, noise_std=0)
    imgs, targets, _ = make_batch(cache, [0], np.random.default_rng(0), aug)
    grey = torch.isclose(imgs[0], torch.full_like(imgs[0], 114 / 255), atol=1e-3).all(0)
    for _, _, cx, cy, w, h in targets.tolist():
        x0, y0, x1, y1 = (int(round(v)) for v in (cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2))
        assert not grey[y0:y1, x0:x1].any()  # the square is inside the box
    assert len(targets) == len(cache.boxes[0])


def test_a_few_training_steps_lower_the_loss():
    _, losses = train_steps(synthetic_cache(4), 40)
    assert np.mean(losses[-5:]) < 0.6 * np.mean(losses[:3])


def test_same_seed_gives_the_same_weights_and_another_seed_does_not():
    cache = synthetic_cache(2)
    a, _ = train_steps(cache, 3, seed=1, augment=True)
    b, _ = train_steps(cache, 3, seed=1, augment=True)
    c, _ = train_steps(cache, 3, seed=2, augment=True)
    sa, sb, sc = a.state_dict(), b.state_dict(), c.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert not all(torch.equal(sa[k], sc[k]) for k in sa)


def test_weights_round_trip_and_detect_answers_in_camera_pixels(tmp_path):
    model, _ = train_steps(synthetic_cache(2), 2)
    model.eval()
    path = tmp_path / "det.pt"
    save_detector(path, model, {"note": "test"})
    loaded, meta = load_detector(path)
    assert meta == {"note": "test"} and loaded.config == model.config
    x = torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        assert torch.equal(model(x)[0], loaded(x)[0])
    det = Detector.load(path, precision="fp32")
    rgb = np.random.default_rng(0).integers(0, 255, size=(96, 128, 3), dtype=np.uint8)  # scaled by 0.5
    found = det.detect(rgb, score_threshold=0.0)
    assert found and all(isinstance(d, Detection) for d in found)
    assert all(0 <= d.box_xyxy_px[0] <= d.box_xyxy_px[2] <= 127 and 0 <= d.box_xyxy_px[1] <= d.box_xyxy_px[3] <= 95
               for d in found)
    assert all(1 <= d.category <= 3 for d in found)
    assert [d.score for d in found] == sorted((d.score for d in found), reverse=True)


def test_a_file_that_is_not_detector_weights_is_refused_clearly(tmp_path):
    with pytest.raises(WeightsError, match="no such detector weights file"):
        load_detector(tmp_path / "missing.pt")
    text = tmp_path / "notes.pt"
    text.write_text("not a torch file")
    with pytest.raises(WeightsError, match="not a readable weights file"):
        load_detector(text)
    grasp = tmp_path / "grasp.pt"
    torch.save({"format": GRASP_FORMAT, "config": {}, "state_dict": {}}, grasp)
    with pytest.raises(WeightsError, match="grasp-network weights, not detector"):
        load_detector(grasp)
    other = tmp_path / "other.pt"
    model = YoloDetector(tiny_config())
    save_detector(other, model)
    record = torch.load(other, weights_only=True)
    record["config"]["num_classes"] = 2
    record["config"]["category_names"] = ["a", "b"]
    torch.save(record, other)
    with pytest.raises(WeightsError, match="do not fit"):
        load_detector(other)


def test_class_agnostic_nms_keeps_one_box_per_object():
    import torch

    from perception.detection.detector import postprocess

    # Two candidates on one object with different classes, one elsewhere: (x0, y0, x1, y1, obj, p_c0, p_c1).
    decoded = torch.tensor([[10.0, 10.0, 50.0, 50.0, 0.9, 0.9, 0.1],
                            [12.0, 11.0, 51.0, 49.0, 0.8, 0.2, 0.8],
                            [100.0, 100.0, 140.0, 140.0, 0.9, 0.1, 0.9]])
    boxes, cats, _ = postprocess(decoded, score_threshold=0.25, iou_threshold=0.45)
    assert len(boxes) == 3  # per class, the wrong-class box on the first object survives
    boxes, cats, _ = postprocess(decoded, score_threshold=0.25, iou_threshold=0.45, class_agnostic=True)
    assert len(boxes) == 2 and sorted(cats.tolist()) == [1, 2]


# --- the height channel ------------------------------------------------------------------------------------------
def test_the_height_channel_reads_height_above_the_belt_and_missing_depth_as_the_belt():
    from perception.detection.letterbox import HEIGHT_RANGE_M, height_above_belt_uint8

    depth = np.full((40, 60), 1.0, dtype=np.float32)  # the belt 1 m from the camera
    depth[5:15, 5:15] = 1.0 - HEIGHT_RANGE_M / 2  # an object half the range tall
    depth[20:25, 20:25] = 0.0  # missing
    depth[30:35, 30:35] = 1.0 - 2 * HEIGHT_RANGE_M  # taller than the range
    h = height_above_belt_uint8(depth)
    assert h[0, 0] == 0 and h[10, 10] in (127, 128) and h[22, 22] == 0 and h[32, 32] == 255


def test_an_rgb_detector_starts_a_height_channel_one_that_answers_the_same_until_trained(tmp_path):
    from perception.train_detector import init_from_weights

    rgb_model, _ = train_steps(synthetic_cache(2), 2)
    path = tmp_path / "rgb.pt"
    save_detector(path, rgb_model)
    height_model = YoloDetector(tiny_config(height_channel=True))
    init_from_weights(height_model, path)
    rgb_model.eval(), height_model.eval()
    x = torch.rand(1, 3, 64, 64)
    x_h = torch.cat((x, torch.rand(1, 1, 64, 64)), 1)  # any height: its stem weights are zero
    with torch.no_grad():
        assert all(torch.allclose(a, b, atol=1e-6) for a, b in zip(rgb_model(x), height_model(x_h)))
    other = tmp_path / "wide.pt"
    save_detector(other, YoloDetector(tiny_config(width=0.25)))
    with pytest.raises(WeightsError, match="another detector architecture"):
        init_from_weights(YoloDetector(tiny_config(height_channel=True)), other)


def test_a_height_channel_detector_needs_the_depth_image(tmp_path):
    path = tmp_path / "height.pt"
    save_detector(path, YoloDetector(tiny_config(height_channel=True)).eval())
    det = Detector.load(path, precision="fp32")
    rgb = np.full((96, 128, 3), 114, dtype=np.uint8)
    with pytest.raises(ValueError, match="pass depth_m"):
        det.detect(rgb)
    assert isinstance(det.detect(rgb, depth_m=np.ones((96, 128), np.float32), score_threshold=0.0), list)


def test_colour_augmentation_leaves_the_height_channel_alone():
    cache = synthetic_cache(2)
    height = np.full(cache.images.shape[:3] + (1,), 200, dtype=np.uint8)
    cache.images = np.concatenate((cache.images, height), axis=3)
    colour_only = Augmentation(flip_lr=0, flip_ud=0, scale=0, translate=0)
    imgs, _, _ = make_batch(cache, [0, 1], np.random.default_rng(0), colour_only)
    assert imgs.shape[1] == 4
    assert torch.allclose(imgs[:, 3], torch.full_like(imgs[:, 3], 200 / 255))
    assert not torch.allclose(imgs[:, :3], make_batch(cache, [0, 1])[0][:, :3])


def _fake_dataset(root, seed: int, scenes: int = 2):
    import json

    for i in range(scenes):
        (root / f"scene_{i:05d}").mkdir(parents=True)
        (root / f"scene_{i:05d}" / "grasps.txt").write_text("")
    (root / "dataset_card.json").write_text(json.dumps({"config": {"seed": seed}}))
    return root


def test_extra_training_data_must_be_another_dataset_of_another_seed(tmp_path):
    from perception.exceptions import DatasetError
    from perception.experiment_data import extra_training_sets

    data = _fake_dataset(tmp_path / "data", seed=0)
    other = _fake_dataset(tmp_path / "other", seed=1, scenes=3)
    (extra,) = extra_training_sets(data, [other])
    assert extra["scenes"] == 3 and extra["dataset_seed"] == 1 and len(extra["dirs"]) == 3
    with pytest.raises(DatasetError, match="--data itself"):
        extra_training_sets(data, [data])
    same_seed = _fake_dataset(tmp_path / "same_seed", seed=0)
    with pytest.raises(DatasetError, match="dataset seed"):
        extra_training_sets(data, [same_seed])
    with pytest.raises(DatasetError):
        extra_training_sets(data, [tmp_path / "missing"])
