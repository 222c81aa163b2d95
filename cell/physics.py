"""Simulation options and collision bits shared by every model of the cell.

The solver settings (robots.apply_grasp_solver_options) follow the friction-grasp recipe (shared/recipes/friction_grasp.xml):
2 ms steps, implicitfast, elliptic cones, impratio 10, Newton with a tight tolerance.
"""

from __future__ import annotations

import mujoco

from robots import apply_grasp_solver_options

TIMESTEP_S = 0.002

# Collision bits. MuJoCo makes a contact when (contype_a & conaffinity_b) or (contype_b & conaffinity_a).
COLLIDE_WORLD = 1  # belt, rails, bins, fingers, palm, objects
COLLIDE_PARKING = 2  # the hidden shelf where unused object bodies sleep

# contype / conaffinity per kind of geom.
STATIC_CONTYPE, STATIC_CONAFFINITY = COLLIDE_WORLD, COLLIDE_WORLD
OBJECT_CONTYPE, OBJECT_CONAFFINITY = COLLIDE_WORLD | COLLIDE_PARKING, COLLIDE_WORLD
PARKING_CONTYPE, PARKING_CONAFFINITY = 0, COLLIDE_PARKING
# Stiff static surfaces (the objects use the same): a heavy object on a light one does not sink in.
STATIC_SOLREF = (0.01, 1.0)
VISUAL_CONTYPE, VISUAL_CONAFFINITY = 0, 0

# Geom groups (for the viewer and for rendering): 0 static world, 1 visual meshes, 3 collision-only parts,
# 5 the visual meshes of parked objects (never rendered: it saves the renderer their triangles).
GROUP_WORLD = 0
GROUP_VISUAL = 1
GROUP_COLLISION = 3
GROUP_HIDDEN = 5


def apply_physics_options(spec: mujoco.MjSpec, *, sleep: bool = True) -> None:
    """Set the solver options of the cell on `spec` (in place): the grasp recipe's, plus sleeping."""
    apply_grasp_solver_options(spec)
    assert spec.option.timestep == TIMESTEP_S
    if sleep:
        spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
