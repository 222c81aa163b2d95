"""A pool of pre-built object bodies that the stream recycles.

Compiling a body into a running model costs as much as compiling the whole cell, so every object
that an episode can show is built once, parked asleep on a hidden shelf under the floor, and
teleported onto the belt when it is spawned. Removing an object parks it again: long runs never
accumulate bodies, and parked bodies cost (almost) nothing because they sleep.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from cell import physics
from cell.waste import WasteObject, add_waste_body

PARKING_SHELF_TOP_Z_M = -3.0
PARKING_SPACING_M = 0.4


@dataclass
class PoolSlot:
    """One pre-built body. `instance_id` is set while the object is in the cell, None while parked."""

    index: int
    obj: WasteObject
    body_name: str
    park_pos_m: np.ndarray
    park_quat_wxyz: np.ndarray
    body_id: int = -1
    qpos_adr: int = -1
    dof_adr: int = -1
    instance_id: int | None = None
    spawn_time_s: float = 0.0
    visual_geom_ids: tuple[int, ...] = ()

    @property
    def category(self) -> str:
        return self.obj.category

    @property
    def active(self) -> bool:
        return self.instance_id is not None


def _show(model: mujoco.MjModel, slot: PoolSlot, visible: bool) -> None:
    """Render a slot's visual meshes or not (parked objects are hidden from every camera)."""
    group = physics.GROUP_VISUAL if visible else physics.GROUP_HIDDEN
    for g in slot.visual_geom_ids:
        model.geom_group[g] = group


@dataclass
class ObjectPool:
    slots: list[PoolSlot] = field(default_factory=list)

    @classmethod
    def add_to_spec(cls, spec: mujoco.MjSpec, objects: list[WasteObject]) -> "ObjectPool":
        """Add every object as a sleeping free body on the parking shelf."""
        cols = int(np.ceil(np.sqrt(max(len(objects), 1))))
        half = 0.5 * cols * PARKING_SPACING_M
        spec.worldbody.add_geom(
            name="parking_shelf", type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[half + 0.2, half + 0.2, 0.05], pos=[0.0, 0.0, PARKING_SHELF_TOP_Z_M - 0.05],
            contype=physics.PARKING_CONTYPE, conaffinity=physics.PARKING_CONAFFINITY,
            group=physics.GROUP_COLLISION, rgba=[0, 0, 0, 0],
        )
        pool = cls()
        for i, obj in enumerate(objects):
            r, c = divmod(i, cols)
            quat = np.asarray(obj.rest_quats_wxyz[0], dtype=float)
            lo, _ = obj.aabb_m(quat)
            pos = np.array([(c + 0.5) * PARKING_SPACING_M - half, (r + 0.5) * PARKING_SPACING_M - half,
                            PARKING_SHELF_TOP_Z_M - lo[2] + 1e-4])
            name = f"obj{i:03d}"
            add_waste_body(spec, obj, name=name, pos_m=pos, quat_wxyz=quat,
                           sleep_policy=mujoco.mjtSleepPolicy.mjSLEEP_INIT)
            pool.slots.append(PoolSlot(i, obj, name, pos, quat))
        return pool

    def bind(self, model: mujoco.MjModel) -> None:
        """Resolve body and joint addresses in the compiled model."""
        for s in self.slots:
            s.body_id = model.body(s.body_name).id
            jnt = model.body_jntadr[s.body_id]
            s.qpos_adr = int(model.jnt_qposadr[jnt])
            s.dof_adr = int(model.jnt_dofadr[jnt])
            first = model.body_geomadr[s.body_id]
            s.visual_geom_ids = tuple(g for g in range(first, first + model.body_geomnum[s.body_id])
                                      if model.geom_group[g] == physics.GROUP_VISUAL)
            _show(model, s, s.active)

    def free_slots(self, category: str | None = None) -> list[PoolSlot]:
        return [s for s in self.slots if not s.active and (category is None or s.category == category)]

    def active_slots(self) -> list[PoolSlot]:
        return [s for s in self.slots if s.active]

    def slot_of_instance(self, instance_id: int) -> PoolSlot | None:
        for s in self.slots:
            if s.instance_id == instance_id:
                return s
        return None

    def categories(self) -> list[str]:
        return sorted({s.category for s in self.slots})

    @staticmethod
    def pose(data: mujoco.MjData, slot: PoolSlot) -> tuple[np.ndarray, np.ndarray]:
        """(position m, quaternion wxyz) of the slot's body frame in the world."""
        q = data.qpos[slot.qpos_adr:slot.qpos_adr + 7]
        return q[:3].copy(), q[3:7].copy()

    @staticmethod
    def velocity(data: mujoco.MjData, slot: PoolSlot) -> np.ndarray:
        """(6,) linear (world, m/s) and angular (body frame, rad/s) velocity of the free joint."""
        return data.qvel[slot.dof_adr:slot.dof_adr + 6].copy()

    def activate(self, model: mujoco.MjModel, data: mujoco.MjData, slot: PoolSlot, *, pos_m, quat_wxyz,
                 instance_id: int) -> None:
        """Teleport a parked body into the cell at rest; it stays awake while it is in the cell.

        (A sleeping body would not notice the belt starting under it.)
        """
        if slot.active:
            raise RuntimeError(f"slot {slot.index} is already in use by instance {slot.instance_id}")
        data.qpos[slot.qpos_adr:slot.qpos_adr + 3] = pos_m
        data.qpos[slot.qpos_adr + 3:slot.qpos_adr + 7] = np.asarray(quat_wxyz) / np.linalg.norm(quat_wxyz)
        data.qvel[slot.dof_adr:slot.dof_adr + 6] = 0.0
        model.tree_sleep_policy[model.body_treeid[slot.body_id]] = int(mujoco.mjtSleepPolicy.mjSLEEP_NEVER)
        _show(model, slot, True)
        slot.instance_id = int(instance_id)
        slot.spawn_time_s = float(data.time)

    def park(self, model: mujoco.MjModel, data: mujoco.MjData, slot: PoolSlot) -> None:
        """Take an object out of the cell: back onto its shelf spot, at rest, where it falls asleep."""
        model.tree_sleep_policy[model.body_treeid[slot.body_id]] = int(mujoco.mjtSleepPolicy.mjSLEEP_ALLOWED)
        data.qpos[slot.qpos_adr:slot.qpos_adr + 3] = slot.park_pos_m
        data.qpos[slot.qpos_adr + 3:slot.qpos_adr + 7] = slot.park_quat_wxyz
        data.qvel[slot.dof_adr:slot.dof_adr + 6] = 0.0
        _show(model, slot, False)
        slot.instance_id = None
