"""What the view shows of a running episode, derived from it without changing it.

Poses and stats are read on demand. The pick markers change when an attempt starts or ends. Camera images
are rendered by the view's own `CameraFeed` when a pick starts (so its grasp rectangle is seen on the
frame it was chosen on) and otherwise at most every `IMAGE_PERIOD_S` simulated and `IMAGE_MIN_WALL_S`
wall-clock seconds. Nothing here draws random numbers or writes to the simulation.
"""

from __future__ import annotations

import time

import numpy as np

from cell.viewer.camera_feed import CameraFeed
from cell.viewer.overlays import CameraImages, GraspOverlay, compose_camera_images
from cell.viewer.pick_view import PickView, pick_view
from cell.viewer.scene_geometry import InstancePoses, SceneGeometry, capture_poses, extract_geometry
from cell.viewer.stats import RunStats
from control import ArmKinematics

IMAGE_PERIOD_S = 0.5
IMAGE_MIN_WALL_S = 0.25


class EpisodeView:
    def __init__(self, episode):
        self.episode = episode
        self.geometry: SceneGeometry = extract_geometry(episode.cell)
        self._kinematics = ArmKinematics()
        self._feed: CameraFeed | None = None
        self._attempt = None
        self.pick: PickView | None = None
        self.pick_serial = 0
        self.images: CameraImages | None = None
        self.images_serial = 0
        self._image_pick_serial = -1
        self._last_image_sim_s = -np.inf
        self._last_image_wall_s = -np.inf

    @property
    def cell(self):
        return self.episode.cell

    def poses(self) -> InstancePoses:
        return capture_poses(self.cell, self.geometry)

    def stats(self, *, status: str, real_time_factor: float | None = None) -> RunStats:
        return RunStats.from_episode(self.episode, status=status, real_time_factor=real_time_factor)

    def update_pick(self) -> bool:
        """Follow the episode's attempt; True when the pick shown changed."""
        attempt = self.episode.attempt
        if attempt is self._attempt:
            return False
        self._attempt = attempt
        self.pick = None if attempt is None else pick_view(
            attempt.plan, object_id=attempt.object_id, category=attempt.category, kinematics=self._kinematics,
            T_world_base=self.cell.T_world_base)
        self.pick_serial += 1
        return True

    def update_images(self, *, force: bool = False) -> bool:
        """Render new camera images when due (see the module docstring); True when there are new ones."""
        sim, wall = self.cell.time_s, time.perf_counter()
        due = force or self._image_pick_serial != self.pick_serial or (
            sim - self._last_image_sim_s >= IMAGE_PERIOD_S and wall - self._last_image_wall_s >= IMAGE_MIN_WALL_S)
        if not due:
            return False
        if self._feed is None:
            self._feed = CameraFeed(self.cell.model, self.cell.config.camera)
        frame = self._feed.capture(self.cell.model, self.cell.data)
        self.images = compose_camera_images(frame, self._overlay())
        self.images_serial += 1
        self._image_pick_serial = self.pick_serial
        self._last_image_sim_s, self._last_image_wall_s = sim, wall
        return True

    def _overlay(self) -> GraspOverlay | None:
        ep, cell = self.episode, self.cell
        plan = ep.last_plan
        if plan is None:
            return None
        attempt = ep.attempt
        if attempt is not None and cell.time_s > attempt.plan.t_closed:
            return None  # the object has left the belt in the fingers: the plan's rectangles are stale
        cam = cell.config.camera
        return GraspOverlay(plan, None if attempt is None else attempt.grasp,
                            np.array([cell.belt_speed_mps, 0.0, 0.0]), (cam.width_px, cam.height_px))

    def close(self) -> None:
        if self._feed is not None:
            self._feed.close()
            self._feed = None
