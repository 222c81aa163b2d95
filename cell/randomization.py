"""Domain randomisation of the cell's appearance: lighting, belt, objects, camera pose.

Works on the compiled model in place and always from the nominal values recorded at construction,
so repeated calls do not drift. Physics (masses, friction, geometry) is never touched here.
"""

from __future__ import annotations

import mujoco
import numpy as np

from cell.camera import CAMERA_NAME
from cell.config import RandomizationConfig
from cell.conveyor import BELT_GEOM
from cell.lighting import LAMP_NAMES


class AppearanceRandomizer:
    def __init__(self, model: mujoco.MjModel, config: RandomizationConfig, object_geom_ids: list[int]):
        self.model = model
        self.config = config
        self._lights = [model.light(n).id for n in LAMP_NAMES]
        self._light_diffuse = model.light_diffuse[self._lights].copy()
        self._light_dir = model.light_dir[self._lights].copy()
        self._light_pos = model.light_pos[self._lights].copy()
        self._belt = model.geom(BELT_GEOM).id
        self._belt_mat = int(model.geom_matid[self._belt])
        self._belt_rgba = model.mat_rgba[self._belt_mat].copy() if self._belt_mat >= 0 else model.geom_rgba[self._belt].copy()
        self._obj_geoms = np.asarray(object_geom_ids, dtype=int)
        self._obj_rgba = model.geom_rgba[self._obj_geoms].copy()
        self._obj_mats = model.geom_matid[self._obj_geoms].copy()
        self._mat_rgba = model.mat_rgba.copy()
        self._cam = model.camera(CAMERA_NAME).id
        self._cam_pos = model.cam_pos[self._cam].copy()
        self._cam_quat = model.cam_quat[self._cam].copy()

    def apply(self, rng: np.random.Generator) -> None:
        """Draw a new appearance from `rng` (what is switched off keeps its nominal value)."""
        m, cfg = self.model, self.config
        if cfg.lighting:
            gain = rng.uniform(0.6, 1.4, size=(len(self._lights), 1))
            tint = rng.uniform(0.9, 1.1, size=(len(self._lights), 3))
            m.light_diffuse[self._lights] = np.clip(self._light_diffuse * gain * tint, 0, 1)
            d = self._light_dir + rng.normal(0, 0.25, size=self._light_dir.shape)
            m.light_dir[self._lights] = d / np.linalg.norm(d, axis=1, keepdims=True)
            m.light_pos[self._lights] = self._light_pos + rng.normal(0, 0.2, size=self._light_pos.shape)
        if cfg.belt_appearance:
            shade = rng.uniform(0.6, 1.6)
            tint = rng.uniform(0.85, 1.15, size=3)
            rgba = self._belt_rgba.copy()
            rgba[:3] = np.clip(rgba[:3] * shade * tint, 0, 1)
            if self._belt_mat >= 0:
                m.mat_rgba[self._belt_mat] = rgba
            else:
                m.geom_rgba[self._belt] = rgba
        if cfg.object_appearance and len(self._obj_geoms):
            n = len(self._obj_geoms)
            gain = rng.uniform(0.8, 1.15, size=(n, 1)) * rng.uniform(0.92, 1.08, size=(n, 3))
            rgba = self._obj_rgba.copy()
            rgba[:, :3] = np.clip(rgba[:, :3] * gain, 0, 1)
            m.geom_rgba[self._obj_geoms] = rgba
            for mat, g in zip(self._obj_mats, gain):
                if mat >= 0:
                    m.mat_rgba[mat, :3] = np.clip(self._mat_rgba[mat, :3] * g, 0, 1)
        if cfg.camera_jitter_m > 0:
            s = cfg.camera_jitter_m
            m.cam_pos[self._cam] = self._cam_pos + rng.normal(0, s, size=3)
            tilt = rng.normal(0, np.deg2rad(0.3) * s / 0.002, size=3) / 2  # small rotation vector / 2
            dq = np.array([1.0, *tilt])
            q = np.empty(4)
            mujoco.mju_mulQuat(q, self._cam_quat, dq / np.linalg.norm(dq))
            m.cam_quat[self._cam] = q
