"""The waste-sorting cell: belt, bins, lights, camera, arm and a pool of waste objects in one model.

`build_cell(config)` compiles everything once. Objects are spawned from and parked back into a pool
of pre-built bodies (see `cell.object_pool`), so the model never changes while it runs.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from cell import physics
from cell.bins import RESIDUE_BIN, Bin, add_bins
from cell.camera import OverheadCamera, add_overhead_camera
from cell.config import CellConfig
from cell.conveyor import ConveyorLayout, add_conveyor, belt_speed_mps, set_belt_speed
from cell.lighting import add_lights
from cell.object_pool import ObjectPool, PoolSlot
from cell.randomization import AppearanceRandomizer
from cell.recorder import add_overview_camera
from cell.spawner import Spawner
from cell.waste import CATEGORIES, WasteObject, load_catalog, make_waste_object
from cell.waste.rotations import quat_to_matrix
from robots import HOME_Q_RAD, RobotNames, add_robot

ROBOT_BASE_POS_M = (0.0, -0.45)
"""Arm base (x, y) in the world, on a pedestal beside the belt; its height is the belt top."""
# The UR base frame is turned so that the arm's home reach direction (base +x) points across the belt (+y).
ROBOT_BASE_QUAT = (np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4))
OBSERVE_Q_RAD = np.array([0.0, *HOME_Q_RAD[1:]])
"""Arm configuration out of the camera's view: the home pose turned to face away from the belt."""

# Seed streams: each concern draws from its own generator, so changing one does not shift another.
STREAM_OBJECTS, STREAM_SPAWNER, STREAM_APPEARANCE, STREAM_CAMERA = range(4)


def stream_rng(seed: int, stream: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(stream)])


def make_pool_objects(config: CellConfig) -> list[WasteObject]:
    """The objects an episode can show: user meshes if `objects_dir` is set, else procedural ones."""
    sp = config.spawner
    per = sp.pool_per_category
    if sp.objects_dir:
        return [obj for obj in load_catalog(sp.objects_dir) for _ in range(per)]
    rng = stream_rng(config.seed, STREAM_OBJECTS)
    mix = sp.category_mix
    cats = [c for c in CATEGORIES if mix is None or mix.get(c, 0.0) > 0]
    return [make_waste_object(c, rng) for c in cats for _ in range(per)]


def build_spec(config: CellConfig, objects: list[WasteObject]) -> tuple[mujoco.MjSpec, dict]:
    spec = mujoco.MjSpec()
    spec.modelname = "waste_sorting_cell"
    physics.apply_physics_options(spec)
    spec.stat.extent = 2.0
    spec.stat.center = [0.0, -0.2, config.conveyor.top_z_m]
    world = spec.worldbody
    # Floor: a finite box (an infinite plane under parked bodies costs time every step).
    spec.add_texture(name="floor_tex", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                     rgb1=[0.42, 0.43, 0.45], rgb2=[0.38, 0.39, 0.41], width=256, height=256)
    floor_mat = spec.add_material(name="floor_mat", texrepeat=[8, 8])
    floor_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_tex"
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_BOX, size=[2.5, 2.5, 0.05], pos=[0, 0, -0.05],
                   material="floor_mat", contype=physics.STATIC_CONTYPE, conaffinity=physics.STATIC_CONAFFINITY,
                   group=physics.GROUP_WORLD)
    layout = add_conveyor(spec, config.conveyor)
    bins = add_bins(spec, config.bins, config.conveyor)
    add_lights(spec, belt_top_z_m=config.conveyor.top_z_m)
    add_overhead_camera(spec, config.camera, config.conveyor)
    add_overview_camera(spec)
    # Arm on a pedestal; the base yaw points the arm's home pose at the belt.
    top = config.conveyor.top_z_m
    bx, by = ROBOT_BASE_POS_M
    world.add_geom(name="pedestal", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.09, (top - 0.01) / 2],
                   pos=[bx, by, (top - 0.01) / 2], rgba=[0.3, 0.31, 0.33, 1], contype=0, conaffinity=0,
                   group=physics.GROUP_WORLD)
    base = world.add_body(name="robot_mount", pos=[bx, by, top], quat=list(ROBOT_BASE_QUAT))
    robot = add_robot(spec, base)
    pool = ObjectPool.add_to_spec(spec, objects)
    return spec, {"layout": layout, "bins": bins, "robot": robot, "pool": pool}



@dataclass(frozen=True)
class RemovedObject:
    index: int
    """Pool slot index."""
    instance_id: int
    category: str
    in_residue_bin: bool


@dataclass
class Cell:
    """A compiled cell with its state. Use `build_cell(config)` to make one."""

    config: CellConfig
    model: mujoco.MjModel
    data: mujoco.MjData
    layout: ConveyorLayout
    bins: dict[str, Bin]
    robot: RobotNames
    pool: ObjectPool
    spawner: Spawner
    appearance: AppearanceRandomizer
    _camera: OverheadCamera | None = field(default=None, repr=False)

    # --- time -----------------------------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance physics by `n` steps (2 ms each)."""
        for _ in range(n):
            mujoco.mj_step(self.model, self.data)

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    # --- belt -----------------------------------------------------------------------------------
    @property
    def belt_speed_mps(self) -> float:
        return belt_speed_mps(self.model)

    def set_belt_speed(self, speed_mps: float) -> None:
        set_belt_speed(self.model, speed_mps)

    # --- objects --------------------------------------------------------------------------------
    def objects(self) -> list[dict]:
        """Objects in the cell now: instance id, category, pose (m, wxyz)."""
        out = []
        for s in self.pool.active_slots():
            pos, quat = self.pool.pose(self.data, s)
            out.append({"id": s.instance_id, "category": s.category, "slot": s.index, "body": s.body_name,
                        "pos_m": pos, "quat_wxyz": quat, "source": s.obj.source})
        return out

    def settle(self, seconds: float = 1.0) -> None:
        """Step with the belt stopped so that freshly placed objects come to rest."""
        speed = self.belt_speed_mps
        self.set_belt_speed(0.0)
        self.step(int(round(seconds / physics.TIMESTEP_S)))
        self.set_belt_speed(speed)

    def populate_view(self, n: int) -> list[PoolSlot]:
        """Place up to `n` objects at once in the camera's view (a scene), not yet settled."""
        cam = self.config.camera
        half = cam.height_above_belt_m * np.tan(np.deg2rad(cam.fovy_deg) / 2) * cam.width_px / cam.height_px
        half = min(half * 0.85, 0.35)
        slots = self.spawner.populate(self.model, self.data, n, (cam.center_x_m - half, cam.center_x_m + half))
        self._sync_camera_tables()
        mujoco.mj_forward(self.model, self.data)
        return slots

    def in_view(self, p_world: np.ndarray, margin_m: float = 0.02) -> bool:
        """Whether a point on the belt lies inside the camera's footprint on the belt (the pick zone)."""
        cam = self.config.camera
        half_y = cam.height_above_belt_m * np.tan(np.deg2rad(cam.fovy_deg) / 2)
        half_x = half_y * cam.width_px / cam.height_px
        return bool(abs(p_world[0] - cam.center_x_m) <= half_x - margin_m and abs(p_world[1]) <= half_y - margin_m
                    and p_world[2] > self.layout.top_z_m - 0.01)

    @property
    def T_world_base(self) -> np.ndarray:
        """Pose of the arm's base frame in the world (4x4)."""
        T = np.eye(4)
        T[:3, :3] = quat_to_matrix(np.asarray(ROBOT_BASE_QUAT))
        T[:3, 3] = [*ROBOT_BASE_POS_M, self.layout.top_z_m]
        return T

    def spawn_stream(self) -> PoolSlot | None:
        """Let the timed stream add an object at the upstream end if one is due."""
        slot = self.spawner.update(self.model, self.data)
        if slot is not None:
            self._sync_camera_tables()
        return slot

    def remove_fallen(self, *, keep_ids: set[int] | frozenset = frozenset()) -> list[RemovedObject]:
        """Park objects that left the belt: into the residue bin, onto the floor, or stranded anywhere
        below the belt (a bin rim, a bin the episode has counted); `keep_ids` are left alone."""
        removed = []
        residue = self.bins[RESIDUE_BIN]
        for s in self.pool.active_slots():
            if s.instance_id in keep_ids:
                continue
            pos, _ = self.pool.pose(self.data, s)
            in_residue = residue.inside(pos)
            off_belt = pos[2] < self.layout.top_z_m - 0.05 and not self.layout.on_belt(pos)
            if in_residue or off_belt:
                removed.append(RemovedObject(s.index, s.instance_id, s.category, bool(in_residue)))
                self.pool.park(self.model, self.data, s)
        if removed:
            self._sync_camera_tables()
        return removed

    def park(self, slot: PoolSlot) -> None:
        self.pool.park(self.model, self.data, slot)
        self._sync_camera_tables()

    # --- camera ---------------------------------------------------------------------------------
    @property
    def camera(self) -> OverheadCamera:
        if self._camera is None:
            self._camera = OverheadCamera(self.model, self.config.camera,
                                          seed=int(stream_rng(self.config.seed, STREAM_CAMERA).integers(2**31)))
            self._sync_camera_tables()
        return self._camera

    def _sync_camera_tables(self) -> None:
        if self._camera is None:
            return
        self._camera.set_labels({s.body_id: (s.instance_id, s.category) for s in self.pool.active_slots()})

    def observe(self):
        """Render the overhead camera now (see `cell.camera.Observation`)."""
        mujoco.mj_forward(self.model, self.data)
        return self.camera.capture(self.model, self.data)

    def close(self) -> None:
        if self._camera is not None:
            self._camera.close()
            self._camera = None


def build_cell(config: CellConfig | None = None) -> Cell:
    """Compile the cell for `config` (validated) with its arm out of view and every object parked."""
    config = (config or CellConfig()).validate()
    objects = make_pool_objects(config)
    spec, parts = build_spec(config, objects)
    model = spec.compile()
    data = mujoco.MjData(model)
    parts["pool"].bind(model)
    robot: RobotNames = parts["robot"]
    for name, q in zip(robot.arm_joints, OBSERVE_Q_RAD):
        data.joint(name).qpos = q
    set_belt_speed(model, config.conveyor.speed_mps)
    mujoco.mj_forward(model, data)
    spawner = Spawner(config.spawner, parts["pool"], parts["layout"], stream_rng(config.seed, STREAM_SPAWNER))
    object_geoms = [g for s in parts["pool"].slots for g in s.visual_geom_ids]
    appearance = AppearanceRandomizer(model, config.randomization, object_geoms)
    return Cell(config, model, data, parts["layout"], parts["bins"], robot, parts["pool"], spawner, appearance)
