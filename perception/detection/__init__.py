"""A YOLOv5-style one-stage object detector for the cell's 13 waste categories, trained from scratch.

Modules, one concept each:
    config      `DetectorConfig`: architecture, anchors, input size, category names
    model       the network (6x6/2 stem, C3 blocks, SPPF, FPN + PAN neck, anchor heads at strides 8/16/32)
    letterbox   camera image <-> network input geometry (resize + pad) for any image size
    boxes       box conversions, IoU / CIoU, non-maximum suppression
    targets     anchor assignment of ground-truth boxes to head cells (YOLOv5 rule)
    loss        objectness BCE, class BCE and CIoU box loss
    dataset     scenes -> cached uint8 inputs + boxes; batch augmentation
    metrics     precision, recall, AP50, AP50-95 per class, mAP
    weights     save / load detector weights (`torch.load(weights_only=True)`)
    detector    inference API `Detector.load(...).detect(rgb)` -> `perception.algorithm2.Detection`
    evaluation  a detector scored on dataset scenes (used by training validation and the evaluation CLI)

Box convention everywhere: (x0, y0, x1, y1) in pixels. Dataset boxes are inclusive camera pixels
(`bbox_xyxy_px`); inside the network they are continuous edges, x1_edge = x1_inclusive + 1.
"""

from perception.detection.config import CATEGORY_NAMES, DetectorConfig

__all__ = ["CATEGORY_NAMES", "DetectorConfig"]
