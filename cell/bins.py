"""Sorting bins beside the arm and the residue bin at the downstream end of the belt.

A bin is a static open box (floor + four walls). Its `inside` test tells whether an object
has landed in it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from cell import physics
from cell.config import BinsConfig, ConveyorConfig

RESIDUE_BIN = "residue"
REJECT_BIN = "reject"
"""Takes picked objects of categories that have no sorting bin (when the targets include them)."""
REJECT_BIN_XY_M = (0.0, -0.98)
DROP_HEIGHT_ABOVE_RIM_M = 0.30
WALL_THICKNESS_M = 0.01
FLOOR_THICKNESS_M = 0.05

# Sorting bin centres (x, y) in world metres, in the order the bins are listed in the config: beside
# the arm base at (0, -0.45), about 0.5 m from it, so that the swing from the belt is 60-100 degrees.
SORTING_BIN_XY_M = ((-0.56, -0.37), (0.56, -0.37), (-0.42, -0.72), (0.42, -0.72))
SORTING_BIN_SIZE_M = (0.32, 0.28, 0.20)  # x, y, depth: a lying 30 cm bottle fits diagonally
SORTING_BIN_TOP_BELOW_BELT_M = 0.20
BIN_COLOURS = ((0.95, 0.75, 0.1), (0.6, 0.62, 0.68), (0.2, 0.45, 0.85), (0.15, 0.6, 0.3))


@dataclass(frozen=True)
class Bin:
    """An open box: `center_m` is the centre of its floor's top surface; `size_m` inner x, y, depth."""

    name: str
    center_m: tuple[float, float, float]
    size_m: tuple[float, float, float]
    categories: tuple[str, ...]

    def inside(self, p_world: np.ndarray) -> bool:
        """Whether a world point lies within the bin's inner volume (up to its rim)."""
        d = np.asarray(p_world, dtype=float) - np.asarray(self.center_m)
        return bool(abs(d[0]) <= self.size_m[0] / 2 and abs(d[1]) <= self.size_m[1] / 2
                    and -0.01 <= d[2] <= self.size_m[2])

    @property
    def drop_point_m(self) -> np.ndarray:
        """Where the gripper opens: above the bin's centre, at about the height a lift ends (a waste object
        can fall the rest; staying high saves the arm a descent and a rise every cycle)."""
        c = np.asarray(self.center_m, dtype=float)
        return c + np.array([0.0, 0.0, self.size_m[2] + DROP_HEIGHT_ABOVE_RIM_M])


def _add_open_box(spec: mujoco.MjSpec, b: Bin, rgba) -> None:
    world = spec.worldbody
    sx, sy, sz = b.size_m
    cx, cy, cz = b.center_m
    t = WALL_THICKNESS_M
    kw = dict(type=mujoco.mjtGeom.mjGEOM_BOX, rgba=list(rgba) + [1.0], group=physics.GROUP_WORLD,
              contype=physics.STATIC_CONTYPE, conaffinity=physics.STATIC_CONAFFINITY, friction=[0.8, 0.005, 0.0001])
    # A thick floor: a light, thin object falling 0.5 m moves 6 mm per step and must not tunnel through.
    ft = FLOOR_THICKNESS_M
    world.add_geom(name=f"bin_{b.name}_floor", size=[sx / 2 + t, sy / 2 + t, ft / 2], pos=[cx, cy, cz - ft / 2], **kw)
    for sign in (-1, 1):
        world.add_geom(name=f"bin_{b.name}_wall_x{sign:+d}", size=[t / 2, sy / 2 + t, sz / 2],
                       pos=[cx + sign * (sx / 2 + t / 2), cy, cz + sz / 2], **kw)
        world.add_geom(name=f"bin_{b.name}_wall_y{sign:+d}", size=[sx / 2, t / 2, sz / 2],
                       pos=[cx, cy + sign * (sy / 2 + t / 2), cz + sz / 2], **kw)
    # A visual stand from the floor up to the bin.
    if cz - ft > 0.02:
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.03, 0.03, (cz - ft) / 2], pos=[cx, cy, (cz - ft) / 2],
                       rgba=[0.3, 0.3, 0.32, 1], contype=0, conaffinity=0, group=physics.GROUP_WORLD)


# Bin places from the shortest to the longest arm swing from the upstream pick zone: the arm base is at
# (0, -0.45) and most picks happen as objects enter the camera's view, around 130-140 deg seen from it.
BIN_PLACES_BY_SWING_XY_M = (SORTING_BIN_XY_M[0], SORTING_BIN_XY_M[2], SORTING_BIN_XY_M[1], REJECT_BIN_XY_M,
                            SORTING_BIN_XY_M[3])


def busiest_bins_nearest(bins: BinsConfig) -> dict[str, tuple[float, float]]:
    """Bin name -> (x, y): bins that take more of the picked categories get the shorter swings.

    Without `bins.targets` the sorting bins keep their listed order and the reject bin is last.
    """
    targets = bins.targets
    if targets is None:
        names = [*bins.groups, REJECT_BIN]
    else:
        use = {name: sum(c in targets for c in cats) for name, cats in bins.groups.items()}
        use[REJECT_BIN] = sum(bins.bin_for_category(c) == REJECT_BIN for c in targets)
        names = sorted(use, key=lambda n: -use[n])  # stable: ties keep the listed order
    return {name: BIN_PLACES_BY_SWING_XY_M[i] for i, name in enumerate(names)}


def add_bins(spec: mujoco.MjSpec, bins: BinsConfig, conveyor: ConveyorConfig) -> dict[str, Bin]:
    """Add one sorting bin per group in `bins`, the reject bin and the residue bin; return them by name."""
    out: dict[str, Bin] = {}
    sx, sy, depth = SORTING_BIN_SIZE_M
    top_z = conveyor.top_z_m - SORTING_BIN_TOP_BELOW_BELT_M
    if bins.positions_xy_m is not None:
        layout = dict(zip(bins.groups, bins.positions_xy_m))
        layout[REJECT_BIN] = REJECT_BIN_XY_M
    else:
        layout = busiest_bins_nearest(bins)
    for i, (name, cats) in enumerate(bins.groups.items()):
        x, y = layout[name]
        b = Bin(name, (x, y, top_z - depth), (sx, sy, depth), tuple(cats))
        _add_open_box(spec, b, BIN_COLOURS[i % len(BIN_COLOURS)])
        out[name] = b
    reject = Bin(REJECT_BIN, (*layout[REJECT_BIN], top_z - depth), (sx, sy, depth), ())
    _add_open_box(spec, reject, (0.5, 0.2, 0.2))
    out[REJECT_BIN] = reject
    # Residue bin: catches everything that falls off the downstream end.
    rx = conveyor.end_x_m + 0.25
    r_depth = 0.3
    residue = Bin(RESIDUE_BIN, (rx, 0.0, conveyor.top_z_m - 0.25 - r_depth), (0.44, conveyor.width_m + 0.2, r_depth), ())
    _add_open_box(spec, residue, (0.45, 0.3, 0.2))
    out[RESIDUE_BIN] = residue
    return out
