"""What the browser view draws of the cell, taken once from the compiled model, and its poses per frame.

Three kinds of parts, each drawn with few viser handles (one handle per kind of part, not per geom):

- static parts (geoms of bodies welded to the world: floor, belt, rails, bins, pedestal, arm base):
  world-frame triangle meshes merged per colour, sent once;
- moving primitives (the arm's links, palm and fingers): instances of a unit box, cylinder or sphere,
  batched per shape with per-instance scale and colour (a capsule is a cylinder and two spheres);
- objects (the pool's bodies): the textured mesh of each distinct waste object (GLB), batched over the
  pool slots that share it; a parked slot is drawn at scale 0.

Only the geom groups the overhead camera renders are drawn (0, 1, 2). `capture_poses` reads the world
poses of every primitive and object body from `MjData`: positions in metres, quaternions wxyz.
`SceneGeometry.save` / `load` write and read it as plain files for `cell.replay`.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import trimesh

from cell.camera import CAMERA_NAME, camera_extrinsics

if TYPE_CHECKING:
    from cell.world import Cell

DRAWN_GROUPS = (0, 1, 2)
SHAPES = ("box", "cylinder", "sphere")
"""Unit shapes of the moving primitives: a box of half-size 1, a cylinder of radius 1 and half-length 1
along z, a sphere of radius 1; instance scales are MuJoCo's geom sizes."""
INFINITE_PLANE_HALF_M = 5.0


@dataclass
class StaticMesh:
    """Static geoms of one colour merged in the world frame (metres)."""

    rgb: np.ndarray  # (3,) uint8
    vertices_m: np.ndarray  # (V, 3) float32
    faces: np.ndarray  # (F, 3) uint32


@dataclass
class ObjectMesh:
    """One waste object's textured mesh (GLB, object frame = body frame) and the pool slots that show it."""

    glb: bytes
    slots: np.ndarray  # (N,) int: indices into the pool's slots


@dataclass
class SceneGeometry:
    static: list[StaticMesh]
    prim_shape: np.ndarray
    """(P,) int: index into SHAPES of each moving primitive instance."""
    prim_scale: np.ndarray
    """(P, 3) float32: instance scale of the unit shape (m)."""
    prim_rgb: np.ndarray
    """(P, 3) uint8."""
    prim_geom: np.ndarray
    """(P,) int: the MuJoCo geom each instance draws (live only)."""
    prim_offset_z_m: np.ndarray
    """(P,) float: offset along the geom's z axis (the end spheres of a capsule), m."""
    objects: list[ObjectMesh]
    slot_body: np.ndarray
    """(S,) int: MuJoCo body of each pool slot (live only)."""
    camera_T_world_cam: np.ndarray
    """(4, 4) pose of the overhead camera's optical frame (+z forward, +y down) in the world."""
    camera_fovy_rad: float
    camera_aspect: float

    @property
    def n_slots(self) -> int:
        return len(self.slot_body)

    def save(self, directory: Path) -> None:
        """Write to `directory` (geometry.npz, geometry.json and objects/NNN.glb)."""
        directory.mkdir(parents=True, exist_ok=True)
        arrays = {"prim_shape": self.prim_shape, "prim_scale": self.prim_scale, "prim_rgb": self.prim_rgb,
                  "camera_T_world_cam": self.camera_T_world_cam}
        for i, s in enumerate(self.static):
            arrays[f"static{i}_rgb"], arrays[f"static{i}_vertices_m"], arrays[f"static{i}_faces"] = (
                s.rgb, s.vertices_m, s.faces)
        for i, o in enumerate(self.objects):
            arrays[f"object{i}_slots"] = o.slots
        np.savez_compressed(directory / "geometry.npz", **arrays)
        (directory / "objects").mkdir(exist_ok=True)
        for i, o in enumerate(self.objects):
            (directory / "objects" / f"{i:03d}.glb").write_bytes(o.glb)
        meta = {"static": len(self.static), "objects": len(self.objects), "slots": self.n_slots,
                "camera_fovy_rad": self.camera_fovy_rad, "camera_aspect": self.camera_aspect}
        (directory / "geometry.json").write_text(json.dumps(meta))

    @classmethod
    def load(cls, directory: Path) -> "SceneGeometry":
        meta = json.loads((directory / "geometry.json").read_text())
        with np.load(directory / "geometry.npz") as z:
            static = [StaticMesh(z[f"static{i}_rgb"], z[f"static{i}_vertices_m"], z[f"static{i}_faces"])
                      for i in range(meta["static"])]
            objects = [ObjectMesh((directory / "objects" / f"{i:03d}.glb").read_bytes(), z[f"object{i}_slots"])
                       for i in range(meta["objects"])]
            n_prim = len(z["prim_shape"])
            return cls(static, z["prim_shape"], z["prim_scale"], z["prim_rgb"], np.full(n_prim, -1),
                       np.zeros(n_prim), objects, np.full(meta["slots"], -1), z["camera_T_world_cam"],
                       float(meta["camera_fovy_rad"]), float(meta["camera_aspect"]))


@dataclass
class InstancePoses:
    """World poses of everything that moves, at simulated time `time_s`."""

    time_s: float
    prim_position_m: np.ndarray  # (P, 3) float32
    prim_wxyz: np.ndarray  # (P, 4) float32
    slot_position_m: np.ndarray  # (S, 3) float32
    slot_wxyz: np.ndarray  # (S, 4) float32
    slot_active: np.ndarray  # (S,) bool: the slot's object is in the cell (else parked, not drawn)


def geom_rgba(model: mujoco.MjModel, g: int) -> np.ndarray:
    """The colour a geom renders with: its material's (times the mean of an RGB texture) or its own."""
    mat = int(model.geom_matid[g])
    if mat < 0:
        return model.geom_rgba[g].copy()
    rgba = model.mat_rgba[mat].copy()
    tex = int(model.mat_texid[mat, mujoco.mjtTextureRole.mjTEXROLE_RGB])
    if tex >= 0:
        adr, n = int(model.tex_adr[tex]), int(model.tex_nchannel[tex])
        size = int(model.tex_width[tex]) * int(model.tex_height[tex]) * n
        texels = model.tex_data[adr:adr + size].reshape(-1, n)[:, :3]
        rgba[:3] *= texels.mean(axis=0) / 255.0
    return rgba


def geom_trimesh(model: mujoco.MjModel, g: int) -> trimesh.Trimesh | None:
    """A geom's surface in its own frame (m), None for types the view does not draw (height fields)."""
    t, size = int(model.geom_type[g]), model.geom_size[g]
    if t == mujoco.mjtGeom.mjGEOM_PLANE:
        hx, hy = (s if s > 0 else INFINITE_PLANE_HALF_M for s in size[:2])
        return trimesh.creation.box(extents=[2 * hx, 2 * hy, 1e-3])
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return trimesh.creation.box(extents=2 * size)
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    if t == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        mesh.apply_scale(size)
        return mesh
    if t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=32)
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[16, 16])
    if t == mujoco.mjtGeom.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        va, vn = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
        fa, fn = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
        return trimesh.Trimesh(model.mesh_vert[va:va + vn].copy(), model.mesh_face[fa:fa + fn].copy(), process=False)
    return None


def unit_shape_trimesh(shape: str) -> trimesh.Trimesh:
    """The unit mesh that the moving primitives of `shape` instance (see SHAPES)."""
    if shape == "box":
        return trimesh.creation.box(extents=[2.0, 2.0, 2.0])
    if shape == "cylinder":
        return trimesh.creation.cylinder(radius=1.0, height=2.0, sections=32)
    return trimesh.creation.icosphere(subdivisions=2, radius=1.0)


def _is_drawn(model: mujoco.MjModel, g: int) -> bool:
    return int(model.geom_group[g]) in DRAWN_GROUPS and geom_rgba(model, g)[3] > 0


def _static_meshes(model: mujoco.MjModel, data: mujoco.MjData, geoms: list[int]) -> list[StaticMesh]:
    by_colour: dict[tuple, list[trimesh.Trimesh]] = {}
    for g in geoms:
        mesh = geom_trimesh(model, g)
        if mesh is None:
            continue
        T = np.eye(4)
        T[:3, :3] = data.geom_xmat[g].reshape(3, 3)
        T[:3, 3] = data.geom_xpos[g]
        mesh.apply_transform(T)
        rgb = tuple(int(round(255 * c)) for c in np.clip(geom_rgba(model, g)[:3], 0, 1))
        by_colour.setdefault(rgb, []).append(mesh)
    out = []
    for rgb, meshes in by_colour.items():
        merged = trimesh.util.concatenate(meshes)
        out.append(StaticMesh(np.array(rgb, np.uint8), np.asarray(merged.vertices, np.float32),
                              np.asarray(merged.faces, np.uint32)))
    return out


def _moving_primitives(model: mujoco.MjModel, geoms: list[int]) -> dict[str, np.ndarray]:
    shape, scale, rgb, geom, offset = [], [], [], [], []

    def add(s: str, sc, g: int, dz: float = 0.0) -> None:
        shape.append(SHAPES.index(s))
        scale.append(sc)
        rgb.append(np.round(255 * np.clip(geom_rgba(model, g)[:3], 0, 1)))
        geom.append(g)
        offset.append(dz)

    for g in geoms:
        t, size = int(model.geom_type[g]), model.geom_size[g]
        if t == mujoco.mjtGeom.mjGEOM_BOX:
            add("box", size, g)
        elif t == mujoco.mjtGeom.mjGEOM_CYLINDER:
            add("cylinder", [size[0], size[0], size[1]], g)
        elif t == mujoco.mjtGeom.mjGEOM_SPHERE:
            add("sphere", [size[0]] * 3, g)
        elif t == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            add("sphere", size, g)
        elif t == mujoco.mjtGeom.mjGEOM_CAPSULE:
            add("cylinder", [size[0], size[0], size[1]], g)
            add("sphere", [size[0]] * 3, g, +size[1])
            add("sphere", [size[0]] * 3, g, -size[1])
        # Moving meshes and planes other than the objects' do not occur in the cell.
    return {"prim_shape": np.array(shape, int), "prim_scale": np.array(scale, np.float32).reshape(-1, 3),
            "prim_rgb": np.array(rgb, np.uint8).reshape(-1, 3), "prim_geom": np.array(geom, int),
            "prim_offset_z_m": np.array(offset, float)}


def _object_meshes(cell: "Cell") -> list[ObjectMesh]:
    groups: dict[int, list[int]] = {}
    objects = {}
    for slot in cell.pool.slots:
        groups.setdefault(id(slot.obj), []).append(slot.index)
        objects[id(slot.obj)] = slot.obj
    out = []
    for key, slots in groups.items():
        buf = io.BytesIO()
        objects[key].textured_trimesh().export(buf, file_type="glb")
        out.append(ObjectMesh(buf.getvalue(), np.array(slots, int)))
    return out


def extract_geometry(cell: "Cell") -> SceneGeometry:
    """Everything the view draws of `cell`, in its current state (static parts are placed as they are now)."""
    model, data = cell.model, cell.data
    mujoco.mj_forward(model, data)
    slot_bodies = {s.body_id for s in cell.pool.slots}
    static, moving = [], []
    for g in range(model.ngeom):
        body = int(model.geom_bodyid[g])
        if body in slot_bodies or not _is_drawn(model, g):
            continue
        (static if int(model.body_weldid[body]) == 0 else moving).append(g)
    cam = model.camera(CAMERA_NAME).id
    cam_cfg = cell.config.camera
    return SceneGeometry(
        static=_static_meshes(model, data, static), **_moving_primitives(model, moving),
        objects=_object_meshes(cell), slot_body=np.array([s.body_id for s in cell.pool.slots], int),
        camera_T_world_cam=camera_extrinsics(model, data).T_world_cam,
        camera_fovy_rad=float(np.deg2rad(model.cam_fovy[cam])), camera_aspect=cam_cfg.width_px / cam_cfg.height_px,
    )


def capture_poses(cell: "Cell", geometry: SceneGeometry) -> InstancePoses:
    """The world poses of the primitives and object bodies of `geometry` in `cell` now."""
    data = cell.data
    xmat = data.geom_xmat[geometry.prim_geom].reshape(-1, 3, 3)
    prim_pos = data.geom_xpos[geometry.prim_geom] + xmat[:, :, 2] * geometry.prim_offset_z_m[:, None]
    prim_wxyz = np.empty((len(xmat), 4))
    for i, R in enumerate(xmat):
        mujoco.mju_mat2Quat(prim_wxyz[i], R.reshape(9))
    body = geometry.slot_body
    active = np.array([s.active for s in cell.pool.slots], bool)
    return InstancePoses(float(data.time), prim_pos.astype(np.float32), prim_wxyz.astype(np.float32),
                         data.xpos[body].astype(np.float32), data.xquat[body].astype(np.float32), active)
