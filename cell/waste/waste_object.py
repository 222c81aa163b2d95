"""The waste object: a visual mesh, collision parts, mass properties and rest poses.

Frames: every array of a `WasteObject` is in the object frame, in metres, with the origin at the centre
of mass. +z is "up" in the upright rest pose (identity orientation).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np
import trimesh

from cell.waste.errors import ShapeError
from cell.waste.mass_properties import principal_inertia
from cell.waste.rotations import normalize_quat, quat_to_matrix

PartKind = Literal["box", "cylinder", "capsule", "sphere", "ellipsoid", "convex_mesh"]
PART_KINDS: tuple[str, ...] = ("box", "cylinder", "capsule", "sphere", "ellipsoid", "convex_mesh")
_SIZE_LEN = {"box": 3, "cylinder": 2, "capsule": 2, "sphere": 1, "ellipsoid": 3, "convex_mesh": 0}


@dataclass(frozen=True, eq=False)
class CollisionPart:
    """One collision primitive in the object frame.

    Attributes:
        kind: MuJoCo geom type.
        size: MuJoCo geom size semantics (metres): box half-extents (3); cylinder and capsule
            (radius, half-length along the part z axis); sphere (radius,); ellipsoid radii (3);
            convex_mesh: empty.
        pos_m: part frame origin in the object frame (3,).
        quat_wxyz: part frame orientation in the object frame (4,).
        vertices_m: for convex_mesh only, (N, 3) points in the part frame; the part is their convex hull
            (MuJoCo collides every mesh as its hull).
    """

    kind: PartKind
    size: tuple[float, ...]
    pos_m: np.ndarray
    quat_wxyz: np.ndarray
    vertices_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.kind not in PART_KINDS:
            raise ShapeError(f"collision part kind {self.kind!r} is not one of {PART_KINDS}")
        if len(self.size) != _SIZE_LEN[self.kind]:
            raise ShapeError(f"{self.kind} part needs {_SIZE_LEN[self.kind]} size values, got {self.size}")
        if any(s <= 0 for s in self.size):
            raise ShapeError(f"{self.kind} part has a non-positive size {self.size}")
        if (self.kind == "convex_mesh") != (self.vertices_m is not None):
            raise ShapeError("vertices_m is required for convex_mesh parts and only for them")
        if self.vertices_m is not None and (self.vertices_m.ndim != 2 or len(self.vertices_m) < 4):
            raise ShapeError("a convex_mesh part needs at least 4 vertices (N, 3)")
        object.__setattr__(self, "pos_m", np.asarray(self.pos_m, dtype=float).reshape(3))
        object.__setattr__(self, "quat_wxyz", normalize_quat(self.quat_wxyz))

    def rotation(self) -> np.ndarray:
        """3x3 rotation of the part frame in the object frame."""
        return quat_to_matrix(self.quat_wxyz)

    def support_m(self, directions: np.ndarray) -> np.ndarray:
        """Support function h(d) = max over the part of d . x, for (K, 3) object-frame directions."""
        d = np.atleast_2d(np.asarray(directions, dtype=float))
        local = d @ self.rotation()  # rows: R^T d
        offset = d @ self.pos_m
        norm = np.linalg.norm(d, axis=1)
        s = self.size
        if self.kind == "box":
            return offset + np.abs(local) @ np.asarray(s)
        if self.kind == "sphere":
            return offset + s[0] * norm
        if self.kind == "capsule":
            return offset + s[1] * np.abs(local[:, 2]) + s[0] * norm
        if self.kind == "cylinder":
            return offset + s[0] * np.hypot(local[:, 0], local[:, 1]) + s[1] * np.abs(local[:, 2])
        if self.kind == "ellipsoid":
            return offset + np.linalg.norm(local * np.asarray(s), axis=1)
        return offset + (local @ self.vertices_m.T).max(axis=1)

    def hull_points_m(self, n_round: int = 48) -> np.ndarray:
        """(N, 3) object-frame points on the part surface whose hull approximates the part.

        Exact for boxes and meshes; curved parts are sampled (inscribed) with about `n_round` points.
        """
        rot, s = self.rotation(), self.size
        if self.kind == "box":
            signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
            local = signs * np.asarray(s)
        elif self.kind == "convex_mesh":
            local = self.vertices_m
        elif self.kind == "cylinder":
            a = 2 * np.pi * np.arange(n_round) / n_round
            ring = np.stack([s[0] * np.cos(a), s[0] * np.sin(a)], axis=1)
            local = np.vstack([np.column_stack([ring, np.full(n_round, z)]) for z in (-s[1], s[1])])
        else:
            sphere = _fibonacci_sphere(n_round)
            if self.kind == "sphere":
                local = s[0] * sphere
            elif self.kind == "ellipsoid":
                local = sphere * np.asarray(s)
            else:  # capsule
                local = np.vstack([s[0] * sphere + [0, 0, z] for z in (-s[1], s[1])])
        return local @ rot.T + self.pos_m

    def translated(self, delta_m: np.ndarray) -> "CollisionPart":
        """The same part moved by `delta_m` (object frame)."""
        return CollisionPart(self.kind, self.size, self.pos_m + delta_m, self.quat_wxyz, self.vertices_m)


def _fibonacci_sphere(n: int) -> np.ndarray:
    """(n, 3) nearly uniform unit vectors (deterministic)."""
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z * z)
    a = np.pi * (1 + 5**0.5) * i
    return np.stack([r * np.cos(a), r * np.sin(a), z], axis=1)


@dataclass(frozen=True, eq=False)
class WasteObject:
    """A waste object ready to be added to a MuJoCo spec (see `add_waste_body`).

    Attributes:
        category: one of `CATEGORIES` or "other" (user meshes).
        name_hint: short variant name ("soda_can", "mug", ...), not unique.
        visual_mesh: watertight render mesh, object frame, metres, origin at the centre of mass.
        texture_rgb: (H, W, 3) uint8 image or None. Row 0 is the top of the image; texture
            coordinate v = 0 is the bottom row (OpenGL / OBJ convention).
        texcoords_uv: (T, 2) texture coordinates (0..1 for procedural objects; user meshes may repeat),
            or None.
        face_texcoords: (F, 3) indices into `texcoords_uv` for each corner of each mesh face, or None.
            Per-corner indices keep the mesh watertight across texture seams.
        rgba: main colour and opacity in [0, 1]; the material colour when there is no texture.
        collision_parts: collision primitives (object frame).
        mass_kg: total mass.
        inertia_full_kgm2: 3x3 inertia tensor about the centre of mass, object frame.
        friction: MuJoCo (sliding, torsional m, rolling m) coefficients.
        rest_quats_wxyz: orientations (object -> world) in which the object rests stably on a horizontal
            plane, before any yaw; the first is the most likely one. Upright is identity.
        rest_pose_names: one name per rest orientation ("upright", "lying", ...).
        source: "procedural" or the path of the user mesh.
    """

    category: str
    name_hint: str
    visual_mesh: trimesh.Trimesh
    texture_rgb: np.ndarray | None
    texcoords_uv: np.ndarray | None
    face_texcoords: np.ndarray | None
    rgba: tuple[float, float, float, float]
    collision_parts: tuple[CollisionPart, ...]
    mass_kg: float
    inertia_full_kgm2: np.ndarray
    friction: tuple[float, float, float]
    rest_quats_wxyz: tuple[np.ndarray, ...]
    rest_pose_names: tuple[str, ...]
    source: str = "procedural"

    def __post_init__(self) -> None:
        if not self.collision_parts:
            raise ShapeError(f"{self.category} object has no collision parts")
        if self.mass_kg <= 0:
            raise ShapeError(f"{self.category} object has non-positive mass {self.mass_kg}")
        if len(self.rest_quats_wxyz) != len(self.rest_pose_names) or not self.rest_quats_wxyz:
            raise ShapeError("rest_quats_wxyz and rest_pose_names must be non-empty and of equal length")
        if (self.texture_rgb is None) != (self.texcoords_uv is None) or (
            (self.texcoords_uv is None) != (self.face_texcoords is None)
        ):
            raise ShapeError("texture_rgb, texcoords_uv and face_texcoords are given together or not at all")

    @property
    def inertia_diag_kgm2(self) -> np.ndarray:
        """Principal moments of inertia (3,), kg m^2, ascending (axes: `inertia_axes_quat_wxyz`)."""
        return principal_inertia(self.inertia_full_kgm2)[0]

    @property
    def inertia_axes_quat_wxyz(self) -> np.ndarray:
        """Orientation of the principal inertia axes in the object frame."""
        return principal_inertia(self.inertia_full_kgm2)[1]

    # ---------------------------------------------------------------- geometry queries
    def support_m(self, directions: np.ndarray) -> np.ndarray:
        """Support function of the collision geometry for (K, 3) object-frame directions."""
        return np.max([p.support_m(directions) for p in self.collision_parts], axis=0)

    def aabb_m(self, quat_wxyz: Sequence[float] = (1.0, 0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) corners of the axis-aligned box of the collision geometry rotated by `quat_wxyz`.

        The object origin (centre of mass) stays at 0, so ``-lo[2]`` is the height of the centre of mass
        above a plane the rotated object touches.
        """
        rot = quat_to_matrix(quat_wxyz)
        axes = np.vstack([np.eye(3), -np.eye(3)]) @ rot  # world directions expressed in the object frame
        h = self.support_m(axes)
        return -h[3:], h[:3]

    def horizontal_width_m(self, quat_wxyz: Sequence[float], yaw_rad: np.ndarray) -> np.ndarray:
        """Width of the rotated collision geometry across the horizontal axes at angles `yaw_rad` (K,)."""
        rot = quat_to_matrix(quat_wxyz)
        yaw = np.atleast_1d(np.asarray(yaw_rad, dtype=float))
        world_dirs = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=1)
        obj_dirs = world_dirs @ rot
        return self.support_m(obj_dirs) + self.support_m(-obj_dirs)

    def min_horizontal_width_m(self, quat_wxyz: Sequence[float] = (1.0, 0.0, 0.0, 0.0)) -> float:
        """Smallest width of the rotated collision geometry across any horizontal axis (metres).

        This is the narrowest opening a top-down parallel gripper needs. Searched on a 1 degree grid,
        then refined to 0.01 degree around the best angle.
        """
        coarse = np.deg2rad(np.arange(0.0, 180.0, 1.0))
        widths = self.horizontal_width_m(quat_wxyz, coarse)
        best = coarse[int(np.argmin(widths))]
        fine = best + np.deg2rad(np.linspace(-1.0, 1.0, 201))
        return float(min(widths.min(), self.horizontal_width_m(quat_wxyz, fine).min()))

    def collision_hull_points_m(self) -> np.ndarray:
        """(N, 3) points of all collision parts (object frame); their hull is the contact shape."""
        return np.vstack([p.hull_points_m() for p in self.collision_parts])

    def rest_height_m(self, quat_wxyz: Sequence[float]) -> float:
        """Height of the centre of mass above the plane when resting in orientation `quat_wxyz`."""
        return float(-self.aabb_m(quat_wxyz)[0][2])

    # ---------------------------------------------------------------- views
    def textured_trimesh(self) -> trimesh.Trimesh:
        """The visual mesh with per-vertex UVs and the texture image (vertices split at UV seams).

        Handy for viewers (viser `add_mesh_trimesh`) and for exporting. Without a texture, a copy of the
        visual mesh coloured with `rgba`.
        """
        if self.texture_rgb is None:
            mesh = self.visual_mesh.copy()
            mesh.visual.face_colors = np.array(self.rgba) * 255
            return mesh
        from PIL import Image

        corners = self.visual_mesh.faces.reshape(-1)
        verts = self.visual_mesh.vertices[corners]
        faces = np.arange(len(corners)).reshape(-1, 3)
        uv = self.texcoords_uv[self.face_texcoords.reshape(-1)]
        visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.fromarray(self.texture_rgb))
        return trimesh.Trimesh(vertices=verts, faces=faces, visual=visual, process=False)
