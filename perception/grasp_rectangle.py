"""The oriented grasp rectangle in the image (paper Eq. 4): `(u, v, theta, width_px, quality, category)`.

Image frame: pixel centres at integer coordinates, u (x) to the right, v (y) down, both in pixels.

Angle convention (used everywhere in `perception`):
    `theta_rad` is the angle of the gripper *opening* axis (the line along which the fingers close)
    from the image +u axis, positive counter-clockwise as seen on screen, i.e. turning from +u toward -v.
    A unit vector along the opening axis is therefore `(cos theta, -sin theta)` in (u, v). A rectangle is
    symmetric under a half turn, so theta is kept in [-pi/2, pi/2).

Sizes:
    `width_px` is the opening: the rectangle side along the opening axis (distance between the fingers).
    `jaw_px` is the jaw size: the other side, along the fingers (perpendicular to the opening axis).

Corner order (`corners()`, `from_corners()`), the Cornell `cpos.txt` reading of GR-ConvNet/GG-CNN:
    the edge from corner 0 to corner 1 runs along the opening axis (its length is `width_px` and its
    direction gives theta), the edge from corner 1 to corner 2 runs along the jaw (length `jaw_px`).
    With a = (cos theta, -sin theta) and j = (sin theta, cos theta) (a turned a quarter clockwise on
    screen; j = +v for theta = 0) the corners are
        0: c - a w/2 - j h/2,   1: c + a w/2 - j h/2,   2: c + a w/2 + j h/2,   3: c - a w/2 + j h/2
    i.e. for theta = 0: top-left, top-right, bottom-right, bottom-left (clockwise on screen).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import shapely

from perception.exceptions import InvalidGraspError

#: Number of classes of the class map and the network head (13 waste categories + background 0).
NUM_CLASSES = 14
#: Class id of the background.
BACKGROUND_CLASS = 0
#: Category of a rectangle whose object class is not known (e.g. Cornell, Jacquard).
UNKNOWN_CATEGORY = -1


def wrap_angle_rad(theta_rad: float) -> float:
    """An angle (rad) mapped to the equivalent grasp angle in [-pi/2, pi/2) (period pi)."""
    theta = float(theta_rad)
    if -math.pi / 2.0 <= theta < math.pi / 2.0:
        return theta  # already in range: returned unchanged, without rounding
    wrapped = (theta + math.pi / 2.0) % math.pi - math.pi / 2.0
    if wrapped >= math.pi / 2.0:  # float rounding of the modulo for inputs just below a multiple of pi
        wrapped -= math.pi
    return wrapped


@dataclass(frozen=True)
class GraspRectangle:
    """An oriented grasp rectangle in image pixels (see the module docstring for the conventions).

    Attributes:
        center_uv_px: centre (u, v) in pixels, stored as a tuple of two floats (shape (2,)).
        theta_rad: opening-axis angle in rad, wrapped to [-pi/2, pi/2) on construction.
        width_px: opening (side along the opening axis) in pixels, > 0.
        jaw_px: jaw size (side along the fingers) in pixels, > 0.
        quality: grasp quality in [0, 1]; 1.0 for labelled ground truth.
        category: class id 0..13 (0 background) or -1 when unknown.
    """

    center_uv_px: tuple[float, float]
    theta_rad: float
    width_px: float
    jaw_px: float
    quality: float = 1.0
    category: int = UNKNOWN_CATEGORY

    def __post_init__(self) -> None:
        center = self.center_uv_px
        if not (type(center) is tuple and len(center) == 2 and type(center[0]) is float and type(center[1]) is float):
            center = np.asarray(center, dtype=float).reshape(-1)  # the fast path above skips numpy for (float, float)
        if len(center) != 2 or not (math.isfinite(center[0]) and math.isfinite(center[1])):
            raise InvalidGraspError(f"center_uv_px must be two finite pixel coordinates, got {self.center_uv_px!r}")
        for name in ("theta_rad", "width_px", "jaw_px", "quality"):
            if not math.isfinite(float(getattr(self, name))):
                raise InvalidGraspError(f"{name} must be finite, got {getattr(self, name)!r}")
        if float(self.width_px) <= 0.0 or float(self.jaw_px) <= 0.0:
            raise InvalidGraspError(
                f"width_px and jaw_px must be > 0 px, got width_px={self.width_px!r}, jaw_px={self.jaw_px!r}")
        if not 0.0 <= float(self.quality) <= 1.0:
            raise InvalidGraspError(f"quality must be in [0, 1], got {self.quality!r}")
        category = int(self.category)
        if category != self.category or not (category == UNKNOWN_CATEGORY or 0 <= category < NUM_CLASSES):
            raise InvalidGraspError(
                f"category must be an integer class id 0..{NUM_CLASSES - 1} or {UNKNOWN_CATEGORY}, got {self.category!r}")
        object.__setattr__(self, "center_uv_px", (float(center[0]), float(center[1])))
        object.__setattr__(self, "theta_rad", wrap_angle_rad(self.theta_rad))
        object.__setattr__(self, "width_px", float(self.width_px))
        object.__setattr__(self, "jaw_px", float(self.jaw_px))
        object.__setattr__(self, "quality", float(self.quality))
        object.__setattr__(self, "category", category)

    @property
    def u_px(self) -> float:
        return self.center_uv_px[0]

    @property
    def v_px(self) -> float:
        return self.center_uv_px[1]

    @property
    def opening_axis_uv(self) -> np.ndarray:
        """Unit vector (2,) along the opening axis in (u, v): (cos theta, -sin theta)."""
        return np.array([math.cos(self.theta_rad), -math.sin(self.theta_rad)])

    @property
    def jaw_axis_uv(self) -> np.ndarray:
        """Unit vector (2,) along the jaw in (u, v): (sin theta, cos theta), +v for theta = 0."""
        return np.array([math.sin(self.theta_rad), math.cos(self.theta_rad)])

    def corners(self) -> np.ndarray:
        """The four corners (4, 2) as (u, v) pixels, in the order of the module docstring."""
        c = np.asarray(self.center_uv_px)
        a = self.opening_axis_uv * (self.width_px / 2.0)
        j = self.jaw_axis_uv * (self.jaw_px / 2.0)
        return np.stack([c - a - j, c + a - j, c + a + j, c - a + j])

    @classmethod
    def from_corners(
        cls, corners_uv_px: np.ndarray, *, quality: float = 1.0, category: int = UNKNOWN_CATEGORY
    ) -> "GraspRectangle":
        """A rectangle from four (u, v) corners in pixels, edge 0->1 along the opening axis (Cornell).

        Hand-labelled quadrilaterals are not exact rectangles: the centre is the mean of the corners,
        the opening axis the mean of the edges 0->1 and 3->2, width the mean length of those two
        edges and the jaw size the mean length of the edges 1->2 and 0->3. For an exact rectangle this
        inverts `corners()` up to float rounding.
        """
        p = np.asarray(corners_uv_px, dtype=float)
        if p.shape != (4, 2) or not np.all(np.isfinite(p)):
            raise InvalidGraspError(f"corners must be a finite (4, 2) array of (u, v) pixels, got shape {p.shape}")
        opening = 0.5 * ((p[1] - p[0]) + (p[2] - p[3]))
        width = 0.5 * (np.linalg.norm(p[1] - p[0]) + np.linalg.norm(p[2] - p[3]))
        jaw = 0.5 * (np.linalg.norm(p[2] - p[1]) + np.linalg.norm(p[3] - p[0]))
        theta = math.atan2(-opening[1], opening[0])  # v is down: counter-clockwise on screen is toward -v
        return cls(tuple(p.mean(axis=0)), theta, float(width), float(jaw), quality, category)

    def to_polygon(self) -> shapely.Polygon:
        """The rectangle as a shapely polygon in (u, v) pixels."""
        return shapely.Polygon(self.corners())

    def with_(self, **changes) -> "GraspRectangle":
        """A copy with some fields changed (validated and wrapped again)."""
        return replace(self, **changes)

    def scaled(self, scale: float, *, offset_uv_px: tuple[float, float] = (0.0, 0.0)) -> "GraspRectangle":
        """The rectangle under the similarity uv' = scale * uv + offset (no rotation): theta unchanged."""
        if not scale > 0:
            raise InvalidGraspError(f"scale must be > 0, got {scale!r}")
        c = np.asarray(self.center_uv_px) * scale + np.asarray(offset_uv_px, dtype=float)
        return replace(self, center_uv_px=(float(c[0]), float(c[1])),
                       width_px=self.width_px * scale, jaw_px=self.jaw_px * scale)
