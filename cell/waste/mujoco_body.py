"""Add a `WasteObject` to a MuJoCo spec as a free body.

Per object: one free joint, explicit inertial (mass, principal inertia and axes from the mesh), one
visual mesh geom (no collisions, group GROUP_VISUAL, textured material) and the collision parts
(OBJECT_CONTYPE / OBJECT_CONAFFINITY, group GROUP_COLLISION, transparent, condim 3, solref 0.01). Every element name starts
with the body name, so ``model.geom_bodyid`` or a name prefix maps a geom back to its object.

Rendering: mujoco.Renderer shows geom groups 0-2 by default, so the collision parts (group 3) appear
neither in RGB/depth nor in segmentation images; the visual geom is what segmentation reports.
"""

from __future__ import annotations

from typing import Sequence

import mujoco
import numpy as np

from cell.physics import GROUP_COLLISION, GROUP_VISUAL, OBJECT_CONAFFINITY, OBJECT_CONTYPE, VISUAL_CONTYPE
from cell.physics import VISUAL_CONAFFINITY
from cell.waste.errors import WasteError
from cell.waste.mass_properties import principal_inertia
from cell.waste.waste_object import CollisionPart, WasteObject

OBJECT_CONDIM = 3  # faceted shapes rest without rolling friction; gripper pads (priority 1) set their own
# Stiffer than MuJoCo's default (0.02, 1): with the default a 10 mm object falling 10 cm into a cup
# tunnels through its 4-8 mm base. 0.01 s is 5 timesteps (refsafe keeps it >= 2), as for the gripper pads.
OBJECT_SOLREF = (0.01, 1.0)
_GEOM_TYPES = {
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
    "convex_mesh": mujoco.mjtGeom.mjGEOM_MESH,
}


def spawn_height_m(obj: WasteObject, quat_wxyz: Sequence[float], clearance_m: float = 0.0) -> float:
    """Height of the body origin (centre of mass) that puts the lowest point of the rotated collision
    geometry `clearance_m` above the plane z = 0."""
    return obj.rest_height_m(np.asarray(quat_wxyz, dtype=float)) + clearance_m


def add_waste_body(
    spec: mujoco.MjSpec,
    obj: WasteObject,
    *,
    name: str,
    pos_m: Sequence[float],
    quat_wxyz: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
    parent: mujoco.MjsBody | None = None,
    sleep_policy: mujoco.mjtSleepPolicy | None = None,
    condim: int = OBJECT_CONDIM,
) -> mujoco.MjsBody:
    """Add `obj` as a free body called `name` at `pos_m` (centre of mass, parent frame) and `quat_wxyz`.

    Args:
        spec: the spec to add to (meshes, texture and material are added to it as well).
        obj: the waste object.
        name: unique body name; prefix of all added element names.
        pos_m, quat_wxyz: initial pose of the object frame in the parent frame.
        parent: parent body (default: the world body). MuJoCo allows free joints only in top-level
            bodies, so this must be the world body of `spec` (kept for API symmetry with other adders).
        sleep_policy: optional `mujoco.mjtSleepPolicy` of the body (e.g. mjSLEEP_INIT for parked pools).
        condim: contact dimensionality of the collision parts.

    Returns:
        The new body.
    """
    parent = spec.worldbody if parent is None else parent
    if parent.name != spec.worldbody.name:
        raise WasteError(f"waste body {name!r}: a free body must be a child of the world body, not {parent.name!r}")
    body = parent.add_body(name=name, pos=list(map(float, pos_m)), quat=list(map(float, quat_wxyz)))
    body.add_freejoint(name=f"{name}_free")
    moments, iquat = principal_inertia(obj.inertia_full_kgm2)
    body.explicitinertial = True
    body.mass = obj.mass_kg
    body.ipos = [0.0, 0.0, 0.0]  # must be set: MjSpec leaves it NaN and the compiler then misplaces it
    body.iquat = iquat.tolist()
    body.inertia = moments.tolist()
    if sleep_policy is not None:
        body.sleep = sleep_policy

    _add_visual(spec, body, obj, name)
    for i, part in enumerate(obj.collision_parts):
        _add_collision_part(spec, body, part, f"{name}_col{i}", obj.friction, condim)
    return body


def _add_visual(spec: mujoco.MjSpec, body: mujoco.MjsBody, obj: WasteObject, name: str) -> None:
    mesh = obj.visual_mesh
    m = spec.add_mesh(name=f"{name}_visual_mesh")
    m.uservert = np.asarray(mesh.vertices, dtype=np.float32).reshape(-1)
    m.userface = np.asarray(mesh.faces, dtype=np.int32).reshape(-1)
    geom = body.add_geom(
        name=f"{name}_visual",
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname=m.name,
        contype=VISUAL_CONTYPE,
        conaffinity=VISUAL_CONAFFINITY,
        group=GROUP_VISUAL,
        density=0.0,
    )
    mat = spec.add_material(name=f"{name}_mat")
    mat.specular = 0.3
    mat.shininess = 0.3
    if obj.texture_rgb is None:
        mat.rgba = list(obj.rgba)
    else:
        img = np.ascontiguousarray(obj.texture_rgb, dtype=np.uint8)
        tex = spec.add_texture(
            name=f"{name}_tex", type=mujoco.mjtTexture.mjTEXTURE_2D, width=img.shape[1], height=img.shape[0],
            nchannel=3,
        )
        tex.data = img.tobytes()
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
        mat.rgba = [1.0, 1.0, 1.0, obj.rgba[3]]
        uv = np.asarray(obj.texcoords_uv, dtype=np.float32).copy()
        uv[:, 1] = 1.0 - uv[:, 1]  # MuJoCo samples texture row 0 at t = 0; ours is v = 1 there
        m.usertexcoord = uv.reshape(-1)
        m.userfacetexcoord = np.asarray(obj.face_texcoords, dtype=np.int32).reshape(-1)
    geom.material = mat.name


def _add_collision_part(
    spec: mujoco.MjSpec, body: mujoco.MjsBody, part: CollisionPart, name: str,
    friction: tuple[float, float, float], condim: int,
) -> None:
    geom = body.add_geom(
        name=name,
        type=_GEOM_TYPES[part.kind],
        pos=part.pos_m.tolist(),
        quat=part.quat_wxyz.tolist(),
        contype=OBJECT_CONTYPE,
        conaffinity=OBJECT_CONAFFINITY,
        group=GROUP_COLLISION,
        rgba=[0.5, 0.5, 0.5, 0.0],
        friction=list(friction),
        condim=condim,
        solref=list(OBJECT_SOLREF),
        density=0.0,
    )
    if part.kind == "convex_mesh":
        m = spec.add_mesh(name=f"{name}_mesh")
        m.uservert = np.asarray(part.vertices_m, dtype=np.float32).reshape(-1)
        geom.meshname = m.name
    else:
        size = list(part.size) + [0.0] * (3 - len(part.size))
        geom.size = size
