"""`DetectorConfig`: the one source of the detector's architecture and input defaults."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields
from typing import Any

#: Category names of ids 1..13 (index 0 here is id 1).
CATEGORY_NAMES: tuple[str, ...] = (
    "plastic_bottle", "plastic_container", "paper_box", "paper_cup", "metal_can", "glass_bottle", "glass_cup",
    "ceramic_cup", "wood", "foam", "tape", "shoe", "toy",
)

#: Anchors (w, h) in network-input pixels per stride 8, 16, 32: k-means (9 clusters) of the training boxes of
#: data/cell2000 (split seed 0) at the default 0.5 scale, sorted by area.
DEFAULT_ANCHORS_PX: tuple[tuple[tuple[float, float], ...], ...] = (
    ((21.0, 19.0), (28.0, 28.0), (40.0, 30.0)),
    ((38.0, 43.0), (62.0, 36.0), (35.0, 68.0)),
    ((91.0, 35.0), (41.0, 94.0), (69.0, 65.0)),
)

STRIDES: tuple[int, int, int] = (8, 16, 32)

#: Objects with fewer visible pixels (camera image) than this are "ignored": no training target, no objectness
#: penalty where they are, and in evaluation neither a miss nor a false positive when detected.
MIN_VISIBLE_PX = 400


@dataclass(frozen=True)
class DetectorConfig:
    """Architecture and input geometry of the detector.

    input_width_px / input_height_px: network input (multiples of 32); a camera image is resized by one
    scale to fit and padded at the right / bottom (`perception.detection.letterbox`).
    width / depth: YOLOv5 channel and block multipliers (0.25 / 0.33 is YOLOv5n).
    height_channel: a fourth input channel, the height above the belt read from the depth image
    (`perception.detection.letterbox.height_above_belt_uint8`): a hollow cup and a closed can, alike in
    colour, differ there.
    """

    num_classes: int = 13
    width: float = 0.25
    depth: float = 0.33
    input_width_px: int = 320
    input_height_px: int = 256
    anchors_px: tuple[tuple[tuple[float, float], ...], ...] = DEFAULT_ANCHORS_PX
    category_names: tuple[str, ...] = field(default=CATEGORY_NAMES)
    min_visible_px: int = MIN_VISIBLE_PX
    height_channel: bool = False
    name: str = "yolov5-cell"

    def __post_init__(self) -> None:
        if self.num_classes < 1:
            raise ValueError(f"num_classes must be >= 1, got {self.num_classes}")
        for side in (self.input_width_px, self.input_height_px):
            if side < 32 or side % 32:
                raise ValueError(f"input sides must be positive multiples of 32, got "
                                 f"{self.input_width_px}x{self.input_height_px}")
        if len(self.anchors_px) != len(STRIDES) or len({len(a) for a in self.anchors_px}) != 1:
            raise ValueError("anchors_px needs one equal-length tuple of (w, h) per stride 8, 16, 32")
        if len(self.category_names) != self.num_classes:
            raise ValueError(f"{len(self.category_names)} category names for {self.num_classes} classes")

    @property
    def input_channels(self) -> int:
        """3 (RGB) or 4 (RGB + height above the belt)."""
        return 4 if self.height_channel else 3

    @property
    def anchors_per_level(self) -> int:
        return len(self.anchors_px[0])

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["anchors_px"] = [[list(a) for a in level] for level in self.anchors_px]
        d["category_names"] = list(self.category_names)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "DetectorConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown detector config keys: {', '.join(unknown)}")
        d = dict(d)
        if "anchors_px" in d:
            d["anchors_px"] = tuple(tuple((float(w), float(h)) for w, h in level) for level in d["anchors_px"])
        if "category_names" in d:
            d["category_names"] = tuple(d["category_names"])
        return cls(**d)
