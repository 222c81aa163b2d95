"""The cell's bodies in the viser scene, updated in place from `InstancePoses`.

Handles: one mesh per colour of the static parts (sent once), one batched mesh per unit shape for the
arm's primitives, one batched GLB per distinct waste object. A frame sends only the arrays that changed
(a parked object or an arm at rest costs nothing), all inside one `server.atomic()` block.
"""

from __future__ import annotations

import numpy as np
import viser

from cell.viewer.scene_geometry import SHAPES, InstancePoses, SceneGeometry, unit_shape_trimesh


class _Batch:
    """One batched handle and the arrays last sent to it."""

    def __init__(self, handle, rows: np.ndarray):
        self.handle = handle
        self.rows = rows
        self.sent: dict[str, np.ndarray] = {}

    def send(self, name: str, value: np.ndarray) -> None:
        last = self.sent.get(name)
        if last is not None and last.shape == value.shape and np.array_equal(last, value):
            return
        setattr(self.handle, name, value)
        self.sent[name] = value


class SceneMirror:
    def __init__(self, server: viser.ViserServer, geometry: SceneGeometry, *, root: str = "/cell"):
        self.server = server
        self.geometry = geometry
        scene = server.scene
        self._static = [scene.add_mesh_simple(f"{root}/static/{i}", s.vertices_m, s.faces, color=tuple(int(c) for c in s.rgb))
                        for i, s in enumerate(geometry.static)]
        self._prims: list[_Batch] = []
        for k, shape in enumerate(SHAPES):
            rows = np.flatnonzero(geometry.prim_shape == k)
            if len(rows) == 0:
                continue
            mesh = unit_shape_trimesh(shape)
            handle = scene.add_batched_meshes_simple(
                f"{root}/arm/{shape}", mesh.vertices, mesh.faces,
                batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (len(rows), 1)), batched_positions=np.zeros((len(rows), 3)),
                batched_scales=geometry.prim_scale[rows], batched_colors=geometry.prim_rgb[rows], lod="off")
            self._prims.append(_Batch(handle, rows))
        self._objects: list[_Batch] = []
        for i, obj in enumerate(geometry.objects):
            n = len(obj.slots)
            handle = scene.add_batched_glb(
                f"{root}/objects/{i:03d}", obj.glb, batched_wxyzs=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)),
                batched_positions=np.zeros((n, 3)), batched_scales=np.zeros(n), lod="off")
            batch = _Batch(handle, obj.slots)
            batch.sent["batched_scales"] = np.zeros(n, np.float32)
            self._objects.append(batch)

    def update(self, poses: InstancePoses) -> None:
        with self.server.atomic():
            for b in self._prims:
                b.send("batched_positions", poses.prim_position_m[b.rows])
                b.send("batched_wxyzs", poses.prim_wxyz[b.rows])
            for b in self._objects:
                active = poses.slot_active[b.rows]
                if active.any():
                    b.send("batched_positions", poses.slot_position_m[b.rows])
                    b.send("batched_wxyzs", poses.slot_wxyz[b.rows])
                b.send("batched_scales", active.astype(np.float32))

    def remove(self) -> None:
        for h in self._static:
            h.remove()
        for b in (*self._prims, *self._objects):
            b.handle.remove()
