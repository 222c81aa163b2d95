"""A seeded stream of waste objects onto the belt: arrival rate, category mix, clutter level.

Clutter levels:
- isolated: at least `ISOLATION_GAP_M` between the footprints (world AABBs) of any two objects;
- touching: each new object placed against a neighbour, footprints 1-3 mm apart;
- overlapping: a new object is dropped partly on top of a neighbour, so they overlap in the image.
No object is ever placed interpenetrating the belt or another object.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from cell.config import SpawnerConfig
from cell.conveyor import ConveyorLayout
from cell.object_pool import ObjectPool, PoolSlot
from cell.waste.rotations import quat_multiply, yaw_quat

ISOLATION_GAP_M = 0.05
TOUCH_GAP_RANGE_M = (0.001, 0.003)
DROP_CLEARANCE_M = 0.003
RAIL_CLEARANCE_M = 0.01
STACK_RAIL_CLEARANCE_M = 0.04
MAX_STACK_MASS_RATIO = 5.0
MIN_ARRIVAL_GAP_S = 0.5
ENTRY_ZONE_M = 0.35
"""Length of belt at the upstream end where the stream places new objects."""


@dataclass(frozen=True)
class Placement:
    slot: PoolSlot
    pos_m: np.ndarray
    quat_wxyz: np.ndarray
    snug_toward: tuple[PoolSlot, np.ndarray] | None = None
    """For touching clutter: the neighbour and the unit xy direction to slide toward it."""


def _collision_geoms(model: mujoco.MjModel, slot: PoolSlot) -> range | list[int]:
    first = model.body_geomadr[slot.body_id]
    return [g for g in range(first, first + model.body_geomnum[slot.body_id]) if model.geom_contype[g] != 0]


def min_distance_m(model: mujoco.MjModel, data: mujoco.MjData, a: PoolSlot, b: PoolSlot, cap_m: float = 0.3) -> float:
    """Smallest signed distance between the collision geometry of two objects (negative: penetration)."""
    fromto = np.zeros(6)
    best = cap_m
    for g1 in _collision_geoms(model, a):
        for g2 in _collision_geoms(model, b):
            best = min(best, mujoco.mj_geomDistance(model, data, g1, g2, cap_m, fromto))
    return best


class Spawner:
    """Places pool objects on the belt; `update` runs the timed stream, `populate` fills a region at once."""

    def __init__(self, config: SpawnerConfig, pool: ObjectPool, layout: ConveyorLayout, rng: np.random.Generator):
        self.config = config
        self.pool = pool
        self.layout = layout
        self.rng = rng
        self.next_instance_id = 0
        self.next_arrival_s = 0.0
        cats = pool.categories()
        mix = config.category_mix
        weights = np.array([(mix.get(c, 0.0) if mix is not None else 1.0) for c in cats], dtype=float)
        if weights.sum() <= 0:
            # The pool holds only categories outside the mix (e.g. user objects): spawn them uniformly.
            weights = np.ones(len(cats))
        self._categories = cats
        self._weights = weights / weights.sum()

    # --- geometry -------------------------------------------------------------------------------
    def world_aabb(self, data: mujoco.MjData, slot: PoolSlot) -> tuple[np.ndarray, np.ndarray]:
        pos, quat = self.pool.pose(data, slot)
        lo, hi = slot.obj.aabb_m(quat)
        return pos + lo, pos + hi

    @staticmethod
    def _xy_gap(lo_a, hi_a, lo_b, hi_b) -> float:
        """Separation of two AABBs in the xy plane (negative when their footprints overlap)."""
        gx = max(lo_b[0] - hi_a[0], lo_a[0] - hi_b[0])
        gy = max(lo_b[1] - hi_a[1], lo_a[1] - hi_b[1])
        return max(gx, gy)

    def _random_orientation(self, slot: PoolSlot) -> np.ndarray:
        rest = slot.obj.rest_quats_wxyz
        base = np.asarray(rest[self.rng.integers(len(rest))], dtype=float)
        return quat_multiply(yaw_quat(self.rng.uniform(-np.pi, np.pi)), base)

    def _try_place(self, data: mujoco.MjData, slot: PoolSlot, x_range: tuple[float, float],
                   attempts: int = 40) -> Placement | None:
        """Find a pose for `slot` in the belt strip x_range that respects the clutter level."""
        layout = self.layout
        active = self.pool.active_slots()
        others = [self.world_aabb(data, s) for s in active]
        clutter = self.config.clutter
        for _ in range(attempts):
            toward = None
            quat = self._random_orientation(slot)
            lo, hi = slot.obj.aabb_m(quat)
            y_max = layout.half_width_m - RAIL_CLEARANCE_M
            x_lo, x_hi = x_range[0] - lo[0], x_range[1] - hi[0]
            y_lo, y_hi = -y_max - lo[1], y_max - hi[1]
            if x_lo > x_hi or y_lo > y_hi:
                continue
            z_floor = layout.top_z_m - lo[2] + DROP_CLEARANCE_M
            if clutter != "isolated" and others and self.rng.random() < 0.8:
                # Next to (touching) or on top of (overlapping) a random neighbour.
                k = self.rng.integers(len(others))
                n_lo, n_hi = others[k]
                neighbour = active[k]
                if clutter == "touching":
                    gap = self.rng.uniform(*TOUCH_GAP_RANGE_M)
                    side = self.rng.integers(4)
                    cx = self.rng.uniform(n_lo[0] - hi[0] + 0.01, n_hi[0] - lo[0] - 0.01)
                    cy = self.rng.uniform(n_lo[1] - hi[1] + 0.01, n_hi[1] - lo[1] - 0.01)
                    x = (n_hi[0] + gap - lo[0], n_lo[0] - gap - hi[0], cx, cx)[side]
                    y = (cy, cy, n_hi[1] + gap - lo[1], n_lo[1] - gap - hi[1])[side]
                    z = z_floor
                    toward = (neighbour, np.array(((-1, 0), (1, 0), (0, -1), (0, 1))[side], dtype=float))
                else:
                    # Centre over the neighbour's footprint edge region so that part of it rests on the belt.
                    f = self.rng.uniform(0.3, 0.6)
                    x = (n_lo[0] + n_hi[0]) / 2 + self.rng.choice([-1, 1]) * f * (hi[0] - lo[0])
                    y = (n_lo[1] + n_hi[1]) / 2 + self.rng.uniform(-0.3, 0.3) * (hi[1] - lo[1])
                    z = None
            else:
                x = self.rng.uniform(x_lo, x_hi)
                y = self.rng.uniform(y_lo, y_hi)
                z = z_floor
            if not (x_lo <= x <= x_hi and y_lo <= y <= y_hi):
                continue
            new_lo, new_hi = np.array([x, y, 0.0]) + lo, np.array([x, y, 0.0]) + hi
            if z is None:
                # Overlapping: rest above everything under the footprint.
                under_idx = [i for i, (o_lo, o_hi) in enumerate(others) if self._xy_gap(new_lo, new_hi, o_lo, o_hi) < 0]
                under = [others[i] for i in under_idx]
                # Two layers at most, and never near a rail, so that piles do not topple off the belt.
                if not under or any(o_lo[2] > layout.top_z_m + 0.01 for o_lo, _ in under):
                    continue
                # Nothing much heavier on top of something light (a 2 g foam chip under a glass bottle
                # would be squeezed into the belt by MuJoCo's soft contacts).
                if any(slot.obj.mass_kg > MAX_STACK_MASS_RATIO * active[i].obj.mass_kg for i in under_idx):
                    continue
                if max(abs(new_lo[1]), abs(new_hi[1])) > layout.half_width_m - STACK_RAIL_CLEARANCE_M:
                    continue
                tops = [o_hi[2] for _, o_hi in under]
                z = max(max(tops) - lo[2] + DROP_CLEARANCE_M, z_floor)
                ok = True
            else:
                min_gap = ISOLATION_GAP_M if clutter == "isolated" else TOUCH_GAP_RANGE_M[0] * 0.99
                ok = all(self._xy_gap(new_lo, new_hi, o_lo, o_hi) >= min_gap for o_lo, o_hi in others)
            if ok:
                return Placement(slot, np.array([x, y, z]), quat, toward)
        return None

    # --- spawning ------------------------------------------------------------------------------
    def _pick_slot(self) -> PoolSlot | None:
        order = self.rng.permutation(len(self._categories))
        first = self.rng.choice(len(self._categories), p=self._weights)
        for k in [first, *order]:
            if self._weights[k] == 0:
                continue
            free = self.pool.free_slots(self._categories[k])
            if free:
                return free[self.rng.integers(len(free))]
        return None

    def spawn(self, model: mujoco.MjModel, data: mujoco.MjData, x_range: tuple[float, float]) -> PoolSlot | None:
        """Place one object (category from the mix) in the belt strip `x_range`; None if no room."""
        slot = self._pick_slot()
        if slot is None:
            return None
        placement = self._try_place(data, slot, x_range)
        if placement is None:
            return None
        self.pool.activate(model, data, slot, pos_m=placement.pos_m, quat_wxyz=placement.quat_wxyz,
                           instance_id=self.next_instance_id)
        self.next_instance_id += 1
        if placement.snug_toward is not None:
            self._snug(model, data, slot, *placement.snug_toward)
        return slot

    def _snug(self, model: mujoco.MjModel, data: mujoco.MjData, slot: PoolSlot, neighbour: PoolSlot,
              direction: np.ndarray) -> None:
        """Slide a just-placed object toward its neighbour until their shapes are 1-3 mm apart."""
        others = [s for s in self.pool.active_slots() if s is not slot]
        adr = slot.qpos_adr
        for _ in range(4):
            mujoco.mj_kinematics(model, data)
            d = min_distance_m(model, data, slot, neighbour)
            target = self.rng.uniform(*TOUCH_GAP_RANGE_M)
            if d <= TOUCH_GAP_RANGE_M[1] or d >= 0.29:
                break
            before = data.qpos[adr:adr + 2].copy()
            data.qpos[adr:adr + 2] += direction * (d - target)
            mujoco.mj_kinematics(model, data)
            if any(min_distance_m(model, data, slot, o, 0.01) < TOUCH_GAP_RANGE_M[0] * 0.5 for o in others):
                data.qpos[adr:adr + 2] = before  # it would hit something: stay where it was
                break
        mujoco.mj_kinematics(model, data)

    def populate(self, model: mujoco.MjModel, data: mujoco.MjData, n: int, x_range: tuple[float, float]) -> list[PoolSlot]:
        """Place up to `n` objects at once in the strip `x_range` (a scene for the camera)."""
        placed = []
        for _ in range(n * 3):
            if len(placed) == n:
                break
            slot = self.spawn(model, data, x_range)
            if slot is not None:
                placed.append(slot)
        return placed

    def update(self, model: mujoco.MjModel, data: mujoco.MjData) -> PoolSlot | None:
        """Run the timed stream: spawn at the upstream end when the next arrival is due."""
        t = float(data.time)
        if t < self.next_arrival_s:
            return None
        x0 = self.layout.start_x_m + 0.02
        slot = self.spawn(model, data, (x0, x0 + ENTRY_ZONE_M))
        if slot is None:
            self.next_arrival_s = t + 0.1  # no room or no free body yet: try again shortly
            return None
        gap = self.rng.exponential(1.0 / self.config.arrival_rate_per_s)
        self.next_arrival_s = t + max(MIN_ARRIVAL_GAP_S, gap)
        return slot
