"""Algorithm 2: grasps only inside detection boxes, top-k per box, detector class primary."""

from __future__ import annotations

import numpy as np
import pytest

from perception.algorithm2 import Detection, box_mask, grasps_in_detections
from perception.grasp_decoding import PredictedMaps
from perception.image_crop import CropTransform


def _maps(side=100):
    q = np.zeros((side, side), np.float32)
    q[20, 20], q[20, 40], q[22, 60], q[80, 80] = 0.9, 0.5, 0.7, 0.95
    return PredictedMaps(quality=q, angle_rad=np.full_like(q, 0.3), angle_confidence=np.ones_like(q), width_px=np.full_like(q, 12.0),
                         class_id=np.full(q.shape, 4), object_class_id=np.full(q.shape, 4),
                         class_probability=np.ones_like(q))


def test_box_mask_maps_camera_boxes_into_the_crop():
    t = CropTransform(origin_uv_px=(100, 0), crop_px=200, out_px=100)  # camera u 100..299 -> crop 0..99
    m = box_mask((120, 10, 160, 50), t, 100)
    vs, us = np.nonzero(m)
    # camera (120, 10) -> crop ((120 - 100 + 0.5) / 2 - 0.5, (10 + 0.5) / 2 - 0.5) = (9.75, 4.75)
    assert us.min() == 10 and us.max() == 29 and vs.min() == 5 and vs.max() == 24


def test_grasps_are_kept_only_inside_boxes_with_the_detector_class():
    t = CropTransform(origin_uv_px=(0, 0), crop_px=100, out_px=100)
    dets = [Detection((10, 10, 50, 30), category=7, score=0.9), Detection((0, 90, 5, 99), category=2)]
    grasps = grasps_in_detections(_maps(), t, dets, tau=0.2, top_k=3, min_distance_px=5)
    # (80, 80) has the best quality but lies outside every box; the second box holds no peak.
    assert [g.rectangle.center_uv_px for g in grasps] == [(20.0, 20.0), (40.0, 20.0)]
    assert all(g.category == 7 and g.pixel_category == 4 and g.detection_index == 0 for g in grasps)
    top1 = grasps_in_detections(_maps(), t, dets, tau=0.2, top_k=1, min_distance_px=5)
    assert len(top1) == 1 and top1[0].rectangle.quality == pytest.approx(0.9)
    assert grasps_in_detections(_maps(), t, dets, tau=0.95) == []
    with pytest.raises(ValueError):
        grasps_in_detections(_maps(), t, dets, top_k=0)
