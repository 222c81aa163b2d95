"""The conveyor: a static belt geom whose surface moves (MuJoCo `surfacevel`), with side rails.

A static box with a surface velocity carries resting objects at exactly that speed and never runs out.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from cell import physics
from cell.config import ConveyorConfig, check_belt_speed

BELT_GEOM = "belt"
BELT_THICKNESS_M = 0.04


@dataclass(frozen=True)
class ConveyorLayout:
    """Where the belt surface is, in world metres."""

    start_x_m: float
    end_x_m: float
    half_width_m: float
    top_z_m: float

    def on_belt(self, p_world: np.ndarray) -> bool:
        x, y, z = p_world
        return (self.start_x_m <= x <= self.end_x_m and abs(y) <= self.half_width_m
                and self.top_z_m - 0.01 <= z <= self.top_z_m + 0.5)


def add_conveyor(spec: mujoco.MjSpec, config: ConveyorConfig) -> ConveyorLayout:
    """Add the belt, rails and a frame under it to `spec`."""
    check_belt_speed(config.speed_mps)
    length = config.end_x_m - config.start_x_m
    cx = 0.5 * (config.start_x_m + config.end_x_m)
    hw = 0.5 * config.width_m
    world = spec.worldbody
    belt_mat = spec.add_material(name="belt_mat", rgba=[0.16, 0.17, 0.18, 1.0], specular=0.1, shininess=0.1)
    world.add_geom(
        name=BELT_GEOM, type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[length / 2, hw + 0.02, BELT_THICKNESS_M / 2], pos=[cx, 0.0, config.top_z_m - BELT_THICKNESS_M / 2],
        material=belt_mat.name, friction=[config.friction, 0.005, 0.0001],
        contype=physics.STATIC_CONTYPE, conaffinity=physics.STATIC_CONAFFINITY, group=physics.GROUP_WORLD,
        surfacevel=[config.speed_mps, 0, 0, 0, 0, 0], solref=list(physics.STATIC_SOLREF),
    )
    rail_t = 0.015
    for side, sign in (("left", 1.0), ("right", -1.0)):
        world.add_geom(
            name=f"rail_{side}", type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[length / 2, rail_t / 2, config.rail_height_m / 2 + 0.01],
            pos=[cx, sign * (hw + rail_t / 2), config.top_z_m + config.rail_height_m / 2 - 0.01],
            rgba=[0.55, 0.57, 0.6, 1.0], friction=[0.2, 0.005, 0.0001],
            contype=physics.STATIC_CONTYPE, conaffinity=physics.STATIC_CONAFFINITY, group=physics.GROUP_WORLD,
        )
    # A visual frame under the belt (legs do not collide).
    frame_h = config.top_z_m - BELT_THICKNESS_M
    for x in (config.start_x_m + 0.05, config.end_x_m - 0.05):
        for y in (-hw, hw):
            world.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.02, frame_h / 2], pos=[x, y, frame_h / 2],
                rgba=[0.35, 0.36, 0.38, 1.0], contype=0, conaffinity=0, group=physics.GROUP_WORLD,
            )
    return ConveyorLayout(config.start_x_m, config.end_x_m, hw, config.top_z_m)


def belt_geom_id(model: mujoco.MjModel) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, BELT_GEOM)


def set_belt_speed(model: mujoco.MjModel, speed_mps: float) -> None:
    """Change the belt speed at run time (0 to 0.5 m/s along +x); takes effect on the next step."""
    check_belt_speed(speed_mps)
    model.geom_surfacevel[belt_geom_id(model)] = [speed_mps, 0, 0, 0, 0, 0]
    # MuJoCo skips surface velocities when none was set at compile time; switch them on.
    model.flg_surfacevel = True


def belt_speed_mps(model: mujoco.MjModel) -> float:
    return float(model.geom_surfacevel[belt_geom_id(model)][0])
