"""Markers in the 3D view: the overhead camera's frustum (with its latest image), the planned TCP path of
the pick under way and the grasp pose it aims at (a frame: red x, green y = closing direction, blue z =
approach, pointing down) with a bar as wide as the fingers open."""

from __future__ import annotations

import numpy as np
import viser

from cell.viewer.pick_view import PickView
from cell.viewer.scene_geometry import SceneGeometry
from cell.waste.rotations import matrix_to_quat, quat_to_matrix

PATH_RGB = (255, 140, 0)
OPENING_RGB = (40, 230, 90)


class Markers:
    def __init__(self, server: viser.ViserServer, geometry: SceneGeometry, *, root: str = "/markers"):
        scene = server.scene
        T = geometry.camera_T_world_cam
        self._frustum = scene.add_camera_frustum(
            f"{root}/camera", fov=geometry.camera_fovy_rad, aspect=geometry.camera_aspect, scale=0.12,
            thickness=0.004, color=(230, 230, 230), wxyz=matrix_to_quat(T[:3, :3]), position=T[:3, 3])
        self._path = scene.add_line_segments(f"{root}/tcp_path", points=np.zeros((1, 2, 3)), colors=PATH_RGB,
                                             thickness=0.004, visible=False)
        self._target = scene.add_frame(f"{root}/grasp_target", axes_length=0.06, axes_radius=0.004, visible=False)
        self._opening = scene.add_line_segments(f"{root}/grasp_opening", points=np.zeros((1, 2, 3)),
                                                colors=OPENING_RGB, thickness=0.006, visible=False)

    def show_pick(self, pick: PickView | None) -> None:
        if pick is None:
            self._path.visible = self._target.visible = self._opening.visible = False
            return
        p = pick.tcp_path_m
        self._path.points = np.stack([p[:-1], p[1:]], axis=1).astype(np.float32)
        self._target.position, self._target.wxyz = pick.target_position_m, pick.target_wxyz
        closing = quat_to_matrix(pick.target_wxyz)[:, 1]
        half = 0.5 * pick.opening_m * closing
        c = pick.target_position_m
        self._opening.points = np.array([[c - half, c + half]], np.float32)
        self._path.visible = self._target.visible = self._opening.visible = True

    def show_camera_image(self, rgb: np.ndarray | None) -> None:
        self._frustum.image = rgb

    def remove(self) -> None:
        for h in (self._frustum, self._path, self._target, self._opening):
            h.remove()
