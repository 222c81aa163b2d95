"""The overhead RGB-D camera: RGB uint8, metric z-depth float32, instance and category masks.

The MuJoCo camera looks along -z with +y up in its image. Perception gets the optical (OpenCV) frame:
T_world_cam maps optical-frame points (+x right, +y down, +z forward) to the world.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
from scipy import ndimage

from cell.config import CameraConfig, ConveyorConfig
from cell.waste import CATEGORIES, category_id
from perception.camera_geometry import CameraExtrinsics, CameraIntrinsics

CAMERA_NAME = "overhead"
# Rotation from the optical frame to MuJoCo's camera frame (x same, y and z flipped).
R_MJCAM_OPTICAL = np.diag([1.0, -1.0, -1.0])
BACKGROUND_INSTANCE = -1
BACKGROUND_CLASS = 0
OTHER_CLASS = 255


@dataclass
class Observation:
    """One camera frame at simulated time `time_s`.

    rgb (H, W, 3) uint8; depth_m (H, W) float32 z-depth in metres, 0 where missing;
    instance_id (H, W) int32, -1 background; category_id (H, W) uint8, 0 background,
    1..13 the categories in `cell.waste.CATEGORIES` order, 255 for user objects of category "other".
    """

    time_s: float
    rgb: np.ndarray
    depth_m: np.ndarray
    instance_id: np.ndarray
    category_id: np.ndarray
    intrinsics: CameraIntrinsics
    extrinsics: CameraExtrinsics

    def camera_record(self) -> dict:
        """The camera's geometry and conventions, as written next to the images."""
        return {
            "K": self.intrinsics.K.tolist(), "intrinsics": self.intrinsics.to_dict(),
            "T_world_cam": np.round(self.extrinsics.T_world_cam, 9).tolist(),
            "camera_frame": "optical: +x right, +y down, +z along the optical axis",
        }


def add_overhead_camera(spec: mujoco.MjSpec, camera: CameraConfig, conveyor: ConveyorConfig) -> None:
    """Add the camera straight above (center_x_m, 0) on the belt, image +x along the belt."""
    spec.worldbody.add_camera(
        name=CAMERA_NAME,
        pos=[camera.center_x_m, 0.0, conveyor.top_z_m + camera.height_above_belt_m],
        quat=[1, 0, 0, 0],
        fovy=camera.fovy_deg,
    )
    glob = spec.visual.global_
    glob.offwidth = max(glob.offwidth, camera.width_px, 1280)
    glob.offheight = max(glob.offheight, camera.height_px, 960)
    # Depth precision: the near plane as a fraction of the model extent.
    spec.visual.map.znear = 0.01
    spec.visual.map.zfar = 20.0


def camera_extrinsics(model: mujoco.MjModel, data: mujoco.MjData) -> CameraExtrinsics:
    """T_world_cam of the optical frame, from the camera pose in `data` (after mj_forward)."""
    cam = model.camera(CAMERA_NAME).id
    T = np.eye(4)
    T[:3, :3] = data.cam_xmat[cam].reshape(3, 3) @ R_MJCAM_OPTICAL
    T[:3, 3] = data.cam_xpos[cam]
    return CameraExtrinsics(T)


def camera_intrinsics(model: mujoco.MjModel, width_px: int, height_px: int) -> CameraIntrinsics:
    cam = model.camera(CAMERA_NAME).id
    return CameraIntrinsics.from_fovy(fovy_deg=float(model.cam_fovy[cam]), width_px=width_px, height_px=height_px)


def _ensure_offscreen_gl() -> None:
    """Use EGL when mujoco was imported before MUJOCO_GL was set and there is no display."""
    from mujoco.rendering.classic import gl_context

    if getattr(gl_context, "_MUJOCO_GL", "egl") == "" and not os.environ.get("DISPLAY"):
        from mujoco.egl import GLContext

        gl_context.GLContext = GLContext


def category_class_id(category: str) -> int:
    """Class id of a category in masks and maps: 1..13 (`cell.waste.category_id`), OTHER_CLASS for 'other'."""
    return category_id(category) if category in CATEGORIES else OTHER_CLASS


class OverheadCamera:
    """Renders the overhead camera of a compiled cell model.

    `set_labels` says which bodies are objects, for the instance and category masks.
    """

    def __init__(self, model: mujoco.MjModel, config: CameraConfig, *, seed: int = 0):
        self.model = model
        self.config = config
        self.width_px, self.height_px = config.width_px, config.height_px
        _ensure_offscreen_gl()
        self._renderer = mujoco.Renderer(model, height=self.height_px, width=self.width_px)
        self._option = mujoco.MjvOption()
        # Only the world (group 0) and visual meshes (group 1): collision-only parts stay hidden.
        self._option.geomgroup[:] = 0
        self._option.geomgroup[0] = 1
        self._option.geomgroup[1] = 1
        self._option.geomgroup[2] = 1
        self._option.sitegroup[:] = 0
        self._cam_id = model.camera(CAMERA_NAME).id
        self._rng = np.random.default_rng(seed)
        self.set_labels({})

    def set_labels(self, labels: dict[int, tuple[int, str]]) -> None:
        """Which bodies are objects: body id -> (instance id, category). Everything else is background."""
        body_instance = np.full(self.model.nbody, BACKGROUND_INSTANCE, dtype=np.int32)
        body_class = np.zeros(self.model.nbody, dtype=np.uint8)
        for body, (instance, category) in labels.items():
            body_instance[body] = instance
            body_class[body] = category_class_id(category)
        # Lookup tables by geom id + 1, so that background (-1) reads entry 0.
        geom_body = self.model.geom_bodyid
        self._geom_instance = np.concatenate([[BACKGROUND_INSTANCE], body_instance[geom_body]]).astype(np.int32)
        self._geom_class = np.concatenate([[BACKGROUND_CLASS], body_class[geom_body]]).astype(np.uint8)

    def reseed_noise(self, rng: np.random.Generator) -> None:
        """Draw the depth noise from `rng` from now on."""
        self._rng = rng

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return camera_intrinsics(self.model, self.width_px, self.height_px)

    def _update(self, data: mujoco.MjData) -> None:
        self._renderer.update_scene(data, camera=self._cam_id, scene_option=self._option)
        flags = self._renderer.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False

    def render_rgb(self, data: mujoco.MjData) -> np.ndarray:
        self._update(data)
        return self._renderer.render().copy()

    def render_depth(self, data: mujoco.MjData) -> np.ndarray:
        """Perfect z-depth in metres (float32), before sensor noise."""
        self._renderer.enable_depth_rendering()
        try:
            self._update(data)
            return self._renderer.render().astype(np.float32)
        finally:
            self._renderer.disable_depth_rendering()

    def render_geom_ids(self, data: mujoco.MjData) -> np.ndarray:
        """(H, W) int32 image of the geom id seen at each pixel, -1 where no geom is."""
        self._renderer.enable_segmentation_rendering()
        try:
            self._update(data)
            seg = self._renderer.render()
        finally:
            self._renderer.disable_segmentation_rendering()
        objid, objtype = seg[..., 0], seg[..., 1]
        return np.where(objtype == int(mujoco.mjtObj.mjOBJ_GEOM), objid, -1).astype(np.int32)

    def render_segmentation(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """(instance_id int32, category_id uint8) images."""
        idx = self.render_geom_ids(data) + 1
        instance = self._geom_instance[idx]
        category = self._geom_class[idx]
        return instance, category

    def apply_depth_noise(self, depth_m: np.ndarray) -> np.ndarray:
        """Gaussian z noise and missing pixels (in blobs) as configured; missing pixels are 0."""
        cfg = self.config
        out = depth_m.copy()
        if cfg.depth_noise_std_m > 0:
            out += self._rng.normal(0.0, cfg.depth_noise_std_m, out.shape).astype(np.float32)
        if cfg.missing_depth_fraction > 0:
            field = ndimage.gaussian_filter(self._rng.standard_normal(out.shape), sigma=3.0)
            thresh = np.quantile(field, 1.0 - cfg.missing_depth_fraction)
            out[field > thresh] = 0.0
        return out

    def capture(self, model: mujoco.MjModel, data: mujoco.MjData, *, segmentation: bool = True) -> Observation:
        """Render one RGB-D frame (and masks) of the current state."""
        rgb = self.render_rgb(data)
        depth = self.apply_depth_noise(self.render_depth(data))
        if segmentation:
            instance, category = self.render_segmentation(data)
        else:
            instance = np.full(depth.shape, BACKGROUND_INSTANCE, np.int32)
            category = np.zeros(depth.shape, np.uint8)
        return Observation(float(data.time), rgb, depth, instance, category, self.intrinsics,
                           camera_extrinsics(model, data))

    def close(self) -> None:
        self._renderer.close()
