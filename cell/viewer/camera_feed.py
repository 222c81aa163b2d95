"""The overhead camera as the view shows it: rendered at display size, without sensor noise.

It has its own renderer, so it never draws from the noise generator of the cell's camera (which a
perception planner uses): watching an episode does not change it.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco

from cell.camera import Observation, OverheadCamera
from cell.config import CameraConfig

DISPLAY_WIDTH_PX = 320


class CameraFeed:
    def __init__(self, model: mujoco.MjModel, camera: CameraConfig, *, width_px: int = DISPLAY_WIDTH_PX):
        height_px = max(16, round(width_px * camera.height_px / camera.width_px))
        cfg = replace(camera, width_px=width_px, height_px=height_px, depth_noise_std_m=0.0, missing_depth_fraction=0.0)
        self._camera = OverheadCamera(model, cfg)
        self.size_px = (width_px, height_px)

    def capture(self, model: mujoco.MjModel, data: mujoco.MjData) -> Observation:
        """RGB and z-depth (m) now; the masks are left empty."""
        return self._camera.capture(model, data, segmentation=False)

    def close(self) -> None:
        self._camera.close()
