"""The GUI panels that show (not control) the run: stats, success over time, the camera's images."""

from __future__ import annotations

import numpy as np
import viser

from cell.viewer.overlays import CameraImages
from cell.viewer.stats import RunStats, success_series

NO_QUALITY_NOTE = ("*No grasp-quality map: this planner does not give one (the oracle plans from ground "
                   "truth). Green: the chosen grasp; yellow: other candidates; red: refused.*")


class Panels:
    def __init__(self, gui: viser.GuiApi, *, image_size_px: tuple[int, int]):
        w, h = image_size_px
        blank = np.full((h, w, 3), 40, np.uint8)
        with gui.add_folder("Stats"):
            self._stats = gui.add_markdown("waiting for the episode ...")
        with gui.add_folder("Camera"):
            self._rgb = gui.add_image(blank, label="RGB with grasps and detections", format="jpeg")
            self._quality_note = gui.add_markdown(NO_QUALITY_NOTE)
            self._quality = gui.add_image(blank, label="grasp quality", format="jpeg", visible=False)
            self._depth = gui.add_image(blank, label="depth (near: red, belt: blue)", format="jpeg")
        with gui.add_folder("Success over time"):
            self._plot = gui.add_uplot(
                data=(np.zeros(1), np.full(1, np.nan), np.full(1, np.nan)),
                series=({"label": "sim time (s)"}, {"label": "grasp success %", "stroke": "#28c850", "width": 2},
                        {"label": "sort accuracy %", "stroke": "#3c78e6", "width": 2}),
                scales={"x": {"time": False}, "y": {"range": (0.0, 105.0)}}, aspect=1.6)
        self._last_markdown = ""
        self._last_history_key = None

    def show_stats(self, stats: RunStats, history: list[RunStats]) -> None:
        """The stats text, and the plot when `history` (snapshots where the counts changed) grew."""
        text = stats.to_markdown()
        if text != self._last_markdown:
            self._stats.content = text
            self._last_markdown = text
        key = (len(history), history[-1].time_s if history else None)
        if history and key != self._last_history_key:
            self._plot.data = success_series(history)
            self._last_history_key = key

    def show_images(self, images: CameraImages) -> None:
        self._rgb.image = images.rgb
        self._depth.image = images.depth
        has_quality = images.quality is not None
        if has_quality:
            self._quality.image = images.quality
        self._quality.visible = has_quality
        self._quality_note.visible = not has_quality
